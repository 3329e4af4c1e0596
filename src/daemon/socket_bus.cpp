#include "abcd/daemon/socket_bus.hpp"

#include <algorithm>

#include "abcd/util/clock.hpp"

namespace abcd::daemon {

void SocketBus::open(const std::string& interface, const can::SocketOptions& options) {
  can::CanSocket fresh(interface, options);  // throws before anything is replaced
  socket_ = std::move(fresh);
  if (!control_ || control_->interface() != interface) control_.emplace(interface);
}

std::optional<std::string> SocketBus::control_notice() {
  if (!control_) return std::nullopt;
  (void)control_->state();  // a query that is not available leaves the notice
  return control_->notice();
}

SystemClock::SystemClock() : origin_(util::monotonic_now()) {}

Seconds SystemClock::now() const {
  return std::chrono::duration<double>(util::monotonic_now() - origin_).count();
}

Seconds SystemClock::at(std::chrono::nanoseconds realtime) const {
  return std::chrono::duration<double>(util::realtime_to_monotonic(realtime) - origin_).count();
}

std::int64_t SystemClock::unix_now() const {
  return std::chrono::duration_cast<std::chrono::seconds>(util::realtime_now()).count();
}

std::chrono::nanoseconds SystemClock::monotonic(Seconds t) const {
  if (t >= kNever) return std::chrono::nanoseconds::max();
  return origin_ + std::chrono::duration_cast<std::chrono::nanoseconds>(
                       std::chrono::duration<double>(std::max(t, 0.0)));
}

}  // namespace abcd::daemon
