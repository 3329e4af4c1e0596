// The flows that abcd reports from two floats: the math against plants whose truth is known,
// and abcd-sim's check of it on the shipped scenarios.
#include "abcd/control/flow_estimate.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>

#include "abcd/plant/plant.hpp"
#include "abcd/sim/simulator.hpp"

namespace {

using abcd::Duty;
using abcd::Seconds;
using abcd::control::flow_model;
using abcd::control::LearnedModel;
using abcd::control::PumpedVolume;
using abcd::control::ZeroFlowOutput;

// The seed's tank: T·y' = −y + k·max(u − d, 0) + z, between switching points 216.25 and
// 248.75 mm.
constexpr Seconds kT = 54.0;
constexpr double kGain = 8.09;
constexpr double kOffset = 192.05;
constexpr double kLow = 216.25;
constexpr double kHigh = 248.75;
constexpr double kBand = kHigh - kLow;

// The model a perfect identification gives of the plant above its dead input d.
LearnedModel exact_model(double dead_input) {
  LearnedModel model;
  model.time_constant = kT;
  model.delta_star = kBand / (2.0 * kGain);
  model.mu_star = (0.5 * (kLow + kHigh) - kOffset) / kGain + dead_input;
  return model;
}

TEST(FlowModel, GivesThePumpFlowAndTheDemandOfTheSeedsTankAtTheBandCentre) {
  const abcd::plant::FirstOrderPlant plant(kT, kGain, kOffset, 0.5 * (kLow + kHigh));
  const auto flows = flow_model(exact_model(0.0), 0.0);
  ASSERT_TRUE(flows);
  for (const double u : {2.0, 5.0, 10.0}) {
    EXPECT_NEAR(flows->pump_flow(u) * kBand, plant.pump_flow(u), 1e-12) << "u = " << u;
  }
  EXPECT_NEAR(flows->external_flow() * kBand, plant.external_flow(), 1e-12);
}

TEST(FlowModel, OfAnIntegratingModelIsTheBandOverTheCrossingEffort) {
  // A sump: q_out(u) = 1.0·u/10 mm/s, inflow 0.4 mm/s; 10 mm band.
  abcd::plant::SumpPlant sump({0.4, 1.0, 0.0, 10.0, 0.0}, 5.0);
  LearnedModel model;
  model.mu_star = 4.0;
  model.crossing_effort = 10.0 / 0.1;  // the band over the level's rate per volt
  const auto flows = flow_model(model, 0.0);
  ASSERT_TRUE(flows);
  EXPECT_NEAR(flows->external_flow() * 10.0, sump.external_flow(), 1e-12);
  EXPECT_NEAR(flows->pump_flow(10.0) * 10.0, sump.pump_flow(10.0), 1e-12);
}

TEST(FlowModel, IsEmptyForAModelThatCannotSay) {
  LearnedModel model;  // integrating with no crossing effort
  EXPECT_FALSE(flow_model(model, 0.0));
  model.time_constant = 10.0;  // first order with δ* = 0
  EXPECT_FALSE(flow_model(model, 0.0));
}

TEST(FlowModel, MovesNothingAtOrBelowTheZeroFlowOutput) {
  const auto flows = flow_model(exact_model(2.0), 2.0);
  ASSERT_TRUE(flows);
  EXPECT_EQ(flows->pump_flow(1.0), 0.0);
  EXPECT_EQ(flows->pump_flow(2.0), 0.0);
  EXPECT_GT(flows->pump_flow(2.5), 0.0);
}

TEST(PumpedVolume, CountsWhatWasPumpedBeforeTheFirstModelOnceThereIsOne) {
  PumpedVolume volume;
  volume.add(10.0, 10.0, std::nullopt);
  volume.add(20.0, 0.0, std::nullopt);
  volume.add(5.0, 10.0, std::nullopt);
  EXPECT_EQ(volume.bands(), 0.0);
  EXPECT_DOUBLE_EQ(volume.uncounted(), 15.0);
  const auto flows = flow_model(exact_model(0.0), 0.0);
  volume.add(1.0, 5.0, flows);
  EXPECT_DOUBLE_EQ(volume.bands(), flows->pump_flow(10.0) * 15.0 + flows->pump_flow(5.0) * 1.0);
  EXPECT_EQ(volume.uncounted(), 0.0);
}

TEST(PumpedVolume, LosesNothingWhenMoreOutputsWaitThanItKeepsApart) {
  PumpedVolume volume;
  double input_seconds = 0.0;
  for (int i = 0; i < 500; ++i) {
    const double u = 3.0 + 0.01 * i;
    volume.add(2.0, u, std::nullopt);
    input_seconds += 2.0 * u;
  }
  const auto flows = flow_model(exact_model(0.0), 0.0);
  volume.add(1e-9, 3.0, flows);
  EXPECT_NEAR(volume.bands(), input_seconds / flows->effort, 1e-6);
}

// The fall from ȳ to y̲ with the pump stopped, on the tank with a dead input.
Seconds stopped_fall(double dead_input) {
  abcd::plant::FirstOrderPlant plant(kT, kGain, kOffset, kHigh, Duty::kFill, dead_input);
  return plant.time_to_reach(kLow, 0.0);
}

// One pump-stopped fall fed as the controller's calls would show it.
void feed_fall(ZeroFlowOutput& zero, Seconds start, Seconds duration) {
  zero.on_output(start - 1.0, {true, false}, 10.0);
  zero.on_output(start, {true, true}, 0.0);
  zero.on_output(start + 0.1, {true, false}, 0.0);
  zero.on_output(start + duration, {false, false}, 10.0);
}

TEST(ZeroFlowOutput, IsTheDeadInputThatAFallWithThePumpStoppedShows) {
  ZeroFlowOutput zero(0.0, 0.0);
  feed_fall(zero, 100.0, stopped_fall(2.0));
  const LearnedModel model = exact_model(2.0);
  zero.on_model(500.0, model);
  EXPECT_NEAR(zero.value(model), 2.0, 1e-9);
}

TEST(ZeroFlowOutput, IsTheConfiguredOneWithoutAFallAndWhenTheFallSaysLess) {
  ZeroFlowOutput zero(0.0, 1.5);
  const LearnedModel model = exact_model(0.0);
  zero.on_model(10.0, model);
  EXPECT_EQ(zero.value(model), 1.5);
  feed_fall(zero, 100.0, stopped_fall(0.0));  // no dead band: the fall says 0
  LearnedModel relearnt = model;
  relearnt.mu_star += 0.01;
  zero.on_model(500.0, relearnt);
  EXPECT_EQ(zero.value(relearnt), 1.5);
}

TEST(ZeroFlowOutput, IgnoresAFallWhoseOutputChangedOnTheWay) {
  ZeroFlowOutput zero(0.0, 0.0);
  zero.on_output(100.0, {true, true}, 0.0);
  zero.on_output(150.0, {true, false}, 3.0);
  zero.on_output(200.0, {false, false}, 3.0);
  const LearnedModel model = exact_model(2.0);
  zero.on_model(500.0, model);
  EXPECT_EQ(zero.value(model), 0.0);
}

TEST(ZeroFlowOutput, UsesNoFallFromBeforeTheLastModelForANewOne) {
  ZeroFlowOutput zero(0.0, 0.0);
  feed_fall(zero, 100.0, stopped_fall(2.0));
  const LearnedModel first = exact_model(2.0);
  zero.on_model(500.0, first);
  // What the pump works against changed, the model was learnt again without a stopped fall:
  // the old fall, read with the new μ*, would say another dead input.
  LearnedModel second = first;
  second.mu_star += 1.0;
  zero.on_model(900.0, second);
  EXPECT_NEAR(zero.value(second), 2.0, 1e-9);
}

// abcd-sim's check on every shipped scenario but the one whose noise defeats the
// identification itself (docs/algorithm.md, "Flows from the learned model").
TEST(ShippedScenarioFlows, AreWithinFivePercentAtConstantOutputAndTheVolumeWithinThree) {
  const std::filesystem::path dir = std::string(ABCD_SOURCE_DIR) + "/config/scenarios";
  int checked = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    const auto scenario = abcd::sim::load_scenario(entry.path().string());
    // The worn pump's volume is counted with the unworn pump's model until the floats show the
    // wear: its own test below.
    if (scenario.name == "narrow-noisy-band" || scenario.name == "worn-pump") continue;
    if (scenario.station) continue;  // no flows yet (the test below)
    const auto result = abcd::sim::run(scenario, abcd::sim::ControllerKind::kAdaptive);
    ASSERT_TRUE(result.flows) << scenario.name;
    const auto& flows = *result.flows;
    EXPECT_GT(flows.compared_time, 0.0) << scenario.name;
    EXPECT_LE(flows.external_flow_max_error, 0.05) << scenario.name;
    EXPECT_LE(flows.pump_flow_max_error, 0.05) << scenario.name;
    ASSERT_TRUE(flows.pumped_volume_error()) << scenario.name;
    EXPECT_LE(std::abs(*flows.pumped_volume_error()), 0.03) << scenario.name;
    ++checked;
  }
  EXPECT_GE(checked, 12);
}

