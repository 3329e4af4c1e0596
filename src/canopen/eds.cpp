#include "abcd/canopen/eds.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <fstream>
#include <set>
#include <sstream>
#include <vector>

#include "abcd/canopen/object_dictionary.hpp"
#include "text.hpp"

namespace abcd::canopen {
namespace {

// Each PDO parameter range is 0x200 indices wide (512 PDOs).
constexpr std::uint16_t kPdoRange = 0x200;

bool in_pdo_range(std::uint16_t index, std::uint16_t base) {
  return index >= base && index < base + kPdoRange;
}

std::string lower(std::string_view s) {
  std::string out(s);
  std::transform(out.begin(), out.end(), out.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return out;
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front())) != 0) s.remove_prefix(1);
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back())) != 0) s.remove_suffix(1);
  return s;
}

// CiA 306's integers: decimal, 0x hexadecimal or 0-prefixed octal, with a sign.
std::optional<std::int64_t> integer(std::string_view text) {
  text = trim(text);
  bool negative = false;
  if (!text.empty() && (text.front() == '-' || text.front() == '+')) {
    negative = text.front() == '-';
    text.remove_prefix(1);
  }
  int base = 10;
  if (text.size() > 2 && text[0] == '0' && (text[1] == 'x' || text[1] == 'X')) {
    base = 16;
    text.remove_prefix(2);
  } else if (text.size() > 1 && text[0] == '0') {
    base = 8;
    text.remove_prefix(1);
  }
  std::int64_t value = 0;
  const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value, base);
  if (text.empty() || error != std::errc() || end != text.data() + text.size()) return std::nullopt;
  return negative ? -value : value;
}

// A value that may add the node-ID: "$NODEID+0x180", "0x180+$NODEID".
std::optional<std::int64_t> value_with_node(std::string_view text, unsigned node) {
  const std::string folded = lower(text);
  const std::size_t at = folded.find("$nodeid");
  if (at == std::string::npos) return integer(text);
  std::string rest = folded.substr(0, at) + folded.substr(at + 7);
  std::string_view number = trim(rest);
  if (number.empty()) return static_cast<std::int64_t>(node);
  if (number.front() == '+') number.remove_prefix(1);
  if (!number.empty() && number.back() == '+') number.remove_suffix(1);
  const std::optional<std::int64_t> base = integer(number);
  if (!base) return std::nullopt;
  return *base + static_cast<std::int64_t>(node);
}

struct Line {
  std::string value;
  int line = 0;
};

struct Section {
  std::string name;  // as written
  int line = 0;
  std::map<std::string, Line> keys;  // folded to lower case
};

std::string hex4(std::uint16_t index) {
  return text::hex(index, 4);
}

}  // namespace

EdsError::EdsError(const std::string& file, int line, const std::string& where,
                   const std::string& message)
    : std::runtime_error(file + (line > 0 ? ":" + std::to_string(line) : std::string()) + ": " +
                         (where.empty() ? "" : where + ": ") + message),
      line_(line) {}

unsigned bits_of(EdsDataType type) {
  switch (type) {
    case EdsDataType::kBoolean:
      return 1;
    case EdsDataType::kInteger8:
    case EdsDataType::kUnsigned8:
      return 8;
    case EdsDataType::kInteger16:
    case EdsDataType::kUnsigned16:
      return 16;
    case EdsDataType::kInteger32:
    case EdsDataType::kUnsigned32:
    case EdsDataType::kReal32:
      return 32;
    case EdsDataType::kVisibleString:
    case EdsDataType::kOctetString:
    case EdsDataType::kDomain:
      return 0;
  }
  // CiA 301's wider integers and REAL64, by their DataType numbers.
  switch (static_cast<std::uint16_t>(type)) {
    case 0x0010:  // INTEGER24
    case 0x0016:  // UNSIGNED24
      return 24;
    case 0x0012:  // INTEGER40
    case 0x0018:  // UNSIGNED40
      return 40;
    case 0x0013:  // INTEGER48
    case 0x0019:  // UNSIGNED48
      return 48;
    case 0x0014:  // INTEGER56
    case 0x001A:  // UNSIGNED56
      return 56;
    case 0x0011:  // REAL64
    case 0x0015:  // INTEGER64
    case 0x001B:  // UNSIGNED64
      return 64;
    default:
      return 0;
  }
}

bool is_signed(EdsDataType type) {
  return type == EdsDataType::kInteger8 || type == EdsDataType::kInteger16 ||
         type == EdsDataType::kInteger32;
}

