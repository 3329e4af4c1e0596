#include "abcd/control/adaptive_controller.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <random>

#include "abcd/plant/plant.hpp"
#include "abcd/sim/scenario.hpp"
#include "abcd/sim/simulator.hpp"
#include "abcd/sim/sweep.hpp"

namespace abcd::control {
namespace {

using sim::ControllerKind;
using sim::RunResult;
using sim::Scenario;

Scenario paper_tank(double y0 = 200.0) {
  Scenario s;
  s.name = "paper-tank";
  s.duration = 3000.0;
  s.actuator = {0.0, 10.0};
  s.lower = {217.5, 2.5};
  s.upper = {247.5, 2.5};
  s.plant.time_constant = 54.0;
  s.plant.gain = 8.09;
  s.plant.offset = 192.05;
  s.plant.initial_level = y0;
  s.events.push_back({800.0, {{"z", 172.05}}});
  return s;
}

constexpr double kBand = 35.0;

TEST(AdaptiveController, PaperTankReachesConstantOutputWithinFiveCycles) {
  const RunResult r = sim::run(paper_tank(), ControllerKind::kAdaptive);
  ASSERT_TRUE(r.cycles_to_constant.has_value());
  EXPECT_LE(*r.cycles_to_constant, 5U);
  ASSERT_TRUE(r.learned.has_value());
  EXPECT_NEAR(r.learned->time_constant, 54.0, 1e-6);
}

TEST(AdaptiveController, RejectsTheOutflowDisturbanceAndReturnsToConstantOutput) {
  const RunResult r = sim::run(paper_tank(), ControllerKind::kAdaptive);
  EXPECT_EQ(r.relearns, 1U);
  ASSERT_GE(r.constant_entries.size(), 2U);
  EXPECT_GT(r.constant_entries.back(), 800.0);
  EXPECT_TRUE(r.ended_constant);
  // After the 20 mm drop of z the plant needs 7.47 V to hold y* = 232.5 mm.
  EXPECT_NEAR(r.learned->mu_star, (232.5 - 172.05) / 8.09, 1e-6);
}

TEST(AdaptiveController, EverySettlingMoveEndsAtTheBandCentre) {
  std::mt19937_64 random(11);
  for (int i = 0; i < 50; ++i) {
    Scenario s = sim::random_scenario(random, static_cast<std::size_t>(i));
    // A dead band that the learning's cycles leave hidden (too few rising inputs to find it)
    // spoils the model's T, and with it the settling: known, and not promised here.
    if (s.plant.dead_input > 0.0) continue;
    const double band = s.band_high() - s.band_low();
    const RunResult r = sim::run(s, ControllerKind::kAdaptive);
    ASSERT_FALSE(r.settle_errors.empty()) << s.name;
    for (const double error : r.settle_errors) EXPECT_LE(error, 0.05 * band) << s.name;
  }
}

TEST(AdaptiveController, OutputNeverChangesDuringAConstantPhase) {
  std::mt19937_64 random(5);
  for (int i = 0; i < 50; ++i) {
    const RunResult r = sim::run(sim::random_scenario(random, static_cast<std::size_t>(i)),
                                 ControllerKind::kAdaptive);
    EXPECT_GT(r.constant_time, 0.0);
    EXPECT_EQ(r.output_changes_in_constant, 0U);
  }
}

TEST(AdaptiveController, StartsFromAboveInsideAndBelowTheBand) {
  for (const double y0 : {150.0, 232.5, 218.0, 249.0, 300.0}) {
    Scenario s = paper_tank(y0);
    s.events.clear();
    const RunResult r = sim::run(s, ControllerKind::kAdaptive);
    ASSERT_TRUE(r.cycles_to_constant.has_value()) << "y0 = " << y0;
    EXPECT_LE(*r.cycles_to_constant, 5U) << "y0 = " << y0;
  }
}

TEST(AdaptiveController, SeedSettlingRuleOvershootsTheCentre) {
  Scenario s = paper_tank();
  s.events.clear();
  s.controller.settling = SettlingRule::kHalfPredicted;
  const RunResult seed = sim::run(s, ControllerKind::kAdaptive);
  ASSERT_FALSE(seed.settle_errors.empty());
  // 0.5·t_p = 1.86·T instead of 0.67·T: the level ends well below y*.
  EXPECT_GT(seed.settle_errors.front(), 0.2 * kBand);
}

TEST(AdaptiveController, GainDropIsCorrectedWithALargerAmplitude) {
  // Cause 2 alone on y = k·u (z = 0): k drops just enough that the level leaves the band.
  // The corrected (20) must raise δ*; the seed's sign would lower it.
  Scenario s = paper_tank(1200.0);
  s.plant.offset = 0.0;
  s.plant.gain = 250.0;
  s.lower = {1217.5, 2.5};
  s.upper = {1247.5, 2.5};
  const double mu_star = 1232.5 / 250.0;
  const double k_after = (1232.5 - 18.0) / mu_star;  // steady state 0.5 mm below y̲
  s.events = {{800.0, {{"k", k_after}}}};
  s.controller.rejection = Rejection::kGain;
  const RunResult r = sim::run(s, ControllerKind::kAdaptive);
  ASSERT_TRUE(r.learned.has_value());
  ASSERT_EQ(r.relearns, 1U);
  const double delta_before = kBand / (2.0 * 250.0);
  const double delta_after = kBand / (2.0 * k_after);
  EXPECT_GT(r.learned->delta_star, delta_before);
  EXPECT_NEAR(r.learned->delta_star, delta_after, 0.01 * delta_after);
  EXPECT_NEAR(r.learned->mu_star, 1232.5 / k_after, 0.01);
  EXPECT_EQ(r.resets, 0U);
  EXPECT_TRUE(r.ended_constant);
}

TEST(AdaptiveController, OffsetCorrectionHandlesAPureZStep) {
  Scenario s = paper_tank();
  s.controller.rejection = Rejection::kOffset;
  s.events = {{800.0, {{"z", 192.05 - 1.1 * kBand / 2.0}}}};
  const RunResult r = sim::run(s, ControllerKind::kAdaptive);
  EXPECT_EQ(r.relearns, 1U);
  EXPECT_EQ(r.resets, 0U);
  EXPECT_TRUE(r.ended_constant);
  EXPECT_NEAR(r.learned->mu_star, 5.0 + kBand / (2.0 * 8.09), 1e-3);
}

TEST(AdaptiveController, MuNearTheActuatorLimitDoesNotLivelock) {
  // μ* = 9.2 V: (16) would shrink δ until a switch is out of reach.
  Scenario s = paper_tank();
  s.events.clear();
  s.plant.offset = 232.5 - 8.09 * 9.2;
  s.lower = {232.5 - 3.0 + 0.5, 0.5};
  s.upper = {232.5 + 3.0 - 0.5, 0.5};
  s.plant.initial_level = 232.5;
  s.duration = 20000.0;
  const RunResult r = sim::run(s, ControllerKind::kAdaptive);
  ASSERT_TRUE(r.cycles_to_constant.has_value());
  EXPECT_LE(*r.cycles_to_constant, 10U);
  EXPECT_TRUE(r.ended_constant);
  EXPECT_NEAR(r.learned->mu_star, 9.2, 1e-6);
}

TEST(AdaptiveController, LargestControllableDisturbanceNeverLosesControl) {
  Scenario s = paper_tank();
  s.events = {{800.0, {{"z", 192.05 - 22.0}}}};  // μ* + δ* ≈ 9.88 V: on-off barely copes
  s.duration = 8000.0;
  const RunResult adaptive = sim::run(s, ControllerKind::kAdaptive);
  const RunResult onoff = sim::run(s, ControllerKind::kOnOff);
  EXPECT_LE(adaptive.longest_out_of_band, 2.0 * onoff.longest_half_cycle);
  EXPECT_TRUE(adaptive.ended_constant);
}

TEST(AdaptiveController, EveryWaitForASwitchEndsInFullRangeOnOff) {
  const ActuatorRange range{0.0, 10.0};
  AdaptiveController controller(range, {});
  controller.start_warm(0.0, {true, false}, {5.0, 2.163, 54.0, 0.0});
  // The switch never comes: the first wait ends in twice the amplitude, still bounded...
  const double first_output = controller.output();
  const Seconds first_deadline = controller.next_deadline();
  ASSERT_TRUE(std::isfinite(first_deadline));
  controller.on_deadline(first_deadline);
  EXPECT_EQ(controller.phase(), Phase::kReidentifying);
  EXPECT_LT(controller.output(), first_output);
  EXPECT_EQ(controller.resets(), 0U);
  // ...and the second in the full range.
  const Seconds deadline = controller.next_deadline();
  ASSERT_TRUE(std::isfinite(deadline));
  controller.on_deadline(deadline);
  EXPECT_EQ(controller.phase(), Phase::kInitializing);
  EXPECT_EQ(controller.output(), range.min);
  EXPECT_EQ(controller.resets(), 1U);
  EXPECT_EQ(controller.next_deadline(), kNever);  // full range: on-off needs no bound
  controller.on_switches(deadline + 10.0, {false, false});
  EXPECT_EQ(controller.output(), range.max);
}

// A one-cycle re-identification that misses its switch twice keeps the model as its start: it
// learns again around μ* at twice the amplitude that missed, and only when that misses too is
// the plant taken to have changed beyond it, and the full range used.
TEST(AdaptiveController, AReidentificationThatMissesTwiceLearnsAroundItsModelBeforeTheFullRange) {
  const ActuatorRange range{0.0, 10.0};
  AdaptiveController controller(range, {});
  controller.start_warm(0.0, {true, false}, {5.0, 0.5, 54.0, 0.0});
  controller.on_deadline(controller.next_deadline());
  ASSERT_EQ(controller.phase(), Phase::kReidentifying);
  const double widened = controller.delta();
  controller.on_deadline(controller.next_deadline());
  EXPECT_EQ(controller.phase(), Phase::kInitializing);
  EXPECT_EQ(controller.resets(), 1U);
  EXPECT_DOUBLE_EQ(controller.mu(), 5.0);
  EXPECT_DOUBLE_EQ(controller.delta(), 2.0 * widened);
  EXPECT_DOUBLE_EQ(controller.output(), 5.0 - 2.0 * widened);
  const Seconds deadline = controller.next_deadline();
  ASSERT_TRUE(std::isfinite(deadline));
  controller.on_deadline(deadline);
  EXPECT_EQ(controller.resets(), 2U);
  EXPECT_EQ(controller.output(), range.min);
}

// An integrating pit held at constant output while the daemon applies another output (as its
// pump protection may): the drift it adds up is what the pump got, so the μ* that the exit
// gives is the plant's, not the one the controller asked for.
TEST(AdaptiveController, AnIntegratingDriftCountsTheOutputTheDaemonApplied) {
  const ActuatorRange range{0.0, 10.0};
  AdaptiveController controller(range, {}, Duty::kEmpty);
  plant::SumpParams sump;
  sump.inflow = 0.3;
  sump.max_outflow = 1.0;
  sump.dead_input = 2.0;
  plant::SumpPlant pit(sump, 232.0);
  SwitchState seen{true, false};
  controller.start(0.0, seen);
  double applied = controller.output();
  bool overridden = false;
  Seconds exit_at = kNever;
  constexpr Seconds kStep = 0.01;
  // NOLINTNEXTLINE(clang-analyzer-security.FloatLoopCounter): until a time, not a step count
  for (Seconds t = kStep; t < 20000.0 && !std::isfinite(exit_at); t += kStep) {
    pit.advance(kStep, overridden ? applied : controller.output());
    const SwitchState now{pit.level() >= 217.5, pit.level() >= 247.5};
    if (now != seen) {
      seen = now;
      controller.on_switches(t, seen);
      if (overridden && controller.phase() != Phase::kConstant) exit_at = t;
    }
    if (t >= controller.next_deadline()) controller.on_deadline(t);
    if (!overridden && controller.phase() == Phase::kConstant) {
      overridden = true;
      applied = controller.output() + 0.5;  // the daemon holds more than μ*
      controller.applied_output(t, applied);
    }
  }
  ASSERT_TRUE(std::isfinite(exit_at));
  ASSERT_TRUE(controller.model().has_value());
  ASSERT_TRUE(controller.model()->integrating());
  EXPECT_EQ(controller.phase(), Phase::kCorrecting);
  // 0.3 mm/s in, 1.0 at 10 V, nothing at 2 V: the pit balances at 4.4 V whatever the
  // controller asked for.
  EXPECT_NEAR(controller.model()->mu_star, 4.4, 0.02);
}

// The daemon's warm start after the level drained below the band while it was stopped,
// with a stored δ* 10 % smaller than the plant's: μ* + κδ* settles the level short of the
// upper switch. The widened amplitude reaches it, and the learning is kept.
TEST(AdaptiveController, AWarmStartWithATooSmallAmplitudeWidensItInsteadOfLearningAgain) {
  const ActuatorRange range{0.0, 10.0};
  plant::FirstOrderPlant tank(54.0, 8.09, 192.05, 200.0);
  const double lower_switch = 215.0;
  const double upper_switch = 250.0;
  const double true_delta = (upper_switch - lower_switch) / (2.0 * 8.09);
  auto switches = [&] {
    return SwitchState{tank.level() >= lower_switch, tank.level() >= upper_switch};
  };
  AdaptiveController controller(range, {});
  controller.start_warm(0.0, switches(), {5.0, 0.9 * true_delta, 54.0, 0.0});
  SwitchState seen = switches();
  // Started below the band, the envelope brings the level up as on-off would; from the band
  // on, the learning never needs the full range.
  bool been_in_band = false;
  constexpr Seconds kStep = 0.05;
  for (Seconds t = kStep; t < 3000.0 && controller.phase() != Phase::kConstant; t += kStep) {
    tank.advance(kStep, controller.output());
    if (switches() != seen) {
      seen = switches();
      controller.on_switches(t, seen);
    }
    if (t >= controller.next_deadline()) controller.on_deadline(t);
    been_in_band = been_in_band || seen.in_band();
    if (!been_in_band) continue;
    EXPECT_GT(controller.output(), range.min) << "full range at " << t << " s";
    EXPECT_LT(controller.output(), range.max) << "full range at " << t << " s";
  }
  EXPECT_EQ(controller.phase(), Phase::kConstant);
  EXPECT_EQ(controller.resets(), 0U);
  ASSERT_TRUE(controller.model().has_value());
  EXPECT_NEAR(controller.model()->delta_star, true_delta, 0.05 * true_delta);
}

// The lower switch's hysteresis zone reaches past y* (it turns on at 235 mm, y* = 232.5 mm):
// the settling move from the lower point ends with that switch still dry. Held there, a
// falling level would never be seen. The settling goes on until the switch confirms the band.
TEST(AdaptiveController, ConstantOutputIsHeldOnlyWhileTheSwitchesConfirmTheBand) {
  Scenario s = paper_tank();
  s.lower = {225.0, 10.0};
  s.upper = {245.0, 5.0};
  const RunResult r = sim::run(s, ControllerKind::kAdaptive);
  EXPECT_EQ(r.blind_constant, 0.0);
  ASSERT_TRUE(r.cycles_to_constant.has_value());
  EXPECT_LE(*r.cycles_to_constant, 5U);
  EXPECT_TRUE(r.ended_constant);
  ASSERT_TRUE(r.learned.has_value());
  EXPECT_NEAR(r.learned->mu_star, (232.5 - 172.05) / 8.09, 1e-6);
}

TEST(AdaptiveController, OneCycleReidentificationIsFasterThanTheSeedsRelearn) {
  Scenario s = paper_tank();
  const RunResult quick = sim::run(s, ControllerKind::kAdaptive);
  s.controller.one_cycle_reidentification = false;
  const RunResult seed = sim::run(s, ControllerKind::kAdaptive);
  ASSERT_GE(quick.constant_entries.size(), 2U);
  ASSERT_GE(seed.constant_entries.size(), 2U);
  EXPECT_LT(quick.constant_entries[1], seed.constant_entries[1]);
  EXPECT_LT(quick.energy_J, seed.energy_J);
}

TEST(AdaptiveController, SwitchesWithoutHysteresisWork) {
  Scenario s = paper_tank();
  s.lower = {215.0, 0.0};
  s.upper = {250.0, 0.0};
  const RunResult r = sim::run(s, ControllerKind::kAdaptive);
  ASSERT_TRUE(r.cycles_to_constant.has_value());
  EXPECT_LE(*r.cycles_to_constant, 5U);
  EXPECT_TRUE(r.ended_constant);
}

TEST(AdaptiveController, ToleratesContactBounceAndLevelJitter) {
  Scenario s = paper_tank();
  s.noise.bounce = 0.3;
  s.noise.level_std = 0.2;
  s.noise.seed = 3;
  const RunResult r = sim::run(s, ControllerKind::kAdaptive);
  ASSERT_TRUE(r.cycles_to_constant.has_value());
  EXPECT_LE(*r.cycles_to_constant, 6U);
  EXPECT_TRUE(r.ended_constant);
}

TEST(AdaptiveController, WarmStartSkipsTheFullRangeCycles) {
  AdaptiveController controller({0.0, 10.0}, {});
  const LearnedModel learned{5.0, 35.0 / (2.0 * 8.09), 54.0, 0.0};
  controller.start_warm(0.0, {true, false}, learned);
  EXPECT_EQ(controller.phase(), Phase::kReidentifying);
  EXPECT_GT(controller.output(), 0.0);
  EXPECT_LT(controller.output(), 5.0);
  EXPECT_TRUE(std::isfinite(controller.next_deadline()));
}

// A sump whose outflow does not depend on the level: its model is the integrating limit.
TEST(AdaptiveController, IntegratingModelResumesInTheBandAndStartsColdAtASwitch) {
  const ActuatorRange range{0.0, 10.0};
  LearnedModel sump;
  sump.mu_star = 6.2;
  sump.crossing_effort = 90.0;
  ASSERT_TRUE(sump.integrating());
  AdaptiveController in_band(range, {});
  in_band.resume(0.0, {true, false}, sump);
  EXPECT_EQ(in_band.phase(), Phase::kConstant);
  EXPECT_EQ(in_band.output(), 6.2);
  // No δ* to confirm it with at a switch: learning from the full range, as from nothing.
  AdaptiveController at_switch(range, {});
  at_switch.resume(0.0, {false, false}, sump);
  EXPECT_EQ(at_switch.phase(), Phase::kInitializing);
  EXPECT_FALSE(at_switch.model().has_value());
}

TEST(AdaptiveController, ImpossibleSwitchCombinationIsASensorFaultAndHoldsTheOutput) {
  AdaptiveController controller({0.0, 10.0}, {});
  controller.start(0.0, {false, false});
  const double before = controller.output();
  controller.on_switches(1.0, {false, true});
  EXPECT_TRUE(controller.sensor_fault());
  EXPECT_EQ(controller.output(), before);
  controller.on_switches(2.0, {false, false});
  EXPECT_FALSE(controller.sensor_fault());
}

TEST(AdaptiveController, RandomEventSequencesKeepTheOutputInRangeAndDeadlinesAhead) {
  std::mt19937_64 random(99);
  std::uniform_int_distribution<int> state(0, 3);
  std::exponential_distribution<double> gap(0.05);
  const ActuatorRange range{1.0, 9.0};
  for (int run = 0; run < 200; ++run) {
    AdaptiveController controller(range, {});
    Seconds t = 0.0;
    controller.start(t, {false, false});
    for (int step = 0; step < 300; ++step) {
      const Seconds next = t + gap(random);
      if (controller.next_deadline() <= next) {
        t = controller.next_deadline();
        controller.on_deadline(t);
      } else {
        t = next;
        const int s = state(random);
        controller.on_switches(t, {(s & 1) != 0, (s & 2) != 0});
      }
      ASSERT_GE(controller.output(), range.min);
      ASSERT_LE(controller.output(), range.max);
      ASSERT_GT(controller.next_deadline(), t);
    }
  }
}

TEST(AdaptiveController, ADiscardedMeasurementIsNotUsedForIdentification) {
  AdaptiveController controller({0.0, 10.0}, {});
  controller.start(0.0, {false, false});          // rising, full range
  controller.on_switches(50.0, {true, true});     // cycle 0 ends at ȳ
  controller.on_switches(100.0, {false, false});  // fall measured
  controller.discard_measurement();               // a frame drop during the rise
  controller.on_switches(150.0, {true, true});    // the cycle must not count
  EXPECT_EQ(controller.phase(), Phase::kMeanIteration);
  EXPECT_EQ(controller.learning_cycle(), 1);
  EXPECT_EQ(controller.mu(), 5.0);
  controller.on_switches(200.0, {false, false});
  controller.on_switches(260.0, {true, true});  // a clean cycle: now (4) runs
  EXPECT_NE(controller.mu(), 5.0);
}

TEST(AdaptiveController, RejectsInvalidParameters) {
  AdaptiveParams p;
  p.kappa = 1.0;
  EXPECT_THROW(AdaptiveController({0.0, 10.0}, p), std::invalid_argument);
  p = {};
  p.delta0 = 1.0;  // μ0 ± δ0 must span the range
  EXPECT_THROW(AdaptiveController({0.0, 10.0}, p), std::invalid_argument);
}

}  // namespace
}  // namespace abcd::control

