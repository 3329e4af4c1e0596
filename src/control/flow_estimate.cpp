#include "abcd/control/flow_estimate.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>

namespace abcd::control {

double FlowModel::pump_flow(double output) const {
  return std::max(output - zero_flow_output, 0.0) / effort;
}

std::optional<FlowModel> flow_model(const LearnedModel& model, double zero_flow_output) {
  const double effort =
      model.integrating() ? model.crossing_effort : 2.0 * model.delta_star * model.time_constant;
  if (!(effort > 0.0) || !std::isfinite(effort) || !std::isfinite(model.mu_star)) {
    return std::nullopt;
  }
  return FlowModel{effort, std::max(zero_flow_output, model.dead_input), model.mu_star};
}

namespace {

bool same_model(const LearnedModel& a, const LearnedModel& b) {
  return a.mu_star == b.mu_star && a.delta_star == b.delta_star &&
         a.time_constant == b.time_constant && a.crossing_effort == b.crossing_effort &&
         a.dead_input == b.dead_input;
}

// The constant output under which the model falls across the band in `duration`.
double output_for_fall(const LearnedModel& model, Seconds duration) {
  if (model.integrating()) return model.mu_star - model.crossing_effort / duration;
  return model.mu_star - model.delta_star / std::tanh(duration / (2.0 * model.time_constant));
}

}  // namespace

void ZeroFlowOutput::on_output(Seconds t, SwitchState filling, double output) {
  const bool reached_upper = filling.both_on() && !last_switches_.both_on();
  const bool reached_lower = filling.both_off() && !last_switches_.both_off();
  last_switches_ = filling;
  if (fall_start_ && reached_lower) {
    fall_duration_ = t - *fall_start_;
    fall_end_ = t;
    fall_start_.reset();
    return;
  }
  if (reached_upper && output <= stopped_output_) {
    fall_start_ = t;
  } else if (output > stopped_output_ || (!filling.both_on() && !filling.in_band())) {
    fall_start_.reset();
  }
}

void ZeroFlowOutput::on_model(Seconds t, const std::optional<LearnedModel>& model) {
  if (!model) return;
  if (model_ && same_model(*model_, *model)) return;
  if (fall_end_ > model_since_ && fall_duration_ > 0.0) {
    const double acted = output_for_fall(*model, fall_duration_);
    if (std::isfinite(acted) && acted < model->mu_star) measured_ = acted;
  }
  model_ = model;
  model_since_ = t;
}

double ZeroFlowOutput::value(const LearnedModel& model) const {
  const double known = std::max(configured_, model.dead_input);
  return measured_ ? std::max(known, *measured_) : known;
}

void PumpedVolume::add(Seconds dt, double output, const std::optional<FlowModel>& flows) {
  if (!(dt > 0.0)) return;
  if (flows) {
    for (const auto& [held, time] : pending_) bands_ += flows->pump_flow(held) * time;
    pending_.clear();
    bands_ += flows->pump_flow(output) * dt;
    return;
  }
  const auto same = std::find_if(pending_.begin(), pending_.end(),
                                 [output](const auto& entry) { return entry.first == output; });
  if (same != pending_.end()) {
    same->second += dt;
    return;
  }
  if (pending_.size() < kMaxPending) {
    pending_.emplace_back(output, dt);
    return;
  }
  // Above the zero-flow output the flow is linear in the output, so the time-weighted mean of
  // two outputs moves what both did: merging the nearest one loses (almost) nothing.
  auto& nearest =
      *std::min_element(pending_.begin(), pending_.end(), [output](const auto& a, const auto& b) {
        return std::abs(a.first - output) < std::abs(b.first - output);
      });
  const Seconds total = nearest.second + dt;
  nearest.first = (nearest.first * nearest.second + output * dt) / total;
  nearest.second = total;
}

Seconds PumpedVolume::uncounted() const {
  Seconds total = 0.0;
  for (const auto& [held, time] : pending_) {
    if (held > 0.0) total += time;
  }
  return total;
}

void FlowMonitorParams::validate() const {
  if (!(capacity_low_share > 0.0 && capacity_low_share < 1.0)) {
    throw std::invalid_argument("capacity_low_share needs 0 < share < 1");
  }
  if (!(capacity_high_share > 1.0 && std::isfinite(capacity_high_share))) {
    throw std::invalid_argument("capacity_high_share needs a share > 1");
  }
}

FlowMonitor::FlowMonitor(const ActuatorRange& range, FlowMonitorParams params)
    : range_(range), params_(params), zero_flow_(range.min, range.min_effective) {}

void FlowMonitor::on_call(Seconds t, SwitchState filling, double applied,
                          const AdaptiveController& controller) {
  if (started_) volume_.add(t - last_call_, applied_, flows_);
  started_ = true;
  last_call_ = t;
  applied_ = applied;
  zero_flow_.on_output(t, filling, applied);
  const auto& model = controller.model();
  zero_flow_.on_model(t, model);
  flows_ = model ? flow_model(*model, zero_flow_.value(*model)) : std::nullopt;
  check_capacity(t, controller);
}

void FlowMonitor::check_capacity(Seconds t, const AdaptiveController& controller) {
  // Held since the constant entry up to this call, whatever the call brings.
  if (pending_ != CapacityChange::kNone && t - pending_since_ >= pending_hold_) {
    change_ = pending_;
    change_seen_at_ = pending_since_;
    pending_ = CapacityChange::kNone;
  }
  const bool constant = controller.phase() == Phase::kConstant;
  const bool entered = constant && !was_constant_;
  was_constant_ = constant;
  if (!constant) pending_ = CapacityChange::kNone;
  const auto now = gain();
  if (!now) return;
  const LearnedModel& model = *controller.model();
  if (clear_requested_ || !commissioned_) {
    if (!constant) return;
    commissioned_ = now;
    commissioned_time_constant_ = model.time_constant;
    clear_requested_ = false;
    return;
  }
  if (entered && same_time_constant(model.time_constant)) {
    const double share = *now / *commissioned_;
    pending_ = share < params_.capacity_low_share    ? CapacityChange::kLow
               : share > params_.capacity_high_share ? CapacityChange::kHigh
                                                     : CapacityChange::kNone;
    pending_since_ = t;
    // A model learnt across a change of the demand leaves its constant phase soon; the model
    // of a changed pump holds the level.
    pending_hold_ = kHoldCrossings * (model.rise_time(range_.max) + model.fall_time(range_.min));
  }
}

bool FlowMonitor::same_time_constant(Seconds time_constant) const {
  if (!commissioned_time_constant_) return true;  // restored: the state kept none
  const Seconds reference = *commissioned_time_constant_;
  if (!std::isfinite(reference) || !std::isfinite(time_constant)) {
    return !std::isfinite(reference) && !std::isfinite(time_constant);
  }
  return std::abs(time_constant / reference - 1.0) <= kTimeConstantAgreement;
}

std::optional<double> FlowMonitor::gain() const {
  if (!flows_) return std::nullopt;
  return 1.0 / flows_->effort;
}

std::optional<double> FlowMonitor::capacity() const {
  if (!flows_) return std::nullopt;
  return flows_->pump_flow(range_.max);
}

void FlowMonitor::restore(double pumped_bands, std::optional<double> commissioned_gain,
                          std::optional<Seconds> commissioned_time_constant) {
  volume_.restore(pumped_bands);
  commissioned_ = commissioned_gain;
  commissioned_time_constant_ = commissioned_gain ? commissioned_time_constant : std::nullopt;
}

void FlowMonitor::clear_capacity_change() {
  change_ = CapacityChange::kNone;
  pending_ = CapacityChange::kNone;  // judged against the reference that goes now
  clear_requested_ = true;
}

}  // namespace abcd::control
