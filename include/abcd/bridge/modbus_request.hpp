// What a Modbus TCP request writes, read from its bytes before libmodbus answers it, so that
// a refused write can be answered with an exception and write nothing. Pure: no libmodbus.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <utility>
#include <vector>

namespace abcd::bridge::modbus {

inline constexpr int kWriteSingleRegister = 0x06;
inline constexpr int kWriteMultipleRegisters = 0x10;
inline constexpr int kMaskWriteRegister = 0x16;
inline constexpr int kWriteAndReadRegisters = 0x17;
inline constexpr int kMostRegistersPerWrite = 123;  // MODBUS_MAX_WRITE_REGISTERS

// A holding register's address and the value a request writes to it.
using RegisterWrite = std::pair<std::uint16_t, std::uint16_t>;

// The holding registers a request (function 6 or 16) writes, with their values, even a value
// a register already has: writing the same command twice sends it twice. Only a request that
// libmodbus carries out: a count, byte count or range it refuses writes nothing.
// `header_length` is the transport's header before the function code (7 for TCP), and
// `holding_registers` how many the server has.
[[nodiscard]] std::vector<RegisterWrite> writes_of(std::span<const std::uint8_t> request,
                                                   int header_length, int holding_registers);

}  // namespace abcd::bridge::modbus
