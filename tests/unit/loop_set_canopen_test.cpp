// LoopSet as the NMT master of its loops' CiA 401 modules, in simulated time against
// canopen::Cia401Device peers that start as they come out of their box: pre-operational,
// TPDO1 on change only, no heartbeat, no deadline.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <utility>

#include "abcd/canopen/cia401_device.hpp"
#include "abcd/canopen/protocol.hpp"
#include "abcd/daemon/loop_set.hpp"
#include "abcd/plant/plant.hpp"
#include "abcd/plant/station.hpp"
#include "canopen_frames.hpp"

namespace abcd::daemon {
namespace {

using canopen::Cia401Device;
using canopen::NmtState;
using canopen::NodeState;

// A bus of one LoopSet and its modules; every frame sent reaches every other party at once.
class Bus {
 public:
  explicit Bus(const std::string& yaml, std::initializer_list<canopen::NodeId> nodes)
      : set_(std::make_unique<LoopSet>(parse_daemon_config(yaml, "abcd.yaml"))) {
    for (const canopen::NodeId node : nodes) {
      devices_.emplace_back(canopen::Cia401Options{node});
      devices_.back().power_on(0.0);
    }
  }

  // The daemon starts, with the level between the switches.
  void start(std::uint8_t inputs = canopen::cia401_input::kLowerSwitch,
             const std::map<std::string, LoopState>& warm = {}) {
    for (auto& device : devices_) device.set_digital_inputs(0.0, inputs);
    set_->start(0.0, warm);
    settle();
  }

  // Runs to `end` in steps of 10 ms.
  void run_until(Seconds end) {
    while (t_ + 0.01 <= end + 1e-9) {
      t_ += 0.01;
      if (each_step) each_step(t_);
      for (auto& device : devices_) {
        if (device.next_wakeup() <= t_) device.on_timer(t_);
      }
      if (set_->next_wakeup() <= t_) set_->on_tick(t_);
      settle();
    }
  }

  // Moves frames between the parties until none is left.
  void settle() {
    for (int round = 0; round < 100; ++round) {
      std::vector<can::Frame> from_set;
      set_->take_outgoing(from_set);
      std::vector<can::Frame> from_devices;
      for (auto& device : devices_) {
        for (const can::Frame& f : device.take_outgoing()) from_devices.push_back(f);
      }
      for (auto& e : set_->take_log()) log_.push_back(std::move(e));
      if (from_set.empty() && from_devices.empty()) return;
      to_devices(from_set);
      to_set(from_devices);
    }
    FAIL() << "frames kept moving";
  }

  void to_devices(const std::vector<can::Frame>& frames) {
    for (const can::Frame& f : frames) {
      sent_.push_back({t_, f});
      if (cut_ || (intercept && intercept(f))) continue;
      for (auto& device : devices_) device.on_frame(t_, f);
    }
  }

  void to_set(const std::vector<can::Frame>& frames) {
    for (const can::Frame& f : frames) {
      from_devices_.push_back({t_, f});
      if (lost_on_the_way && lost_on_the_way(f)) continue;
      set_->on_frame(t_, f);
    }
  }

  // Called at every step before the parties' timers: a plant behind the module.
  std::function<void(Seconds)> each_step;
  // The daemon's frames stop reaching the modules (a slow write, a cable) while true.
  void cut(bool cut) { cut_ = cut; }
  // Takes a frame of the daemon before the modules see it; true: the modules do not.
  std::function<bool(const can::Frame&)> intercept;
  // True for a module's frame that does not reach the daemon.
  std::function<bool(const can::Frame&)> lost_on_the_way;
  // Puts a frame on the bus as a module would.
  void inject(const can::Frame& f) {
    from_devices_.push_back({t_, f});
    set_->on_frame(t_, f);
    settle();
  }

  [[nodiscard]] bool logged(const std::string& text) const {
    return std::any_of(log_.begin(), log_.end(), [&](const LogEvent& e) {
      return e.message.find(text) != std::string::npos;
    });
  }
  struct Timed {
    Seconds t;
    can::Frame frame;
  };
  [[nodiscard]] std::vector<Timed> sent_with_id(std::uint32_t id, Seconds from = 0.0) const {
    std::vector<Timed> out;
    for (const Timed& s : sent_) {
      if (s.frame.id == id && !s.frame.extended && s.t >= from) out.push_back(s);
    }
    return out;
  }

  LoopSet& set() { return *set_; }
  // A reload (SIGHUP) to `yaml`: a new set takes over from the running one.
  void reload(const std::string& yaml) {
    auto next = std::make_unique<LoopSet>(parse_daemon_config(yaml, "abcd.yaml"));
    next->take_over(*set_, t_);
    set_ = std::move(next);
    settle();
  }
  Cia401Device& device(std::size_t i = 0) { return devices_[i]; }
  [[nodiscard]] Seconds now() const { return t_; }
  [[nodiscard]] const std::vector<LogEvent>& log() const { return log_; }
  [[nodiscard]] const std::vector<Timed>& from_devices() const { return from_devices_; }

