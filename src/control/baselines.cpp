#include "abcd/control/baselines.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace abcd::control {

OnOffController::OnOffController(ActuatorRange range, Duty duty)
    : range_(range), duty_(duty), output_(range.min) {
  range_.validate();
}

void OnOffController::start(Seconds t, SwitchState switches) {
  output_ = range_.min;
  on_switches(t, switches);
}

void OnOffController::on_switches(Seconds /*t*/, SwitchState switches) {
  switches = as_filling(switches, duty_);
  if (switches.both_off()) output_ = range_.max;
  if (switches.both_on()) output_ = range_.min;
}

PiParams PiParams::simc(double plant_gain, Seconds plant_time_constant, double setpoint,
                        double tau_c_factor, Seconds sample_time) {
  if (!(plant_gain != 0.0) || !std::isfinite(plant_gain) || !(plant_time_constant > 0.0) ||
      !(tau_c_factor > 0.0) || !(sample_time > 0.0)) {
    throw std::invalid_argument(
        "SIMC tuning needs a non-zero gain and a positive time constant, factor and "
        "sample time");
  }
  const Seconds tau_c = tau_c_factor * plant_time_constant;
  PiParams params;
  params.setpoint = setpoint;
  params.gain = plant_time_constant / (plant_gain * tau_c);
  params.integral_time = std::min(plant_time_constant, 4.0 * tau_c);
  params.sample_time = sample_time;
  return params;
}

PiParams PiParams::simc_integrating(double rate_gain, Seconds tau_c, double setpoint,
                                    Seconds sample_time) {
  if (!(rate_gain != 0.0) || !std::isfinite(rate_gain) || !(tau_c > 0.0) || !std::isfinite(tau_c) ||
      !(sample_time > 0.0)) {
    throw std::invalid_argument(
        "SIMC tuning of an integrating plant needs a non-zero gain and a positive τc and "
        "sample time");
  }
  PiParams params;
  params.setpoint = setpoint;
  params.gain = 1.0 / (rate_gain * tau_c);
  params.integral_time = 4.0 * tau_c;
  params.sample_time = sample_time;
  return params;
}

PiController::PiController(ActuatorRange range, PiParams params)
    : range_(range), params_(params), integral_(range.min), output_(range.min) {
  range_.validate();
  if (!(params_.gain != 0.0) || !std::isfinite(params_.gain) || !(params_.integral_time > 0.0) ||
      !(params_.sample_time > 0.0)) {
    throw std::invalid_argument("PI gain must be non-zero, integral_time and sample_time positive");
  }
}

void PiController::start(Seconds t, SwitchState /*switches*/) {
  integral_ = range_.min;
  next_sample_ = t;
  on_deadline(t);
}

void PiController::on_deadline(Seconds t) {
  if (t < next_sample_) return;
  const double error = params_.setpoint - level_;
  const double proportional = params_.gain * error;
  const double unclamped = proportional + integral_;
  const double step = params_.gain * params_.sample_time / params_.integral_time * error;
  const bool pushing_further =
      (unclamped >= range_.max && step > 0.0) || (unclamped <= range_.min && step < 0.0);
  if (!pushing_further) integral_ = std::clamp(integral_ + step, range_.min, range_.max);
  output_ = range_.clamp(proportional + integral_);
  next_sample_ = t + params_.sample_time;
}

}  // namespace abcd::control
