// abcd's own frames, in one place: AbcdStatus, AbcdCounters and AbcdCommand (docs/can-protocol.md,
// docs/abcd.dbc). The daemon, the benchmark and the tests use these instead of literals.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string_view>
#include <utility>

#include "abcd/can/signal.hpp"
#include "abcd/control/adaptive_controller.hpp"
#include "abcd/protocol/frames.hpp"
#include "abcd/protocol/identifiers.hpp"
#include "abcd/protocol/values.hpp"

namespace abcd::daemon {

// AbcdStatus.Phase: the controller's phases, then the daemon's own modes.
using protocol::kStatusPhaseCount;
using protocol::StatusPhase;

[[nodiscard]] constexpr StatusPhase status_phase(control::Phase phase) {
  return static_cast<StatusPhase>(static_cast<std::uint8_t>(phase));
}
static_assert(status_phase(control::Phase::kInitializing) == StatusPhase::kInitializing);
static_assert(status_phase(control::Phase::kMeanIteration) == StatusPhase::kMeanIteration);
static_assert(status_phase(control::Phase::kIdentifyFirst) == StatusPhase::kIdentifyFirst);
static_assert(status_phase(control::Phase::kIdentifySecond) == StatusPhase::kIdentifySecond);
static_assert(status_phase(control::Phase::kSettling) == StatusPhase::kSettling);
static_assert(status_phase(control::Phase::kConstant) == StatusPhase::kConstant);
static_assert(status_phase(control::Phase::kCorrecting) == StatusPhase::kCorrecting);
static_assert(status_phase(control::Phase::kReidentifying) == StatusPhase::kReidentifying);
static_assert(protocol::kLastControllerPhase == StatusPhase::kReidentifying);
// The name AbcdStatus.Phase's value table gives it (as in the journal and STATUS=).
[[nodiscard]] std::string_view to_string(StatusPhase phase);
// The phase a raw AbcdStatus.Phase value names; empty for a value no phase has.
[[nodiscard]] std::optional<StatusPhase> status_phase_from_raw(double raw);

// AbcdCommand.Command.
using protocol::Command;
using protocol::kLastCommand;

// The AbcdStatus and AbcdCommand signals of loop `index`.
namespace frames {
using protocol::kCommandBase;
using protocol::kStatusBase;
[[nodiscard]] can::Signal status_phase(unsigned index);
[[nodiscard]] can::Signal status_cycle(unsigned index);
[[nodiscard]] can::Signal status_faults(unsigned index);
[[nodiscard]] can::Signal status_mu(unsigned index);
[[nodiscard]] can::Signal status_delta(unsigned index);
[[nodiscard]] can::Signal status_output(unsigned index);
[[nodiscard]] can::Signal command(unsigned index);
[[nodiscard]] can::Signal manual_speed(unsigned index);
using protocol::kAlarmBase;
// AbcdAlarm.Alarms: the alarm bits (abcd::daemon::alarm), for loops with an alarm float.
[[nodiscard]] can::Signal alarms(unsigned index);
// AbcdAlarm.Diagnosis: the float diagnosis's bits (protocol::diagnosis).
[[nodiscard]] can::Signal diagnosis(unsigned index);
// AbcdAlarm.Drive: the run-enable, the drive's contacts and their latched faults
// (protocol::drive).
[[nodiscard]] can::Signal drive(unsigned index);

// AbcdCounters, one page per AbcdStatus: the page in byte 0, a time in seconds in bytes 1-4
// (saturating), and a second value in bytes 5-7 (docs/can-protocol.md).
using protocol::kCountersBase;
namespace page = protocol::page;
using protocol::kCounterPages;
// The page that comes `n`th in the rotation of a loop with `station_pumps` station pumps
// (0: one pump); a station's pump pages come after the phase pages.
[[nodiscard]] std::uint8_t counters_page_at(std::size_t n, std::size_t station_pumps = 0);
// A station pump page's state bits: protocol::counters::kPumpDuty, kPumpAssist, kPumpFaulted.
[[nodiscard]] can::Signal counters_pump_bit(unsigned index, const protocol::Field& field);
[[nodiscard]] can::Signal counters_page(unsigned index);
[[nodiscard]] can::Signal counters_seconds(unsigned index);
// Bytes 5-7 of `page`: Starts, TimeConstant (0.01 s; its maximum: no model, or an
// integrating one), StartsRefused; nothing on the phase pages; a station pump's 20-bit
// starts on its page. counters_seconds()'s maximum on the learning page: no model.
[[nodiscard]] can::Signal counters_value(unsigned index, std::uint8_t page);

// AbcdFlows, one page per AbcdStatus (docs/can-protocol.md): `field` one of
// protocol::flows' fields.
using protocol::kFlowsBase;
namespace flow_page = protocol::flow_page;
using protocol::kFlowPages;
[[nodiscard]] can::Signal flows(unsigned index, const protocol::Field& field);
// The two figures of `page`, in bytes 2-4 (or 2-5) and the rest.
[[nodiscard]] std::pair<protocol::Field, protocol::Field> flow_page_fields(std::uint8_t page);
}  // namespace frames

}  // namespace abcd::daemon
