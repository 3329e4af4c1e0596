// Random first-order plants and disturbances for which on-off control works, and how the
// adaptive controller fares on them.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "abcd/sim/flow_check.hpp"
#include "abcd/sim/scenario.hpp"

namespace abcd::sim {

// A draw from [lo, hi), uniform in the value or in its logarithm.
[[nodiscard]] double uniform(std::mt19937_64& random, double lo, double hi);
[[nodiscard]] double log_uniform(std::mt19937_64& random, double lo, double hi);

// On-off controllable with a margin: μ* ± δ*/0.8 inside the actuator range, and above the
// pump's dead input.
[[nodiscard]] bool controllable(double mu_star, double delta_star, const ActuatorRange& range,
                                double dead_input);

// A random plant that an on-off controller keeps between its switches before and after a
// random disturbance of k, z or both; the run is long enough for a relearn. An emptying one
// is the filling plant the same draw gives, mirrored about the band centre.
[[nodiscard]] Scenario random_scenario(std::mt19937_64& random, std::size_t index,
                                       Duty duty = Duty::kFill);

struct SweepCase {
  std::size_t index = 0;
  bool reached_constant = false;  // within 10 cycles of power-up, before the disturbance
  std::uint64_t cycles_to_constant = 0;
  Seconds time_to_constant = 0.0;
  Seconds longest_out_of_band = 0.0;
  Seconds onoff_longest_half_cycle = 0.0;
  bool lost_control = false;  // out of band longer than twice the on-off's longest half-cycle
  bool livelock = false;      // did not end in the constant phase
  Seconds blind = 0.0;        // constant output while a switch said "out of band"
  double energy_ratio = 0.0;
  std::optional<FlowAccuracy> flows;
  std::vector<std::string> diagnoses;  // the float diagnosis's names: false reports here
};

struct SweepSummary {
  Duty duty = Duty::kFill;
  std::size_t runs = 0;
  std::size_t reached_constant = 0;
  std::size_t lost_control = 0;
  std::size_t livelocks = 0;
  std::size_t blind_runs = 0;  // runs with any blind time
  std::vector<SweepCase> cases;
};

[[nodiscard]] SweepSummary run_sweep(std::size_t count, std::uint64_t seed,
                                     Duty duty = Duty::kFill);
[[nodiscard]] nlohmann::json to_json(const SweepSummary& summary);
// Over runs of plants without a fault: how many named a float or valve condition, and how often
// each was named ({"runs", "runs_named", "named": {condition: runs}}).
[[nodiscard]] nlohmann::json diagnosis_summary(
    const std::vector<std::vector<std::string>>& per_run);
[[nodiscard]] nlohmann::json diagnosis_summary(const SweepSummary& summary);

// `count` plants of each duty, from the same seed.
[[nodiscard]] std::vector<SweepSummary> run_sweeps(std::size_t count, std::uint64_t seed);
// The totals over every duty, and each duty's summary under "duties".
[[nodiscard]] nlohmann::json to_json(const std::vector<SweepSummary>& summaries);

}  // namespace abcd::sim
