// Random first-order plants and disturbances for which on-off control works, and how the
// adaptive controller fares on them.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <random>
#include <vector>

#include "abcd/sim/scenario.hpp"

namespace abcd::sim {

// A random plant that an on-off controller keeps between its switches before and after a
// random disturbance of k, z or both; the run is long enough for a relearn.
[[nodiscard]] Scenario random_scenario(std::mt19937_64& random, std::size_t index);

struct SweepCase {
  std::size_t index = 0;
  bool reached_constant = false;  // within 10 cycles of power-up, before the disturbance
  std::uint64_t cycles_to_constant = 0;
  Seconds time_to_constant = 0.0;
  Seconds longest_out_of_band = 0.0;
  Seconds onoff_longest_half_cycle = 0.0;
  bool lost_control = false;  // out of band longer than twice the on-off's longest half-cycle
  bool livelock = false;      // did not end in the constant phase
  double energy_ratio = 0.0;
};

struct SweepSummary {
  std::size_t runs = 0;
  std::size_t reached_constant = 0;
  std::size_t lost_control = 0;
  std::size_t livelocks = 0;
  std::vector<SweepCase> cases;
};

[[nodiscard]] SweepSummary run_sweep(std::size_t count, std::uint64_t seed);
[[nodiscard]] nlohmann::json to_json(const SweepSummary& summary);

}  // namespace abcd::sim
