#include "abcd/sim/emulator.hpp"

#include <gtest/gtest.h>

#include <algorithm>

#include "abcd/plant/plant.hpp"

namespace abcd::sim {
namespace {

using can::Frame;
using can::layout::PlantFault;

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

Frame setpoint(double volts) {
  Frame f;
  f.id = 0x301;
  f.length = 2;
  can::encode(can::layout::pump_setpoint(1), volts, f.payload());
  return f;
}

Frame fault(PlantFault code, double seconds = 0.0) {
  Frame f;
  f.id = can::layout::kPlantCommandBase + 1;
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

std::uint8_t switch_bits(const Frame& f) {
  return f.length > 0 ? f.data[0] : 0xFF;
}

TEST(PlantEmulator, SwitchFramesChangeAtTheLevelsTheModelPredicts) {
  const Scenario s = fast_tank();
  PlantEmulator e(s, {});
  e.start(0.0);
  e.on_frame(0.0, setpoint(10.0));
  const auto sent = run_until(e, 10.0);
  plant::FirstOrderPlant model(2.0, 8.09, 192.05, 200.0);
  const Seconds lower_on = model.time_to_reach(220.0, 10.0);
  model.set_level(220.0);
  const Seconds upper_on = lower_on + model.time_to_reach(250.0, 10.0);
  Seconds first_lower = -1.0;
  Seconds first_upper = -1.0;
  for (const auto& [t, f] : sent) {
    ASSERT_EQ(f.id, 0x181U);
    if (first_lower < 0 && (switch_bits(f) & 1) != 0) first_lower = t;
    if (first_upper < 0 && (switch_bits(f) & 2) != 0) first_upper = t;
  }
  EXPECT_NEAR(first_lower, lower_on, 1e-9);
  EXPECT_NEAR(first_upper, upper_on, 1e-9);
  EXPECT_NEAR(e.level(), 8.09 * 10 + 192.05 + (250.0 - 272.95) * std::exp(-(10.0 - upper_on) / 2.0),
              1e-6);
}

TEST(PlantEmulator, SendsLevelSwitchesEveryCycleAndTheLevelWhenAsked) {
  EmulatorOptions options;
  options.level_frame = true;
  PlantEmulator e(fast_tank(), options);
  e.start(0.0);
  const auto sent = run_until(e, 1.0);
  const plant::FirstOrderPlant model(2.0, 8.09, 192.05, 200.0);  // the pump stands at 0 V
  int switches = 0;
  int levels = 0;
  for (const auto& [t, f] : sent) {
    if (f.id == 0x181) ++switches;
    if (f.id == can::layout::kPlantLevelBase + 1) {
      ++levels;
      EXPECT_NEAR(*can::decode(can::layout::plant_level(1), f.payload()), model.level_after(t, 0.0),
                  0.0005);
    }
  }
  EXPECT_EQ(switches, 11);  // t = 0, 0.1, …, 1.0
  EXPECT_EQ(levels, 11);
}

TEST(PlantEmulator, DrainsWhenThePumpStops) {
  Scenario s = fast_tank();
  s.plant.initial_level = 260.0;
  PlantEmulator e(s, {});
  e.start(0.0);
  const auto sent = run_until(e, 20.0);
  EXPECT_EQ(switch_bits(sent.front().frame), 0b11);
  EXPECT_EQ(switch_bits(sent.back().frame), 0b00);
  EXPECT_LT(e.level(), 215.0);
}

TEST(PlantEmulator, ShortSetpointFramesAreRejectedAndTheInputKept) {
  PlantEmulator e(fast_tank(), {});
  e.start(0.0);
  e.on_frame(0.0, setpoint(7.0));
  Frame bad = setpoint(3.0);
  bad.length = 1;
  e.on_frame(0.5, bad);
  EXPECT_EQ(e.input(), 7.0);
  EXPECT_EQ(e.rejected_frames(), 1U);
  e.on_frame(0.6, setpoint(50.0));  // beyond the actuator: clamped like a real output stage
  EXPECT_EQ(e.input(), 10.0);
}

TEST(PlantEmulator, FaultsOnCommand) {
  PlantEmulator e(fast_tank(), {});
  e.start(0.0);
  (void)e.take_outgoing();
  e.on_frame(0.05, fault(PlantFault::kStopSending));
  EXPECT_TRUE(run_until(e, 1.0).empty());
  e.on_frame(1.0, fault(PlantFault::kImpossibleSwitches));
  const auto impossible = run_until(e, 1.5);
  ASSERT_FALSE(impossible.empty());
  for (const auto& [t, f] : impossible) EXPECT_EQ(switch_bits(f), 0b10);
  e.on_frame(1.5, fault(PlantFault::kNone));
  (void)e.take_outgoing();
  e.on_frame(1.5, fault(PlantFault::kGarbage));
  const auto garbage = e.take_outgoing();
  EXPECT_GE(garbage.size(), 5U);
  const auto count = [&](auto predicate) {
    return std::count_if(garbage.begin(), garbage.end(), predicate);
  };
  EXPECT_GE(count([](const Frame& f) { return f.length == 0; }), 1);
  EXPECT_GE(count([](const Frame& f) { return f.remote; }), 1);
  EXPECT_GE(count([](const Frame& f) { return f.length == 8; }), 1);
  e.on_frame(2.0, fault(PlantFault::kSilentFor, 2.0));
  const auto silent = run_until(e, 3.9);
  EXPECT_TRUE(silent.empty());
  const auto resumed = run_until(e, 4.2);
  ASSERT_FALSE(resumed.empty());
  EXPECT_GE(resumed.front().t, 4.0);
}

TEST(PlantEmulator, ScheduledDisturbancesApplyAtTheirTime) {
  Scenario s = fast_tank();
  s.plant.initial_level = 232.5;
  s.events = {{1.0, {{"z", 150.0}}}};
  PlantEmulator e(s, {});
  e.start(10.0);
  e.on_frame(10.0, setpoint((232.5 - 192.05) / 8.09));
  (void)run_until(e, 10.9);
  EXPECT_NEAR(e.level(), 232.5, 1e-9);
  (void)run_until(e, 30.0);
  EXPECT_LT(e.level(), 215.0);
}

}  // namespace
}  // namespace abcd::sim
