// One table of names per enum, read both ways: the YAML reader parses with it and to_yaml,
// the logs and the command lines print with it, so a name cannot be spelled twice.
//
// An enum takes part by declaring, next to itself (found by argument-dependent lookup),
//
//   constexpr const auto& enum_names(Colour) { return kColourNames; }
//
// where kColourNames is a std::array<EnumName<Colour>, N> listing every value once.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <type_traits>

namespace abcd {

template <typename Enum>
struct EnumName {
  Enum value;
  std::string_view name;
};

template <typename Enum>
concept NamedEnum = std::is_enum_v<Enum> && requires(Enum e) {
  enum_names(e);
};

template <NamedEnum Enum>
[[nodiscard]] constexpr std::string_view enum_name(Enum value) {
  for (const auto& entry : enum_names(value)) {
    if (entry.value == value) return entry.name;
  }
  return "?";  // a value cast from a number outside the enum
}

template <NamedEnum Enum>
[[nodiscard]] constexpr std::optional<Enum> enum_from_name(std::string_view name) {
  for (const auto& entry : enum_names(Enum{})) {
    if (entry.name == name) return entry.value;
  }
  return std::nullopt;
}

// "a, b, c": the names for an error message or a command line's help.
template <NamedEnum Enum>
[[nodiscard]] std::string enum_choices() {
  std::string choices;
  for (const auto& entry : enum_names(Enum{})) {
    if (!choices.empty()) choices += ", ";
    choices += entry.name;
  }
  return choices;
}

}  // namespace abcd
