#include "abcd/control/limit_forecast.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "abcd/sim/simulator.hpp"

namespace abcd::control {
namespace {

// A pump that moves u/100 bands per second (effort 100 output·s per band), 0..10.
constexpr ActuatorRange kRange{0.0, 10.0};
const FlowModel kFlows{100.0, 0.0, 5.0};

constexpr SwitchState kBelow{false, false};
constexpr SwitchState kInBand{true, false};
constexpr SwitchState kAbove{true, true};

// A storm beyond the pump's capacity, in filling terms: the level came in at the upper switch
// at full output and fell through the band at 0.1 − 0.25 bands per second. Once out for
// longer than the pump alone needs for a band (10 s), the forecast counts down.
TEST(LimitForecast, AFullTraverseGivesTheRateAndOnceThePumpCannotCopeTheTimeToTheLimit) {
  LimitForecast forecast(kRange, 4.0, 1.0);
  forecast.on_call(-1.0, kAbove, 10.0, kFlows, false);
  forecast.on_call(0.0, kInBand, 10.0, kFlows, false);
  EXPECT_FALSE(forecast.outside());
  EXPECT_FALSE(forecast.time_to_limit());
  const Seconds exit = 1.0 / 0.15;
  forecast.on_call(exit, kBelow, 10.0, kFlows, false);
  ASSERT_EQ(forecast.outside(), LimitSide::kBelow);
  ASSERT_TRUE(forecast.external_flow_seen());
  EXPECT_NEAR(*forecast.external_flow_seen(), 0.25, 1e-9);
  EXPECT_FALSE(forecast.time_to_limit()) << "the pump may still bring it back";
  forecast.on_call(exit + 5.0, kBelow, 10.0, kFlows, false);
  EXPECT_FALSE(forecast.not_recovering()) << "the pump needs 10 s for a band";
  forecast.on_call(exit + 10.5, kBelow, 10.0, kFlows, false);
  EXPECT_TRUE(forecast.not_recovering());
  ASSERT_TRUE(forecast.time_to_limit());
  EXPECT_NEAR(*forecast.time_to_limit(), (4.0 - 10.5 * 0.15) / 0.15, 1e-9);
  forecast.on_call(exit + 30.0, kBelow, 10.0, kFlows, false);
  EXPECT_EQ(forecast.time_to_limit(), 0.0) << "due already";
  forecast.on_call(exit + 40.0, kInBand, 10.0, kFlows, false);
  EXPECT_FALSE(forecast.outside());
  EXPECT_FALSE(forecast.time_to_limit());
  EXPECT_FALSE(forecast.not_recovering());
}

// The alarm float half a band beyond the switch corrects both the depth and the rate: the
// storm grew after the level left (0.3 instead of the 0.25 the band showed).
TEST(LimitForecast, AnAlarmFloatBeyondTheSwitchGivesTheDepthAndTheRateOutThere) {
  LimitForecast forecast(kRange, 4.0, 1.0);
  forecast.set_alarm_float(LimitSide::kBelow, 0.5);
  forecast.on_call(-1.0, kAbove, 10.0, kFlows, false);
  forecast.on_call(0.0, kInBand, 10.0, kFlows, false);
  const Seconds exit = 1.0 / 0.15;
  forecast.on_call(exit, kBelow, 10.0, kFlows, false);
  const Seconds at_float = exit + 0.5 / 0.2;  // 0.3 − 0.1 bands per second outward
  forecast.on_alarm_float(LimitSide::kBelow);
  forecast.on_call(at_float, kBelow, 10.0, kFlows, false);
  EXPECT_NEAR(*forecast.external_flow_seen(), 0.3, 1e-9);
  forecast.on_call(exit + 11.0, kBelow, 10.0, kFlows, false);
  ASSERT_TRUE(forecast.time_to_limit());
  const double depth = 0.5 + 0.2 * (exit + 11.0 - at_float);
  EXPECT_NEAR(*forecast.time_to_limit(), (4.0 - depth) / 0.2, 1e-9);
}

// From the constant phase the level is known at the band centre; a demand the full pump
// meets exactly gives no forecast, nor does an output below full.
TEST(LimitForecast, FromTheConstantPhaseTheCentreIsTheStartAndAPumpThatCopesGivesNone) {
  LimitForecast forecast(kRange, 2.0, 1.0);
  forecast.on_call(0.0, kInBand, 5.0, kFlows, false);
  forecast.on_call(1.0, kInBand, 5.0, kFlows, true);  // q = 0.1 against p(5) = 0.05
  forecast.on_call(11.0, kBelow, 10.0, kFlows, false);
  ASSERT_TRUE(forecast.external_flow_seen());
  EXPECT_NEAR(*forecast.external_flow_seen(), 0.1, 1e-9);
  EXPECT_FALSE(forecast.time_to_limit()) << "full output meets the demand";
  EXPECT_FALSE(forecast.not_recovering());
  forecast.on_call(12.0, kBelow, 4.0, kFlows, false);
  EXPECT_FALSE(forecast.time_to_limit()) << "below full output the forecast is the controller's";
}

TEST(LimitForecast, NoRateWithoutAModelATimedMotionOrAConfiguredLimit) {
  LimitForecast unknown_limits(kRange, 0.0, 0.0);
  unknown_limits.on_call(0.0, kAbove, 10.0, kFlows, false);
  unknown_limits.on_call(1.0, kInBand, 10.0, kFlows, false);
  unknown_limits.on_call(2.0, kBelow, 10.0, kFlows, false);
  EXPECT_TRUE(unknown_limits.external_flow_seen());
  EXPECT_FALSE(unknown_limits.time_to_limit());

  LimitForecast same_switch(kRange, 2.0, 2.0);
  same_switch.on_call(0.0, kBelow, 10.0, kFlows, false);
  same_switch.on_call(1.0, kInBand, 0.0, kFlows, false);
  same_switch.on_call(2.0, kBelow, 0.0, kFlows, false);  // in and out at the lower switch
  EXPECT_EQ(same_switch.outside(), LimitSide::kBelow);
  EXPECT_FALSE(same_switch.external_flow_seen());
  EXPECT_FALSE(same_switch.time_to_limit());

  // From below to above with the band's frames lost: that side, with no rate to go on.
  LimitForecast skipped(kRange, 2.0, 2.0);
  skipped.on_call(0.0, kAbove, 10.0, kFlows, false);
  skipped.on_call(1.0, kInBand, 10.0, kFlows, false);
  skipped.on_call(2.0, kBelow, 10.0, kFlows, false);
  skipped.on_call(3.0, kAbove, 10.0, kFlows, false);
  EXPECT_EQ(skipped.outside(), LimitSide::kAbove);
  EXPECT_FALSE(skipped.external_flow_seen());
  skipped.on_call(4.0, SwitchState{false, true}, 10.0, kFlows, false);  // impossible
  EXPECT_FALSE(skipped.outside());

  LimitForecast no_model(kRange, 2.0, 2.0);
  no_model.on_call(0.0, kAbove, 10.0, std::nullopt, false);
  no_model.on_call(1.0, kInBand, 10.0, std::nullopt, false);
  no_model.on_call(2.0, kBelow, 10.0, std::nullopt, false);
  EXPECT_FALSE(no_model.external_flow_seen());
  EXPECT_FALSE(no_model.time_to_limit());
  EXPECT_FALSE(no_model.not_recovering());
}

// Above the band with the pump stopped, an inflow besides the pump raises the level on: the
// upper limit, at the rate the rise through the band showed.
TEST(LimitForecast, AboveTheBandTheUpperLimit) {
  LimitForecast forecast(kRange, 2.0, 0.5);
  forecast.on_call(0.0, kBelow, 0.0, kFlows, false);
  forecast.on_call(1.0, kInBand, 0.0, kFlows, false);
  forecast.on_call(21.0, kAbove, 0.0, kFlows, false);  // a band in 20 s with the pump off
  ASSERT_EQ(forecast.outside(), LimitSide::kAbove);
  EXPECT_NEAR(*forecast.external_flow_seen(), -0.05, 1e-9);
  forecast.on_call(40.0, kAbove, 0.0, kFlows, false);
  EXPECT_FALSE(forecast.not_recovering()) << "the model's demand needs 20 s for a band";
  EXPECT_FALSE(forecast.time_to_limit());
  forecast.on_call(42.0, kAbove, 0.0, kFlows, false);
  EXPECT_TRUE(forecast.not_recovering());
  ASSERT_TRUE(forecast.time_to_limit());
  EXPECT_NEAR(*forecast.time_to_limit(), 0.0, 1e-9) << "0.5 bands at 0.05 per second: 10 s";
}

// abcd-sim's check against the plant: in sump-storm's cloudburst the pit passes the high
// float with the pump at full output, and the time to one band above the upper switch, said
// then, is when the pit gets there; the scenarios without a storm get no forecast (every
// forecast there would be false). fast-sump's storm, on a first-order pit, gets one that does
// not come true: its rise slows as the level nears its balance, which the rate leaves out.
TEST(LimitForecast, SumpStormsTimeToSpillFromTheHighFloatIsWhenThePitGetsThere) {
  for (const char* name : {"sump-storm", "sump-pit", "paper-tank", "paper-sump", "water-tower",
                           "consecutive-steps", "worn-pump"}) {
    const auto scenario =
        sim::load_scenario(std::string(ABCD_SOURCE_DIR) + "/config/scenarios/" + name + ".yaml");
    const auto result = sim::run(scenario, sim::ControllerKind::kAdaptive);
    ASSERT_TRUE(result.flows) << name;
    const auto& episodes = result.flows->limit_episodes;
    EXPECT_EQ(result.flows->limits_reached_unforecast, 0U) << name;
    if (std::string(name) != "sump-storm") {
      EXPECT_TRUE(episodes.empty()) << name;
      continue;
    }
    ASSERT_EQ(episodes.size(), 1U);
    ASSERT_TRUE(episodes[0].reached_at);
    ASSERT_TRUE(episodes[0].relative_error());
    EXPECT_LT(std::abs(*episodes[0].relative_error()), 0.05);
    EXPECT_GT(*episodes[0].reached_at - episodes[0].forecast_made, 60.0) << "said in time";
  }
}

}  // namespace
}  // namespace abcd::control
