// The CAN controller's state and restarts, through libsocketcan (netlink).
//
// A vcan interface has no controller, no bit timing and no state: every query then answers
// "not available", and notice() hands out the explanation exactly once, so that a caller
// logs it once and carries on.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <utility>

namespace abcd::can {

enum class ControllerState : std::uint8_t {
  kErrorActive,
  kErrorWarning,
  kErrorPassive,
  kBusOff,
  kStopped,
  kSleeping,
};

[[nodiscard]] const char* to_string(ControllerState state);

struct ErrorCounters {
  std::uint16_t transmit = 0;
  std::uint16_t receive = 0;
};

class InterfaceControl {
 public:
  explicit InterfaceControl(std::string interface) : interface_(std::move(interface)) {}

  [[nodiscard]] std::optional<ControllerState> state();
  [[nodiscard]] std::optional<ErrorCounters> error_counters();
  // The restart-ms the interface is configured with (0: restarts are abcd's job).
  [[nodiscard]] std::optional<std::uint32_t> restart_ms();
  // Restarts a bus-off controller; false when not possible (vcan, restart-ms set, no rights).
  [[nodiscard]] bool restart();
  // The first time a query was not available: why. Empty ever after, and when all worked.
  [[nodiscard]] std::optional<std::string> notice();
  [[nodiscard]] const std::string& interface() const { return interface_; }

 private:
  void unavailable(const char* what);

  std::string interface_;
  std::optional<std::string> pending_notice_;
  bool noticed_ = false;
};

}  // namespace abcd::can
