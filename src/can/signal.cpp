#include "abcd/can/signal.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace abcd::can {
namespace {

// Bit positions of the signal from its least significant bit upwards.
template <typename Visit>
void for_each_bit(const Signal& s, Visit visit) {
  if (s.order == ByteOrder::kIntel) {
    for (unsigned i = 0; i < s.length; ++i) visit(i, s.start_bit + i);
    return;
  }
  // Motorola: walk from the most significant bit down the sawtooth.
  unsigned position = s.start_bit;
  for (unsigned i = 0; i < s.length; ++i) {
    visit(s.length - 1 - i, position);
    position = position % 8 == 0 ? position + 15 : position - 1;
  }
}

// An Intel signal within one 64-bit word of the payload: read and written a word at a time,
// not bit by bit (the pump's and the switches' signals, on every frame).
bool in_one_word(const Signal& s) {
  return s.order == ByteOrder::kIntel && s.start_bit % 8 + s.length <= 64;
}

std::uint64_t low_bits(unsigned length) {
  return length >= 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << length) - 1;
}

std::uint64_t load_word(const Signal& s, std::span<const std::uint8_t> data) {
  std::uint64_t word = 0;
  for (std::size_t b = s.bytes_needed(); b-- > s.start_bit / 8;) {
    word = word << 8 | data[b];
  }
  return word;
}

std::int64_t raw_minimum(const Signal& s) {
  if (!s.is_signed) return 0;
  return s.length == 64 ? INT64_MIN : -(std::int64_t{1} << (s.length - 1));
}

std::int64_t raw_maximum(const Signal& s) {
  if (s.length == 64) return INT64_MAX;
  return s.is_signed ? (std::int64_t{1} << (s.length - 1)) - 1
                     : static_cast<std::int64_t>((std::uint64_t{1} << s.length) - 1);
}

}  // namespace

void Signal::validate() const {
  if (length == 0 || length > 64) throw std::invalid_argument(name + ": length must be 1..64");
  if (!(factor != 0.0) || !std::isfinite(factor)) {
    throw std::invalid_argument(name + ": factor must be a non-zero number");
  }
  if (!(min <= max)) throw std::invalid_argument(name + ": min must not exceed max");
  if (id > (extended ? kMaxExtendedId : kMaxStandardId)) {
    throw std::invalid_argument(name + ": id does not fit a " +
                                std::string(extended ? "29" : "11") + "-bit identifier");
  }
  bool fits = true;
  for_each_bit(*this, [&](unsigned, unsigned position) { fits = fits && position < 512; });
  if (start_bit >= 512 || !fits) throw std::invalid_argument(name + ": does not fit 64 bytes");
}

std::size_t Signal::bytes_needed() const {
  if (order == ByteOrder::kIntel) return (start_bit + std::max(length, 1U) - 1) / 8 + 1;
  unsigned highest = 0;
  for_each_bit(*this, [&](unsigned, unsigned position) { highest = std::max(highest, position); });
  return highest / 8 + 1;
}

std::optional<std::int64_t> decode_raw(const Signal& signal, std::span<const std::uint8_t> data) {
  if (signal.length == 0 || signal.length > 64) return std::nullopt;
  if (data.size() < signal.bytes_needed()) return std::nullopt;
  std::uint64_t raw = 0;
  if (in_one_word(signal)) {
    raw = load_word(signal, data) >> (signal.start_bit % 8) & low_bits(signal.length);
  } else {
    for_each_bit(signal, [&](unsigned bit, unsigned position) {
      if (((static_cast<unsigned>(data[position / 8]) >> (position % 8)) & 1U) != 0) {
        raw |= std::uint64_t{1} << bit;
      }
    });
  }
  if (signal.is_signed && signal.length < 64 && ((raw >> (signal.length - 1)) & 1U) != 0) {
    raw |= ~std::uint64_t{0} << signal.length;
  }
  return static_cast<std::int64_t>(raw);
}

std::optional<double> decode(const Signal& signal, std::span<const std::uint8_t> data) {
  const auto raw = decode_raw(signal, data);
  if (!raw) return std::nullopt;
  return static_cast<double>(*raw) * signal.factor + signal.offset;
}

std::int64_t encode(const Signal& signal, double value, std::span<std::uint8_t> data) {
  if (signal.length == 0 || signal.length > 64) {
    throw std::invalid_argument(signal.name + ": length must be 1..64");
  }
  if (data.size() < signal.bytes_needed()) {
    throw std::invalid_argument(signal.name + ": frame too short for the signal");
  }
  const double physical =
      std::isfinite(value) ? std::clamp(value, signal.min, signal.max) : signal.min;
  const double steps = std::round((physical - signal.offset) / signal.factor);
  const auto lo = static_cast<double>(raw_minimum(signal));
  const auto hi = static_cast<double>(raw_maximum(signal));
  // Doubles near ±2^63 round up past the integer range: stay strictly inside it.
  std::int64_t raw = 0;
  if (steps <= lo) {
    raw = raw_minimum(signal);
  } else if (steps >= hi) {
    raw = raw_maximum(signal);
  } else {
    raw = static_cast<std::int64_t>(steps);
  }
  const auto bits = static_cast<std::uint64_t>(raw);
  if (in_one_word(signal)) {
    const unsigned shift = signal.start_bit % 8;
    const std::uint64_t mask = low_bits(signal.length) << shift;
    std::uint64_t word = load_word(signal, data);
    word = (word & ~mask) | (bits << shift & mask);
    for (std::size_t b = signal.start_bit / 8, end = signal.bytes_needed(); b < end; ++b) {
      data[b] = static_cast<std::uint8_t>(word);
      word >>= 8;
    }
    return raw;
  }
  for_each_bit(signal, [&](unsigned bit, unsigned position) {
    const auto mask = static_cast<std::uint8_t>(1U << (position % 8));
    auto& byte = data[position / 8];
    byte = ((bits >> bit) & 1U) != 0 ? static_cast<std::uint8_t>(byte | mask)
                                     : static_cast<std::uint8_t>(byte & ~mask);
  });
  return raw;
}

}  // namespace abcd::can