bool EdsEntry::writable() const {
  return access == "rw" || access == "wo" || access == "rwr" || access == "rww";
}

// Reads the text into sections, then the sections into entries.
class EdsReader {
 public:
  EdsReader(const std::string& text, std::string file) : file_(std::move(file)) { split(text); }

  Eds read() {
    Eds eds;
    eds.file_ = file_;
    read_device_info(eds);
    std::set<std::uint16_t> listed = listed_objects();
    for (const std::uint16_t index : listed) read_object(eds, index);
    check_nothing_unlisted(listed);
    return eds;
  }

 private:
  [[noreturn]] void fail(int line, const std::string& where, const std::string& message) const {
    throw EdsError(file_, line, where, message);
  }

  void split(const std::string& text) {
    std::istringstream in(text);
    Section* current = nullptr;
    int number = 0;
    for (std::string raw; std::getline(in, raw);) {
      ++number;
      if (number == 1 && raw.starts_with("\xEF\xBB\xBF")) raw.erase(0, 3);  // a UTF-8 BOM
      const std::string_view line = trim(raw);
      if (line.empty() || line.front() == ';') continue;
      if (line.front() == '[') {
        if (line.back() != ']' || line.size() < 3) fail(number, "", "a section name ends in ']'");
        const std::string name(trim(line.substr(1, line.size() - 2)));
        const auto [it, added] = sections_.try_emplace(lower(name), Section{name, number, {}});
        if (!added) {
          fail(number, "[" + name + "]",
               "given twice (first on line " + std::to_string(it->second.line) + ")");
        }
        current = &it->second;
        continue;
      }
      const std::size_t equals = line.find('=');
      if (equals == std::string_view::npos) {
        fail(number, "", "neither a [section] nor key=value: '" + std::string(line) + "'");
      }
      if (current == nullptr) fail(number, "", "key=value before the first [section]");
      const std::string key(trim(line.substr(0, equals)));
      if (key.empty()) fail(number, "[" + current->name + "]", "a key is missing before '='");
      const auto [it, added] = current->keys.try_emplace(
          lower(key), Line{std::string(trim(line.substr(equals + 1))), number});
      if (!added) {
        fail(number, "[" + current->name + "] " + key,
             "given twice (first on line " + std::to_string(it->second.line) + ")");
      }
    }
  }

  [[nodiscard]] const Section* section(const std::string& name) const {
    const auto it = sections_.find(lower(name));
    return it == sections_.end() ? nullptr : &it->second;
  }

  [[nodiscard]] std::int64_t number(const Section& s, const std::string& key, std::int64_t min,
                                    std::int64_t max) const {
    const auto it = s.keys.find(lower(key));
    if (it == s.keys.end()) fail(s.line, "[" + s.name + "]", "missing required key '" + key + "'");
    const std::optional<std::int64_t> value = integer(it->second.value);
    if (!value || *value < min || *value > max) {
      fail(it->second.line, "[" + s.name + "] " + key,
           "'" + it->second.value + "' is not a number in " + std::to_string(min) + ".." +
               std::to_string(max));
    }
    return *value;
  }

  [[nodiscard]] std::optional<std::int64_t> optional_number(const Section& s,
                                                            const std::string& key) const {
    const auto it = s.keys.find(lower(key));
    if (it == s.keys.end() || it->second.value.empty()) return std::nullopt;
    const std::optional<std::int64_t> value = integer(it->second.value);
    if (!value) {
      fail(it->second.line, "[" + s.name + "] " + key,
           "'" + it->second.value + "' is not a number");
    }
    return value;
  }

  [[nodiscard]] std::string string(const Section& s, const std::string& key) const {
    const auto it = s.keys.find(lower(key));
    return it == s.keys.end() ? std::string() : it->second.value;
  }

  void read_device_info(Eds& eds) const {
    const Section* info = section("DeviceInfo");
    if (info == nullptr) fail(1, "[DeviceInfo]", "missing: every EDS has one (CiA 306)");
    if (const auto vendor = optional_number(*info, "VendorNumber")) {
      eds.vendor_id_ = static_cast<std::uint32_t>(*vendor);
    }
    if (const auto product = optional_number(*info, "ProductNumber")) {
      eds.product_code_ = static_cast<std::uint32_t>(*product);
    }
    eds.product_name_ = string(*info, "ProductName");
  }

