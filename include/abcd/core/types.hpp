// Vocabulary shared by every layer (the controllers, the plant models, CANopen, the daemon,
// the bridge and the simulator), below all of them: time, the switches, duty, actuator range.
//
// Time is a monotonic timeline in seconds (a double): the controllers never read a clock,
// they are handed the time of each event. The origin is arbitrary; only differences matter.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>

#include "abcd/core/enum_names.hpp"

namespace abcd {

using Seconds = double;

inline constexpr Seconds kNever = std::numeric_limits<Seconds>::infinity();

// The two float switches. `lower` is s1 and `upper` is s2 of the seed's (2): true means
// the liquid is at or above the switch.
struct SwitchState {
  bool lower = false;
  bool upper = false;

  [[nodiscard]] bool both_on() const { return lower && upper; }
  [[nodiscard]] bool both_off() const { return !lower && !upper; }
  // The level between the switches: the one state in which constant output may be held.
  [[nodiscard]] bool in_band() const { return lower && !upper; }
  // Upper switch wet while the lower one is dry cannot happen with liquid between them.
  [[nodiscard]] bool impossible() const { return upper && !lower; }
  friend bool operator==(const SwitchState&, const SwitchState&) = default;
};

// What the pump does to the level: `fill` raises it (a cistern, a header tank), `empty`
// lowers it (a sump, a lift station, a cellar pit).
enum class Duty : std::uint8_t { kFill, kEmpty };

inline constexpr std::array<EnumName<Duty>, 2> kDutyNames{{
    {Duty::kFill, "fill"},
    {Duty::kEmpty, "empty"},
}};
constexpr const auto& enum_names(Duty /*tag*/) {
  return kDutyNames;
}

// The switches as a filling controller needs them. An emptying plant,
// T·y' = −y − k·u + z, is a filling one in the mirrored level −y: T·(−y)' = −(−y) + k·u − z.
// Mirroring swaps the switches and inverts them: the mirrored lower switch is wet when the
// real upper one is dry. An impossible combination stays impossible.
[[nodiscard]] constexpr SwitchState as_filling(SwitchState switches, Duty duty) {
  if (duty == Duty::kFill) return switches;
  return {!switches.upper, !switches.lower};
}

// The actuator's range [min, max] with 0 <= min < max (the seed's [u_, u^]).
struct ActuatorRange {
  double min = 0.0;
  double max = 10.0;
  // A pump against a static head, or a drive with a minimum frequency, moves nothing at or
  // below this output. At or below min it says nothing: the controller finds a dead band
  // that nobody configured from the switching times.
  double min_effective = 0.0;

  [[nodiscard]] double clamp(double u) const { return std::clamp(u, min, max); }
  [[nodiscard]] double span() const { return max - min; }
  [[nodiscard]] double mid() const { return 0.5 * (min + max); }
  // The lowest output known to act: every output at or below it does what min does.
  [[nodiscard]] double effective_floor() const { return std::max(min, min_effective); }
  void validate() const {
    if (!(min >= 0.0) || !(max > min)) {
      throw std::invalid_argument("actuator range needs 0 <= min < max");
    }
    if (!(min_effective >= 0.0) || !(min_effective < max)) {
      throw std::invalid_argument("actuator min_effective needs 0 <= min_effective < max");
    }
  }
  friend bool operator==(const ActuatorRange&, const ActuatorRange&) = default;
};

}  // namespace abcd