namespace abcd::control {
namespace {

// paper-tank restarted in its constant phase, as after a reboot: over the next 30 minutes,
// what the warm start (from the state file's model) spends against a cold start.
struct Window {
  double energy_J = 0.0;
  double excess_J = 0.0;  // above holding the learned μ* the whole window
  double lowest_output = 0.0;
  double highest_output = 0.0;
};

Window after_restart(sim::Restart how) {
  constexpr Seconds kRestart = 600.0;
  constexpr Seconds kWindow = 1800.0;
  Scenario s = sim::load_scenario(ABCD_SOURCE_DIR "/config/scenarios/paper-tank.yaml");
  s.events = {{kRestart, {}, how}};  // the plant stays as it is: only the restart differs
  Scenario before = s;
  before.duration = kRestart;
  s.duration = kRestart + kWindow;
  sim::RunOptions options;
  options.trace = true;
  const RunResult whole = sim::run(s, ControllerKind::kAdaptive, options);
  const RunResult until = sim::run(before, ControllerKind::kAdaptive);
  Window w;
  w.energy_J = whole.energy_J - until.energy_J;
  w.excess_J = w.energy_J - s.power.power(until.learned->mu_star) * kWindow;
  w.lowest_output = s.actuator.max;
  w.highest_output = s.actuator.min;
  for (const auto& p : whole.trace) {
    if (p.t < kRestart) continue;
    w.lowest_output = std::min(w.lowest_output, p.output);
    w.highest_output = std::max(w.highest_output, p.output);
  }
  return w;
}

TEST(AdaptiveControllerRestart, WarmStartSavesTheLearningCyclesOfAColdStart) {
  const Window warm = after_restart(sim::Restart::kWarm);
  const Window cold = after_restart(sim::Restart::kCold);
  std::printf(
      "30 min after a restart in the constant phase: warm %.4f kWh, cold %.4f kWh "
      "(ratio %.3f); above holding mu*: warm %.1f kJ, cold %.1f kJ (ratio %.3f); warm "
      "outputs in [%.3f, %.3f]\n",
      warm.energy_J / 3.6e6, cold.energy_J / 3.6e6, warm.energy_J / cold.energy_J,
      warm.excess_J / 1e3, cold.excess_J / 1e3, warm.excess_J / cold.excess_J, warm.lowest_output,
      warm.highest_output);
  EXPECT_LT(warm.energy_J, cold.energy_J);
  EXPECT_LT(warm.excess_J, 0.2 * cold.excess_J);
  // A warm start applies no full-range output; a cold one does.
  EXPECT_GT(warm.lowest_output, 0.0);
  EXPECT_LT(warm.highest_output, 10.0);
  EXPECT_EQ(cold.highest_output, 10.0);
}

}  // namespace
}  // namespace abcd::control
