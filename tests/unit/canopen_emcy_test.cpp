#include "abcd/canopen/emcy.hpp"

#include <gtest/gtest.h>

#include "canopen_frames.hpp"

namespace abcd::canopen {
namespace {

using testing::frame;

TEST(Emcy, DecodesCodeRegisterAndManufacturerBytes) {
  const std::optional<Emcy> emcy =
      decode_emcy(frame(0x085, {0x50, 0x82, 0x11, 0x00, 0x00, 0x00, 0x00, 0x00}));
  ASSERT_TRUE(emcy.has_value());
  EXPECT_EQ(emcy->node, 5);
  EXPECT_EQ(emcy->error_code, 0x8250);
  EXPECT_EQ(emcy->error_register, 0x11);
  EXPECT_FALSE(emcy->is_reset());
  EXPECT_EQ(emcy->describe(),
            "EMCY 0x8250 RPDO timeout, error register 0x11, manufacturer 00 00 00 00 00");

  const std::optional<Emcy> length =
      decode_emcy(frame(0x0FF, {0x10, 0x82, 0x11, 0x01, 0x02, 0x03, 0xA4, 0xFF}));
  ASSERT_TRUE(length.has_value());
  EXPECT_EQ(length->node, 127);
  EXPECT_EQ(length->manufacturer, (std::array<std::uint8_t, 5>{0x01, 0x02, 0x03, 0xA4, 0xFF}));
  EXPECT_EQ(length->describe(),
            "EMCY 0x8210 PDO not processed due to length error, error register 0x11, "
            "manufacturer 01 02 03 A4 FF");
}

TEST(Emcy, RecognisesTheErrorReset) {
  const std::optional<Emcy> emcy = decode_emcy(frame(0x085, {0, 0, 0, 0, 0, 0, 0, 0}));
  ASSERT_TRUE(emcy.has_value());
  EXPECT_TRUE(emcy->is_reset());
  EXPECT_EQ(emcy->describe(),
            "EMCY 0x0000 error reset or no error, error register 0x00, manufacturer 00 00 00 00 "
            "00");
}

TEST(Emcy, AnUnlistedCodeIsNamedByItsClass) {
  const std::optional<Emcy> emcy = decode_emcy(frame(0x085, {0x10, 0x42, 0x09, 0, 0, 0, 0, 0}));
  ASSERT_TRUE(emcy.has_value());
  EXPECT_EQ(emcy->describe(),
            "EMCY 0x4210 temperature, error register 0x09, manufacturer 00 00 00 00 00");
}

TEST(Emcy, RejectsShortEmcysAndFramesThatAreNoEmcy) {
  const can::Frame short_emcy = frame(0x085, {0x50, 0x82, 0x11});
  EXPECT_FALSE(decode_emcy(short_emcy).has_value());
  EXPECT_EQ(emcy_problem(short_emcy), "EMCY of node 5 has 3 bytes, not 8");
  EXPECT_FALSE(decode_emcy(frame(0x085, {})).has_value());
  can::Frame remote = frame(0x085, {});
  remote.remote = true;
  EXPECT_EQ(emcy_problem(remote), "EMCY of node 5 is a remote frame");

  EXPECT_FALSE(decode_emcy(frame(0x080, {0, 0, 0, 0, 0, 0, 0, 0})).has_value());  // SYNC
  EXPECT_EQ(emcy_problem(frame(0x080, {})), "");
  EXPECT_FALSE(decode_emcy(frame(0x185, {0, 0, 0, 0, 0, 0, 0, 0})).has_value());
  can::Frame extended = frame(0x085, {0, 0, 0, 0, 0, 0, 0, 0});
  extended.extended = true;
  EXPECT_FALSE(decode_emcy(extended).has_value());
}

}  // namespace
}  // namespace abcd::canopen
