// abcd's own heartbeat (CiA 301, 7.2.8.3.2.2): 0x700 + abcd's node-ID, one byte, the NMT state
// of a master that runs (operational), every period. The modules' heartbeat consumers
// (0x1016) watch it, so that a module without an RPDO deadline applies its error values
// when abcd is gone. Pure like the node manager: handed the time, it answers with the frame.
#pragma once

#include <optional>

#include "abcd/can/frame.hpp"
#include "abcd/canopen/protocol.hpp"
#include "abcd/core/types.hpp"

namespace abcd::canopen {

class HeartbeatProducer {
 public:
  // A period of 0 produces nothing. std::invalid_argument for a node-ID out of 1..127 or a
  // negative period.
  HeartbeatProducer(NodeId node, Seconds period);

  // The first heartbeat is due at once.
  void start(Seconds t);
  // Continues the beat of `previous` (a reload), so that no beat comes twice or late.
  void continue_from(const HeartbeatProducer& previous);
  [[nodiscard]] Seconds next_wakeup() const { return next_; }
  // The heartbeat when one is due at `t`; the next one on the period's grid, unless a
  // long gap (a stalled process) lost it.
  [[nodiscard]] std::optional<can::Frame> on_tick(Seconds t);
  [[nodiscard]] NodeId node() const { return node_; }
  [[nodiscard]] Seconds period() const { return period_; }

 private:
  NodeId node_;
  Seconds period_;
  Seconds next_ = kNever;
};

}  // namespace abcd::canopen
