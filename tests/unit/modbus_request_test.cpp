// The holding registers a Modbus TCP request writes, read before libmodbus answers it: only
// functions 6 and 16 in the forms libmodbus carries out, every register they name.
#include "abcd/bridge/modbus_request.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <vector>

namespace abcd::bridge::modbus {
namespace {

constexpr int kTcpHeader = 7;  // MBAP: transaction, protocol, length, unit
constexpr int kRegisters = 80;

// A TCP request: its MBAP header (unit 1), then `pdu`.
std::vector<std::uint8_t> request(const std::vector<std::uint8_t>& pdu) {
  std::vector<std::uint8_t> bytes(kTcpHeader + pdu.size());
  bytes[1] = 1;                                          // transaction
  bytes[5] = static_cast<std::uint8_t>(pdu.size() + 1);  // length, the unit's byte included
  bytes[6] = 1;                                          // unit
  std::copy(pdu.begin(), pdu.end(), bytes.begin() + kTcpHeader);
  return bytes;
}

std::vector<RegisterWrite> writes(const std::vector<std::uint8_t>& bytes) {
  return writes_of(bytes, kTcpHeader, kRegisters);
}

TEST(ModbusRequest, ASingleRegisterWriteNamesItsRegisterAndValue) {
  EXPECT_EQ(writes(request({0x06, 0x00, 0x10, 0x00, 0x03})), (std::vector<RegisterWrite>{{16, 3}}));
}

TEST(ModbusRequest, AMultipleRegisterWriteNamesEveryRegisterInOrder) {
  EXPECT_EQ(writes(request({0x10, 0x00, 0x10, 0x00, 0x02, 0x04, 0x00, 0x02, 0x13, 0x88})),
            (std::vector<RegisterWrite>{{16, 2}, {17, 5000}}));
}

TEST(ModbusRequest, ReadsAndTruncatedRequestsWriteNothing) {
  EXPECT_TRUE(writes(request({0x04, 0x00, 0x00, 0x00, 0x10})).empty());
  EXPECT_TRUE(writes(request({0x06, 0x00, 0x10})).empty());
  EXPECT_TRUE(writes(request({0x10, 0x00, 0x10, 0x00, 0x02, 0x04, 0x00, 0x02})).empty());
}

TEST(ModbusRequest, AWriteLibmodbusWouldRefuseWritesNothing) {
  // Beyond the last register, a byte count that is not twice the count, no register at all.
  EXPECT_TRUE(writes(request({0x06, 0x00, kRegisters, 0x00, 0x01})).empty());
  EXPECT_TRUE(writes(request({0x10, 0x00, 0x4F, 0x00, 0x02, 0x04, 0, 1, 0, 1})).empty());
  EXPECT_TRUE(writes(request({0x10, 0x00, 0x10, 0x00, 0x02, 0x03, 0, 1, 0, 1})).empty());
  EXPECT_TRUE(writes(request({0x10, 0x00, 0x10, 0x00, 0x00, 0x00})).empty());
}

}  // namespace
}  // namespace abcd::bridge::modbus
