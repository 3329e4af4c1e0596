// The adaptive controller's parameters as YAML keys, shared by scenarios and the daemon.
#pragma once

#include <optional>

#include "abcd/config/yaml_reader.hpp"
#include "abcd/control/adaptive_controller.hpp"
#include "abcd/control/pump_station.hpp"

namespace abcd::config {

// The `actuator` map's min, max and min_effective, checked together; min and max are
// required unless `defaults` gives them. The map is not finished: its caller may still
// name it in an error.
[[nodiscard]] ActuatorRange read_actuator_range(YamlMap& map,
                                                const std::optional<ActuatorRange>& defaults);

// Reads the keys of docs/configuration.md's `controller` section over `defaults`, then
// checks the combination against the actuator range. Unknown keys are errors.
[[nodiscard]] control::AdaptiveParams read_adaptive_params(YamlMap& map, const ActuatorRange& range,
                                                           control::AdaptiveParams defaults = {});

// The `station` map's rules (alternation, alternate_every, assist_delay_s, exercise_after_h,
// exercise_s, max_starts_per_hour) over `defaults`, shared by scenarios and the daemon; the pumps
// are the caller's, whose entries say more (a scenario's the plant's truth, the daemon's the
// wiring). The map is not finished.
[[nodiscard]] control::StationParams read_station_rules(YamlMap& map,
                                                        control::StationParams defaults = {});
// A station pump entry's `name` and `min_effective`; the entry is not finished.
[[nodiscard]] control::StationPump read_station_pump(YamlMap& pump, const ActuatorRange& range);
// Checks the station as a whole, the error at `map` (a name given twice, too many pumps).
void validate_station(const control::StationParams& station, const YamlMap& map);

}  // namespace abcd::config