  // The objects of MandatoryObjects, OptionalObjects and ManufacturerObjects.
  [[nodiscard]] std::set<std::uint16_t> listed_objects() const {
    std::set<std::uint16_t> listed;
    for (const char* name : {"MandatoryObjects", "OptionalObjects", "ManufacturerObjects"}) {
      const Section* list = section(name);
      if (list == nullptr) continue;
      const auto count = number(*list, "SupportedObjects", 0, 0xFFFF);
      if (static_cast<std::size_t>(count) + 1 != list->keys.size()) {
        fail(list->line, "[" + list->name + "] SupportedObjects",
             "says " + std::to_string(count) + " objects, the section lists " +
                 std::to_string(list->keys.size() - 1));
      }
      for (std::int64_t i = 1; i <= count; ++i) {
        const auto index = static_cast<std::uint16_t>(number(*list, std::to_string(i), 1, 0xFFFF));
        const auto& key = list->keys.at(std::to_string(i));
        if (!listed.insert(index).second) {
          fail(key.line, "[" + list->name + "] " + std::to_string(i),
               hex4(index) + " is listed twice");
        }
        if (section(text::hex(index, 4).substr(2)) == nullptr) {
          fail(key.line, "[" + list->name + "] " + std::to_string(i),
               hex4(index) + " has no section [" + text::hex(index, 4).substr(2) + "]");
        }
      }
    }
    if (listed.empty()) fail(1, "[MandatoryObjects]", "missing: the file describes no object");
    return listed;
  }

  void check_nothing_unlisted(const std::set<std::uint16_t>& listed) const {
    for (const auto& [folded, s] : sections_) {
      if (folded.size() < 4 || std::isxdigit(static_cast<unsigned char>(folded[0])) == 0) continue;
      const std::optional<std::int64_t> index = integer("0x" + folded.substr(0, 4));
      if (!index) continue;
      const bool object_section = folded.size() == 4 || folded.substr(4, 3) == "sub";
      if (object_section && listed.count(static_cast<std::uint16_t>(*index)) == 0) {
        fail(s.line, "[" + s.name + "]",
             "not listed in MandatoryObjects, OptionalObjects or ManufacturerObjects");
      }
    }
  }

  void read_object(Eds& eds, std::uint16_t index) const {
    const std::string name = text::hex(index, 4).substr(2);
    const Section& s = *section(name);
    if (s.keys.count("compactsubobj") != 0) {
      fail(s.keys.at("compactsubobj").line, "[" + s.name + "] CompactSubObj",
           "compact sub-objects are not read: write each [" + name + "subN] out");
    }
    // 7 VAR, and 2 DOMAIN, 5 DEFTYPE, 6 DEFSTRUCT: one entry at sub-index 0.
    const auto object_type = optional_number(s, "ObjectType").value_or(7);
    if (object_type == 7 || object_type == 2 || object_type == 5 || object_type == 6) {
      add_entry(eds, s, index, 0);
      return;
    }
    if (object_type != 8 && object_type != 9) {
      fail(s.line, "[" + s.name + "] ObjectType",
           std::to_string(object_type) + " is none of 2, 5, 6, 7 (VAR), 8 (ARRAY), 9 (RECORD)");
    }
    const auto subs = number(s, "SubNumber", 1, 255);
    std::int64_t found = 0;
    for (int sub = 0; sub <= 0xFF; ++sub) {
      const Section* entry =
          section(name + "sub" + text::hex(static_cast<unsigned>(sub), 1).substr(2));
      if (entry == nullptr) continue;
      ++found;
      add_entry(eds, *entry, index, static_cast<std::uint8_t>(sub));
    }
    if (found != subs) {
      fail(s.line, "[" + s.name + "] SubNumber",
           "says " + std::to_string(subs) + " sub-objects, the file has " + std::to_string(found));
    }
  }

  void add_entry(Eds& eds, const Section& s, std::uint16_t index, std::uint8_t sub) const {
    EdsEntry e;
    e.index = index;
    e.subindex = sub;
    e.line = s.line;
    e.section = s.name;
    e.name = string(s, "ParameterName");
    if (e.name.empty()) fail(s.line, "[" + s.name + "]", "missing required key 'ParameterName'");
    // Any type: only those of the objects abcd uses are looked at (bits_of).
    e.type = static_cast<EdsDataType>(number(s, "DataType", 1, 0xFFFF));
    e.access = lower(string(s, "AccessType"));
    static const std::set<std::string> kAccess{"ro", "wo", "rw", "rwr", "rww", "const"};
    if (kAccess.count(e.access) == 0) {
      const auto it = s.keys.find("accesstype");
      fail(it == s.keys.end() ? s.line : it->second.line, "[" + s.name + "] AccessType",
           "'" + e.access + "' is none of ro, wo, rw, rwr, rww, const");
    }
    e.value = string(s, "ParameterValue");
    if (e.value.empty()) e.value = string(s, "DefaultValue");
    e.low = optional_number(s, "LowLimit");
    e.high = optional_number(s, "HighLimit");
    if (e.low && e.high && *e.low > *e.high) {
      fail(s.keys.at("lowlimit").line, "[" + s.name + "] LowLimit", "is above HighLimit");
    }
    e.pdo_mapping = optional_number(s, "PDOMapping").value_or(0) != 0;
    eds.entries_[{index, sub}] = std::move(e);
  }

