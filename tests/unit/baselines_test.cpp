#include "abcd/control/baselines.hpp"

#include <gtest/gtest.h>

#include "abcd/plant/plant.hpp"

namespace abcd::control {
namespace {

TEST(OnOffController, FullWhenBothDryMinimumWhenBothWetHoldsBetween) {
  OnOffController c({1.0, 9.0});
  c.start(0.0, {false, false});
  EXPECT_EQ(c.output(), 9.0);
  c.on_switches(1.0, {true, false});
  EXPECT_EQ(c.output(), 9.0);
  c.on_switches(2.0, {true, true});
  EXPECT_EQ(c.output(), 1.0);
  c.on_switches(3.0, {true, false});
  EXPECT_EQ(c.output(), 1.0);
}

TEST(PiController, SimcTuningForAFirstOrderPlant) {
  const PiParams p = PiParams::simc(8.09, 54.0, 232.5, 0.5, 0.1);
  EXPECT_DOUBLE_EQ(p.gain, 54.0 / (8.09 * 27.0));
  EXPECT_DOUBLE_EQ(p.integral_time, 54.0);
}

TEST(PiController, RegulatesThePlantToTheSetpointWithoutWindupOvershoot) {
  const ActuatorRange range{0.0, 10.0};
  PiController pi(range, PiParams::simc(8.09, 54.0, 232.5, 0.5, 0.1));
  plant::FirstOrderPlant plant(54.0, 8.09, 192.05, 195.0);  // far below: saturates first
  pi.observe_level(plant.level());
  pi.start(0.0, {});
  double peak = plant.level();
  for (int i = 1; i <= 20000; ++i) {
    plant.advance(0.1, pi.output());
    pi.observe_level(plant.level());
    pi.on_deadline(0.1 * i);
    ASSERT_GE(pi.output(), range.min);
    ASSERT_LE(pi.output(), range.max);
    peak = std::max(peak, plant.level());
  }
  EXPECT_NEAR(plant.level(), 232.5, 1e-3);
  EXPECT_LT(peak - 232.5, 5.0);  // a wound-up integrator would overshoot far more
}

}  // namespace
}  // namespace abcd::control
