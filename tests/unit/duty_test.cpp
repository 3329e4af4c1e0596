// Pumps that empty: the mirrored switch view, the emptying plants, and the controllers and
// the simulator on a sump.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

#include "abcd/control/adaptive_controller.hpp"
#include "abcd/control/baselines.hpp"
#include "abcd/plant/plant.hpp"
#include "abcd/sim/scenario.hpp"
#include "abcd/sim/simulator.hpp"
#include "abcd/sim/sweep.hpp"

namespace abcd {
namespace {

using sim::ControllerKind;
using sim::RunResult;
using sim::Scenario;

TEST(Duty, EmptyingMirrorsTheSwitchesAndKeepsTheImpossibleImpossible) {
  EXPECT_EQ(as_filling({true, true}, Duty::kEmpty), (SwitchState{false, false}));
  EXPECT_EQ(as_filling({false, false}, Duty::kEmpty), (SwitchState{true, true}));
  EXPECT_EQ(as_filling({true, false}, Duty::kEmpty), (SwitchState{true, false}));
  EXPECT_TRUE(as_filling({false, true}, Duty::kEmpty).impossible());
  EXPECT_EQ(as_filling({false, true}, Duty::kFill), (SwitchState{false, true}));
}

TEST(Duty, TheEmptyingFirstOrderPlantFallsWithThePump) {
  plant::FirstOrderPlant pit(54.0, 8.09, 265.0, 240.0, Duty::kEmpty);
  EXPECT_DOUBLE_EQ(pit.steady_state(0.0), 265.0);
  EXPECT_DOUBLE_EQ(pit.steady_state(10.0), 265.0 - 80.9);
  EXPECT_LT(pit.level_after(10.0, 10.0), 240.0);
  EXPECT_GT(pit.level_after(10.0, 0.0), 240.0);
  EXPECT_DOUBLE_EQ(pit.linearized_at(240.0).gain, -8.09);
  pit.set_parameter("k", 6.0);  // a gain stays a positive number; the duty gives its sign
  EXPECT_DOUBLE_EQ(pit.steady_state(10.0), 265.0 - 60.0);
  const Seconds t = pit.time_to_reach(230.0, 10.0);
  ASSERT_TRUE(std::isfinite(t));
  EXPECT_NEAR(pit.level_after(t, 10.0), 230.0, 1e-9);
}

TEST(Duty, TheSumpRisesWithItsInflowAndTheDeadInputMovesNothing) {
  plant::SumpParams p;
  p.inflow = 0.4;
  p.max_outflow = 1.0;
  p.dead_input = 2.0;
  p.max_input = 10.0;
  p.floor_level = 100.0;
  plant::SumpPlant sump(p, 230.0);
  EXPECT_DOUBLE_EQ(sump.outflow(2.0), 0.0);
  EXPECT_DOUBLE_EQ(sump.outflow(10.0), 1.0);
  EXPECT_DOUBLE_EQ(sump.level_after(10.0, 1.0), 234.0);   // below the dead input: inflow only
  EXPECT_DOUBLE_EQ(sump.level_after(10.0, 10.0), 224.0);  // 0.4 in, 1.0 out
  EXPECT_DOUBLE_EQ(sump.time_to_reach(224.0, 10.0), 10.0);
  EXPECT_EQ(sump.time_to_reach(240.0, 10.0), kNever);
  EXPECT_DOUBLE_EQ(sump.level_after(1000.0, 10.0), 100.0);  // dry: the floor
  EXPECT_EQ(sump.time_to_reach(50.0, 10.0), kNever);
  EXPECT_FALSE(std::isfinite(sump.linearized_at(230.0).time_constant));
  EXPECT_DOUBLE_EQ(sump.linearized_at(230.0).gain, -1.0 / 8.0);
  EXPECT_THROW(sump.set_parameter("inflow", -1.0), std::invalid_argument);
  sump.set_parameter("inflow", 0.6);
  EXPECT_DOUBLE_EQ(sump.level_after(10.0, 10.0), 226.0);
}

TEST(Duty, OnOffEmptyingRunsThePumpWhenThePitIsFull) {
  control::OnOffController onoff({0.0, 10.0}, Duty::kEmpty);
  onoff.start(0.0, {true, true});
  EXPECT_EQ(onoff.output(), 10.0);
  onoff.on_switches(5.0, {true, false});
  EXPECT_EQ(onoff.output(), 10.0);
  onoff.on_switches(9.0, {false, false});
  EXPECT_EQ(onoff.output(), 0.0);
}

Scenario shipped(const std::string& name) {
  return sim::load_scenario(std::string(ABCD_SOURCE_DIR) + "/config/scenarios/" + name);
}

// The seed's tank as a sump: learned like the tank, μ* = (z − y*)/k, and the inflow step
// relearned.
TEST(Duty, PaperSumpLearnsHoldsAndRejectsTheInflowStep) {
  const Scenario s = shipped("paper-sump.yaml");
  ASSERT_EQ(s.duty(), Duty::kEmpty);
  const RunResult adaptive = sim::run(s, ControllerKind::kAdaptive);
  const RunResult onoff = sim::run(s, ControllerKind::kOnOff);
  ASSERT_TRUE(adaptive.cycles_to_constant.has_value());
  EXPECT_LE(*adaptive.cycles_to_constant, 5U);
  ASSERT_GE(adaptive.constant_entries.size(), 2U);
  EXPECT_LT(adaptive.constant_entries.front(), 800.0);
  EXPECT_GT(adaptive.constant_entries.back(), 800.0);
  EXPECT_TRUE(adaptive.ended_constant);
  ASSERT_TRUE(adaptive.learned.has_value());
  EXPECT_NEAR(adaptive.learned->mu_star, (290.0 - 232.5) / 8.09, 1e-6);
  EXPECT_NEAR(adaptive.learned->time_constant, 54.0, 1e-6);
  EXPECT_LT(adaptive.energy_J, 0.75 * onoff.energy_J);
  EXPECT_LE(adaptive.out_of_band, onoff.out_of_band + 1e-9);
}

// The pit whose outflow does not depend on the level: the integrating model, held at the
// input that balances the inflow.
TEST(Duty, SumpPitIsHeldAtTheInputThatBalancesTheInflow) {
  const Scenario s = shipped("sump-pit.yaml");
  const RunResult adaptive = sim::run(s, ControllerKind::kAdaptive);
  const RunResult onoff = sim::run(s, ControllerKind::kOnOff);
  ASSERT_TRUE(adaptive.cycles_to_constant.has_value());
  EXPECT_TRUE(adaptive.ended_constant);
  ASSERT_TRUE(adaptive.learned.has_value());
  EXPECT_TRUE(adaptive.learned->integrating());
  EXPECT_NEAR(adaptive.learned->mu_star, 6.0, 0.05);  // 0.6 mm/s in after the step
  EXPECT_LT(adaptive.energy_J, onoff.energy_J);
  EXPECT_NEAR(adaptive.out_of_band, 0.0, 1e-9);  // turned at the switching point
}

// The sweep's emptying plant is the filling one mirrored: the controller does the same.
TEST(Duty, AMirroredPlantIsControlledExactlyLikeTheFillingOne) {
  std::mt19937_64 fill_draw(5);
  std::mt19937_64 empty_draw(5);
  for (std::size_t i = 0; i < 20; ++i) {
    const Scenario fill = sim::random_scenario(fill_draw, i, Duty::kFill);
    const Scenario empty = sim::random_scenario(empty_draw, i, Duty::kEmpty);
    const RunResult a = sim::run(fill, ControllerKind::kAdaptive);
    const RunResult b = sim::run(empty, ControllerKind::kAdaptive);
    EXPECT_EQ(a.cycles_to_constant, b.cycles_to_constant) << i;
    EXPECT_NEAR(a.energy_J, b.energy_J, 1e-6 * a.energy_J) << i;
    EXPECT_EQ(a.ended_constant, b.ended_constant) << i;
  }
}

}  // namespace
}  // namespace abcd
