// Pumps that move nothing below a minimum speed: the plants' dead input, the identification
// that finds one nobody configured, and the controller that never holds an output inside it.
#include <gtest/gtest.h>

#include <stdexcept>
#include <string>
#include <vector>

#include "abcd/control/adaptive_controller.hpp"
#include "abcd/control/identification.hpp"
#include "abcd/plant/plant.hpp"
#include "abcd/sim/scenario.hpp"
#include "abcd/sim/simulator.hpp"

namespace abcd {
namespace {

using sim::ControllerKind;
using sim::RunResult;
using sim::Scenario;

Scenario dead_band_tank(double dead_input) {
  Scenario s =
      sim::load_scenario(std::string(ABCD_SOURCE_DIR) + "/config/scenarios/dead-band-tank.yaml");
  s.plant.tank.dead_input = dead_input;
  return s;
}

TEST(DeadBand, TheFirstOrderPlantMovesNothingAtOrBelowItsDeadInput) {
  const plant::FirstOrderPlant plant(54.0, 8.09, 192.05, 200.0, Duty::kFill, 3.0);
  EXPECT_EQ(plant.steady_state(0.0), 192.05);
  EXPECT_EQ(plant.steady_state(3.0), 192.05);
  EXPECT_DOUBLE_EQ(plant.steady_state(5.0), 192.05 + 8.09 * 2.0);
  const plant::FirstOrderPlant sump(54.0, 8.09, 300.0, 250.0, Duty::kEmpty, 3.0);
  EXPECT_EQ(sump.steady_state(2.0), 300.0);
  EXPECT_DOUBLE_EQ(sump.steady_state(4.0), 300.0 - 8.09);
}

// Rising halves at four inputs and a fall with the pump doing nothing: T, μ*, δ* and the
// dead input exactly, where the usual identification would take the fall's 0 V at its word.
TEST(DeadBand, TheRisingHalvesAndThePumpOffFallGiveTheDeadInput) {
  constexpr double kLow = 215.0;
  constexpr double kHigh = 250.0;
  constexpr double kDead = 3.0;
  const plant::FirstOrderPlant falling(54.0, 8.09, 192.05, kHigh, Duty::kFill, kDead);
  const Seconds pump_off_fall = falling.time_to_reach(kLow, 0.0);
  std::vector<control::HalfCycle> rising;
  for (const double u : {11.0, 12.0, 13.5, 15.0}) {
    const plant::FirstOrderPlant plant(54.0, 8.09, 192.05, kLow, Duty::kFill, kDead);
    rising.push_back({u, plant.time_to_reach(kHigh, u)});
  }
  const auto model = control::identify_with_dead_input(rising, pump_off_fall);
  ASSERT_TRUE(model.has_value());
  EXPECT_NEAR(model->time_constant, 54.0, 1e-3);
  EXPECT_NEAR(model->mu_star, kDead + (232.5 - 192.05) / 8.09, 1e-4);
  EXPECT_NEAR(model->delta_star, 17.5 / 8.09, 1e-4);
  EXPECT_NEAR(model->dead_input, kDead, 1e-4);
  EXPECT_LT(control::rising_prediction_error(*model, rising), 1e-6);
  // The model knows the pump does nothing below its dead input.
  EXPECT_EQ(model->fall_time(0.0), model->fall_time(0.5 * kDead));
}

// Only the wide cycle's fall ran inside the dead band; the narrow one's felt the pump.
TEST(DeadBand, AWideFallInsideTheDeadBandAndANarrowOneAboveItGiveTheDeadInput) {
  constexpr double kLow = 215.0;
  constexpr double kHigh = 250.0;
  constexpr double kDead = 1.0;
  const auto half = [&](double from, double to, double u) {
    const plant::FirstOrderPlant plant(54.0, 8.09, 192.05, from, Duty::kFill, kDead);
    return control::HalfCycle{u, plant.time_to_reach(to, u)};
  };
  const control::CycleMeasurement wide{half(kHigh, kLow, 0.0), half(kLow, kHigh, 10.0)};
  const control::CycleMeasurement narrow{half(kHigh, kLow, 2.0), half(kLow, kHigh, 9.0)};
  const auto model = control::identify_with_dead_wide_fall(wide, narrow);
  ASSERT_TRUE(model.has_value());
  EXPECT_NEAR(model->time_constant, 54.0, 1e-3);
  EXPECT_NEAR(model->mu_star, kDead + (232.5 - 192.05) / 8.09, 1e-6);
  EXPECT_NEAR(model->dead_input, kDead, 1e-6);
}

// A lift-station pit: the inflow does not depend on the level, the pump moves nothing at or
// below 2 V. Its rising halves (the pump emptying the mirrored pit) lie on a line in 1/t, the
// pump-off fall gives the dead input; the first-order fit finds no T and says nothing.
TEST(DeadBand, AnIntegratingPitsRisingHalvesAndItsPumpOffFallGiveMuEffortAndDeadInput) {
  constexpr double kMu = 4.4;
  constexpr double kEffort = 4800.0;  // input·seconds to cross the band
  constexpr double kDead = 2.0;
  std::vector<control::HalfCycle> rising;
  for (const double u : {10.0, 8.0, 7.2, 6.5}) rising.push_back({u, kEffort / (u - kMu)});
  const Seconds pump_off_fall = kEffort / (kMu - kDead);
  EXPECT_FALSE(control::identify_with_dead_input(rising, pump_off_fall).has_value());
  const auto model = control::identify_integrating_with_dead_input(rising, pump_off_fall);
  ASSERT_TRUE(model.has_value());
  EXPECT_TRUE(model->integrating());
  EXPECT_NEAR(model->mu_star, kMu, 1e-9);
  EXPECT_NEAR(model->crossing_effort, kEffort, 1e-6);
  EXPECT_NEAR(model->dead_input, kDead, 1e-9);
  // Halves of a first-order plant that come close to its δ* bend away from a line in 1/t:
  // its own model explains them far better, which is what the controller picks by.
  const plant::FirstOrderPlant first_order(54.0, 8.09, 192.05, 215.0, Duty::kFill, kDead);
  std::vector<control::HalfCycle> curved;
  for (const double u : {10.5, 11.0, 12.0, 15.0}) {
    curved.push_back({u, first_order.time_to_reach(250.0, u)});
  }
  const auto fitted = control::identify_with_dead_input(curved, 24.0);
  ASSERT_TRUE(fitted.has_value());
  const auto line = control::identify_integrating_with_dead_input(curved, 24.0);
  if (line) {
    EXPECT_GT(control::rising_prediction_error(*line, curved),
              2.0 * control::rising_prediction_error(*fitted, curved));
  }
}

TEST(DeadBand, RisingHalvesAtOneInputIdentifyNothing) {
  const std::vector<control::HalfCycle> rising{{10.0, 4.0}, {10.0, 4.0}, {10.0, 4.0}};
  EXPECT_FALSE(control::identify_with_dead_input(rising, 24.0).has_value());
  EXPECT_FALSE(control::identify_with_dead_input({}, 24.0).has_value());
  const std::vector<control::HalfCycle> three{{10.0, 4.0}, {8.0, 6.0}, {6.0, 12.0}};
  EXPECT_FALSE(control::identify_with_dead_input(three, kNever).has_value());
}

// The case: a Torricelli tank whose pump moves nothing below 2, 3 or 3.5 V and needs
// 4-5 V. Constant output within 10 cycles, held above the dead band, before and after the
// outflow step, and never blind.
class DeadBandTank : public ::testing::TestWithParam<double> {};

TEST_P(DeadBandTank, IsHeldAtConstantOutputAboveTheDeadBandItFound) {
  const double dead_input = GetParam();
  const Scenario s = dead_band_tank(dead_input);
  const RunResult adaptive = sim::run(s, ControllerKind::kAdaptive);
  const RunResult onoff = sim::run(s, ControllerKind::kOnOff);
  ASSERT_TRUE(adaptive.cycles_to_constant.has_value());
  EXPECT_LE(*adaptive.cycles_to_constant, 10U);
  EXPECT_TRUE(adaptive.ended_constant);
  EXPECT_EQ(adaptive.resets, 0U);
  EXPECT_LE(adaptive.relearns, 2U);  // the outflow step, and nothing else
  EXPECT_EQ(adaptive.blind_constant, 0.0);
  EXPECT_LE(adaptive.out_of_band, onoff.out_of_band + 1e-9);
  ASSERT_TRUE(adaptive.learned.has_value());
  EXPECT_NEAR(adaptive.learned->dead_input, dead_input, 0.05);
  EXPECT_GT(adaptive.learned->mu_star, dead_input + 0.3);
  EXPECT_LT(adaptive.energy_J, onoff.energy_J);
  ASSERT_GE(adaptive.constant_entries.size(), 2U);
  EXPECT_GT(adaptive.constant_entries.back(), 4000.0);
}

INSTANTIATE_TEST_SUITE_P(TwoThreeAndThreeAndAHalfVolts, DeadBandTank,
                         ::testing::Values(2.0, 3.0, 3.5));

// With min_effective configured, an output the pump cannot act on is never sent: where the
// controller wants the dead input or less, the pump is stopped.
TEST(DeadBand, AConfiguredMinimumEffectiveOutputIsNeverSentAndNeitherIsAnythingBelowIt) {
  Scenario s = dead_band_tank(3.0);
  s.actuator.min_effective = 3.0;
  sim::RunOptions options;
  options.trace = true;
  options.trace_interval = 0.5;
  const RunResult adaptive = sim::run(s, ControllerKind::kAdaptive, options);
  ASSERT_FALSE(adaptive.trace.empty());
  for (const auto& point : adaptive.trace) {
    EXPECT_TRUE(point.output == s.actuator.min || point.output > 3.0)
        << "output " << point.output << " at " << point.t << " s";
  }
  ASSERT_TRUE(adaptive.cycles_to_constant.has_value());
  EXPECT_LE(*adaptive.cycles_to_constant, 5U);
  ASSERT_TRUE(adaptive.learned.has_value());
  EXPECT_GT(adaptive.learned->mu_star, 3.3);
}

TEST(DeadBand, AnActuatorWhoseMinimumEffectiveOutputIsItsMaximumIsRejected) {
  ActuatorRange range{0.0, 10.0, 10.0};
  EXPECT_THROW(range.validate(), std::invalid_argument);
  EXPECT_THROW((void)sim::parse_scenario("name: x\nduration: 10\nactuator: {min: 0, max: 10, "
                                         "min_effective: 10}\nswitches: {lower: {w: 1, h: 0.1}, "
                                         "upper: {w: 2, h: 0.1}}\nplant: {T: 1, k: 1, y0: 0}\n",
                                         "inline"),
               std::exception);
}

}  // namespace
}  // namespace abcd
