// A CANopen object dictionary (CiA 301, 7.4) as a CiA 401 device holds it: entries by index
// and subindex with a data type, an access, a value and an optional range, read and written
// by bytes as the SDO server sees them, and refused with CiA 301's abort codes.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "abcd/canopen/protocol.hpp"

namespace abcd::canopen {

enum class DataType : std::uint8_t {
  kUnsigned8,
  kUnsigned16,
  kUnsigned32,
  kInteger8,
  kInteger16,
  kInteger32,
  kVisibleString,
};
// Bytes on the bus: the fixed size of a numeric type, 0 for a visible string.
[[nodiscard]] std::size_t size_of(DataType type);

enum class Access : std::uint8_t { kReadOnly, kReadWrite, kWriteOnly, kConst };

struct Entry {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  DataType type = DataType::kUnsigned8;
  Access access = Access::kReadOnly;
  bool pdo_mappable = false;
  std::int64_t value = 0;  // numeric types, sign-extended for the integers
  std::string text;        // visible string
  std::optional<std::int64_t> min;
  std::optional<std::int64_t> max;

  // What an SDO upload or a TPDO carries: little-endian, or the string's bytes.
  [[nodiscard]] std::vector<std::uint8_t> bytes() const;
  [[nodiscard]] std::uint32_t bit_length() const;
};

// The result of a read or write: nullopt when it succeeded.
using AccessResult = std::optional<sdo::Abort>;

class ObjectDictionary {
 public:
  // Asked after the type, access, length and range checks pass and before the value is
  // stored: the device's own rules (a PDO's COB-ID, a signature). Returns the refusal.
  using WriteCheck = std::function<AccessResult(const Entry& entry, std::int64_t value)>;
  // Told after a write through write() stored its value.
  using WriteObserver = std::function<void(const Entry& entry)>;

  void add(Entry entry);
  void add_numeric(std::uint16_t index, std::uint8_t subindex, DataType type, Access access,
                   std::int64_t value, bool pdo_mappable = false,
                   std::optional<std::int64_t> min = std::nullopt,
                   std::optional<std::int64_t> max = std::nullopt);
  void add_string(std::uint16_t index, std::uint8_t subindex, Access access, std::string text);
  void set_write_check(WriteCheck check) { check_ = std::move(check); }
  void set_write_observer(WriteObserver observer) { observer_ = std::move(observer); }

  [[nodiscard]] const std::map<std::pair<std::uint16_t, std::uint8_t>, Entry>& entries() const {
    return entries_;
  }
  [[nodiscard]] const Entry* find(std::uint16_t index, std::uint8_t subindex) const;
  // kNoObject when no entry has the index, kNoSubindex when the index has others.
  [[nodiscard]] AccessResult locate(std::uint16_t index, std::uint8_t subindex) const;

  // An SDO upload: the entry's bytes, or why they cannot be read.
  [[nodiscard]] AccessResult read(std::uint16_t index, std::uint8_t subindex,
                                  std::vector<std::uint8_t>& out) const;
  // Whether an SDO download of `size` bytes could go ahead (before the data arrives);
  // size 0 means not indicated.
  [[nodiscard]] AccessResult check_download(std::uint16_t index, std::uint8_t subindex,
                                            std::size_t size) const;
  // An SDO download: every check of CiA 301, then the device's, then stored and observed.
  AccessResult write(std::uint16_t index, std::uint8_t subindex,
                     std::span<const std::uint8_t> data);

  // The device's own access to its values, past the SDO rules (inputs, outputs, errors).
  [[nodiscard]] std::int64_t value(std::uint16_t index, std::uint8_t subindex) const;
  void set_value(std::uint16_t index, std::uint8_t subindex, std::int64_t value);

 private:
  [[nodiscard]] Entry* find_mutable(std::uint16_t index, std::uint8_t subindex);

  std::map<std::pair<std::uint16_t, std::uint8_t>, Entry> entries_;
  WriteCheck check_;
  WriteObserver observer_;
};

}  // namespace abcd::canopen
