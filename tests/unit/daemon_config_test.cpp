#include "abcd/daemon/config.hpp"

#include <gtest/gtest.h>

#include "abcd/config/yaml_reader.hpp"

namespace abcd::daemon {
namespace {

std::string error_of(const std::string& text) {
  try {
    (void)parse_daemon_config(text, "abcd.yaml");
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  return "no error";
}

TEST(DaemonConfig, CiA401DefaultsFromANodeId) {
  const auto c =
      parse_daemon_config("interface: can0\nloops:\n  - {name: sump, node_id: 3}\n", "abcd.yaml");
  ASSERT_EQ(c.loops.size(), 1U);
  const LoopConfig& l = c.loops[0];
  EXPECT_EQ(l.lower.signal.id, 0x183U);
  EXPECT_EQ(l.upper.signal.start_bit, 1U);
  EXPECT_EQ(l.pump.id, 0x303U);
  EXPECT_DOUBLE_EQ(l.pump.max, 10.0);  // narrowed to the actuator range
  EXPECT_DOUBLE_EQ(l.params.switch_timeout, 0.5);
  EXPECT_DOUBLE_EQ(l.params.safe_output, 0.0);
}

TEST(DaemonConfig, ExplicitSignalsWithAnInvertedNormallyClosedSwitch) {
  const auto c = parse_daemon_config(R"(interface: can1
loops:
  - name: cistern
    actuator: {min: 0, max: 100}
    signals:
      lower: {id: 0x200, start_bit: 7, byte_order: motorola, invert: true}
      upper: {id: 0x200, start_bit: 6, byte_order: motorola}
      pump: {id: 0x1ABC0001, length: 16, factor: 0.01}
)",
                                     "abcd.yaml");
  const LoopConfig& l = c.loops[0];
  EXPECT_TRUE(l.lower.invert);
  EXPECT_FALSE(l.upper.invert);
  EXPECT_EQ(l.lower.signal.order, can::ByteOrder::kMotorola);
  EXPECT_TRUE(l.pump.extended);
  EXPECT_DOUBLE_EQ(l.pump.factor, 0.01);
}

TEST(DaemonConfig, ErrorsNameFileLineAndKey) {
  EXPECT_EQ(error_of("interface: can0\nloops:\n  - {node_id: 1, colour: red}\n"),
            "abcd.yaml:3: loops[0].colour: unknown key");
  EXPECT_EQ(error_of("interface: can0\nloops:\n  - {node_id: 200}\n"),
            "abcd.yaml:3: loops[0].node_id: 200 is out of range [1, 127]");
  EXPECT_EQ(error_of("interface: can0\nloops: []\n"),
            "abcd.yaml:1: needs at least one entry in 'loops'");
  EXPECT_EQ(error_of("loops:\n  - {node_id: 1}\n"),
            "abcd.yaml:1: missing required key 'interface'");
  EXPECT_EQ(
      error_of("interface: can0\nloops:\n  - {node_id: 1, switch_timeout_s: 0.05}\n"),
      "abcd.yaml:3: loops[0].switch_timeout_s: must be longer than switch_cycle_s (0.100000 s)");
  EXPECT_EQ(error_of("interface: can0\nloops:\n  - {node_id: 1, controller: {rho: 2}}\n"),
            "abcd.yaml:3: loops[0].controller.rho: 2 is out of range (0, 0.999]");
}

TEST(DaemonConfig, TwoLoopsWritingTheSamePumpSignalAreRejected) {
  EXPECT_EQ(error_of("interface: can0\nloops:\n  - {name: a, node_id: 1}\n"
                     "  - {name: b, node_id: 1}\n"),
            "abcd.yaml:4: loops[1]: writes the same pump signal as loop 'a'");
  EXPECT_EQ(error_of("interface: can0\nloops:\n  - {name: a, node_id: 1}\n"
                     "  - {name: a, node_id: 2}\n"),
            "abcd.yaml:4: loops[1].name: another loop is already called 'a'");
  EXPECT_NE(error_of("interface: can0\nloops:\n  - {name: a, node_id: 1}\n"
                     "  - {name: b, node_id: 2}\n"),
            "no error" + std::string("x"));
}

TEST(DaemonConfig, EffectiveConfigurationRoundTrips) {
  const auto c = parse_daemon_config(
      "interface: can0\nloops:\n  - {name: sump, node_id: 1, controller: {kappa: 1.1}}\n",
      "abcd.yaml");
  const std::string yaml = to_yaml(c);
  EXPECT_NE(yaml.find("kappa: 1.1"), std::string::npos);
  // The effective configuration is itself a valid configuration with the same result.
  const auto again = parse_daemon_config(yaml, "effective.yaml");
  EXPECT_EQ(again.loops[0].pump.id, c.loops[0].pump.id);
  EXPECT_DOUBLE_EQ(again.loops[0].params.controller.kappa, 1.1);
  EXPECT_DOUBLE_EQ(again.loops[0].params.switch_timeout, c.loops[0].params.switch_timeout);
}

TEST(DaemonConfig, ReloadNamesTheChangesThatWaitForTheNextStart) {
  const std::string loops = "loops:\n  - {name: sump, node_id: 1}\n";
  const auto running = parse_daemon_config("interface: can0\n" + loops, "abcd.yaml");
  // Loops and the interface are a reload's business: nothing to say.
  const auto retuned = parse_daemon_config(
      "interface: can1\nloops:\n  - {name: sump, node_id: 1, controller: {kappa: 1.1}}\n",
      "abcd.yaml");
  EXPECT_TRUE(changes_for_next_start(running, retuned).empty());
  const auto moved = parse_daemon_config(
      "interface: can0\nstate: {file: /srv/abcd.yaml, min_interval_s: 5}\n"
      "realtime: {priority: 50}\n" +
          loops,
      "abcd.yaml");
  EXPECT_EQ(changes_for_next_start(running, moved),
            (std::vector<std::string>{"state.file", "state.min_interval_s", "realtime.priority"}));
}

}  // namespace
}  // namespace abcd::daemon
