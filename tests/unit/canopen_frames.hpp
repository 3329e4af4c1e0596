// Frames written as their bytes, for the CANopen unit tests.
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <initializer_list>
#include <ostream>
#include <vector>

#include "abcd/can/frame.hpp"

namespace abcd::canopen::testing {

using Bytes = std::vector<std::uint8_t>;

inline can::Frame frame(std::uint32_t id, std::initializer_list<std::uint8_t> data) {
  can::Frame f;
  f.id = id;
  f.length = static_cast<std::uint8_t>(data.size());
  std::copy(data.begin(), data.end(), f.data.begin());
  return f;
}

inline Bytes bytes(const can::Frame& f) {
  return {f.data.begin(), f.data.begin() + f.length};
}

// A frame as {identifier, data...}, so that a sequence of frames compares in one EXPECT.
struct Wire {
  std::uint32_t id = 0;
  Bytes data;
  friend bool operator==(const Wire&, const Wire&) = default;
};

inline std::vector<Wire> wire(const std::vector<can::Frame>& frames) {
  std::vector<Wire> out;
  out.reserve(frames.size());
  for (const can::Frame& f : frames) out.push_back({f.id, bytes(f)});
  return out;
}

inline void PrintTo(const Wire& w, std::ostream* os) {
  char buffer[8];
  (void)std::snprintf(buffer, sizeof buffer, "%03X#", static_cast<unsigned>(w.id));
  *os << buffer;
  for (const std::uint8_t b : w.data) {
    (void)std::snprintf(buffer, sizeof buffer, "%02X", b);
    *os << buffer;
  }
}

}  // namespace abcd::canopen::testing