  std::string file_;
  std::map<std::string, Section> sections_;
};

Eds Eds::parse(const std::string& text, const std::string& file) {
  return EdsReader(text, file).read();
}

Eds Eds::load(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw EdsError(path, 0, "", "cannot be read");
  std::ostringstream text;
  text << in.rdbuf();
  return parse(text.str(), path);
}

const EdsEntry* Eds::find(std::uint16_t index, std::uint8_t subindex) const {
  const auto it = entries_.find({index, subindex});
  return it == entries_.end() ? nullptr : &it->second;
}

bool Eds::has(std::uint16_t index) const {
  const auto it = entries_.lower_bound({index, 0});
  return it != entries_.end() && it->first.first == index;
}

std::optional<std::int64_t> Eds::number(const EdsEntry& entry, unsigned node) const {
  if (entry.value.empty()) return std::nullopt;
  const std::optional<std::int64_t> value = value_with_node(entry.value, node);
  if (!value) throw error(entry, "value '" + entry.value + "' is not a number");
  return value;
}

EdsError Eds::error(const EdsEntry& entry, const std::string& message) const {
  return {file_, entry.line, "[" + entry.section + "]", message};
}

namespace {

struct Mapped {
  unsigned pdo = 0;  // 1-based
  unsigned bit = 0;  // where the object starts in the PDO's data
  unsigned bits = 0;
  unsigned pdo_bits = 0;  // the whole mapping
  std::uint32_t id = 0;
};

// One mapping entry (0xIIIISSLL) of `entry`, checked against the object it maps.
struct MappingEntry {
  std::uint16_t index = 0;
  std::uint8_t sub = 0;
  unsigned bits = 0;
};

MappingEntry mapping_entry(const Eds& eds, const EdsEntry& entry, unsigned node) {
  const auto value = static_cast<std::uint32_t>(eds.number(entry, node).value_or(0));
  const MappingEntry m{static_cast<std::uint16_t>(value >> 16U),
                       static_cast<std::uint8_t>((value >> 8U) & 0xFFU), value & 0xFFU};
  // Indices below the communication area are CiA 301's dummy entries: a gap of a type's width.
  if (m.index < object::kCommunicationAreaFirst) return m;
  const EdsEntry* object = eds.find(m.index, m.sub);
  if (object == nullptr) {
    throw eds.error(entry,
                    "maps " + text::object(m.index, m.sub) + ", which the file does not describe");
  }
  if (bits_of(object->type) != m.bits) {
    throw eds.error(entry, "maps " + std::to_string(m.bits) + " bits of " +
                               text::object(m.index, m.sub) + ", which has " +
                               std::to_string(bits_of(object->type)));
  }
  return m;
}

// Where (index, sub) lies in the mapping at `map_index`, and the mapping's whole length.
std::optional<Mapped> place_in(const Eds& eds, std::uint16_t map_index, std::uint16_t index,
                               std::uint8_t sub, unsigned node) {
  const EdsEntry* count = eds.find(map_index, 0);
  if (count == nullptr) return std::nullopt;
  const std::int64_t entries = eds.number(*count, node).value_or(0);
  if (entries < 0 || entries > 64) throw eds.error(*count, "maps more than 64 objects");
  std::optional<Mapped> found;
  unsigned bit = 0;
  for (std::int64_t k = 1; k <= entries; ++k) {
    const EdsEntry* entry = eds.find(map_index, static_cast<std::uint8_t>(k));
    if (entry == nullptr) {
      throw eds.error(*count, "maps " + std::to_string(entries) + " objects but has no sub " +
                                  std::to_string(k));
    }
    const MappingEntry m = mapping_entry(eds, *entry, node);
    if (m.index == index && m.sub == sub) found = Mapped{0, bit, m.bits, 0, 0};
    bit += m.bits;
  }
  if (bit > 64) throw eds.error(*count, "maps " + std::to_string(bit) + " bits, more than 64");
  if (found) found->pdo_bits = bit;
  return found;
}

// The PDO (communication parameters from `communication`, mapping from `mapping`) whose
// mapping holds (index, sub).
std::optional<Mapped> find_mapping(const Eds& eds, std::uint16_t communication,
                                   std::uint16_t mapping, std::uint16_t index, std::uint8_t sub,
                                   unsigned node) {
  for (unsigned n = 1; n <= kPdoRange; ++n) {
    std::optional<Mapped> found =
        place_in(eds, static_cast<std::uint16_t>(mapping + n - 1), index, sub, node);
    if (!found) continue;
    found->pdo = n;
    const auto cob_index = static_cast<std::uint16_t>(communication + n - 1);
    const EdsEntry* cob = eds.find(cob_index, object::kPdoCobId);
    if (cob == nullptr) {
      throw EdsError(eds.file(), 1, "[" + text::hex(cob_index, 4).substr(2) + "sub1]",
                     "missing: the PDO's COB-ID");
    }
    const auto id = static_cast<std::uint32_t>(eds.number(*cob, node).value_or(0));
    if ((id & object::kCobIdInvalid) != 0) {
      throw eds.error(*cob, "the PDO is not valid by default (bit 31): abcd does not enable PDOs");
    }
    if ((id & object::kCobIdExtended) != 0 ||
        (id & ~(object::kCobIdInvalid | object::kCobIdNoRtr)) > object::kCobIdMask) {
      throw eds.error(*cob, "the PDO's COB-ID " + text::hex(id, 8) +
                                " is not an 11-bit identifier, which abcd's CANopen side uses");
    }
    found->id = id & object::kCobIdMask;
    return found;
  }
  return std::nullopt;
}

bool writable(const Eds& eds, std::uint16_t index, std::uint8_t sub) {
  const EdsEntry* e = eds.find(index, sub);
  return e != nullptr && e->writable();
}

// A supervision object's type as the EDS gives it: an unsigned integer of at least
// `bits` bits (CiA 301's own type is the narrowest).
ObjectType supervision_type(const Eds& eds, const EdsEntry& entry, unsigned bits) {
  const unsigned width = bits_of(entry.type);
  if (is_signed(entry.type) || entry.type == EdsDataType::kBoolean ||
      entry.type == EdsDataType::kReal32 || width < bits) {
    throw eds.error(entry, "DataType: CiA 301 gives it an UNSIGNED" + std::to_string(bits));
  }
  switch (width) {
    case 8:
      return ObjectType::kUnsigned8;
    case 16:
      return ObjectType::kUnsigned16;
    case 32:
      return ObjectType::kUnsigned32;
    default:
      throw eds.error(entry,
                      "DataType: " + std::to_string(width) + " bits; abcd writes 8, 16 or 32");
  }
}

// 0x1016, 0x100C and 0x100D: what abcd writes for its heartbeat and for node guarding.
void supervision_objects(const Eds& eds, unsigned node, Cia401Objects& o) {
  o.heartbeat_consumer_entries = 0;
  if (const EdsEntry* first = eds.find(object::kConsumerHeartbeat, object::kFirstConsumerEntry);
      first != nullptr && first->writable()) {
    o.heartbeat_consumer_type = supervision_type(eds, *first, 32);
    std::int64_t entries = 1;
    if (const EdsEntry* count = eds.find(object::kConsumerHeartbeat, 0)) {
      entries = eds.number(*count, node).value_or(1);
      if (entries < 1 || entries > 127) {
        throw eds.error(*count, "DefaultValue: " + std::to_string(entries) +
                                    " heartbeat consumer entries, not 1..127");
      }
    }
    o.heartbeat_consumer_entries = static_cast<std::uint8_t>(entries);
  }
  const EdsEntry* guard_time = eds.find(object::kGuardTime, 0);
  const EdsEntry* life_time_factor = eds.find(object::kLifeTimeFactor, 0);
  o.node_guarding = guard_time != nullptr && life_time_factor != nullptr &&
                    guard_time->writable() && life_time_factor->writable();
  if (o.node_guarding) {
    o.guard_time_type = supervision_type(eds, *guard_time, 16);
    o.life_time_factor_type = supervision_type(eds, *life_time_factor, 8);
  }
}

}  // namespace

