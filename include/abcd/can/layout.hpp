// The default frame layout as can::Signal, made from the protocol's own statement of it
// (include/abcd/protocol/frames.hpp, docs/can-protocol.md, docs/abcd.dbc).
#pragma once

#include <cstdint>

#include "abcd/can/signal.hpp"
#include "abcd/protocol/frames.hpp"

namespace abcd::can::layout {

// `field` of `message` for the loop index or node-ID `offset`.
[[nodiscard]] Signal signal(const protocol::Message& message, const protocol::Field& field,
                            unsigned offset);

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
using protocol::PlantFault;
[[nodiscard]] Signal plant_fault(unsigned node_id);
[[nodiscard]] Signal plant_fault_duration(unsigned node_id);

// Checks node-IDs the CANopen way: 1..127.
void validate_node_id(unsigned node_id);

}  // namespace abcd::can::layout
