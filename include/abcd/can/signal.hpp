// Signals in the DBC sense: where a value sits in a frame and how raw bits map to it.
//
// Start bits follow the DBC file convention, so a signal copies straight from a .dbc line:
// bits are numbered byte·8 + bit-in-byte (bit 0 = least significant bit of byte 0). For
// Intel (little-endian, `@1`) the start bit is the signal's least significant bit and the
// signal grows towards higher bit numbers. For Motorola (big-endian, `@0`) the start bit is
// the signal's most significant bit and the signal continues with the next lower bit of the
// same byte, then bit 7 of the next byte ("sawtooth" numbering).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>

#include "abcd/can/frame.hpp"
#include "abcd/core/enum_names.hpp"

namespace abcd::can {

enum class ByteOrder : std::uint8_t { kIntel, kMotorola };

inline constexpr std::array<EnumName<ByteOrder>, 2> kByteOrderNames{{
    {ByteOrder::kIntel, "intel"},
    {ByteOrder::kMotorola, "motorola"},
}};
constexpr const auto& enum_names(ByteOrder /*tag*/) {
  return kByteOrderNames;
}

struct Signal {
  std::string name;
  std::uint32_t id = 0;
  bool extended = false;
  unsigned start_bit = 0;
  unsigned length = 1;  // 1..64
  ByteOrder order = ByteOrder::kIntel;
  bool is_signed = false;
  double factor = 1.0;
  double offset = 0.0;
  double min = 0.0;
  double max = 1.0;

  // Throws std::invalid_argument when the signal cannot fit a 64-byte frame, its length is
  // 0 or above 64, the factor is 0 or min > max.
  void validate() const;
  // The number of data bytes a frame needs to carry the signal.
  [[nodiscard]] std::size_t bytes_needed() const;
  [[nodiscard]] bool matches(const Frame& frame) const {
    return frame.id == id && frame.extended == extended && !frame.remote;
  }
  friend bool operator==(const Signal&, const Signal&) = default;
};

// The raw bits, sign-extended when the signal is signed.
[[nodiscard]] std::optional<std::int64_t> decode_raw(const Signal& signal,
                                                     std::span<const std::uint8_t> data);
// The physical value raw·factor + offset; empty when the data is too short for the signal.
[[nodiscard]] std::optional<double> decode(const Signal& signal,
                                           std::span<const std::uint8_t> data);
// Writes the value into its bits, leaving the others alone: clamped to [min, max], rounded
// to the nearest raw step, and clamped again to what the raw field can hold. `data` must be
// at least bytes_needed() long (std::invalid_argument otherwise). Returns the raw value.
std::int64_t encode(const Signal& signal, double value, std::span<std::uint8_t> data);

}  // namespace abcd::can
