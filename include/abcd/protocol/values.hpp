// What abcd's own signals mean: AbcdStatus.Phase's phases, AbcdCommand.Command's commands,
// the fault bits of AbcdStatus.Faults, the alarm bits of AbcdAlarm.Alarms, the pages of
// AbcdCounters and PlantCommand.Fault's injected faults, each with its name. The names are
// the DBC's value tables (docs/abcd.dbc, checked by tests/integration/dbc_test.cpp), the
// journal's and STATUS='s words and the bridge's keys.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "abcd/core/enum_names.hpp"

namespace abcd::protocol {

// AbcdStatus.Phase: the adaptive controller's phases (control::Phase, value for value), then
// the daemon's own modes.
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
// The last phase that is the controller's own.
inline constexpr StatusPhase kLastControllerPhase = StatusPhase::kReidentifying;

// Indexed by value.
inline constexpr std::array<EnumName<StatusPhase>, kStatusPhaseCount> kStatusPhaseNames{{
    {StatusPhase::kInitializing, "initializing"},
    {StatusPhase::kMeanIteration, "mean-iteration"},
    {StatusPhase::kIdentifyFirst, "identify-first"},
    {StatusPhase::kIdentifySecond, "identify-second"},
    {StatusPhase::kSettling, "settling"},
    {StatusPhase::kConstant, "constant"},
    {StatusPhase::kCorrecting, "correcting"},
    {StatusPhase::kReidentifying, "reidentifying"},
    {StatusPhase::kOff, "off"},
    {StatusPhase::kManual, "manual"},
    {StatusPhase::kFailSafe, "fail-safe"},
    {StatusPhase::kAlarm, "alarm"},
}};
constexpr const auto& enum_names(StatusPhase /*tag*/) {
  return kStatusPhaseNames;
}

// AbcdCommand.Command.
enum class Command : std::uint8_t {
  kAuto = 0,
  kOff = 1,
  kManual = 2,
  kRelearn = 3,
  kClearFault = 4,
};
inline constexpr Command kLastCommand = Command::kClearFault;

// Indexed by value.
inline constexpr std::array<EnumName<Command>, 5> kCommandNames{{
    {Command::kAuto, "auto"},
    {Command::kOff, "off"},
    {Command::kManual, "manual"},
    {Command::kRelearn, "relearn"},
    {Command::kClearFault, "clear-fault"},
}};
constexpr const auto& enum_names(Command /*tag*/) {
  return kCommandNames;
}

// A bit of AbcdStatus.Faults or AbcdAlarm.Alarms and the name the state topic and Home
// Assistant give it.
struct BitName {
  std::uint8_t bit;  // the mask
  std::string_view name;
};

// Fault bits, as in AbcdStatus.Faults (docs/can-protocol.md).
namespace fault {
inline constexpr std::uint8_t kSwitchTimeout = 1U << 0;
inline constexpr std::uint8_t kSensor = 1U << 1;
inline constexpr std::uint8_t kNoProgress = 1U << 2;
inline constexpr std::uint8_t kBus = 1U << 3;
inline constexpr std::uint8_t kPumpProtection = 1U << 4;
inline constexpr std::uint8_t kSecondController = 1U << 5;
// The loop's CANopen node is not operational, not configured or not heard from.
inline constexpr std::uint8_t kNode = 1U << 6;
// The node reported an error (EMCY) that it has not reset since.
inline constexpr std::uint8_t kNodeError = 1U << 7;
}  // namespace fault

// Indexed by bit number.
inline constexpr std::array<BitName, 8> kFaultNames{{
    {fault::kSwitchTimeout, "switch_timeout"},
    {fault::kSensor, "sensor"},
    {fault::kNoProgress, "no_progress"},
    {fault::kBus, "bus"},
    {fault::kPumpProtection, "pump_protection"},
    {fault::kSecondController, "second_controller"},
    {fault::kNode, "node"},
    {fault::kNodeError, "node_error"},
}};

// Alarm bits, as in AbcdAlarm.Alarms (docs/can-protocol.md).
namespace alarm {
inline constexpr std::uint8_t kHigh = 1U << 0;  // the high alarm float is wet now
inline constexpr std::uint8_t kLow = 1U << 1;   // the low alarm float is dry now
// Either was, since the last clear-fault command: what an operator must acknowledge.
inline constexpr std::uint8_t kHighLatched = 1U << 2;
inline constexpr std::uint8_t kLowLatched = 1U << 3;
// No progress with the stop action: the pump is stopped until the retry, or locked out
// until clear-fault after its last try.
inline constexpr std::uint8_t kDryRunStop = 1U << 4;
inline constexpr std::uint8_t kLockedOut = 1U << 5;
// The loop's module cannot put the pump at its fault value by itself when abcd is gone: no
// RPDO deadline, no heartbeat consumer of abcd's heartbeat and no node guarding in force.
inline constexpr std::uint8_t kNoFailSafe = 1U << 6;
}  // namespace alarm

// Indexed by bit number.
inline constexpr std::array<BitName, 7> kAlarmNames{{
    {alarm::kHigh, "high_level"},
    {alarm::kLow, "low_level"},
    {alarm::kHighLatched, "high_latched"},
    {alarm::kLowLatched, "low_latched"},
    {alarm::kDryRunStop, "dry_run_stop"},
    {alarm::kLockedOut, "locked_out"},
    {alarm::kNoFailSafe, "no_fail_safe"},
}};

// Diagnosis bits, as in AbcdAlarm.Diagnosis (docs/can-protocol.md): what the switching
// times say of the floats and the check valve (control::FloatDiagnosis), each latched
// until the clear-fault command.
namespace diagnosis {
// The other switch (or the alarm float beside it) kept changing while this one stayed.
inline constexpr std::uint8_t kLowerStuck = 1U << 0;
inline constexpr std::uint8_t kUpperStuck = 1U << 1;
// The upper switch wet while the lower one is dry: no level gives that.
inline constexpr std::uint8_t kSwitchOrder = 1U << 2;
// More changes within debounce_s of the switch's previous change than a bounce makes.
inline constexpr std::uint8_t kChatter = 1U << 3;
// After a stop, the switch the pump just left tripped again far sooner than before.
inline constexpr std::uint8_t kBackflow = 1U << 4;
}  // namespace diagnosis

// Indexed by bit number.
inline constexpr std::array<BitName, 5> kDiagnosisNames{{
    {diagnosis::kLowerStuck, "lower_float_stuck"},
    {diagnosis::kUpperStuck, "upper_float_stuck"},
    {diagnosis::kSwitchOrder, "switch_order"},
    {diagnosis::kChatter, "float_chatter"},
    {diagnosis::kBackflow, "backflow"},
}};

// Drive bits, as in AbcdAlarm.Drive (docs/can-protocol.md): the run-enable abcd commands, what
// the drive's contacts say now, and the pump faults they made, latched until clear-fault.
namespace drive {
inline constexpr std::uint8_t kRunEnable = 1U << 0;   // abcd commands the drive to run
inline constexpr std::uint8_t kRunning = 1U << 1;     // the run contact says it runs
inline constexpr std::uint8_t kFaultInput = 1U << 2;  // the fault contact says it tripped
// The pump faults (AbcdStatus.Faults bit 2, the pump locked out until clear-fault):
inline constexpr std::uint8_t kTripped = 1U << 3;        // the fault contact closed
inline constexpr std::uint8_t kNoRunFeedback = 1U << 4;  // commanded on, no run contact
}  // namespace drive

// Indexed by bit number.
inline constexpr std::array<BitName, 5> kDriveNames{{
    {drive::kRunEnable, "run_enable"},
    {drive::kRunning, "running"},
    {drive::kFaultInput, "drive_fault"},
    {drive::kTripped, "drive_tripped"},
    {drive::kNoRunFeedback, "no_run_feedback"},
}};

// AbcdCounters.Page: what bytes 1-7 of the frame hold.
namespace page {
inline constexpr std::uint8_t kPump = 0;        // pump run time; pump starts
inline constexpr std::uint8_t kEnergy = 1;      // full-speed equivalent; time constant T
inline constexpr std::uint8_t kLearning = 2;    // since the model was learned; starts refused
inline constexpr std::uint8_t kPhaseBase = 16;  // + AbcdStatus.Phase: time in that phase
// + a station's pump (0..kStationPumpPages - 1): its run time; its starts, duty, assist, fault
inline constexpr std::uint8_t kStationPumpBase = 32;
// + a station's pump: its full-speed equivalent (as kEnergy's, for that pump alone); sent
// before the pump pages, so that a station's round still ends with its last pump's page
inline constexpr std::uint8_t kStationPumpEnergyBase = 40;
}  // namespace page
inline constexpr std::size_t kCounterPages = 3 + kStatusPhaseCount;  // a loop of one pump
// A station's pumps each have two pages after the phase pages (energy, then run time, starts
// and state), so a station has at most this many.
inline constexpr std::size_t kStationPumpPages = 4;

// AbcdFlows.Page: which two figures bytes 2-7 of the frame hold.
namespace flow_page {
inline constexpr std::uint8_t kRates = 0;     // external flow (demand or inflow); pump flow
inline constexpr std::uint8_t kCapacity = 1;  // pump capacity; its share of the commissioned
inline constexpr std::uint8_t kVolume = 2;    // pumped volume; specific energy
inline constexpr std::uint8_t kLimit = 3;     // time to spill or to run dry; level past the switch
}  // namespace flow_page
inline constexpr std::size_t kFlowPages = 4;

// AbcdFlows.Flags, on every page.
namespace flow_flag {
inline constexpr std::uint8_t kEstimated = 1U << 0;  // a learned model: the figures hold
// No geometry configured: the volumes are band volumes (the volume between the switching
// points), the flows band volumes per hour.
inline constexpr std::uint8_t kBandVolumes = 1U << 1;
inline constexpr std::uint8_t kCapacityLow = 1U << 2;   // worn or clogged (latched)
inline constexpr std::uint8_t kCapacityHigh = 1U << 3;  // more than at commissioning (latched)
inline constexpr std::uint8_t kNoEnergy = 1U << 4;      // no pump power configured
// Out of the band and heading for the spill level or for the dry level.
inline constexpr std::uint8_t kTowardSpill = 1U << 5;
inline constexpr std::uint8_t kTowardDry = 1U << 6;
// At the output that pushes back hardest for longer than it needs for a band: not coming back.
inline constexpr std::uint8_t kNotRecovering = 1U << 7;
}  // namespace flow_flag

// Indexed by bit number.
inline constexpr std::array<BitName, 8> kFlowFlagNames{{
    {flow_flag::kEstimated, "estimated"},
    {flow_flag::kBandVolumes, "band_volumes"},
    {flow_flag::kCapacityLow, "capacity_low"},
    {flow_flag::kCapacityHigh, "capacity_high"},
    {flow_flag::kNoEnergy, "no_energy"},
    {flow_flag::kTowardSpill, "toward_spill"},
    {flow_flag::kTowardDry, "toward_dry"},
    {flow_flag::kNotRecovering, "not_recovering"},
}};

// PlantCommand.Fault: fault injection into abcd-plant, for tests and commissioning drills.
enum class PlantFault : std::uint8_t {
  kNone = 0,                // normal operation
  kStopSending = 1,         // send no LevelSwitches (TPDO1) nor PlantLevel until kNone
  kImpossibleSwitches = 2,  // report upper wet, lower dry until kNone
  kGarbage = 3,             // send one burst of malformed frames on the switch ID
  kSilentFor = 4,           // send nothing at all for `duration_s`, then resume
  kReboot = 5,              // a power blip: the I/O module boots again, out of its box
  kPumpDry = 6,             // the pump runs but moves nothing (dry, blocked) until kNone
  // The float diagnosis's conditions (protocol::diagnosis), physically:
  kStuckLower = 7,    // the lower switch holds its report, whatever the level does
  kStuckUpper = 8,    // the upper switch holds its report, whatever the level does
  kFloatChatter = 9,  // the float nearer the level flips every kChatterPeriodS for `duration_s`
  kBackflow = 10,     // at every stop of the pump the level runs back kBackflowShare of the band
  // The first tank's drive trips: its fault contact closes, it stops and moves nothing,
  // until the next command (the trip reset).
  kDriveTrip = 11,
};

// PlantFault::kFloatChatter: a flip every this many seconds of the bus, well inside abcd's
// debounce_s (0.5 s by default, a master's time), for this long when DurationS is 0.
inline constexpr double kChatterPeriodS = 0.1;
inline constexpr double kChatterDefaultS = 30.0;
// PlantFault::kBackflow: the share of the band (lower off-level to upper on-level) the column
// runs back at once when the pump stops; more than one switch's hysteresis zone, so that the
// switch the pump just left trips again.
inline constexpr double kBackflowShare = 0.3;

// Indexed by value.
inline constexpr std::array<EnumName<PlantFault>, 12> kPlantFaultNames{{
    {PlantFault::kNone, "none"},
    {PlantFault::kStopSending, "stop-sending"},
    {PlantFault::kImpossibleSwitches, "impossible-switches"},
    {PlantFault::kGarbage, "garbage"},
    {PlantFault::kSilentFor, "silent-for"},
    {PlantFault::kReboot, "reboot"},
    {PlantFault::kPumpDry, "pump-dry"},
    {PlantFault::kStuckLower, "stuck-lower"},
    {PlantFault::kStuckUpper, "stuck-upper"},
    {PlantFault::kFloatChatter, "float-chatter"},
    {PlantFault::kBackflow, "backflow"},
    {PlantFault::kDriveTrip, "drive-trip"},
}};
constexpr const auto& enum_names(PlantFault /*tag*/) {
  return kPlantFaultNames;
}

// The tables above are indexed by value or bit number, so that a name is one lookup away.
template <typename Table>
constexpr bool indexed_by_value(const Table& table) {
  for (std::size_t i = 0; i < table.size(); ++i) {
    if (static_cast<std::size_t>(table[i].value) != i) return false;
  }
  return true;
}
template <typename Table>
constexpr bool indexed_by_bit(const Table& table) {
  for (std::size_t i = 0; i < table.size(); ++i) {
    if (table[i].bit != (1U << i)) return false;
  }
  return true;
}
static_assert(indexed_by_value(kStatusPhaseNames));
static_assert(indexed_by_value(kCommandNames));
static_assert(indexed_by_value(kPlantFaultNames));
static_assert(kCommandNames.back().value == kLastCommand);
static_assert(indexed_by_bit(kFaultNames));
static_assert(indexed_by_bit(kAlarmNames));
static_assert(indexed_by_bit(kFlowFlagNames));
static_assert(indexed_by_bit(kDiagnosisNames));
static_assert(indexed_by_bit(kDriveNames));

}  // namespace abcd::protocol
