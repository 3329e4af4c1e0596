#include "abcd/config/controller_params.hpp"

#include <utility>

namespace abcd::config {

control::AdaptiveParams read_adaptive_params(YamlMap& map, const ActuatorRange& range,
                                             control::AdaptiveParams defaults) {
  control::AdaptiveParams p = defaults;
  p.kappa = map.number_or("kappa", p.kappa, {1.0, 10.0, true});
  p.rho = map.number_or("rho", p.rho, {0.0, 0.999, true});
  p.symmetry_tolerance =
      map.number_or("symmetry_tolerance", p.symmetry_tolerance, {0.0, 0.999, true});
  p.max_mean_iterations =
      static_cast<int>(map.integer_or("max_mean_iterations", p.max_mean_iterations, 1, 100));
  p.reuse_mean_cycle = map.boolean_or("reuse_mean_cycle", p.reuse_mean_cycle);
  p.reset_factor = map.number_or("reset_factor", p.reset_factor, {1.0, 100.0, true});
  p.max_extra_identification_cycles = static_cast<int>(
      map.integer_or("max_extra_identification_cycles", p.max_extra_identification_cycles, 0, 10));
  p.settling = map.enum_or("settling", p.settling);
  p.rejection = map.enum_or("rejection", p.rejection);
  p.one_cycle_reidentification =
      map.boolean_or("one_cycle_reidentification", p.one_cycle_reidentification);
  p.envelope = map.boolean_or("envelope", p.envelope);
  p.correction_timeout_factor =
      map.number_or("correction_timeout_factor", p.correction_timeout_factor, {0.0, 100.0, true});
  p.reidentification_trust_factor = map.number_or("reidentification_trust_factor",
                                                  p.reidentification_trust_factor, {0.0, 1000.0});
  p.debounce_s = map.number_or("debounce_s", p.debounce_s, {0.0, 60.0});
  if (auto mu0 = map.optional_number("mu0", {range.min, range.max})) p.mu0 = mu0;
  if (auto delta0 = map.optional_number("delta0", Range::positive())) p.delta0 = delta0;
  map.finish();
  try {
    p.validate(range);
  } catch (const std::invalid_argument& e) {
    throw map.error_here(e.what());
  }
  return p;
}

ActuatorRange read_actuator_range(YamlMap& map, const std::optional<ActuatorRange>& defaults) {
  ActuatorRange range;
  range.min = defaults ? map.number_or("min", defaults->min, Range::non_negative())
                       : map.number("min", Range::non_negative());
  range.max = defaults ? map.number_or("max", defaults->max, Range::positive())
                       : map.number("max", Range::positive());
  if (!(range.max > range.min)) throw map.error("max", "must be above min");
  range.min_effective = map.number_or("min_effective", 0.0, {0.0, range.max, false});
  if (!(range.min_effective < range.max)) throw map.error("min_effective", "must be below max");
  return range;
}

control::StationParams read_station_rules(YamlMap& map, control::StationParams defaults) {
  control::StationParams p = std::move(defaults);
  p.alternation = map.enum_or("alternation", p.alternation);
  p.alternate_every = map.number_or("alternate_every", p.alternate_every, Range::positive());
  p.assist_delay = map.number_or("assist_delay_s", p.assist_delay, Range::non_negative());
  p.exercise_after = map.number_or("exercise_after_h", p.exercise_after, Range::non_negative());
  p.exercise_for = map.number_or("exercise_s", p.exercise_for, Range::positive());
  p.max_starts_per_hour =
      static_cast<int>(map.integer_or("max_starts_per_hour", p.max_starts_per_hour, 0, 3600));
  return p;
}

control::StationPump read_station_pump(YamlMap& pump, const ActuatorRange& range) {
  control::StationPump p;
  p.name = pump.string("name");
  p.min_effective = pump.number_or("min_effective", 0.0, {0.0, range.max, false});
  if (!(p.min_effective < range.max)) {
    throw pump.error("min_effective", "must be below actuator.max");
  }
  return p;
}

void validate_station(const control::StationParams& station, const YamlMap& map) {
  try {
    station.validate();
  } catch (const std::invalid_argument& e) {
    throw map.error_here(e.what());
  }
}

}  // namespace abcd::config
