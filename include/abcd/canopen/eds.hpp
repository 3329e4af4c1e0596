// A CANopen device's electronic data sheet (CiA 306 EDS, or a DCF written from one), read
// strictly: every line is a [section], a key=value or a comment, every number is one, and
// what the file says of an object is checked against what else it says (its sub-indices, the
// PDO mappings). Every error names the file, the line and the key. From it, what one of
// abcd's loops needs of a CiA 401 module: which PDOs carry the switches and the pump, the
// output's type and range, and which of the objects abcd writes the module has.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>

#include "abcd/canopen/configuration.hpp"
#include "abcd/canopen/protocol.hpp"

namespace abcd::canopen {

class EdsError : public std::runtime_error {
 public:
  EdsError(const std::string& file, int line, const std::string& where, const std::string& message);
  [[nodiscard]] int line() const { return line_; }

 private:
  int line_;
};

// CiA 301's basic data types, as an EDS's DataType gives them.
enum class EdsDataType : std::uint16_t {
  kBoolean = 0x0001,
  kInteger8 = 0x0002,
  kInteger16 = 0x0003,
  kInteger32 = 0x0004,
  kUnsigned8 = 0x0005,
  kUnsigned16 = 0x0006,
  kUnsigned32 = 0x0007,
  kReal32 = 0x0008,
  kVisibleString = 0x0009,
  kOctetString = 0x000A,
  kDomain = 0x000F,
};
[[nodiscard]] unsigned bits_of(EdsDataType type);  // 0 for the strings and the domain
[[nodiscard]] bool is_signed(EdsDataType type);

// One object or sub-object the file describes (ObjectType 7: a VAR, at sub-index 0).
struct EdsEntry {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::string name;
  EdsDataType type = EdsDataType::kUnsigned8;
  std::string access;  // ro, wo, rw, rwr, rww, const
  // As written ("$NODEID+0x180" stays so); ParameterValue (a DCF's) when it has one.
  std::string value;
  std::optional<std::int64_t> low;  // LowLimit, HighLimit
  std::optional<std::int64_t> high;
  bool pdo_mapping = false;
  std::string section;  // as written: "1017", "1A00sub1"
  int line = 0;         // of the section

  [[nodiscard]] bool writable() const;
};

class Eds {
 public:
  // `file` names the text in errors.
  [[nodiscard]] static Eds parse(const std::string& text, const std::string& file);
  [[nodiscard]] static Eds load(const std::string& path);

  [[nodiscard]] const EdsEntry* find(std::uint16_t index, std::uint8_t subindex) const;
  [[nodiscard]] bool has(std::uint16_t index) const;
  // The entry's value as a number, $NODEID resolved; nullopt without one. A value that is
  // no number is an EdsError.
  [[nodiscard]] std::optional<std::int64_t> number(const EdsEntry& entry, unsigned node) const;
  [[nodiscard]] const std::string& file() const { return file_; }
  [[nodiscard]] std::optional<std::uint32_t> vendor_id() const { return vendor_id_; }
  [[nodiscard]] std::optional<std::uint32_t> product_code() const { return product_code_; }
  [[nodiscard]] const std::string& product_name() const { return product_name_; }
  [[nodiscard]] EdsError error(const EdsEntry& entry, const std::string& message) const;

 private:
  std::string file_;
  std::map<std::pair<std::uint16_t, std::uint8_t>, EdsEntry> entries_;
  std::optional<std::uint32_t> vendor_id_;
  std::optional<std::uint32_t> product_code_;
  std::string product_name_;
  friend class EdsReader;
};

// What a loop drives on a CiA 401 module, as its EDS says.
struct Cia401Module {
  std::optional<std::uint32_t> vendor_id;
  std::optional<std::uint32_t> product_code;
  std::optional<std::uint16_t> device_profile;  // 0x1000's low 16 bits
  std::string product_name;
  // The TPDO whose mapping holds 0x6000 sub 1 (the switches' byte) and where in it.
  unsigned tpdo = 1;
  std::uint32_t tpdo_id = 0;
  unsigned inputs_bit = 0;
  // The RPDO whose mapping holds 0x6411 sub `channel`, where in it, and its length.
  unsigned rpdo = 2;
  std::uint32_t rpdo_id = 0;
  unsigned output_bit = 0;
  unsigned output_bits = 16;
  std::uint8_t rpdo_bytes = 8;
  bool output_signed = true;
  std::optional<std::int64_t> output_low;  // 0x6411 sub `channel`'s limits
  std::optional<std::int64_t> output_high;
  Cia401Objects objects;
  friend bool operator==(const Cia401Module&, const Cia401Module&) = default;
};

// From the EDS, for node `node` and analog output `channel` (0x6411 sub `channel`); an
// EdsError when the module cannot carry a loop (no mapped inputs or output, a mapping to an
// object the file does not have, an output wider than its PDO).
[[nodiscard]] Cia401Module cia401_module(const Eds& eds, unsigned node, unsigned channel);

// Where one byte of the module's digital outputs (0x6200 sub n) travels: the RPDO whose
// mapping holds it, where in it, and that RPDO's whole length (a module takes only that).
struct DigitalOutputPlace {
  unsigned rpdo = 1;
  std::uint32_t rpdo_id = 0;
  unsigned bit = 0;  // the byte's first bit in the RPDO's data
  std::uint8_t rpdo_bytes = 1;
  friend bool operator==(const DigitalOutputPlace&, const DigitalOutputPlace&) = default;
};
// An EdsError when the EDS has no writable 0x6200 sub `output` that an RPDO maps as 8 bits.
[[nodiscard]] DigitalOutputPlace digital_output_place(const Eds& eds, unsigned node,
                                                      unsigned output);

class ObjectDictionary;

// What an EDS says of the device beside its objects.
struct EdsDeviceInfo {
  std::string file_name;
  std::string vendor_name;
  std::uint32_t vendor_id = 0;
  std::string product_name;
  std::uint32_t product_code = 0;
  std::uint32_t revision = 0;
  NodeId node = 1;  // the dictionary's: its COB-IDs are written as $NODEID plus their base
};
// The EDS of a device whose dictionary is `dictionary`, at its defaults: what abcd-plant
// hands an integrator, as a vendor would.
[[nodiscard]] std::string write_eds(const ObjectDictionary& dictionary, const EdsDeviceInfo& info);

// A summary for review: the PDOs, the output's type and range, what is supervised.
[[nodiscard]] std::string describe(const Cia401Module& module);

}  // namespace abcd::canopen
