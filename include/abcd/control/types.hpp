// Vocabulary shared by the controllers, the plant models and the simulator.
//
// Time is a monotonic timeline in seconds (a double): the controllers never read a clock,
// they are handed the time of each event. The origin is arbitrary; only differences matter.
#pragma once

#include <algorithm>
#include <limits>
#include <stdexcept>
#include <string>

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
  // Upper switch wet while the lower one is dry cannot happen with liquid between them.
  [[nodiscard]] bool impossible() const { return upper && !lower; }
  friend bool operator==(const SwitchState&, const SwitchState&) = default;
};

// The actuator's range [min, max] with 0 <= min < max (the seed's [u_, u^]).
struct ActuatorRange {
  double min = 0.0;
  double max = 10.0;

  [[nodiscard]] double clamp(double u) const { return std::clamp(u, min, max); }
  [[nodiscard]] double span() const { return max - min; }
  [[nodiscard]] double mid() const { return 0.5 * (min + max); }
  void validate() const {
    if (!(min >= 0.0) || !(max > min)) {
      throw std::invalid_argument("actuator range needs 0 <= min < max");
    }
  }
  friend bool operator==(const ActuatorRange&, const ActuatorRange&) = default;
};

}  // namespace abcd
