// A CAN or CAN FD frame as abcd handles it, independent of the socket API.
#pragma once

#include <array>
#include <cstdint>
#include <span>

namespace abcd::can {

inline constexpr std::uint32_t kMaxStandardId = 0x7FF;
inline constexpr std::uint32_t kMaxExtendedId = 0x1FFFFFFF;

struct Frame {
  std::uint32_t id = 0;
  bool extended = false;
  bool fd = false;      // CAN FD: up to 64 data bytes
  bool remote = false;  // classic CAN remote request
  std::uint8_t length = 0;
  std::array<std::uint8_t, 64> data{};

  [[nodiscard]] std::span<const std::uint8_t> payload() const { return {data.data(), length}; }
  [[nodiscard]] std::span<std::uint8_t> payload() { return {data.data(), length}; }
};

}  // namespace abcd::can
