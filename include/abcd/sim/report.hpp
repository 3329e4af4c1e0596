// What abcd-sim prints: the comparison of controllers on one scenario, as JSON, as a table
// and as a CSV trace.
#pragma once

#include <nlohmann/json.hpp>
#include <ostream>
#include <vector>

#include "abcd/sim/simulator.hpp"

namespace abcd::sim {

struct Comparison {
  const Scenario* scenario = nullptr;
  std::vector<RunResult> runs;  // the on-off run is always among them, for the ratios
  [[nodiscard]] const RunResult* find(const std::string& controller) const;
};

[[nodiscard]] nlohmann::json to_json(const Comparison& comparison);
[[nodiscard]] nlohmann::json to_json(const FlowAccuracy& flows);
[[nodiscard]] nlohmann::json to_json(const StationResult& station);
void print_table(std::ostream& out, const Comparison& comparison);
void write_trace_csv(std::ostream& out, const Comparison& comparison);

}  // namespace abcd::sim
