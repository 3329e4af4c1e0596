// docs/abcd.dbc against the protocol headers (include/abcd/protocol/): every message's
// identifier and length, every signal's place, scale and range, every value table; and every
// message, as abcd's own codec encodes it, decoded by canmatrix, a DBC decoder abcd did not
// write.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "../files.hpp"
#include "abcd/can/layout.hpp"
#include "abcd/can/signal.hpp"
#include "abcd/daemon/frames.hpp"
#include "abcd/protocol/frames.hpp"
#include "candump.hpp"
#include "run_command.hpp"

namespace abcd::protocol {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const fs::path kDbc = ABCD_SOURCE_DIR "/docs/abcd.dbc";

// ---- The DBC as written ------------------------------------------------------------------

struct DbcSignal {
  std::string name;
  std::string mux;  // "", "M" or "mN"
  unsigned start = 0;
  unsigned length = 0;
  bool intel = false;
  bool is_signed = false;
  double factor = 0;
  double offset = 0;
  double min = 0;
  double max = 0;
};

struct DbcMessage {
  std::uint32_t id = 0;  // without the extended flag
  bool extended = false;
  std::string name;
  unsigned length = 0;
  unsigned cycle_ms = 0;  // GenMsgCycleTime, whose default the DBC declares 0
  std::vector<DbcSignal> signals;
  std::map<std::string, std::map<long, std::string>> value_tables;
};

void parse_signal(const std::smatch& m, DbcMessage& message) {
  DbcSignal s;
  s.name = m[1];
  s.mux = m[2];
  s.start = static_cast<unsigned>(std::stoul(m[3]));
  s.length = static_cast<unsigned>(std::stoul(m[4]));
  s.intel = m[5] == "1";
  s.is_signed = m[6] == "-";
  s.factor = std::stod(m[7]);
  s.offset = std::stod(m[8]);
  s.min = std::stod(m[9]);
  s.max = std::stod(m[10]);
  message.signals.push_back(s);
}

std::map<long, std::string> parse_values(const std::string& text) {
  static const std::regex kPair(R"((\d+) \"([^\"]*)\")");
  std::map<long, std::string> table;
  for (auto it = std::sregex_iterator(text.begin(), text.end(), kPair);
       it != std::sregex_iterator(); ++it) {
    table[std::stol((*it)[1])] = (*it)[2];
  }
  return table;
}

// Keyed by the DBC's raw identifier (bit 31: extended).
std::map<std::uint32_t, DbcMessage> parse_dbc(const fs::path& path) {
  static const std::regex kMessage(R"(^BO_ (\d+) (\w+): (\d+) \w+\s*$)");
  static const std::regex kSignal(
      R"(^ SG_ (\w+) ?(M|m\d+)? : (\d+)\|(\d+)@([01])([+-]) \(([^,]+),([^)]+)\) \[([^|]+)\|([^\]]+)\] \"[^\"]*\" .*$)");
  static const std::regex kValues(R"(^VAL_ (\d+) (\w+) (.*);\s*$)");
  static const std::regex kCycle(R"(^BA_ "GenMsgCycleTime" BO_ (\d+) (\d+);\s*$)");
  std::map<std::uint32_t, DbcMessage> messages;
  std::ifstream in(path);
  DbcMessage* current = nullptr;
  for (std::string line; std::getline(in, line);) {
    std::smatch m;
    if (std::regex_match(line, m, kMessage)) {
      const auto raw = static_cast<std::uint32_t>(std::stoul(m[1]));
      DbcMessage& message = messages[raw];
      message.id = raw & 0x1FFFFFFFU;
      message.extended = (raw & 0x80000000U) != 0;
      message.name = m[2];
      message.length = static_cast<unsigned>(std::stoul(m[3]));
      current = &message;
    } else if (std::regex_match(line, m, kSignal)) {
      if (current == nullptr) throw std::runtime_error("SG_ before any BO_: " + line);
      parse_signal(m, *current);
    } else if (std::regex_match(line, m, kValues)) {
      const auto raw = static_cast<std::uint32_t>(std::stoul(m[1]));
      if (messages.count(raw) == 0) throw std::runtime_error("VAL_ of no message: " + line);
      messages[raw].value_tables[m[2]] = parse_values(m[3]);
    } else if (std::regex_match(line, m, kCycle)) {
      const auto raw = static_cast<std::uint32_t>(std::stoul(m[1]));
      if (messages.count(raw) == 0) throw std::runtime_error("BA_ of no message: " + line);
      messages[raw].cycle_ms = static_cast<unsigned>(std::stoul(m[2]));
    } else if (line.starts_with(" SG_") || line.starts_with("BO_ ") || line.starts_with("VAL_ ") ||
               line.starts_with("BA_ \"GenMsgCycleTime\" BO_")) {
      throw std::runtime_error("a DBC line this test cannot read: " + line);
    }
  }
  return messages;
}

// ---- The DBC as the protocol headers state it ----------------------------------------------

struct ExpectedSignal {
  std::string name;
  std::string mux;
  Field field;
};

struct ExpectedMessage {
  const Message* message;
  unsigned offset;  // the loop index or node-ID the DBC's example is for
  std::vector<ExpectedSignal> signals;
  std::map<std::string, std::map<long, std::string>> value_tables;

