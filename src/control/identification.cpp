#include "abcd/control/identification.hpp"

#include <algorithm>
#include <boost/math/tools/roots.hpp>
#include <cmath>
#include <cstdint>

namespace abcd::control {
namespace {

double coth(double x) {
  return 1.0 / std::tanh(x);
}

// δ* implied by one cycle if the time constant were T.
double delta_star_for(const CycleMeasurement& c, Seconds T) {
  const double span = c.rising.input - c.falling.input;
  return span / (coth(c.rising.duration / (2.0 * T)) + coth(c.falling.duration / (2.0 * T)));
}

bool plausible(const CycleMeasurement& c) {
  return c.rising.duration > 0.0 && c.falling.duration > 0.0 && c.rising.input > c.falling.input &&
         std::isfinite(c.rising.duration) && std::isfinite(c.falling.duration);
}

// Time for a first-order approach from `distance_start` to `distance_end` from its steady
// state (both the same sign, |end| < |start|).
Seconds exponential_time(Seconds T, double distance_start, double distance_end) {
  if (distance_start * distance_end <= 0.0 || std::abs(distance_end) >= std::abs(distance_start)) {
    return distance_end == distance_start ? 0.0 : kNever;
  }
  return T * std::log(distance_start / distance_end);
}

}  // namespace

double mean_input(const CycleMeasurement& cycle) {
  const Seconds total = cycle.falling.duration + cycle.rising.duration;
  return (cycle.falling.input * cycle.falling.duration +
          cycle.rising.input * cycle.rising.duration) /
         total;
}

Seconds LearnedModel::rise_time(double u) const {
  const double drive = u - mu_star;
  if (integrating()) return drive > 0.0 ? crossing_effort / drive : kNever;
  if (drive <= delta_star) return kNever;
  return 2.0 * time_constant * std::atanh(delta_star / drive);
}

Seconds LearnedModel::fall_time(double u) const {
  const double drive = mu_star - u;
  if (integrating()) return drive > 0.0 ? crossing_effort / drive : kNever;
  if (drive <= delta_star) return kNever;
  return 2.0 * time_constant * std::atanh(delta_star / drive);
}

Seconds LearnedModel::settle_time(Edge from, double u, SettlingRule rule) const {
  const bool downwards = from == Edge::kUpper;
  const double drive = downwards ? mu_star - u : u - mu_star;
  if (drive <= 0.0) return kNever;
  if (integrating()) return 0.5 * crossing_effort / drive;
  if (rule == SettlingRule::kHalfPredicted) {
    const Seconds crossing = downwards ? fall_time(u) : rise_time(u);
    if (std::isfinite(crossing)) return 0.5 * crossing;
  }
  // In input units the level starts δ* beyond μ* on the far side of the steady state u.
  return exponential_time(time_constant, delta_star + drive, drive);
}

Seconds LearnedModel::time_to_leave_band(double u) const {
  const double drive = std::abs(u - mu_star);
  if (integrating()) return drive > 0.0 ? 0.5 * crossing_effort / drive : kNever;
  if (drive <= delta_star) return kNever;
  return exponential_time(time_constant, drive, drive - delta_star);
}

std::optional<LearnedModel> estimate_from_cycle(const CycleMeasurement& cycle,
                                                Seconds time_constant) {
  if (!plausible(cycle) || !(time_constant > 0.0)) return std::nullopt;
  LearnedModel model;
  model.time_constant = time_constant;
  if (time_constant == kNever) {
    model.mu_star = mean_input(cycle);
    model.crossing_effort = (cycle.rising.input - model.mu_star) * cycle.rising.duration;
    return model;
  }
  model.delta_star = delta_star_for(cycle, time_constant);
  model.mu_star =
      cycle.rising.input - model.delta_star * coth(cycle.rising.duration / (2.0 * time_constant));
  if (!(model.delta_star > 0.0) || !std::isfinite(model.mu_star)) return std::nullopt;
  return model;
}

std::optional<Seconds> identify_time_constant(const CycleMeasurement& wide,
                                              const CycleMeasurement& narrow) {
  if (!plausible(wide) || !plausible(narrow) || !(wide.amplitude() > narrow.amplitude())) {
    return std::nullopt;
  }
  const auto mismatch = [&](Seconds T) {
    return delta_star_for(wide, T) - delta_star_for(narrow, T);
  };
  const Seconds shortest = std::min({wide.rising.duration, wide.falling.duration,
                                     narrow.rising.duration, narrow.falling.duration});
  const Seconds longest = std::max({wide.rising.duration, wide.falling.duration,
                                    narrow.rising.duration, narrow.falling.duration});
  // For T → 0 every tanh saturates and the mismatch is the difference of the amplitudes,
  // which is positive. A root exists once the mismatch turns negative for some larger T;
  // beyond 10⁴ times the longest half-cycle the plant is indistinguishable from an integrator.
  const Seconds lower = shortest / 80.0;
  Seconds upper = longest;
  while (mismatch(upper) >= 0.0) {
    upper *= 2.0;
    if (upper > 1e4 * longest) return std::nullopt;
  }
  std::uintmax_t iterations = 100;
  const auto [a, b] = boost::math::tools::toms748_solve(
      mismatch, lower, upper, boost::math::tools::eps_tolerance<double>(48), iterations);
  return 0.5 * (a + b);
}

}  // namespace abcd::control
