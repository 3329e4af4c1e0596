// The hexadecimal spellings the CANopen pieces use in their messages (GCC 12 has no
// std::format).
#pragma once

#include <cstdint>
#include <cstdio>
#include <span>
#include <string>

namespace abcd::canopen::text {

// "0x1017", "0x05040000", "0x11": `digits` hexadecimal digits after 0x.
inline std::string hex(std::uint32_t value, int digits) {
  char buffer[16];
  (void)std::snprintf(buffer, sizeof buffer, "0x%0*X", digits, static_cast<unsigned>(value));
  return buffer;
}

// "00 A1 FF"
inline std::string bytes(std::span<const std::uint8_t> data) {
  std::string out;
  for (const std::uint8_t byte : data) {
    char buffer[4];
    (void)std::snprintf(buffer, sizeof buffer, out.empty() ? "%02X" : " %02X", byte);
    out += buffer;
  }
  return out;
}

// "0x1800 sub 5"
inline std::string object(std::uint16_t index, std::uint8_t subindex) {
  return hex(index, 4) + " sub " + std::to_string(subindex);
}

}  // namespace abcd::canopen::text
