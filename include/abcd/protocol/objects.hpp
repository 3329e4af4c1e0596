// The CiA 301 and CiA 401 objects that abcd's configuration manager writes and reads and
// that abcd-plant's emulated I/O module holds, with the sub-indices and values they take.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

namespace abcd::protocol {

namespace object {
// CiA 301, communication profile area.
inline constexpr std::uint16_t kDeviceType = 0x1000;
inline constexpr std::uint16_t kErrorRegister = 0x1001;
inline constexpr std::uint16_t kDeviceName = 0x1008;
inline constexpr std::uint16_t kStoreParameters = 0x1010;
inline constexpr std::uint16_t kRestoreParameters = 0x1011;
inline constexpr std::uint16_t kGuardTime = 0x100C;       // UNSIGNED16, ms
inline constexpr std::uint16_t kLifeTimeFactor = 0x100D;  // UNSIGNED8
inline constexpr std::uint16_t kEmcyCobId = 0x1014;
inline constexpr std::uint16_t kConsumerHeartbeat = 0x1016;  // sub 1..n: UNSIGNED32 entries
inline constexpr std::uint16_t kProducerHeartbeat = 0x1017;
inline constexpr std::uint16_t kIdentity = 0x1018;  // sub 1 vendor-ID, sub 2 product code
inline constexpr std::uint16_t kErrorBehaviour = 0x1029;
inline constexpr std::uint16_t kRpdoCommunication = 0x1400;  // + RPDO number - 1
inline constexpr std::uint16_t kRpdoMapping = 0x1600;        // + RPDO number - 1
inline constexpr std::uint16_t kTpdoCommunication = 0x1800;  // + TPDO number - 1
inline constexpr std::uint16_t kTpdoMapping = 0x1A00;        // + TPDO number - 1
// A PDO's mapping object is its communication object + this.
inline constexpr std::uint16_t kMappingToCommunication = kRpdoMapping - kRpdoCommunication;
static_assert(kTpdoMapping - kTpdoCommunication == kMappingToCommunication);
inline constexpr std::uint16_t kCommunicationAreaFirst = 0x1000;
inline constexpr std::uint16_t kCommunicationAreaLast = 0x1FFF;

// PDO communication parameter sub-indices and COB-ID bits (CiA 301, 7.5.2.35/37).
inline constexpr std::uint8_t kPdoCobId = 1;
inline constexpr std::uint8_t kPdoTransmissionType = 2;
inline constexpr std::uint8_t kPdoInhibitTime = 3;  // counts 100 µs
inline constexpr std::uint8_t kPdoEventTimer = 5;   // ms
inline constexpr std::uint32_t kCobIdInvalid = 0x80000000;
inline constexpr std::uint32_t kCobIdNoRtr = 0x40000000;
inline constexpr std::uint32_t kCobIdExtended = 0x20000000;
inline constexpr std::uint32_t kCobIdMask = 0x7FF;
inline constexpr std::uint8_t kTransmissionEventDrivenManufacturer = 0xFE;
inline constexpr std::uint8_t kTransmissionEventDriven = 0xFF;  // device profile specific
inline constexpr std::size_t kMaxMappedObjects = 8;
inline constexpr std::size_t kMaxPdoBits = 64;

// 0x1010/0x1011 (CiA 301, 7.5.2.13): the signatures "save" and "load" in ASCII,
// little-endian; the sub-indices; the value that says the node saves on command.
inline constexpr std::uint32_t kSaveSignature = 0x65766173;
inline constexpr std::uint32_t kLoadSignature = 0x64616F6C;
inline constexpr std::uint32_t kSavesOnCommand = 0x00000001;
inline constexpr std::uint8_t kStoreAll = 1;
inline constexpr std::uint8_t kStoreCommunication = 2;
inline constexpr std::uint8_t kStoreApplication = 3;

// Error register bits (CiA 301, 7.5.2.2): generic and communication.
inline constexpr std::uint8_t kErrorRegisterGeneric = 0x01;
inline constexpr std::uint8_t kErrorRegisterCommunication = 0x10;

// A 0x1016 entry (CiA 301, 7.5.2.21): bits 16..23 the producer's node-ID, 0..15 its
// heartbeat's consumer time in ms; a node-ID or time of 0 watches nothing.
inline constexpr std::uint8_t kFirstConsumerEntry = 1;
[[nodiscard]] constexpr std::uint32_t consumer_heartbeat_entry(std::uint8_t node,
                                                               std::uint16_t time_ms) {
  return (static_cast<std::uint32_t>(node) << 16U) | time_ms;
}
[[nodiscard]] constexpr std::uint8_t consumer_entry_node(std::uint32_t entry) {
  return static_cast<std::uint8_t>((entry >> 16U) & 0x7FU);
}
[[nodiscard]] constexpr std::uint16_t consumer_entry_time_ms(std::uint32_t entry) {
  return static_cast<std::uint16_t>(entry & 0xFFFFU);
}

// Node guarding (CiA 301, 7.2.8.3.1): the master's remote request on 0x700 + n is answered
// with the NMT state in bits 0..6 and a bit 7 that alternates from 0 with every answer.
inline constexpr std::uint8_t kGuardToggleBit = 0x80;
inline constexpr std::uint8_t kGuardStateMask = 0x7F;

// 0x1029 sub 1 (CiA 301, 7.5.2.32): the NMT state a communication error leads to.
inline constexpr std::uint8_t kErrorToPreOperational = 0;
inline constexpr std::uint8_t kErrorNoChange = 1;
inline constexpr std::uint8_t kErrorToStopped = 2;

// CiA 401, application area.
inline constexpr std::uint16_t kDigitalInputs8 = 0x6000;   // sub n: input byte n
inline constexpr std::uint16_t kDigitalOutputs8 = 0x6200;  // sub n: output byte n
// Per output bit: 1 = the error value (0x6207) replaces it on a communication error (CiA 401's
// default for every bit), 0 = it keeps its value.
inline constexpr std::uint16_t kDigitalOutputErrorMode = 0x6206;
inline constexpr std::uint16_t kDigitalOutputErrorValue = 0x6207;
inline constexpr std::uint8_t kAllBitsTakeErrorValue = 0xFF;  // 0x6206's default
inline constexpr std::uint16_t kAnalogOutputs16 = 0x6411;
inline constexpr std::uint16_t kAnalogOutputErrorMode = 0x6443;
inline constexpr std::uint16_t kAnalogOutputErrorValue = 0x6444;  // integer32
inline constexpr std::uint8_t kApplyErrorValue = 1;               // 0x6443's value
inline constexpr std::uint16_t kApplicationAreaFirst = 0x6000;
inline constexpr std::uint16_t kApplicationAreaLast = 0x9FFF;
}  // namespace object

// 0x1000 of a CiA 401 (0x0191) module with digital inputs (bit 16), digital outputs (bit 17)
// and analog outputs (bit 19).
inline constexpr std::uint32_t kCia401DeviceType = 0x000B0191;
// The analog outputs of RPDO2: four INTEGER16 outputs (0x6411) fill its 8 bytes.
inline constexpr std::size_t kAnalogOutputs = 4;
inline constexpr unsigned kAnalogOutputBits = 16;

// The switch bits: the digital inputs (0x6000 sub 1, TPDO1 byte 0) as abcd-plant wires them
// and abcd reads them by default; 1 = liquid at or above the switch or float.
namespace cia401_input {
inline constexpr std::uint8_t kLowerSwitch = 0x01;
inline constexpr std::uint8_t kUpperSwitch = 0x02;
inline constexpr std::uint8_t kHighAlarm = 0x04;
inline constexpr std::uint8_t kLowAlarm = 0x08;
// A second tank's switches (abcd-plant --second-scenario).
inline constexpr std::uint8_t kSecondLowerSwitch = 0x10;
inline constexpr std::uint8_t kSecondUpperSwitch = 0x20;
// The drive's contacts, where abcd-plant --drive-feedback wires them: the run contact (1: the
// drive runs) and the fault contact (1: the drive tripped).
inline constexpr std::uint8_t kDriveRunning = 0x40;
inline constexpr std::uint8_t kDriveFault = 0x80;
// A station's pumps' fault contacts (abcd-plant with a station scenario): pump i at bit 4 + i,
// where a second tank's switches would be (1: the pump tripped).
inline constexpr unsigned kStationPumpFaultFirstBit = 4;
}  // namespace cia401_input
// The digital outputs (0x6200 sub 1, RPDO1 byte 0) as abcd-plant wires them: bit 0 the drive's
// run-enable (abcd-plant --run-enable).
namespace cia401_output {
inline constexpr std::uint8_t kRunEnable = 0x01;
}  // namespace cia401_output
// A switch bit's value as LevelSwitches' value tables name it, indexed by value.
inline constexpr std::array<std::string_view, 2> kSwitchStateNames = {"dry", "wet"};

}  // namespace abcd::protocol
