// An EMCY message (CiA 301, 7.2.7.3.1) decoded: the error code, the error register and the
// five manufacturer-specific bytes of an 8-byte frame on 0x080+n.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>

#include "abcd/can/frame.hpp"
#include "abcd/canopen/protocol.hpp"

namespace abcd::canopen {

struct Emcy {
  NodeId node = 0;
  std::uint16_t error_code = 0;
  std::uint8_t error_register = 0;  // 0x1001's value when the node sent it
  std::array<std::uint8_t, 5> manufacturer{};

  // Error code 0x0000: the node's errors are gone (CiA 301's "error reset or no error").
  [[nodiscard]] bool is_reset() const { return error_code == emcy::kErrorReset; }
  // "EMCY 0x8250 RPDO timeout, error register 0x11, manufacturer 00 00 00 00 00"
  [[nodiscard]] std::string describe() const;
  friend bool operator==(const Emcy&, const Emcy&) = default;
};

// The EMCY of a node (1..127) in `frame`; nullopt for any other frame, and for an EMCY of
// fewer than 8 bytes, a remote frame or an extended identifier (see emcy_problem()).
[[nodiscard]] std::optional<Emcy> decode_emcy(const can::Frame& frame);
// Why a frame on an EMCY identifier does not decode ("EMCY of node 5 has 3 bytes, not 8");
// empty when it does, or when the frame is no EMCY at all.
[[nodiscard]] std::string emcy_problem(const can::Frame& frame);

}  // namespace abcd::canopen
