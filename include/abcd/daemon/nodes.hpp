// The CANopen nodes a daemon configuration uses, each with what its NMT master and
// configuration manager needs: the loops on it, and the SDO writes of its every boot.
#pragma once

#include <cstddef>
#include <vector>

#include "abcd/canopen/node_manager.hpp"
#include "abcd/daemon/config.hpp"

namespace abcd::daemon {

// CiA 401's default RPDO2 mapping: four 16-bit analog outputs, so a pump frame for a
// CANopen node is always this long, whatever channels abcd drives.
inline constexpr std::uint8_t kCia401OutputFrameLength = 8;

struct NodePlan {
  canopen::NodeManagerConfig manager;
  std::vector<std::size_t> loops;  // indices into DaemonConfig::loops, in order
};

// `value` in `pump`'s raw units, as the node's 0x6444 error value holds it.
[[nodiscard]] std::int32_t raw_output(const can::Signal& pump, double value);

// One plan per node that a loop's `canopen` names, in the order of the loops. The analog
// outputs' error values are the loops' safe outputs.
[[nodiscard]] std::vector<NodePlan> node_plans(const DaemonConfig& config);

// What --check-config prints: each node's boot, one comment line per step.
[[nodiscard]] std::string describe_node_plans(const std::vector<NodePlan>& plans,
                                              const DaemonConfig& config);

}  // namespace abcd::daemon
