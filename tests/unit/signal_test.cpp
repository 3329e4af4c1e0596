#include "abcd/can/signal.hpp"

#include <gtest/gtest.h>

#include <random>

#include "abcd/can/layout.hpp"

namespace abcd::can {
namespace {

TEST(Signal, PumpSetpointIsLittleEndianMillivolts) {
  const Signal s = layout::pump_setpoint(1);
  EXPECT_EQ(s.id, 0x301U);
  std::array<std::uint8_t, 2> data{};
  EXPECT_EQ(encode(s, 10.0, data), 10000);
  EXPECT_EQ(data[0], 0x10);  // 10000 = 0x2710
  EXPECT_EQ(data[1], 0x27);
  EXPECT_DOUBLE_EQ(*decode(s, data), 10.0);
}

TEST(Signal, SwitchBitsOfTpdo1) {
  const std::array<std::uint8_t, 1> data{0b10};
  EXPECT_EQ(layout::lower_switch(1).id, 0x181U);
  EXPECT_DOUBLE_EQ(*decode(layout::lower_switch(1), data), 0.0);
  EXPECT_DOUBLE_EQ(*decode(layout::upper_switch(1), data), 1.0);
}

TEST(Signal, EncodingClampsToTheSignalRange) {
  Signal s = layout::pump_setpoint(1);
  s.max = 10.0;
  std::array<std::uint8_t, 2> data{};
  EXPECT_EQ(encode(s, 12.5, data), 10000);
  EXPECT_EQ(encode(s, -3.0, data), 0);
  EXPECT_EQ(encode(s, std::nan(""), data), 0);
}

TEST(Signal, DecodingRejectsFramesThatAreTooShort) {
  const std::array<std::uint8_t, 1> data{0xFF};
  EXPECT_FALSE(decode(layout::pump_setpoint(1), data).has_value());
  EXPECT_FALSE(decode(layout::lower_switch(1), std::span<const std::uint8_t>{}).has_value());
  std::array<std::uint8_t, 1> out{};
  EXPECT_THROW(encode(layout::pump_setpoint(1), 1.0, out), std::invalid_argument);
}

TEST(Signal, MotorolaFollowsTheDbcSawtooth) {
  // A 12-bit big-endian signal with DBC start bit 7: byte 0 holds the top 8 bits, the high
  // nibble of byte 1 the low 4 bits.
  Signal s;
  s.name = "m";
  s.order = ByteOrder::kMotorola;
  s.start_bit = 7;
  s.length = 12;
  s.max = 4095;
  std::array<std::uint8_t, 2> data{};
  encode(s, 0xABC, data);
  EXPECT_EQ(data[0], 0xAB);
  EXPECT_EQ(data[1], 0xC0);
  EXPECT_EQ(s.bytes_needed(), 2U);
}

TEST(Signal, SignedValuesAreSignExtended) {
  Signal s;
  s.name = "t";
  s.start_bit = 4;
  s.length = 8;
  s.is_signed = true;
  s.min = -128;
  s.max = 127;
  std::array<std::uint8_t, 2> data{};
  encode(s, -5, data);
  EXPECT_EQ(*decode_raw(s, data), -5);
}

TEST(Signal, EncodeLeavesOtherBitsAlone) {
  std::array<std::uint8_t, 1> data{0xFF};
  encode(layout::lower_switch(1), 0.0, data);
  EXPECT_EQ(data[0], 0xFE);
}

TEST(Signal, ValidationNamesTheProblem) {
  Signal s;
  s.name = "x";
  s.length = 0;
  EXPECT_THROW(s.validate(), std::invalid_argument);
  s.length = 8;
  s.start_bit = 510;
  EXPECT_THROW(s.validate(), std::invalid_argument);
  s.start_bit = 0;
  s.id = 0x800;
  EXPECT_THROW(s.validate(), std::invalid_argument);
  EXPECT_THROW((void)layout::pump_setpoint(128), std::invalid_argument);
}

// The DBC's Intel order bit by bit, against the codec's word at a time: bit i of the value is
// bit (start + i) of the payload, payload bit n being bit n % 8 of byte n / 8.
TEST(Signal, IntelSignalsAreTheDbcsBitsAtAnyOffsetAndLength) {
  std::mt19937_64 random(2026);
  for (int i = 0; i < 20000; ++i) {
    Signal s;
    s.name = "p";
    s.length = 1 + static_cast<unsigned>(random() % 64);
    s.start_bit = static_cast<unsigned>(random() % (129 - s.length));
    s.min = -1e30;
    s.max = 1e30;
    std::array<std::uint8_t, 16> data{};
    for (auto& b : data) b = static_cast<std::uint8_t>(random());
    std::uint64_t expected = 0;
    for (unsigned bit = 0; bit < s.length; ++bit) {
      const unsigned n = s.start_bit + bit;
      expected |= static_cast<std::uint64_t>((data[n / 8] >> (n % 8)) & 1U) << bit;
    }
    ASSERT_EQ(s.bytes_needed(), (s.start_bit + s.length - 1) / 8 + 1);
    ASSERT_EQ(decode_raw(s, data), static_cast<std::int64_t>(expected))
        << "start " << s.start_bit << " length " << s.length;
    // Written back bit by bit: a value's bits land there, and no other bit moves.
    const std::uint64_t value = random() & (s.length == 64 ? ~0ULL : (1ULL << s.length) - 1);
    auto written = data;
    if (s.length <= 52) {
      (void)encode(s, static_cast<double>(value), written);
      for (unsigned n = 0; n < 128; ++n) {
        const bool inside = n >= s.start_bit && n < s.start_bit + s.length;
        const unsigned got = (written[n / 8] >> (n % 8)) & 1U;
        const unsigned want =
            inside ? (value >> (n - s.start_bit)) & 1U : (data[n / 8] >> (n % 8)) & 1U;
        ASSERT_EQ(got, want) << "bit " << n << ", start " << s.start_bit << " length " << s.length;
      }
    }
  }
}

// Property: any signal that fits round-trips any raw value it can hold, in both byte orders,
// without touching the bits outside it.
TEST(Signal, RandomSignalsRoundTripInBothByteOrders) {
  std::mt19937_64 random(2024);
  int checked = 0;
  while (checked < 20000) {
    Signal s;
    s.name = "p";
    s.order = random() % 2 == 0 ? ByteOrder::kIntel : ByteOrder::kMotorola;
    s.length = 1 + static_cast<unsigned>(random() % 64);
    s.start_bit = static_cast<unsigned>(random() % 64);
    s.is_signed = s.length > 1 && random() % 2 == 0;
    s.factor = 1.0;
    s.min = -1e30;
    s.max = 1e30;
    try {
      s.validate();
    } catch (const std::invalid_argument&) {
      continue;
    }
    if (s.bytes_needed() > 8) continue;
    std::array<std::uint8_t, 8> data{};
    for (auto& b : data) b = static_cast<std::uint8_t>(random());
    const auto before = data;
    std::uint64_t bits = random();
    if (s.length < 64) bits &= (std::uint64_t{1} << s.length) - 1;
    std::int64_t raw = static_cast<std::int64_t>(bits);
    if (s.is_signed && s.length < 64 && ((bits >> (s.length - 1)) & 1U) != 0) {
      raw = static_cast<std::int64_t>(bits | (~std::uint64_t{0} << s.length));
    }
    if (s.length > 52) {  // stay exact in a double, and inside the signal's raw range
      const auto magnitude = static_cast<std::int64_t>(random() % (std::uint64_t{1} << 51));
      raw = s.is_signed && random() % 2 == 0 ? -magnitude : magnitude;
    }
    encode(s, static_cast<double>(raw), data);
    ASSERT_EQ(decode_raw(s, data), raw) << "start " << s.start_bit << " length " << s.length;
    // Encoding the decoded original bits back restores the original frame.
    Signal wide = s;
    auto restored = data;
    encode(wide, static_cast<double>(*decode_raw(s, before)), restored);
    if (s.length <= 52) {
      ASSERT_EQ(restored, before);
    }
    ++checked;
  }
}

}  // namespace
}  // namespace abcd::can
