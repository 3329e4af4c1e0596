#include "abcd/canopen/configuration.hpp"

#include <gtest/gtest.h>

#include <stdexcept>

namespace abcd::canopen {
namespace {

using Bytes = std::vector<std::uint8_t>;

TEST(Cia401Configuration, ALoopsNumbersBecomeTheWritesOfCia301And401) {
  Cia401Setup setup;
  setup.switch_cycle = 0.1;
  setup.rpdo_deadline = 0.5;
  setup.analog_faults = {{1, 0}, {2, -1200}};
  setup.heartbeat = 0.2;
  const std::vector<ObjectWrite> list = cia401_configuration(setup);
  ASSERT_EQ(list.size(), 9U);
  auto expect = [&](std::size_t i, std::uint16_t index, std::uint8_t sub, const Bytes& value) {
    SCOPED_TRACE(list[i].describe());
    EXPECT_EQ(list[i].index, index);
    EXPECT_EQ(list[i].subindex, sub);
    EXPECT_EQ(list[i].value, value);
  };
  expect(0, 0x1800, 2, {0xFF});
  expect(1, 0x1800, 5, {0x64, 0x00});
  expect(2, 0x1401, 5, {0xF4, 0x01});
  expect(3, 0x1029, 1, {0x00});
  expect(4, 0x6443, 1, {0x01});
  expect(5, 0x6444, 1, {0x00, 0x00, 0x00, 0x00});
  expect(6, 0x6443, 2, {0x01});
  expect(7, 0x6444, 2, {0x50, 0xFB, 0xFF, 0xFF});
  expect(8, 0x1017, 0, {0xC8, 0x00});
  EXPECT_EQ(list[1].describe(), "0x1800 sub 5 = 100 (u16): TPDO1 event timer, ms");
  EXPECT_EQ(list[7].describe(), "0x6444 sub 2 = -1200 (i32): analog output 2 error value");
  for (const ObjectWrite& write : list) EXPECT_NE(write.index, 0x1010);
}

TEST(Cia401Configuration, OtherPdosExtraWritesAndStoreOnlyWhenAsked) {
  Cia401Setup setup;
  setup.tpdo = 2;
  setup.rpdo = 1;
  setup.communication_error.reset();
  setup.extra = {ObjectWrite::u32(0x2100, 3, 0xDEADBEEF, "vendor filter")};
  setup.store = true;
  const std::vector<ObjectWrite> list = cia401_configuration(setup);
  ASSERT_EQ(list.size(), 5U);
  EXPECT_EQ(list[0].index, 0x1801);
  EXPECT_EQ(list[2].index, 0x1400);
  EXPECT_EQ(list[3].value, (Bytes{0xEF, 0xBE, 0xAD, 0xDE}));
  EXPECT_EQ(list[4].index, 0x1010);
  EXPECT_EQ(list[4].subindex, 1);
  EXPECT_EQ(list[4].value, (Bytes{'s', 'a', 'v', 'e'}));
}

TEST(Cia401Configuration, RejectsTimesAndNumbersOutOfTheirRanges) {
  Cia401Setup setup;
  setup.switch_cycle = 0.0;
  EXPECT_THROW((void)cia401_configuration(setup), std::invalid_argument);
  setup.switch_cycle = 70.0;
  EXPECT_THROW((void)cia401_configuration(setup), std::invalid_argument);
  setup = Cia401Setup{};
  setup.rpdo_deadline = 0.0;  // no deadline monitoring
  EXPECT_EQ(cia401_configuration(setup)[2].value, (Bytes{0x00, 0x00}));
  setup.communication_error = 3;
  EXPECT_THROW((void)cia401_configuration(setup), std::invalid_argument);
  setup = Cia401Setup{};
  setup.analog_faults = {{0, 0}};
  EXPECT_THROW((void)cia401_configuration(setup), std::invalid_argument);
  setup = Cia401Setup{};
  setup.rpdo = 0;
  EXPECT_THROW((void)cia401_configuration(setup), std::invalid_argument);
}

TEST(ObjectWrite, ReadsItsValueBackAsItsType) {
  EXPECT_EQ(ObjectWrite::u8(0x1029, 1, 2, "").number(), 2);
  EXPECT_EQ(ObjectWrite::u16(0x1017, 0, 65535, "").number(), 65535);
  EXPECT_EQ(ObjectWrite::u32(0x1010, 1, 0x65766173, "").number(), 0x65766173);
  EXPECT_EQ(ObjectWrite::i32(0x6444, 1, -1, "").number(), -1);
  const ObjectWrite raw{0x2000, 1, ObjectType::kBytes, {1, 2, 3}, ""};
  EXPECT_FALSE(raw.number().has_value());
  EXPECT_EQ(raw.describe(), "0x2000 sub 1 = 01 02 03 (bytes)");
}

}  // namespace
}  // namespace abcd::canopen
