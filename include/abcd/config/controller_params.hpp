// The adaptive controller's parameters as YAML keys, shared by scenarios and the daemon.
#pragma once

#include <optional>

#include "abcd/config/yaml_reader.hpp"
#include "abcd/control/adaptive_controller.hpp"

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

}  // namespace abcd::config
