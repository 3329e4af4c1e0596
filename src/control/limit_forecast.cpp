#include "abcd/control/limit_forecast.hpp"

#include <algorithm>

namespace abcd::control {

LimitForecast::LimitForecast(const ActuatorRange& range, double below_bands, double above_bands)
    : range_(range), below_bands_(below_bands), above_bands_(above_bands) {}

void LimitForecast::set_alarm_float(LimitSide side, double beyond_bands) {
  (side == LimitSide::kBelow ? alarm_below_bands_ : alarm_above_bands_) = beyond_bands;
}

void LimitForecast::on_alarm_float(LimitSide side) {
  alarm_reached_ = side;
}

void LimitForecast::take_alarm_float(Seconds t) {
  if (!alarm_reached_) return;
  const LimitSide side = *alarm_reached_;
  alarm_reached_.reset();
  const double at = side == LimitSide::kBelow ? alarm_below_bands_ : alarm_above_bands_;
  if (outside_ != side || !(at > 0.0) || !flows_ || !(t > outside_since_)) return;
  // The level is at the float: ±(∫ p dt − q·τ) = at from the switch, so q follows.
  const Seconds tau = t - outside_since_;
  q_seen_ = (side == LimitSide::kBelow ? at + pumped_outside_ : pumped_outside_ - at) / tau;
  depth_ = at;
}

double LimitForecast::margin(LimitSide side) const {
  return side == LimitSide::kBelow ? below_bands_ : above_bands_;
}

void LimitForecast::on_call(Seconds t, SwitchState filling, double applied,
                            const std::optional<FlowModel>& flows, bool constant) {
  integrate(started_ ? t - last_call_ : 0.0);
  // A controller that starts learning again has dropped its model, not the pump: the last
  // model's flows stand until a new one.
  if (flows) flows_ = flows;
  // A motion whose pumping no model gave cannot be read.
  if (!flows_) known_.reset();
  if (started_ && filling != last_) follow_switches(t, filling);
  take_alarm_float(t);
  // The constant phase holds the level at the band centre when it begins.
  if (constant && !was_constant_ && filling.in_band() && flows_) known_ = Known{0.5, t, 0.0};
  was_constant_ = constant;

  const double hardest = outside_ == LimitSide::kAbove ? range_.min : range_.max;
  const bool pushing_back = outside_ && applied == hardest;
  if (pushing_back && !pushing_back_) pushing_back_since_ = t;
  pushing_back_ = pushing_back;
  applied_ = applied;
  last_ = filling;
  last_call_ = t;
  started_ = true;
}

void LimitForecast::integrate(Seconds dt) {
  const double pumped = flows_ ? flows_->pump_flow(applied_) * dt : 0.0;
  if (known_) known_->pumped += pumped;
  if (!outside_) return;
  const double outward = outside_ == LimitSide::kBelow ? -1.0 : 1.0;  // the pump's sign
  pumped_outside_ += pumped;
  depth_ += outward * pumped;
  if (q_seen_) depth_ -= outward * *q_seen_ * dt;
}

void LimitForecast::follow_switches(Seconds t, SwitchState filling) {
  if (filling.impossible()) {
    // The floats contradict each other: where the level is, nobody knows.
    known_.reset();
    outside_.reset();
    q_seen_.reset();
    return;
  }
  if (filling.in_band()) {
    // In at the switch that changed: the lower came on from below, the upper went off.
    if (flows_) known_ = Known{last_.both_off() ? 0.0 : 1.0, t, 0.0};
    outside_.reset();
  } else if (last_.in_band()) {
    leave_band(t, filling.both_off() ? LimitSide::kBelow : LimitSide::kAbove);
  } else {
    // From one side to the other without the band between (frames lost): that side, with no
    // motion timed.
    known_.reset();
    leave_band(t, filling.both_off() ? LimitSide::kBelow : LimitSide::kAbove);
  }
}

void LimitForecast::leave_band(Seconds t, LimitSide side) {
  outside_ = side;
  outside_since_ = t;
  depth_ = 0.0;
  pumped_outside_ = 0.0;
  const double exit_position = side == LimitSide::kBelow ? 0.0 : 1.0;
  if (!known_ || known_->position == exit_position || t <= known_->since) {
    q_seen_.reset();  // came in and went out at one switch: no rate to read
    return;
  }
  // y(exit) − y(known) = ∫ p dt − q·τ.
  const Seconds tau = t - known_->since;
  q_seen_ = (known_->pumped - (exit_position - known_->position)) / tau;
  known_.reset();
}

double LimitForecast::net_rate_outward() const {
  const double p = flows_->pump_flow(applied_);
  return outside_ == LimitSide::kBelow ? *q_seen_ - p : p - *q_seen_;
}

std::optional<Seconds> LimitForecast::time_to_limit() const {
  if (!not_recovering() || !q_seen_) return std::nullopt;
  const double limit = margin(*outside_);
  if (!(limit > 0.0)) return std::nullopt;
  const double rate = net_rate_outward();
  if (!(rate > 0.0)) return std::nullopt;
  return std::max(limit - depth_, 0.0) / rate;
}

std::optional<double> LimitForecast::depth() const {
  if (!outside_ || !q_seen_ || !flows_) return std::nullopt;
  return std::max(depth_, 0.0);
}

bool LimitForecast::not_recovering() const {
  if (!outside_ || !pushing_back_ || !flows_) return false;
  // Below the band the pump at full output pushes back; above it, with the pump stopped,
  // what it works against does.
  const double push =
      outside_ == LimitSide::kBelow ? flows_->pump_flow(range_.max) : flows_->external_flow();
  if (!(push > 0.0)) return true;
  return last_call_ - pushing_back_since_ > 1.0 / push;
}

}  // namespace abcd::control
