// A loop's pump policies: the no-progress stop with its retries and lock-out, the maximum
// run time at full output, the minimum run time, and manual mode's timeout.
#include <gtest/gtest.h>

#include <algorithm>
#include <string>

#include "abcd/daemon/loop.hpp"

namespace abcd::daemon {
namespace {

// A tank with no model yet: the first half-cycle rises at full output, and a pump that
// moves nothing never makes the upper switch wet.
LoopParams tank() {
  LoopParams p;
  p.name = "tank";
  p.actuator = {0.0, 10.0};
  p.switch_timeout = 5.0;
  p.max_run_time = 60.0;
  p.no_progress = {NoProgressAction::kStop, 300.0, 2};
  return p;
}

constexpr SwitchState kEmpty{false, false};
constexpr SwitchState kInBand{true, false};

// Switch frames every second, all saying `state`, from `from` to `to`.
void frames(Loop& loop, Seconds from, Seconds to, SwitchState state) {
  for (Seconds t = from; t <= to + 1e-9; t += 1.0) {
    loop.on_tick(t);
    loop.on_switches(t, state);
  }
}

bool said(Loop& loop, const std::string& text) {
  const auto messages = loop.take_fault_messages();
  return std::any_of(messages.begin(), messages.end(),
                     [&](const std::string& m) { return m.find(text) != std::string::npos; });
}

TEST(PumpPolicy, FullOutputTooLongStopsThePumpRetriesAndLocksOutAfterItsTries) {
  Loop loop(tank());
  loop.start(0.0);
  frames(loop, 0.0, 59.0, kEmpty);
  EXPECT_EQ(loop.output(), 10.0);
  frames(loop, 60.0, 61.0, kEmpty);
  EXPECT_EQ(loop.output(), 0.0);
  EXPECT_NE(loop.faults() & fault::kNoProgress, 0);
  EXPECT_EQ(loop.status().alarms, alarm::kDryRunStop);
  EXPECT_TRUE(said(loop, "pump stopped: try 1 of 2 in 300 s"));
  // The retry after 300 s, and the stop after another minute without progress: twice.
  frames(loop, 62.0, 359.0, kEmpty);
  EXPECT_EQ(loop.output(), 0.0);
  EXPECT_LE(loop.next_deadline(), 360.0 + 1e-9);
  frames(loop, 360.0, 361.0, kEmpty);
  EXPECT_EQ(loop.output(), 10.0);
  EXPECT_EQ(loop.faults() & fault::kNoProgress, 0);
  frames(loop, 362.0, 425.0, kEmpty);
  EXPECT_EQ(loop.output(), 0.0);
  frames(loop, 426.0, 785.0, kEmpty);
  EXPECT_EQ(loop.output(), 0.0);
  EXPECT_EQ(loop.status().alarms, alarm::kDryRunStop | alarm::kLockedOut);
  EXPECT_TRUE(said(loop, "locked out after 2 tries"));
  std::string line;
  loop.append_summary(line);
  EXPECT_NE(line.find("LOCKED-OUT"), std::string::npos) << line;
  // Locked out: no retry, whatever the wait, until clear-fault.
  frames(loop, 786.0, 2000.0, kEmpty);
  EXPECT_EQ(loop.output(), 0.0);
  loop.on_command(2000.5, Command::kClearFault, 0.0);
  EXPECT_EQ(loop.output(), 10.0);
  EXPECT_EQ(loop.status().alarms, 0);
}

TEST(PumpPolicy, ProgressDuringARetryResetsTheTries) {
  Loop loop(tank());
  loop.start(0.0);
  frames(loop, 0.0, 61.0, kEmpty);
  ASSERT_EQ(loop.output(), 0.0);
  frames(loop, 62.0, 370.0, kEmpty);  // retried at 360
  ASSERT_EQ(loop.output(), 10.0);
  (void)loop.take_fault_messages();
  frames(loop, 371.0, 372.0, kInBand);  // the level rises: the pump works again
  frames(loop, 373.0, 374.0, kEmpty);   // and falls: the controller rises at full output
  ASSERT_EQ(loop.output(), 10.0);
  // The next verdict is the first try again, not the lock-out.
  frames(loop, 375.0, 440.0, kEmpty);
  EXPECT_EQ(loop.output(), 0.0);
  EXPECT_EQ(loop.status().alarms, alarm::kDryRunStop);
  EXPECT_TRUE(said(loop, "pump stopped: try 1 of 2"));
}

TEST(PumpPolicy, TheMaximumRunTimeNeverLeavesADeadlineInThePast) {
  LoopParams p = tank();
  p.no_progress.action = NoProgressAction::kLog;
  p.high_alarm = {true, 0.0};  // a fill loop: the high float stops the pump
  p.low_alarm = {true, 10.0};  // and the low one runs it at full speed
  Loop loop(p);
  loop.start(0.0);
  for (Seconds t = 0.0; t <= 200.0; t += 1.0) {
    loop.on_tick(t);
    loop.on_switches(t, kEmpty, {false, t < 100.0});
    EXPECT_GT(loop.next_deadline(), t) << "at " << t << " s";
  }
  EXPECT_EQ(loop.output(), 10.0);
}

TEST(PumpPolicy, SwitchesMovedByTheInflowWhileStoppedDoNotEndTheStop) {
  LoopParams p = tank();
  p.duty = Duty::kEmpty;  // a sump: full output while the pit is full
  Loop loop(p);
  loop.start(0.0);
  frames(loop, 0.0, 61.0, {true, true});
  ASSERT_EQ(loop.output(), 0.0);
  frames(loop, 62.0, 100.0, {true, false});  // it drains by itself (or the float moves)
  EXPECT_EQ(loop.output(), 0.0);
  EXPECT_NE(loop.faults() & fault::kNoProgress, 0);
}

TEST(PumpPolicy, TheLogActionOnlyReports) {
  LoopParams p = tank();
  p.no_progress.action = NoProgressAction::kLog;
  Loop loop(p);
  loop.start(0.0);
  frames(loop, 0.0, 100.0, kEmpty);
  EXPECT_EQ(loop.output(), 10.0);
  EXPECT_NE(loop.faults() & fault::kNoProgress, 0);
  EXPECT_EQ(loop.status().alarms, 0);
}

TEST(PumpPolicy, ManualModeReturnsToAutoAfterItsTimeout) {
  LoopParams p = tank();
  p.manual_timeout = 120.0;
  p.max_run_time = 0.0;
  Loop loop(p);
  loop.start(0.0);
  frames(loop, 0.0, 2.0, kInBand);
  loop.on_command(2.5, Command::kManual, 3.0);
  frames(loop, 3.0, 122.0, kInBand);
  EXPECT_EQ(loop.mode(), Mode::kManual);
  EXPECT_EQ(loop.output(), 3.0);
  EXPECT_LE(loop.next_deadline(), 122.5 + 1e-9);
  frames(loop, 123.0, 124.0, kInBand);
  EXPECT_EQ(loop.mode(), Mode::kAuto);
  EXPECT_TRUE(said(loop, "manual mode timed out after 120 s"));
}

TEST(PumpPolicy, OnceStartedThePumpRunsItsMinimumTimeUnlessTurnedOff) {
  LoopParams p = tank();
  p.min_run_time = 30.0;
  p.max_run_time = 0.0;
  Loop loop(p);
  loop.start(0.0);
  loop.on_switches(0.0, kEmpty);
  ASSERT_EQ(loop.output(), 10.0);  // started
  loop.on_command(1.0, Command::kManual, 0.0);
  EXPECT_EQ(loop.output(), 10.0);  // manual 0 waits for the minimum run time
  EXPECT_LE(loop.next_deadline(), 30.0 + 1e-9);
  loop.on_tick(30.0);
  EXPECT_EQ(loop.output(), 0.0);
  loop.on_command(31.0, Command::kManual, 5.0);
  ASSERT_EQ(loop.output(), 5.0);
  loop.on_command(32.0, Command::kOff, 0.0);
  EXPECT_EQ(loop.output(), 0.0);  // off is never delayed
}

TEST(PumpPolicy, RunTimesOutOfRangeAreRefused) {
  LoopParams p = tank();
  p.no_progress.max_tries = -1;
  EXPECT_THROW(Loop{p}, std::invalid_argument);
  p = tank();
  p.manual_timeout = -1.0;
  EXPECT_THROW(Loop{p}, std::invalid_argument);
}

}  // namespace
}  // namespace abcd::daemon
