#include "abcd/sim/scenario.hpp"

#include <gtest/gtest.h>

#include <string>

#include "abcd/config/yaml_reader.hpp"

namespace abcd::sim {
namespace {

const std::string kValid = R"(name: t
duration: 100
actuator: {min: 0, max: 10}
switches:
  lower: {w: 217.5, h: 2.5}
  upper: {w: 247.5, h: 2.5}
plant: {model: first-order, T: 54, k: 8.09, z: 192.05, y0: 200}
)";

// kValid with its first `from` replaced by `to`.
std::string valid_with(const std::string& from, const std::string& to) {
  std::string text = kValid;
  text.replace(text.find(from), from.size(), to);
  return text;
}

// The message of the ConfigError that parsing `text` throws.
std::string error_of(const std::string& text) {
  try {
    (void)parse_scenario(text, "test.yaml");
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  return "no error";
}

TEST(Scenario, ShippedPaperTankLoads) {
  const Scenario s =
      load_scenario(std::string(ABCD_SOURCE_DIR) + "/config/scenarios/paper-tank.yaml");
  EXPECT_EQ(s.name, "paper-tank");
  EXPECT_DOUBLE_EQ(s.duration, 3000.0);
  ASSERT_EQ(s.events.size(), 1U);
  EXPECT_DOUBLE_EQ(s.events[0].t, 800.0);
  EXPECT_DOUBLE_EQ(s.band_high() - s.band_low(), 35.0);
}

TEST(Scenario, AlarmFloatsComeInPairsOutsideTheBand) {
  const Scenario s = parse_scenario(
      valid_with("  upper: {w: 247.5, h: 2.5}\n",
                 "  upper: {w: 247.5, h: 2.5}\n  high: {w: 255, h: 1}\n  low: {w: 205}\n"),
      "test.yaml");
  ASSERT_TRUE(s.high_alarm && s.low_alarm);
  EXPECT_DOUBLE_EQ(s.high_alarm->setpoint, 255.0);
  EXPECT_TRUE(s.make_alarm_floats().has_value());
  EXPECT_FALSE(parse_scenario(kValid, "test.yaml").make_alarm_floats().has_value());
  EXPECT_NE(error_of(valid_with("  upper: {w: 247.5, h: 2.5}\n",
                                "  upper: {w: 247.5, h: 2.5}\n  high: {w: 255}\n"))
                .find("pairs"),
            std::string::npos);
  EXPECT_NE(error_of(valid_with("  upper: {w: 247.5, h: 2.5}\n",
                                "  upper: {w: 247.5, h: 2.5}\n  high: {w: 249}\n  low: {w: 205}\n"))
                .find("above the upper switch"),
            std::string::npos);
}

TEST(Scenario, AnEventInjectsFloatAndValveFaults) {
  const Scenario s = parse_scenario(kValid + R"(events:
  - {t: 10, stuck: lower}
  - {t: 20, freed: lower, chatter: {switch: upper, period_s: 0.1, for_s: 5}}
  - {t: 30, backflow: {level: 4}}
)",
                                    "test.yaml");
  ASSERT_EQ(s.events.size(), 3U);
  EXPECT_EQ(s.events[0].stuck, SwitchName::kLower);
  EXPECT_TRUE(s.events[0].parameters.empty());
  EXPECT_EQ(s.events[1].freed, SwitchName::kLower);
  ASSERT_TRUE(s.events[1].chatter.has_value());
  EXPECT_EQ(s.events[1].chatter->which, SwitchName::kUpper);
  EXPECT_DOUBLE_EQ(s.events[1].chatter->period_s, 0.1);
  EXPECT_DOUBLE_EQ(s.events[1].chatter->for_s, 5.0);
  ASSERT_TRUE(s.events[2].backflow.has_value());
  EXPECT_DOUBLE_EQ(s.events[2].backflow->level, 4.0);
  EXPECT_DOUBLE_EQ(s.events[2].backflow->after_s, 1.0);
  EXPECT_NE(error_of(kValid + "events:\n  - {t: 10, stuck: middle}\n").find("stuck"),
            std::string::npos);
  EXPECT_NE(error_of(kValid + "events:\n  - {t: 10, backflow: {after_s: 1}}\n").find("level"),
            std::string::npos);
}

TEST(Scenario, UnknownKeyIsNamedWithItsLine) {
  EXPECT_EQ(error_of(kValid + "colour: blue\n"), "test.yaml:8: colour: unknown key");
  EXPECT_EQ(error_of(kValid + "controller:\n  kapa: 1.1\n"),
            "test.yaml:9: controller.kapa: unknown key");
}

TEST(Scenario, OutOfRangeValueIsNamedWithItsLine) {
  EXPECT_EQ(error_of(valid_with("T: 54", "T: -5")),
            "test.yaml:7: plant.T: -5 is out of range (0, inf]");
  EXPECT_EQ(error_of(kValid + "controller: {rho: 1.5}\n"),
            "test.yaml:8: controller.rho: 1.5 is out of range (0, 0.999]");
}

TEST(Scenario, WrongTypesAndMissingKeysAreErrors) {
  EXPECT_EQ(error_of(valid_with("duration: 100", "duration: soon")),
            "test.yaml:2: duration: expected a number, got 'soon'");
  EXPECT_EQ(error_of("name: x\n"), "test.yaml:1: missing required key 'duration'");
  EXPECT_NE(error_of("name: [unclosed\n").find("invalid YAML"), std::string::npos);
}

TEST(Scenario, OverlappingSwitchesAreRejected) {
  EXPECT_NE(error_of(valid_with("w: 247.5, h: 2.5", "w: 221, h: 2.5"))
                .find("switches.upper: the hysteresis zones overlap"),
            std::string::npos);
}

TEST(Scenario, EventsMustNameAPlantParameter) {
  EXPECT_EQ(error_of(kValid + "events:\n  - {t: 10, q: 3}\n"),
            "test.yaml:9: events[0].q: unknown key");
  EXPECT_EQ(error_of(kValid + "events:\n  - {t: 500, z: 3}\n"),
            "test.yaml:9: events[0].t: 500 is out of range [0, 100]");
  EXPECT_EQ(error_of(kValid + "events:\n  - {t: 10, k: -1}\n"),
            "test.yaml:9: events[0].k: k must be a positive number");
}

TEST(Scenario, ControllerChoicesAreChecked) {
  EXPECT_EQ(error_of(kValid + "controller: {rejection: pray}\n"),
            "test.yaml:8: controller.rejection: 'pray' is not one of: offset, gain, relearn");
  const Scenario s = parse_scenario(kValid + "controller: {rejection: gain, kappa: 1.2}\n", "t");
  EXPECT_EQ(s.controller.rejection, control::Rejection::kGain);
  EXPECT_DOUBLE_EQ(s.controller.kappa, 1.2);
}

TEST(Scenario, AnUnknownDutyAndTheSumpsMissingKeysAreNamed) {
  const std::string plant = "plant: {model: first-order, T: 54, k: 8.09, z: 192.05, y0: 200}\n";
  EXPECT_EQ(error_of(valid_with(plant, "duty: drain\n" + plant)).rfind("test.yaml:7: duty", 0), 0U);
  const auto sump = [&](const std::string& duty, const std::string& keys) {
    return valid_with(plant, "duty: " + duty + "\nplant: {model: tank, " + keys + "y0: 0}\n");
  };
  EXPECT_NE(
      error_of(sump("empty", "inflow: 0.4, ")).find("plant: missing required key 'max_outflow'"),
      std::string::npos);
  // A filling tank is the Torricelli one: the sump's keys are not its keys.
  EXPECT_NE(error_of(sump("fill", "inflow: 0.4, max_outflow: 1, "))
                .find("missing required key 'outflow_coefficient'"),
            std::string::npos);
  EXPECT_EQ(error_of(sump("empty", "inflow: 0.4, max_outflow: 1, ")), "no error");
}

TEST(Scenario, MissingFileIsAClearError) {
  try {
    (void)load_scenario("/nonexistent/x.yaml");
    FAIL();
  } catch (const config::ConfigError& e) {
    EXPECT_STREQ(e.what(), "/nonexistent/x.yaml: cannot open file");
  }
}

}  // namespace
}  // namespace abcd::sim

namespace abcd::sim {
namespace {

TEST(ScenarioRestart, RestartEventsAreReadAndCheckedLikeEveryOtherKey) {
  const std::string base =
      "name: r\nduration: 100\nactuator: {min: 0, max: 10}\n"
      "switches:\n  lower: {w: 217.5, h: 2.5}\n  upper: {w: 247.5, h: 2.5}\n"
      "plant: {model: first-order, T: 54, k: 8.09, z: 192.05, y0: 200}\n";
  const Scenario s = parse_scenario(
      base + "events:\n  - {t: 50, restart: cold}\n  - {t: 20, restart: warm, z: 180}\n", "r.yaml");
  ASSERT_EQ(s.events.size(), 2U);
  EXPECT_EQ(s.events[0].restart, Restart::kWarm);  // sorted by time
  EXPECT_EQ(s.events[0].parameters.size(), 1U);
  EXPECT_EQ(s.events[1].restart, Restart::kCold);
  EXPECT_TRUE(s.events[1].parameters.empty());
  try {
    (void)parse_scenario(base + "events:\n  - {t: 5, restart: lukewarm}\n", "r.yaml");
    FAIL() << "accepted restart: lukewarm";
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("restart"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace abcd::sim
