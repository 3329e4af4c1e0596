// libFuzzer target: the DBC signal codec on arbitrary signals and frames. It must never
// crash, decode only what fits, and re-encoding a decoded raw value must restore the bits.
#include <array>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>

#include "abcd/can/signal.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 4) return 0;
  abcd::can::Signal s;
  s.name = "fuzz";
  s.start_bit = data[0] % 64U + (data[3] & 0x40U ? 64U : 0U);
  s.length = data[1] % 64U + 1U;
  s.order = (data[2] & 1U) != 0 ? abcd::can::ByteOrder::kMotorola : abcd::can::ByteOrder::kIntel;
  s.is_signed = (data[2] & 2U) != 0 && s.length > 1;
  s.factor = 1.0;
  s.min = -1e300;
  s.max = 1e300;
  try {
    s.validate();
  } catch (const std::invalid_argument&) {
    return 0;
  }
  const std::size_t length = std::min<std::size_t>(size - 4, 64);
  std::array<std::uint8_t, 64> frame{};
  for (std::size_t i = 0; i < length; ++i) frame[i] = data[4 + i];
  const std::span<const std::uint8_t> payload(frame.data(), length);
  const auto raw = abcd::can::decode_raw(s, payload);
  if (length < s.bytes_needed()) {
    if (raw) std::abort();  // decoded a frame too short for the signal
    return 0;
  }
  if (!raw) std::abort();
  if (s.length <= 52) {  // exact in a double
    auto copy = frame;
    abcd::can::encode(s, static_cast<double>(*raw), std::span<std::uint8_t>(copy.data(), length));
    if (copy != frame) std::abort();
  }
  return 0;
}
