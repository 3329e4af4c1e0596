#include "abcd/can/interface_control.hpp"

#include <libsocketcan.h>
#include <linux/can/netlink.h>

namespace abcd::can {

const char* to_string(ControllerState state) {
  switch (state) {
    case ControllerState::kErrorActive:
      return "error-active";
    case ControllerState::kErrorWarning:
      return "error-warning";
    case ControllerState::kErrorPassive:
      return "error-passive";
    case ControllerState::kBusOff:
      return "bus-off";
    case ControllerState::kStopped:
      return "stopped";
    case ControllerState::kSleeping:
      return "sleeping";
  }
  return "unknown";
}

void InterfaceControl::unavailable(const char* what) {
  if (noticed_) return;
  noticed_ = true;
  pending_notice_ = "CAN interface " + interface_ + " reports no " + what +
                    " (a virtual interface such as vcan has no controller); carrying on "
                    "without controller state and restarts";
}

std::optional<std::string> InterfaceControl::notice() {
  return std::exchange(pending_notice_, {});
}

std::optional<ControllerState> InterfaceControl::state() {
  int state = 0;
  if (can_get_state(interface_.c_str(), &state) != 0 || state < 0 || state >= CAN_STATE_MAX) {
    unavailable("controller state");
    return std::nullopt;
  }
  return static_cast<ControllerState>(state);
}

std::optional<ErrorCounters> InterfaceControl::error_counters() {
  can_berr_counter counters{};
  if (can_get_berr_counter(interface_.c_str(), &counters) != 0) {
    unavailable("error counters");
    return std::nullopt;
  }
  return ErrorCounters{counters.txerr, counters.rxerr};
}

std::optional<std::uint32_t> InterfaceControl::restart_ms() {
  __u32 value = 0;
  if (can_get_restart_ms(interface_.c_str(), &value) != 0) {
    unavailable("restart-ms");
    return std::nullopt;
  }
  return value;
}

bool InterfaceControl::restart() {
  return can_do_restart(interface_.c_str()) == 0;
}

}  // namespace abcd::can