 private:
  std::unique_ptr<LoopSet> set_;
  std::deque<Cia401Device> devices_;
  Seconds t_ = 0.0;
  bool cut_ = false;
  std::vector<LogEvent> log_;
  std::vector<Timed> sent_;
  std::vector<Timed> from_devices_;
};

// The module answers a write of TPDO1's event timer (0x1800 sub 5) with abort 0x06090030
// (value out of range), as a module without one does.
void refuse_event_timer(Bus& bus) {
  bus.intercept = [&bus](const can::Frame& f) {
    const bool event_timer_write = f.id == 0x601 && f.data[0] == 0x2B && f.data[1] == 0x00 &&
                                   f.data[2] == 0x18 && f.data[3] == 0x05;
    if (!event_timer_write) return false;
    bus.inject(can::Frame{
        0x581, false, false, false, 8, {0x80, 0x00, 0x18, 0x05, 0x30, 0x00, 0x09, 0x06}});
    return true;
  };
}

const std::string kOneTank = "interface: can0\nloops:\n  - name: tank\n    node_id: 1\n";

std::int64_t object(const Cia401Device& device, std::uint16_t index, std::uint8_t subindex) {
  const auto* entry = device.dictionary().find(index, subindex);
  return entry != nullptr ? entry->value : -1;
}

TEST(LoopSetCanopen, BringsUpAModuleFreshFromItsBoxAndReadsItsInputsFirst) {
  Bus bus(kOneTank, {1});
  bus.start();  // the inputs were set before abcd asked: no TPDO tells them
  bus.run_until(1.0);
  EXPECT_EQ(bus.device().state(), NmtState::kOperational);
  EXPECT_EQ(bus.set().node(0).state(), NodeState::kOperational);
  EXPECT_EQ(object(bus.device(), 0x1800, 5), 100);  // the switches repeat every 100 ms
  EXPECT_EQ(object(bus.device(), 0x1800, 2), 0xFF);
  EXPECT_EQ(object(bus.device(), 0x1401, 5), 500);  // the pump frame's deadline
  EXPECT_EQ(object(bus.device(), 0x1029, 1), 0);
  EXPECT_EQ(object(bus.device(), 0x6443, 1), 1);
  EXPECT_EQ(object(bus.device(), 0x6444, 1), 0);  // safe_output 0
  EXPECT_EQ(object(bus.device(), 0x1017, 0), 100);
  EXPECT_EQ(bus.device().saves(), 0U);  // nothing stored: no flash worn
  EXPECT_TRUE(bus.logged("inputs 0x6000 sub 1 = 0x01"));
  const LoopStatus s = bus.set().loop(0).status();
  EXPECT_EQ(s.faults & (fault::kSwitchTimeout | fault::kNode), 0) << int(s.faults);
  EXPECT_NE(s.phase, StatusPhase::kFailSafe);
  // The pump frame carries the module's whole RPDO2 mapping, and the module applies it.
  const auto pumps = bus.sent_with_id(0x301, 0.5);
  ASSERT_FALSE(pumps.empty());
  for (const auto& p : pumps) EXPECT_EQ(p.frame.length, 8);
  EXPECT_EQ(bus.device().analog_output(0),
            static_cast<std::int16_t>(std::lround(bus.set().loop(0).output() * 1000.0)));
  EXPECT_EQ(bus.device().error_register(), 0);  // no PDO length error, no deadline missed
}

TEST(LoopSetCanopen, AModuleThatRebootsIsOperationalAgainWithinASecondAndTheLoopKeepsItsPhase) {
  Bus bus(kOneTank, {1});
  LoopState learned;
  learned.model.mu_star = 5.0;
  learned.model.delta_star = 2.0;
  learned.model.time_constant = 30.0;
  bus.start(canopen::cia401_input::kLowerSwitch, {{"tank", learned}});
  bus.run_until(1.0);
  ASSERT_EQ(bus.device().state(), NmtState::kOperational);
  ASSERT_EQ(bus.set().loop(0).status().phase, StatusPhase::kConstant);
  const std::uint64_t cycles = bus.set().loop(0).controller().completed_cycles();
  const StatusPhase phase = bus.set().loop(0).status().phase;

  bus.device().power_on(bus.now());  // a power blip
  const Seconds blip = bus.now();
  EXPECT_EQ(bus.device().state(), NmtState::kPreOperational);
  while (bus.now() < blip + 2.0 && bus.device().state() != NmtState::kOperational) {
    bus.run_until(bus.now() + 0.01);
  }
  EXPECT_EQ(bus.device().state(), NmtState::kOperational);
  EXPECT_LT(bus.now() - blip, 0.5);
  EXPECT_EQ(object(bus.device(), 0x1800, 5), 100);  // configured again
  bus.run_until(bus.now() + 1.0);
  EXPECT_EQ(bus.set().loop(0).status().phase, phase);
  EXPECT_EQ(bus.set().loop(0).controller().completed_cycles(), cycles);
  EXPECT_EQ(bus.set().loop(0).faults() & fault::kNode, 0);
  EXPECT_TRUE(bus.logged("boot-up"));
}

TEST(LoopSetCanopen, AMissedDeadlineIsAnEmcyInTheLogAndTheNodeIsBroughtBack) {
  Bus bus(kOneTank, {1});
  bus.start();
  bus.run_until(1.0);
  ASSERT_EQ(bus.device().state(), NmtState::kOperational);
  bus.cut(true);
  bus.run_until(1.7);  // past the 500 ms deadline: EMCY, fault value, pre-operational
  EXPECT_EQ(bus.device().state(), NmtState::kPreOperational);
  EXPECT_TRUE(bus.logged("EMCY 0x8250"));
  EXPECT_TRUE(bus.logged("later than its RPDO deadline"));
  EXPECT_NE(bus.set().loop(0).faults() & fault::kNodeError, 0);
  bus.cut(false);
  // Its boot ran into the cut: the SDO timed out, and the retry comes after 1 s.
  bus.run_until(4.5);
  EXPECT_EQ(bus.device().state(), NmtState::kOperational);
  EXPECT_EQ(bus.set().node(0).state(), NodeState::kOperational);
  // The next RPDO after the error resets it (EMCY 0000), which clears the fault.
  EXPECT_EQ(bus.set().loop(0).faults() & (fault::kNodeError | fault::kNode), 0);
}

TEST(LoopSetCanopen, ObjectsTheModuleRefusesAreReportedWithTheirAbortCodeAndTheLoopGoesOn) {
  Bus bus(kOneTank +
              "    canopen:\n      writes:\n"
              "        - {index: 0x1000, subindex: 0, type: u32, value: 1}\n"
              "        - {index: 0x2000, subindex: 1, type: u8, value: 1, name: vendor}\n",
          {1});
  bus.start();
  bus.run_until(1.0);
  EXPECT_TRUE(bus.logged("0x06010002"));  // read only
  EXPECT_TRUE(bus.logged("0x06020000"));  // no such object
  EXPECT_TRUE(bus.logged("2 objects refused"));
  EXPECT_EQ(bus.device().state(), NmtState::kOperational);
  EXPECT_EQ(bus.set().loop(0).faults() & (fault::kSwitchTimeout | fault::kNode), 0);
}

TEST(LoopSetCanopen, AModuleOfAnotherVendorIsLeftAloneAndStaysAFault) {
  Bus bus(kOneTank + "    canopen: {vendor_id: 0x12E}\n", {1});
  bus.start();
  bus.run_until(1.0);
  EXPECT_TRUE(bus.set().node(0).rejected());
  EXPECT_EQ(bus.device().state(), NmtState::kPreOperational);
  EXPECT_TRUE(bus.sent_with_id(0x000).empty());  // never started
  // Started by someone else, it reports operational: still not the module configured.
  bus.inject(can::Frame{0x000, false, false, false, 2, {0x01, 0x01}});
  bus.device().on_frame(bus.now(), can::Frame{0x000, false, false, false, 2, {0x01, 0x01}});
  bus.run_until(2.0);
  EXPECT_EQ(bus.device().state(), NmtState::kOperational);
  EXPECT_NE(bus.set().loop(0).faults() & fault::kNode, 0);
}

TEST(LoopSetCanopen, AnErrorClearsWithTheNodesRebootAndAnEventTimerRefusedOnceIsAskedAgain) {
  Bus bus(kOneTank, {1});
  refuse_event_timer(bus);
  bus.start();
  bus.run_until(1.0);
  bus.cut(true);
  bus.run_until(1.7);  // the deadline: EMCY 0x8250, an error the node holds
  EXPECT_NE(bus.set().loop(0).faults() & fault::kNodeError, 0);
  bus.cut(false);
  bus.intercept = {};
  bus.device().power_on(bus.now());  // a new module, or the old one after a power blip
  bus.run_until(bus.now() + 1.0);
  EXPECT_EQ(bus.device().state(), NmtState::kOperational);
  EXPECT_EQ(object(bus.device(), 0x1800, 5), 100);
  EXPECT_EQ(bus.set().loop(0).faults() & fault::kNodeError, 0);
  // Its TPDO1 stops reaching abcd while it beats: now that the event timer is in force, that
  // is a switch timeout, not "nothing changed".
  bus.lost_on_the_way = [](const can::Frame& f) { return f.id == 0x181; };
  bus.run_until(bus.now() + 1.0);
  EXPECT_EQ(bus.set().node(0).state(), NodeState::kOperational);
  EXPECT_NE(bus.set().loop(0).faults() & fault::kSwitchTimeout, 0);
}

TEST(LoopSetCanopen, TwoLoopsOnOneModulesTwoOutputsShareOneEightByteFrame) {
  Bus bus(
      "interface: can0\nloops:\n"
      "  - {name: a, node_id: 1, safe_output: 1}\n"
      "  - name: b\n    node_id: 1\n    safe_output: 2\n    canopen: {analog_output: 2}\n",
      {1});
  bus.start();
  bus.run_until(1.0);
  EXPECT_EQ(bus.set().node_count(), 1U);
  EXPECT_EQ(object(bus.device(), 0x6444, 1), 1000);  // each channel's own error value
  EXPECT_EQ(object(bus.device(), 0x6444, 2), 2000);
  const auto pumps = bus.sent_with_id(0x301, 0.5);
  ASSERT_GT(pumps.size(), 3U);
  // One frame per period for both loops, not one each.
  EXPECT_LT(pumps.size(), 8U);
  for (const auto& p : pumps) EXPECT_EQ(p.frame.length, 8);
  const auto raw = [](double v) { return static_cast<std::int16_t>(std::lround(v * 1000.0)); };
  EXPECT_EQ(bus.device().analog_output(0), raw(bus.set().loop(0).output()));
  EXPECT_EQ(bus.device().analog_output(1), raw(bus.set().loop(1).output()));
  EXPECT_EQ(bus.device().error_register(), 0);
  const auto safe = bus.set().safe_frames();
  ASSERT_EQ(safe.size(), 1U);
  EXPECT_EQ(safe[0].length, 8);
  EXPECT_EQ(safe[0].data[0] | (safe[0].data[1] << 8U), 1000);
  EXPECT_EQ(safe[0].data[2] | (safe[0].data[3] << 8U), 2000);
}

// 10 ms of a two-pump pit with pumps P1 and P2 at these outputs; the control floats (with
// 5 mm of hysteresis) as the module's input bits.
std::uint8_t pit_step(plant::StationPlant& pit, SwitchState& state, double p1, double p2) {
  pit.set_running((p1 > 0.0 ? 1U : 0U) | (p2 > 0.0 ? 2U : 0U));
  pit.advance(0.01, std::max(p1, p2));
  const double y = pit.level();
  if (!state.lower && y > 220.0) state.lower = true;
  if (state.lower && y < 215.0) state.lower = false;
  if (!state.upper && y > 250.0) state.upper = true;
  if (state.upper && y < 245.0) state.upper = false;
  return static_cast<std::uint8_t>((state.lower ? canopen::cia401_input::kLowerSwitch : 0U) |
                                   (state.upper ? canopen::cia401_input::kUpperSwitch : 0U));
}

// A lift-station pit with two pumps on one module's analog outputs 1 and 2, each pump's fault
// contact on an input bit (6 and 7).
const std::string kStationPit =
    "interface: can0\nloops:\n  - name: pit\n    node_id: 1\n    duty: empty\n"
    "    safe_output: 3\n    station:\n      alternation: none\n      pumps:\n"
    "        - {name: P1, fault: {bit: 6}}\n        - {name: P2, fault: {bit: 7}}\n";

// A stored entry whose model is not used (too old, another plant) started the station with
// new pumps: run hours, starts and energy counted from zero and a latched fault was gone. The
// pumps are the same pumps: their counters, latched faults and duty go on, what they learned
// of the old model does not.
TEST(LoopSetCanopen, AStationStartingColdKeepsItsPumpsCountersLatchedFaultsAndDuty) {
  LoopSet set(parse_daemon_config(kStationPit, "abcd.yaml"));
  LoopState stored;
  stored.model.mu_star = 4.0;
  stored.model.crossing_effort = 6000.0;
  control::PumpRecord p1;
  p1.scale = 6000.0;
  p1.integrating = true;
  p1.dead_input = 1.5;
  p1.faulted = true;
  p1.starts = 41;
  p1.run_time = 7200.0;
  p1.full_speed_equivalent = 3000.0;
  control::PumpRecord p2 = p1;
  p2.faulted = false;
  p2.starts = 40;
  stored.pumps = {{"P1", p1, false}, {"P2", p2, true}};
  set.start(0.0, {}, {{"pit", stored}});
  const Loop& loop = set.loop(0);
  ASSERT_NE(loop.station(), nullptr);
  EXPECT_EQ(loop.station()->duty_pump(), 1U);
  const auto& pumps = loop.station()->pumps();
  EXPECT_TRUE(pumps[0].faulted);
  EXPECT_EQ(pumps[0].starts, 41U);
  EXPECT_EQ(pumps[1].starts, 41U) << "40 kept, and the duty pump's start at the safe output";
  EXPECT_EQ(pumps[0].run_time, 7200.0);
  EXPECT_EQ(pumps[1].full_speed_equivalent, 3000.0);
  EXPECT_FALSE(pumps[0].scale) << "of a model that is not used";
  EXPECT_FALSE(pumps[1].scale);
  EXPECT_EQ(pumps[1].dead_input, 0.0);
  EXPECT_FALSE(loop.learned_model());
}

TEST(LoopSetCanopen, AStationDrivesTheDutyPumpsOutputAndFailsOverOnItsFaultContact) {
  Bus bus(kStationPit, {1});
  plant::StationPlant pit(
      std::make_unique<plant::FirstOrderPlant>(5.0, 8.09, 265.0, 255.0, Duty::kEmpty),
      {{"P1", 1.0, 0.0}, {"P2", 1.0, 0.0}}, 10.0);
  std::uint8_t faults = 0;
  bus.each_step = [&, state = SwitchState{true, false}](Seconds t) mutable {
    const double p1 = bus.device().analog_output(0) / 1000.0;
    const double p2 = bus.device().analog_output(1) / 1000.0;
    bus.device().set_digital_inputs(
        t, static_cast<std::uint8_t>(faults | pit_step(pit, state, p1, p2)));
  };
  bus.start();
  bus.run_until(400.0);
  const Loop& loop = bus.set().loop(0);
  ASSERT_NE(loop.station(), nullptr);
  EXPECT_EQ(loop.controller().phase(), control::Phase::kConstant);
  const auto raw = [](double v) { return static_cast<std::int16_t>(std::lround(v * 1000.0)); };
  EXPECT_EQ(bus.device().analog_output(0), raw(loop.output()));
  EXPECT_GT(bus.device().analog_output(0), 0);
  EXPECT_EQ(bus.device().analog_output(1), 0);
  // Without abcd, the first pump holds the level at the safe output and the other stands.
  EXPECT_EQ(object(bus.device(), 0x6444, 1), 3000);
  EXPECT_EQ(object(bus.device(), 0x6444, 2), 0);

  faults = 0x40;  // P1's drive trips
  bus.run_until(400.5);
  EXPECT_EQ(loop.station()->duty_pump(), 1U);
  EXPECT_EQ(bus.device().analog_output(0), 0);
  EXPECT_EQ(bus.device().analog_output(1), raw(loop.output()));
  EXPECT_TRUE(bus.logged("pump P1 faulted")) << "the journal names the pump";
  // Without abcd now, the duty pump holds the level and the tripped one stands still.
  EXPECT_EQ(object(bus.device(), 0x6444, 1), 0);
  EXPECT_EQ(object(bus.device(), 0x6444, 2), 3000);
  faults = 0;  // the contact opens again: latched until clear-fault
  bus.run_until(1000.0);
  EXPECT_TRUE(loop.station()->pumps()[0].faulted);
  EXPECT_EQ(bus.device().analog_output(0), 0);
  EXPECT_GT(pit.level(), 215.0);
  EXPECT_LT(pit.level(), 250.0);
  // A stop gives the duty pump the safe output, the others nothing.
  const auto safe = bus.set().safe_frames();
  ASSERT_EQ(safe.size(), 1U);
  EXPECT_EQ(safe[0].data[0] | (safe[0].data[1] << 8U), 0);
  EXPECT_EQ(safe[0].data[2] | (safe[0].data[3] << 8U), 3000);
}

// The pit's second pump on a module of its own (node 2), its fault contact on that
// module's input bit 7.
const std::string kTwoModulePit =
    "interface: can0\nloops:\n  - name: pit\n    node_id: 1\n    duty: empty\n"
    "    safe_output: 3\n    station:\n      alternation: none\n      pumps:\n"
    "        - {name: P1, fault: {bit: 6}}\n        - {name: P2, node: 2, fault: {bit: 7}}\n";

// kTwoModulePit's pit: P1 on node 1's first output, P2 on node 2's, the switches and P1's
// contact (bit 6, `p1_contact`) on node 1's inputs.
struct TwoModulePit {
  plant::StationPlant plant{
      std::make_unique<plant::FirstOrderPlant>(5.0, 8.09, 265.0, 255.0, Duty::kEmpty),
      {{"P1", 1.0, 0.0}, {"P2", 1.0, 0.0}},
      10.0};
  std::uint8_t p1_contact = 0;
  // Drives the pit from the bus's steps and starts the bus, P2's contact closed.
  void start(Bus& bus) {
    drive(bus);
    bus.start();
    bus.device(1).set_digital_inputs(0.0, 0);
  }
  void drive(Bus& bus) {
    bus.each_step = [this, &bus, state = SwitchState{true, false}](Seconds t) mutable {
      const double p1 = bus.device(0).analog_output(0) / 1000.0;
      const double p2 = bus.device(1).analog_output(0) / 1000.0;
      bus.device(0).set_digital_inputs(
          t, static_cast<std::uint8_t>(p1_contact | pit_step(plant, state, p1, p2)));
    };
  }
};

can::Frame clear_fault_command() {
  can::Frame f;
  f.id = frames::command(0).id;
  f.extended = true;
  f.length = protocol::kAbcdCommand.length;
  can::encode(frames::command(0), static_cast<double>(Command::kClearFault), f.data);
  return f;
}

TEST(LoopSetCanopen, AStationPumpOnAModuleOfItsOwnFailsOverWhenThatModuleIsGone) {
  Bus bus(kTwoModulePit, {1, 2});
  TwoModulePit pit;
  std::uint8_t& p1_contact = pit.p1_contact;
  pit.start(bus);
  bus.run_until(400.0);
  const Loop& loop = bus.set().loop(0);
  ASSERT_NE(loop.station(), nullptr);
  EXPECT_EQ(bus.set().node_count(), 2U);
  EXPECT_EQ(bus.device(1).state(), NmtState::kOperational) << "abcd brought P2's module up too";
  EXPECT_EQ(loop.controller().phase(), control::Phase::kConstant);
  EXPECT_GT(bus.device(0).analog_output(0), 0);
  EXPECT_EQ(bus.device(1).analog_output(0), 0);
  EXPECT_EQ(object(bus.device(0), 0x6444, 1), 3000);
  EXPECT_EQ(object(bus.device(1), 0x6444, 1), 0) << "P2 stands still without abcd";

  p1_contact = 0x40;  // P1 trips: P2, on the other module, takes the duty
  bus.run_until(400.5);
  p1_contact = 0;
  const auto raw = [](double v) { return static_cast<std::int16_t>(std::lround(v * 1000.0)); };
  EXPECT_EQ(loop.station()->duty_pump(), 1U);
  EXPECT_EQ(bus.device(0).analog_output(0), 0);
  EXPECT_EQ(bus.device(1).analog_output(0), raw(loop.output()));
  EXPECT_EQ(object(bus.device(0), 0x6444, 1), 0);
  EXPECT_EQ(object(bus.device(1), 0x6444, 1), 3000) << "P2's module holds the level without abcd";
  bus.run_until(401.0);  // the contact is open again
  bus.inject(clear_fault_command());
  EXPECT_FALSE(loop.station()->pumps()[0].faulted);
  bus.run_until(600.0);

  // P2's module falls silent: its pump is out, P1 takes the duty back.
  bus.lost_on_the_way = [](const can::Frame& f) { return (f.id & 0x7FU) == 2U; };
  bus.run_until(601.5);
  EXPECT_TRUE(loop.station()->pumps()[1].faulted);
  EXPECT_EQ(loop.station()->duty_pump(), 0U);
  EXPECT_TRUE(bus.logged("pump P2 faulted (its module: node 2")) << "the journal says why";
  EXPECT_GT(bus.device(0).analog_output(0), 0);
  bus.inject(clear_fault_command());
  EXPECT_TRUE(loop.station()->pumps()[1].faulted) << "cleared while its module is still gone";
  // Back after a power cycle: configured and started again, the pump latched until
  // clear-fault, which a module still gone would not clear.
  bus.lost_on_the_way = nullptr;
  bus.device(1).power_on(bus.now());
  bus.run_until(603.0);
  EXPECT_EQ(bus.device(1).state(), NmtState::kOperational);
  EXPECT_TRUE(loop.station()->pumps()[1].faulted);
  EXPECT_EQ(bus.device(1).analog_output(0), 0);
  bus.inject(clear_fault_command());
  EXPECT_FALSE(loop.station()->pumps()[1].faulted);
  bus.run_until(900.0);
  EXPECT_GT(pit.plant.level(), 215.0);
  EXPECT_LT(pit.plant.level(), 250.0);

  // abcd's own interface down for two seconds: every module is silent, none has failed.
  bus.set().on_interface(bus.now(), false);
  bus.cut(true);
  bus.lost_on_the_way = [](const can::Frame&) { return true; };
  bus.run_until(902.0);
  bus.cut(false);
  bus.lost_on_the_way = nullptr;
  bus.set().on_interface(bus.now(), true);
  bus.run_until(905.0);
  EXPECT_FALSE(loop.station()->pumps()[1].faulted) << "the interface's outage is no pump fault";
  // One too short to lose any module: P2's module falling silent after it is still a failure.
  bus.set().on_interface(bus.now(), false);
  bus.run_until(905.05);
  bus.set().on_interface(bus.now(), true);
  bus.lost_on_the_way = [](const can::Frame& f) { return (f.id & 0x7FU) == 2U; };
  bus.run_until(907.0);
  EXPECT_TRUE(loop.station()->pumps()[1].faulted) << "lost after a short outage";
  bus.lost_on_the_way = nullptr;
  bus.run_until(910.0);
  bus.inject(clear_fault_command());
  EXPECT_FALSE(loop.station()->pumps()[1].faulted);

  // An error of P2's module itself (EMCY 0x2310, output overcurrent) faults P2 until the
  // module's error reset and a clear-fault.
  bus.inject(canopen::testing::frame(0x082, {0x10, 0x23, 0x02, 0, 0, 0, 0, 0}));
  EXPECT_TRUE(loop.station()->pumps()[1].faulted);
  EXPECT_TRUE(bus.logged("pump P2 faulted (its module: node 2: EMCY 0x2310"));
  bus.inject(clear_fault_command());
  EXPECT_TRUE(loop.station()->pumps()[1].faulted) << "its error is not reset yet";
  bus.inject(canopen::testing::frame(0x082, {0, 0, 0, 0, 0, 0, 0, 0}));
  bus.inject(clear_fault_command());
  EXPECT_FALSE(loop.station()->pumps()[1].faulted);

  // P2's contact, on its own module's inputs, trips it.
  bus.device(1).set_digital_inputs(bus.now(), 0x80);
  bus.run_until(bus.now() + 0.5);
  EXPECT_TRUE(loop.station()->pumps()[1].faulted);
}

// With safe_output: learned, the duty pump's module of its own holds the learned output as its
// error value; one it refused (busy, a full EEPROM) is written again a while later, as on the
// loop's own module.
TEST(LoopSetCanopen, AnErrorValueRefusedByTheDutyPumpsOwnModuleIsWrittenAgain) {
  std::string config = kTwoModulePit;
  config.replace(config.find("safe_output: 3"), 14, "safe_output: learned");
  Bus bus(config, {1, 2});
  TwoModulePit pit;
  std::uint8_t& p1_contact = pit.p1_contact;
  pit.start(bus);
  bus.run_until(400.0);
  const Loop& loop = bus.set().loop(0);
  ASSERT_EQ(loop.controller().phase(), control::Phase::kConstant);
  // P2's module refuses the next write of its error value once.
  int refused = 0;
  int written = 0;
  bus.intercept = [&](const can::Frame& f) {
    const bool error_value_write = f.id == 0x602 && (f.data[0] & 0xE0U) == 0x20U &&
                                   f.data[1] == 0x44 && f.data[2] == 0x64 && f.data[3] == 0x01;
    if (!error_value_write) return false;
    ++written;
    if (refused > 0) return false;
    ++refused;
    bus.inject(can::Frame{
        0x582, false, false, false, 8, {0x80, 0x44, 0x64, 0x01, 0x00, 0x00, 0x06, 0x08}});
    return true;
  };
  p1_contact = 0x40;  // P1 trips: P2 takes the duty and should hold the learned output
  bus.run_until(400.5);
  p1_contact = 0;
  ASSERT_EQ(loop.station()->duty_pump(), 1U);
  EXPECT_EQ(refused, 1);
  EXPECT_EQ(object(bus.device(1), 0x6444, 1), 0) << "refused";
  bus.run_until(470.0);
  EXPECT_GE(written, 2) << "written again";
  const auto learned = static_cast<std::int64_t>(std::lround(loop.safe_output() * 1000.0));
  EXPECT_NEAR(static_cast<double>(object(bus.device(1), 0x6444, 1)), static_cast<double>(learned),
              100.0);
  EXPECT_GT(object(bus.device(1), 0x6444, 1), 0);
}

// After a power return abcd may be up before a pump's module is: the module that has not
// answered yet keeps its pump out, but only until it is up, with no clear-fault needed. A
// module that was up and is then gone still latches its pump (the test above).
TEST(LoopSetCanopen, APumpModuleSlowerToBootThanAbcdHoldsItsPumpOutOnlyUntilItIsUp) {
  Bus bus(kTwoModulePit, {1, 2});
  TwoModulePit pit;
  bus.lost_on_the_way = [](const can::Frame& f) { return (f.id & 0x7FU) == 2U; };
  pit.start(bus);
  bus.run_until(60.0);
  const Loop& loop = bus.set().loop(0);
  ASSERT_NE(loop.station(), nullptr);
  EXPECT_TRUE(loop.station()->pumps()[1].faulted);
  EXPECT_EQ(loop.station()->duty_pump(), 0U);
  EXPECT_TRUE(bus.logged("out of the station until its module is up")) << "the journal says so";
  // Neither a restart nor a reload keeps it as a latched fault: the state says not faulted.
  ASSERT_EQ(loop.pump_states().size(), 2U);
  EXPECT_FALSE(loop.pump_states()[1].record.faulted);
  EXPECT_TRUE(loop.pump_states()[0].duty);
  EXPECT_FALSE(
      bus.logged("pump P2 faulted (its module: node 2: no answer)"
                 ": out of the station until clear-fault"));

  bus.lost_on_the_way = nullptr;
  bus.device(1).power_on(bus.now());
  bus.run_until(65.0);
  EXPECT_EQ(bus.device(1).state(), NmtState::kOperational);
  EXPECT_FALSE(loop.station()->pumps()[1].faulted) << "back without clear-fault";
  EXPECT_TRUE(bus.logged("pump P2 back in the station: its module is up"));

  // Up once, the module gone is a fault again, latched.
  bus.lost_on_the_way = [](const can::Frame& f) { return (f.id & 0x7FU) == 2U; };
  bus.run_until(67.0);
  EXPECT_TRUE(loop.station()->pumps()[1].faulted);
  bus.lost_on_the_way = nullptr;
  bus.device(1).power_on(bus.now());
  bus.run_until(70.0);
  EXPECT_EQ(bus.device(1).state(), NmtState::kOperational);
  EXPECT_TRUE(loop.station()->pumps()[1].faulted) << "latched until clear-fault";
  bus.inject(clear_fault_command());
  EXPECT_FALSE(loop.station()->pumps()[1].faulted);
}

// A reload that changes a pump module's settings gives it a new manager, which knew nothing
// of the module having been up: gone at that moment, the module held its pump out only
// "until up" and let it back without a clear-fault. The module is the same (its node-ID):
// having been up is carried over, and the pump is latched as any pump whose module went.
TEST(LoopSetCanopen, APumpModuleGoneAcrossAReloadThatChangesItsSettingsStillLatchesItsPump) {
  Bus bus(kTwoModulePit, {1, 2});
  TwoModulePit pit;
  pit.start(bus);
  bus.run_until(10.0);
  ASSERT_EQ(bus.device(1).state(), NmtState::kOperational);
  bus.lost_on_the_way = [](const can::Frame& f) { return (f.id & 0x7FU) == 2U; };
  bus.reload(kTwoModulePit + "    canopen: {sdo_timeout_s: 0.4}\n");
  bus.run_until(20.0);
  const Loop& loop = bus.set().loop(0);
  ASSERT_NE(loop.station(), nullptr);
  EXPECT_TRUE(loop.station()->pumps()[1].faulted);
  EXPECT_TRUE(loop.pump_states()[1].record.faulted) << "latched: a restart keeps it";
  EXPECT_FALSE(bus.logged("out of the station until its module is up"));
  bus.lost_on_the_way = nullptr;
  bus.device(1).power_on(bus.now());
  bus.run_until(25.0);
  EXPECT_EQ(bus.device(1).state(), NmtState::kOperational);
  EXPECT_TRUE(loop.station()->pumps()[1].faulted) << "latched until clear-fault";
}

TEST(LoopSetCanopen, WatchingOnlySendsTheNodeNothingAndFollowsItsHeartbeat) {
  Bus bus(kOneTank + "    canopen: {nmt_master: false}\n", {1});
  bus.start();
  bus.run_until(1.0);
  EXPECT_TRUE(bus.sent_with_id(0x000).empty());
  EXPECT_TRUE(bus.sent_with_id(0x601).empty());
  EXPECT_EQ(bus.device().state(), NmtState::kPreOperational);
  EXPECT_NE(bus.set().loop(0).faults() & fault::kNode, 0);
}

TEST(LoopSetCanopen, AModuleWithoutEventTimerIsJudgedAliveByItsHeartbeat) {
  Bus bus(kOneTank, {1});
  // This module refuses the event timer: its inputs come on change only.
  refuse_event_timer(bus);
  bus.start();
  bus.run_until(5.0);
  EXPECT_TRUE(bus.logged("0x06090030"));
  EXPECT_TRUE(bus.logged("on change only"));
  EXPECT_EQ(object(bus.device(), 0x1800, 5), 0);
  EXPECT_EQ(bus.device().state(), NmtState::kOperational);
  // Seconds without a switch frame, and no switch timeout: the heartbeat said it is alive.
  EXPECT_EQ(bus.set().loop(0).faults() & (fault::kSwitchTimeout | fault::kNode), 0);
  EXPECT_NE(bus.set().loop(0).status().phase, StatusPhase::kFailSafe);
}

// Nothing passes between the daemon and the modules, either way.
void cut_off(Bus& bus) {
  bus.cut(true);
  bus.lost_on_the_way = [](const can::Frame&) { return true; };
}

void reconnect(Bus& bus) {
  bus.cut(false);
  bus.lost_on_the_way = {};
}

// A module whose inputs come on change only, the level falling between the switches; the
// bus goes away for less than the heartbeat's consumer time (3 x 0.1 s, so the node is not
// lost) while the level falls below the lower switch, and `back` brings it back. The
// module's TPDO of that change was lost: whether the loop learns it.
bool learns_the_change_lost_while_away(const std::function<void(Bus&)>& away,
                                       const std::function<void(Bus&)>& back) {
  Bus bus(kOneTank, {1});
  refuse_event_timer(bus);
  bus.start();
  bus.run_until(5.0);
  const double waiting = bus.set().loop(0).output();  // for the lower switch to go dry
  const Seconds went_away = bus.now();
  away(bus);
  cut_off(bus);
  bus.device().set_digital_inputs(bus.now(), 0x00);
  bus.run_until(bus.now() + 0.2);
  EXPECT_TRUE(bus.sent_with_id(0x601, went_away).empty());  // no read while it is away
  reconnect(bus);
  back(bus);
  bus.settle();
  bus.run_until(bus.now() + 1.0);
  EXPECT_TRUE(bus.logged("inputs 0x6000 sub 1 = 0x00"));
  EXPECT_EQ(bus.set().node(0).state(), NodeState::kOperational);
  return bus.set().loop(0).output() > waiting;  // filling
}

TEST(LoopSetCanopen, AfterTheInterfaceWasDownTheInputsAreReadAgain) {
  EXPECT_TRUE(
      learns_the_change_lost_while_away([](Bus& bus) { bus.set().on_interface(bus.now(), false); },
                                        [](Bus& bus) { bus.set().on_interface(bus.now(), true); }));
}

TEST(LoopSetCanopen, AfterABusOffTheInputsAreReadAgain) {
  EXPECT_TRUE(learns_the_change_lost_while_away(
      [](Bus& bus) {
        can::BusError off;
        off.bus_off = true;
        bus.set().on_bus_error(bus.now(), off);
      },
      [](Bus& bus) {
        can::BusError restarted;
        restarted.restarted = true;
        bus.set().on_bus_error(bus.now(), restarted);
      }));
}

TEST(LoopSetCanopen, AReadOfTheInputsLostOnTheWayIsMadeAgainWhenTheBusComesBackAgain) {
  Bus bus(kOneTank, {1});
  refuse_event_timer(bus);
  bus.start();
  bus.run_until(5.0);
  const double waiting = bus.set().loop(0).output();
  const auto away = [&bus] {
    bus.set().on_interface(bus.now(), false);
    cut_off(bus);
  };
  const auto back = [&bus] {
    reconnect(bus);
    bus.set().on_interface(bus.now(), true);
    bus.settle();
  };
  away();
  bus.device().set_digital_inputs(bus.now(), 0x00);
  bus.run_until(bus.now() + 0.1);
  EXPECT_TRUE(bus.sent_with_id(0x601, bus.now() - 0.1).empty());  // nothing while away
  // Back, but the read of the inputs does not reach the module; then away again briefly.
  bool lost_one = false;
  bus.intercept = [&lost_one](const can::Frame& f) {
    return f.id == 0x601 && !std::exchange(lost_one, true);
  };
  back();
  bus.run_until(bus.now() + 0.15);
  ASSERT_TRUE(lost_one);
  away();
  bus.run_until(bus.now() + 0.1);
  back();
  bus.run_until(bus.now() + 1.5);
  EXPECT_TRUE(bus.logged("inputs 0x6000 sub 1 = 0x00"));
  EXPECT_EQ(bus.set().node(0).state(), NodeState::kOperational);
  EXPECT_GT(bus.set().loop(0).output(), waiting);
}

}  // namespace
}  // namespace abcd::daemon

