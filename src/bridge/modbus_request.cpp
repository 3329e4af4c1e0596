#include "abcd/bridge/modbus_request.hpp"

namespace abcd::bridge::modbus {

std::vector<RegisterWrite> writes_of(std::span<const std::uint8_t> request, int header_length,
                                     int holding_registers) {
  std::vector<RegisterWrite> out;
  const int length = static_cast<int>(request.size());
  const auto at = [&](int i) {
    const int index = header_length + i;
    return index < length ? static_cast<int>(request[static_cast<std::size_t>(index)]) : 0;
  };
  const auto word = [&](int i) { return static_cast<std::uint16_t>((at(i) << 8) | at(i + 1)); };
  if (length < header_length + 5) return out;
  const int function = at(0);
  const int start = word(1);
  if (function == kWriteSingleRegister) {
    if (start < holding_registers) out.emplace_back(start, word(3));
    return out;
  }
  if (function != kWriteMultipleRegisters || length < header_length + 6) return out;
  const int count = word(3);
  const bool carried_out = count >= 1 && count <= kMostRegistersPerWrite && at(5) == 2 * count &&
                           start + count <= holding_registers &&
                           length >= header_length + 6 + 2 * count;
  if (!carried_out) return out;
  for (int k = 0; k < count; ++k) {
    out.emplace_back(static_cast<std::uint16_t>(start + k), word(6 + 2 * k));
  }
  return out;
}

}  // namespace abcd::bridge::modbus
