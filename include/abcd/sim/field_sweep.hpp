// The field classes of plants that the controller is judged on against on-off control:
// water towers with a daily demand, lift-station pits with a dead pump band and an inflow
// pattern, first-order plants of hours, random dead bands, and demand that steps again and
// again. Each draw is feasible for on-off control, so on-off keeps the level in the band;
// the adaptive controller must do as well (docs/simulator.md, "Field classes"). Stations are
// pits with two or three pumps, a storm that one pump cannot hold, and in half of them a pump
// that trips for a while.
#pragma once

#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "abcd/core/enum_names.hpp"
#include "abcd/sim/flow_check.hpp"
#include "abcd/sim/scenario.hpp"

namespace abcd::sim {

enum class FieldClass : std::uint8_t { kTowers, kPits, kSlow, kDeadBands, kSteps, kStations };

inline constexpr std::array<EnumName<FieldClass>, 6> kFieldClassNames{{
    {FieldClass::kTowers, "towers"},
    {FieldClass::kPits, "pits"},
    {FieldClass::kSlow, "slow"},
    {FieldClass::kDeadBands, "dead-bands"},
    {FieldClass::kSteps, "steps"},
    {FieldClass::kStations, "stations"},
}};
constexpr const auto& enum_names(FieldClass /*tag*/) {
  return kFieldClassNames;
}

// Draw `index` of a class from `random`: the same seed and index give the same plant.
[[nodiscard]] Scenario field_scenario(FieldClass field_class, std::mt19937_64& random,
                                      std::size_t index);
// The draw with this index of `run_field_sweep(field_class, _, seed)`, to rerun it alone.
[[nodiscard]] Scenario field_scenario_of(FieldClass field_class, std::uint64_t seed,
                                         std::size_t index);

// What is asked of every draw (docs/simulator.md): out of the band no longer than on-off's
// plus max(60 s, 2 % of the run), never deeper than a quarter of the band past a switch,
// ending at constant output inside the band, no exit from a constant phase that nothing in
// the plant caused, and no more energy than on-off; a station's, no learning after a change of
// pump and no assist outside its storm.
struct FieldCase {
  std::size_t index = 0;
  Seconds duration = 0.0;
  Seconds out_of_band = 0.0;
  Seconds onoff_out_of_band = 0.0;
  double max_excursion_band = 0.0;
  double onoff_max_excursion_band = 0.0;
  double energy_ratio = 0.0;
  bool ended_constant_in_band = false;
  std::uint64_t spurious_exits = 0;
  std::uint64_t envelope_interventions = 0;
  Seconds time_to_constant = kNever;  // from the start, learning from nothing
  Seconds recovery = kNever;          // from the first change to constant output again
  // The same draw with the envelope off (the seed's timeouts alone), for comparison.
  std::vector<std::string> diagnoses;  // the float diagnosis's names: false reports here
  Seconds without_envelope_out_of_band = 0.0;
  double without_envelope_excursion_band = 0.0;
  std::optional<FlowAccuracy> flows;
  // Stations: learnings after a change to a pump that had run (none is the figure), assists
  // that started outside the storm (none is the figure), alternations and failovers.
  std::uint64_t relearns_after_pump_change = 0;
  std::uint64_t assists_outside_storm = 0;
  std::uint64_t alternations = 0;
  std::uint64_t failovers = 0;
  std::size_t pumps = 1;  // a station's, else 1

  [[nodiscard]] bool out_of_band_met() const;
  [[nodiscard]] bool excursion_met() const;
  [[nodiscard]] bool met() const;
  // The case judged on the figures the same draw had without the envelope.
  [[nodiscard]] FieldCase without_envelope() const;
};

struct FieldSummary {
  FieldClass field_class = FieldClass::kTowers;
  std::uint64_t seed = 0;
  std::vector<FieldCase> cases;
};

[[nodiscard]] FieldSummary run_field_sweep(FieldClass field_class, std::size_t count,
                                           std::uint64_t seed);
[[nodiscard]] nlohmann::json to_json(const FieldSummary& summary);
// sweep.hpp's diagnosis_summary over the class's draws.
[[nodiscard]] nlohmann::json diagnosis_summary(const FieldSummary& summary);

}  // namespace abcd::sim
