// The layout of every frame in docs/abcd.dbc: each message's identifier base and length and
// each signal's place, scale and range (Intel byte order, unsigned, offset 0, as all of
// abcd's signals are). can::layout and daemon::frames make their can::Signal from these;
// tests/integration/dbc_test.cpp checks the DBC against them and decodes every message
// with canmatrix.
#pragma once

#include <bit>
#include <cstdint>
#include <string_view>

#include "abcd/protocol/identifiers.hpp"
#include "abcd/protocol/objects.hpp"
#include "abcd/protocol/values.hpp"

namespace abcd::protocol {

struct Message {
  std::string_view name;  // the DBC's, without the loop index or node-ID it ends with
  std::uint32_t base;     // + loop index or node-ID
  bool extended;
  std::uint8_t length;  // the DLC abcd sends it with
  // The DBC's GenMsgCycleTime: how often it repeats by default, in ms; 0 only on demand.
  unsigned cycle_ms = 0;
};

// A message's default repetition in seconds.
[[nodiscard]] constexpr double cycle_seconds(const Message& message) {
  return message.cycle_ms / 1000.0;
}

struct Field {
  std::string_view name;
  unsigned start_bit;
  unsigned length;
  double factor = 1.0;
  double max = 1.0;  // physical; the minimum is 0
};

// All ones in `length` bits, scaled: a field's largest value.
[[nodiscard]] constexpr double full_scale(unsigned length, double factor) {
  return factor * static_cast<double>((std::uint64_t{1} << length) - 1U);
}
[[nodiscard]] constexpr Field field(std::string_view name, unsigned start_bit, unsigned length,
                                    double factor = 1.0) {
  return {name, start_bit, length, factor, full_scale(length, factor)};
}
// One switch or float of TPDO1, at the bit of its cia401_input mask.
[[nodiscard]] constexpr Field input_bit(std::string_view name, std::uint8_t mask) {
  return field(name, static_cast<unsigned>(std::countr_zero(mask)), 1);
}

// The I/O node's TPDO1 (+ node-ID): the digital inputs, 1 = liquid at or above.
inline constexpr Message kLevelSwitches{"LevelSwitches", kTpdo1Base, false, 1, 100};
namespace level_switches {
inline constexpr Field kLowerSwitch = input_bit("LowerSwitch", cia401_input::kLowerSwitch);
inline constexpr Field kUpperSwitch = input_bit("UpperSwitch", cia401_input::kUpperSwitch);
inline constexpr Field kHighAlarm = input_bit("HighAlarm", cia401_input::kHighAlarm);
inline constexpr Field kLowAlarm = input_bit("LowAlarm", cia401_input::kLowAlarm);
}  // namespace level_switches

// The I/O node's RPDO2 (+ node-ID): its four 16-bit analog outputs (0x6411 sub 1-4), output
// 1 the pump's speed, 0.001 units per bit.
inline constexpr auto kRpdo2Bytes =
    static_cast<std::uint8_t>(kAnalogOutputs * kAnalogOutputBits / 8);
inline constexpr Message kPumpSetpoint{"PumpSetpoint", kRpdo2Base, false, kRpdo2Bytes, 100};
namespace pump_setpoint {
inline constexpr Field kSetpoint = field("PumpSetpoint", 0, kAnalogOutputBits, 0.001);
}  // namespace pump_setpoint

// The I/O node's RPDO1 (+ node-ID): its digital outputs (0x6200 sub 1), as abcd-plant maps
// them; bit 0 the pump drive's run-enable where a loop's drive.run_enable puts it there.
inline constexpr Message kRunEnable{"RunEnable", kRpdo1Base, false, 1, kPumpSetpoint.cycle_ms};
namespace run_enable {
inline constexpr Field kRunEnable = field("RunEnable", 0, 1);
}  // namespace run_enable

inline constexpr Message kAbcdStatus{"AbcdStatus", kStatusBase, true, 8, 1000};
namespace status {
inline constexpr Field kPhase = field("Phase", 0, 4);
inline constexpr Field kCycle = field("Cycle", 4, 4);
inline constexpr Field kFaults = field("Faults", 8, 8);
inline constexpr Field kMu = field("Mu", 16, 16, 0.001);
inline constexpr Field kDelta = field("Delta", 32, 16, 0.001);
inline constexpr Field kOutput = field("Output", 48, 16, 0.001);
static_assert(full_scale(kPhase.length, 1.0) + 1 >= kStatusPhaseCount);
}  // namespace status

inline constexpr Message kAbcdCommand{"AbcdCommand", kCommandBase, true, 3};
namespace command {
inline constexpr Field kCommand = field("Command", 0, 8);
inline constexpr Field kManualSpeed = field("ManualSpeed", 8, 16, 0.001);
}  // namespace command

// With every AbcdStatus.
inline constexpr Message kAbcdAlarm{"AbcdAlarm", kAlarmBase, true, 3, kAbcdStatus.cycle_ms};
namespace alarm_frame {
inline constexpr Field kAlarms = field("Alarms", 0, 8);
inline constexpr Field kDiagnosis = field("Diagnosis", 8, 8);  // protocol::diagnosis
inline constexpr Field kDrive = field("Drive", 16, 8);         // protocol::drive
}  // namespace alarm_frame

// One page per AbcdStatus: the page in byte 0 (protocol::page), a time in seconds in bytes
// 1-4 (saturating), and a second value in bytes 5-7 whose meaning the page gives.
inline constexpr Message kAbcdCounters{"AbcdCounters", kCountersBase, true, 8,
                                       kAbcdStatus.cycle_ms};
namespace counters {
inline constexpr Field kPage = field("Page", 0, 8);
inline constexpr Field kSeconds = field("Seconds", 8, 32);
inline constexpr Field kStarts = field("Starts", 40, 24);                    // page kPump
inline constexpr Field kTimeConstant = field("TimeConstant", 40, 24, 0.01);  // page kEnergy
inline constexpr Field kStartsRefused = field("StartsRefused", 40, 24);      // page kLearning
inline constexpr Field kUnused = field("Unused", 40, 24);                    // the phase pages
// A station pump's page (kStationPumpBase + pump): its starts and its state in bytes 5-7.
inline constexpr Field kPumpStarts = field("Starts", 40, 20);
inline constexpr Field kPumpDuty = field("Duty", 60, 1);
inline constexpr Field kPumpAssist = field("Assist", 61, 1);
inline constexpr Field kPumpFaulted = field("Faulted", 62, 1);  // latched until clear-fault
// The DBC's names of kSeconds on the first pages; on page kPhaseBase + p it is "TimeIn"
// and phase p's name in CamelCase.
inline constexpr std::string_view kPumpRunTime = "PumpRunTime";
inline constexpr std::string_view kFullSpeedEquivalent = "FullSpeedEquivalent";
inline constexpr std::string_view kLearnedAgo = "LearnedAgo";
inline constexpr std::string_view kTimeInPrefix = "TimeIn";
// On page kStationPumpBase + p the signals are "Pump" p + 1 and the field's name (kSeconds:
// "RunTime").
inline constexpr std::string_view kStationPumpPrefix = "Pump";
inline constexpr std::string_view kStationPumpRunTime = "RunTime";
// On page kStationPumpEnergyBase + p: "Pump" p + 1 "FullSpeedEquivalent", and bytes 5-7 unused.
inline constexpr std::string_view kStationPumpFullSpeedEquivalent = kFullSpeedEquivalent;
}  // namespace counters

// One page per AbcdStatus: the page in byte 0 (protocol::flow_page), the flags in byte 1
// (protocol::flow_flag), two figures in bytes 2-7 whose meaning the page gives. Flows in m³/h,
// volumes in m³ (band volumes without geometry, flag kBandVolumes), energy in kWh/m³.
inline constexpr Message kAbcdFlows{"AbcdFlows", kFlowsBase, true, 8, kAbcdStatus.cycle_ms};
namespace flows {
inline constexpr Field kPage = field("Page", 0, 8);
inline constexpr Field kFlags = field("Flags", 8, 8);
inline constexpr Field kExternalFlow = field("ExternalFlow", 16, 24, 0.001);      // page kRates
inline constexpr Field kPumpFlow = field("PumpFlow", 40, 24, 0.001);              // page kRates
inline constexpr Field kPumpCapacity = field("PumpCapacity", 16, 24, 0.001);      // page kCapacity
inline constexpr Field kCapacityShare = field("CapacityShare", 40, 16, 0.001);    // kCapacity
inline constexpr Field kPumpedVolume = field("PumpedVolume", 16, 32, 0.01);       // page kVolume
inline constexpr Field kSpecificEnergy = field("SpecificEnergy", 48, 16, 0.001);  // page kVolume
inline constexpr Field kTimeToLimit = field("TimeToLimit", 16, 32);               // page kLimit
inline constexpr Field kBeyondSwitch = field("BeyondSwitch", 48, 16, 0.001);      // page kLimit
}  // namespace flows

// abcd-plant's only: the emulated continuous level (mm), and fault injection.
inline constexpr Message kPlantLevel{"PlantLevel", kPlantLevelBase, true, 4, 100};
namespace plant_level {
inline constexpr Field kLevel = field("Level", 0, 32, 0.001);
}  // namespace plant_level

inline constexpr Message kPlantCommand{"PlantCommand", kPlantCommandBase, true, 3};
namespace plant_command {
inline constexpr Field kFault{"Fault", 0, 8, 1.0,
                              static_cast<double>(kPlantFaultNames.back().value)};
inline constexpr Field kDurationS = field("DurationS", 8, 16);
}  // namespace plant_command

}  // namespace abcd::protocol
