// The identification math of the adaptive controller, as pure functions.
//
// Everything here works in "input units": the first-order plant T·y' = -y + k·u + z is
// described by the input that would hold each level in steady state, ℓ = (y - z) / k. In
// those units the band centre y* is μ*, the upper switching point ȳ is μ* + δ* and the
// lower one y̲ is μ* - δ*, with δ* = H / (2k) (the seed's (9) corrected, see
// docs/algorithm.md). A half-cycle driven by a constant input u from one switching point to
// the other then lasts
//
//     rising:  t⁺ = 2T·artanh(δ* / (u - μ*))      falling: t⁻ = 2T·artanh(δ* / (μ* - u))
//
// which is the seed's (11)-(12) written for any μ, not only μ = μ*.
#pragma once

#include <array>
#include <cstdint>
#include <optional>

#include "abcd/control/types.hpp"
#include "abcd/util/enum_names.hpp"

namespace abcd::control {

// One half of a control cycle: the level travelled between the two switching points under
// a constant input.
struct HalfCycle {
  double input = 0.0;
  Seconds duration = 0.0;
};

// A falling half followed by a rising one, or the other way round: the order does not
// matter to the math.
struct CycleMeasurement {
  HalfCycle falling;
  HalfCycle rising;

  [[nodiscard]] Seconds mean_duration() const { return 0.5 * (falling.duration + rising.duration); }
  [[nodiscard]] double amplitude() const { return 0.5 * (rising.input - falling.input); }
};

// The seed's (4) with the inputs that were actually applied: the time-weighted mean input
// of a cycle, which holds the cycle's mean level in steady state.
[[nodiscard]] double mean_input(const CycleMeasurement& cycle);

enum class SettlingRule : std::uint8_t {
  kModelExact,     // apply μ* ∓ κδ* until the model reaches y* (default)
  kHalfPredicted,  // the seed's 0.5·t_p
};

inline constexpr std::array<EnumName<SettlingRule>, 2> kSettlingRuleNames{{
    {SettlingRule::kModelExact, "model"},
    {SettlingRule::kHalfPredicted, "half-predicted"},
}};
constexpr const auto& enum_names(SettlingRule /*tag*/) {
  return kSettlingRuleNames;
}

enum class Edge { kLower, kUpper };

// What the controller has learned about the plant. A finite time constant is the
// first-order model; an infinite one is the integrating limit, which the identification
// falls back to when (12) has no root.
struct LearnedModel {
  double mu_star = 0.0;
  double delta_star = 0.0;
  Seconds time_constant = kNever;
  // Integrating limit only: input·seconds needed to cross the whole band (2δ*T as T → ∞).
  double crossing_effort = 0.0;

  [[nodiscard]] bool integrating() const { return time_constant == kNever; }
  // k / (0.5·H), the seed's gain ratio.
  [[nodiscard]] double gain_ratio() const { return delta_star > 0.0 ? 1.0 / delta_star : 0.0; }

  // Time to travel from one switching point to the other under input u; kNever when the
  // model says u cannot get there.
  [[nodiscard]] Seconds rise_time(double u) const;
  [[nodiscard]] Seconds fall_time(double u) const;
  // Time for the settling move: from `from` under input u until the model reaches y*.
  [[nodiscard]] Seconds settle_time(Edge from, double u, SettlingRule rule) const;
  // Worst case time for the level to leave the band from y* when the input stays at u.
  [[nodiscard]] Seconds time_to_leave_band(double u) const;
};

// μ* and δ* from one complete cycle when the time constant is known: the two half-cycle
// equations in two unknowns (for an integrating model, T = kNever, the mean input is exact).
// Empty when the measurement contradicts the model (non-positive durations, equal inputs).
[[nodiscard]] std::optional<LearnedModel> estimate_from_cycle(const CycleMeasurement& cycle,
                                                              Seconds time_constant);

// The seed's (12), generalised to cycles that are not symmetric: the T at which both cycles
// give the same δ*. `wide` must have the larger amplitude. Empty when there is no root,
// which happens when the plant is (near) integrating or noise hides the difference.
[[nodiscard]] std::optional<Seconds> identify_time_constant(const CycleMeasurement& wide,
                                                            const CycleMeasurement& narrow);

}  // namespace abcd::control
