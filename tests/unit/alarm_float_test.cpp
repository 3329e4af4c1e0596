// The alarm floats of a loop: the high float above the upper control switch and the low one
// below the lower switch override the controller and the mode (except off), latch an alarm
// until clear-fault, and contradict the control switches only as a sensor fault.
#include <gtest/gtest.h>

#include <algorithm>
#include <string>

#include "abcd/daemon/loop.hpp"

namespace abcd::daemon {
namespace {

// A sump: the pump empties it; full output when it floods, off when it runs dry.
LoopParams sump() {
  LoopParams p;
  p.name = "sump";
  p.duty = Duty::kEmpty;
  p.actuator = {0.0, 10.0};
  p.safe_output = 10.0;
  p.switch_timeout = 0.5;
  p.high_alarm = {true, 10.0};
  p.low_alarm = {true, 0.0};
  p.max_starts_per_hour = 1;
  return p;
}

constexpr SwitchState kInBand{true, false};
constexpr SwitchState kAbove{true, true};
constexpr SwitchState kBelow{false, false};
constexpr AlarmFloats kQuiet{false, true};        // high dry, low wet
constexpr AlarmFloats kFlooding{true, true};      // high wet
constexpr AlarmFloats kRunningDry{false, false};  // low dry

TEST(AlarmFloat, TheHighFloatForcesItsOutputWhateverTheModeButOffAndLatches) {
  Loop loop(sump());
  loop.start(0.0);
  loop.on_switches(0.1, kInBand, kQuiet);
  loop.on_command(0.2, Command::kManual, 3.0);
  EXPECT_EQ(loop.output(), 3.0);
  loop.on_switches(0.3, kAbove, kFlooding);
  EXPECT_EQ(loop.output(), 10.0);
  EXPECT_EQ(loop.status().phase, StatusPhase::kAlarm);
  EXPECT_EQ(loop.alarms(), alarm::kHigh | alarm::kHighLatched);
  EXPECT_EQ(loop.faults() & fault::kSensor, 0);
  // Off is the one thing an operator can still do with a flooding pit.
  loop.on_command(0.4, Command::kOff, 0.0);
  EXPECT_EQ(loop.output(), 0.0);
  loop.on_command(0.5, Command::kManual, 3.0);
  EXPECT_EQ(loop.output(), 10.0);
  // The float goes dry again: back to manual, the alarm still latched until clear-fault.
  loop.on_switches(0.6, kAbove, kQuiet);
  EXPECT_EQ(loop.output(), 3.0);
  EXPECT_EQ(loop.alarms(), alarm::kHighLatched);
  loop.on_command(0.7, Command::kClearFault, 0.0);
  EXPECT_EQ(loop.alarms(), 0);
  const auto messages = loop.take_fault_messages();
  EXPECT_EQ(std::count_if(messages.begin(), messages.end(),
                          [](const std::string& m) {
                            return m.find("alarm: the high-level float is wet") == 0;
                          }),
            1);
  EXPECT_EQ(std::count(messages.begin(), messages.end(), "cleared: alarms acknowledged by command"),
            1);
}

TEST(AlarmFloat, TheLowFloatStopsADryRunningPumpAndClearFaultKeepsAnAlarmThatStillHolds) {
  Loop loop(sump());
  loop.start(0.0);
  loop.on_switches(0.1, kAbove, kQuiet);
  EXPECT_EQ(loop.output(), 10.0);  // emptying from above the band: full speed
  loop.on_switches(0.2, kBelow, kRunningDry);
  EXPECT_EQ(loop.output(), 0.0);
  EXPECT_EQ(loop.alarms(), alarm::kLow | alarm::kLowLatched);
  loop.on_command(0.3, Command::kClearFault, 0.0);
  EXPECT_EQ(loop.alarms(), alarm::kLow | alarm::kLowLatched);
  EXPECT_EQ(loop.output(), 0.0);
  std::string line;
  loop.append_summary(line);
  EXPECT_NE(line.find("LOW-LEVEL"), std::string::npos) << line;
}

TEST(AlarmFloat, AHighFloatWetWithTheUpperSwitchDryIsASensorFaultNotAnOverride) {
  Loop loop(sump());
  loop.start(0.0);
  loop.on_switches(0.1, kInBand, kQuiet);
  loop.on_switches(0.2, kInBand, kFlooding);
  EXPECT_NE(loop.faults() & fault::kSensor, 0);
  EXPECT_EQ(loop.output(), 10.0);  // the safe output, as for any sensor fault
  EXPECT_EQ(loop.status().phase, StatusPhase::kFailSafe);
  loop.on_switches(0.3, kInBand, kQuiet);
  EXPECT_EQ(loop.faults() & fault::kSensor, 0);
  // The same for a low float dry under a wet lower switch.
  loop.on_switches(0.4, kInBand, kRunningDry);
  EXPECT_NE(loop.faults() & fault::kSensor, 0);
}

TEST(AlarmFloat, TheHighFloatStartsThePumpThatPumpProtectionWouldRefuse) {
  LoopParams p = sump();
  p.safe_output = 0.0;  // stopped until the first switch frame, so that its start counts
  Loop loop(p);
  loop.start(0.0);
  loop.on_switches(0.1, kAbove, kQuiet);  // start 1 of 1 per hour
  loop.on_switches(30.0, kBelow, kQuiet);
  ASSERT_EQ(loop.output(), 0.0);
  loop.on_switches(60.0, kAbove, kQuiet);
  EXPECT_EQ(loop.output(), 0.0);  // refused: one start an hour
  loop.on_switches(61.0, kAbove, kFlooding);
  EXPECT_EQ(loop.output(), 10.0);
}

TEST(AlarmFloat, StaleFloatsOverrideNothing) {
  Loop loop(sump());
  loop.start(0.0);
  loop.on_switches(0.1, kAbove, kFlooding);
  EXPECT_EQ(loop.status().phase, StatusPhase::kAlarm);
  loop.on_tick(1.0);  // no switch frame for longer than the timeout
  EXPECT_NE(loop.faults() & fault::kSwitchTimeout, 0);
  EXPECT_NE(loop.status().phase, StatusPhase::kAlarm);
}

TEST(AlarmFloat, AnUnfittedFloatIsIgnoredAndAnOutputOutsideTheRangeIsRefused) {
  LoopParams p = sump();
  p.high_alarm.fitted = false;
  Loop loop(p);
  loop.start(0.0);
  loop.on_switches(0.1, kInBand, kFlooding);
  EXPECT_EQ(loop.alarms() & alarm::kHigh, 0);
  EXPECT_EQ(loop.faults() & fault::kSensor, 0);
  p.high_alarm = {true, 11.0};
  EXPECT_THROW(Loop{p}, std::invalid_argument);
}

}  // namespace
}  // namespace abcd::daemon
