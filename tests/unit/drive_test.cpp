// A loop's drive: the run-enable that follows the pump, the fault contact that makes a
// tripped drive a pump fault at once, and the run contact whose absence is one after its
// timeout. Both faults take the no-progress stop's path: fault bit 2, locked out until
// clear-fault.
#include <gtest/gtest.h>

#include <algorithm>
#include <string>

#include "abcd/daemon/loop.hpp"

namespace abcd::daemon {
namespace {

namespace drive = protocol::drive;

LoopParams driven_tank() {
  LoopParams p;
  p.name = "tank";
  p.actuator = {0.0, 10.0};
  p.switch_timeout = 5.0;
  p.drive = {true, true, true, 2.0};
  return p;
}

constexpr SwitchState kEmpty{false, false};
constexpr DriveContacts kRunning{true, false};
constexpr DriveContacts kStopped{false, false};
constexpr DriveContacts kTripped{false, true};

bool said(Loop& loop, const std::string& text) {
  const auto messages = loop.take_fault_messages();
  return std::any_of(messages.begin(), messages.end(),
                     [&](const std::string& m) { return m.find(text) != std::string::npos; });
}

// An empty tank: the first half-cycle fills at full output, the drive running.
Loop filling(LoopParams params = driven_tank()) {
  Loop loop(std::move(params));
  loop.start(0.0);
  loop.on_drive(0.0, kStopped);
  loop.on_switches(0.1, kEmpty);
  loop.on_drive(0.2, kRunning);
  return loop;
}

TEST(Drive, TheRunEnableIsOnExactlyWhileTheOutputIsAboveTheActuatorMinimum) {
  EXPECT_FALSE(pump_on(0.0, {0.0, 10.0}));
  EXPECT_TRUE(pump_on(0.001, {0.0, 10.0}));
  EXPECT_FALSE(pump_on(2.0, {2.0, 10.0}));
  Loop loop = filling();
  EXPECT_EQ(loop.output(), 10.0);
  EXPECT_TRUE(loop.run_enable());
  EXPECT_EQ(loop.status().drive, drive::kRunEnable | drive::kRunning);
  loop.on_command(1.0, Command::kOff, 0.0);
  EXPECT_EQ(loop.output(), 0.0);
  EXPECT_FALSE(loop.run_enable());
  loop.on_command(2.0, Command::kManual, 3.0);
  EXPECT_TRUE(loop.run_enable());
  loop.on_command(3.0, Command::kManual, 0.0);  // a manual stop
  EXPECT_FALSE(loop.run_enable());
}

TEST(Drive, TheRunEnableIsOffAtTheFailSafeOutputOfTheMinimum) {
  Loop loop = filling();
  ASSERT_TRUE(loop.run_enable());
  loop.on_tick(6.0);  // no switch frame for the switch timeout: fail-safe at safe_output 0
  EXPECT_EQ(loop.status().phase, StatusPhase::kFailSafe);
  EXPECT_FALSE(loop.run_enable());
}

TEST(Drive, ATrippedDriveIsAPumpFaultAtOnceLockedOutUntilClearFault) {
  Loop loop = filling();
  (void)loop.take_fault_messages();
  loop.on_drive(1.0, kTripped);
  EXPECT_EQ(loop.output(), 0.0);
  EXPECT_FALSE(loop.run_enable());
  EXPECT_NE(loop.faults() & fault::kNoProgress, 0);
  EXPECT_EQ(loop.status().alarms, alarm::kDryRunStop | alarm::kLockedOut);
  EXPECT_EQ(loop.status().drive, drive::kFaultInput | drive::kTripped);
  EXPECT_TRUE(said(loop, "the drive's fault contact says it tripped"));
  std::string line;
  loop.append_summary(line);
  EXPECT_NE(line.find("LOCKED-OUT"), std::string::npos) << line;
  EXPECT_NE(line.find("drive_tripped"), std::string::npos) << line;
  // No retry, however long: a locked-out pump waits for the operator.
  for (Seconds t = 2.0; t < 4000.0; t += 1.0) {
    loop.on_switches(t, kEmpty);
    loop.on_tick(t);
  }
  EXPECT_EQ(loop.output(), 0.0);
  // Clear-fault while the drive is still tripped: it trips again at once.
  loop.on_command(4000.0, Command::kClearFault, 0.0);
  EXPECT_EQ(loop.output(), 0.0);
  EXPECT_NE(loop.status().drive & drive::kTripped, 0);
  // Reset at the drive, then clear-fault: control again.
  loop.on_drive(4001.0, kStopped);
  EXPECT_EQ(loop.output(), 0.0);  // latched
  loop.on_command(4002.0, Command::kClearFault, 0.0);
  EXPECT_EQ(loop.output(), 10.0);
  EXPECT_EQ(loop.faults() & fault::kNoProgress, 0);
  EXPECT_EQ(loop.status().alarms, 0);
  EXPECT_EQ(loop.status().drive, drive::kRunEnable);
  EXPECT_TRUE(said(loop, "drive fault acknowledged"));
}

TEST(Drive, ATripOverridesAnAlarmFloatsOutput) {
  LoopParams p = driven_tank();
  p.duty = Duty::kEmpty;
  p.high_alarm = {true, 10.0};
  Loop loop(p);
  loop.start(0.0);
  loop.on_drive(0.0, kRunning);
  loop.on_switches(0.1, {true, true}, {true, true});
  ASSERT_EQ(loop.status().phase, StatusPhase::kAlarm);
  loop.on_drive(1.0, kTripped);
  EXPECT_EQ(loop.output(), 0.0);
  EXPECT_FALSE(loop.run_enable());
}

TEST(Drive, NoRunContactForItsTimeoutWhileCommandedOnIsAPumpFault) {
  Loop loop(driven_tank());
  loop.start(0.0);
  loop.on_drive(0.0, kStopped);
  loop.on_switches(0.5, kEmpty);
  ASSERT_TRUE(loop.run_enable());
  EXPECT_DOUBLE_EQ(loop.next_deadline(), 2.5);
  loop.on_tick(2.4);
  EXPECT_EQ(loop.faults() & fault::kNoProgress, 0);
  loop.on_tick(2.5);
  EXPECT_NE(loop.faults() & fault::kNoProgress, 0);
  EXPECT_EQ(loop.status().drive, drive::kNoRunFeedback);
  EXPECT_EQ(loop.output(), 0.0);
  EXPECT_TRUE(said(loop, "no run feedback"));
  loop.on_command(3.0, Command::kClearFault, 0.0);
  EXPECT_EQ(loop.output(), 10.0);
  // The contact comes in time now: no fault.
  loop.on_drive(3.5, kRunning);
  loop.on_switches(4.0, kEmpty);
  loop.on_tick(8.0);
  EXPECT_EQ(loop.faults() & fault::kNoProgress, 0);
  loop.on_switches(9.0, kEmpty);
  // It opens while the pump runs: the timeout counts from then.
  loop.on_drive(11.0, kStopped);
  EXPECT_DOUBLE_EQ(loop.next_deadline(), 13.0);
}

TEST(Drive, ContactsThatAreNotWiredSayNothing) {
  LoopParams p = driven_tank();
  p.drive = {true, false, false, 2.0};
  Loop loop = filling(p);
  loop.on_drive(1.0, kTripped);
  loop.on_switches(4.0, kEmpty);
  loop.on_tick(8.0);
  EXPECT_EQ(loop.output(), 10.0);
  EXPECT_EQ(loop.status().drive, drive::kRunEnable);
}

TEST(Drive, ARunFeedbackTimeoutMustBePositive) {
  LoopParams p = driven_tank();
  p.drive.run_feedback_timeout = 0.0;
  EXPECT_THROW(Loop{p}, std::invalid_argument);
}

}  // namespace
}  // namespace abcd::daemon
