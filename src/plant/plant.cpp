#include "abcd/plant/plant.hpp"

#include <algorithm>
#include <array>
#include <boost/math/quadrature/gauss_kronrod.hpp>
#include <boost/math/tools/roots.hpp>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>

namespace abcd::plant {
namespace {

void require_positive(double value, std::string_view name) {
  if (!(value > 0.0) || !std::isfinite(value)) {
    throw std::invalid_argument(std::string(name) + " must be a positive number");
  }
}

void require_non_negative(double value, std::string_view name) {
  if (!(value >= 0.0) || !std::isfinite(value)) {
    throw std::invalid_argument(std::string(name) + " must be a non-negative number");
  }
}

void require_finite(double value, std::string_view name) {
  if (!std::isfinite(value)) throw std::invalid_argument(std::string(name) + " must be finite");
}

}  // namespace

double Plant::squared_error_integral(Seconds dt, double u, double reference) const {
  if (!(dt > 0.0)) return 0.0;
  const auto error = [&](double s) {
    const double e = level_after(s, u) - reference;
    return e * e;
  };
  return boost::math::quadrature::gauss_kronrod<double, 15>::integrate(error, 0.0, dt, 10, 1e-9);
}

// ---------------------------------------------------------------------------- first order

FirstOrderPlant::FirstOrderPlant(Seconds time_constant, double gain, double offset, double level,
                                 Duty duty, double dead_input)
    : time_constant_(time_constant),
      gain_(gain),
      offset_(offset),
      level_(level),
      duty_(duty),
      dead_input_(dead_input) {
  require_positive(time_constant, "T");
  require_non_negative(dead_input, "dead_input");
  require_positive(gain, "k");
  require_finite(offset, "z");
  require_finite(level, "y0");
}

double FirstOrderPlant::level_after(Seconds dt, double u) const {
  const double target = steady_state(u);
  return target + (level_ - target) * std::exp(-dt / time_constant_);
}

Seconds FirstOrderPlant::time_to_reach(double target, double u) const {
  if (target == level_) return 0.0;
  const double from = level_ - steady_state(u);
  const double to = target - steady_state(u);
  if (from * to <= 0.0 || std::abs(to) >= std::abs(from)) return kNever;
  return time_constant_ * std::log(from / to);
}

double FirstOrderPlant::squared_error_integral(Seconds dt, double u, double reference) const {
  // e(t) = a + b·exp(−t/T): the integral of its square in closed form.
  const double a = steady_state(u) - reference;
  const double b = level_ - steady_state(u);
  const double T = time_constant_;
  return a * a * dt + 2.0 * a * b * T * -std::expm1(-dt / T) +
         b * b * 0.5 * T * -std::expm1(-2.0 * dt / T);
}

std::span<const std::string_view> FirstOrderPlant::parameter_names() const {
  static constexpr std::array<std::string_view, 3> kNames{"k", "z", "T"};
  return kNames;
}

void FirstOrderPlant::set_parameter(std::string_view name, double value) {
  if (name == "k") {
    require_positive(value, name);
    gain_ = value;
  } else if (name == "z") {
    require_finite(value, name);
    offset_ = value;
  } else if (name == "T") {
    require_positive(value, name);
    time_constant_ = value;
  } else {
    throw std::invalid_argument("first-order plant has no parameter '" + std::string(name) + "'");
  }
}

// ---------------------------------------------------------------------------- tank

TankPlant::TankPlant(TankParams params, double level) : params_(params), level_(level) {
  require_finite(params.outlet_level, "outlet_level");
  require_positive(params.outflow_coefficient, "outflow_coefficient");
  require_positive(params.max_inflow, "max_inflow");
  require_positive(params.max_input - params.dead_input, "max_input - dead_input");
  require_finite(level, "y0");
}

double TankPlant::inflow(double u) const {
  if (u <= params_.dead_input) return 0.0;
  return params_.max_inflow * (u - params_.dead_input) / (params_.max_input - params_.dead_input);
}

Seconds TankPlant::draining_time(double root0, double root1, double inflow_rate) const {
  // With s = √(y − outlet): s' = (q − c·s) / (2s), whose time integral is closed form.
  const double c = params_.outflow_coefficient;
  if (inflow_rate == 0.0) return 2.0 * (root0 - root1) / c;
  return -2.0 * (root1 - root0) / c -
         2.0 * inflow_rate / (c * c) *
             std::log((inflow_rate - c * root1) / (inflow_rate - c * root0));
}

double TankPlant::level_after(Seconds dt, double u) const {
  const double q = inflow(u);
  double height = level_ - params_.outlet_level;
  double remaining = dt;
  if (height < 0.0) {
    if (q == 0.0) return level_;
    const Seconds to_outlet = -height / q;
    if (remaining <= to_outlet) return level_ + q * remaining;
    remaining -= to_outlet;
    height = 0.0;
  }
  const double c = params_.outflow_coefficient;
  const double root0 = std::sqrt(height);
  if (q == 0.0) {
    const double root = std::max(0.0, root0 - 0.5 * c * remaining);
    return params_.outlet_level + root * root;
  }
  const double equilibrium = q / c;
  if (root0 == equilibrium || remaining <= 0.0) return params_.outlet_level + height;
  const auto time_left = [&](double root) { return draining_time(root0, root, q) - remaining; };
  // Bracket the root between the start and a point close enough to the equilibrium that
  // the trajectory takes longer than dt to get there.
  double far = root0;
  double gap = equilibrium - root0;
  double at_far = -remaining;
  for (int halvings = 0; halvings < 60 && at_far < 0.0; ++halvings) {
    gap *= 0.5;
    far = equilibrium - gap;
    at_far = time_left(far);
  }
  // Not there even within rounding of the equilibrium: the level is the equilibrium.
  if (!(at_far >= 0.0) || !std::isfinite(at_far)) return params_.outlet_level + far * far;
  std::uintmax_t iterations = 100;
  const bool filling = far > root0;
  const auto [lo, hi] = boost::math::tools::toms748_solve(
      time_left, filling ? root0 : far, filling ? far : root0, filling ? -remaining : at_far,
      filling ? at_far : -remaining, boost::math::tools::eps_tolerance<double>(50), iterations);
  const double root = 0.5 * (lo + hi);
  return params_.outlet_level + root * root;
}

Seconds TankPlant::time_to_reach(double target, double u) const {
  if (target == level_) return 0.0;
  const double q = inflow(u);
  const double from = level_ - params_.outlet_level;
  const double to = target - params_.outlet_level;
  Seconds below_outlet = 0.0;
  double start = from;
  if (from < 0.0) {
    if (to < from || q == 0.0) return kNever;
    if (to <= 0.0) return (to - from) / q;
    below_outlet = -from / q;
    start = 0.0;
  }
  if (to < 0.0) return kNever;
  const double root0 = std::sqrt(start);
  const double root1 = std::sqrt(to);
  if (q == 0.0) return root1 < root0 ? below_outlet + draining_time(root0, root1, 0.0) : kNever;
  const double equilibrium = q / params_.outflow_coefficient;
  const bool between =
      (root0 <= root1 && root1 < equilibrium) || (equilibrium < root1 && root1 <= root0);
  if (!between) return kNever;
  return below_outlet + draining_time(root0, root1, q);
}

double TankPlant::steady_state(double u) const {
  const double root = inflow(u) / params_.outflow_coefficient;
  return params_.outlet_level + root * root;
}

FirstOrderApproximation TankPlant::linearized_at(double level) const {
  const double root = std::sqrt(std::max(level - params_.outlet_level, 1e-9));
  const double c = params_.outflow_coefficient;
  const double slope = params_.max_inflow / (params_.max_input - params_.dead_input);
  FirstOrderApproximation approximation;
  approximation.time_constant = 2.0 * root / c;
  approximation.gain = approximation.time_constant * slope;
  const double holding_input = params_.dead_input + c * root / slope;
  approximation.offset = level - approximation.gain * holding_input;
  return approximation;
}

double TankPlant::external_flow() const {
  return params_.outflow_coefficient * std::sqrt(std::max(level_ - params_.outlet_level, 0.0));
}

std::span<const std::string_view> TankPlant::parameter_names() const {
  static constexpr std::array<std::string_view, 2> kNames{"outflow_coefficient", "max_inflow"};
  return kNames;
}

void TankPlant::set_parameter(std::string_view name, double value) {
  if (name == "outflow_coefficient") {
    require_positive(value, name);
    params_.outflow_coefficient = value;
  } else if (name == "max_inflow") {
    require_positive(value, name);
    params_.max_inflow = value;
  } else {
    throw std::invalid_argument("tank plant has no parameter '" + std::string(name) + "'");
  }
}

// ---------------------------------------------------------------------------- sump

SumpPlant::SumpPlant(SumpParams params, double level) : params_(params), level_(level) {
  require_non_negative(params.inflow, "inflow");
  require_positive(params.max_outflow, "max_outflow");
  require_positive(params.max_input - params.dead_input, "max_input - dead_input");
  require_finite(params.floor_level, "floor_level");
  require_finite(level, "y0");
  level_ = std::max(level, params.floor_level);
}

double SumpPlant::outflow(double u) const {
  if (u <= params_.dead_input) return 0.0;
  return params_.max_outflow * (std::min(u, params_.max_input) - params_.dead_input) /
         (params_.max_input - params_.dead_input);
}

double SumpPlant::level_after(Seconds dt, double u) const {
  return std::max(params_.floor_level, level_ + rate(u) * dt);
}

Seconds SumpPlant::time_to_reach(double target, double u) const {
  if (target == level_) return 0.0;
  if (target < params_.floor_level) return kNever;
  const Seconds t = (target - level_) / rate(u);
  return t > 0.0 && std::isfinite(t) ? t : kNever;
}

double SumpPlant::steady_state(double u) const {
  const double r = rate(u);
  if (r > 0.0) return std::numeric_limits<double>::infinity();
  return r < 0.0 ? params_.floor_level : level_;
}

FirstOrderApproximation SumpPlant::linearized_at(double level) const {
  FirstOrderApproximation approximation;
  approximation.time_constant = kNever;
  approximation.gain = -params_.max_outflow / (params_.max_input - params_.dead_input);
  approximation.offset = level;
  return approximation;
}

std::span<const std::string_view> SumpPlant::parameter_names() const {
  static constexpr std::array<std::string_view, 2> kNames{"inflow", "max_outflow"};
  return kNames;
}

void SumpPlant::set_parameter(std::string_view name, double value) {
  if (name == "inflow") {
    require_non_negative(value, name);
    params_.inflow = value;
  } else if (name == "max_outflow") {
    require_positive(value, name);
    params_.max_outflow = value;
  } else {
    throw std::invalid_argument("sump plant has no parameter '" + std::string(name) + "'");
  }
}

}  // namespace abcd::plant
