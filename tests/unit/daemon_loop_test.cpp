#include "abcd/daemon/loop.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <memory>

#include "abcd/plant/plant.hpp"
#include "abcd/plant/station.hpp"

namespace abcd::daemon {
namespace {

LoopParams params() {
  LoopParams p;
  p.name = "tank";
  p.actuator = {0.0, 10.0};
  p.safe_output = 2.0;
  p.switch_timeout = 0.5;
  return p;
}

// The seed's switches at 217.5 and 247.5 mm, each with 2.5 mm of hysteresis.
void follow_switches(double y, SwitchState& state) {
  if (!state.lower && y > 220.0) state.lower = true;
  if (state.lower && y < 215.0) state.lower = false;
  if (!state.upper && y > 250.0) state.upper = true;
  if (state.upper && y < 245.0) state.upper = false;
}

// Feeds the loop switch frames every 100 ms from an exact plant driven by the
// loop's own output, until `until`.
void run_plant(Loop& loop, plant::Plant& tank, SwitchState& state, Seconds& t, Seconds until) {
  // NOLINTNEXTLINE(clang-analyzer-security.FloatLoopCounter): until a time, not a step count
  for (; t < until; t += 0.1) {
    tank.advance(0.1, loop.output());
    follow_switches(tank.level(), state);
    loop.on_tick(t);
    loop.on_switches(t, state);
    ASSERT_GE(loop.output(), 0.0);
    ASSERT_LE(loop.output(), 10.0);
  }
}

TEST(DaemonLoop, SafeOutputUntilTheFirstSwitchFrame) {
  Loop loop(params());
  loop.start(0.0);
  EXPECT_EQ(loop.output(), 2.0);
  EXPECT_NE(loop.faults() & fault::kSwitchTimeout, 0);
  EXPECT_EQ(loop.status().phase, StatusPhase::kFailSafe);
  loop.on_switches(0.1, {false, false});
  EXPECT_EQ(loop.faults() & fault::kSwitchTimeout, 0);
  EXPECT_EQ(loop.output(), 10.0);  // the controller's cycle 0 rises at full range
}

TEST(DaemonLoop, LearnsAndHoldsThePlantLikeTheControllerAlone) {
  Loop loop(params());
  loop.start(0.0);
  plant::FirstOrderPlant tank(5.0, 8.09, 192.05, 200.0);
  SwitchState state;
  Seconds t = 0.1;
  run_plant(loop, tank, state, t, 400.0);
  EXPECT_EQ(loop.controller().phase(), control::Phase::kConstant);
  EXPECT_NEAR(loop.output(), (232.5 - 192.05) / 8.09, 0.05);
  EXPECT_EQ(loop.faults(), 0);
}

TEST(DaemonLoop, AnEmptyingLoopLearnsAndHoldsASump) {
  LoopParams p = params();
  p.duty = Duty::kEmpty;
  Loop loop(p);
  loop.start(0.0);
  plant::FirstOrderPlant pit(5.0, 8.09, 265.0, 255.0, Duty::kEmpty);
  SwitchState state;
  Seconds t = 0.1;
  run_plant(loop, pit, state, t, 400.0);
  EXPECT_EQ(loop.controller().phase(), control::Phase::kConstant);
  EXPECT_NEAR(loop.output(), (265.0 - 232.5) / 8.09, 0.05);
  EXPECT_EQ(loop.faults(), 0);
}

// A lift-station pit behind the daemon's pump protection: a minimum run time keeps the pump
// at its last speed where the controller stops it. What the pit got is what the integrating
// model's correction adds up, so the μ* it finds after the inflow step is the plant's.
TEST(DaemonLoop, AnIntegratingPitsCorrectionCountsTheOutputThePumpProtectionApplied) {
  LoopParams p = params();
  p.duty = Duty::kEmpty;
  p.min_run_time = 150.0;
  Loop loop(p);
  loop.start(0.0);
  plant::SumpParams sump;
  sump.inflow = 0.3;
  sump.max_outflow = 1.0;
  sump.dead_input = 2.0;
  plant::SumpPlant pit(sump, 232.0);
  SwitchState state;
  Seconds t = 0.1;
  run_plant(loop, pit, state, t, 8000.0);
  pit.set_parameter("inflow", 0.45);
  run_plant(loop, pit, state, t, 20000.0);
  const auto& model = loop.controller().model();
  ASSERT_TRUE(model.has_value());
  ASSERT_TRUE(model->integrating());
  EXPECT_EQ(loop.controller().phase(), control::Phase::kConstant);
  EXPECT_NEAR(model->mu_star, 2.0 + 0.45 * 8.0, 0.05) << loop.controller().disturbances();
}

TEST(DaemonLoop, HoldsMuStarOnlyAsLongAsTheModelAllowsThenGoesSafe) {
  Loop loop(params());
  loop.start(0.0);
  plant::FirstOrderPlant tank(5.0, 8.09, 192.05, 200.0);
  SwitchState state;
  Seconds t = 0.1;
  run_plant(loop, tank, state, t, 400.0);
  ASSERT_EQ(loop.controller().phase(), control::Phase::kConstant);
  const double mu = loop.output();
  const auto& model = *loop.controller().model();
  const Seconds hold = 0.5 * std::min(model.rise_time(10.0), model.fall_time(0.0));
  // The switch frames stop.
  const Seconds last = t - 0.1;
  // NOLINTNEXTLINE(clang-analyzer-security.FloatLoopCounter): until a time, not a step count
  for (Seconds s = t; s < last + hold - 0.05; s += 0.05) {
    loop.on_tick(s);
    EXPECT_EQ(loop.output(), mu);
  }
  EXPECT_NE(loop.faults() & fault::kSwitchTimeout, 0);
  loop.on_tick(last + hold + 0.01);
  EXPECT_EQ(loop.output(), 2.0);
  const auto messages = loop.take_fault_messages();
  ASSERT_FALSE(messages.empty());
  EXPECT_EQ(messages.back(), "fault: switch frames stopped arriving");
}

TEST(DaemonLoop, SafeOutputLearnedIsTheOutputThatHeldTheLevelOnceConstant) {
  LoopParams p = params();
  p.safe_output = 0.0;
  p.safe_output_learned = true;
  Loop loop(p);
  loop.start(0.0);
  EXPECT_EQ(loop.output(), 0.0);  // nothing held yet: the configured value
  plant::FirstOrderPlant tank(5.0, 8.09, 192.05, 200.0);
  SwitchState state;
  Seconds t = 0.1;
  run_plant(loop, tank, state, t, 400.0);
  ASSERT_EQ(loop.controller().phase(), control::Phase::kConstant);
  const double mu = loop.output();
  EXPECT_EQ(loop.safe_output(), mu);
  // The switch frames stop for good: the loop holds μ* past the model's limit, as the
  // module would.
  for (Seconds s = t; s < t + 120.0; s += 1.0) loop.on_tick(s);
  EXPECT_NE(loop.faults() & fault::kSwitchTimeout, 0);
  EXPECT_EQ(loop.status().phase, StatusPhase::kFailSafe);
  EXPECT_EQ(loop.output(), mu);

  // Started warm, it holds the kept model's μ* before anything is measured.
  Loop warm(p);
  warm.start_warm(0.0, *loop.controller().model());
  EXPECT_EQ(warm.output(), loop.controller().model()->mu_star);
}

TEST(DaemonLoop, ImpossibleCombinationIsASensorFaultWithTheSafeOutput) {
  Loop loop(params());
  loop.start(0.0);
  loop.on_switches(0.1, {true, false});
  loop.on_switches(0.2, {false, true});
  EXPECT_NE(loop.faults() & fault::kSensor, 0);
  EXPECT_EQ(loop.output(), 2.0);
  loop.on_switches(0.3, {true, false});
  EXPECT_EQ(loop.faults() & fault::kSensor, 0);
}

TEST(DaemonLoop, CommandsOffManualAndAuto) {
  Loop loop(params());
  loop.start(0.0);
  loop.on_switches(0.1, {false, false});
  loop.on_command(0.2, Command::kManual, 4.5);
  EXPECT_EQ(loop.output(), 4.5);
  EXPECT_EQ(loop.status().phase, StatusPhase::kManual);
  loop.on_command(0.3, Command::kManual, 99.0);
  EXPECT_EQ(loop.output(), 10.0);  // clamped to the actuator
  loop.on_command(0.4, Command::kOff, 0.0);
  EXPECT_EQ(loop.output(), 0.0);
  loop.on_command(0.5, Command::kAuto, 0.0);
  EXPECT_EQ(loop.output(), 10.0);
}

TEST(DaemonLoop, SlewRateLimitsEveryChange) {
  LoopParams p = params();
  p.slew_rate = 2.0;  // units per second
  Loop loop(p);
  loop.start(0.0);
  loop.on_switches(0.0, {false, false});  // wants 10 from the safe 2
  EXPECT_EQ(loop.output(), 2.0);
  for (int tick = 0; tick <= 10; ++tick) {
    const Seconds t = 0.1 * tick;
    loop.on_switches(t, {false, false});  // the I/O node keeps reporting
    loop.on_tick(t);
  }
  EXPECT_NEAR(loop.output(), 4.0, 1e-9);
  EXPECT_LE(loop.next_deadline(), 1.1);
}

TEST(DaemonLoop, PumpProtectionRefusesStartsBeyondTheLimitAndCountsThem) {
  LoopParams p = params();
  p.safe_output = 0.0;
  p.max_starts_per_hour = 2;
  Loop loop(p);
  loop.start(0.0);
  for (int i = 0; i < 4; ++i) {
    loop.on_command(10.0 * i, Command::kManual, 5.0);
    loop.on_command(10.0 * i + 5.0, Command::kOff, 0.0);
  }
  EXPECT_EQ(loop.pump_starts(), 2U);
  EXPECT_EQ(loop.starts_refused(), 2U);
  EXPECT_NE(loop.faults() & fault::kPumpProtection, 0);
  loop.on_command(50.0, Command::kClearFault, 0.0);
  loop.on_command(51.0, Command::kManual, 5.0);
  EXPECT_EQ(loop.output(), 5.0);
}

TEST(DaemonLoop, MinimumOffTimeDelaysTheNextStart) {
  LoopParams p = params();
  p.safe_output = 0.0;
  p.min_off_time = 30.0;
  Loop loop(p);
  loop.start(0.0);
  loop.on_command(40.0, Command::kManual, 5.0);
  loop.on_command(50.0, Command::kOff, 0.0);
  loop.on_command(60.0, Command::kManual, 5.0);
  EXPECT_EQ(loop.output(), 0.0);
  EXPECT_LE(loop.next_deadline(), 80.0);
  loop.on_tick(80.0);
  EXPECT_EQ(loop.output(), 5.0);
}

TEST(DaemonLoop, SwitchFlippingFasterThanThePlantIsASensorFault) {
  LoopParams p = params();
  p.min_switch_interval = 2.0;
  Loop loop(p);
  loop.start(0.0);
  loop.on_switches(0.0, {false, false});
  loop.on_switches(10.0, {true, false});
  loop.on_switches(11.0, {false, false});  // 1 s later: no float moves 2·h that fast
  EXPECT_NE(loop.faults() & fault::kSensor, 0);
  EXPECT_EQ(loop.output(), 2.0);
}

TEST(DaemonLoop, CountsRunTimeStartsEnergyAndTimeInEachPhaseAndContinuesAfterARestart) {
  LoopParams p = params();
  p.safe_output = 0.0;
  Loop loop(p);
  loop.start(0.0);                               // no switch frame: fail-safe, pump off
  loop.on_command(10.0, Command::kManual, 5.0);  // half speed from 10 s
  loop.on_tick(70.0);
  loop.on_command(70.0, Command::kOff, 0.0);
  loop.on_tick(100.0);
  const RunCounters& c = loop.counters();
  const auto in = [&c](StatusPhase phase) { return c.in_phase[static_cast<std::size_t>(phase)]; };
  EXPECT_EQ(c.pump_starts, 1U);
  EXPECT_DOUBLE_EQ(c.pump_run, 60.0);
  EXPECT_DOUBLE_EQ(c.full_speed_equivalent, 60.0 * 0.5 * 0.5 * 0.5);  // power goes with speed³
  EXPECT_DOUBLE_EQ(in(StatusPhase::kFailSafe), 10.0);
  EXPECT_DOUBLE_EQ(in(StatusPhase::kManual), 60.0);
  EXPECT_DOUBLE_EQ(in(StatusPhase::kOff), 30.0);

  Loop restarted(p);  // what a restart from the state file does
  restarted.restore_counters(c);
  restarted.start(500.0);
  restarted.on_tick(510.0);
  EXPECT_EQ(restarted.counters().pump_starts, 1U);
  EXPECT_DOUBLE_EQ(restarted.counters().pump_run, 60.0);
  EXPECT_DOUBLE_EQ(restarted.counters().in_phase[static_cast<std::size_t>(StatusPhase::kFailSafe)],
                   20.0);  // not the 400 s the daemon was away
}

// The flows from the loop's model against the plant's truth: the level units per band come
// out as the switches' distance, the same for the pump's flow and the demand it meets; the
// pumped volume and the commissioned gain survive a restart, and clear-fault keeps them.
TEST(DaemonLoop, ReportsFlowsFromItsModelAndKeepsThePumpedVolumeAcrossARestart) {
  LoopParams p = params();
  p.band_volume = 0.6;
  Loop loop(p);
  loop.start(0.0);
  EXPECT_FALSE(loop.flows().flows());
  plant::FirstOrderPlant tank(5.0, 8.09, 192.05, 200.0);
  SwitchState state;
  Seconds t = 0.1;
  run_plant(loop, tank, state, t, 600.0);
  ASSERT_EQ(loop.controller().phase(), control::Phase::kConstant);
  const auto& flows = loop.flows().flows();
  ASSERT_TRUE(flows);
  // Level units per band: the level turns at the upper switch going on (250) and the lower
  // going off (215), 35 units apart.
  const double per_band = tank.pump_flow(loop.output()) / flows->pump_flow(loop.output());
  EXPECT_NEAR(per_band, 35.0, 0.05 * 35.0);
  EXPECT_NEAR(tank.external_flow() / flows->external_flow(), per_band, 0.05 * per_band);
  ASSERT_TRUE(loop.flows().commissioned_gain());
  EXPECT_EQ(loop.counters().commissioned_gain, loop.flows().commissioned_gain());
  // Pumped: what the pump moved in 600 s, near its mean flow times the time.
  const double pumped = loop.counters().pumped_bands;
  EXPECT_GT(pumped, 0.5 * 600.0 * flows->external_flow());
  EXPECT_LT(pumped, 2.0 * 600.0 * flows->external_flow());
  EXPECT_EQ(loop.flows().capacity_change(), control::CapacityChange::kNone);

  Loop restarted(p);
  restarted.restore_counters(loop.counters());
  EXPECT_DOUBLE_EQ(restarted.flows().pumped_bands(), pumped);
  EXPECT_EQ(restarted.flows().commissioned_gain(), loop.flows().commissioned_gain());
  restarted.on_command(1.0, Command::kClearFault, 0.0);
  EXPECT_DOUBLE_EQ(restarted.flows().pumped_bands(), pumped);
}

TEST(DaemonLoop, TheFirstStartAfterARestartWaitsItsHoldButAnAlarmFloatDoesNot) {
  LoopParams p = params();
  p.duty = Duty::kEmpty;
  p.restart_delay = 30.0;
  Loop loop(p);
  loop.start(0.0);
  EXPECT_EQ(loop.output(), 2.0);  // the safe output until the first switch frame
  loop.hold_first_start(0.0, 12.5);
  EXPECT_EQ(loop.output(), 0.0) << "held, the safe output waits too";
  const auto messages = loop.take_fault_messages();
  ASSERT_FALSE(messages.empty());
  EXPECT_EQ(messages.back(), "the pump's first start waits 12.5 s (restart_delay_s)");
  loop.on_switches(0.1, {true, true});  // a full pit: the controller wants the pump
  EXPECT_EQ(loop.output(), 0.0);
  EXPECT_LE(loop.next_deadline(), 12.5);
  for (Seconds t = 0.2; t < 12.45; t += 0.1) {
    loop.on_tick(t);
    loop.on_switches(t, {true, true});
    ASSERT_EQ(loop.output(), 0.0) << t;
  }
  loop.on_tick(12.5);
  EXPECT_GT(loop.output(), 0.0);
  EXPECT_EQ(loop.pump_starts(), 1U);
  EXPECT_EQ(loop.starts_refused(), 0U) << "a hold is no refused start";

  LoopParams with_float = p;
  with_float.high_alarm = {true, 10.0};
  Loop flooded(with_float);
  flooded.start(0.0);
  flooded.hold_first_start(0.0, 12.5);
  flooded.on_switches(0.1, {true, true}, {true, std::nullopt});
  EXPECT_EQ(flooded.output(), 10.0) << "the high float does not wait";
}

// A pit with two pumps, the second 20 % weaker; the plant's pumps run as the loop says.
struct TwoPumpPit {
  TwoPumpPit()
      : pit(std::make_unique<plant::FirstOrderPlant>(5.0, 8.09, 265.0, 255.0, Duty::kEmpty),
            {{"P1", 1.0, 0.0}, {"P2", 0.8, 0.0}}, 10.0) {}
  static LoopParams params() {
    LoopParams p = daemon::params();
    p.duty = Duty::kEmpty;
    control::StationParams station;
    station.pumps = {{"P1", 0.0}, {"P2", 0.0}};
    station.alternation = control::Alternation::kNone;
    p.station = station;
    return p;
  }
  // Like run_plant; returns the phases the loop went through.
  std::vector<control::Phase> run(Loop& loop, Seconds until) {
    std::vector<control::Phase> phases;
    // NOLINTNEXTLINE(clang-analyzer-security.FloatLoopCounter): until a time, not a step count
    for (; t < until; t += 0.1) {
      std::uint32_t running = 0;
      for (std::size_t i = 0; i < 2; ++i) {
        if (loop.pump_output(i) > 0.0) running |= 1U << i;
        EXPECT_TRUE(loop.pump_output(i) == 0.0 || loop.pump_output(i) == loop.output());
      }
      pit.set_running(running);
      pit.advance(0.1, loop.output());
      follow_switches(pit.level(), state);
      loop.on_tick(t);
      loop.on_switches(t, state);
      if (phases.empty() || phases.back() != loop.controller().phase()) {
        phases.push_back(loop.controller().phase());
      }
    }
    return phases;
  }
  plant::StationPlant pit;
  SwitchState state;
  Seconds t = 0.1;
};

TEST(DaemonLoopStation, TheDutyPumpGetsTheOutputAndAFaultedOneHandsOverWithoutRelearning) {
  TwoPumpPit plant;
  Loop loop(TwoPumpPit::params());
  loop.start(0.0);
  (void)plant.run(loop, 400.0);
  ASSERT_EQ(loop.controller().phase(), control::Phase::kConstant);
  ASSERT_NE(loop.station(), nullptr);
  EXPECT_EQ(loop.station()->duty_pump(), 0U);
  EXPECT_EQ(loop.pump_output(0), loop.output());
  EXPECT_EQ(loop.pump_output(1), 0.0);
  (void)loop.take_fault_messages();

  loop.on_pump_fault(plant.t, 0, true);
  EXPECT_EQ(loop.station()->duty_pump(), 1U);
  EXPECT_EQ(loop.pump_output(0), 0.0);
  EXPECT_GT(loop.pump_output(1), 0.0);
  const auto messages = loop.take_fault_messages();
  ASSERT_EQ(messages.size(), 2U);
  EXPECT_NE(messages[0].find("P1 faulted"), std::string::npos) << messages[0];
  EXPECT_EQ(messages[1], "pump P2 takes the duty from P1 (failover)");
  const auto phases = plant.run(loop, 1400.0);
  EXPECT_EQ(std::count(phases.begin(), phases.end(), control::Phase::kInitializing), 0);
  EXPECT_EQ(loop.controller().phase(), control::Phase::kConstant);
  // P2 moves 0.8 of P1, but the pit regulates itself: P1's μ* still holds it in the band.
  EXPECT_GT(plant.pit.level(), 215.0);
  EXPECT_LT(plant.pit.level(), 250.0);

  std::string summary;
  loop.append_summary(summary);
  EXPECT_NE(summary.find(" duty P2 P1-FAULTED"), std::string::npos) << summary;
  // The contact opens: the fault stays latched until clear-fault.
  loop.on_pump_fault(plant.t, 0, false);
  EXPECT_TRUE(loop.station()->pumps()[0].faulted);
  loop.on_command(plant.t, Command::kClearFault, 0.0);
  EXPECT_FALSE(loop.station()->pumps()[0].faulted);
  EXPECT_EQ(loop.station()->duty_pump(), 1U);  // the duty stays where it went

  // Both pumps out: nothing runs, whatever the level asks for.
  (void)loop.take_fault_messages();
  loop.on_pump_fault(plant.t, 0, true);
  loop.on_pump_fault(plant.t, 1, true);
  loop.on_switches(plant.t + 0.1, {true, true});
  EXPECT_EQ(loop.output(), 0.0);
  EXPECT_EQ(loop.pump_output(0), 0.0);
  EXPECT_EQ(loop.pump_output(1), 0.0);
  EXPECT_EQ(loop.safe_pump_output(1), 0.0);
  const auto last = loop.take_fault_messages();
  EXPECT_NE(
      std::find(last.begin(), last.end(), "no healthy pump left: nothing runs until clear-fault"),
      last.end());
}

TEST(DaemonLoopStation, TheHighFloatRunsEveryHealthyPump) {
  LoopParams p = TwoPumpPit::params();
  p.high_alarm = {true, 10.0};
  Loop loop(p);
  loop.start(0.0);
  loop.on_switches(0.1, {true, true}, {true, std::nullopt});
  EXPECT_EQ(loop.output(), 10.0);
  EXPECT_EQ(loop.pump_output(0), 10.0);
  EXPECT_EQ(loop.pump_output(1), 10.0);
  loop.on_pump_fault(0.2, 1, true);
  EXPECT_EQ(loop.pump_output(1), 0.0) << "but not a faulted one";
  loop.on_switches(0.3, {true, true}, {false, std::nullopt});
  EXPECT_EQ(loop.pump_output(1), 0.0);
}

TEST(DaemonLoopStation, NoProgressWithTheDutyPumpTakesItOutBeforeTheLoopStops) {
  LoopParams p = TwoPumpPit::params();
  p.no_progress.action = NoProgressAction::kStop;
  p.max_run_time = 60.0;  // at full output this long without a break: no progress
  Loop loop(p);
  loop.start(0.0);
  // The pit stays full: neither pump brings it down.
  Seconds t = 0.1;
  for (; t < 61.0; t += 0.1) {
    loop.on_tick(t);
    loop.on_switches(t, {true, true});
  }
  ASSERT_NE(loop.faults() & fault::kNoProgress, 0);
  EXPECT_TRUE(loop.station()->pumps()[0].faulted);
  EXPECT_EQ(loop.station()->duty_pump(), 1U);
  EXPECT_GT(loop.pump_output(1), 0.0) << "the other pump tries";
  for (; t < 115.0; t += 0.1) {
    loop.on_tick(t);
    loop.on_switches(t, {true, true});
  }
  EXPECT_GT(loop.pump_output(1), 0.0) << "for a whole max_run_time of its own";
  for (; t < 125.0; t += 0.1) {
    loop.on_tick(t);
    loop.on_switches(t, {true, true});
  }
  EXPECT_EQ(loop.output(), 0.0) << "none healthy left: the loop's stop";
  EXPECT_FALSE(loop.station()->pumps()[1].faulted) << "the last pump is the loop's";
}

TEST(DaemonLoopStation, AContactClosedBeforeTheFirstSwitchFrameFailsOverAtTheWarmStart) {
  TwoPumpPit plant;
  Loop learner(TwoPumpPit::params());
  learner.start(0.0);
  (void)plant.run(learner, 400.0);
  ASSERT_TRUE(learner.learned_model().has_value());
  Loop loop(TwoPumpPit::params());
  loop.start_warm(0.0, *learner.learned_model());
  loop.on_pump_fault(0.05, 0, true);
  EXPECT_EQ(loop.station()->duty_pump(), 0U) << "taken at the controller's start";
  loop.on_switches(0.1, {true, false});
  EXPECT_EQ(loop.station()->duty_pump(), 1U);
  EXPECT_TRUE(loop.station()->pumps()[0].faulted);
  EXPECT_EQ(loop.pump_output(0), 0.0);
  EXPECT_NE(loop.controller().phase(), control::Phase::kInitializing) << "no learning again";
}

TEST(DaemonLoopStation, ACopyDrivesItsOwnController) {
  TwoPumpPit plant;
  Loop loop(TwoPumpPit::params());
  loop.start(0.0);
  (void)plant.run(loop, 400.0);
  ASSERT_EQ(loop.controller().phase(), control::Phase::kConstant);
  Loop copy = loop;
  copy.on_command(plant.t, Command::kRelearn, 0.0);
  EXPECT_EQ(copy.controller().phase(), control::Phase::kInitializing);
  EXPECT_EQ(loop.controller().phase(), control::Phase::kConstant);
  EXPECT_LT(loop.output(), 10.0);
}

}  // namespace
}  // namespace abcd::daemon
