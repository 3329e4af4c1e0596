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

// A station's pump on a CiA 401 module of its own (PumpWiring::module).
struct StationPump {
  std::size_t loop = 0;  // into DaemonConfig::loops
  std::size_t pump = 0;  // into its LoopConfig::pumps
  friend bool operator==(const StationPump&, const StationPump&) = default;
};

struct NodePlan {
  canopen::NodeManagerConfig manager;
  CanopenConfig settings;          // the module's, as its first loop or pump gives them
  std::vector<std::size_t> loops;  // indices into DaemonConfig::loops, in order
  // The station pumps it drives on a module of their own (a module with pumps has no loops).
  std::vector<StationPump> pumps;
};

// `value` in `pump`'s raw units, as the node's 0x6444 error value holds it.
[[nodiscard]] std::int32_t raw_output(const can::Signal& pump, double value);

// One plan per node that a loop's `canopen` names, in the order of the loops, then one per
// module of a station's pump. The analog outputs' error values are the loops' safe outputs
// (a station's first pump's; the others' stand still).
[[nodiscard]] std::vector<NodePlan> node_plans(const DaemonConfig& config);

// What --check-config prints: each node's boot, one comment line per step.
[[nodiscard]] std::string describe_node_plans(const std::vector<NodePlan>& plans,
                                              const DaemonConfig& config);

}  // namespace abcd::daemon
