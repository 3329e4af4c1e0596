// The sites of the sump issue as test scenarios: a storm that brings more than the pump can
// take out, on a pit with alarm floats (abcd-sim runs the controller inside the daemon's
// loop there), and a narrow band watched by noisy switches.
#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <string>

#include "abcd/daemon/loop.hpp"
#include "abcd/sim/scenario.hpp"
#include "abcd/sim/simulator.hpp"
#include "abcd/sim/sweep.hpp"

namespace abcd {
namespace {

using sim::ControllerKind;
using sim::RunResult;
using sim::Scenario;

Scenario shipped(const std::string& name) {
  return sim::load_scenario(std::string(ABCD_SOURCE_DIR) + "/config/scenarios/" + name + ".yaml");
}

TEST(AlarmFloatDefaults, PushTheLevelBackWithAllThePumpHasAndNeverFurtherPastTheOtherFloat) {
  const ActuatorRange range{1.0, 9.0};
  EXPECT_EQ(daemon::default_alarm_output(Duty::kEmpty, true, range), 9.0);
  EXPECT_EQ(daemon::default_alarm_output(Duty::kEmpty, false, range), 1.0);
  EXPECT_EQ(daemon::default_alarm_output(Duty::kFill, true, range), 1.0);
  EXPECT_EQ(daemon::default_alarm_output(Duty::kFill, false, range), 9.0);
}

// The lift-station pit of issue 31: identified as what it is (integrating, with the dead input
// nobody configured), the six quiet hours held without an exit, and every inflow step of the
// day answered from the drift to a switch, without learning from the full range again.
TEST(LiftStationPit, IsHeldAsAnIntegratingPlantAndEachInflowStepIsCorrectedWithoutRelearning) {
  const Scenario s = shipped("lift-station-pit");
  const RunResult adaptive = sim::run(s, ControllerKind::kAdaptive);
  const RunResult onoff = sim::run(s, ControllerKind::kOnOff);
  const RunResult pi = sim::run(s, ControllerKind::kPi);
  ASSERT_TRUE(adaptive.learned.has_value());
  EXPECT_TRUE(adaptive.learned->integrating());
  EXPECT_NEAR(adaptive.learned->dead_input, 2.0, 0.02);
  EXPECT_NEAR(adaptive.learned->mu_star, 3.6, 0.02);  // 2 V + 0.2/1.0 of the 8 V above it
  EXPECT_EQ(adaptive.spurious_exits, 0U);
  EXPECT_EQ(adaptive.resets, 0U);
  ASSERT_TRUE(adaptive.time_to_constant.has_value());
  for (const auto& change : adaptive.events) {
    if (change.t > *adaptive.time_to_constant) {
      EXPECT_NE(change.phase, "initializing") << change.t;
      EXPECT_NE(change.phase, "reidentifying") << change.t;
    }
  }
  EXPECT_TRUE(adaptive.ended_constant);
  EXPECT_LE(adaptive.out_of_band, onoff.out_of_band + 60.0);
  EXPECT_LE(adaptive.max_excursion_band, 0.25);
  EXPECT_LT(adaptive.energy_J, onoff.energy_J);
  EXPECT_LE(adaptive.energy_J, 1.10 * pi.energy_J);
  EXPECT_GE(adaptive.constant_time, 0.75 * s.duration);
}

// The same pit whose pump loses 30 % of its capacity after the quiet hours (wear, a clogged
// impeller): more than an inflow change could make E seem to move, so the first correction
// keeps E, the second finds the same new E again and takes it, and the level is held again.
// (Before, every correction kept the stale E and μ* swung around its value for good.)
TEST(LiftStationPit, APumpThatLostAThirdOfItsCapacityIsHeldAgainWithItsNewEffort) {
  Scenario s = shipped("lift-station-pit");
  s.events = {{21600.0, {{"max_outflow", 0.7}}}};
  const RunResult adaptive = sim::run(s, ControllerKind::kAdaptive);
  ASSERT_TRUE(adaptive.learned.has_value());
  EXPECT_TRUE(adaptive.learned->integrating());
  EXPECT_NEAR(adaptive.learned->mu_star, 2.0 + 0.3 / 0.7 * 8.0, 0.02);
  // The one exit that the first correction's μ*, read with the stale E, causes.
  EXPECT_LE(adaptive.spurious_exits, 1U);
  EXPECT_LE(adaptive.output_changes, 30U);
  EXPECT_TRUE(adaptive.ended_constant);
}

// Whatever a shipped scenario shows, the adaptive controller ends it holding a constant
// output, was never blind, and beat on-off's energy.
TEST(ShippedScenarios, EveryOneEndsAtConstantOutputNeverBlindAndBelowOnOffsEnergy) {
  int scenarios = 0;
  for (const auto& entry :
       std::filesystem::directory_iterator(std::string(ABCD_SOURCE_DIR) + "/config/scenarios")) {
    const Scenario s = sim::load_scenario(entry.path().string());
    const RunResult adaptive = sim::run(s, ControllerKind::kAdaptive);
    const RunResult onoff = sim::run(s, ControllerKind::kOnOff);
    EXPECT_TRUE(adaptive.ended_constant) << s.name;
    EXPECT_EQ(adaptive.blind_constant, 0.0) << s.name;
    EXPECT_LT(adaptive.energy_J, onoff.energy_J) << s.name;
    // None has a faulty float or valve: whatever the diagnosis names is a false report.
    for (const auto& d : adaptive.diagnoses)
      ADD_FAILURE() << s.name << ": " << d.condition << ": " << d.cause;
    ++scenarios;
  }
  EXPECT_GE(scenarios, 10);
}

// The fault scenarios of config/faults/: each names its fault, and only it, within a bound.
struct FaultCase {
  const char* file;
  const char* condition;
  Seconds injected;
  Seconds named_by;
};

TEST(FaultScenarios, EachNamesItsFaultAndNothingElseInBoundedTime) {
  // Stuck: the inflow falls at 1600 s, the level reaches the low float unseen by the lower
  // switch, and the float has changed twice by 1724 s. Chatter: ten flips at 0.2 s. Backflow:
  // the first stop after the leak is at 271 s, its traverse to the upper switch ends at 324 s.
  for (const FaultCase& fault : {FaultCase{"stuck-float", "lower_float_stuck", 1500.0, 1800.0},
                                 FaultCase{"float-chatter", "float_chatter", 1500.0, 1505.0},
                                 FaultCase{"backflow", "backflow", 160.0, 340.0}}) {
    const Scenario s =
        sim::load_scenario(std::string(ABCD_SOURCE_DIR) + "/config/faults/" + fault.file + ".yaml");
    const RunResult adaptive = sim::run(s, ControllerKind::kAdaptive);
    ASSERT_EQ(adaptive.diagnoses.size(), 1U) << fault.file;
    EXPECT_EQ(adaptive.diagnoses[0].condition, fault.condition) << fault.file;
    EXPECT_GT(adaptive.diagnoses[0].t, fault.injected) << fault.file;
    EXPECT_LT(adaptive.diagnoses[0].t, fault.named_by) << fault.file;
  }
}

TEST(FaultScenarios, WithoutTheFaultTheSamePlantNamesNothing) {
  for (const char* file : {"stuck-float", "float-chatter", "backflow"}) {
    Scenario s =
        sim::load_scenario(std::string(ABCD_SOURCE_DIR) + "/config/faults/" + file + ".yaml");
    std::erase_if(s.events, [](const sim::ScheduledChange& e) { return e.injects_fault(); });
    EXPECT_TRUE(sim::run(s, ControllerKind::kAdaptive).diagnoses.empty()) << file;
  }
}

// The demo's sump: the storm from 70 s to 85 s lifts the level over the high float, which
// runs the pump at full speed, and the loop holds a constant output again before the end.
TEST(FastSump, TheStormIsMetByTheHighFloatAndTheLoopHoldsAgainAfterIt) {
  const RunResult adaptive = sim::run(shipped("fast-sump"), ControllerKind::kAdaptive);
  EXPECT_GT(adaptive.alarm_time, 5.0);
  EXPECT_LT(adaptive.alarm_time, 30.0);
  ASSERT_FALSE(adaptive.constant_entries.empty());
  EXPECT_GT(adaptive.constant_entries.back(), 85.0);
  ASSERT_TRUE(adaptive.learned.has_value());
  EXPECT_NEAR(adaptive.learned->mu_star, (290.0 - 232.5) / 8.09, 0.01);
}

// For an hour the inflow is 1.2 times what the pump takes out at full speed: the level rises
// above the band whatever anyone does. From the high float on the pump runs at full speed;
// after the storm the loop learns again and holds a constant output.
TEST(SumpStorm, TheHighFloatRunsThePumpAtFullSpeedAndTheLoopHoldsAgainAfterTheStorm) {
  const Scenario s = shipped("sump-storm");
  ASSERT_TRUE(s.high_alarm.has_value());
  sim::RunOptions options;
  options.trace = true;
  const RunResult adaptive = sim::run(s, ControllerKind::kAdaptive, options);
  const RunResult onoff = sim::run(s, ControllerKind::kOnOff);

  const double float_wet = s.high_alarm->on_level();
  std::uint64_t points_above_the_float = 0;
  for (const auto& point : adaptive.trace) {
    if (point.level <= float_wet + 0.1) continue;
    ++points_above_the_float;
    EXPECT_EQ(point.output, s.actuator.max) << "at t = " << point.t << " s, level " << point.level;
    EXPECT_EQ(point.phase, "alarm") << "at t = " << point.t << " s";
  }
  EXPECT_GT(points_above_the_float, 3000U);
  EXPECT_GT(adaptive.alarm_time, 3000.0);
  EXPECT_LT(adaptive.alarm_time, 5600.0 - 2000.0 + 1500.0);

  EXPECT_EQ(adaptive.blind_constant, 0.0);
  EXPECT_TRUE(adaptive.ended_constant);
  ASSERT_FALSE(adaptive.constant_entries.empty());
  EXPECT_GT(adaptive.constant_entries.back(), 5600.0);
  EXPECT_LE(adaptive.relearns, 2U);
  EXPECT_LE(adaptive.resets, 1U);  // the wait for the band ran out during the storm
  // Held at the band's centre when the storm began, the level starts higher than on-off's,
  // which was mid-cycle: the float's 18 mm above the band cost a few minutes, no more.
  EXPECT_LE(adaptive.out_of_band, 1.1 * onoff.out_of_band);
  EXPECT_LT(adaptive.energy_J, onoff.energy_J);
}

// The narrow band: 1.4 mm, 0.2 mm hysteresis, 0.05 mm switching noise, on the
// seed's tank. The half-cycles are too short for the noise to let the time constant be told
// apart reliably, but the controller holds the level in the band longer than on-off does,
// and a single noisy re-identification does not send it from one edge to the other.
class NarrowNoisyBand : public ::testing::TestWithParam<std::uint64_t> {};

TEST_P(NarrowNoisyBand, IsOutOfTheBandLessThanOnOffAndNeverBlind) {
  Scenario s = shipped("narrow-noisy-band");
  s.noise.seed = GetParam();
  const RunResult adaptive = sim::run(s, ControllerKind::kAdaptive);
  const RunResult onoff = sim::run(s, ControllerKind::kOnOff);
  EXPECT_LE(adaptive.out_of_band, onoff.out_of_band);
  EXPECT_EQ(adaptive.blind_constant, 0.0);
  ASSERT_TRUE(adaptive.cycles_to_constant.has_value());
  EXPECT_LE(*adaptive.cycles_to_constant, 10U);
  EXPECT_EQ(adaptive.resets, 0U);
  // The outflow step, and at most two more from noise.
  EXPECT_LE(adaptive.relearns, 3U);
  EXPECT_GT(adaptive.constant_output_fraction(), 0.9);
  EXPECT_TRUE(adaptive.ended_constant);
  ASSERT_TRUE(adaptive.learned.has_value());
  EXPECT_NEAR(adaptive.learned->mu_star, (232.5 - 182.05) / 8.09, 0.1);
}

INSTANTIATE_TEST_SUITE_P(TenNoiseSeeds, NarrowNoisyBand, ::testing::Range<std::uint64_t>(1, 11));

// abcd-sim --sweep's promise: random first-order plants of both duties, a third with a dead
// band nobody configured, each with a disturbance. At least 99.9 % at constant output within
// 10 cycles, and none out of control, livelocked or blind.
class Sweep : public ::testing::TestWithParam<std::uint64_t> {};

TEST_P(Sweep, TwoThousandPlantsOfEachDutyReachConstantOutputAndNoneIsLost) {
  for (const auto& summary : sim::run_sweeps(2000, GetParam())) {
    const std::string duty(enum_name(summary.duty));
    EXPECT_EQ(summary.runs, 2000U) << duty;
    EXPECT_GE(summary.reached_constant, 1998U) << duty;
    EXPECT_EQ(summary.lost_control, 0U) << duty;
    EXPECT_EQ(summary.livelocks, 0U) << duty;
    EXPECT_EQ(summary.blind_runs, 0U) << duty;
  }
}

INSTANTIATE_TEST_SUITE_P(ThreeSeeds, Sweep, ::testing::Values(1, 2, 3));

}  // namespace
}  // namespace abcd
