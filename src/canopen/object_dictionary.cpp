#include "abcd/canopen/object_dictionary.hpp"

#include <stdexcept>

namespace abcd::canopen {

namespace {

bool is_signed(DataType type) {
  return type == DataType::kInteger8 || type == DataType::kInteger16 ||
         type == DataType::kInteger32;
}

std::int64_t decode(DataType type, std::span<const std::uint8_t> data) {
  std::uint64_t raw = 0;
  for (std::size_t i = data.size(); i > 0; --i) raw = (raw << 8U) | data[i - 1];
  const std::size_t bits = 8 * size_of(type);
  if (is_signed(type) && bits < 64 && (raw >> (bits - 1) & 1U) != 0) {
    raw |= ~std::uint64_t{0} << bits;  // sign extension
  }
  return static_cast<std::int64_t>(raw);
}

bool readable(Access access) {
  return access != Access::kWriteOnly;
}
bool writable(Access access) {
  return access == Access::kReadWrite || access == Access::kWriteOnly;
}

}  // namespace

std::size_t size_of(DataType type) {
  switch (type) {
    case DataType::kUnsigned8:
    case DataType::kInteger8:
      return 1;
    case DataType::kUnsigned16:
    case DataType::kInteger16:
      return 2;
    case DataType::kUnsigned32:
    case DataType::kInteger32:
      return 4;
    case DataType::kVisibleString:
      return 0;
  }
  return 0;
}

std::vector<std::uint8_t> Entry::bytes() const {
  if (type == DataType::kVisibleString) return {text.begin(), text.end()};
  std::vector<std::uint8_t> out(size_of(type));
  auto raw = static_cast<std::uint64_t>(value);
  for (auto& byte : out) {
    byte = static_cast<std::uint8_t>(raw & 0xFFU);
    raw >>= 8U;
  }
  return out;
}

std::uint32_t Entry::bit_length() const {
  const std::size_t size = type == DataType::kVisibleString ? text.size() : size_of(type);
  return static_cast<std::uint32_t>(8 * size);
}

void ObjectDictionary::add(Entry entry) {
  const auto key = std::pair{entry.index, entry.subindex};
  entries_.insert_or_assign(key, std::move(entry));
}

void ObjectDictionary::add_numeric(std::uint16_t index, std::uint8_t subindex, DataType type,
                                   Access access, std::int64_t value, bool pdo_mappable,
                                   std::optional<std::int64_t> min,
                                   std::optional<std::int64_t> max) {
  Entry e;
  e.index = index;
  e.subindex = subindex;
  e.type = type;
  e.access = access;
  e.pdo_mappable = pdo_mappable;
  e.value = value;
  e.min = min;
  e.max = max;
  add(std::move(e));
}

void ObjectDictionary::add_string(std::uint16_t index, std::uint8_t subindex, Access access,
                                  std::string text) {
  Entry e;
  e.index = index;
  e.subindex = subindex;
  e.type = DataType::kVisibleString;
  e.access = access;
  e.text = std::move(text);
  add(std::move(e));
}

const Entry* ObjectDictionary::find(std::uint16_t index, std::uint8_t subindex) const {
  const auto it = entries_.find({index, subindex});
  return it == entries_.end() ? nullptr : &it->second;
}

Entry* ObjectDictionary::find_mutable(std::uint16_t index, std::uint8_t subindex) {
  const auto it = entries_.find({index, subindex});
  return it == entries_.end() ? nullptr : &it->second;
}

AccessResult ObjectDictionary::locate(std::uint16_t index, std::uint8_t subindex) const {
  if (find(index, subindex) != nullptr) return std::nullopt;
  const auto first = entries_.lower_bound({index, 0});
  const bool index_exists = first != entries_.end() && first->first.first == index;
  return index_exists ? sdo::Abort::kNoSubindex : sdo::Abort::kNoObject;
}

AccessResult ObjectDictionary::read(std::uint16_t index, std::uint8_t subindex,
                                    std::vector<std::uint8_t>& out) const {
  if (auto missing = locate(index, subindex)) return missing;
  const Entry& e = *find(index, subindex);
  if (!readable(e.access)) return sdo::Abort::kWriteOnly;
  out = e.bytes();
  return std::nullopt;
}

AccessResult ObjectDictionary::check_download(std::uint16_t index, std::uint8_t subindex,
                                              std::size_t size) const {
  if (auto missing = locate(index, subindex)) return missing;
  const Entry& e = *find(index, subindex);
  if (!writable(e.access)) return sdo::Abort::kReadOnly;
  const std::size_t expected = size_of(e.type);
  if (size == 0 || expected == 0) return std::nullopt;
  if (size > expected) return sdo::Abort::kTooLong;
  if (size < expected) return sdo::Abort::kTooShort;
  return std::nullopt;
}

AccessResult ObjectDictionary::write(std::uint16_t index, std::uint8_t subindex,
                                     std::span<const std::uint8_t> data) {
  if (data.empty()) return sdo::Abort::kTooShort;
  if (auto refused = check_download(index, subindex, data.size())) return refused;
  Entry& e = *find_mutable(index, subindex);
  if (e.type == DataType::kVisibleString) {
    if (check_) {
      if (auto refused = check_(e, 0)) return refused;
    }
    e.text.assign(data.begin(), data.end());
  } else {
    const std::int64_t v = decode(e.type, data);
    if (e.max && v > *e.max) return sdo::Abort::kValueTooHigh;
    if (e.min && v < *e.min) return sdo::Abort::kValueTooLow;
    if (check_) {
      if (auto refused = check_(e, v)) return refused;
    }
    e.value = v;
  }
  if (observer_) observer_(e);
  return std::nullopt;
}

std::int64_t ObjectDictionary::value(std::uint16_t index, std::uint8_t subindex) const {
  const Entry* e = find(index, subindex);
  if (e == nullptr) throw std::out_of_range("object dictionary: no such entry");
  return e->value;
}

void ObjectDictionary::set_value(std::uint16_t index, std::uint8_t subindex, std::int64_t value) {
  Entry* e = find_mutable(index, subindex);
  if (e == nullptr) throw std::out_of_range("object dictionary: no such entry");
  e->value = value;
}

}  // namespace abcd::canopen
