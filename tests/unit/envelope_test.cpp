// The safety envelope (docs/algorithm.md, "The envelope"): in every phase, a level that a
// switch reports out of the band and that the phase's output does not bring back within the
// envelope's bound gets the full range toward the band, as on-off control would give it.
#include <gtest/gtest.h>

#include <string>

#include "abcd/control/adaptive_controller.hpp"
#include "abcd/sim/field_sweep.hpp"
#include "abcd/sim/scenario.hpp"
#include "abcd/sim/simulator.hpp"

namespace abcd {
namespace {

using control::AdaptiveController;
using control::Edge;
using control::Phase;
using sim::ControllerKind;
using sim::FieldClass;
using sim::RunResult;

sim::Scenario shipped(const std::string& name) {
  return sim::load_scenario(std::string(ABCD_SOURCE_DIR) + "/config/scenarios/" + name + ".yaml");
}

// The seed's tank, warm-started in the band: the re-identification meets the lower point and
// turns up with μ* + κδ*, which cannot lift the level under a demand that has grown; the
// switch does not confirm the band until the envelope has given the full range.
TEST(Envelope, ALearningHalfThatDoesNotBringTheLevelBackGivesWayToTheFullRangeWithinTheBound) {
  const ActuatorRange range{0.0, 10.0};
  AdaptiveController controller(range, {});
  controller.start_warm(0.0, {true, false}, {5.0, 1.0, 54.0, 0.0, 0.0});
  ASSERT_EQ(controller.phase(), Phase::kReidentifying);
  const Seconds exit = 50.0;
  controller.on_switches(exit, {false, false});
  ASSERT_LT(controller.output(), range.max);
  const Seconds bound = controller.envelope_bound(Edge::kLower);
  ASSERT_LT(bound, 60.0);  // a quarter of the model's fastest fall, 2T·artanh(0.2) = 22 s
  Seconds t = exit;
  while (controller.output() < range.max && t < exit + 10'000.0) {
    t = std::max(t + 0.1, controller.next_deadline());
    controller.on_deadline(t);
  }
  EXPECT_EQ(controller.output(), range.max);
  EXPECT_LE(t, exit + bound + 1e-9);
  EXPECT_TRUE(controller.envelope_active());
  EXPECT_EQ(controller.envelope_interventions(), 1U);

  // The switch confirms the band long after: the phase's own output is back, and wider than
  // the one that could not do it.
  const double delta_before = controller.delta();
  controller.on_switches(t + 200.0, {true, false});
  EXPECT_FALSE(controller.envelope_active());
  EXPECT_LT(controller.output(), range.max);
  EXPECT_GT(controller.delta(), delta_before);
  EXPECT_EQ(controller.phase(), Phase::kReidentifying);
  EXPECT_EQ(controller.resets(), 0U);
}

// A level that comes back under the learning's output needs no envelope, however slowly.
TEST(Envelope, AReturnWithinTheBoundIsLeftToTheLearning) {
  const ActuatorRange range{0.0, 10.0};
  AdaptiveController controller(range, {});
  controller.start_warm(0.0, {true, false}, {5.0, 1.0, 54.0, 0.0, 0.0});
  controller.on_switches(50.0, {false, false});
  const double output = controller.output();
  const Seconds bound = controller.envelope_bound(Edge::kLower);
  controller.on_switches(50.0 + 0.5 * bound, {true, false});
  controller.on_deadline(50.0 + 2.0 * bound);
  EXPECT_EQ(controller.envelope_interventions(), 0U);
  EXPECT_EQ(controller.output(), output);
}

// Out of the constant phase the disturbance is of a size nothing has measured: the full range
// at once, as on-off control would move at the switch, and the learning from the band on.
TEST(Envelope, ALevelThatLeavesTheConstantPhaseGetsTheFullRangeAtOnce) {
  const ActuatorRange range{0.0, 10.0};
  AdaptiveController controller(range, {});
  controller.resume(0.0, {true, false}, {5.0, 1.0, 54.0, 0.0, 0.0});
  ASSERT_EQ(controller.phase(), Phase::kConstant);
  controller.on_switches(100.0, {true, true});
  EXPECT_EQ(controller.output(), range.min);
  EXPECT_TRUE(controller.envelope_active());
  EXPECT_GT(controller.next_deadline(), 100.0);
  controller.on_switches(103.0, {true, false});
  EXPECT_FALSE(controller.envelope_active());
  EXPECT_EQ(controller.phase(), Phase::kReidentifying);
  EXPECT_GT(controller.output(), range.min);
}

// The tower held a fixed output in settling for hours after each morning's demand change:
// 91 000 s out of the band in three days, ten bands past a switch. Now within on-off's time
// plus the budget of 2 % of the run.
TEST(Envelope, TheWaterTowerIsOutOfTheBandNoLongerThanTwoPercentOfTheRun) {
  const sim::Scenario s = shipped("water-tower");
  const RunResult adaptive = sim::run(s, ControllerKind::kAdaptive);
  const RunResult onoff = sim::run(s, ControllerKind::kOnOff);
  EXPECT_LE(adaptive.out_of_band, onoff.out_of_band + 0.02 * s.duration);
  EXPECT_LT(adaptive.max_excursion_band, 0.5);
  EXPECT_GT(adaptive.envelope_interventions, 0U);
  EXPECT_TRUE(adaptive.ended_constant);
  EXPECT_TRUE(adaptive.ended_in_band);
  EXPECT_LT(adaptive.energy_J, onoff.energy_J);
}

TEST(Envelope, TheSlowTankAndTheConsecutiveStepsStayInTheBandAsOnOffDoes) {
  for (const char* name : {"slow-tank", "consecutive-steps"}) {
    const sim::Scenario s = shipped(name);
    const RunResult adaptive = sim::run(s, ControllerKind::kAdaptive);
    const RunResult onoff = sim::run(s, ControllerKind::kOnOff);
    EXPECT_LE(adaptive.out_of_band, onoff.out_of_band + 60.0) << name;
    EXPECT_LE(adaptive.max_excursion_band, 0.25) << name;
    EXPECT_EQ(adaptive.spurious_exits, 0U) << name;
    EXPECT_TRUE(adaptive.ended_constant && adaptive.ended_in_band) << name;
  }
}

// The first-order classes of the sweep: T of hours, dead bands nobody configured, steps that
// come while the last is being learnt. Every draw stays in the band as on-off keeps it.
TEST(FieldClasses, FirstOrderDrawsStayInTheBandAsOnOffKeepsItInEveryDraw) {
  for (const auto field_class : {FieldClass::kSlow, FieldClass::kDeadBands, FieldClass::kSteps}) {
    const auto summary = sim::run_field_sweep(field_class, 300, 1);
    std::size_t ended = 0;
    for (const auto& c : summary.cases) {
      EXPECT_TRUE(c.out_of_band_met()) << enum_name(field_class) << " " << c.index;
      EXPECT_TRUE(c.excursion_met()) << enum_name(field_class) << " " << c.index;
      ended += c.ended_constant_in_band ? 1U : 0U;
    }
    EXPECT_GE(ended, 297U) << enum_name(field_class);
  }
}

// Towers and pits: the out-of-band time meets its budget in all but a few draws, and the level
// stays within a quarter band in most. On towers that is the envelope's doing (without it, a
// tenth meet the budget); on pits, whose integrating model is corrected from the drift each
// time the level reaches a switch, the correction alone brings most of them back.
TEST(FieldClasses, TowersAndPitsMeetTheOutOfBandBudgetInAlmostEveryDrawAndTheDepthInMost) {
  struct Expected {
    FieldClass field_class;
    std::size_t depth;
    std::size_t band_time_without_at_most;
    std::size_t band_time_without_at_least;
  };
  for (const auto& expected : {Expected{FieldClass::kTowers, 285U, 150U, 0U},
                               Expected{FieldClass::kPits, 297U, 300U, 200U}}) {
    const auto summary = sim::run_field_sweep(expected.field_class, 300, 1);
    std::size_t band_time = 0;
    std::size_t depth = 0;
    std::size_t band_time_without = 0;
    for (const auto& c : summary.cases) {
      band_time += c.out_of_band_met() ? 1U : 0U;
      depth += c.excursion_met() ? 1U : 0U;
      band_time_without += c.without_envelope().out_of_band_met() ? 1U : 0U;
    }
    const auto name = enum_name(expected.field_class);
    EXPECT_GE(band_time, 297U) << name;
    EXPECT_GE(depth, expected.depth) << name;
    EXPECT_LE(band_time_without, expected.band_time_without_at_most) << name;
    EXPECT_GE(band_time_without, expected.band_time_without_at_least) << name;
  }
}

// The stations' summary gives the two- and three-pump draws apart, each counted once.
TEST(FieldClasses, TheStationsSummaryCountsTwoAndThreePumpDrawsApart) {
  const auto summary = sim::run_field_sweep(FieldClass::kStations, 40, 1);
  const auto json = sim::to_json(summary);
  ASSERT_TRUE(json.contains("by_pumps")) << json.dump();
  std::size_t runs = 0;
  std::size_t met = 0;
  for (const auto& [pumps, entry] : json["by_pumps"].items()) {
    EXPECT_TRUE(pumps == "2" || pumps == "3") << pumps;
    runs += entry["runs"].get<std::size_t>();
    met += entry["met"].get<std::size_t>();
  }
  EXPECT_EQ(runs, summary.cases.size());
  EXPECT_EQ(met, json["met"].get<std::size_t>());
  EXPECT_EQ(json["by_pumps"].size(), 2U) << "both sizes drawn";
}

}  // namespace
}  // namespace abcd
