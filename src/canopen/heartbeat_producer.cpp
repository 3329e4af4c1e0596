#include "abcd/canopen/heartbeat_producer.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace abcd::canopen {

HeartbeatProducer::HeartbeatProducer(NodeId node, Seconds period) : node_(node), period_(period) {
  if (node < protocol::kFirstNodeId || node > protocol::kLastNodeId) {
    throw std::invalid_argument("heartbeat producer node-ID " + std::to_string(node) +
                                " not in 1..127");
  }
  if (!(period >= 0.0)) throw std::invalid_argument("heartbeat producer period must be >= 0");
}

void HeartbeatProducer::start(Seconds t) {
  next_ = period_ > 0.0 ? t : kNever;
}

void HeartbeatProducer::continue_from(const HeartbeatProducer& previous) {
  if (period_ > 0.0 && previous.node_ == node_ && previous.next_ != kNever) {
    next_ = std::min(previous.next_, previous.next_ - previous.period_ + period_);
  }
}

std::optional<can::Frame> HeartbeatProducer::on_tick(Seconds t) {
  if (t < next_) return std::nullopt;
  next_ += period_;
  if (next_ <= t) next_ = t + period_;
  can::Frame frame;
  frame.id = heartbeat_id(node_);
  frame.length = 1;
  frame.data[0] = static_cast<std::uint8_t>(NmtState::kOperational);
  return frame;
}

}  // namespace abcd::canopen
