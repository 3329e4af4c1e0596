// CiA 301's frame-level vocabulary, shared by abcd's NMT master and SDO client and by the
// CiA 401 device that abcd-plant emulates: NMT commands and states, SDO command specifiers
// and abort codes, and the EMCY error codes the device can raise.
#pragma once

#include <cstdint>
#include <optional>
#include <string_view>

#include "abcd/protocol/identifiers.hpp"

namespace abcd::protocol {

// NMT node control (CiA 301, 7.2.8.3.1): frame 0x000, data {command, node-ID or 0 for all}.
enum class NmtCommand : std::uint8_t {
  kStart = 0x01,
  kStop = 0x02,
  kEnterPreOperational = 0x80,
  kResetNode = 0x81,
  kResetCommunication = 0x82,
};

// The state a heartbeat reports (CiA 301, 7.2.8.3.2); 0x00 is the boot-up message.
enum class NmtState : std::uint8_t {
  kBootUp = 0x00,
  kStopped = 0x04,
  kOperational = 0x05,
  kPreOperational = 0x7F,
};
[[nodiscard]] std::string_view to_string(NmtState state);
[[nodiscard]] std::optional<NmtState> nmt_state_from(std::uint8_t byte);

// SDO command specifiers, the top three bits of byte 0 (CiA 301, 7.2.4.3).
namespace sdo {
inline constexpr std::uint8_t kClientDownloadSegment = 0;   // ccs 0
inline constexpr std::uint8_t kClientInitiateDownload = 1;  // ccs 1
inline constexpr std::uint8_t kClientInitiateUpload = 2;    // ccs 2
inline constexpr std::uint8_t kClientUploadSegment = 3;     // ccs 3
inline constexpr std::uint8_t kAbort = 4;                   // cs 4, either side
inline constexpr std::uint8_t kServerUploadSegment = 0;     // scs 0
inline constexpr std::uint8_t kServerDownloadSegment = 1;   // scs 1
inline constexpr std::uint8_t kServerInitiateUpload = 2;    // scs 2
inline constexpr std::uint8_t kServerInitiateDownload = 3;  // scs 3

[[nodiscard]] constexpr std::uint8_t specifier(std::uint8_t byte0) {
  return byte0 >> 5U;
}

// SDO abort codes (CiA 301, 7.2.4.3.17), the ones abcd and its emulator use or report.
enum class Abort : std::uint32_t {
  kToggleBit = 0x05030000,
  kTimeout = 0x05040000,
  kUnknownCommand = 0x05040001,
  kOutOfMemory = 0x05040005,
  kUnsupportedAccess = 0x06010000,
  kWriteOnly = 0x06010001,
  kReadOnly = 0x06010002,
  kNoObject = 0x06020000,
  kCannotMap = 0x06040041,
  kPdoTooLong = 0x06040042,
  kIncompatible = 0x06040043,
  kHardware = 0x06060000,
  kLengthMismatch = 0x06070010,
  kTooLong = 0x06070012,
  kTooShort = 0x06070013,
  kNoSubindex = 0x06090011,
  kInvalidValue = 0x06090030,
  kValueTooHigh = 0x06090031,
  kValueTooLow = 0x06090032,
  kGeneral = 0x08000000,
  kCannotStore = 0x08000020,
  kDeviceState = 0x08000022,
};
// CiA 301's words for the code; "unknown abort code" for one it does not list.
[[nodiscard]] std::string_view describe(std::uint32_t abort_code);
}  // namespace sdo

// EMCY error codes (CiA 301, 7.2.7.1 table 21; CiA 401) that the device raises.
namespace emcy {
inline constexpr std::uint16_t kErrorReset = 0x0000;  // error reset or no error
inline constexpr std::uint16_t kGeneric = 0x1000;
inline constexpr std::uint16_t kPdoLength = 0x8210;  // PDO not processed: length error
inline constexpr std::uint16_t kPdoLengthExceeded = 0x8220;
inline constexpr std::uint16_t kRpdoTimeout = 0x8250;    // RPDO deadline elapsed
inline constexpr std::uint16_t kHeartbeatLoss = 0x8130;  // life guard or heartbeat error
inline constexpr std::uint16_t kCanOverrun = 0x8110;
inline constexpr std::uint16_t kCanPassive = 0x8120;
inline constexpr std::uint16_t kBusOffRecovered = 0x8140;
// CiA 301's words for the code's class (e.g. "communication: PDO length"), or its hex.
[[nodiscard]] std::string_view describe(std::uint16_t error_code);
}  // namespace emcy

}  // namespace abcd::protocol
