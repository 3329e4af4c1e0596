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
#include <span>

#include "abcd/core/enum_names.hpp"
#include "abcd/core/types.hpp"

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
  // The pump moves nothing at or below this input (0: no dead band found). Above it the
  // plant is linear in u, so every formula here holds with u replaced by max(u, dead_input).
  double dead_input = 0.0;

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
  // What the plant responds to when u is applied.
  [[nodiscard]] double effective(double u) const { return u > dead_input ? u : dead_input; }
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

// A pump with a dead band, seen through falling halves that all ran with the pump moving
// nothing: their inputs say nothing of what the plant got, so (12) would be solved with the
// wrong inputs. The rising halves alone, at three or more different inputs, fix T, μ* and
// δ* (each gives δ* = (u − μ*)·tanh(t⁺/2T)); the falling duration `pump_off_fall` then
// gives the input that acted, which is the dead input: d = μ* − δ*·coth(t⁻/2T). Empty when
// the rising halves are too few or do not fit one first-order model.
[[nodiscard]] std::optional<LearnedModel> identify_with_dead_input(
    std::span<const HalfCycle> rising, Seconds pump_off_fall);

// The integrating limit of identify_with_dead_input: a pit whose inflow does not depend on
// the level, emptied by a pump that moves nothing below its dead input. Each rising half
// crosses the band at a rate in proportion to how far its input lies above μ*, so its
// reciprocal duration is a line in u, 1/t⁺ = (u − μ*)/E with E the crossing effort; two
// inputs fix it, a third checks it. The pump-off fall then gives the input that acted,
// d = μ* − E/t⁻. Empty when the rising halves do not lie on one line to a few percent.
[[nodiscard]] std::optional<LearnedModel> identify_integrating_with_dead_input(
    std::span<const HalfCycle> rising, Seconds pump_off_fall);

// A dead band under the wide cycle's fall only: that fall ran with the pump moving nothing
// at an input that is not what was applied, the narrow cycle's fall (at a higher input) felt
// the pump. The narrow cycle gives μ* and δ* for any T (estimate_from_cycle); T is where
// that model also predicts the wide cycle's rise, and the wide fall then gives the dead
// input. Empty when no T fits.
[[nodiscard]] std::optional<LearnedModel> identify_with_dead_wide_fall(
    const CycleMeasurement& wide, const CycleMeasurement& narrow);

// How well a model predicts measured rising halves: the RMS of (predicted − measured) /
// measured duration; kNever when it says one of them could not have happened.
[[nodiscard]] double rising_prediction_error(const LearnedModel& model,
                                             std::span<const HalfCycle> rising);

}  // namespace abcd::control
