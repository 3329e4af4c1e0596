// abcd's own frames, in one place: AbcdStatus and AbcdCommand (docs/can-protocol.md,
// docs/abcd.dbc). The daemon, the benchmark and the tests use these instead of literals.
#pragma once

#include <cstdint>
#include <optional>
#include <string_view>

#include "abcd/can/layout.hpp"
#include "abcd/can/signal.hpp"
#include "abcd/control/adaptive_controller.hpp"

namespace abcd::daemon {

// AbcdStatus.Phase: the controller's phases, then the daemon's own modes.
enum class StatusPhase : std::uint8_t {
  kInitializing = 0,
  kMeanIteration = 1,
  kIdentifyFirst = 2,
  kIdentifySecond = 3,
  kSettling = 4,
  kConstant = 5,
  kCorrecting = 6,
  kReidentifying = 7,
  kOff = 8,
  kManual = 9,
  kFailSafe = 10,
  kAlarm = 11,  // an alarm float's output holds (AbcdAlarm says which)
};

[[nodiscard]] constexpr StatusPhase status_phase(control::Phase phase) {
  return static_cast<StatusPhase>(static_cast<std::uint8_t>(phase));
}
// The name AbcdStatus.Phase's value table gives it (as in the journal and STATUS=).
[[nodiscard]] std::string_view to_string(StatusPhase phase);
// The phase a raw AbcdStatus.Phase value names; empty for a value no phase has.
[[nodiscard]] std::optional<StatusPhase> status_phase_from_raw(double raw);

// AbcdCommand.Command.
enum class Command : std::uint8_t {
  kAuto = 0,
  kOff = 1,
  kManual = 2,
  kRelearn = 3,
  kClearFault = 4,
};
inline constexpr Command kLastCommand = Command::kClearFault;

// The AbcdStatus and AbcdCommand signals of loop `index`.
namespace frames {
inline constexpr std::uint32_t kStatusBase = can::layout::kStatusBase;
inline constexpr std::uint32_t kCommandBase = can::layout::kCommandBase;
[[nodiscard]] can::Signal status_phase(unsigned index);
[[nodiscard]] can::Signal status_cycle(unsigned index);
[[nodiscard]] can::Signal status_faults(unsigned index);
[[nodiscard]] can::Signal status_mu(unsigned index);
[[nodiscard]] can::Signal status_delta(unsigned index);
[[nodiscard]] can::Signal status_output(unsigned index);
[[nodiscard]] can::Signal command(unsigned index);
[[nodiscard]] can::Signal manual_speed(unsigned index);
inline constexpr std::uint32_t kAlarmBase = can::layout::kAlarmBase;
// AbcdAlarm.Alarms: the alarm bits (abcd::daemon::alarm), for loops with an alarm float.
[[nodiscard]] can::Signal alarms(unsigned index);
}  // namespace frames

}  // namespace abcd::daemon
