// A frame as one line of `candump -L` output, for the DBC tests' logs that canmatrix decodes.
#pragma once

#include <array>
#include <cstdio>
#include <string>

#include "abcd/can/frame.hpp"

namespace abcd::testing {

// `t` seconds after 1e9 s (a time that reads as a real one), on vcan0.
inline std::string candump_line(double t, const can::Frame& f) {
  std::array<char, 64> head{};
  (void)std::snprintf(head.data(), head.size(), "(%.6f) vcan0 %0*X#", 1e9 + t, f.extended ? 8 : 3,
                      f.id);
  std::string line = head.data();
  for (std::size_t i = 0; i < f.length; ++i) {
    std::array<char, 3> byte{};
    (void)std::snprintf(byte.data(), byte.size(), "%02X", f.data[i]);
    line += byte.data();
  }
  return line;
}

}  // namespace abcd::testing
