// The adaptive controller's parameters as YAML keys, shared by scenarios and the daemon.
#pragma once

#include "abcd/config/yaml_reader.hpp"
#include "abcd/control/adaptive_controller.hpp"

namespace abcd::config {

// Reads the keys of docs/configuration.md's `controller` section over `defaults`, then
// checks the combination against the actuator range. Unknown keys are errors.
[[nodiscard]] control::AdaptiveParams read_adaptive_params(YamlMap& map, const ActuatorRange& range,
                                                           control::AdaptiveParams defaults = {});

}  // namespace abcd::config