Cia401Module cia401_module(const Eds& eds, unsigned node, unsigned channel) {
  Cia401Module m;
  m.vendor_id = eds.vendor_id();
  m.product_code = eds.product_code();
  m.product_name = eds.product_name();
  if (const EdsEntry* type = eds.find(object::kDeviceType, 0)) {
    if (const auto value = eds.number(*type, node)) {
      m.device_profile = static_cast<std::uint16_t>(*value & 0xFFFF);
    }
  }
  const auto output_sub = static_cast<std::uint8_t>(channel);
  const EdsEntry* output = eds.find(object::kAnalogOutputs16, output_sub);
  const EdsEntry* inputs = eds.find(object::kDigitalInputs8, 1);
  if (inputs == nullptr) {
    throw EdsError(eds.file(), 1, "[6000sub1]",
                   "the module has no digital inputs for the switches");
  }
  if (output == nullptr) {
    throw EdsError(eds.file(), 1, "[6411sub" + std::to_string(channel) + "]",
                   "the module has no analog output " + std::to_string(channel));
  }
  const auto tpdo = find_mapping(eds, object::kTpdoCommunication, object::kTpdoMapping,
                                 object::kDigitalInputs8, 1, node);
  if (!tpdo) throw eds.error(*inputs, "no TPDO maps the switches' input byte");
  if (tpdo->bit % 8 != 0) throw eds.error(*inputs, "is not byte-aligned in its TPDO");
  const auto rpdo = find_mapping(eds, object::kRpdoCommunication, object::kRpdoMapping,
                                 object::kAnalogOutputs16, output_sub, node);
  if (!rpdo) throw eds.error(*output, "no RPDO maps the analog output");
  if (!output->writable()) throw eds.error(*output, "is not writable (" + output->access + ")");
  m.tpdo = tpdo->pdo;
  m.tpdo_id = tpdo->id;
  m.inputs_bit = tpdo->bit;
  m.rpdo = rpdo->pdo;
  m.rpdo_id = rpdo->id;
  m.output_bit = rpdo->bit;
  m.output_bits = rpdo->bits;
  m.rpdo_bytes = static_cast<std::uint8_t>((rpdo->pdo_bits + 7) / 8);
  m.output_signed = is_signed(output->type);
  m.output_low = output->low;
  m.output_high = output->high;

  Cia401Objects& o = m.objects;
  o.tpdo_event_timer =
      writable(eds, static_cast<std::uint16_t>(object::kTpdoCommunication + m.tpdo - 1),
               object::kPdoEventTimer);
  o.rpdo_deadline =
      writable(eds, static_cast<std::uint16_t>(object::kRpdoCommunication + m.rpdo - 1),
               object::kPdoEventTimer);
  o.error_behaviour = writable(eds, object::kErrorBehaviour, 1);
  o.error_mode = writable(eds, object::kAnalogOutputErrorMode, output_sub);
  o.error_value = writable(eds, object::kAnalogOutputErrorValue, output_sub);
  if (const EdsEntry* value = eds.find(object::kAnalogOutputErrorValue, output_sub)) {
    o.error_value_16bit = bits_of(value->type) == 16;
    o.error_value_unsigned = !is_signed(value->type);
  }
  o.heartbeat_producer = writable(eds, object::kProducerHeartbeat, 0);
  supervision_objects(eds, node, o);
  o.store = writable(eds, object::kStoreParameters, 1);
  return m;
}

