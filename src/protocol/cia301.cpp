#include "abcd/protocol/cia301.hpp"

namespace abcd::protocol {

std::string_view to_string(NmtState state) {
  switch (state) {
    case NmtState::kBootUp:
      return "boot-up";
    case NmtState::kStopped:
      return "stopped";
    case NmtState::kOperational:
      return "operational";
    case NmtState::kPreOperational:
      return "pre-operational";
  }
  return "unknown";
}

std::optional<NmtState> nmt_state_from(std::uint8_t byte) {
  // Bit 7 is the toggle bit of node guarding, which a heartbeat sends as 0.
  const auto state = static_cast<NmtState>(byte & 0x7FU);
  switch (state) {
    case NmtState::kBootUp:
    case NmtState::kStopped:
    case NmtState::kOperational:
    case NmtState::kPreOperational:
      return state;
  }
  return std::nullopt;
}

namespace sdo {

std::string_view describe(std::uint32_t abort_code) {
  switch (static_cast<Abort>(abort_code)) {
    case Abort::kToggleBit:
      return "toggle bit not alternated";
    case Abort::kTimeout:
      return "SDO protocol timed out";
    case Abort::kUnknownCommand:
      return "client/server command specifier not valid or unknown";
    case Abort::kOutOfMemory:
      return "out of memory";
    case Abort::kUnsupportedAccess:
      return "unsupported access to an object";
    case Abort::kWriteOnly:
      return "attempt to read a write only object";
    case Abort::kReadOnly:
      return "attempt to write a read only object";
    case Abort::kNoObject:
      return "object does not exist in the object dictionary";
    case Abort::kCannotMap:
      return "object cannot be mapped to the PDO";
    case Abort::kPdoTooLong:
      return "the number and length of the objects to be mapped would exceed PDO length";
    case Abort::kIncompatible:
      return "general parameter incompatibility";
    case Abort::kHardware:
      return "access failed due to a hardware error";
    case Abort::kLengthMismatch:
      return "data type does not match, length of service parameter does not match";
    case Abort::kTooLong:
      return "data type does not match, length of service parameter too high";
    case Abort::kTooShort:
      return "data type does not match, length of service parameter too low";
    case Abort::kNoSubindex:
      return "sub-index does not exist";
    case Abort::kInvalidValue:
      return "invalid value for parameter";
    case Abort::kValueTooHigh:
      return "value of parameter written too high";
    case Abort::kValueTooLow:
      return "value of parameter written too low";
    case Abort::kGeneral:
      return "general error";
    case Abort::kCannotStore:
      return "data cannot be transferred or stored to the application";
    case Abort::kDeviceState:
      return "data cannot be transferred or stored because of the present device state";
  }
  return "unknown abort code";
}

}  // namespace sdo

namespace emcy {

std::string_view describe(std::uint16_t code) {
  switch (code) {
    case kErrorReset:
      return "error reset or no error";
    case kPdoLength:
      return "PDO not processed due to length error";
    case kPdoLengthExceeded:
      return "PDO length exceeded";
    case kRpdoTimeout:
      return "RPDO timeout";
    case kHeartbeatLoss:
      return "life guard error or heartbeat error";
    case kCanOverrun:
      return "CAN overrun (objects lost)";
    case kCanPassive:
      return "CAN in error passive mode";
    case kBusOffRecovered:
      return "recovered from bus off";
    default:
      break;
  }
  switch (code & 0xF000U) {
    case 0x1000:
      return "generic error";
    case 0x2000:
      return "current";
    case 0x3000:
      return "voltage";
    case 0x4000:
      return "temperature";
    case 0x5000:
      return "device hardware";
    case 0x6000:
      return "device software";
    case 0x7000:
      return "additional modules";
    case 0x8000:
      return "monitoring (communication)";
    case 0x9000:
      return "external error";
    case 0xF000:
      return "additional functions";
    default:
      return "device specific";
  }
}

}  // namespace emcy
}  // namespace abcd::protocol
