#include "abcd/plant/plant.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>

#include "abcd/plant/power.hpp"

namespace abcd::plant {
namespace {

// Classic Runge-Kutta with a tiny step, as an independent reference.
double integrate(const std::function<double(double)>& slope, double y, Seconds duration,
                 Seconds step = 1e-3) {
  const long steps = std::lround(duration / step);
  for (long i = 0; i < steps; ++i) {
    const double k1 = slope(y);
    const double k2 = slope(y + 0.5 * step * k1);
    const double k3 = slope(y + 0.5 * step * k2);
    const double k4 = slope(y + step * k3);
    y += step / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  }
  return y;
}

TEST(FirstOrderPlant, AdvancesExactlyAlongTheExponential) {
  FirstOrderPlant plant(54.0, 8.09, 192.05, 200.0);
  const double y = plant.level_after(30.0, 10.0);
  const double target = 8.09 * 10.0 + 192.05;
  EXPECT_DOUBLE_EQ(y, target + (200.0 - target) * std::exp(-30.0 / 54.0));
  EXPECT_NEAR(y, integrate([](double v) { return (-v + 80.9 + 192.05) / 54.0; }, 200.0, 30.0),
              1e-9);
}

TEST(FirstOrderPlant, TimeToReachInvertsLevelAfter) {
  FirstOrderPlant plant(54.0, 8.09, 192.05, 215.0);
  const Seconds t = plant.time_to_reach(250.0, 10.0);
  EXPECT_NEAR(plant.level_after(t, 10.0), 250.0, 1e-9);
  EXPECT_EQ(plant.time_to_reach(250.0, 5.0), kNever);   // steady state 232.5 mm
  EXPECT_EQ(plant.time_to_reach(200.0, 10.0), kNever);  // wrong direction
  EXPECT_EQ(plant.time_to_reach(215.0, 10.0), 0.0);
}

TEST(FirstOrderPlant, ScheduledParametersChangeTheSteadyState) {
  FirstOrderPlant plant(54.0, 8.09, 192.05, 215.0);
  plant.set_parameter("z", 172.05);
  EXPECT_DOUBLE_EQ(plant.steady_state(0.0), 172.05);
  EXPECT_THROW(plant.set_parameter("k", -1.0), std::invalid_argument);
  EXPECT_THROW(plant.set_parameter("nope", 1.0), std::invalid_argument);
}

TEST(FirstOrderPlant, ClosedFormSquaredErrorMatchesQuadrature) {
  FirstOrderPlant plant(54.0, 8.09, 192.05, 250.0);
  const double exact = plant.squared_error_integral(500.0, 3.0, 232.5);
  const double numeric = plant.Plant::squared_error_integral(500.0, 3.0, 232.5);
  EXPECT_NEAR(exact, numeric, 1e-6 * exact);
}

TankParams lab_tank() {
  TankParams p;
  p.outlet_level = 192.05;
  p.outflow_coefficient = 0.2356;
  p.max_inflow = 3.37;
  p.dead_input = 1.0;
  p.max_input = 10.0;
  return p;
}

double tank_slope(const TankParams& p, double y, double u) {
  const double q =
      u <= p.dead_input ? 0.0 : p.max_inflow * (u - p.dead_input) / (p.max_input - p.dead_input);
  const double height = y - p.outlet_level;
  return q - (height > 0.0 ? p.outflow_coefficient * std::sqrt(height) : 0.0);
}

TEST(TankPlant, FillingAndDrainingMatchAFineIntegration) {
  const TankParams p = lab_tank();
  for (const double u : {0.0, 0.5, 3.0, 6.0, 10.0}) {
    for (const double y0 : {180.0, 215.0, 250.0}) {
      TankPlant tank(p, y0);
      const double reference =
          integrate([&](double y) { return tank_slope(p, y, u); }, y0, 120.0, 1e-3);
      EXPECT_NEAR(tank.level_after(120.0, u), reference, 1e-6) << "u=" << u << " y0=" << y0;
    }
  }
}

TEST(TankPlant, TimeToReachInvertsLevelAfter) {
  TankPlant tank(lab_tank(), 215.0);
  const Seconds up = tank.time_to_reach(250.0, 10.0);
  ASSERT_TRUE(std::isfinite(up));
  EXPECT_NEAR(tank.level_after(up, 10.0), 250.0, 1e-7);
  tank.set_level(250.0);
  const Seconds down = tank.time_to_reach(215.0, 0.0);
  EXPECT_NEAR(tank.level_after(down, 0.0), 215.0, 1e-7);
  EXPECT_EQ(tank.time_to_reach(150.0, 0.0), kNever);  // nothing drains below the outlet
}

TEST(TankPlant, LongIntervalsEndAtTheEquilibrium) {
  TankPlant tank(lab_tank(), 215.0);
  const double end = tank.level_after(1e6, 5.0);
  EXPECT_TRUE(std::isfinite(end));
  EXPECT_NEAR(end, tank.steady_state(5.0), 1e-9);
  EXPECT_TRUE(std::isfinite(tank.squared_error_integral(1e5, 5.0, 232.5)));
}

TEST(TankPlant, PumpBelowItsDeadInputMovesNothing) {
  TankPlant tank(lab_tank(), 150.0);  // below the outlet: no outflow either
  EXPECT_DOUBLE_EQ(tank.level_after(100.0, 0.9), 150.0);
  EXPECT_GT(tank.level_after(100.0, 1.5), 150.0);
}

TEST(TankPlant, LinearisationGivesTheLocalTimeConstant) {
  const TankPlant tank(lab_tank(), 232.5);
  const auto local = tank.linearized_at(232.5);
  EXPECT_NEAR(local.time_constant, 2.0 * std::sqrt(232.5 - 192.05) / 0.2356, 1e-9);
  EXPECT_GT(local.gain, 0.0);
}

TEST(PowerModel, CubicInSpeedWithIdleAlwaysDrawn) {
  const PowerModel model;
  EXPECT_DOUBLE_EQ(model.power(0.0), 70.0);
  EXPECT_DOUBLE_EQ(model.power(10.0), 250.0);
  EXPECT_DOUBLE_EQ(model.power(5.0), 70.0 + 180.0 / 8.0);
  // 50 minutes of half-and-half on-off is the seed's 0.134 kWh.
  EnergyMeter meter(model, 0.0);
  meter.add(1500.0, 10.0);
  meter.add(1500.0, 0.0);
  EXPECT_NEAR(meter.energy_J() / 3.6e6, 0.1333, 1e-3);
}

TEST(EnergyMeter, CountsStartsFromStandstillOnly) {
  EnergyMeter meter(PowerModel{}, 0.0);
  meter.on_output(0.0, 10.0);
  meter.on_output(10.0, 5.0);
  meter.on_output(5.0, 0.0);
  meter.on_output(0.0, 2.0);
  EXPECT_EQ(meter.starts(), 2U);
}

}  // namespace
}  // namespace abcd::plant
