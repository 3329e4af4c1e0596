#include "abcd/control/identification.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "abcd/plant/plant.hpp"

namespace abcd::control {
namespace {

// The paper tank: band 215..250 mm, T = 54 s, k = 8.09 mm/V, z = 192.05 mm.
constexpr double kLow = 215.0;
constexpr double kHigh = 250.0;
constexpr double kT = 54.0;
constexpr double kK = 8.09;
constexpr double kZ = 192.05;
const double kMuStar = (0.5 * (kLow + kHigh) - kZ) / kK;
const double kDeltaStar = (kHigh - kLow) / (2.0 * kK);

// Measures one cycle on the real plant model: fall from ȳ with `down`, rise from y̲ with `up`.
CycleMeasurement measure(double down, double up, double T = kT) {
  plant::FirstOrderPlant falling(T, kK, kZ, kHigh);
  plant::FirstOrderPlant rising(T, kK, kZ, kLow);
  return {{down, falling.time_to_reach(kLow, down)}, {up, rising.time_to_reach(kHigh, up)}};
}

TEST(Identification, OneCycleWithKnownTimeConstantGivesExactMuAndDelta) {
  const auto model = estimate_from_cycle(measure(1.0, 9.5), kT);
  ASSERT_TRUE(model.has_value());
  EXPECT_NEAR(model->mu_star, kMuStar, 1e-9);
  EXPECT_NEAR(model->delta_star, kDeltaStar, 1e-9);
}

TEST(Identification, DeltaStarIsHalfTheBandOverTheGainNotTheWholeBand) {
  // The seed's (9) says H/k; its own proof gives H/(2k).
  const auto model = estimate_from_cycle(measure(0.0, 10.0), kT);
  ASSERT_TRUE(model.has_value());
  EXPECT_NEAR(model->delta_star * kK, 0.5 * (kHigh - kLow), 1e-9);
}

TEST(Identification, TimeConstantFromTwoAsymmetricCyclesAtDifferentAmplitudes) {
  // Neither cycle is centred on μ*: the generalised (12) still has T as its root.
  const auto wide = measure(0.5, 10.0);
  const auto narrow = measure(1.6, 8.9);
  const auto T = identify_time_constant(wide, narrow);
  ASSERT_TRUE(T.has_value());
  EXPECT_NEAR(*T, kT, 1e-6 * kT);
}

TEST(Identification, SymmetricCyclesReduceToTheSeedsEquation12) {
  const auto wide = measure(kMuStar - 5.0, kMuStar + 5.0);
  const auto narrow = measure(kMuStar - 4.0, kMuStar + 4.0);
  const auto T = identify_time_constant(wide, narrow);
  ASSERT_TRUE(T.has_value());
  // (12): δ1·tanh(t1⁺/2T) = δ2·tanh(t2⁺/2T).
  EXPECT_NEAR(5.0 * std::tanh(wide.rising.duration / (2.0 * *T)),
              4.0 * std::tanh(narrow.rising.duration / (2.0 * *T)), 1e-9);
}

TEST(Identification, IntegratingPlantHasNoRootAndTheMeanInputIsExact) {
  // y' = g·(u − μ*): half-cycle times are H / (g·|u − μ*|), for which (12) has no root.
  const double mu_star = 4.0;
  const double effort = 60.0;  // H / g
  const auto cycle = [&](double down, double up) {
    return CycleMeasurement{{down, effort / (mu_star - down)}, {up, effort / (up - mu_star)}};
  };
  EXPECT_FALSE(identify_time_constant(cycle(0.0, 10.0), cycle(1.0, 8.0)).has_value());
  const auto model = estimate_from_cycle(cycle(1.0, 8.0), kNever);
  ASSERT_TRUE(model.has_value());
  EXPECT_TRUE(model->integrating());
  EXPECT_NEAR(model->mu_star, mu_star, 1e-12);
  EXPECT_NEAR(model->rise_time(9.0), effort / 5.0, 1e-9);
}

TEST(Identification, ImplausibleCyclesAreRejected) {
  EXPECT_FALSE(estimate_from_cycle({{5.0, 10.0}, {5.0, 10.0}}, kT).has_value());
  EXPECT_FALSE(estimate_from_cycle({{1.0, 0.0}, {9.0, 10.0}}, kT).has_value());
  EXPECT_FALSE(estimate_from_cycle({{1.0, 10.0}, {9.0, kNever}}, kT).has_value());
  EXPECT_FALSE(identify_time_constant(measure(1.0, 9.0), measure(0.0, 10.0)).has_value());
}

TEST(Identification, ModelExactSettlingTakesTLnOnePlusKappaOverKappa) {
  const LearnedModel model{kMuStar, kDeltaStar, kT, 0.0};
  const double kappa = 1.05;
  const double u = kMuStar - kappa * kDeltaStar;
  EXPECT_NEAR(model.settle_time(Edge::kUpper, u, SettlingRule::kModelExact),
              kT * std::log((1.0 + kappa) / kappa), 1e-9);
  // The seed's 0.5·t_p = 0.5·T·ln((κ+1)/(κ−1)), about 1.86·T for κ = 1.05.
  EXPECT_NEAR(model.settle_time(Edge::kUpper, u, SettlingRule::kHalfPredicted),
              0.5 * kT * std::log((kappa + 1.0) / (kappa - 1.0)), 1e-9);
  // And the model-exact move really ends at y* on the plant.
  plant::FirstOrderPlant tank(kT, kK, kZ, kHigh);
  tank.advance(model.settle_time(Edge::kUpper, u, SettlingRule::kModelExact), u);
  EXPECT_NEAR(tank.level(), 0.5 * (kLow + kHigh), 1e-9);
}

TEST(Identification, PredictedHalfCyclesMatchThePlant) {
  const LearnedModel model{kMuStar, kDeltaStar, kT, 0.0};
  const auto cycle = measure(2.0, 9.0);
  EXPECT_NEAR(model.fall_time(2.0), cycle.falling.duration, 1e-9);
  EXPECT_NEAR(model.rise_time(9.0), cycle.rising.duration, 1e-9);
  EXPECT_EQ(model.rise_time(kMuStar + 0.5 * kDeltaStar), kNever);
}

TEST(Identification, TimeToLeaveTheBandFromTheCentre) {
  const LearnedModel model{kMuStar, kDeltaStar, kT, 0.0};
  plant::FirstOrderPlant tank(kT, kK, kZ, 0.5 * (kLow + kHigh));
  EXPECT_NEAR(model.time_to_leave_band(0.0), tank.time_to_reach(kLow, 0.0), 1e-9);
  EXPECT_EQ(model.time_to_leave_band(kMuStar), kNever);
}

}  // namespace
}  // namespace abcd::control
