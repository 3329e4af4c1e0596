#include "abcd/control/float_diagnosis.hpp"

#include <gtest/gtest.h>

#include <optional>
#include <stdexcept>

#include "abcd/protocol/values.hpp"

namespace abcd::control {
namespace {

namespace diagnosis = protocol::diagnosis;

constexpr Seconds kDebounce = 0.5;
const ActuatorRange kRange{0.0, 10.0};

FloatDiagnosis make(FloatDiagnosisParams params = {}) {
  return FloatDiagnosis(params, kDebounce, kRange);
}

FloatReading reading(bool lower, bool upper) {
  return {{lower, upper}, std::nullopt, std::nullopt};
}

// A filling tank between its switches: the pump stops at the upper switch, and the level
// falls back through its zone after `retrip` s, then on to the lower switch, where the pump
// starts again. One cycle per `period` s from `t`.
Seconds pump_cycle(FloatDiagnosis& d, Seconds t, Seconds retrip,
                   const std::optional<LearnedModel>& model = std::nullopt) {
  d.on_switches(t, reading(true, true));
  d.on_output(t, 0.0, model);  // the stop at the upper switch
  d.on_switches(t + retrip, reading(true, false));
  d.on_switches(t + 100.0, reading(false, false));
  d.on_output(t + 100.0, 10.0, model);
  d.on_switches(t + 101.0, reading(true, false));
  return t + 200.0;
}

TEST(FloatDiagnosis, TheUpperSwitchWetWhileTheLowerIsDryIsTheSwitchOrder) {
  FloatDiagnosis d = make();
  d.on_switches(0.0, reading(true, false));
  EXPECT_EQ(d.conditions(), 0);
  d.on_switches(1.0, reading(false, true));
  EXPECT_EQ(d.conditions(), diagnosis::kSwitchOrder);
  const auto findings = d.take_findings();
  ASSERT_EQ(findings.size(), 1U);
  EXPECT_EQ(findings[0].condition, diagnosis::kSwitchOrder);
  EXPECT_DOUBLE_EQ(findings[0].t, 1.0);
  // Latched: plausible again, still named; and named once.
  d.on_switches(2.0, reading(true, false));
  d.on_switches(3.0, reading(false, true));
  EXPECT_EQ(d.conditions(), diagnosis::kSwitchOrder);
  EXPECT_TRUE(d.take_findings().empty());
  d.clear();
  EXPECT_EQ(d.conditions(), 0);
}

TEST(FloatDiagnosis, ALowerSwitchThatStaysWhileTheUpperChangesIsStuckWhereConfigured) {
  FloatDiagnosisParams params;
  params.stuck_switch_changes = 6;
  FloatDiagnosis d = make(params);
  d.on_switches(0.0, reading(true, false));
  Seconds t = 0.0;
  for (int change = 1; change < 6; ++change) {
    t += 30.0;
    d.on_switches(t, reading(true, change % 2 == 1));
  }
  EXPECT_EQ(d.conditions(), 0) << "five changes of the upper switch are not yet six";
  d.on_switches(t + 30.0, reading(true, false));
  EXPECT_EQ(d.conditions(), diagnosis::kLowerStuck);
  const auto findings = d.take_findings();
  ASSERT_EQ(findings.size(), 1U);
  EXPECT_NE(findings[0].cause.find("lower switch stayed wet while the upper switch changed 6"),
            std::string::npos)
      << findings[0].cause;
}

TEST(FloatDiagnosis, ByDefaultTheOtherSwitchAloneNamesNothing) {
  // A water tower held in the band that leaves it at the top every morning: the upper switch
  // changes, the lower one never needs to.
  FloatDiagnosis d = make();
  d.on_switches(0.0, reading(true, false));
  for (int change = 1; change <= 100; ++change) {
    d.on_switches(600.0 * change, reading(true, change % 2 == 1));
  }
  EXPECT_EQ(d.conditions(), 0);
}

TEST(FloatDiagnosis, ASwitchThatMovesInBetweenIsNotStuck) {
  FloatDiagnosisParams params;
  params.stuck_switch_changes = 4;
  FloatDiagnosis d = make(params);
  d.on_switches(0.0, reading(false, false));
  // Full cycles: each switch changes between two changes of the other.
  Seconds t = 0.0;
  for (int cycle = 0; cycle < 20; ++cycle) {
    d.on_switches(t += 10.0, reading(true, false));
    d.on_switches(t += 10.0, reading(true, true));
    d.on_switches(t += 10.0, reading(true, false));
    d.on_switches(t += 10.0, reading(false, false));
  }
  EXPECT_EQ(d.conditions(), 0);
}

TEST(FloatDiagnosis, TheAlarmFloatBesideASwitchCountsForItAndTheOtherDoesNot) {
  FloatDiagnosis d = make();
  d.on_switches(0.0, {{true, false}, true, false});
  // The low alarm float goes dry and wet again while the lower switch says wet throughout:
  // the level passed the lower switch twice unseen.
  d.on_switches(20.0, {{true, false}, false, false});
  EXPECT_EQ(d.conditions(), 0) << "one change of the float is not yet two";
  d.on_switches(40.0, {{true, false}, true, false});
  EXPECT_EQ(d.conditions(), diagnosis::kLowerStuck);
  const auto findings = d.take_findings();
  ASSERT_EQ(findings.size(), 1U);
  EXPECT_NE(findings[0].cause.find("lower switch stayed wet while the low alarm float changed 2"),
            std::string::npos)
      << findings[0].cause;

  FloatDiagnosis high = make();
  high.on_switches(0.0, {{true, false}, true, false});
  for (int change = 1; change <= 8; ++change) {
    high.on_switches(20.0 * change, {{true, false}, change % 2 == 0, false});
  }
  EXPECT_EQ(high.conditions() & diagnosis::kUpperStuck, 0)
      << "the low float says nothing of the upper switch";

  FloatDiagnosis upper = make();
  upper.on_switches(0.0, {{true, false}, true, false});
  upper.on_switches(20.0, {{true, false}, true, true});
  upper.on_switches(40.0, {{true, false}, true, false});
  EXPECT_EQ(upper.conditions(), diagnosis::kUpperStuck);
}

TEST(FloatDiagnosis, ASwitchThatFollowsItsAlarmFloatIsNotStuck) {
  FloatDiagnosis d = make();
  d.on_switches(0.0, {{true, false}, true, false});
  for (int storm = 0; storm < 10; ++storm) {
    const Seconds t = 100.0 * storm;
    d.on_switches(t + 10.0, {{true, true}, true, false});
    d.on_switches(t + 20.0, {{true, true}, true, true});
    d.on_switches(t + 30.0, {{true, true}, true, false});
    d.on_switches(t + 40.0, {{true, false}, true, false});
  }
  EXPECT_EQ(d.conditions(), 0);
}

TEST(FloatDiagnosis, BounceIsNoEvidenceOfAStuckNeighbour) {
  FloatDiagnosisParams params;
  params.stuck_switch_changes = 4;
  params.chatter_changes = 100;
  FloatDiagnosis d = make(params);
  d.on_switches(0.0, reading(true, false));
  // One crossing of the upper switch with twelve bounces, 0.1 s apart.
  for (int change = 1; change <= 13; ++change) {
    d.on_switches(10.0 + 0.1 * change, reading(true, change % 2 == 1));
  }
  EXPECT_EQ(d.conditions(), 0);
}

TEST(FloatDiagnosis, ManyChangesInsideTheDebounceAreChatter) {
  FloatDiagnosisParams params;
  params.chatter_changes = 10;
  params.chatter_window_s = 60.0;
  FloatDiagnosis d = make(params);
  d.on_switches(0.0, reading(true, false));
  Seconds t = 100.0;
  // Changes 0.2 s apart: each of the ten after the first is within the debounce.
  for (int change = 0; change < 10; ++change) {
    d.on_switches(t += 0.2, reading(true, change % 2 == 0));
  }
  EXPECT_EQ(d.conditions(), 0) << "nine quick changes are not yet ten";
  d.on_switches(t += 0.2, reading(true, true));
  EXPECT_EQ(d.conditions(), diagnosis::kChatter);
  const auto findings = d.take_findings();
  ASSERT_EQ(findings.size(), 1U);
  EXPECT_NE(findings[0].cause.find("upper switch"), std::string::npos) << findings[0].cause;
}

TEST(FloatDiagnosis, QuickReturnsThatTheOutputTurnedAreNotChatter) {
  // A plant faster than the debounce, or the controller reversing at the switch: every return
  // follows an output change, so the level did turn.
  FloatDiagnosis d = make();
  d.on_switches(0.0, reading(true, false));
  d.on_output(0.0, 10.0, std::nullopt);
  Seconds t = 100.0;
  for (int change = 0; change < 40; ++change) {
    const bool wet = change % 2 == 0;
    d.on_switches(t += 0.2, reading(true, wet));
    d.on_output(t, wet ? 0.0 : 10.0, std::nullopt);
  }
  EXPECT_EQ(d.conditions(), 0);
}

TEST(FloatDiagnosis, QuickChangesSpreadBeyondTheWindowAreNotChatter) {
  FloatDiagnosisParams params;
  params.chatter_changes = 10;
  params.chatter_window_s = 60.0;
  FloatDiagnosis d = make(params);
  d.on_switches(0.0, reading(true, false));
  // A bounce pair (two changes 0.2 s apart) at every crossing, one crossing every 20 s.
  Seconds t = 0.0;
  bool upper = false;
  for (int crossing = 0; crossing < 40; ++crossing) {
    t += 20.0;
    upper = !upper;
    d.on_switches(t, reading(true, upper));
    d.on_switches(t + 0.1, reading(true, !upper));
    d.on_switches(t + 0.2, reading(true, upper));
  }
  EXPECT_EQ(d.conditions() & diagnosis::kChatter, 0);
}

TEST(FloatDiagnosis, ARetripFarSoonerThanTheEarlierOnesAfterStopsIsBackflow) {
  FloatDiagnosisParams params;
  params.backflow_repeats = 2;
  FloatDiagnosis d = make(params);
  d.on_switches(0.0, reading(true, false));
  d.on_output(0.0, 10.0, std::nullopt);
  Seconds t = 10.0;
  for (int cycle = 0; cycle < 3; ++cycle) t = pump_cycle(d, t, 20.0);
  EXPECT_EQ(d.conditions(), 0);
  t = pump_cycle(d, t, 1.5);
  EXPECT_EQ(d.conditions(), 0) << "one short re-trip is not yet two in a row";
  t = pump_cycle(d, t, 1.5);
  EXPECT_EQ(d.conditions(), diagnosis::kBackflow);
  const auto findings = d.take_findings();
  ASSERT_EQ(findings.size(), 1U);
  EXPECT_NE(findings[0].cause.find(
                "upper switch tripped again 1.5 s after the pump stopped (0.015 of the way to the "
                "lower switch, the earlier stops at least 0.2), 2 stops in a row"),
            std::string::npos)
      << findings[0].cause;
}

TEST(FloatDiagnosis, ABounceAfterTheStopIsNoRetripButABackflowInsideTheDebounceIs) {
  const auto earlier_stops = [](FloatDiagnosis& d) {
    d.on_switches(0.0, reading(true, false));
    d.on_output(0.0, 10.0, std::nullopt);
    Seconds t = 10.0;
    for (int cycle = 0; cycle < 3; ++cycle) t = pump_cycle(d, t, 20.0);
    return t;
  };
  FloatDiagnosis bounce = make();
  Seconds t = earlier_stops(bounce);
  bounce.on_switches(t, reading(true, true));
  bounce.on_output(t, 0.0, std::nullopt);
  bounce.on_switches(t + 0.1, reading(true, false));  // the contact bounces and settles wet
  bounce.on_switches(t + 0.2, reading(true, true));
  bounce.on_switches(t + 20.0, reading(true, false));
  bounce.on_switches(t + 100.0, reading(false, false));
  EXPECT_EQ(bounce.conditions(), 0);

  FloatDiagnosis backflow = make();
  t = earlier_stops(backflow);
  backflow.on_switches(t, reading(true, true));
  backflow.on_output(t, 0.0, std::nullopt);
  backflow.on_switches(t + 0.3, reading(true, false));  // the column runs back at once
  backflow.on_switches(t + 100.0, reading(false, false));
  EXPECT_EQ(backflow.conditions(), diagnosis::kBackflow);
}

TEST(FloatDiagnosis, ARetripThatVariesWithinTheRatioIsNoBackflow) {
  FloatDiagnosis d = make();
  d.on_switches(0.0, reading(true, false));
  d.on_output(0.0, 10.0, std::nullopt);
  Seconds t = 10.0;
  for (const Seconds retrip : {20.0, 12.0, 30.0, 6.0, 8.0, 2.5, 20.0, 3.0, 1.0}) {
    t = pump_cycle(d, t, retrip);
  }
  EXPECT_EQ(d.conditions(), 0);
}

TEST(FloatDiagnosis, AnOutputAtTheLearnedDeadInputIsAStop) {
  // The pump against its static head moves nothing at 3: its check valve closes there.
  LearnedModel model;
  model.mu_star = 6.0;
  model.delta_star = 1.0;
  model.time_constant = 100.0;
  model.dead_input = 3.0;
  const auto cycle = [&](FloatDiagnosis& d, Seconds t, Seconds retrip) {
    d.on_switches(t, reading(true, true));
    d.on_output(t, 2.5, model);
    d.on_switches(t + retrip, reading(true, false));
    d.on_switches(t + 100.0, reading(false, false));
    d.on_output(t + 100.0, 10.0, model);
    d.on_switches(t + 101.0, reading(true, false));
  };
  FloatDiagnosis d = make();
  d.on_switches(0.0, reading(true, false));
  d.on_output(0.0, 10.0, model);
  Seconds t = 10.0;
  for (const Seconds retrip : {20.0, 20.0, 1.0, 1.0}) {
    cycle(d, t, retrip);
    t += 200.0;
  }
  EXPECT_EQ(d.conditions(), diagnosis::kBackflow);
  // Without the model 2.5 is an output that runs the pump: no stop, nothing judged.
  FloatDiagnosis unaware = make();
  unaware.on_switches(0.0, reading(true, false));
  unaware.on_output(0.0, 10.0, std::nullopt);
  t = 10.0;
  for (const Seconds retrip : {20.0, 20.0, 1.0, 1.0}) {
    unaware.on_switches(t, reading(true, true));
    unaware.on_output(t, 2.5, std::nullopt);
    unaware.on_switches(t + retrip, reading(true, false));
    unaware.on_switches(t + 100.0, reading(false, false));
    unaware.on_output(t + 100.0, 10.0, std::nullopt);
    unaware.on_switches(t + 101.0, reading(true, false));
    t += 200.0;
  }
  EXPECT_EQ(unaware.conditions(), 0);
}

TEST(FloatDiagnosis, AStopLongAfterTheSwitchIsNotItsStop) {
  FloatDiagnosis d = make();
  d.on_switches(0.0, reading(true, false));
  d.on_output(0.0, 10.0, std::nullopt);
  Seconds t = 10.0;
  for (int cycle = 0; cycle < 3; ++cycle) t = pump_cycle(d, t, 20.0);
  // The pump runs on past the switch for 30 s and stops on the way back: the switch returns
  // 1 s after the stop, but 31 s after it changed, and the stop is not the switch's.
  for (int cycle = 0; cycle < 2; ++cycle) {
    d.on_switches(t, reading(true, true));
    d.on_output(t + 30.0, 0.0, std::nullopt);
    d.on_switches(t + 31.0, reading(true, false));
    d.on_switches(t + 100.0, reading(false, false));
    d.on_output(t + 100.0, 10.0, std::nullopt);
    d.on_switches(t + 101.0, reading(true, false));
    t += 200.0;
  }
  EXPECT_EQ(d.conditions(), 0);
}

TEST(FloatDiagnosis, AStopBeforeItsSwitchReturnsOnlyCountsTheRetripWhileStopped) {
  FloatDiagnosis d = make();
  d.on_switches(0.0, reading(true, false));
  d.on_output(0.0, 10.0, std::nullopt);
  Seconds t = 10.0;
  for (int cycle = 0; cycle < 3; ++cycle) t = pump_cycle(d, t, 20.0);
  // The pump starts again before the switch returns, twice: the quick returns after that
  // are the pump's doing, not a backflow.
  for (int cycle = 0; cycle < 2; ++cycle) {
    d.on_switches(t, reading(true, true));
    d.on_output(t, 0.0, std::nullopt);
    d.on_output(t + 1.0, 10.0, std::nullopt);
    d.on_output(t + 1.5, 0.0, std::nullopt);
    d.on_switches(t + 2.0, reading(true, false));
    t += 200.0;
  }
  EXPECT_EQ(d.conditions(), 0);
}

TEST(FloatDiagnosis, TheSumpsStopAtTheLowerSwitchIsJudgedThere) {
  FloatDiagnosis d = make();
  d.on_switches(0.0, reading(true, false));
  d.on_output(0.0, 10.0, std::nullopt);
  Seconds t = 10.0;
  for (const Seconds retrip : {30.0, 30.0, 30.0, 2.0, 2.0}) {
    d.on_switches(t, reading(false, false));
    d.on_output(t, 0.0, std::nullopt);  // the pit is empty: stop
    d.on_switches(t + retrip, reading(true, false));
    d.on_switches(t + 150.0, reading(true, true));
    d.on_output(t + 150.0, 10.0, std::nullopt);
    d.on_switches(t + 151.0, reading(true, false));
    t += 300.0;
  }
  EXPECT_EQ(d.conditions(), diagnosis::kBackflow);
  const auto findings = d.take_findings();
  ASSERT_EQ(findings.size(), 1U);
  EXPECT_NE(findings[0].cause.find("lower switch"), std::string::npos) << findings[0].cause;
}

TEST(FloatDiagnosis, ClearForgetsTheEvidenceToo) {
  FloatDiagnosisParams params;
  params.stuck_switch_changes = 4;
  FloatDiagnosis d = make(params);
  d.on_switches(0.0, reading(true, false));
  for (int change = 1; change <= 3; ++change)
    d.on_switches(30.0 * change, reading(true, change % 2 == 1));
  d.clear();
  d.on_switches(120.0, reading(true, false));
  EXPECT_EQ(d.conditions(), 0) << "three changes before the clear and one after are not four";
  for (int change = 1; change <= 3; ++change)
    d.on_switches(120.0 + 30.0 * change, reading(true, change % 2 == 1));
  EXPECT_EQ(d.conditions(), diagnosis::kLowerStuck);
}

TEST(FloatDiagnosis, ParametersOutOfRangeAreRefusedByName) {
  FloatDiagnosisParams params;
  params.backflow_ratio = 1.0;
  EXPECT_THROW(
      {
        try {
          make(params);
        } catch (const std::invalid_argument& e) {
          EXPECT_NE(std::string(e.what()).find("diagnosis.backflow_ratio"), std::string::npos);
          throw;
        }
      },
      std::invalid_argument);
  params = {};
  params.stuck_float_changes = -1;
  EXPECT_THROW(make(params), std::invalid_argument);
}

}  // namespace
}  // namespace abcd::control
