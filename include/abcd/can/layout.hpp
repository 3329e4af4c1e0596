// The default frame layout (docs/can-protocol.md, docs/abcd.dbc).
//
// The I/O node's frames follow CiA 401 for node-ID n, so that an off-the-shelf CANopen I/O
// module works without custom firmware: its digital inputs in TPDO1 (0x180 + n), its first
// analog output in RPDO2 (0x300 + n). abcd's own frames use 29-bit identifiers, which no
// CANopen predefined connection set (11-bit) can collide with.
#pragma once

#include <cstdint>

#include "abcd/can/signal.hpp"

namespace abcd::can::layout {

inline constexpr std::uint32_t kTpdo1Base = 0x180;
inline constexpr std::uint32_t kRpdo2Base = 0x300;
inline constexpr std::uint32_t kStatusBase = 0x18ABCD00;        // + loop index
inline constexpr std::uint32_t kCommandBase = 0x18ABCE00;       // + loop index
inline constexpr std::uint32_t kAlarmBase = 0x18ABD000;         // + loop index
inline constexpr std::uint32_t kCountersBase = 0x18ABD100;      // + loop index
inline constexpr std::uint32_t kPlantLevelBase = 0x18ABCF00;    // + node-ID (emulator)
inline constexpr std::uint32_t kPlantCommandBase = 0x18ABCF80;  // + node-ID (emulator)

// LevelSwitches (TPDO1): byte 0 bit 0 = lower switch, bit 1 = upper; 1 = liquid at or above.
[[nodiscard]] Signal lower_switch(unsigned node_id);
[[nodiscard]] Signal upper_switch(unsigned node_id);
// The alarm floats: CiA 401 digital inputs 3 (high) and 4 (low) in the same TPDO1.
[[nodiscard]] Signal high_alarm(unsigned node_id);
[[nodiscard]] Signal low_alarm(unsigned node_id);
// PumpSetpoint (RPDO2, analog output 1): unsigned 16-bit little-endian, 0.001 units per bit.
[[nodiscard]] Signal pump_setpoint(unsigned node_id);
// PlantLevel: the emulator's continuous level, for the PI baseline and diagnosis (mm).
[[nodiscard]] Signal plant_level(unsigned node_id);

// PlantCommand: fault injection into abcd-plant, for tests and commissioning drills.
enum class PlantFault : std::uint8_t {
  kNone = 0,                // normal operation
  kStopSending = 1,         // send no LevelSwitches (TPDO1) nor PlantLevel until kNone
  kImpossibleSwitches = 2,  // report upper wet, lower dry until kNone
  kGarbage = 3,             // send one burst of malformed frames on the switch ID
  kSilentFor = 4,           // send nothing at all for `duration_s`, then resume
  kReboot = 5,              // a power blip: the I/O module boots again, out of its box
  kPumpDry = 6,             // the pump runs but moves nothing (dry, blocked) until kNone
};
[[nodiscard]] Signal plant_fault(unsigned node_id);
[[nodiscard]] Signal plant_fault_duration(unsigned node_id);

// Checks node-IDs the CANopen way: 1..127.
void validate_node_id(unsigned node_id);

}  // namespace abcd::can::layout