namespace abcd::daemon {
namespace {

// The module's first output (mV) drives a first-order tank whose two switches are its
// inputs 1 and 2.
void put_tank_behind(Bus& bus, plant::FirstOrderPlant& tank) {
  bus.each_step = [&bus, &tank, state = SwitchState{true, false}](Seconds t) mutable {
    tank.advance(0.01, bus.device().analog_output(0) / 1000.0);
    const double y = tank.level();
    if (!state.lower && y > 220.0) state.lower = true;
    if (state.lower && y < 215.0) state.lower = false;
    if (!state.upper && y > 250.0) state.upper = true;
    if (state.upper && y < 245.0) state.upper = false;
    bus.device().set_digital_inputs(
        t, static_cast<std::uint8_t>((state.lower ? canopen::cia401_input::kLowerSwitch : 0U) |
                                     (state.upper ? canopen::cia401_input::kUpperSwitch : 0U)));
  };
}

// The error values abcd wrote to 0x6444 sub 1 after the boot, with their times.
std::vector<std::pair<Seconds, std::int32_t>> error_value_writes(const Bus& bus, Seconds from) {
  std::vector<std::pair<Seconds, std::int32_t>> writes;
  for (const auto& s : bus.sent_with_id(0x601, from)) {
    const auto& d = s.frame.data;
    if (d[0] != 0x23 || d[1] != 0x44 || d[2] != 0x64 || d[3] != 0x01) continue;
    std::uint32_t value = 0;
    for (std::size_t i = 0; i < 4; ++i) value |= static_cast<std::uint32_t>(d[4 + i]) << (8U * i);
    writes.emplace_back(s.t, static_cast<std::int32_t>(value));
  }
  return writes;
}

const std::string kLearnedTank =
    "interface: can0\nloops:\n  - name: tank\n    node_id: 1\n    safe_output: learned\n";

TEST(LoopSetCanopen, SafeOutputLearnedGivesTheModuleTheOutputThatHeldTheLevelAtMostOnceAMinute) {
  Bus bus(kLearnedTank, {1});
  plant::FirstOrderPlant tank(5.0, 8.09, 192.05, 230.0);
  put_tank_behind(bus, tank);
  bus.start(canopen::cia401_input::kLowerSwitch);
  bus.run_until(1.0);
  EXPECT_EQ(object(bus.device(), 0x6444, 1), 0);  // nothing held yet: the actuator's minimum
  bus.run_until(400.0);
  const Loop& loop = bus.set().loop(0);
  ASSERT_EQ(loop.controller().phase(), control::Phase::kConstant);
  const auto writes = error_value_writes(bus, 1.0);
  ASSERT_FALSE(writes.empty());
  for (std::size_t i = 1; i < writes.size(); ++i) {
    EXPECT_GE(writes[i].first - writes[i - 1].first, kFaultValueInterval - 1e-9) << i;
  }
  // The module holds what holds the level: the controller's constant output, to the count.
  EXPECT_EQ(object(bus.device(), 0x6444, 1), std::lround(loop.output() * 1000.0));
  EXPECT_EQ(writes.back().second, std::lround(loop.safe_output() * 1000.0));
  EXPECT_NEAR(loop.safe_output(), (232.5 - 192.05) / 8.09, 0.05);
  EXPECT_TRUE(bus.logged("node 1: written: 0x6444 sub 1 = "));

  // A power cycle of the module: its boot gets the learned value, not the configured one.
  bus.device().power_on(bus.now());
  bus.run_until(bus.now() + 1.0);
  EXPECT_EQ(bus.device().state(), NmtState::kOperational);
  EXPECT_EQ(object(bus.device(), 0x6444, 1), std::lround(loop.safe_output() * 1000.0));
}

TEST(LoopSetCanopen, SafeOutputLearnedStartsWarmWithTheKeptHoldingOutputInTheBoot) {
  Bus bus(kLearnedTank, {1});
  LoopState kept;
  kept.model.mu_star = 5.125;
  kept.model.delta_star = 0.6;
  kept.model.time_constant = 5.0;
  bus.start(canopen::cia401_input::kLowerSwitch, {{"tank", kept}});
  bus.run_until(1.0);
  EXPECT_EQ(bus.device().state(), NmtState::kOperational);
  EXPECT_EQ(object(bus.device(), 0x6444, 1), 5125);
  EXPECT_TRUE(error_value_writes(bus, 0.0).size() == 1U);  // in the boot, not again after it

  Bus fixed(kOneTank, {1});  // the configured value stays the default
  fixed.start(canopen::cia401_input::kLowerSwitch, {{"tank", kept}});
  fixed.run_until(1.0);
  EXPECT_EQ(object(fixed.device(), 0x6444, 1), 0);
}

}  // namespace
}  // namespace abcd::daemon

