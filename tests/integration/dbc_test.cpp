// docs/abcd.dbc against the frames abcd sends, decoded by canmatrix, a DBC decoder abcd did
// not write: an integrator's candump log must read as abcd meant it.
#include <gtest/gtest.h>

#include <array>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "../files.hpp"
#include "abcd/can/signal.hpp"
#include "abcd/daemon/loop_set.hpp"
#include "candump.hpp"
#include "run_command.hpp"

namespace abcd::daemon {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

using abcd::testing::candump_line;

using SentFlows = std::pair<std::uint8_t, std::array<double, 3>>;  // page; flags, figures

// A counters frame's page and its two values, as the daemon's own signals decode them.
std::pair<std::uint8_t, std::pair<double, double>> counters_of(const can::Frame& f) {
  const auto page = static_cast<std::uint8_t>(*can::decode(frames::counters_page(0), f.payload()));
  return {page,
          {*can::decode(frames::counters_seconds(0), f.payload()),
           *can::decode(frames::counters_value(0, page), f.payload())}};
}

SentFlows flows_of(const can::Frame& f) {
  const auto page = static_cast<std::uint8_t>(
      *can::decode(frames::flows(0, protocol::flows::kPage), f.payload()));
  const auto [first, second] = frames::flow_page_fields(page);
  return {page,
          {*can::decode(frames::flows(0, protocol::flows::kFlags), f.payload()),
           *can::decode(frames::flows(0, first), f.payload()),
           *can::decode(frames::flows(0, second), f.payload())}};
}

// Every AbcdFlows frame, one with every AbcdStatus, as canmatrix decoded it and as sent.
void expect_flows_as_sent(const std::vector<json>& decoded, const std::vector<SentFlows>& sent,
                          std::size_t statuses) {
  ASSERT_EQ(decoded.size(), sent.size());
  EXPECT_EQ(decoded.size(), statuses);
  for (std::size_t n = 0; n < sent.size(); ++n) {
    const json& signals = decoded[n];
    const auto& [page, values] = sent[n];
    EXPECT_EQ(signals["Page"].get<double>(), page) << signals;
    EXPECT_EQ(signals["Flags"].get<double>(), values[0]) << signals;
    const auto [first, second] = frames::flow_page_fields(page);
    EXPECT_NEAR(signals[std::string(first.name)].get<double>(), values[1], 1e-9) << signals;
    EXPECT_NEAR(signals[std::string(second.name)].get<double>(), values[2], 1e-9) << signals;
  }
  ASSERT_FALSE(sent.empty());
  // Manual at 7.5 V before any model: no flows yet, band volumes, no pump power.
  namespace flag = protocol::flow_flag;
  EXPECT_EQ(sent.back().second[0], flag::kBandVolumes | flag::kNoEnergy);
}

TEST(Dbc, AbcdCountersFlowsAndStatusAsTheDaemonSendsThemDecodeThroughTheDbc) {
  const fs::path dir = abcd::testing::fresh_test_directory("abcd-dbc-test");
  LoopSet service(
      parse_daemon_config("interface: can0\nloops:\n  - {name: tank, node_id: 1}\n", "abcd.yaml"));
  service.start(0.0);
  can::Frame manual;
  manual.id = frames::command(0).id;
  manual.extended = true;
  manual.length = 3;
  can::encode(frames::command(0), static_cast<double>(Command::kManual), manual.data);
  can::encode(frames::manual_speed(0), 7.5, manual.data);
  std::ofstream log(dir / "bus.log");
  // What each frame said, as the daemon's own signals decode it.
  std::vector<std::pair<std::uint8_t, std::pair<double, double>>> sent;
  // And each AbcdFlows frame's page, flags and two figures.
  std::vector<SentFlows> flows_sent;
  for (int step = 0; step <= 400; ++step) {
    const Seconds t = 0.1 * step;
    if (step == 5) service.on_frame(t, manual);
    service.on_tick(t);
    for (const can::Frame& f : service.outgoing()) {
      log << candump_line(t, f) << '\n';
      if (frames::flows(0, protocol::flows::kPage).matches(f)) flows_sent.push_back(flows_of(f));
      if (frames::counters_page(0).matches(f)) sent.push_back(counters_of(f));
    }
    service.clear_outgoing();
  }
  log.close();
  const auto decoded = abcd::testing::run_command(
      "/usr/bin/python3 " ABCD_SOURCE_DIR "/tests/integration/decode_frames.py " +
      (dir / "bus.log").string() + " " ABCD_SOURCE_DIR "/docs/abcd.dbc");
  ASSERT_EQ(decoded.status, 0) << decoded.output;
  std::istringstream lines(decoded.output);
  std::size_t counters = 0;
  std::map<std::string, std::size_t> frames_named;
  std::vector<json> flows_decoded;  // AbcdFlows' signals as canmatrix decoded them
  const std::map<int, std::pair<std::string, std::string>> page_signals = {
      {0, {"PumpRunTime", "Starts"}},
      {1, {"FullSpeedEquivalent", "TimeConstant"}},
      {2, {"LearnedAgo", "StartsRefused"}},
      {16 + static_cast<int>(StatusPhase::kManual), {"TimeInManual", ""}},
      {16 + static_cast<int>(StatusPhase::kFailSafe), {"TimeInFailSafe", ""}},
      {16 + static_cast<int>(StatusPhase::kAlarm), {"TimeInAlarm", ""}}};
  for (std::string line; std::getline(lines, line);) {
    if (line.empty() || line.front() != '{') continue;  // canmatrix's own notices
    const json frame = json::parse(line);
    // The CANopen master's SDO and NMT frames are CiA 301's, for tshark's dissector; every
    // frame of abcd's own (29-bit) is in the DBC.
    if (frame["name"].is_null()) {
      EXPECT_EQ(frame["id"].get<std::string>().size(), 3U) << "not in the DBC: " << line;
      continue;
    }
    const std::string name = frame["name"];
    ++frames_named[name];
    if (name == "AbcdFlows0") flows_decoded.push_back(frame["signals"]);
    if (name != "AbcdCounters0") continue;
    ASSERT_LT(counters, sent.size());
    const auto& [page, values] = sent[counters++];
    const json& signals = frame["signals"];
    EXPECT_EQ(signals["Page"].get<double>(), page);
    const auto named = page_signals.find(page);
    if (named == page_signals.end()) continue;
    EXPECT_EQ(signals[named->second.first].get<double>(), values.first) << line;
    if (!named->second.second.empty()) {
      EXPECT_NEAR(signals[named->second.second].get<double>(), values.second, 1e-9) << line;
    }
  }
  EXPECT_EQ(counters, sent.size());
  EXPECT_GE(counters, 40U);  // every page more than twice
  EXPECT_EQ(frames_named["AbcdStatus0"], counters);
  expect_flows_as_sent(flows_decoded, flows_sent, counters);
  // And the values are the loop's: 7.5 of 10 from 0.5 s on, for the rotation's pages.
  const RunCounters& c = service.loop(0).counters();
  EXPECT_EQ(c.pump_starts, 1U);
  EXPECT_NEAR(c.pump_run, 39.5, 1e-6);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace abcd::daemon
