// Every CAN identifier abcd sends or reads (docs/can-protocol.md, docs/abcd.dbc).
//
// The I/O node's frames follow CiA 301's predefined connection set for node-ID n, so that an
// off-the-shelf CiA 401 I/O module works without custom firmware: its digital inputs in TPDO1
// (0x180 + n), its analog outputs in RPDO2 (0x300 + n). abcd's own frames use 29-bit
// identifiers, which no CANopen predefined connection set (11-bit) can collide with.
//
// The lowest layer: plain constants, includable from anywhere.
#pragma once

#include <cstdint>

namespace abcd::protocol {

using NodeId = std::uint8_t;  // 1..127
inline constexpr unsigned kFirstNodeId = 1;
inline constexpr unsigned kLastNodeId = 127;

// The predefined connection set (CiA 301, 7.3.5): identifier = function code + node-ID.
inline constexpr std::uint32_t kNmtId = 0x000;
inline constexpr std::uint32_t kEmcyBase = 0x080;
inline constexpr std::uint32_t kTpdo1Base = 0x180;
inline constexpr std::uint32_t kRpdo1Base = 0x200;
inline constexpr std::uint32_t kTpdo2Base = 0x280;
inline constexpr std::uint32_t kRpdo2Base = 0x300;
inline constexpr std::uint32_t kSdoTxBase = 0x580;      // server to client (the device answers)
inline constexpr std::uint32_t kSdoRxBase = 0x600;      // client to server (the master asks)
inline constexpr std::uint32_t kHeartbeatBase = 0x700;  // also the boot-up message
// The function code's bits: a heartbeat of any node is kHeartbeatBase under this mask.
inline constexpr std::uint32_t kFunctionCodeMask = 0x780;

// abcd's own node-ID by default, for its heartbeat (0x700 + it): the last of the range, where
// CANopen masters usually sit, away from the I/O modules' low numbers.
inline constexpr NodeId kDefaultMasterNodeId = 127;

[[nodiscard]] constexpr std::uint32_t emcy_id(NodeId n) {
  return kEmcyBase + n;
}
[[nodiscard]] constexpr std::uint32_t sdo_request_id(NodeId n) {
  return kSdoRxBase + n;
}
[[nodiscard]] constexpr std::uint32_t sdo_response_id(NodeId n) {
  return kSdoTxBase + n;
}
[[nodiscard]] constexpr std::uint32_t heartbeat_id(NodeId n) {
  return kHeartbeatBase + n;
}

// abcd's own frames, 29-bit: base + loop index (from 0) or + node-ID (abcd-plant's).
inline constexpr std::uint32_t kStatusBase = 0x18ABCD00;        // AbcdStatus, + loop index
inline constexpr std::uint32_t kCommandBase = 0x18ABCE00;       // AbcdCommand, + loop index
inline constexpr std::uint32_t kAlarmBase = 0x18ABD000;         // AbcdAlarm, + loop index
inline constexpr std::uint32_t kCountersBase = 0x18ABD100;      // AbcdCounters, + loop index
inline constexpr std::uint32_t kFlowsBase = 0x18ABD200;         // AbcdFlows, + loop index
inline constexpr std::uint32_t kPlantLevelBase = 0x18ABCF00;    // PlantLevel, + node-ID
inline constexpr std::uint32_t kPlantCommandBase = 0x18ABCF80;  // PlantCommand, + node-ID

}  // namespace abcd::protocol
