#include "abcd/config/yaml_reader.hpp"

#include <cmath>
#include <fstream>
#include <sstream>
#include <string_view>

namespace abcd::config {
namespace {

std::string format_location(const std::string& source, int line, const std::string& key,
                            const std::string& message) {
  std::ostringstream out;
  out << source;
  if (line > 0) out << ':' << line;
  out << ": ";
  if (!key.empty()) out << key << ": ";
  out << message;
  return out.str();
}

std::string describe(const Range& range) {
  std::ostringstream out;
  out << (range.min_exclusive ? "(" : "[") << range.min << ", " << range.max << "]";
  return out.str();
}

// The length of the UTF-8 sequence that `lead` starts (RFC 3629); 0 when no sequence starts
// with it (a continuation byte, an overlong two-byte lead, beyond U+10FFFF).
std::size_t utf8_sequence_length(unsigned char lead) {
  if (lead < 0x80) return 1;
  if (lead >= 0xC2 && lead <= 0xDF) return 2;
  if (lead >= 0xE0 && lead <= 0xEF) return 3;
  if (lead >= 0xF0 && lead <= 0xF4) return 4;
  return 0;
}

// Whether `sequence` (of its lead byte's length) encodes a code point the shortest way, and
// not a surrogate or one beyond U+10FFFF.
bool valid_utf8_sequence(std::string_view sequence) {
  const std::size_t length = sequence.size();
  const auto lead = static_cast<unsigned char>(sequence[0]);
  unsigned code = length == 1 ? lead : lead & (0x7FU >> length);
  for (std::size_t k = 1; k < length; ++k) {
    const auto next = static_cast<unsigned char>(sequence[k]);
    if ((next & 0xC0U) != 0x80U) return false;
    code = (code << 6U) | (next & 0x3FU);
  }
  const bool overlong = (length == 3 && code < 0x800) || (length == 4 && code < 0x10000);
  return !overlong && !(code >= 0xD800 && code <= 0xDFFF) && code <= 0x10FFFF;
}

// RFC 3629: no overlong forms, no surrogates, nothing above U+10FFFF.
bool valid_utf8(std::string_view text) {
  std::size_t i = 0;
  while (i < text.size()) {
    const std::size_t length = utf8_sequence_length(static_cast<unsigned char>(text[i]));
    if (length == 0 || i + length > text.size()) return false;
    if (!valid_utf8_sequence(text.substr(i, length))) return false;
    i += length;
  }
  return true;
}

}  // namespace

ConfigError::ConfigError(const std::string& source, int line, const std::string& key,
                         const std::string& message)
    : std::runtime_error(format_location(source, line, key, message)), line_(line), key_(key) {}

YAML::Node parse_yaml(const std::string& text, const std::string& source) {
  try {
    return YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw ConfigError(source, e.mark.line + 1, "", "invalid YAML: " + e.msg);
  }
}

std::string read_text_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path, 0, "", "cannot open file");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw ConfigError(path, 0, "", "cannot read file");
  return text.str();
}

YamlMap::YamlMap(const YAML::Node& node, std::string source, std::string path)
    : node_(node), source_(std::move(source)), path_(std::move(path)) {
  if (!node_.IsDefined() || node_.IsNull()) {
    node_ = YAML::Node(YAML::NodeType::Map);
  } else if (!node_.IsMap()) {
    throw error_here("must be a mapping of keys to values");
  }
}

int YamlMap::line() const {
  return node_.Mark().line >= 0 ? node_.Mark().line + 1 : 0;
}

std::string YamlMap::key_path(std::string_view key) const {
  return path_.empty() ? std::string(key) : path_ + "." + std::string(key);
}

int YamlMap::line_of(std::string_view key) const {
  for (const auto& entry : node_) {
    if (entry.first.Scalar() == key) return entry.first.Mark().line + 1;
  }
  return line();
}

ConfigError YamlMap::error(std::string_view key, const std::string& message) const {
  return {source_, line_of(key), key_path(key), message};
}

ConfigError YamlMap::error_here(const std::string& message) const {
  return {source_, line(), path_, message};
}

bool YamlMap::has(std::string_view key) const {
  for (const auto& entry : node_) {
    if (entry.first.Scalar() == key) return true;
  }
  return false;
}

bool YamlMap::holds_word(std::string_view key, std::string_view word) const {
  for (const auto& entry : node_) {
    if (entry.first.Scalar() == key)
      return entry.second.IsScalar() && entry.second.Scalar() == word;
  }
  return false;
}

YAML::Node YamlMap::value(std::string_view key) {
  used_.emplace(key);
  for (const auto& entry : node_) {
    if (entry.first.Scalar() == key) return entry.second;
  }
  return {};
}

