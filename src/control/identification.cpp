#include "abcd/control/identification.hpp"

#include <algorithm>
#include <boost/math/tools/minima.hpp>
#include <boost/math/tools/roots.hpp>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>

namespace abcd::control {
namespace {

// A model fitted to rising halves must predict every one of them to a few percent, as clean
// switching times do.
constexpr double kRisingAgreement = 0.05;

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

// Weighted least squares of y = slope·x + intercept.
class LineFit {
 public:
  void add(double x, double y, double weight = 1.0) {
    w_ += weight;
    wx_ += weight * x;
    wxx_ += weight * x * x;
    wy_ += weight * y;
    wxy_ += weight * x * y;
  }
  struct Line {
    double slope = 0.0;
    double intercept = 0.0;
  };
  [[nodiscard]] std::optional<Line> solve() const {
    const double det = w_ * wxx_ - wx_ * wx_;
    if (!(det > 0.0)) return std::nullopt;
    return Line{(w_ * wxy_ - wx_ * wy_) / det, (wxx_ * wy_ - wx_ * wxy_) / det};
  }

 private:
  double w_ = 0.0;
  double wx_ = 0.0;
  double wxx_ = 0.0;
  double wy_ = 0.0;
  double wxy_ = 0.0;
};

// For a given T, each rising half gives δ* = a·(u − μ*) with a = tanh(t⁺/2T), a line in
// (μ*, δ*). Their least-squares point, judged by how well it predicts the measured
// durations (relative RMS error): the lines alone nearly coincide as T → 0, where any
// point fits them.
struct RisingFit {
  double mu_star = 0.0;
  double delta_star = 0.0;
  double disagreement = kNever;
};

RisingFit fit_rising(std::span<const HalfCycle> rising, Seconds T) {
  LineFit line;  // a·μ* + δ* = a·u: a line in a
  for (const HalfCycle& half : rising) {
    const double a = std::tanh(half.duration / (2.0 * T));
    line.add(a, a * half.input);
  }
  RisingFit fit;
  const auto solved = line.solve();
  if (!solved) return fit;
  fit.mu_star = solved->slope;
  fit.delta_star = solved->intercept;
  if (!(fit.delta_star > 0.0)) return fit;
  double squares = 0.0;
  for (const HalfCycle& half : rising) {
    const double drive = half.input - fit.mu_star;
    if (!(drive > fit.delta_star)) return fit;
    const Seconds predicted = 2.0 * T * std::atanh(fit.delta_star / drive);
    const double miss = (predicted - half.duration) / half.duration;
    squares += miss * miss;
  }
  fit.disagreement = std::sqrt(squares / static_cast<double>(rising.size()));
  return fit;
}

}  // namespace

double mean_input(const CycleMeasurement& cycle) {
  const Seconds total = cycle.falling.duration + cycle.rising.duration;
  return (cycle.falling.input * cycle.falling.duration +
          cycle.rising.input * cycle.rising.duration) /
         total;
}

Seconds LearnedModel::rise_time(double u) const {
  const double drive = effective(u) - mu_star;
  if (integrating()) return drive > 0.0 ? crossing_effort / drive : kNever;
  if (drive <= delta_star) return kNever;
  return 2.0 * time_constant * std::atanh(delta_star / drive);
}

Seconds LearnedModel::fall_time(double u) const {
  const double drive = mu_star - effective(u);
  if (integrating()) return drive > 0.0 ? crossing_effort / drive : kNever;
  if (drive <= delta_star) return kNever;
  return 2.0 * time_constant * std::atanh(delta_star / drive);
}

Seconds LearnedModel::settle_time(Edge from, double u, SettlingRule rule) const {
  const bool downwards = from == Edge::kUpper;
  u = effective(u);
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
  const double drive = std::abs(effective(u) - mu_star);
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

std::optional<LearnedModel> identify_with_dead_wide_fall(const CycleMeasurement& wide,
                                                         const CycleMeasurement& narrow) {
  if (!plausible(wide) || !plausible(narrow)) return std::nullopt;
  const auto mismatch = [&](Seconds T) {
    const auto model = estimate_from_cycle(narrow, T);
    if (!model) return std::numeric_limits<double>::quiet_NaN();
    return model->rise_time(wide.rising.input) - wide.rising.duration;
  };
  const Seconds shortest =
      std::min({wide.rising.duration, narrow.rising.duration, narrow.falling.duration});
  const Seconds longest =
      std::max({wide.rising.duration, narrow.rising.duration, narrow.falling.duration});
  const double lower = shortest / 20.0;
  const double upper = 100.0 * longest;
  constexpr int kScanPoints = 64;
  const double step = std::pow(upper / lower, 1.0 / (kScanPoints - 1));
  double previous_T = lower;
  double previous = mismatch(lower);
  for (int i = 1; i < kScanPoints; ++i) {
    const double T = lower * std::pow(step, i);
    const double current = mismatch(T);
    if (std::isfinite(previous) && std::isfinite(current) && previous * current <= 0.0) {
      std::uintmax_t iterations = 100;
      const auto [a, b] = boost::math::tools::toms748_solve(
          mismatch, previous_T, T, previous, current, boost::math::tools::eps_tolerance<double>(48),
          iterations);
      auto model = estimate_from_cycle(narrow, 0.5 * (a + b));
      if (!model) return std::nullopt;
      model->dead_input = model->mu_star - model->delta_star * coth(wide.falling.duration /
                                                                    (2.0 * model->time_constant));
      if (!std::isfinite(model->dead_input)) return std::nullopt;
      return model;
    }
    previous_T = T;
    previous = current;
  }
  return std::nullopt;
}

double rising_prediction_error(const LearnedModel& model, std::span<const HalfCycle> rising) {
  if (rising.empty()) return kNever;
  double squares = 0.0;
  for (const HalfCycle& half : rising) {
    const double miss = (model.rise_time(half.input) - half.duration) / half.duration;
    if (!std::isfinite(miss)) return kNever;
    squares += miss * miss;
  }
  return std::sqrt(squares / static_cast<double>(rising.size()));
}

std::optional<LearnedModel> identify_with_dead_input(std::span<const HalfCycle> rising,
                                                     Seconds pump_off_fall) {
  if (rising.size() < 3 || !(pump_off_fall > 0.0) || !std::isfinite(pump_off_fall)) {
    return std::nullopt;
  }
  const auto [lowest, highest] = std::ranges::minmax(rising, {}, &HalfCycle::input);
  // Three unknowns need three inputs that differ; two halves at one input add only noise.
  if (!(highest.input - lowest.input > 0.0)) return std::nullopt;
  Seconds shortest = kNever;
  Seconds longest = 0.0;
  for (const HalfCycle& half : rising) {
    if (!(half.duration > 0.0) || !std::isfinite(half.duration)) return std::nullopt;
    shortest = std::min(shortest, half.duration);
    longest = std::max(longest, half.duration);
  }
  // A coarse scan over T first (the disagreement can have more than one dip), then a
  // refinement around the best point. Beyond 100 times the longest half the plant is an
  // integrator, whose rising halves cannot tell a dead band from a gain.
  const double lower = shortest / 20.0;
  const double upper = 100.0 * longest;
  constexpr int kScanPoints = 64;
  const double step = std::pow(upper / lower, 1.0 / (kScanPoints - 1));
  int best = 0;
  double best_disagreement = kNever;
  for (int i = 0; i < kScanPoints; ++i) {
    const double d = fit_rising(rising, lower * std::pow(step, i)).disagreement;
    if (d < best_disagreement) {
      best_disagreement = d;
      best = i;
    }
  }
  if (best == 0 || best == kScanPoints - 1) return std::nullopt;
  std::uintmax_t iterations = 100;
  const auto [log_T, disagreement] = boost::math::tools::brent_find_minima(
      [&](double x) { return fit_rising(rising, std::exp(x)).disagreement; },
      std::log(lower * std::pow(step, best - 1)), std::log(lower * std::pow(step, best + 1)), 40,
      iterations);
  if (!(disagreement <= kRisingAgreement)) return std::nullopt;
  const Seconds T = std::exp(log_T);
  const RisingFit fit = fit_rising(rising, T);
  for (const HalfCycle& half : rising) {
    if (!(half.input - fit.mu_star > fit.delta_star)) return std::nullopt;
  }
  LearnedModel model;
  model.time_constant = T;
  model.mu_star = fit.mu_star;
  model.delta_star = fit.delta_star;
  model.dead_input = fit.mu_star - fit.delta_star * coth(pump_off_fall / (2.0 * T));
  if (!std::isfinite(model.dead_input)) return std::nullopt;
  return model;
}

std::optional<LearnedModel> identify_integrating_with_dead_input(std::span<const HalfCycle> rising,
                                                                 Seconds pump_off_fall) {
  if (rising.size() < 3 || !(pump_off_fall > 0.0) || !std::isfinite(pump_off_fall)) {
    return std::nullopt;
  }
  // The line 1/t = a·u + b by least squares on relative errors: each rate weighted by its
  // duration squared, so that a slow half counts as much as a fast one.
  LineFit line;
  for (const HalfCycle& half : rising) {
    if (!(half.duration > 0.0) || !std::isfinite(half.duration)) return std::nullopt;
    line.add(half.input, 1.0 / half.duration, half.duration * half.duration);
  }
  const auto solved = line.solve();
  if (!solved || !(solved->slope > 0.0)) return std::nullopt;
  const double slope = solved->slope;
  const double intercept = solved->intercept;
  LearnedModel model;
  model.time_constant = kNever;
  model.crossing_effort = 1.0 / slope;
  model.mu_star = -intercept / slope;
  if (!(rising_prediction_error(model, rising) <= kRisingAgreement)) return std::nullopt;
  model.dead_input = model.mu_star - model.crossing_effort / pump_off_fall;
  if (!std::isfinite(model.dead_input)) return std::nullopt;
  return model;
}

}  // namespace abcd::control
