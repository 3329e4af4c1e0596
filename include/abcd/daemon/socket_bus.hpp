// The runner's seams on the real system: SocketCAN with libsocketcan's interface control,
// and CLOCK_MONOTONIC with the wall clock.
#pragma once

#include <optional>

#include "abcd/can/interface_control.hpp"
#include "abcd/can/socket.hpp"
#include "abcd/daemon/runner.hpp"

namespace abcd::daemon {

class SocketBus final : public Bus {
 public:
  void open(const std::string& interface, const can::SocketOptions& options) override;
  [[nodiscard]] can::ReceiveResult receive() override { return socket_->receive(); }
  [[nodiscard]] can::SendStatus send(const can::Frame& frame) override {
    return socket_->send(frame);
  }
  [[nodiscard]] bool reopen() override { return socket_->reopen(); }
  [[nodiscard]] int descriptor() const override { return socket_ ? socket_->fd() : -1; }
  [[nodiscard]] bool restart_controller() override { return control_ && control_->restart(); }
  [[nodiscard]] std::optional<std::string> control_notice() override;

 private:
  std::optional<can::CanSocket> socket_;
  std::optional<can::InterfaceControl> control_;
};

// The daemon's time counts from the clock's construction.
class SystemClock final : public Clock {
 public:
  SystemClock();
  [[nodiscard]] Seconds now() const override;
  [[nodiscard]] Seconds at(std::chrono::nanoseconds realtime) const override;
  [[nodiscard]] std::int64_t unix_now() const override;
  // The instant `t` of the daemon's time on CLOCK_MONOTONIC (what a timer is armed with).
  [[nodiscard]] std::chrono::nanoseconds monotonic(Seconds t) const;

 private:
  std::chrono::nanoseconds origin_;
};

}  // namespace abcd::daemon
