// The service's routing of frames to loops: what it does with frames that only it should
// be sending.
#include <gtest/gtest.h>

#include <algorithm>
#include <optional>
#include <set>

#include "abcd/can/layout.hpp"
#include "abcd/daemon/loop_set.hpp"

namespace abcd::daemon {
namespace {

DaemonConfig two_loops() {
  return parse_daemon_config(
      "interface: can0\nloops:\n  - {name: tank, node_id: 1}\n  - {name: sump, node_id: 2}\n",
      "abcd.yaml");
}

can::Frame in_band(unsigned node) {
  can::Frame f;
  f.id = protocol::kTpdo1Base + node;
  f.length = 1;
  f.data[0] = 0x01;
  return f;
}

can::Frame pump_frame(unsigned node, std::uint16_t millivolts) {
  can::Frame f;
  f.id = protocol::kRpdo2Base + node;
  f.length = 2;
  f.data[0] = static_cast<std::uint8_t>(millivolts & 0xFFU);
  f.data[1] = static_cast<std::uint8_t>(millivolts >> 8U);
  return f;
}

bool has_warning_containing(const std::vector<LogEvent>& log, const std::string& text) {
  return std::any_of(log.begin(), log.end(), [&](const LogEvent& e) {
    return e.warning && e.message.find(text) != std::string::npos;
  });
}

// A tank on explicit signals with a run-enable (`run_enable`: its signal under signals) and a
// drive fault contact at bit 7 of the switch frame.
DaemonConfig driven_tank(const std::string& run_enable) {
  return parse_daemon_config(
      "interface: can0\nloops:\n  - {name: tank, signals: {lower: {id: 0x181}, upper: {id: "
      "0x181, start_bit: 1}, pump: {id: 0x301, length: 16, factor: 0.001}, run_enable: " +
          run_enable + ", drive_fault: {id: 0x181, start_bit: 7}}}\n",
      "abcd.yaml");
}

std::optional<can::Frame> last_with_id(const std::vector<can::Frame>& frames, std::uint32_t id) {
  std::optional<can::Frame> found;
  for (const can::Frame& f : frames) {
    if (f.id == id) found = f;
  }
  return found;
}

TEST(LoopSet, TheRunEnableFollowsThePumpInItsOwnFrameAndATripStopsBoth) {
  LoopSet service(driven_tank("{id: 0x201, start_bit: 2}"));
  service.start(0.0);
  service.clear_outgoing();
  can::Frame empty = in_band(1);
  empty.data[0] = 0x00;
  service.on_frame(0.1, empty);
  auto sent = service.outgoing();
  auto pump = last_with_id(sent, 0x301);
  auto enable = last_with_id(sent, 0x201);
  ASSERT_TRUE(pump && enable);
  EXPECT_EQ(pump->data[0] | pump->data[1] << 8U, 10000);
  EXPECT_EQ(enable->length, 1);
  EXPECT_EQ(enable->data[0], 0x04);
  service.clear_outgoing();
  can::Frame tripped = empty;
  tripped.data[0] = 0x80;
  service.on_frame(0.2, tripped);
  sent = service.outgoing();
  pump = last_with_id(sent, 0x301);
  enable = last_with_id(sent, 0x201);
  const auto alarm = last_with_id(sent, frames::kAlarmBase);
  ASSERT_TRUE(pump && enable && alarm);
  EXPECT_EQ(pump->data[0] | pump->data[1] << 8U, 0);
  EXPECT_EQ(enable->data[0], 0x00);
  EXPECT_EQ(alarm->length, 3);
  EXPECT_EQ(alarm->data[2], protocol::drive::kFaultInput | protocol::drive::kTripped);
  EXPECT_NE(service.loop(0).faults() & fault::kNoProgress, 0);
  EXPECT_NE(service.status_line().find("drive_tripped"), std::string::npos);
}

TEST(LoopSet, ARunEnableWithThePumpsIdentifierGoesInThePumpFrame) {
  LoopSet service(driven_tank("{id: 0x301, start_bit: 16}"));
  service.start(0.0);
  service.clear_outgoing();
  can::Frame empty = in_band(1);
  empty.data[0] = 0x00;
  service.on_frame(0.1, empty);
  const auto& sent = service.outgoing();
  EXPECT_FALSE(last_with_id(sent, 0x201));
  const auto pump = last_with_id(sent, 0x301);
  ASSERT_TRUE(pump);
  EXPECT_EQ(pump->length, 3);
  EXPECT_EQ(pump->data[0] | pump->data[1] << 8U, 10000);
  EXPECT_EQ(pump->data[2], 0x01);
  EXPECT_EQ(service.safe_frames().size(), 1U);
  EXPECT_EQ(service.safe_frames()[0].data[2], 0x00) << "at a stop: safe_output 0, not enabled";
}

// Two events before the frames are taken (a pump frame that found the interface gone): the
// first one's reports say what it left, not what the second one did.
TEST(LoopSet, EachEventsReportsSayWhatThatEventLeft) {
  const DaemonConfig config = two_loops();
  LoopSet service(config);
  LoopState warm;
  warm.fingerprint = plant_fingerprint(config.loops[0]);
  warm.model.mu_star = 5.0;
  warm.model.delta_star = 2.0;
  warm.model.time_constant = 30.0;
  service.start(0.0, {{"tank", warm}});
  for (int i = 1; i <= 50; ++i) service.on_frame(0.1 * i, in_band(1));
  (void)service.take_log();
  service.clear_outgoing();
  ASSERT_EQ(service.loop(0).status().phase, StatusPhase::kConstant);

  can::Frame above = in_band(1);
  above.data[0] = 0x03;  // the level reached the upper switch
  service.on_frame(5.1, above);
  const StatusPhase after_switch = service.loop(0).status().phase;
  ASSERT_NE(after_switch, StatusPhase::kConstant);
  service.on_interface(5.1, false);
  ASSERT_NE(service.loop(0).faults() & fault::kBus, 0);
  // The switch frame's AbcdStatus: the phase it left, and no bus fault yet.
  const auto out = service.outgoing();
  const auto status = std::find_if(out.begin(), out.end(), [](const can::Frame& f) {
    return f.extended && f.id == protocol::kStatusBase + 0;
  });
  ASSERT_NE(status, out.end());
  EXPECT_EQ(can::decode(frames::status_phase(0), status->payload()),
            static_cast<double>(after_switch));
  const auto faults = can::decode(frames::status_faults(0), status->payload());
  ASSERT_TRUE(faults.has_value());
  EXPECT_EQ(static_cast<unsigned>(*faults) & fault::kBus, 0U);
}

TEST(LoopSet, ReadsItsOwnOutputIdentifiersToNoticeASecondController) {
  LoopSet service(two_loops());
  const auto filters = service.filters();
  const auto reads = [&filters](std::uint32_t id, bool extended) {
    return std::any_of(filters.begin(), filters.end(),
                       [&](const can::Filter& f) { return f.id == id && f.extended == extended; });
  };
  EXPECT_TRUE(reads(protocol::kRpdo2Base + 1, false));
  EXPECT_TRUE(reads(protocol::kRpdo2Base + 2, false));
  EXPECT_TRUE(reads(protocol::kStatusBase + 0, true));
  EXPECT_TRUE(reads(protocol::kStatusBase + 1, true));
}

TEST(LoopSet, AnotherNodeSendingALoopsPumpFrameIsASecondControllerFaultOfThatLoopOnly) {
  LoopSet service(two_loops());
  service.start(0.0);
  for (unsigned node : {1U, 2U}) service.on_frame(0.05, in_band(node));
  (void)service.take_log();
  const double before = service.loop(0).output();

  service.on_frame(0.1, pump_frame(1, 10000));
  const Loop& tank = service.loop(0);
  const Loop& sump = service.loop(1);
  EXPECT_NE(tank.faults() & fault::kSecondController, 0);
  EXPECT_EQ(sump.faults() & fault::kSecondController, 0);
  EXPECT_EQ(tank.output(), before);  // the other controller's value is not taken up
  EXPECT_EQ(service.rejected_frames(), 0U);
  const auto log = service.take_log();
  EXPECT_TRUE(has_warning_containing(log, "this loop's PumpSetpoint (0x301)"));
  EXPECT_NE(service.status_line().find("FAULT"), std::string::npos);

  // The fault shows in the loop's own AbcdStatus frame.
  service.clear_outgoing();
  service.on_tick(1.2);
  const auto out = service.outgoing();
  const auto status = std::find_if(out.begin(), out.end(), [](const can::Frame& f) {
    return f.extended && f.id == protocol::kStatusBase + 0;
  });
  ASSERT_NE(status, out.end());
  const auto faults = can::decode(frames::status_faults(0), status->payload());
  ASSERT_TRUE(faults.has_value());
  EXPECT_NE(static_cast<unsigned>(*faults) & fault::kSecondController, 0U);
}

TEST(LoopSet, AnotherNodeSendingALoopsStatusFrameIsASecondControllerToo) {
  LoopSet service(two_loops());
  service.start(0.0);
  can::Frame status;
  status.id = protocol::kStatusBase + 1;
  status.extended = true;
  status.length = 8;
  service.on_frame(0.1, status);
  EXPECT_EQ(service.loop(0).faults() & fault::kSecondController, 0);
  EXPECT_NE(service.loop(1).faults() & fault::kSecondController, 0);
  EXPECT_TRUE(has_warning_containing(service.take_log(), "AbcdStatus"));
}

TEST(LoopSet, SecondControllerFaultClearsOnceItsFramesStop) {
  LoopSet service(two_loops());
  service.start(0.0);
  service.on_frame(0.1, pump_frame(1, 5000));
  service.on_frame(1.0, pump_frame(1, 5000));
  service.on_tick(1.0 + kSecondControllerQuiet - 0.1);
  EXPECT_NE(service.loop(0).faults() & fault::kSecondController, 0);
  (void)service.take_log();
  service.on_tick(1.0 + kSecondControllerQuiet + 0.1);
  EXPECT_EQ(service.loop(0).faults() & fault::kSecondController, 0);
  const auto log = service.take_log();
  EXPECT_TRUE(std::any_of(log.begin(), log.end(), [](const LogEvent& e) {
    return e.message.find("cleared: the other controller") != std::string::npos;
  }));
}

TEST(LoopSet, AWriteThatFailedBeforeAReloadIsStillOwedAfterIt) {
  LoopSet before(two_loops());
  before.start(0.0);
  ASSERT_FALSE(before.learned_changed());
  before.mark_unsaved();
  LoopSet after(two_loops());
  after.take_over(before, 1.0);
  EXPECT_TRUE(after.learned_changed());
}

// A float diagnosis latched before a reload that changed the loop's settings stays latched,
// and a reload that changed the diagnosis settings still tells the bus that it is cleared.
TEST(LoopSet, AReloadKeepsTheLatchedDiagnosisOrSendsItsClearing) {
  // The last AbcdAlarm.Diagnosis of loop 0 queued since the last call.
  const auto diagnosis_sent = [](LoopSet& service) -> std::optional<double> {
    std::optional<double> last;
    for (const can::Frame& f : service.outgoing()) {
      if (frames::diagnosis(0).matches(f)) last = can::decode(frames::diagnosis(0), f.payload());
    }
    service.clear_outgoing();
    return last;
  };
  LoopSet before(two_loops());
  before.start(0.0);
  can::Frame impossible = in_band(1);
  impossible.data[0] = 0x02;  // upper wet, lower dry
  before.on_frame(0.1, impossible);
  before.on_tick(1.5);
  ASSERT_EQ(diagnosis_sent(before), protocol::diagnosis::kSwitchOrder);

  LoopSet same_diagnosis(parse_daemon_config(
      "interface: can0\nloops:\n  - {name: tank, node_id: 1, flows: {pump_power_kw: 3}}\n"
      "  - {name: sump, node_id: 2}\n",
      "abcd.yaml"));
  same_diagnosis.take_over(before, 2.0);
  EXPECT_EQ(same_diagnosis.loop(0).status().diagnosis, protocol::diagnosis::kSwitchOrder);

  LoopSet other_diagnosis(parse_daemon_config(
      "interface: can0\nloops:\n  - {name: tank, node_id: 1, diagnosis: {chatter_changes: 5}}"
      "\n  - {name: sump, node_id: 2}\n",
      "abcd.yaml"));
  other_diagnosis.take_over(before, 2.0);
  other_diagnosis.on_frame(2.1, in_band(1));
  other_diagnosis.on_tick(3.5);
  EXPECT_EQ(diagnosis_sent(other_diagnosis), 0.0) << "the clearing, once";
  other_diagnosis.on_tick(5.5);
  EXPECT_FALSE(diagnosis_sent(other_diagnosis));
}

TEST(LoopSet, EachStartDrawsItsOwnRestartDelayWithinTheConfiguredOne) {
  const auto config = parse_daemon_config(
      "interface: can0\nloops:\n  - {name: pit, node_id: 1, duty: empty, safe_output: 4, "
      "pump_protection: {restart_delay_s: 30}}\n",
      "abcd.yaml");
  std::set<std::string> waits;
  for (const std::uint64_t seed : {1U, 2U, 3U}) {
    LoopSet service(config);
    service.set_restart_seed(seed);
    service.start(0.0);
    EXPECT_EQ(service.loop(0).output(), 0.0) << "the safe output waits too";
    for (const LogEvent& e : service.take_log()) {
      if (e.message.find("first start waits") == std::string::npos) continue;
      const double wait = std::stod(e.message.substr(e.message.find("waits ") + 6));
      EXPECT_GE(wait, 0.0);
      EXPECT_LE(wait, 30.0);
      waits.insert(e.message);
    }
  }
  EXPECT_EQ(waits.size(), 3U) << "three starts, three draws";
}

}  // namespace
}  // namespace abcd::daemon