double YamlMap::number(std::string_view key, Range range) {
  if (!has(key)) throw error_here("missing required key '" + std::string(key) + "'");
  const auto result = optional_number(key, range);
  return *result;
}

std::optional<double> YamlMap::optional_number(std::string_view key, Range range) {
  const YAML::Node node = value(key);
  if (!node.IsDefined() || node.IsNull()) return std::nullopt;
  double result = 0.0;
  if (!node.IsScalar() || !YAML::convert<double>::decode(node, result) || !std::isfinite(result)) {
    throw error(key,
                "expected a number, got '" +
                    (node.IsScalar() ? node.Scalar()
                                     : "a " + std::string(node.IsMap() ? "mapping" : "sequence")) +
                    "'");
  }
  const bool below = range.min_exclusive ? !(result > range.min) : !(result >= range.min);
  if (below || !(result <= range.max)) {
    std::ostringstream message;
    message << result << " is out of range " << describe(range);
    throw error(key, message.str());
  }
  return result;
}

double YamlMap::number_or(std::string_view key, double fallback, Range range) {
  return optional_number(key, range).value_or(fallback);
}

long YamlMap::integer_or(std::string_view key, long fallback, long min, long max) {
  const YAML::Node node = value(key);
  if (!node.IsDefined() || node.IsNull()) return fallback;
  long result = 0;
  if (!node.IsScalar() || !YAML::convert<long>::decode(node, result)) {
    throw error(key, "expected an integer, got '" + node.Scalar() + "'");
  }
  if (result < min || result > max) {
    throw error(key, std::to_string(result) + " is out of range [" + std::to_string(min) + ", " +
                         std::to_string(max) + "]");
  }
  return result;
}

bool YamlMap::boolean_or(std::string_view key, bool fallback) {
  const YAML::Node node = value(key);
  if (!node.IsDefined() || node.IsNull()) return fallback;
  bool result = false;
  if (!node.IsScalar() || !YAML::convert<bool>::decode(node, result)) {
    throw error(key, "expected true or false, got '" + node.Scalar() + "'");
  }
  return result;
}

std::string YamlMap::string(std::string_view key) {
  if (!has(key)) throw error_here("missing required key '" + std::string(key) + "'");
  return string_or(key, "");
}

std::string YamlMap::string_or(std::string_view key, std::string fallback) {
  const YAML::Node node = value(key);
  if (!node.IsDefined() || node.IsNull()) return fallback;
  if (!node.IsScalar()) throw error(key, "expected a string");
  // yaml-cpp reads any bytes but writes only Unicode: a name it would print differently
  // from how it was read is refused.
  if (!valid_utf8(node.Scalar())) throw error(key, "is not valid UTF-8");
  return node.Scalar();
}

std::vector<std::string> YamlMap::strings(std::string_view key) {
  const YAML::Node node = value(key);
  std::vector<std::string> result;
  if (!node.IsDefined() || node.IsNull()) return result;
  if (!node.IsSequence()) throw error(key, "must be a list of strings");
  for (std::size_t i = 0; i < node.size(); ++i) {
    const std::string element = key_path(key) + "[" + std::to_string(i) + "]";
    if (!node[i].IsScalar()) {
      throw ConfigError(source_, node[i].Mark().line + 1, element, "expected a string");
    }
    if (!valid_utf8(node[i].Scalar())) {
      throw ConfigError(source_, node[i].Mark().line + 1, element, "is not valid UTF-8");
    }
    result.push_back(node[i].Scalar());
  }
  return result;
}

YamlMap YamlMap::map(std::string_view key) {
  if (!has(key)) throw error_here("missing required key '" + std::string(key) + "'");
  return map_or_empty(key);
}

YamlMap YamlMap::map_or_empty(std::string_view key) {
  const YAML::Node node = value(key);
  if (node.IsDefined() && !node.IsNull() && !node.IsMap()) {
    throw error(key, "must be a mapping of keys to values");
  }
  return {node, source_, key_path(key)};
}

std::vector<YamlMap> YamlMap::sequence_of_maps(std::string_view key) {
  const YAML::Node node = value(key);
  std::vector<YamlMap> result;
  if (!node.IsDefined() || node.IsNull()) return result;
  if (!node.IsSequence()) throw error(key, "must be a list");
  for (std::size_t i = 0; i < node.size(); ++i) {
    result.emplace_back(node[i], source_, key_path(key) + "[" + std::to_string(i) + "]");
  }
  return result;
}

void YamlMap::finish() const {
  for (const auto& entry : node_) {
    const std::string& key = entry.first.Scalar();
    if (!used_.contains(key)) {
      throw ConfigError(source_, entry.first.Mark().line + 1, key_path(key), "unknown key");
    }
  }
}

}  // namespace abcd::config