DigitalOutputPlace digital_output_place(const Eds& eds, unsigned node, unsigned output) {
  const auto sub = static_cast<std::uint8_t>(output);
  const std::string section = "[6200sub" + std::to_string(output) + "]";
  const EdsEntry* entry = eds.find(object::kDigitalOutputs8, sub);
  if (entry == nullptr) {
    throw EdsError(eds.file(), 1, section,
                   "the module has no digital output byte " + std::to_string(output) +
                       " (0x6200 sub " + std::to_string(output) + ") for the run-enable");
  }
  if (!entry->writable()) throw eds.error(*entry, "is not writable (" + entry->access + ")");
  const auto rpdo = find_mapping(eds, object::kRpdoCommunication, object::kRpdoMapping,
                                 object::kDigitalOutputs8, sub, node);
  if (!rpdo) throw eds.error(*entry, "no RPDO maps the digital output byte");
  if (rpdo->bits != 8) {
    throw eds.error(*entry, "is mapped with " + std::to_string(rpdo->bits) + " bits, not 8");
  }
  DigitalOutputPlace place;
  place.rpdo = rpdo->pdo;
  place.rpdo_id = rpdo->id;
  place.bit = rpdo->bit;
  place.rpdo_bytes = static_cast<std::uint8_t>((rpdo->pdo_bits + 7) / 8);
  return place;
}