TEST(ShippedScenarioFlows, WarnOfNoPumpChangeWhereThePumpDidNotChange) {
  const std::filesystem::path dir = std::string(ABCD_SOURCE_DIR) + "/config/scenarios";
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    const auto scenario = abcd::sim::load_scenario(entry.path().string());
    if (scenario.name == "worn-pump") continue;
    const auto result = abcd::sim::run(scenario, abcd::sim::ControllerKind::kAdaptive);
    if (scenario.station) {
      EXPECT_FALSE(result.flows) << scenario.name << ": a station's flows are not split by pump";
      continue;
    }
    ASSERT_TRUE(result.flows) << scenario.name;
    EXPECT_FALSE(result.flows->capacity_warning_at) << scenario.name;
  }
}

TEST(WornPump, IsNamedAfterTheLoopHasLearntAgainAndTheInflowStepIsNotTakenForIt) {
  const auto scenario =
      abcd::sim::load_scenario(std::string(ABCD_SOURCE_DIR) + "/config/scenarios/worn-pump.yaml");
  const auto result = abcd::sim::run(scenario, abcd::sim::ControllerKind::kAdaptive);
  ASSERT_TRUE(result.flows);
  const auto& flows = *result.flows;
  ASSERT_TRUE(flows.capacity_changed_at);
  EXPECT_EQ(*flows.capacity_changed_at, 3000.0);
  ASSERT_TRUE(flows.capacity_warning_at);
  EXPECT_GT(*flows.capacity_warning_at, 3000.0);
  EXPECT_LE(*flows.capacity_warning_at, 6200.0);
  EXPECT_NEAR(flows.capacity_true_share_at_warning, 0.8, 1e-9);
  EXPECT_FALSE(flows.false_capacity_warning());
  // The estimates after the wear and the inflow step: 0.5 mm/s in, 0.8 mm/s at full speed.
  EXPECT_NEAR(flows.external_flow_estimate, 0.5, 0.025);
  EXPECT_NEAR(flows.pump_capacity_estimate, 0.8, 0.04);
}

}  // namespace
