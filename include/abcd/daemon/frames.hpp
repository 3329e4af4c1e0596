// abcd's own frames, in one place: AbcdStatus, AbcdCounters and AbcdCommand (docs/can-protocol.md,
// docs/abcd.dbc). The daemon, the benchmark and the tests use these instead of literals.
#pragma once

#include <cstddef>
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
inline constexpr std::size_t kStatusPhaseCount = 12;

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

// AbcdCounters, one page per AbcdStatus: the page in byte 0, a time in seconds in bytes 1-4
// (saturating), and a second value in bytes 5-7 (docs/can-protocol.md).
inline constexpr std::uint32_t kCountersBase = can::layout::kCountersBase;
namespace page {
inline constexpr std::uint8_t kPump = 0;        // pump run time; pump starts
inline constexpr std::uint8_t kEnergy = 1;      // full-speed equivalent; time constant T
inline constexpr std::uint8_t kLearning = 2;    // since the model was learned; starts refused
inline constexpr std::uint8_t kPhaseBase = 16;  // + AbcdStatus.Phase: time in that phase
}  // namespace page
inline constexpr std::size_t kCounterPages = 3 + kStatusPhaseCount;
// The page that comes `n`th in the rotation.
[[nodiscard]] std::uint8_t counters_page_at(std::size_t n);
[[nodiscard]] can::Signal counters_page(unsigned index);
[[nodiscard]] can::Signal counters_seconds(unsigned index);
// Bytes 5-7 of `page`: Starts, TimeConstant (0.01 s; its maximum: no model, or an
// integrating one), StartsRefused; nothing on the phase pages. counters_seconds()'s maximum
// on the learning page: no model.
[[nodiscard]] can::Signal counters_value(unsigned index, std::uint8_t page);
}  // namespace frames

}  // namespace abcd::daemon