std::string describe(const Cia401Module& m) {
  const auto yes = [](bool b) { return b ? "yes" : "no"; };
  std::ostringstream out;
  out << "# " << (m.product_name.empty() ? "module" : m.product_name);
  if (m.vendor_id) out << ", vendor-ID " << text::hex(*m.vendor_id, 8);
  if (m.product_code) out << ", product code " << text::hex(*m.product_code, 8);
  out << "\n# switches: TPDO" << m.tpdo << " (" << text::hex(m.tpdo_id, 3)
      << "), 0x6000 sub 1 at bit " << m.inputs_bit << "\n# pump: RPDO" << m.rpdo << " ("
      << text::hex(m.rpdo_id, 3) << ", " << int{m.rpdo_bytes} << " bytes), " << m.output_bits
      << " bits at bit " << m.output_bit << (m.output_signed ? ", signed" : ", unsigned");
  if (m.output_low && m.output_high) out << ", range " << *m.output_low << ".." << *m.output_high;
  const Cia401Objects& o = m.objects;
  out << "\n# writable: TPDO event timer " << yes(o.tpdo_event_timer) << ", RPDO deadline "
      << yes(o.rpdo_deadline) << ", 0x1029 " << yes(o.error_behaviour) << ", error mode "
      << yes(o.error_mode) << ", error value " << yes(o.error_value)
      << (o.error_value_16bit ? " (INTEGER16)" : "") << ", heartbeat " << yes(o.heartbeat_producer)
      << ", heartbeat consumer " << yes(o.heartbeat_consumer_entries > 0) << ", node guarding "
      << yes(o.node_guarding) << ", store " << yes(o.store) << "\n";
  return out.str();
}

namespace {

std::string object_name(std::uint16_t index) {
  using namespace object;
  for (const auto& [base, name] : {std::pair{kRpdoCommunication, "RPDO%u communication parameter"},
                                   std::pair{kRpdoMapping, "RPDO%u mapping parameter"},
                                   std::pair{kTpdoCommunication, "TPDO%u communication parameter"},
                                   std::pair{kTpdoMapping, "TPDO%u mapping parameter"}}) {
    if (!in_pdo_range(index, base)) continue;
    std::array<char, 48> text{};
    (void)std::snprintf(text.data(), text.size(), name, static_cast<unsigned>(index - base + 1));
    return text.data();
  }
  static const std::map<std::uint16_t, const char*> kNames{
      {kDeviceType, "Device type"},
      {kErrorRegister, "Error register"},
      {kDeviceName, "Manufacturer device name"},
      {kStoreParameters, "Store parameters"},
      {kRestoreParameters, "Restore default parameters"},
      {kGuardTime, "Guard time"},
      {kLifeTimeFactor, "Life time factor"},
      {kEmcyCobId, "COB-ID EMCY"},
      {kConsumerHeartbeat, "Consumer heartbeat time"},
      {kProducerHeartbeat, "Producer heartbeat time"},
      {kIdentity, "Identity object"},
      {kErrorBehaviour, "Error behaviour"},
      {kDigitalInputs8, "Read input 8-bit"},
      {kDigitalOutputs8, "Write output 8-bit"},
      {kDigitalOutputErrorMode, "Error mode output 8-bit"},
      {kDigitalOutputErrorValue, "Error value output 8-bit"},
      {kAnalogOutputs16, "Write analog output 16-bit"},
      {kAnalogOutputErrorMode, "Analog output error mode"},
      {kAnalogOutputErrorValue, "Analog output error value"},
  };
  const auto it = kNames.find(index);
  return it == kNames.end() ? "Object " + text::hex(index, 4) : it->second;
}

std::string data_type(DataType type) {
  switch (type) {
    case DataType::kUnsigned8:
      return "0x0005";
    case DataType::kUnsigned16:
      return "0x0006";
    case DataType::kUnsigned32:
      return "0x0007";
    case DataType::kInteger8:
      return "0x0002";
    case DataType::kInteger16:
      return "0x0003";
    case DataType::kInteger32:
      return "0x0004";
    case DataType::kVisibleString:
      return "0x0009";
  }
  return "0x0005";
}

std::string access(Access access) {
  switch (access) {
    case Access::kReadOnly:
      return "ro";
    case Access::kReadWrite:
      return "rw";
    case Access::kWriteOnly:
      return "wo";
    case Access::kConst:
      return "const";
  }
  return "ro";
}

// A COB-ID that holds the node-ID is written as $NODEID plus its base.
bool holds_node_id(const Entry& e) {
  const bool pdo = in_pdo_range(e.index, object::kRpdoCommunication) ||
                   in_pdo_range(e.index, object::kTpdoCommunication);
  return (pdo && e.subindex == object::kPdoCobId) || (e.index == object::kEmcyCobId);
}

void write_entry(std::ostringstream& out, const Entry& e, const std::string& section,
                 const std::string& name, NodeId node) {
  out << "\n[" << section << "]\nParameterName=" << name
      << "\nObjectType=0x7\nDataType=" << data_type(e.type) << "\nAccessType=" << access(e.access)
      << "\nDefaultValue=";
  if (e.type == DataType::kVisibleString) {
    out << e.text;
  } else if (holds_node_id(e)) {
    out << "$NODEID+" << text::hex(static_cast<std::uint32_t>(e.value - node), 0);
  } else if (e.value < 0) {
    out << e.value;
  } else {
    out << text::hex(static_cast<std::uint32_t>(e.value), 0);
  }
  if (e.min) out << "\nLowLimit=" << *e.min;
  if (e.max) out << "\nHighLimit=" << *e.max;
  out << "\nPDOMapping=" << (e.pdo_mappable ? 1 : 0) << "\n";
}

}  // namespace

