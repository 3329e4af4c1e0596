// Strict reading of YAML mappings: every key is expected, typed and range-checked, and every
// error names the file, the line and the key's full path. Shared by the scenario format and
// the daemon's configuration.
#pragma once

#include <yaml-cpp/yaml.h>

#include <limits>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "abcd/core/enum_names.hpp"

namespace abcd::config {

class ConfigError : public std::runtime_error {
 public:
  ConfigError(const std::string& source, int line, const std::string& key,
              const std::string& message);
  [[nodiscard]] int line() const { return line_; }
  [[nodiscard]] const std::string& key() const { return key_; }

 private:
  int line_;
  std::string key_;
};

// Parses YAML text; a syntax error becomes a ConfigError with yaml-cpp's line.
[[nodiscard]] YAML::Node parse_yaml(const std::string& text, const std::string& source);
// The whole text of a file; a missing or unreadable file is a ConfigError.
[[nodiscard]] std::string read_text_file(const std::string& path);

struct Range {
  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
  bool min_exclusive = false;
  static Range positive() { return {0.0, std::numeric_limits<double>::infinity(), true}; }
  static Range non_negative() { return {0.0, std::numeric_limits<double>::infinity(), false}; }
  static Range between(double lo, double hi) { return {lo, hi, false}; }
};

class YamlMap {
 public:
  // `node` must be a mapping (or null, read as empty); `path` is the key path for messages.
  YamlMap(const YAML::Node& node, std::string source, std::string path);

  [[nodiscard]] bool has(std::string_view key) const;
  // Whether the key's value is the scalar `word` (for a key that takes a number or a word);
  // the key is not read by this.
  [[nodiscard]] bool holds_word(std::string_view key, std::string_view word) const;
  [[nodiscard]] double number(std::string_view key, Range range);
  [[nodiscard]] double number_or(std::string_view key, double fallback, Range range);
  [[nodiscard]] std::optional<double> optional_number(std::string_view key, Range range);
  [[nodiscard]] long integer_or(std::string_view key, long fallback, long min, long max);
  [[nodiscard]] bool boolean_or(std::string_view key, bool fallback);
  [[nodiscard]] std::string string(std::string_view key);
  [[nodiscard]] std::string string_or(std::string_view key, std::string fallback);
  // One of the names in the enum's table (abcd/core/enum_names.hpp).
  template <NamedEnum Enum>
  [[nodiscard]] Enum enum_or(std::string_view key, Enum fallback) {
    const std::string name = string_or(key, std::string(enum_name(fallback)));
    if (const auto value = enum_from_name<Enum>(name)) return *value;
    throw error(key, "'" + name + "' is not one of: " + enum_choices<Enum>());
  }
  [[nodiscard]] YamlMap map(std::string_view key);
  [[nodiscard]] YamlMap map_or_empty(std::string_view key);
  // A sequence of strings; absent or null: none.
  [[nodiscard]] std::vector<std::string> strings(std::string_view key);
  // Each element of a sequence, which must be a mapping.
  [[nodiscard]] std::vector<YamlMap> sequence_of_maps(std::string_view key);

  // Throws for the first key that was never read: an unknown key.
  void finish() const;
  [[nodiscard]] ConfigError error(std::string_view key, const std::string& message) const;
  [[nodiscard]] ConfigError error_here(const std::string& message) const;
  [[nodiscard]] const std::string& path() const { return path_; }
  [[nodiscard]] const std::string& source() const { return source_; }
  [[nodiscard]] int line() const;

 private:
  [[nodiscard]] YAML::Node value(std::string_view key);
  [[nodiscard]] std::string key_path(std::string_view key) const;
  [[nodiscard]] int line_of(std::string_view key) const;

  YAML::Node node_;
  std::string source_;
  std::string path_;
  std::set<std::string, std::less<>> used_;
};

}  // namespace abcd::config
