#include "abcd/sim/emulator.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "abcd/plant/plant.hpp"

namespace abcd::sim {
namespace {

using Bytes = std::vector<std::uint8_t>;
using can::Frame;
using can::layout::PlantFault;
using canopen::NmtState;

Scenario fast_tank() {
  Scenario s;
  s.name = "fast";
  s.duration = 100.0;
  s.actuator = {0.0, 10.0};
  s.lower = {217.5, 2.5};
  s.upper = {247.5, 2.5};
  s.plant.time_constant = 2.0;
  s.plant.gain = 8.09;
  s.plant.offset = 192.05;
  s.plant.initial_level = 200.0;
  return s;
}

Frame frame(std::uint32_t id, const Bytes& data) {
  Frame f;
  f.id = id;
  f.length = static_cast<std::uint8_t>(data.size());
  std::copy(data.begin(), data.end(), f.data.begin());
  return f;
}

Bytes bytes(const Frame& f) {
  return {f.data.begin(), f.data.begin() + f.length};
}

Frame nmt_start() {
  return frame(0x000, {0x01, 0x01});
}

// An expedited SDO download of `size` bytes (CiA 301: 0x23 | (4 - size) << 2).
Frame sdo_download(std::uint16_t index, std::uint8_t sub, std::uint32_t value, int size) {
  const auto command = static_cast<std::uint8_t>(0x23U | static_cast<unsigned>(4 - size) << 2U);
  return frame(
      0x601,
      {command, static_cast<std::uint8_t>(index & 0xFFU), static_cast<std::uint8_t>(index >> 8U),
       sub, static_cast<std::uint8_t>(value & 0xFFU),
       static_cast<std::uint8_t>((value >> 8U) & 0xFFU),
       static_cast<std::uint8_t>((value >> 16U) & 0xFFU), static_cast<std::uint8_t>(value >> 24U)});
}

Frame event_timer_ms(std::uint16_t ms) {
  return sdo_download(0x1800, 5, ms, 2);
}

// RPDO2: the four analog outputs, raw (0.001 V), little-endian; `length` cuts it short.
Frame rpdo2(std::array<std::int16_t, 4> outputs, std::uint8_t length = 8) {
  Bytes data;
  for (const std::int16_t out : outputs) {
    const auto raw = static_cast<std::uint16_t>(out);
    data.push_back(static_cast<std::uint8_t>(raw & 0xFFU));
    data.push_back(static_cast<std::uint8_t>(raw >> 8U));
  }
  data.resize(length);
  return frame(0x301, data);
}

Frame pump(double volts) {
  return rpdo2({static_cast<std::int16_t>(std::lround(volts * 1000.0)), 0, 0, 0});
}

Frame command(PlantFault code, double seconds = 0.0) {
  Frame f;
  f.id = protocol::kPlantCommandBase + 1;
  f.extended = true;
  f.length = 3;
  can::encode(can::layout::plant_fault(1), static_cast<double>(code), f.payload());
  can::encode(can::layout::plant_fault_duration(1), seconds, f.payload());
  return f;
}

struct Sent {
  Seconds t;
  Frame frame;
};

// Hands a frame at t and returns what the emulator sends right then.
std::vector<Frame> send(PlantEmulator& e, Seconds t, const Frame& f) {
  e.on_frame(t, f);
  return e.take_outgoing();
}

// Runs the emulator's own wake-ups until `until`, collecting what it sends.
std::vector<Sent> run_until(PlantEmulator& e, Seconds until) {
  std::vector<Sent> sent;
  for (auto f : e.take_outgoing()) sent.push_back({e.now(), f});
  while (e.next_wakeup() <= until) {
    e.on_timer(e.next_wakeup());
    for (auto f : e.take_outgoing()) sent.push_back({e.now(), f});
  }
  e.on_timer(until);
  for (auto f : e.take_outgoing()) sent.push_back({e.now(), f});
  return sent;
}

std::vector<Sent> with_id(const std::vector<Sent>& sent, std::uint32_t id) {
  std::vector<Sent> out;
  std::copy_if(sent.begin(), sent.end(), std::back_inserter(out),
               [id](const Sent& s) { return s.frame.id == id; });
  return out;
}

// Started and operational, the boot-up and the first TPDO1 taken.
void start_operational(PlantEmulator& e, Seconds t) {
  e.start(t);
  const auto boot = e.take_outgoing();
  ASSERT_EQ(boot.size(), 1U);
  const auto first = send(e, t, nmt_start());
  ASSERT_EQ(first.size(), 1U);
  ASSERT_EQ(first.front().id, 0x181U);
}

TEST(PlantEmulator, BootsPreOperationalAndSendsOnlyTheBootUpUntilStarted) {
  Scenario s = fast_tank();
  s.plant.initial_level = 260.0;  // drains across both switches with the pump off
  PlantEmulator e(s, {});
  e.start(0.0);
  const auto boot = e.take_outgoing();
  ASSERT_EQ(boot.size(), 1U);
  EXPECT_EQ(boot[0].id, 0x701U);
  EXPECT_EQ(bytes(boot[0]), Bytes{0x00});
  EXPECT_TRUE(send(e, 1.0, pump(10.0)).empty());
  EXPECT_TRUE(run_until(e, 30.0).empty());
  EXPECT_EQ(e.device().state(), NmtState::kPreOperational);
  EXPECT_EQ(e.input(), 0.0) << "RPDO2 is taken only in operational";
  EXPECT_LT(e.level(), 215.0);
  EXPECT_EQ(e.device().digital_inputs(), 0x00) << "the inputs follow the switches all the same";
}

TEST(PlantEmulator, AfterStartAndAnEventTimerTheSwitchesRepeat) {
  PlantEmulator e(fast_tank(), {});
  start_operational(e, 1.0);
  const auto answer = send(e, 1.0, event_timer_ms(100));
  ASSERT_EQ(answer.size(), 1U);
  EXPECT_EQ(bytes(answer[0]), (Bytes{0x60, 0x00, 0x18, 0x05, 0, 0, 0, 0}));
  const auto sent = run_until(e, 2.05);
  ASSERT_EQ(sent.size(), 10U);  // 1.1, 1.2, ..., 2.0
  for (std::size_t i = 0; i < sent.size(); ++i) {
    EXPECT_EQ(sent[i].frame.id, 0x181U);
    EXPECT_EQ(bytes(sent[i].frame), Bytes{0x00});
    EXPECT_NEAR(sent[i].t, 1.1 + 0.1 * static_cast<double>(i), 1e-9);
  }
}

TEST(PlantEmulator, PumpRpdoMovesThePlantAndTheSwitchesChangeWhereTheModelSays) {
  PlantEmulator e(fast_tank(), {});
  start_operational(e, 0.0);
  EXPECT_TRUE(send(e, 0.0, pump(10.0)).empty());
  EXPECT_EQ(e.input(), 10.0);
  const auto sent = run_until(e, 10.0);
  plant::FirstOrderPlant model(2.0, 8.09, 192.05, 200.0);
  const Seconds lower_on = model.time_to_reach(220.0, 10.0);
  model.set_level(220.0);
  const Seconds upper_on = lower_on + model.time_to_reach(250.0, 10.0);
  ASSERT_EQ(sent.size(), 2U) << "event-driven: one TPDO1 per change";
  EXPECT_EQ(sent[0].frame.id, 0x181U);
  EXPECT_EQ(bytes(sent[0].frame), Bytes{0x01});
  EXPECT_NEAR(sent[0].t, lower_on, 1e-9);
  EXPECT_EQ(bytes(sent[1].frame), Bytes{0x03});
  EXPECT_NEAR(sent[1].t, upper_on, 1e-9);
  EXPECT_NEAR(e.level(), 8.09 * 10 + 192.05 + (250.0 - 272.95) * std::exp(-(10.0 - upper_on) / 2.0),
              1e-6);
}

TEST(PlantEmulator, ASumpsPumpLowersTheLevelAndTheSwitchesDryInTurn) {
  Scenario s = fast_tank();
  s.plant.duty = Duty::kEmpty;
  s.plant.offset = 265.0;
  s.plant.initial_level = 255.0;  // the pit is full: both switches wet
  PlantEmulator e(s, {});
  start_operational(e, 0.0);
  EXPECT_TRUE(send(e, 0.0, pump(10.0)).empty());
  const auto sent = run_until(e, 10.0);
  ASSERT_EQ(sent.size(), 2U);
  EXPECT_EQ(bytes(sent[0].frame), Bytes{0x01});  // upper dry first
  EXPECT_EQ(bytes(sent[1].frame), Bytes{0x00});  // then the lower one
  EXPECT_LT(e.level(), 215.0);
}

// PlantCommand 6: the pump runs and draws its power, but the level falls as with it off.
TEST(PlantEmulator, ADryPumpMovesNothingUntilTheFaultEnds) {
  PlantEmulator e(fast_tank(), {});
  start_operational(e, 0.0);
  (void)send(e, 0.0, command(PlantFault::kPumpDry));
  (void)send(e, 0.0, pump(10.0));
  (void)run_until(e, 5.0);
  EXPECT_LT(e.level(), 200.0);  // it only falls, towards z
  EXPECT_EQ(e.input(), 10.0);
  (void)send(e, 5.0, command(PlantFault::kNone));
  (void)run_until(e, 10.0);
  EXPECT_GT(e.level(), 250.0);
}

EmulatorOptions with_drive() {
  EmulatorOptions options;
  options.run_enable = true;
  options.drive_feedback = true;
  return options;
}

Frame run_enable(bool on) {
  return frame(0x201, {static_cast<std::uint8_t>(on ? 0x01 : 0x00)});
}

TEST(PlantEmulator, WithARunEnableThePumpMovesWaterOnlyWhileItIsOnAndSaysSoOnInputSix) {
  PlantEmulator e(fast_tank(), with_drive());
  start_operational(e, 0.0);
  (void)send(e, 0.0, pump(10.0));
  (void)run_until(e, 5.0);
  EXPECT_LT(e.level(), 200.0);  // not enabled: it only falls, towards z
  EXPECT_FALSE(e.drive_running());
  EXPECT_EQ(e.device().digital_inputs() & protocol::cia401_input::kDriveRunning, 0);
  const auto enabled = send(e, 5.0, run_enable(true));
  ASSERT_EQ(enabled.size(), 1U);  // the run contact closes: TPDO1 on the change
  EXPECT_EQ(enabled[0].id, 0x181U);
  EXPECT_NE(enabled[0].data[0] & protocol::cia401_input::kDriveRunning, 0);
  EXPECT_TRUE(e.drive_running());
  (void)run_until(e, 10.0);
  EXPECT_GT(e.level(), 250.0);
  (void)send(e, 10.0, pump(0.0));
  EXPECT_FALSE(e.drive_running()) << "enabled at 0 V: it does not run";
}

TEST(PlantEmulator, ADriveTripClosesTheFaultContactAndStopsThePumpUntilTheNextCommand) {
  PlantEmulator e(fast_tank(), with_drive());
  start_operational(e, 0.0);
  (void)send(e, 0.0, run_enable(true));
  (void)send(e, 0.0, pump(10.0));
  (void)run_until(e, 1.0);
  const double level = e.level();
  const auto tripped = send(e, 1.0, command(PlantFault::kDriveTrip));
  ASSERT_EQ(tripped.size(), 1U);
  const std::uint8_t inputs = tripped[0].data[0];
  EXPECT_NE(inputs & protocol::cia401_input::kDriveFault, 0);
  EXPECT_EQ(inputs & protocol::cia401_input::kDriveRunning, 0);
  (void)run_until(e, 4.0);
  EXPECT_LT(e.level(), level);
  (void)send(e, 4.0, command(PlantFault::kNone));
  EXPECT_TRUE(e.drive_running());
  EXPECT_EQ(e.device().digital_inputs() & protocol::cia401_input::kDriveFault, 0);
}

TEST(PlantEmulator, WithoutDriveOptionsTheInputsAndThePumpAreAsBefore) {
  PlantEmulator e(fast_tank(), {});
  start_operational(e, 0.0);
  (void)send(e, 0.0, pump(10.0));
  EXPECT_TRUE(e.drive_running());
  EXPECT_EQ(e.device().digital_inputs() & 0xC0U, 0);
  (void)send(e, 0.0, command(PlantFault::kDriveTrip));
  EXPECT_EQ(e.device().digital_inputs() & 0xC0U, 0) << "no contacts wired";
}

// PlantCommand 7: the lower float hung up wet; the level falls past it and only the upper
// switch says so. The next command frees it, and it reports the level at once.
TEST(PlantEmulator, AStuckLowerFloatHoldsItsInputWhileTheLevelFallsPastIt) {
  Scenario s = fast_tank();
  s.plant.initial_level = 260.0;  // both wet; the pump off drains past both switches
  PlantEmulator e(s, {});
  start_operational(e, 0.0);
  EXPECT_EQ(e.device().digital_inputs(), 0x03);
  EXPECT_TRUE(send(e, 0.0, command(PlantFault::kStuckLower)).empty());
  const auto sent = run_until(e, 10.0);
  ASSERT_EQ(sent.size(), 1U);
  EXPECT_EQ(bytes(sent[0].frame), Bytes{0x01});  // the upper dry, the lower still wet
  EXPECT_LT(e.level(), 210.0);
  const auto freed = send(e, 10.0, command(PlantFault::kNone));
  ASSERT_EQ(freed.size(), 1U);
  EXPECT_EQ(bytes(freed[0]), Bytes{0x00});
}

// PlantCommand 8: the upper float stuck dry; the pump fills past it unreported.
TEST(PlantEmulator, AStuckUpperFloatHoldsItsInputWhileTheLevelRisesPastIt) {
  PlantEmulator e(fast_tank(), {});
  start_operational(e, 0.0);
  EXPECT_TRUE(send(e, 0.0, command(PlantFault::kStuckUpper)).empty());
  EXPECT_TRUE(send(e, 0.0, pump(10.0)).empty());
  const auto sent = run_until(e, 10.0);
  ASSERT_EQ(sent.size(), 1U);
  EXPECT_EQ(bytes(sent[0].frame), Bytes{0x01});  // the lower wet, the upper never
  EXPECT_GT(e.level(), 260.0);
  EXPECT_EQ(e.fault(), PlantFault::kStuckUpper);
  const auto freed = send(e, 10.0, command(PlantFault::kNone));
  ASSERT_EQ(freed.size(), 1U);
  EXPECT_EQ(bytes(freed[0]), Bytes{0x03});
}

// PlantCommand 9: the float nearer the level flips every 0.1 s of the bus (at --speed 2,
// 0.2 s of the plant) for DurationS, then reports the level again, where it began.
TEST(PlantEmulator, FloatChatterFlipsTheNearerFloatFasterThanTheDebounceForItsDuration) {
  Scenario s = fast_tank();
  s.plant.initial_level = 240.0;  // nearer the upper switch (247.5) than the lower (217.5)
  s.plant.offset = 240.0;         // and it stays there with the pump off
  EmulatorOptions options;
  options.speed = 2.0;
  PlantEmulator e(s, options);
  start_operational(e, 0.0);
  EXPECT_TRUE(send(e, 0.0, command(PlantFault::kFloatChatter, 2.0)).empty());
  EXPECT_EQ(e.fault(), PlantFault::kNone) << "a chatter runs its time, as a silence does";
  const auto sent = run_until(e, 10.0);
  ASSERT_EQ(sent.size(), 10U);  // 2 s of plant time, a flip every 0.2 s
  for (std::size_t i = 0; i < sent.size(); ++i) {
    EXPECT_NEAR(sent[i].t, 0.2 * static_cast<double>(i + 1), 1e-9);
    EXPECT_EQ(bytes(sent[i].frame), i % 2 == 0 ? Bytes{0x03} : Bytes{0x01});
  }
  EXPECT_EQ(e.device().digital_inputs(), 0x01);
  EXPECT_NEAR(e.level(), 240.0, 1e-9);
}

TEST(PlantEmulator, FloatChatterWithoutADurationLastsThirtySeconds) {
  Scenario s = fast_tank();
  s.plant.initial_level = 220.0;  // the lower switch is the nearer: it chatters
  s.plant.offset = 220.0;
  PlantEmulator e(s, {});
  start_operational(e, 0.0);
  (void)send(e, 0.0, command(PlantFault::kFloatChatter));
  const auto sent = run_until(e, 40.0);
  ASSERT_EQ(sent.size(), 300U);
  EXPECT_EQ(bytes(sent.front().frame), Bytes{0x00});
  EXPECT_NEAR(sent.back().t, 30.0, 1e-6);
  EXPECT_EQ(e.device().digital_inputs(), 0x01);
}

// Runs the emulator's wake-ups up to the instant its inputs become `bits`, nothing later.
void run_until_inputs(PlantEmulator& e, std::uint8_t bits) {
  while (e.device().digital_inputs() != bits && e.next_wakeup() < 100.0) {
    e.on_timer(e.next_wakeup());
  }
  (void)e.take_outgoing();
}

// Waves at the lower float stop reaching it once the level is up at the upper switch: the
// chatter ends there, and no flip shows the upper wet over a dry lower switch.
TEST(PlantEmulator, FloatChatterEndsWhenTheLevelReachesTheOtherSwitch) {
  Scenario s = fast_tank();
  s.plant.initial_level = 221.0;  // nearer the lower switch
  PlantEmulator e(s, {});
  start_operational(e, 0.0);
  (void)send(e, 0.0, command(PlantFault::kFloatChatter, 20.0));
  (void)send(e, 0.0, pump(10.0));
  const auto sent = run_until(e, 20.0);
  ASSERT_FALSE(sent.empty());
  for (const auto& [t, f] : sent) EXPECT_NE(bytes(f), Bytes{0x02}) << "at " << t;
  EXPECT_EQ(bytes(sent.back().frame), Bytes{0x03});
  EXPECT_LT(sent.back().t, 3.0) << "no flip after the upper switch tripped";
}

// PlantCommand 10: at each stop the column runs back 30 % of the band (10.5 mm here) at
// once, and the upper switch the pump just left (dry below 245 mm) trips again.
TEST(PlantEmulator, ABackflowAfterEveryStopRunsTheLevelBackOverTheSwitchThePumpLeft) {
  PlantEmulator e(fast_tank(), {});
  start_operational(e, 0.0);
  (void)send(e, 0.0, command(PlantFault::kBackflow));
  (void)send(e, 0.0, pump(10.0));
  run_until_inputs(e, 0x03);
  const Seconds tripped = e.now();
  EXPECT_NEAR(e.level(), 250.0, 1e-6);
  const auto stopped = send(e, tripped, pump(0.0));
  ASSERT_EQ(stopped.size(), 1U) << "the re-trip goes out with the stop";
  EXPECT_EQ(bytes(stopped[0]), Bytes{0x01});
  EXPECT_NEAR(e.level(), 250.0 - 0.3 * 35.0, 1e-6);
  // A pump that only slows runs nothing back; one that stops again does, while the fault
  // stands, and not after it ends.
  (void)send(e, tripped, pump(10.0));
  (void)run_until(e, 20.0);
  (void)send(e, 20.0, pump(5.0));
  const double running = e.level();
  EXPECT_GT(running, 255.0);
  (void)send(e, 20.0, pump(0.0));
  EXPECT_NEAR(e.level(), running - 10.5, 1e-9);
  (void)send(e, 20.0, command(PlantFault::kNone));
  (void)send(e, 20.0, pump(10.0));
  (void)run_until(e, 30.0);
  const double full = e.level();
  (void)send(e, 30.0, pump(0.0));
  EXPECT_EQ(e.level(), full);
}

// A sump's column runs back into the pit: the level rises over the lower switch again.
TEST(PlantEmulator, ASumpsBackflowRaisesTheLevelOverTheLowerSwitchAgain) {
  Scenario s = fast_tank();
  s.plant.duty = Duty::kEmpty;
  s.plant.offset = 265.0;
  s.plant.initial_level = 255.0;
  PlantEmulator e(s, {});
  start_operational(e, 0.0);
  (void)send(e, 0.0, command(PlantFault::kBackflow));
  (void)send(e, 0.0, pump(10.0));
  run_until_inputs(e, 0x00);
  EXPECT_NEAR(e.level(), 215.0, 1e-6);
  const auto stopped = send(e, e.now(), pump(0.0));
  ASSERT_EQ(stopped.size(), 1U);
  EXPECT_EQ(bytes(stopped[0]), Bytes{0x01});
  EXPECT_NEAR(e.level(), 215.0 + 10.5, 1e-6);
}

// The alarm floats on inputs 3 (high) and 4 (low), each 1 with liquid at or above it: the
// full pit has every input wet, and the pump dries them from the top down.
TEST(PlantEmulator, TheAlarmFloatsAreInputsThreeAndFourAndDryInTurnWithTheSwitches) {
  Scenario s = fast_tank();
  s.plant.duty = Duty::kEmpty;
  s.plant.offset = 265.0;
  s.plant.initial_level = 262.0;
  s.high_alarm = plant::SwitchPoint{255.0, 1.0};
  s.low_alarm = plant::SwitchPoint{200.0, 1.0};
  PlantEmulator e(s, {});
  start_operational(e, 0.0);
  EXPECT_EQ(e.device().digital_inputs(), 0x0F);
  EXPECT_TRUE(send(e, 0.0, pump(10.0)).empty());
  const auto sent = run_until(e, 20.0);
  ASSERT_EQ(sent.size(), 4U);
  EXPECT_EQ(bytes(sent[0].frame), Bytes{0x0B});  // the high float dry first
  EXPECT_EQ(bytes(sent[1].frame), Bytes{0x09});  // then the upper switch
  EXPECT_EQ(bytes(sent[2].frame), Bytes{0x08});  // the lower one
  EXPECT_EQ(bytes(sent[3].frame), Bytes{0x00});  // and the low float: running dry
  EXPECT_LT(e.level(), 199.0);
}

TEST(PlantEmulator, AShortPumpRpdoIsRejectedWithEmcyAndThePumpKeepsItsInput) {
  PlantEmulator e(fast_tank(), {});
  start_operational(e, 0.0);
  EXPECT_TRUE(send(e, 0.0, pump(7.0)).empty());
  EXPECT_EQ(e.input(), 7.0);
  // The old two-byte PumpSetpoint: RPDO2 maps 8 bytes.
  const auto emcy = send(e, 0.5, rpdo2({3000, 0, 0, 0}, 2));
  ASSERT_EQ(emcy.size(), 1U);
  EXPECT_EQ(emcy[0].id, 0x081U);
  EXPECT_EQ(bytes(emcy[0]), (Bytes{0x10, 0x82, 0x11, 0x02, 0x02, 0x08, 0x00, 0x00}));
  EXPECT_EQ(e.input(), 7.0);
  // Beyond the actuator: clamped like a real output stage; below it too.
  const auto reset = send(e, 0.6, pump(20.0));
  ASSERT_EQ(reset.size(), 1U);
  EXPECT_EQ(bytes(reset[0]), (Bytes{0, 0, 0, 0, 0, 0, 0, 0})) << "the error reset";
  EXPECT_EQ(e.input(), 10.0);
  (void)send(e, 0.7, pump(-1.0));
  EXPECT_EQ(e.input(), 0.0);
}

TEST(PlantEmulator, ThePumpRunsAtTheChosenAnalogOutput) {
  EmulatorOptions options;
  options.analog_output = 3;
  PlantEmulator e(fast_tank(), options);
  start_operational(e, 0.0);
  (void)send(e, 0.0, rpdo2({10000, 2000, 5000, 1000}));
  EXPECT_EQ(e.input(), 5.0);
  options.analog_output = 5;
  EXPECT_THROW(PlantEmulator(fast_tank(), options), std::invalid_argument);
}

TEST(PlantEmulator, AnRpdoDeadlinePutsThePumpAtTheErrorValue) {
  PlantEmulator e(fast_tank(), {});
  e.start(0.0);
  (void)e.take_outgoing();
  ASSERT_EQ(send(e, 0.0, sdo_download(0x1401, 5, 500, 2)).size(), 1U);   // deadline 500 ms
  ASSERT_EQ(send(e, 0.0, sdo_download(0x6444, 1, 2500, 4)).size(), 1U);  // error value 2.5 V
  (void)send(e, 0.0, nmt_start());
  std::vector<EmulatorSample> samples;
  e.set_observer([&](const EmulatorSample& s) { samples.push_back(s); });
  (void)send(e, 1.0, pump(8.0));
  EXPECT_EQ(e.input(), 8.0);
  const auto sent = run_until(e, 3.0);
  const auto emcy = with_id(sent, 0x081);
  ASSERT_EQ(emcy.size(), 1U);
  EXPECT_DOUBLE_EQ(emcy[0].t, 1.5);
  EXPECT_EQ(bytes(emcy[0].frame), (Bytes{0x50, 0x82, 0x11, 0x02, 0, 0, 0, 0}));
  EXPECT_EQ(e.input(), 2.5);
  EXPECT_EQ(e.device().state(), NmtState::kPreOperational);
  const auto first_fallback = std::find_if(samples.begin(), samples.end(),
                                           [](const EmulatorSample& s) { return s.input == 2.5; });
  ASSERT_NE(first_fallback, samples.end());
  EXPECT_DOUBLE_EQ(first_fallback->t, 1.5) << "the pump changes when the deadline elapses";
}

TEST(PlantEmulator, TheModuleTimersRunOnTheBusClock) {
  EmulatorOptions options;
  options.speed = 10.0;  // plant time 10 times faster than the bus
  PlantEmulator e(fast_tank(), options);
  start_operational(e, 0.0);
  (void)send(e, 0.0, event_timer_ms(100));
  const auto sent = run_until(e, 3.5);
  ASSERT_EQ(sent.size(), 3U);  // every 100 ms of the bus: every second of plant time
  EXPECT_NEAR(sent[0].t, 1.0, 1e-9);
  EXPECT_NEAR(sent[2].t, 3.0, 1e-9);
}

TEST(PlantEmulator, SendsTheLevelEveryPeriodWhenAsked) {
  EmulatorOptions options;
  options.level_frame = true;
  options.level_period = 0.1;
  PlantEmulator e(fast_tank(), options);
  e.start(0.0);
  const auto sent = run_until(e, 1.0);
  const plant::FirstOrderPlant model(2.0, 8.09, 192.05, 200.0);  // the pump stands at 0 V
  int levels = 0;
  for (const auto& [t, f] : sent) {
    if (f.id != protocol::kPlantLevelBase + 1) continue;
    ++levels;
    EXPECT_TRUE(f.extended);
    EXPECT_NEAR(*can::decode(can::layout::plant_level(1), f.payload()), model.level_after(t, 0.0),
                0.0005);
  }
  EXPECT_EQ(levels, 11);  // t = 0, 0.1, ..., 1.0
  EXPECT_EQ(sent.size(), 12U) << "and the boot-up";
}

TEST(PlantEmulator, FaultsOnCommand) {
  PlantEmulator e(fast_tank(), {});
  start_operational(e, 0.0);
  (void)send(e, 0.0, event_timer_ms(100));
  (void)send(e, 0.0, sdo_download(0x1017, 0, 250, 2));  // heartbeat 250 ms

  EXPECT_TRUE(send(e, 0.05, command(PlantFault::kStopSending)).empty());
  const auto stopped = run_until(e, 1.0);
  EXPECT_TRUE(with_id(stopped, 0x181).empty()) << "no TPDO1";
  EXPECT_EQ(with_id(stopped, 0x701).size(), 4U) << "the heartbeat goes on";

  const auto impossible_at_once = send(e, 1.0, command(PlantFault::kImpossibleSwitches));
  ASSERT_EQ(impossible_at_once.size(), 1U);
  EXPECT_EQ(bytes(impossible_at_once[0]), Bytes{0x02});
  for (const auto& [t, f] : with_id(run_until(e, 1.5), 0x181)) EXPECT_EQ(bytes(f), Bytes{0x02});
  const auto normal = send(e, 1.5, command(PlantFault::kNone));
  ASSERT_EQ(normal.size(), 1U);
  EXPECT_EQ(bytes(normal[0]), Bytes{0x00});

  const auto garbage = send(e, 1.5, command(PlantFault::kGarbage));
  EXPECT_GE(garbage.size(), 5U);
  const auto count = [&](auto predicate) {
    return std::count_if(garbage.begin(), garbage.end(), predicate);
  };
  EXPECT_EQ(count([](const Frame& f) { return f.id == 0x181; }),
            static_cast<std::ptrdiff_t>(garbage.size()));
  EXPECT_GE(count([](const Frame& f) { return f.length == 0; }), 1);
  EXPECT_GE(count([](const Frame& f) { return f.remote; }), 1);
  EXPECT_GE(count([](const Frame& f) { return f.length == 8; }), 1);

  (void)send(e, 2.0, command(PlantFault::kSilentFor, 2.0));
  EXPECT_TRUE(run_until(e, 3.99).empty()) << "nothing at all";
  const auto resumed = run_until(e, 4.3);
  ASSERT_FALSE(resumed.empty());
  EXPECT_GE(resumed.front().t, 4.0);
  EXPECT_FALSE(with_id(resumed, 0x181).empty());
  EXPECT_FALSE(with_id(resumed, 0x701).empty());

  Frame unknown = command(PlantFault::kNone);
  unknown.data[0] = static_cast<std::uint8_t>(protocol::kPlantFaultNames.size());
  e.on_frame(4.5, unknown);
  EXPECT_EQ(e.rejected_commands(), 1U);
  EXPECT_EQ(e.device().state(), NmtState::kOperational) << "not taken for a reboot";
}

TEST(PlantEmulator, RebootCommandIsAPowerBlipOfTheModule) {
  PlantEmulator e(fast_tank(), {});
  start_operational(e, 0.0);
  (void)send(e, 0.0, event_timer_ms(100));
  (void)send(e, 0.0, pump(2.0));  // towards 208.2: no switch changes
  (void)run_until(e, 1.0);
  const double level = e.level();
  const auto boot = send(e, 1.0, command(PlantFault::kReboot));
  ASSERT_EQ(boot.size(), 1U);
  EXPECT_EQ(boot[0].id, 0x701U);
  EXPECT_EQ(bytes(boot[0]), Bytes{0x00});
  EXPECT_EQ(e.device().state(), NmtState::kPreOperational);
  EXPECT_EQ(e.input(), 0.0) << "the outputs back at 0";
  EXPECT_EQ(e.level(), level) << "the tank goes on";
  EXPECT_EQ(e.fault(), PlantFault::kNone);
  // Out of the box: started again, no event timer.
  const auto first = send(e, 1.5, nmt_start());
  ASSERT_EQ(first.size(), 1U);
  EXPECT_TRUE(with_id(run_until(e, 1.8), 0x181).empty());
}

TEST(PlantEmulator, ASecondTankRunsAtTheNextOutputAndOnInputBitsFourAndFive) {
  Scenario second = fast_tank();
  second.plant.initial_level = 192.05;
  PlantEmulator e(fast_tank(), {}, second);
  ASSERT_EQ(e.tanks(), 2U);
  EXPECT_EQ(e.analog_output(1), 2U);
  start_operational(e, 0.0);
  (void)send(e, 0.0, rpdo2({0, 10000, 0, 0}));
  EXPECT_EQ(e.input(0), 0.0);
  EXPECT_EQ(e.input(1), 10.0);
  const auto sent = run_until(e, 10.0);
  plant::FirstOrderPlant model(2.0, 8.09, 192.05, 192.05);
  const Seconds lower_on = model.time_to_reach(220.0, 10.0);
  model.set_level(220.0);
  const Seconds upper_on = lower_on + model.time_to_reach(250.0, 10.0);
  ASSERT_EQ(sent.size(), 2U);
  EXPECT_EQ(bytes(sent[0].frame), Bytes{0x10});
  EXPECT_NEAR(sent[0].t, lower_on, 1e-9);
  EXPECT_EQ(bytes(sent[1].frame), Bytes{0x30});
  EXPECT_NEAR(sent[1].t, upper_on, 1e-9);
  EXPECT_LT(e.level(0), 200.0) << "the first tank drains on its own";
  EXPECT_GT(e.level(1), 250.0);

  EmulatorOptions last;
  last.analog_output = 4;
  EXPECT_EQ(PlantEmulator(fast_tank(), last, second).analog_output(1), 1U) << "4 wraps to 1";
}

TEST(PlantEmulator, ScheduledDisturbancesApplyAtTheirTime) {
  Scenario s = fast_tank();
  s.plant.initial_level = 232.5;
  s.events = {{1.0, {{"z", 150.0}}}};
  PlantEmulator e(s, {});
  start_operational(e, 10.0);
  (void)send(e, 10.0, pump((232.5 - 192.05) / 8.09));
  (void)run_until(e, 10.9);
  EXPECT_NEAR(e.level(), 232.5, 1e-6);
  (void)run_until(e, 30.0);
  EXPECT_LT(e.level(), 215.0);
}

// Two pumps of one pit on analog outputs 1 and 2: each moves the level by its own capacity,
// and a pump_fault event stops the pump and closes its fault contact (input bit 4 + i).
TEST(PlantEmulator, AStationsPumpsRunFromTheirOwnOutputsAndATripClosesTheirContact) {
  const Scenario s = parse_scenario(
      "name: two pumps\nduration: 100\nduty: empty\nactuator: {min: 0, max: 10}\n"
      "switches: {lower: {w: 217.5, h: 2.5}, upper: {w: 247.5, h: 2.5}}\n"
      "plant: {model: first-order, T: 2, k: 8.09, z: 265, y0: 255}\n"
      "station: {pumps: [{name: P1}, {name: P2, capacity: 0.5}]}\n"
      "events: [{t: 50, pump_fault: P1}]\n",
      "two-pumps.yaml");
  PlantEmulator e(s, {});
  start_operational(e, 0.0);
  (void)send(e, 0.0, rpdo2({0, 10000, 0, 0}));  // P2 alone
  (void)run_until(e, 20.0);
  EXPECT_EQ(e.input(), 10.0);
  EXPECT_NEAR(e.level(), 265.0 - 8.09 * 0.5 * 10.0, 0.01);
  (void)send(e, 20.0, rpdo2({8000, 8000, 0, 0}));  // both at 8 V: 1.5 pumps' worth
  (void)run_until(e, 49.9);
  EXPECT_NEAR(e.level(), 265.0 - 8.09 * 1.5 * 8.0, 0.01);
  EXPECT_EQ(e.device().digital_inputs() & 0x30, 0);
  (void)run_until(e, 90.0);
  EXPECT_EQ(e.device().digital_inputs() & 0x30, 0x10) << "P1's fault contact";
  EXPECT_NEAR(e.level(), 265.0 - 8.09 * 0.5 * 8.0, 0.01) << "P1 moves nothing";
  EXPECT_THROW(PlantEmulator(s, {.analog_output = 4}), std::invalid_argument);
}

// The second pump on a module of its own (node 2): its output runs it, its trip closes that
// module's contact, and a PlantCommand to node 2 reboots that module alone.
TEST(PlantEmulator, AStationPumpOnAModuleOfItsOwnRunsFromThatModuleWhichRebootsAlone) {
  const Scenario s = parse_scenario(
      "name: two modules\nduration: 100\nduty: empty\nactuator: {min: 0, max: 10}\n"
      "switches: {lower: {w: 217.5, h: 2.5}, upper: {w: 247.5, h: 2.5}}\n"
      "plant: {model: first-order, T: 2, k: 8.09, z: 265, y0: 255}\n"
      "station: {pumps: [{name: P1}, {name: P2, capacity: 0.5}]}\n"
      "events: [{t: 50, pump_fault: P2}]\n",
      "two-modules.yaml");
  EmulatorOptions options;
  options.pump_modules = {2};
  PlantEmulator e(s, options);
  e.start(0.0);
  const auto boot = e.take_outgoing();
  ASSERT_EQ(boot.size(), 2U);
  EXPECT_EQ(boot[0].id, 0x702U);  // each module's boot-up
  EXPECT_EQ(boot[1].id, 0x701U);
  (void)send(e, 0.0, frame(0x000, {0x01, 0x00}));  // NMT start, every node
  (void)send(e, 0.0, rpdo2({0, 10000, 0, 0}));     // node 1's second output: no pump now
  (void)run_until(e, 5.0);
  EXPECT_EQ(e.input(), 0.0);
  Frame p2 = rpdo2({10000, 0, 0, 0});
  p2.id = 0x302;  // node 2's first output: P2
  (void)send(e, 5.0, p2);
  (void)run_until(e, 25.0);
  EXPECT_EQ(e.input(), 10.0);
  EXPECT_NEAR(e.level(), 265.0 - 8.09 * 0.5 * 10.0, 0.01);
  EXPECT_EQ(e.pump_module(0).digital_inputs(), 0);
  // PlantCommand 11 to node 2 trips its pump, 0 resets it.
  Frame trip = command(PlantFault::kDriveTrip);
  trip.id = protocol::kPlantCommandBase + 2;
  (void)send(e, 25.0, trip);
  EXPECT_EQ(e.pump_module(0).digital_inputs(), 0x20);
  const double tripped_at = e.level();
  (void)run_until(e, 30.0);
  EXPECT_GT(e.level(), tripped_at) << "P2 moves nothing: the pit fills";
  Frame reset = command(PlantFault::kNone);
  reset.id = protocol::kPlantCommandBase + 2;
  (void)send(e, 30.0, reset);
  EXPECT_EQ(e.pump_module(0).digital_inputs(), 0);
  (void)run_until(e, 51.0);
  EXPECT_EQ(e.pump_module(0).digital_inputs(), 0x20) << "P2's contact, on its module";
  EXPECT_EQ(e.device().digital_inputs() & 0x30, 0);
  Frame reboot = command(PlantFault::kReboot);
  reboot.id = protocol::kPlantCommandBase + 2;
  const auto after = send(e, 51.0, reboot);
  ASSERT_FALSE(after.empty());
  EXPECT_EQ(after.front().id, 0x702U) << "node 2 boots again";
  EXPECT_EQ(e.pump_module(0).state(), canopen::NmtState::kPreOperational);
  EXPECT_EQ(e.device().state(), canopen::NmtState::kOperational) << "node 1 runs on";
  options.pump_modules = {1};
  EXPECT_THROW(PlantEmulator(s, options), std::invalid_argument) << "node 1 is the first's";
  options.pump_modules = {2, 3};
  EXPECT_THROW(PlantEmulator(s, options), std::invalid_argument) << "more modules than pumps";
}

}  // namespace
}  // namespace abcd::sim