std::string write_eds(const ObjectDictionary& dictionary, const EdsDeviceInfo& info) {
  std::map<std::uint16_t, std::vector<const Entry*>> objects;
  for (const auto& [address, entry] : dictionary.entries())
    objects[address.first].push_back(&entry);
  std::vector<std::uint16_t> mandatory;
  std::vector<std::uint16_t> optional;
  std::vector<std::uint16_t> manufacturer;
  for (const auto& [index, entries] : objects) {
    if (index == object::kDeviceType || index == object::kErrorRegister ||
        index == object::kIdentity) {
      mandatory.push_back(index);
    } else if (index >= 0x2000 && index < 0x6000) {
      manufacturer.push_back(index);
    } else {
      optional.push_back(index);
    }
  }
  std::ostringstream out;
  out << "; " << info.product_name << ": written by abcd-plant --eds from its object dictionary\n"
      << "[FileInfo]\nFileName=" << info.file_name << "\nFileVersion=1\nFileRevision=0\n"
      << "EDSVersion=4.0\nDescription=" << info.product_name << "\n"
      << "\n[DeviceInfo]\nVendorName=" << info.vendor_name
      << "\nVendorNumber=" << text::hex(info.vendor_id, 8) << "\nProductName=" << info.product_name
      << "\nProductNumber=" << text::hex(info.product_code, 8)
      << "\nRevisionNumber=" << text::hex(info.revision, 8)
      << "\nBaudRate_125=1\nBaudRate_250=1\nBaudRate_500=1\nBaudRate_1000=1\n"
      << "SimpleBootUpMaster=0\nSimpleBootUpSlave=1\nGranularity=8\nNrOfRXPDO=2\nNrOfTXPDO=1\n"
      << "LSS_Supported=0\n";
  const auto list = [&out](const char* name, const std::vector<std::uint16_t>& indices) {
    out << "\n[" << name << "]\nSupportedObjects=" << indices.size() << "\n";
    for (std::size_t i = 0; i < indices.size(); ++i) {
      out << i + 1 << "=" << text::hex(indices[i], 4) << "\n";
    }
  };
  list("MandatoryObjects", mandatory);
  list("OptionalObjects", optional);
  list("ManufacturerObjects", manufacturer);
  for (const auto& [index, entries] : objects) {
    const std::string section = text::hex(index, 4).substr(2);
    const std::string name = object_name(index);
    if (entries.size() == 1 && entries.front()->subindex == 0) {
      write_entry(out, *entries.front(), section, name, info.node);
      continue;
    }
    out << "\n[" << section << "]\nParameterName=" << name
        << "\nObjectType=0x9\nSubNumber=" << entries.size() << "\n";
    for (const Entry* e : entries) {
      write_entry(out, *e, section + "sub" + text::hex(e->subindex, 0).substr(2),
                  e->subindex == 0 ? "Highest sub-index supported"
                                   : name + " sub " + std::to_string(e->subindex),
                  info.node);
    }
  }
  return out.str();
}

}  // namespace abcd::canopen