namespace abcd::daemon {
namespace {

TEST(LoopSetCanopen, AModuleFromItsEdsGetsItsOwnRpdoAtItsLengthAndItsScaling) {
  LoopSet set(parse_daemon_config(
      "interface: can0\nloops:\n  - {name: pit, node_id: 3, duty: empty, safe_output: 5,\n"
      "     canopen: {analog_output: 2, eds: " ABCD_SOURCE_DIR "/tests/eds/coupler-2ao.eds}}\n",
      "abcd.yaml"));
  set.start(0.0);
  std::vector<can::Frame> out;
  set.take_outgoing(out);
  const auto pump = std::find_if(out.begin(), out.end(),
                                 [](const can::Frame& f) { return f.id == 0x203 && !f.extended; });
  ASSERT_NE(pump, out.end());
  EXPECT_EQ(pump->length, 4);                               // RPDO1 maps two INTEGER16 outputs
  EXPECT_EQ(pump->data[2] | (pump->data[3] << 8U), 13824);  // 5 of 10 at 0..27648
  EXPECT_EQ(pump->data[0] | (pump->data[1] << 8U), 0);
  // No RPDO deadline and no heartbeat in its EDS, but node guarding: abcd guards it, and the
  // module's life guarding puts the pump at its fault value when abcd is gone.
  EXPECT_EQ(set.status_line().find("no fail-safe"), std::string::npos) << set.status_line();
  const auto& plan = set.node(0).configuration();
  const auto written = [&plan](std::uint16_t index) {
    const auto w = std::find_if(plan.begin(), plan.end(), [index](const canopen::ObjectWrite& o) {
      return o.index == index;
    });
    return w == plan.end() ? std::nullopt : w->number();
  };
  EXPECT_EQ(written(0x100C), 100);
  EXPECT_EQ(written(0x100D), 3);
  EXPECT_EQ(written(0x1016), std::nullopt) << "no heartbeat consumer in its EDS";
}

// The emulator's profile without RPDO deadline nor guarding, and abcd producing no heartbeat:
// nothing makes the module fail safe, which is AbcdAlarm's bit 6 and STATUS='s text.
TEST(LoopSetCanopen, AModuleThatCannotFailSafeIsAnAlarmBitAStatusTextAndAWarning) {
  LoopSet set(parse_daemon_config(
      "interface: can0\ncanopen: {heartbeat_ms: 0}\nloops:\n  - {name: tank, node_id: 1,\n"
      "     canopen: {eds: " ABCD_SOURCE_DIR "/tests/eds/abcd-plant-no-deadline.eds}}\n",
      "abcd.yaml"));
  set.start(0.0);
  std::vector<can::Frame> out;
  set.take_outgoing(out);
  EXPECT_FALSE(set.heartbeat().has_value());
  EXPECT_NE(set.status_line().find("[node 1 configuring, no fail-safe]"), std::string::npos)
      << set.status_line();
  const auto alarm = std::find_if(
      out.begin(), out.end(), [](const can::Frame& f) { return f.extended && f.id == 0x18ABD000; });
  ASSERT_NE(alarm, out.end()) << "AbcdAlarm goes for a loop whose module cannot fail safe";
  EXPECT_EQ(alarm->data[0], 0x40);
  const auto log = set.take_log();
  EXPECT_TRUE(std::any_of(log.begin(), log.end(), [](const LogEvent& e) {
    return e.warning && e.message.starts_with("node 1: no RPDO deadline, no heartbeat consumer");
  }));
}

// With abcd's heartbeat, the same module fails safe through its heartbeat consumer.
TEST(LoopSetCanopen, AbcdsHeartbeatGoesOutAndTheConsumerEntryIsInTheBoot) {
  LoopSet set(parse_daemon_config(
      "interface: can0\nloops:\n  - {name: tank, node_id: 1,\n"
      "     canopen: {eds: " ABCD_SOURCE_DIR "/tests/eds/abcd-plant-no-deadline.eds}}\n",
      "abcd.yaml"));
  set.start(0.0);
  std::vector<can::Frame> out;
  set.take_outgoing(out);
  const auto beats = [](const std::vector<can::Frame>& frames) {
    return std::count_if(frames.begin(), frames.end(), [](const can::Frame& f) {
      return f.id == 0x77F && !f.extended && !f.remote && f.length == 1 && f.data[0] == 0x05;
    });
  };
  EXPECT_EQ(beats(out), 1) << "at once";
  EXPECT_EQ(set.status_line().find("no fail-safe"), std::string::npos) << set.status_line();
  const auto& plan = set.node(0).configuration();
  const auto entry = std::find_if(plan.begin(), plan.end(), [](const canopen::ObjectWrite& w) {
    return w.index == 0x1016 && w.subindex == 1;
  });
  ASSERT_NE(entry, plan.end());
  EXPECT_EQ(entry->number(), (127 << 16) | 1000);
  int total = 0;
  for (Seconds t = 0.01; t < 1.0; t += 0.01) {
    if (set.next_wakeup() > t) continue;
    set.on_tick(t);
    set.take_outgoing(out);
    total += static_cast<int>(beats(out));
  }
  EXPECT_EQ(total, 9) << "every 100 ms";
}

TEST(LoopSetCanopen, SafeOutputLearnedWritesTheErrorValueAsTheTypeTheModulesEdsGivesIt) {
  LoopSet set(parse_daemon_config(
      "interface: can0\nloops:\n  - {name: pit, node_id: 3, duty: empty, safe_output: learned,\n"
      "     canopen: {analog_output: 2, eds: " ABCD_SOURCE_DIR "/tests/eds/coupler-2ao.eds}}\n",
      "abcd.yaml"));
  LoopState kept;
  kept.model.mu_star = 5.0;
  kept.model.delta_star = 0.6;
  kept.model.time_constant = 50.0;
  set.start(0.0, {{"pit", kept}});
  const auto& plan = set.node(0).configuration();
  const auto value = std::find_if(plan.begin(), plan.end(), [](const canopen::ObjectWrite& w) {
    return w.index == 0x6444 && w.subindex == 2;
  });
  ASSERT_NE(value, plan.end());
  EXPECT_EQ(value->type, canopen::ObjectType::kInteger16);  // the EDS's INTEGER16
  EXPECT_EQ(value->number(), 13824);                        // 5 of 10 at 0..27648
  EXPECT_EQ(std::count_if(plan.begin(), plan.end(),
                          [](const canopen::ObjectWrite& w) { return w.index == 0x6444; }),
            1);
}

TEST(LoopSetCanopen, AModuleThatRefusesItsRpdoDeadlineIsShownAsNoFailSafe) {
  Bus bus(kOneTank, {1});
  bus.start();
  bus.run_until(1.0);
  EXPECT_EQ(bus.set().status_line().find("no fail-safe"), std::string::npos)
      << bus.set().status_line();
  // The module reboots and, this time, refuses 0x1401 sub 5 and 0x1016 sub 1.
  bus.intercept = [&bus](const can::Frame& f) {
    const bool deadline = f.id == 0x601 && f.data[0] == 0x2B && f.data[1] == 0x01 &&
                          f.data[2] == 0x14 && f.data[3] == 0x05;
    const bool consumer = f.id == 0x601 && f.data[0] == 0x23 && f.data[1] == 0x16 &&
                          f.data[2] == 0x10 && f.data[3] == 0x01;
    if (deadline || consumer) {
      bus.inject(can::Frame{0x581,
                            false,
                            false,
                            false,
                            8,
                            {0x80, f.data[1], f.data[2], f.data[3], 0x30, 0x00, 0x09, 0x06}});
    }
    return deadline || consumer;
  };
  bus.device().power_on(bus.now());
  bus.run_until(bus.now() + 1.0);
  EXPECT_NE(bus.set().status_line().find("[node 1 operational, no fail-safe]"), std::string::npos)
      << bus.set().status_line();
  EXPECT_TRUE(bus.logged("node 1: no RPDO deadline"));
}

}  // namespace
}  // namespace abcd::daemon
