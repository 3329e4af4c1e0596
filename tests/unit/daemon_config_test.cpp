#include "abcd/daemon/config.hpp"

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <functional>
#include <set>
#include <string_view>
#include <vector>

#include "../files.hpp"
#include "abcd/config/yaml_reader.hpp"
#include "abcd/daemon/nodes.hpp"

namespace abcd::daemon {
namespace {

void expect_round_trip(const DaemonConfig& c);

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

TEST(DaemonConfig, AlarmFloatsOnTheNodesInputsThreeAndFourWithOutputsByDuty) {
  const auto c = parse_daemon_config(
      "interface: can0\nloops:\n  - {name: sump, node_id: 2, duty: empty, alarms: {high: {}, "
      "low: {}}}\n  - {name: tank, node_id: 3, alarms: {high: {output: 4}}}\n",
      "abcd.yaml");
  const LoopConfig& sump = c.loops[0];
  ASSERT_TRUE(sump.high_alarm && sump.low_alarm);
  EXPECT_EQ(sump.high_alarm->signal.id, 0x182U);
  EXPECT_EQ(sump.high_alarm->signal.start_bit, 2U);
  EXPECT_EQ(sump.low_alarm->signal.start_bit, 3U);
  EXPECT_EQ(sump.params.high_alarm, (AlarmFloat{true, 10.0}));  // flooding: full speed
  EXPECT_EQ(sump.params.low_alarm, (AlarmFloat{true, 0.0}));    // dry run: stop
  const LoopConfig& tank = c.loops[1];
  EXPECT_EQ(tank.params.high_alarm, (AlarmFloat{true, 4.0}));
  EXPECT_FALSE(tank.low_alarm.has_value());
  EXPECT_FALSE(tank.params.low_alarm.fitted);
  expect_round_trip(c);
}

TEST(DaemonConfig, AnAlarmFloatNeedsItsSignalAndASignalItsAlarm) {
  const std::string signals =
      "interface: can0\nloops:\n  - signals: {lower: {id: 0x181}, upper: {id: 0x181, "
      "start_bit: 1}, pump: {id: 0x301, length: 16}";
  EXPECT_NE(error_of(signals + "}\n    alarms: {high: {}}\n").find("needs its signal"),
            std::string::npos);
  EXPECT_NE(error_of(signals + ", high: {id: 0x181, start_bit: 2}}\n").find("no alarms entry"),
            std::string::npos);
  EXPECT_NE(error_of(signals + ", high: {id: 0x181, start_bit: 1}}\n    alarms: {high: {}}\n")
                .find("shares bits"),
            std::string::npos);
  EXPECT_NE(error_of("interface: can0\nloops:\n  - {node_id: 1, alarms: {high: {output: 11}}}\n")
                .find("output"),
            std::string::npos);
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

TEST(DaemonConfig, AStringThatIsNotUtf8IsRejected) {
  // yaml-cpp would print the byte as U+FFFD: the effective configuration would name another
  // loop than the one read.
  EXPECT_EQ(error_of("interface: can0\nloops:\n  - {name: \xf5"
                     "tank, node_id: 1}\n"),
            "abcd.yaml:3: loops[0].name: is not valid UTF-8");
  EXPECT_EQ(error_of("interface: can0\nloops:\n  - {name: \xc0\xaf, node_id: 1}\n"),
            "abcd.yaml:3: loops[0].name: is not valid UTF-8");  // an overlong '/'
  EXPECT_EQ(error_of("interface: can0\nloops:\n  - {name: \xed\xa0\x80, node_id: 1}\n"),
            "abcd.yaml:3: loops[0].name: is not valid UTF-8");  // a surrogate
  EXPECT_EQ(error_of("interface: can0\nloops:\n  - {name: Zisterne-S\xc3\xbc"
                     "d, node_id: 1}\n"),
            "no error");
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

// Every key of docs/configuration.md's "Daemon" section, each set to a value that is not its
// default, with numbers that 15 or 16 significant digits would not give back exactly.
constexpr const char* kEveryKey = R"(interface: vcan7
log_level: debug
interface_control: true
realtime: {priority: 40, lock_memory: true}
state:
  enabled: false
  file: /srv/abcd/state.yaml
  max_age_days: 7.3
  min_interval_s: 5.000000000000001
  counters_interval_s: 600.0000000000001
canopen: {master_node_id: 100, heartbeat_ms: 50, consumer_time_ms: 250}
loops:
  - name: sump
    node_id: 5
    invert: {lower: true, upper: true, high: true, low: true}
    actuator: {min: 1, max: 20, min_effective: 2}
    alarms: {high: {output: 3}, low: {output: 4}}
    safe_output: 2.5
    setpoint_period_s: 0.20000000000000004
    status_period_s: 2
    switch_cycle_s: 0.2
    switch_timeout_s: 0.7
    slew_rate: 1.5
    min_switch_interval_s: 0.4
    no_progress_factor: 12
    pump_protection: {max_starts_per_hour: 6, min_off_time_s: 30, min_run_time_s: 20,
                      max_run_time_s: 600, restart_delay_s: 45}
    no_progress: {action: stop, retry_after_s: 900, max_tries: 2}
    manual_timeout_s: 3600
    flows: {band_volume_m3: 2.5, pump_power_kw: 1.1, capacity_warning: {low: 0.7, high: 1.3},
            band_height_m: 0.4, spill_above_upper_m: 0.5, dry_below_lower_m: 0.2,
            high_alarm_above_upper_m: 0.1, low_alarm_below_lower_m: 0.05}
    diagnosis: {stuck_float_changes: 3, stuck_switch_changes: 20, chatter_changes: 8,
                chatter_window_s: 30, backflow_ratio: 0.2, backflow_repeats: 2}
    drive: {run_enable: {output: 1, bit: 3}, running: {bit: 6, invert: true},
            drive_fault: {bit: 7, invert: true}, run_feedback_timeout_s: 5}
    canopen:
      eds: )" ABCD_SOURCE_DIR R"(/tests/eds/abcd-plant.eds
      output_counts: {min: 1000, max: 20000}
    controller:
      kappa: 1.2
      rho: 0.7
      symmetry_tolerance: 0.2
      max_mean_iterations: 5
      reuse_mean_cycle: false
      reset_factor: 3
      max_extra_identification_cycles: 4
      settling: half-predicted
      rejection: gain
      one_cycle_reidentification: false
      envelope: false
      correction_timeout_factor: 2.5
      reidentification_trust_factor: 7
      debounce_s: 0.25
      mu0: 10.1
      delta0: 12.000000000000002
  - name: cistern
    signals:
      lower: {id: 0x200, extended: true, start_bit: 7, byte_order: motorola, signed: true,
              factor: 2, offset: -1, min: -3, max: 3, invert: true}
      upper: {id: 0x1ABC0002, start_bit: 9, length: 2, factor: 0.5, offset: 0.1, min: 0.1,
              max: 1.6}
      pump: {id: 0x301, start_bit: 3, length: 20, byte_order: motorola, signed: true,
             factor: 0.002, offset: 0.7, min: 1.5, max: 15.25}
      run_enable: {id: 0x202, start_bit: 4, frame_length: 2}
      running: {id: 0x1ABC0002, start_bit: 12}
      drive_fault: {id: 0x1ABC0002, start_bit: 13}
    actuator: {min: 1, max: 20}
    flows: {area_m2: 3, band_height_m: 0.5}
  - name: pit
    signals:
      lower: {id: 0x186}
      upper: {id: 0x186, start_bit: 1}
      pump: {id: 0x306, start_bit: 32, length: 16}
    duty: empty
    canopen:
      node: 6
      analog_output: 3
      nmt_master: false
      heartbeat_s: 0.25
      rpdo_deadline_s: 0.75
      guard_time_s: 0.2
      life_time_factor: 5
      communication_error: stopped
      device_profile: 0
      vendor_id: 0x12E
      product_code: 0x191
      store: true
      sdo_timeout_s: 0.2
      writes:
        - {index: 0x2000, subindex: 1, type: u16, value: 3, name: input filter}
  - name: station
    node_id: 8
    duty: empty
    station:
      alternation: starts
      alternate_every: 3
      assist_delay_s: 90
      exercise_after_h: 48
      exercise_s: 60
      max_starts_per_hour: 8
      pumps:
        - {name: P1, analog_output: 2, min_effective: 1.5, fault: {bit: 6, invert: true}}
        - {name: P2, analog_output: 4, fault: {bit: 7}}
        - {name: P3, node: 9, analog_output: 3, fault: {bit: 6}}
  - name: booster
    signals:
      lower: {id: 0x190}
      upper: {id: 0x190, start_bit: 1}
    station:
      pumps:
        - {name: A, signal: {id: 0x310, length: 16}}
        - {name: B, signal: {id: 0x310, start_bit: 16, length: 16},
           fault: {id: 0x190, start_bit: 2}}
)";

bool is_key_char(char c) {
  return (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_';
}

// The words of `text` written as `word:`, the way YAML keys are.
std::vector<std::string> yaml_keys_in(std::string_view text) {
  std::vector<std::string> keys;
  for (std::size_t i = 0; i < text.size();) {
    if (!is_key_char(text[i])) {
      ++i;
      continue;
    }
    const std::size_t begin = i;
    while (i < text.size() && is_key_char(text[i])) ++i;
    if (i < text.size() && text[i] == ':') keys.emplace_back(text.substr(begin, i - begin));
  }
  return keys;
}

// The words of `text` written as `word` between backticks.
std::vector<std::string> quoted_words_in(std::string_view text) {
  std::vector<std::string> words;
  for (auto open = text.find('`'); open != std::string_view::npos; open = text.find('`', open)) {
    const auto close = text.find('`', open + 1);
    if (close == std::string_view::npos) break;
    const auto word = text.substr(open + 1, close - open - 1);
    if (!word.empty() && std::all_of(word.begin(), word.end(), is_key_char))
      words.emplace_back(word);
    open = close + 1;
  }
  return words;
}

// A line of the YAML example with a commented-out key turned back into that key, and with any
// trailing comment removed. A comment line that holds no key becomes empty.
std::string uncommented(std::string line) {
  const auto first = line.find_first_not_of(" \t");
  if (first != std::string::npos && line[first] == '#') {
    line.erase(0, first + 1);
    const auto keys = yaml_keys_in(line.substr(0, line.find(':') + 1));
    if (keys.empty()) return {};
  }
  return line.substr(0, line.find(" #"));
}

// The keys docs/configuration.md names for the daemon: those of its YAML example (commented
// out ones too), its list of signal keys and its table of controller keys. Plain string
// scanning: GCC 12's std::regex trips -Wmaybe-uninitialized in the sanitized build.
std::set<std::string> documented_daemon_keys() {
  const std::string doc = testing::slurp(ABCD_SOURCE_DIR "/docs/configuration.md");
  std::set<std::string> keys;
  const auto daemon = doc.find("## Daemon");
  const auto example = doc.find("```yaml", daemon);
  const auto example_end = doc.find("```", example + 7);
  std::istringstream lines(doc.substr(example + 7, example_end - example - 7));
  for (std::string line; std::getline(lines, line);) {
    for (auto& key : yaml_keys_in(uncommented(line))) keys.insert(std::move(key));
  }
  const auto signal_keys = doc.find("Signal keys:");
  const std::string signal_text =
      doc.substr(signal_keys, doc.find("\n\n", signal_keys) - signal_keys);
  for (auto& word : quoted_words_in(signal_text)) {
    if (!enum_from_name<can::ByteOrder>(word)) keys.insert(std::move(word));  // not a value
  }
  const auto table = doc.find("## Controller keys");
  std::istringstream rows(doc.substr(table));
  for (std::string row; std::getline(rows, row);) {
    if (!row.starts_with("| `")) continue;
    const auto words = quoted_words_in(row.substr(0, row.find('|', 1)));
    keys.insert(words.begin(), words.end());
  }
  return keys;
}

// Every key of a YAML document, at any depth.
std::set<std::string> keys_of(const YAML::Node& node) {
  std::set<std::string> keys;
  if (node.IsMap()) {
    for (const auto& entry : node) {
      keys.insert(entry.first.Scalar());
      keys.merge(keys_of(entry.second));
    }
  } else if (node.IsSequence()) {
    for (const auto& element : node) keys.merge(keys_of(element));
  }
  return keys;
}

// A copy of `root` without `key` of the map at `path` (parts separated by '/', sequence
// elements by their index).
YAML::Node without_key(const YAML::Node& root, const std::string& path, const std::string& key) {
  YAML::Node copy = YAML::Clone(root);
  YAML::Node parent = copy;
  std::istringstream parts(path);
  for (std::string part; std::getline(parts, part, '/');) {
    parent.reset(parent.IsSequence() ? parent[std::stoul(part)] : parent[part]);
  }
  parent.remove(key);
  return copy;
}

std::string child_path(const std::string& path, const std::string& child) {
  return path.empty() ? child : path + "/" + child;
}

// Calls `visit` with a copy of `root` from which one key was removed, once for each key.
void for_each_key_removed(const YAML::Node& root,
                          const std::function<void(const std::string&, const YAML::Node&)>& visit) {
  std::function<void(const YAML::Node&, const std::string&)> walk;
  walk = [&](const YAML::Node& at, const std::string& path) {
    if (at.IsMap()) {
      for (const auto& entry : at) {
        const std::string key = entry.first.Scalar();
        visit(child_path(path, key), without_key(root, path, key));
        walk(entry.second, child_path(path, key));
      }
    } else if (at.IsSequence()) {
      for (std::size_t i = 0; i < at.size(); ++i) walk(at[i], child_path(path, std::to_string(i)));
    }
  };
  walk(root, "");
}

void expect_round_trip(const DaemonConfig& c) {
  const std::string yaml = to_yaml(c);
  EXPECT_EQ(parse_daemon_config(yaml, c.source), c) << yaml;
  EXPECT_EQ(to_yaml(parse_daemon_config(yaml, c.source)), yaml);
}

TEST(DaemonConfig, TheAllKeysExampleSetsEveryDocumentedKey) {
  const auto documented = documented_daemon_keys();
  ASSERT_GT(documented.size(), 50U);  // the doc's layout was understood
  const auto used = keys_of(YAML::Load(kEveryKey));
  for (const auto& key : documented) EXPECT_EQ(used.count(key), 1U) << key;
  for (const auto& key : used) EXPECT_EQ(documented.count(key), 1U) << key << " is not documented";
}

TEST(DaemonConfig, EveryKeyOfTheAllKeysExampleMatters) {
  const auto every = parse_daemon_config(kEveryKey, "abcd.yaml");
  // Without any one key the configuration is another (or none): each is away from its
  // default, so a key that to_yaml left out would show in the round trip.
  for_each_key_removed(YAML::Load(kEveryKey), [&](const std::string& path, const YAML::Node& n) {
    YAML::Emitter out;
    out << n;
    try {
      EXPECT_NE(parse_daemon_config(out.c_str(), "abcd.yaml"), every) << "without " << path;
    } catch (const config::ConfigError&) {
      // required, or only valid with it: it matters too
    }
  });
}

TEST(DaemonConfig, EffectiveConfigurationParsesToAnEqualOne) {
  expect_round_trip(parse_daemon_config(kEveryKey, "abcd.yaml"));
  expect_round_trip(load_daemon_config(ABCD_SOURCE_DIR "/config/abcd.yaml"));
  expect_round_trip(load_daemon_config(ABCD_SOURCE_DIR "/config/lift-station.yaml"));
  const auto station = load_daemon_config(ABCD_SOURCE_DIR "/config/pump-station.yaml");
  ASSERT_EQ(station.loops[0].pumps.size(), 2U);
  EXPECT_EQ(station.loops[0].pumps[1].module->node, 4U);
  expect_round_trip(station);
  expect_round_trip(parse_daemon_config("interface: can0\nloops:\n  - {node_id: 1}\n", "d.yaml"));
}

TEST(DaemonConfig, SafeOutputIsANumberInTheActuatorRangeOrLearned) {
  const auto learned = parse_daemon_config(
      "interface: can0\nloops:\n  - {node_id: 1, safe_output: learned}\n", "abcd.yaml");
  EXPECT_TRUE(learned.loops[0].params.safe_output_learned);
  EXPECT_EQ(learned.loops[0].params.safe_output, 0.0);  // until a constant phase held the level
  EXPECT_NE(to_yaml(learned).find("safe_output: learned\n"), std::string::npos);
  expect_round_trip(learned);
  EXPECT_FALSE(parse_daemon_config("interface: can0\nloops:\n  - {node_id: 1, safe_output: 3}\n",
                                   "abcd.yaml")
                   .loops[0]
                   .params.safe_output_learned);
  EXPECT_EQ(error_of("interface: can0\nloops:\n  - {node_id: 1, safe_output: learnt}\n"),
            "abcd.yaml:3: loops[0].safe_output: expected a number, got 'learnt'");
  EXPECT_EQ(error_of("interface: can0\nloops:\n  - {node_id: 1, safe_output: 11}\n"),
            "abcd.yaml:3: loops[0].safe_output: 11 is out of range [0, 10]");
}

TEST(DaemonConfig, ADriveOnANodeIsBitsOfItsInputByteAndOfItsDigitalOutputs) {
  const auto c = parse_daemon_config(
      "interface: can0\nloops:\n  - {node_id: 4, drive: {run_enable: {output: 1, bit: 0}, "
      "running: {bit: 6}, drive_fault: {bit: 7, invert: true}}}\n",
      "abcd.yaml");
  const LoopConfig& loop = c.loops[0];
  ASSERT_TRUE(loop.run_enable && loop.running && loop.drive_fault);
  EXPECT_EQ(loop.run_enable->id, 0x204U);  // the textbook module's RPDO1, one byte
  EXPECT_EQ(loop.run_enable->start_bit, 0U);
  EXPECT_EQ(loop.run_enable_frame_length, 1U);
  EXPECT_EQ(loop.running->signal.id, 0x184U);
  EXPECT_EQ(loop.running->signal.start_bit, 6U);
  EXPECT_FALSE(loop.running->invert);
  EXPECT_EQ(loop.drive_fault->signal.start_bit, 7U);
  EXPECT_TRUE(loop.drive_fault->invert);
  EXPECT_EQ(loop.params.drive, (DriveParams{true, true, true, 3.0}));
  expect_round_trip(c);
  // Without a drive, nothing of it.
  const auto plain = parse_daemon_config("interface: can0\nloops:\n  - {node_id: 4}\n", "a.yaml");
  EXPECT_FALSE(plain.loops[0].params.drive.any());
  EXPECT_EQ(to_yaml(plain).find("drive"), std::string::npos);
}

TEST(DaemonConfig, TheRunEnableFromTheEdsIsInTheRpdoThatMapsIt) {
  const auto c = parse_daemon_config(
      "interface: can0\nloops:\n  - {node_id: 4, canopen: {eds: eds/abcd-plant.eds}, drive: "
      "{run_enable: {output: 1, bit: 2}}}\n",
      ABCD_SOURCE_DIR "/tests/abcd.yaml");
  ASSERT_TRUE(c.loops[0].run_enable);
  EXPECT_EQ(c.loops[0].run_enable->id, 0x204U);
  EXPECT_EQ(c.loops[0].run_enable->start_bit, 2U);
  EXPECT_EQ(c.loops[0].run_enable_frame_length, 1U);
  // The two-output coupler's EDS has no digital outputs.
  const std::string error = [] {
    try {
      (void)parse_daemon_config(
          "interface: can0\nloops:\n  - {node_id: 4, canopen: {eds: eds/coupler-2ao.eds}, "
          "drive: {run_enable: {output: 1, bit: 0}}}\n",
          ABCD_SOURCE_DIR "/tests/abcd.yaml");
    } catch (const config::ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  }();
  EXPECT_NE(error.find("loops[0].drive.run_enable.output"), std::string::npos) << error;
  EXPECT_NE(error.find("0x6200 sub 1"), std::string::npos) << error;
}

TEST(DaemonConfig, BadDriveSettingsNameTheirKey) {
  const auto loop = [](const std::string& drive) {
    return error_of("interface: can0\nloops:\n  - {node_id: 1, drive: " + drive + "}\n");
  };
  EXPECT_EQ(loop("{running: {bit: 8}}"),
            "abcd.yaml:3: loops[0].drive.running.bit: 8 is out of range [0, 7]");
  EXPECT_EQ(loop("{running: {}}"),
            "abcd.yaml:3: loops[0].drive.running: missing required key 'bit' (0..7 of 0x6000 sub "
            "1)");
  EXPECT_EQ(loop("{run_enable: {output: 2, bit: 0}}"),
            "abcd.yaml:3: loops[0].drive.run_enable.output: the textbook module has one byte of "
            "digital outputs (0x6200 sub 1, RPDO1): give canopen.eds for a module with more");
  EXPECT_EQ(loop("{run_enable: {output: 1}}"),
            "abcd.yaml:3: loops[0].drive.run_enable: missing required key 'bit' (0..7)");
  EXPECT_EQ(loop("{run_feedback_timeout_s: 2}"),
            "abcd.yaml:3: loops[0].drive.run_feedback_timeout_s: needs the drive's run contact "
            "(running)");
  EXPECT_EQ(loop("{running: {bit: 6}, run_feedback_timeout_s: 0}"),
            "abcd.yaml:3: loops[0].drive.run_feedback_timeout_s: 0 is out of range (0, 3600]");
  EXPECT_EQ(loop("{running: {bit: 1}}"),
            "abcd.yaml:3: loops[0].drive: running shares bits with the upper switch");
  EXPECT_EQ(loop("{running: {bit: 6}, drive_fault: {bit: 6}}"),
            "abcd.yaml:3: loops[0].drive: drive_fault shares bits with running");
  EXPECT_EQ(loop("{runing: {bit: 6}}"), "abcd.yaml:3: loops[0].drive.runing: unknown key");
  EXPECT_EQ(error_of("interface: can0\nloops:\n  - {signals: {lower: {id: 0x181}, upper: {id: "
                     "0x181, start_bit: 1}, pump: {id: 0x301, length: 16}}, drive: {running: "
                     "{bit: 6}}}\n"),
            "abcd.yaml:3: loops[0].drive.running: with explicit signals, give signals.running");
  EXPECT_EQ(error_of("interface: can0\nloops:\n  - {signals: {lower: {id: 0x181}, upper: {id: "
                     "0x181, start_bit: 1}, pump: {id: 0x301, length: 16}, run_enable: {id: "
                     "0x301, start_bit: 3}}}\n"),
            "abcd.yaml:3: loops[0].drive: run_enable shares bits with the loop's pump signal");
}

TEST(DaemonConfig, AStationNamesWhatIsWrongWithAPump) {
  const auto station = [](const std::string& s) {
    return error_of("interface: can0\nloops:\n  - {node_id: 1, duty: empty, station: " + s + "}\n");
  };
  EXPECT_EQ(station("{pumps: [{name: P1}]}"),
            "abcd.yaml:3: loops[0].station.pumps: a station has 2 to 4 pumps (one pump is "
            "the loop's own)");
  EXPECT_EQ(station("{pumps: [{name: P1, signal: {id: 0x301}}, {name: P2}]}"),
            "abcd.yaml:3: loops[0].station.pumps[0].signal: a pump on the loop's node is named "
            "by its analog_output");
  EXPECT_EQ(station("{pumps: [{name: P1}, {name: P2, analog_output: 5}]}"),
            "abcd.yaml:3: loops[0].station.pumps[1].analog_output: 5 is out of range [1, 4]");
  EXPECT_EQ(station("{pumps: [{name: P1, fault: {bit: 0}}, {name: P2}]}"),
            "abcd.yaml:3: loops[0].station: pump P1's fault shares bits with the lower switch");
  EXPECT_EQ(station("{pumps: [{name: P1, analog_output: 4}, {name: P2}]}"),
            "abcd.yaml:3: loops[0].station.pumps[1].analog_output: is past the module's outputs "
            "by default (the first pump's plus 1): give one");
  EXPECT_EQ(station("{pumps: [{name: P1}, {name: P2, analog_output: 1}]}"),
            "abcd.yaml:3: loops[0].station: pump P2 writes the same signal as pump P1");
  EXPECT_EQ(error_of("interface: can0\nloops:\n  - {node_id: 1, station: {pumps: [{name: a}, "
                     "{name: b}]}}\n  - {node_id: 1, name: x, canopen: {analog_output: 2}}\n"),
            "abcd.yaml:4: loops[1]: writes the same pump signal as loop 'loop0'");
  EXPECT_EQ(error_of("interface: can0\nloops:\n  - {node_id: 1, drive: {drive_fault: {bit: 7}}, "
                     "station: {pumps: [{name: a}, {name: b}]}}\n"),
            "abcd.yaml:3: loops[0].drive.drive_fault: is for one pump: a station wires each "
            "pump's fault under its station.pumps entry");
  EXPECT_EQ(error_of("interface: can0\nloops:\n  - {signals: {lower: {id: 0x181}, upper: {id: "
                     "0x181, start_bit: 1}}, station: {pumps: [{name: a, signal: {id: 0x302, "
                     "length: 16}}, {name: b, analog_output: 2, signal: {id: 0x303, length: "
                     "16}}]}}\n"),
            "abcd.yaml:3: loops[0].station.pumps[1].analog_output: needs the loop's module "
            "(node_id or canopen)");
}

TEST(DaemonConfig, AStationsPumpsFollowTheFirstOnTheModulesOutputs) {
  const auto c = parse_daemon_config(
      "interface: can0\nloops:\n  - {node_id: 3, station: {pumps: [{name: a, analog_output: 2}, "
      "{name: b}, {name: c, analog_output: 1}]}}\n",
      "abcd.yaml");
  const LoopConfig& loop = c.loops[0];
  ASSERT_EQ(loop.pumps.size(), 3U);
  EXPECT_EQ(loop.canopen->analog_output, 2U);
  EXPECT_EQ(loop.pumps[1].analog_output, 3U);  // the first pump's plus its place
  EXPECT_EQ(loop.pumps[2].output.start_bit, 0U);
  EXPECT_EQ(loop.pumps[0].output, loop.pump);
  EXPECT_EQ(loop.pumps[1].output.id, 0x303U);
  EXPECT_EQ(loop.pumps[1].output.start_bit, 32U);
  ASSERT_TRUE(loop.params.station.has_value());
  EXPECT_EQ(loop.params.station->pumps[2].name, "c");
  expect_round_trip(c);
}

TEST(DaemonConfig, AStationPumpOnAModuleOfItsOwnGetsThatModulesOutputContactAndBoot) {
  const auto c = parse_daemon_config(
      "interface: can0\nloops:\n  - {name: pit, node_id: 3, safe_output: 4, station: {pumps: "
      "[{name: a, fault: {bit: 6}}, {name: b, node: 5, fault: {bit: 6}}, {name: c, node: 3}]}}\n",
      "abcd.yaml");
  const LoopConfig& loop = c.loops[0];
  ASSERT_TRUE(loop.pumps[1].module.has_value());
  EXPECT_EQ(loop.pumps[1].module->node, 5U);
  EXPECT_EQ(loop.pumps[1].analog_output, 1U);  // the first pump's, on a module of its own
  EXPECT_EQ(loop.pumps[1].output.id, 0x305U);
  EXPECT_EQ(loop.pumps[1].fault->signal.id, 0x185U) << "its contact is on its own module";
  EXPECT_FALSE(loop.pumps[2].module.has_value()) << "the loop's own node is no module of its own";
  EXPECT_EQ(loop.pumps[2].analog_output, 3U);
  const auto plans = node_plans(c);
  ASSERT_EQ(plans.size(), 2U);
  EXPECT_EQ(plans[1].manager.node, 5U);
  EXPECT_TRUE(plans[1].loops.empty());
  ASSERT_EQ(plans[1].pumps.size(), 1U);
  EXPECT_EQ(plans[1].pumps[0], (StationPump{0, 1}));
  // Its boot stands its pump still; the loop's module holds the first pump at the safe output.
  const std::string text = describe_node_plans(plans, c);
  const std::size_t own = text.find("node 5 (pumps b of pit)");
  ASSERT_NE(own, std::string::npos) << text;
  EXPECT_LT(text.find("writes 0x6444 sub 1 = 4000 (i32)"), own) << text;
  EXPECT_GT(text.find("writes 0x6444 sub 1 = 0 (i32)", own), own) << text;
  expect_round_trip(c);

  for (const char* wrong : {"[{name: a, node: 5}, {name: b}]",  // the first pump is the loop's
                            "[{name: a}, {name: b, node: 1}]",  // the other loop's node
                            "[{name: a}, {name: b, node: 0}]"}) {
    EXPECT_THROW((void)parse_daemon_config(
                     std::string("interface: can0\nloops:\n  - {name: other, node_id: 1}\n"
                                 "  - {name: pit, node_id: 3, station: {pumps: ") +
                         wrong + "}}\n",
                     "abcd.yaml"),
                 config::ConfigError)
        << wrong;
  }
  // A pump's module is its loop's alone: a later loop may not use it.
  try {
    (void)parse_daemon_config(
        "interface: can0\nloops:\n  - {name: pit, node_id: 3, station: {pumps: [{name: a}, "
        "{name: b, node: 5}]}}\n  - {name: tank, node_id: 5, canopen: {analog_output: 2}}\n",
        "abcd.yaml");
    ADD_FAILURE() << "node 5 taken twice";
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("node 5"), std::string::npos) << e.what();
  }
}

TEST(DaemonConfig, TheEmulatorsEdsGivesTheTextbookModulesSignalsAndPlanWithItsIdentity) {
  const auto textbook = parse_daemon_config(
      "interface: can0\nloops:\n  - {name: tank, node_id: 4, canopen: {analog_output: 2}}\n",
      "abcd.yaml");
  const auto from_eds = parse_daemon_config(
      "interface: can0\nloops:\n  - {name: tank, node_id: 4, canopen: {analog_output: 2, eds: "
      "eds/abcd-plant.eds}}\n",
      ABCD_SOURCE_DIR "/tests/abcd.yaml");  // the EDS is found beside the configuration
  const LoopConfig& a = textbook.loops[0];
  const LoopConfig& b = from_eds.loops[0];
  EXPECT_EQ(a.lower, b.lower);
  EXPECT_EQ(a.upper, b.upper);
  EXPECT_EQ(a.pump, b.pump);
  ASSERT_TRUE(b.canopen->module.has_value());
  EXPECT_EQ(b.canopen->vendor_id, 0U);
  EXPECT_EQ(b.canopen->product_code, 0x191U);
  const auto plan_a = node_plans(textbook);
  const auto plan_b = node_plans(from_eds);
  EXPECT_EQ(plan_a[0].manager.configuration, plan_b[0].manager.configuration);
  expect_round_trip(from_eds);
}

TEST(DaemonConfig, ACouplersEdsGivesItsPdosItsScalingAndOnlyTheObjectsItHas) {
  const auto c = parse_daemon_config(
      "interface: can0\nloops:\n  - {name: pit, node_id: 3, duty: empty, safe_output: 5,\n"
      "     canopen: {analog_output: 2, eds: " ABCD_SOURCE_DIR "/tests/eds/coupler-2ao.eds}}\n",
      "abcd.yaml");
  const LoopConfig& l = c.loops[0];
  EXPECT_EQ(l.lower.signal.id, 0x183U);
  EXPECT_EQ(l.pump.id, 0x203U);
  EXPECT_EQ(l.pump.start_bit, 16U);
  EXPECT_DOUBLE_EQ(l.pump.factor, 10.0 / 27648.0);  // the EDS's 0..27648 for 0..10
  EXPECT_EQ(l.canopen->output_counts, (std::pair{0.0, 27648.0}));
  std::vector<std::uint8_t> payload(8, 0);
  can::encode(l.pump, 10.0, payload);
  EXPECT_EQ(payload[2] | (payload[3] << 8U), 27648);
  const std::string plan = describe_node_plans(node_plans(c), c);
  EXPECT_NE(plan.find("0x6444 sub 2 = 13824 (i16)"), std::string::npos) << plan;
  EXPECT_EQ(plan.find("0x1017"), std::string::npos) << plan;        // no heartbeat producer
  EXPECT_EQ(plan.find("0x1400 sub 5"), std::string::npos) << plan;  // no RPDO deadline
  EXPECT_NE(plan.find("0x0000ABCD"), std::string::npos) << plan;    // its vendor-ID checked
  expect_round_trip(c);

  const std::string coupler = "eds: " ABCD_SOURCE_DIR "/tests/eds/coupler-2ao.eds";
  EXPECT_EQ(error_of("interface: can0\nloops:\n  - {node_id: 3, canopen: {" + coupler +
                     ", output_counts: {min: 0, max: 40000}}}\n"),
            "abcd.yaml:3: loops[0].canopen: the module's analog output holds -32768.000000 .. "
            "32767.000000 counts: the actuator's range must lie within -8.192000 .. 8.191750 "
            "(see output_counts)");
  EXPECT_EQ(error_of("interface: can0\nloops:\n  - {node_id: 3, canopen: {" + coupler +
                     ", analog_output: 3}}\n"),
            "abcd.yaml:3: loops[0].canopen.eds: " ABCD_SOURCE_DIR
            "/tests/eds/coupler-2ao.eds:1: [6411sub3]: the module has no analog output 3");
  EXPECT_EQ(error_of("interface: can0\nloops:\n  - {node_id: 3, canopen: {eds: none.eds}}\n"),
            "abcd.yaml:3: loops[0].canopen.eds: none.eds: cannot be read");
  // The configuration's own writes are checked against the EDS's objects.
  EXPECT_EQ(
      error_of("interface: can0\nloops:\n  - node_id: 3\n    canopen:\n      " + coupler +
               "\n      writes:\n        - {index: 0x1800, subindex: 5, type: u8, value: 3}\n"),
      "abcd.yaml:7: loops[0].canopen.writes[0].type: the EDS's 1800sub5 (Event timer) has "
      "16 bits; u8 writes 8");
  EXPECT_EQ(error_of("interface: can0\nloops:\n  - node_id: 3\n    canopen:\n      " + coupler +
                     "\n      writes:\n        - {index: 0x1000, type: u32, value: 3}\n"),
            "abcd.yaml:7: loops[0].canopen.writes[0].index: the EDS's 1000 (Device type) is ro: it "
            "cannot be written");
}

TEST(DaemonConfig, EffectiveConfigurationShowsTheControllersStart) {
  const auto c = parse_daemon_config(
      "interface: can0\nloops:\n  - {node_id: 1, controller: {mu0: 4, delta0: 6}}\n", "abcd.yaml");
  const std::string yaml = to_yaml(c);
  EXPECT_NE(yaml.find("mu0: 4\n"), std::string::npos) << yaml;
  EXPECT_NE(yaml.find("delta0: 6\n"), std::string::npos) << yaml;
  EXPECT_NE(yaml.find("kappa: 1.05\n"), std::string::npos) << yaml;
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

namespace abcd::daemon {
namespace {

TEST(DaemonConfig, CanopenMistakesNameTheKey) {
  const std::string head = "interface: can0\nloops:\n";
  EXPECT_NE(error_of(head + "  - {name: a, node_id: 1, canopen: {node: 2}}\n")
                .find("loops[0].canopen.node: differs from the loop's node_id"),
            std::string::npos);
  EXPECT_NE(error_of(head + "  - {name: a, node_id: 1, canopen: {analog_output: 5}}\n")
                .find("canopen.analog_output: 5 is out of range [1, 4]"),
            std::string::npos);
  EXPECT_NE(error_of(head + "  - {name: a, node_id: 1}\n  - {name: b, node_id: 1}\n")
                .find("writes the same pump signal as loop 'a'"),
            std::string::npos);
  EXPECT_NE(error_of(head + "  - {name: a, node_id: 1}\n"
                            "  - {name: b, node_id: 1, canopen: {analog_output: 2, "
                            "heartbeat_s: 1}}\n")
                .find("loops[1].canopen: uses node 1 like loop 'a' but with other settings"),
            std::string::npos);
  EXPECT_NE(error_of(head + "  - {name: a, node_id: 1, canopen: {writes: [{index: 0x2000, "
                            "value: 1}]}}\n")
                .find("canopen.writes[0]: missing required key 'type'"),
            std::string::npos);
  EXPECT_NE(error_of(head + "  - {name: a, node_id: 1, canopen: {writes: [{index: 0x2000, "
                            "type: u8, value: 256}]}}\n")
                .find("canopen.writes[0].value: 256 is out of range [0, 255]"),
            std::string::npos);
  EXPECT_NE(error_of(head + "  - {name: a, node_id: 1, actuator: {max: 50}}\n")
                .find("loops[0].actuator: the module's analog output holds -32768.000000 .. "
                      "32767.000000 counts"),
            std::string::npos);
  EXPECT_NE(error_of(head + "  - {name: a, node_id: 1, setpoint_period_s: 1}\n")
                .find("rpdo_deadline_s must be at least twice setpoint_period_s"),
            std::string::npos);
  EXPECT_NE(error_of(head + "  - name: a\n    signals:\n      lower: {id: 0x181}\n"
                            "      upper: {id: 0x181, start_bit: 1}\n"
                            "      pump: {id: 0x301, start_bit: 64, length: 16}\n"
                            "    canopen: {node: 1}\n")
                .find("loops[0].canopen: analog_output 1 is bits 0..15 of RPDO2"),
            std::string::npos);
  EXPECT_NE(error_of(head + "  - {name: a, node_id: 1, canopen: {communication_error: off}}\n")
                .find("is not one of: pre-operational, no-change, stopped, leave"),
            std::string::npos);
}

TEST(DaemonConfig, FlowsTakeAVolumeOrAnAreaAndAHeightAndSaneWarningShares) {
  const std::string head = "interface: can0\nloops:\n  - {name: a, node_id: 1, flows: ";
  const auto loop_of = [&](const std::string& flows) {
    return parse_daemon_config(head + flows + "}\n", "abcd.yaml").loops.at(0).params;
  };
  EXPECT_DOUBLE_EQ(loop_of("{area_m2: 2, band_height_m: 0.25}").band_volume, 0.5);
  EXPECT_DOUBLE_EQ(loop_of("{band_volume_m3: 1.5}").band_volume, 1.5);
  EXPECT_DOUBLE_EQ(loop_of("{}").band_volume, 0.0);
  EXPECT_NE(error_of(head + "{band_volume_m3: 1, area_m2: 2, band_height_m: 1}}\n")
                .find("loops[0].flows.band_volume_m3: give the band's volume or area_m2, not both"),
            std::string::npos);
  EXPECT_NE(error_of(head + "{area_m2: 2}}\n").find("loops[0].flows.area_m2: needs band_height_m"),
            std::string::npos);
  EXPECT_NE(error_of(head + "{band_volume_m3: 1, spill_above_upper_m: 0.4}}\n")
                .find("loops[0].flows.spill_above_upper_m: needs band_height_m"),
            std::string::npos);
  const LoopParams limits = loop_of(
      "{band_volume_m3: 1.2, band_height_m: 0.3, spill_above_upper_m: 0.6, dry_below_lower_m: "
      "0.15, high_alarm_above_upper_m: 0.3, low_alarm_below_lower_m: 0.1}");
  EXPECT_DOUBLE_EQ(limits.band_volume, 1.2);
  EXPECT_DOUBLE_EQ(limits.in_bands(limits.spill_above_upper), 2.0);
  EXPECT_DOUBLE_EQ(limits.in_bands(limits.dry_below_lower), 0.5);
  EXPECT_NE(error_of(head + "{band_volume_m3: -1}}\n").find("loops[0].flows.band_volume_m3"),
            std::string::npos);
  EXPECT_NE(error_of(head + "{capacity_warning: {low: 1}}}\n")
                .find("loops[0].flows.capacity_warning.low"),
            std::string::npos);
  EXPECT_NE(error_of(head + "{capacity_warning: {high: 0.9}}}\n")
                .find("loops[0].flows.capacity_warning.high"),
            std::string::npos);
  EXPECT_NE(error_of(head + "{pump_power: 3}}\n").find("loops[0].flows.pump_power"),
            std::string::npos);
}

TEST(DaemonConfig, NodePlansListEveryStepOfTheBootOnceForLoopsSharingANode) {
  const auto c = parse_daemon_config(
      "interface: can0\nloops:\n  - {name: a, node_id: 3, safe_output: 1.5}\n"
      "  - {name: b, node_id: 3, canopen: {analog_output: 2}}\n"
      "  - {name: c, node_id: 4, canopen: {nmt_master: false}}\n",
      "abcd.yaml");
  const auto plans = node_plans(c);
  ASSERT_EQ(plans.size(), 2U);
  EXPECT_EQ(plans[0].loops, (std::vector<std::size_t>{0, 1}));
  EXPECT_FALSE(plans[1].manager.nmt_commands);
  const std::string text = describe_node_plans(plans, c);
  EXPECT_NE(text.find("# node 3 (loops a b): abcd is its NMT master"), std::string::npos) << text;
  EXPECT_NE(text.find("writes 0x1800 sub 5 = 100 (u16): TPDO1 event timer, ms"), std::string::npos);
  EXPECT_NE(text.find("writes 0x6444 sub 1 = 1500 (i32)"), std::string::npos) << text;
  EXPECT_NE(text.find("writes 0x6444 sub 2 = 0 (i32)"), std::string::npos) << text;
  EXPECT_NE(text.find("# node 4 (loops c): watched only"), std::string::npos) << text;
  EXPECT_EQ(text.find("0x1010"), std::string::npos);  // nothing stored unless asked
}

}  // namespace
}  // namespace abcd::daemon

namespace abcd::daemon {
namespace {

TEST(DaemonConfig, AbcdsOwnHeartbeatIsOnByDefaultAndItsKeysAreChecked) {
  const DaemonConfig defaults =
      parse_daemon_config("interface: can0\nloops:\n  - {node_id: 1}\n", "abcd.yaml");
  EXPECT_EQ(defaults.canopen, CanopenMasterConfig{});
  EXPECT_EQ(defaults.canopen.node_id, 127U);
  EXPECT_EQ(defaults.canopen.heartbeat_ms, 100U);
  EXPECT_EQ(defaults.canopen.consumer_time_ms, 1000U);
  EXPECT_DOUBLE_EQ(defaults.loops[0].canopen->guard_time, 0.1);
  EXPECT_EQ(defaults.loops[0].canopen->life_time_factor, 3U);
  const DaemonConfig given = parse_daemon_config(
      "interface: can0\ncanopen: {master_node_id: 100, heartbeat_ms: 200, consumer_time_ms: "
      "1000}\nloops:\n  - {node_id: 1, canopen: {guard_time_s: 0.25, life_time_factor: 4}}\n",
      "abcd.yaml");
  EXPECT_EQ(given.canopen.node_id, 100U);
  EXPECT_EQ(given.canopen.heartbeat_ms, 200U);
  EXPECT_EQ(given.canopen.consumer_time_ms, 1000U);
  EXPECT_EQ(given.loops[0].canopen->life_time_factor, 4U);
  expect_round_trip(given);

  EXPECT_EQ(error_of("interface: can0\ncanopen:\n  master_node_id: 5\nloops:\n"
                     "  - {name: pit, node_id: 5}\n"),
            "abcd.yaml:3: canopen.master_node_id: 5 is the node-ID of a module of loop 'pit': "
            "abcd's heartbeat needs its own");
  EXPECT_EQ(error_of("interface: can0\ncanopen:\n  master_node_id: 6\nloops:\n"
                     "  - {name: pit, node_id: 5, station: {pumps: [{name: a}, {name: b, node: "
                     "6}]}}\n"),
            "abcd.yaml:3: canopen.master_node_id: 6 is the node-ID of a module of loop 'pit': "
            "abcd's heartbeat needs its own");
  EXPECT_EQ(error_of("interface: can0\ncanopen:\n  consumer_time_ms: 150\nloops:\n"
                     "  - {node_id: 1}\n"),
            "abcd.yaml:3: canopen.consumer_time_ms: must be at least twice heartbeat_ms (100), "
            "or one late heartbeat puts the modules' pumps at their fault values");
  EXPECT_EQ(error_of("interface: can0\ncanopen: {master_node_id: 0}\nloops:\n  - {node_id: 1}\n"),
            "abcd.yaml:2: canopen.master_node_id: 0 is out of range [1, 127]");
  EXPECT_EQ(error_of("interface: can0\ncanopen: {heartbeat: 1}\nloops:\n  - {node_id: 1}\n"),
            "abcd.yaml:2: canopen.heartbeat: unknown key");
  EXPECT_EQ(error_of("interface: can0\nloops:\n  - {node_id: 1, canopen: {life_time_factor: "
                     "0}}\n"),
            "abcd.yaml:3: loops[0].canopen.life_time_factor: 0 is out of range [1, 255]");
}

}  // namespace
}  // namespace abcd::daemon
