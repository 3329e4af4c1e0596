#include "plan.hpp"

#include <gtest/gtest.h>

#include <set>

namespace abcd::soak {
namespace {

TEST(SoakPlan, ASeedGivesTheSameScheduleAndAnotherSeedAnother) {
  const PlanShape shape;
  EXPECT_EQ(describe(make_plan(7, shape)), describe(make_plan(7, shape)));
  EXPECT_NE(describe(make_plan(7, shape)), describe(make_plan(8, shape)));
}

TEST(SoakPlan, EveryRoundHoldsEveryFaultClassOnceButThePlantDisturbance) {
  const Plan plan = make_plan(3, PlanShape{});
  const std::size_t round = kFaultCount - 1;
  ASSERT_GE(plan.steps.size(), 2 * round);
  for (std::size_t start = 0; start + round <= plan.steps.size(); start += round) {
    std::set<Fault> seen;
    for (std::size_t i = start; i < start + round; ++i) {
      EXPECT_NE(plan.steps[i].fault, Fault::kPlantDisturbance);
      seen.insert(plan.steps[i].fault);
    }
    EXPECT_EQ(seen.size(), round) << "round at step " << start;
  }
  for (const Step& s : plan.steps) {
    if (s.fault == Fault::kPumpTrip) {
      EXPECT_EQ(s.loop, 1U) << "the station is the last loop";
    }
  }
}

TEST(SoakPlan, DisturbancesComeAfterTheFirstLearningAlternateLoopsAndEndWithTheRun) {
  PlanShape shape;
  shape.duration_s = 3600;
  shape.mean_disturbance_s = 200;
  const Plan plan = make_plan(11, shape);
  ASSERT_GE(plan.disturbances.size(), 4U);
  for (std::size_t i = 0; i < plan.disturbances.size(); ++i) {
    EXPECT_GE(plan.disturbances[i].at_s, shape.first_disturbance_s);
    EXPECT_LT(plan.disturbances[i].at_s, shape.duration_s);
    EXPECT_EQ(plan.disturbances[i].loop, i % 2);
    if (i > 0) {
      EXPECT_GT(plan.disturbances[i].at_s, plan.disturbances[i - 1].at_s);
    }
  }
}

TEST(SoakPlan, PausesAverageTheirMeanAndLoopsAreBothAimedAt) {
  PlanShape shape;
  shape.duration_s = 20000;
  shape.mean_pause_s = 10;
  const Plan plan = make_plan(5, shape);
  double sum = 0;
  std::array<int, 2> per_loop{};
  for (const Step& s : plan.steps) {
    EXPECT_GE(s.pause_s, 0.0);
    sum += s.pause_s;
    ++per_loop.at(s.loop);
  }
  const double mean = sum / static_cast<double>(plan.steps.size());
  EXPECT_NEAR(mean, 10.0, 1.0);
  EXPECT_GT(per_loop[0], static_cast<int>(plan.steps.size()) / 3);
  EXPECT_GT(per_loop[1], static_cast<int>(plan.steps.size()) / 3);
}

}  // namespace
}  // namespace abcd::soak