  [[nodiscard]] std::string dbc_name() const {
    // The loop's frames are named for loop 0, abcd-plant's for node 1; the I/O node's are
    // CiA 401's and carry no number.
    return std::string(message->name) + (message->base == kTpdo1Base || message->base == kRpdo2Base
                                             ? ""
                                             : std::to_string(offset));
  }
  [[nodiscard]] std::uint32_t dbc_id() const {
    return (message->base + offset) | (message->extended ? 0x80000000U : 0U);
  }
};

template <typename Table>
std::map<long, std::string> value_table(const Table& names) {
  std::map<long, std::string> table;
  for (const auto& entry : names) table[static_cast<long>(entry.value)] = entry.name;
  return table;
}

// "mean-iteration" -> "MeanIteration"
std::string camel_case(std::string_view name) {
  std::string out;
  bool upper = true;
  for (const char c : name) {
    if (c == '-') {
      upper = true;
      continue;
    }
    out += upper ? static_cast<char>(std::toupper(static_cast<unsigned char>(c))) : c;
    upper = false;
  }
  return out;
}

// AbcdCounters' signals page by page: kSeconds under each page's name, then bytes 5-7's.
std::vector<ExpectedSignal> counter_signals() {
  std::vector<ExpectedSignal> signals = {
      {"Page", "M", counters::kPage},
      {std::string(counters::kPumpRunTime), "m0", counters::kSeconds},
      {"Starts", "m0", counters::kStarts},
      {std::string(counters::kFullSpeedEquivalent), "m1", counters::kSeconds},
      {"TimeConstant", "m1", counters::kTimeConstant},
      {std::string(counters::kLearnedAgo), "m2", counters::kSeconds},
      {"StartsRefused", "m2", counters::kStartsRefused}};
  for (const auto& phase : kStatusPhaseNames) {
    signals.push_back({std::string(counters::kTimeInPrefix) + camel_case(phase.name),
                       "m" + std::to_string(page::kPhaseBase + static_cast<unsigned>(phase.value)),
                       counters::kSeconds});
  }
  for (unsigned p = 0; p < kStationPumpPages; ++p) {
    const std::string name = std::string(counters::kStationPumpPrefix) + std::to_string(p + 1);
    const std::string mux = "m" + std::to_string(page::kStationPumpBase + p);
    signals.push_back({name + std::string(counters::kStationPumpRunTime), mux, counters::kSeconds});
    for (const Field& field : {counters::kPumpStarts, counters::kPumpDuty, counters::kPumpAssist,
                               counters::kPumpFaulted}) {
      signals.push_back({name + std::string(field.name), mux, field});
    }
    signals.push_back({name + std::string(counters::kStationPumpFullSpeedEquivalent),
                       "m" + std::to_string(page::kStationPumpEnergyBase + p), counters::kSeconds});
  }
  return signals;
}

std::vector<ExpectedMessage> expected_messages() {
  const std::map<long, std::string> switch_states = {{0, std::string(kSwitchStateNames[0])},
                                                     {1, std::string(kSwitchStateNames[1])}};
  return {
      {&kLevelSwitches,
       1,
       {{"LowerSwitch", "", level_switches::kLowerSwitch},
        {"UpperSwitch", "", level_switches::kUpperSwitch},
        {"HighAlarm", "", level_switches::kHighAlarm},
        {"LowAlarm", "", level_switches::kLowAlarm}},
       {{"LowerSwitch", switch_states},
        {"UpperSwitch", switch_states},
        {"HighAlarm", switch_states},
        {"LowAlarm", switch_states}}},
      {&kPumpSetpoint, 1, {{"PumpSetpoint", "", pump_setpoint::kSetpoint}}, {}},
      {&kRunEnable, 1, {{"RunEnable", "", run_enable::kRunEnable}}, {}},
      {&kAbcdStatus,
       0,
       {{"Phase", "", status::kPhase},
        {"Cycle", "", status::kCycle},
        {"Faults", "", status::kFaults},
        {"Mu", "", status::kMu},
        {"Delta", "", status::kDelta},
        {"Output", "", status::kOutput}},
       {{"Phase", value_table(kStatusPhaseNames)}}},
      {&kAbcdCommand,
       0,
       {{"Command", "", command::kCommand}, {"ManualSpeed", "", command::kManualSpeed}},
       {{"Command", value_table(kCommandNames)}}},
      {&kAbcdAlarm,
       0,
       {{"Alarms", "", alarm_frame::kAlarms},
        {"Diagnosis", "", alarm_frame::kDiagnosis},
        {"Drive", "", alarm_frame::kDrive}},
       {}},
      {&kAbcdCounters, 0, counter_signals(), {}},
      {&kAbcdFlows,
       0,
       {{"Page", "M", flows::kPage},
        {"Flags", "", flows::kFlags},
        {"ExternalFlow", "m0", flows::kExternalFlow},
        {"PumpFlow", "m0", flows::kPumpFlow},
        {"PumpCapacity", "m1", flows::kPumpCapacity},
        {"CapacityShare", "m1", flows::kCapacityShare},
        {"PumpedVolume", "m2", flows::kPumpedVolume},
        {"SpecificEnergy", "m2", flows::kSpecificEnergy},
        {"TimeToLimit", "m3", flows::kTimeToLimit},
        {"BeyondSwitch", "m3", flows::kBeyondSwitch}},
       {}},
      {&kPlantLevel, 1, {{"Level", "", plant_level::kLevel}}, {}},
      {&kPlantCommand,
       1,
       {{"Fault", "", plant_command::kFault}, {"DurationS", "", plant_command::kDurationS}},
       {{"Fault", value_table(kPlantFaultNames)}}},
  };
}

void expect_signal(const ExpectedMessage& expected, const ExpectedSignal& e, const DbcSignal& s) {
  const std::string where = expected.dbc_name() + "." + e.name;
  EXPECT_EQ(s.mux, e.mux) << where;
  EXPECT_EQ(s.start, e.field.start_bit) << where;
  EXPECT_EQ(s.length, e.field.length) << where;
  EXPECT_TRUE(s.intel) << where << ": abcd's signals are Intel (@1)";
  EXPECT_FALSE(s.is_signed) << where << ": abcd's signals are unsigned";
  EXPECT_DOUBLE_EQ(s.factor, e.field.factor) << where;
  EXPECT_EQ(s.offset, 0.0) << where;
  EXPECT_EQ(s.min, 0.0) << where;
  // A signal with a value table may state its last named value as its maximum.
  const auto table = expected.value_tables.find(e.name);
  if (table != expected.value_tables.end() && s.max != e.field.max) {
    EXPECT_DOUBLE_EQ(s.max, static_cast<double>(table->second.rbegin()->first)) << where;
  } else {
    EXPECT_DOUBLE_EQ(s.max, e.field.max) << where;
  }
}

TEST(DbcProtocol, EveryMessageSignalAndValueTableIsAsTheProtocolHeadersStateIt) {
  const auto dbc = parse_dbc(kDbc);
  const auto expected = expected_messages();
  ASSERT_EQ(dbc.size(), expected.size()) << "a message in one and not the other";
  for (const ExpectedMessage& e : expected) {
    const auto found = dbc.find(e.dbc_id());
    ASSERT_NE(found, dbc.end()) << e.dbc_name() << " not in the DBC with its identifier";
    const DbcMessage& m = found->second;
    EXPECT_EQ(m.name, e.dbc_name());
    EXPECT_EQ(m.extended, e.message->extended) << m.name;
    EXPECT_EQ(m.length, e.message->length) << m.name;
    EXPECT_EQ(m.cycle_ms, e.message->cycle_ms) << m.name << ": GenMsgCycleTime";
    ASSERT_EQ(m.signals.size(), e.signals.size())
        << m.name << ": a signal in one and not the other";
    for (const ExpectedSignal& signal : e.signals) {
      const auto s = std::find_if(m.signals.begin(), m.signals.end(),
                                  [&](const DbcSignal& d) { return d.name == signal.name; });
      ASSERT_NE(s, m.signals.end()) << m.name << "." << signal.name << " not in the DBC";
      expect_signal(e, signal, *s);
    }
    EXPECT_EQ(m.value_tables, e.value_tables) << m.name << ": the value tables differ";
  }
}

// ---- Every message through abcd's codec and canmatrix ------------------------------------

struct Encoding {
  std::string dbc_name;                        // the signal's name in the DBC
  can::Signal signal;                          // as abcd encodes it
  std::optional<double> fixed = std::nullopt;  // the multiplexor's value for its page
};

// The signals of `message` as the daemon and abcd-plant encode them, for the DBC's example.
std::vector<std::vector<Encoding>> codec_of(const ExpectedMessage& e) {
  namespace layout = can::layout;
  namespace frames = daemon::frames;
  const unsigned n = e.offset;
  if (e.message == &kLevelSwitches) {
    return {{{"LowerSwitch", layout::lower_switch(n)},
             {"UpperSwitch", layout::upper_switch(n)},
             {"HighAlarm", layout::high_alarm(n)},
             {"LowAlarm", layout::low_alarm(n)}}};
  }
  if (e.message == &kPumpSetpoint) return {{{"PumpSetpoint", layout::pump_setpoint(n)}}};
  if (e.message == &kRunEnable) {
    return {{{"RunEnable", layout::signal(kRunEnable, run_enable::kRunEnable, n)}}};
  }
  if (e.message == &kAbcdStatus) {
    return {{{"Phase", frames::status_phase(n)},
             {"Cycle", frames::status_cycle(n)},
             {"Faults", frames::status_faults(n)},
             {"Mu", frames::status_mu(n)},
             {"Delta", frames::status_delta(n)},
             {"Output", frames::status_output(n)}}};
  }
  if (e.message == &kAbcdCommand) {
    return {{{"Command", frames::command(n)}, {"ManualSpeed", frames::manual_speed(n)}}};
  }
  if (e.message == &kAbcdAlarm) {
    return {{{"Alarms", frames::alarms(n)},
             {"Diagnosis", frames::diagnosis(n)},
             {"Drive", frames::drive(n)}}};
  }
  if (e.message == &kPlantLevel) return {{{"Level", layout::plant_level(n)}}};
  if (e.message == &kPlantCommand) {
    return {{{"Fault", layout::plant_fault(n)}, {"DurationS", layout::plant_fault_duration(n)}}};
  }
  if (e.message == &kAbcdFlows) {
    // One encoding per page, the flags on each.
    std::vector<std::vector<Encoding>> pages;
    for (std::uint8_t page = 0; page < kFlowPages; ++page) {
      const auto [first, second] = frames::flow_page_fields(page);
      pages.push_back({{"Page", frames::flows(n, flows::kPage), page},
                       {"Flags", frames::flows(n, flows::kFlags)},
                       {std::string(first.name), frames::flows(n, first)},
                       {std::string(second.name), frames::flows(n, second)}});
    }
    return pages;
  }
  // AbcdCounters: one encoding per page, each with the signals its multiplexor value selects.
  std::vector<std::vector<Encoding>> pages;
  for (std::size_t k = 0; k < kCounterPages + 2 * kStationPumpPages; ++k) {
    const std::uint8_t page = frames::counters_page_at(k, kStationPumpPages);
    std::vector<Encoding> signals = {{"Page", frames::counters_page(n), page}};
    const std::string mux = "m" + std::to_string(page);
    for (const ExpectedSignal& s : e.signals) {
      if (s.mux != mux) continue;
      const bool pump_bit = s.field.length == 1;
      signals.push_back({s.name, s.field.start_bit == counters::kSeconds.start_bit
                                     ? frames::counters_seconds(n)
                                 : pump_bit ? frames::counters_pump_bit(n, s.field)
                                            : frames::counters_value(n, page)});
    }
    pages.push_back(signals);
  }
  return pages;
}

// Three values a signal takes in turn: none, all ones, and one in between.
double nth_value(const can::Signal& s, std::size_t n) {
  switch (n % 3) {
    case 0:
      return 0.0;
    case 1:
      return s.max;
    default:
      return std::round(0.37 * s.max / s.factor) * s.factor;
  }
}

struct Sent {
  std::string message;
  std::map<std::string, double> values;  // as abcd's codec decodes the frame again
};

TEST(DbcProtocol, CanmatrixDecodesEveryMessageAsAbcdsCodecEncodesIt) {
  const fs::path dir = abcd::testing::fresh_test_directory("abcd-dbc-protocol-test");
  std::ofstream log(dir / "bus.log");
  std::vector<Sent> sent;
  for (const ExpectedMessage& e : expected_messages()) {
    for (const auto& encodings : codec_of(e)) {
      for (std::size_t turn = 0; turn < 3; ++turn) {
        can::Frame f;
        f.id = e.message->base + e.offset;
        f.extended = e.message->extended;
        f.length = e.message->length;
        Sent s{e.dbc_name(), {}};
        for (std::size_t i = 0; i < encodings.size(); ++i) {
          const Encoding& enc = encodings[i];
          ASSERT_EQ(enc.signal.id, f.id) << enc.dbc_name;
          can::encode(enc.signal, enc.fixed.value_or(nth_value(enc.signal, turn + i)), f.payload());
        }
        for (const Encoding& enc : encodings) {
          s.values[enc.dbc_name] = *can::decode(enc.signal, f.payload());
        }
        log << abcd::testing::candump_line(0.0, f) << '\n';
        sent.push_back(s);
      }
    }
  }
  log.close();
  const auto decoded = abcd::testing::run_command("/usr/bin/python3 " ABCD_SOURCE_DIR
                                                  "/tests/integration/decode_frames.py " +
                                                  (dir / "bus.log").string() + " " + kDbc.string());
  ASSERT_EQ(decoded.status, 0) << decoded.output;
  std::istringstream lines(decoded.output);
  std::size_t n = 0;
  std::set<std::string> messages;
  for (std::string line; std::getline(lines, line);) {
    if (line.empty() || line.front() != '{') continue;  // canmatrix's own notices
    ASSERT_LT(n, sent.size()) << line;
    const json frame = json::parse(line);
    const Sent& s = sent[n++];
    ASSERT_FALSE(frame["name"].is_null()) << s.message << " not found by its identifier";
    EXPECT_EQ(frame["name"].get<std::string>(), s.message);
    messages.insert(s.message);
    std::map<std::string, double> values;
    for (const auto& [name, value] : frame["signals"].items()) values[name] = value.get<double>();
    ASSERT_EQ(values.size(), s.values.size()) << line;
    for (const auto& [name, value] : s.values) {
      ASSERT_EQ(values.count(name), 1U) << s.message << "." << name << " not decoded: " << line;
      EXPECT_NEAR(values[name], value, 1e-9 * std::max(1.0, std::abs(value)))
          << s.message << "." << name << ": " << line;
    }
  }
  EXPECT_EQ(n, sent.size());
  const auto dbc = parse_dbc(kDbc);
  EXPECT_EQ(messages.size(), dbc.size()) << "every DBC message decoded";
  fs::remove_all(dir);
}

}  // namespace
}  // namespace abcd::protocol
