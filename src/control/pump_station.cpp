#include "abcd/control/pump_station.hpp"

#include <algorithm>
#include <cmath>
#include <set>
#include <stdexcept>

namespace abcd::control {
namespace {

constexpr Seconds kHour = 3600.0;
constexpr std::size_t kMaxPumps = 32;  // the bits of running()
// A clock rule is due this close to its time: the sums of run time carry rounding, and a
// deadline a rounding error ahead would never be reached.
constexpr Seconds kClockSlack = 1e-3;

}  // namespace

void StationParams::validate() const {
  if (pumps.empty() || pumps.size() > kMaxPumps) {
    throw std::invalid_argument("station.pumps: a station has 1 to 32 pumps");
  }
  std::set<std::string> seen;
  for (const StationPump& pump : pumps) {
    if (pump.name.empty()) throw std::invalid_argument("station.pumps: a pump needs a name");
    if (!seen.insert(pump.name).second) {
      throw std::invalid_argument("station.pumps: the name " + pump.name + " is given twice");
    }
    if (!(pump.min_effective >= 0.0)) {
      throw std::invalid_argument("station.pumps: " + pump.name + ": min_effective must be >= 0");
    }
  }
  if (alternation != Alternation::kNone && !(alternate_every > 0.0)) {
    throw std::invalid_argument("station.alternate_every must be > 0");
  }
  if (!(assist_delay >= 0.0)) throw std::invalid_argument("station.assist_delay_s must be >= 0");
  if (!(exercise_after >= 0.0))
    throw std::invalid_argument("station.exercise_after_h must be >= 0");
  if (!(exercise_for > 0.0)) throw std::invalid_argument("station.exercise_s must be > 0");
  if (max_starts_per_hour < 0) {
    throw std::invalid_argument("station.max_starts_per_hour must be >= 0");
  }
}

double pump_scale(const LearnedModel& model) {
  return model.integrating() ? model.crossing_effort : model.delta_star;
}

LearnedModel for_pump(const LearnedModel& model, double from_scale, double from_dead,
                      double to_scale, double to_dead) {
  LearnedModel out = model;
  if (!(from_scale > 0.0) || !(to_scale > 0.0)) {
    throw std::invalid_argument("for_pump needs positive scales");
  }
  const double ratio = to_scale / from_scale;
  out.mu_star = to_dead + std::max(model.mu_star - from_dead, 0.0) * ratio;
  out.delta_star = model.delta_star * ratio;
  out.crossing_effort = model.crossing_effort * ratio;
  out.dead_input = to_dead;
  return out;
}

PumpStation::PumpStation(StationParams params, Controller& lead, ActuatorRange range, Duty duty)
    : params_(std::move(params)),
      lead_(&lead),
      adaptive_(dynamic_cast<AdaptiveController*>(&lead)),
      range_(range),
      duty_kind_(duty) {
  params_.validate();
  pumps_.resize(params_.pumps.size());
  tell_duty_dead_input();
}

void PumpStation::tell_duty_dead_input() {
  if (adaptive_ != nullptr) adaptive_->set_pump_dead_input(params_.pumps[duty_].min_effective);
}

void PumpStation::restore(const std::vector<PumpRecord>& pumps, std::size_t duty) {
  if (pumps.size() != pumps_.size() || duty >= pumps_.size()) {
    throw std::invalid_argument("PumpStation::restore: records of another station");
  }
  pumps_ = pumps;
  for (PumpRecord& pump : pumps_) pump.running = false;
  duty_ = duty;
  tell_duty_dead_input();
}

void PumpStation::rebind(Controller& lead) {
  lead_ = &lead;
  adaptive_ = dynamic_cast<AdaptiveController*>(&lead);
  tell_duty_dead_input();
}

void PumpStation::start(Seconds t, SwitchState switches) {
  lead_->start(t, switches);
  attach(t, switches);
}

void PumpStation::attach(Seconds t, SwitchState switches) {
  account(t);
  last_t_ = t;
  for (PumpRecord& pump : pumps_) {
    pump.running = false;  // a restart starts them again
    pump.idle_since = t;
  }
  exercise_until_ = kNever;
  switches_ = switches;
  duty_since_ = t;
  duty_starts_ = 0;
  duty_run_ = 0.0;
  assist_.reset();
  forced_full_ = false;
  beyond_since_ = full_since_ = kNever;
  if (adaptive_ != nullptr && pumps_[duty_].dead_input_assumed) adaptive_->assume_dead_input();
  // A duty pump latched faulted hands over as in a failover, with what the lead holds.
  if (pumps_[duty_].faulted) {
    if (const auto healthy = next_healthy(duty_)) give_duty(t, *healthy);
  }
  after_call(t);
}

void PumpStation::on_switches(Seconds t, SwitchState switches) {
  account(t);
  switches_ = switches;
  lead_->on_switches(t, switches);
  after_call(t);
}

void PumpStation::on_deadline(Seconds t) {
  account(t);
  if (lead_->next_deadline() <= t) lead_->on_deadline(t);
  after_call(t);
}

Seconds PumpStation::next_deadline() const {
  Seconds next = lead_->next_deadline();
  if (!assist_ && std::isfinite(full_since_) && next_healthy(duty_)) {
    next = std::min(next, std::max(assist_due(), last_t_));
  }
  if (!assist_ && !forced_full_ && std::isfinite(beyond_since_) && !std::isfinite(full_since_) &&
      holding()) {
    next = std::min(next, std::max(beyond_since_ + beyond_wait(), last_t_));
  }
  if (!alternation_due(last_t_)) {
    const Seconds every = params_.alternate_every * kHour;
    if (params_.alternation == Alternation::kPeriod) next = std::min(next, duty_since_ + every);
    if (params_.alternation == Alternation::kRunHours && (running() & (1U << duty_)) != 0) {
      next = std::min(next, last_t_ + (every - duty_run_));
    }
  }
  if (std::isfinite(exercise_until_)) next = std::min(next, std::max(exercise_until_, last_t_));
  if (!std::isfinite(exercise_until_) && params_.exercise_after > 0.0) {
    for (std::size_t i = 0; i < pumps_.size(); ++i) {
      if (!may_exercise(i)) continue;
      const Seconds due = pumps_[i].idle_since + params_.exercise_after * kHour;
      if (due > last_t_) next = std::min(next, due);
    }
  }
  return next;
}

void PumpStation::set_pump_fault(Seconds t, std::size_t pump, bool faulted) {
  account(t);
  PumpRecord& record = pumps_.at(pump);
  const bool newly = faulted && !record.faulted;
  record.faulted = faulted;
  if (newly && assist_ == pump) {
    end_assist(t);
    // Another healthy pump takes the assist over, mid-crossing, at the same full speed.
    const auto next = next_healthy(duty_);
    if (next && *next != pump) start_assist(t, *next);
  }
  after_call(t);
}

// The duty pump is faulted (tripped now, or found so when another pump is repaired): the
// next healthy pump takes the duty.
void PumpStation::fail_over(Seconds t) {
  if (!pumps_[duty_].faulted) return;
  const auto next = next_healthy(duty_);
  if (!next) return;
  ++failovers_;
  if (assist_ == next) end_assist(t);
  give_duty(t, *next);
}

std::uint32_t PumpStation::running() const {
  if (!pump_on()) return 0;
  std::uint32_t bits = 0;
  if (!pumps_[duty_].faulted) bits |= 1U << duty_;
  if (assist_) bits |= 1U << *assist_;
  return bits;
}

void PumpStation::account(Seconds t) {
  const Seconds dt = t - last_t_;
  last_t_ = std::max(last_t_, t);
  if (!(dt > 0.0)) return;
  const std::uint32_t bits = ran_ ? *ran_ : running();
  for (std::size_t i = 0; i < pumps_.size(); ++i) {
    if ((bits & (1U << i)) != 0) pumps_[i].run_time += dt;
  }
  if ((bits & (1U << duty_)) != 0) duty_run_ += dt;
}

void PumpStation::after_call(Seconds t) {
  fail_over(t);
  record_learned();
  update_assist(t);
  exercise(t);
  if (!std::isfinite(exercise_until_) && alternation_due(t) && may_change_now()) {
    if (const auto next = next_healthy(duty_)) {
      ++alternations_;
      give_duty(t, *next);
    }
  }
  limit_starts(t);
  if (!ran_) count_running(t, running());
}

bool PumpStation::starts_left(std::size_t pump, Seconds t) {
  std::deque<Seconds>& starts = pumps_[pump].recent_starts;
  while (!starts.empty() && t - starts.front() >= kHour) starts.pop_front();
  return static_cast<int>(starts.size()) < params_.max_starts_per_hour;
}

void PumpStation::limit_starts(Seconds t) {
  if (params_.max_starts_per_hour <= 0 || !pump_on() || pumps_[duty_].running) return;
  if (std::isfinite(exercise_until_) || starts_left(duty_, t)) return;
  for (std::size_t k = 1; k < pumps_.size(); ++k) {
    const std::size_t i = (duty_ + k) % pumps_.size();
    if (pumps_[i].faulted || pumps_[i].running || !starts_left(i, t)) continue;
    ++start_handovers_;
    give_duty(t, i);
    return;
  }
  ++starts_over_limit_;
}

void PumpStation::count_running(Seconds t, std::uint32_t bits) {
  for (std::size_t i = 0; i < pumps_.size(); ++i) {
    const bool on = (bits & (1U << i)) != 0;
    if (on && !pumps_[i].running) {
      ++pumps_[i].starts;
      pumps_[i].recent_starts.push_back(t);
      if (i == duty_) ++duty_starts_;
    }
    if (!on && pumps_[i].running) pumps_[i].idle_since = t;
    pumps_[i].running = on;
  }
}

void PumpStation::pumps_ran(Seconds t, std::uint32_t running) {
  account(t);
  ran_ = running;
  count_running(t, running);
}

void PumpStation::count_full_speed(Seconds seconds) {
  for (PumpRecord& pump : pumps_) {
    if (pump.running) pump.full_speed_equivalent += seconds;
  }
}

// A standby pump, healthy and standing.
bool PumpStation::may_exercise(std::size_t pump) const {
  return pump != duty_ && !pumps_[pump].faulted && !pumps_[pump].running;
}

// The pump idle the longest, once past exercise_after, if it is healthy and not on duty.
std::optional<std::size_t> PumpStation::exercise_due(Seconds t) const {
  if (!(params_.exercise_after > 0.0)) return std::nullopt;
  std::optional<std::size_t> due;
  for (std::size_t i = 0; i < pumps_.size(); ++i) {
    if (!may_exercise(i)) continue;
    const PumpRecord& pump = pumps_[i];
    if (t - pump.idle_since < params_.exercise_after * kHour - kClockSlack) continue;
    if (!due || pump.idle_since < pumps_[*due].idle_since) due = i;
  }
  return due;
}

// An idle pump takes the duty for exercise_for where a change disturbs least, and gives it
// back when its time is up (or when it faults: failover does that).
void PumpStation::exercise(Seconds t) {
  if (std::isfinite(exercise_until_)) {
    if (t + kClockSlack < exercise_until_) return;
    exercise_until_ = kNever;
    const std::size_t back = exercise_return_;
    if (back != duty_ && !pumps_[back].faulted) give_duty(t, back);
    return;
  }
  const auto pump = exercise_due(t);
  if (!pump || !may_change_now()) return;
  ++exercises_;
  exercise_return_ = duty_;
  exercise_until_ = t + params_.exercise_for;
  give_duty(t, *pump);
}

// What the duty pump holds alone, in a phase that holds a model, is its own.
void PumpStation::record_learned() {
  if (adaptive_ == nullptr || assist_ || !adaptive_->model()) return;
  const Phase phase = adaptive_->phase();
  if (phase != Phase::kSettling && phase != Phase::kConstant && phase != Phase::kCorrecting) {
    return;
  }
  const LearnedModel& model = *adaptive_->model();
  PumpRecord& pump = pumps_[duty_];
  if (pump.faulted || !(pump_scale(model) > 0.0)) return;  // nothing ran, nothing to measure
  pump.scale = pump_scale(model);
  pump.integrating = model.integrating();
  pump.dead_input = model.dead_input;
  pump.dead_input_assumed = adaptive_->dead_input_assumed();
}

// How long the level may be beyond the switch the pumps work against before the duty pump
// runs at full speed whatever its controller holds, and before the next pump assists: twice
// the longest return seen under one pump at full speed, at least the assist delay. Until one
// such return has been seen (a slow pit's return through the switch's zone can take
// minutes), ten delays.
Seconds PumpStation::beyond_wait() const {
  constexpr double kReturnMargin = 2.0;
  constexpr double kUnseenReturnDelays = 10.0;
  return full_return_ > 0.0 ? std::max(params_.assist_delay, kReturnMargin * full_return_)
                            : kUnseenReturnDelays * params_.assist_delay;
}

// Beyond the switch longer than beyond_wait(), the duty pump runs at full speed (the lead's
// own envelope usually gets there first; a settling move's allowance or a PI may not); with
// it at full speed for half the wait more, the next pump assists. Then, as a lag pump does,
// both run at full speed until the far switch: the level crosses the band instead of
// hovering at its edge, where one pump is not enough.
void PumpStation::update_assist(Seconds t) {
  if (assist_) {
    const bool crossed = duty_kind_ == Duty::kEmpty ? switches_.both_off() : switches_.both_on();
    if (crossed) {
      end_assist(t);
    } else {
      tell_assisted(t);
    }
    return;
  }
  const bool beyond = duty_kind_ == Duty::kEmpty ? switches_.both_on() : switches_.both_off();
  if (!beyond) {
    back_in_band(t);
    return;
  }
  if (!std::isfinite(beyond_since_)) beyond_since_ = t;
  if (!forced_full_ && lead_->output() < range_.max) {
    if (t < beyond_since_ + beyond_wait() || !holding()) {
      full_since_ = kNever;  // a return from here is no return under the full speed
      return;
    }
    forced_full_ = true;
  }
  if (forced_full_ && adaptive_ != nullptr) {
    // The controller's drift counts the full speed; its half and return measure nothing.
    adaptive_->assisted(t, std::max(range_.max, pumps_[duty_].dead_input));
  }
  if (!std::isfinite(full_since_)) full_since_ = t;
  if (t < assist_due()) return;
  if (const auto next = next_healthy(duty_)) start_assist(t, *next);
}

// The switch confirms the band under one pump: how long that took at full speed, if it was.
void PumpStation::back_in_band(Seconds t) {
  if (std::isfinite(full_since_)) full_return_ = std::max(full_return_, t - full_since_);
  beyond_since_ = full_since_ = kNever;
  if (forced_full_) {
    forced_full_ = false;
    if (adaptive_ != nullptr) adaptive_->unassisted(t);
  }
}

void PumpStation::start_assist(Seconds t, std::size_t pump) {
  assist_ = pump;
  ++assists_;
  // What the level does from here is no return under one pump.
  beyond_since_ = full_since_ = kNever;
  tell_assisted(t);
}

void PumpStation::end_assist(Seconds t) {
  assist_.reset();
  forced_full_ = false;
  beyond_since_ = full_since_ = kNever;
  if (adaptive_ != nullptr) adaptive_->unassisted(t);
}

// A learning's halves take their time beyond a switch by design, under the controller's own
// envelope; a holding phase's output is a guess about a plant that has just changed.
bool PumpStation::holding() const {
  if (adaptive_ == nullptr) return true;
  const Phase phase = adaptive_->phase();
  return phase == Phase::kSettling || phase == Phase::kConstant || phase == Phase::kCorrecting;
}

Seconds PumpStation::assist_due() const {
  const Seconds wait = beyond_wait();
  return std::max(beyond_since_ + wait, full_since_ + 0.5 * wait);
}

// What the duty and the assist pump move together, in the duty pump's input units: the
// assist's flow above its dead input, scaled by s_duty/s_assist.
void PumpStation::tell_assisted(Seconds t) {
  if (adaptive_ == nullptr) return;
  const PumpRecord& duty = pumps_[duty_];
  const PumpRecord& assist = pumps_[*assist_];
  const double u = range_.max;
  double equivalent = std::max(u, duty.dead_input);
  // Without the duty pump's scale (no model yet), or with records of another kind, the assist
  // is taken for a pump like the duty one.
  const bool comparable = duty.scale && assist.scale && assist.integrating == duty.integrating;
  const double ratio = comparable ? *duty.scale / *assist.scale : 1.0;
  const double assist_dead = comparable ? assist.dead_input : duty.dead_input;
  equivalent += std::max(u - assist_dead, 0.0) * ratio;
  adaptive_->assisted(t, equivalent);
}

bool PumpStation::alternation_due(Seconds t) const {
  const Seconds every = params_.alternate_every * kHour;
  switch (params_.alternation) {
    case Alternation::kNone:
      return false;
    case Alternation::kStarts:
      return static_cast<double>(duty_starts_) >= params_.alternate_every;
    case Alternation::kRunHours:
      return duty_run_ + kClockSlack >= every;
    case Alternation::kPeriod:
      return t - duty_since_ + kClockSlack >= every;
  }
  return false;
}

// Where a change disturbs least: the adaptive controller's constant phase, whose μ* the next
// pump holds at once; any other controller's pump at a stop, or at once on a clock rule.
bool PumpStation::may_change_now() const {
  if (assist_) return false;
  if (adaptive_ != nullptr) return adaptive_->phase() == Phase::kConstant;
  return !pump_on() || params_.alternation != Alternation::kStarts;
}

std::optional<std::size_t> PumpStation::next_healthy(std::size_t after) const {
  for (std::size_t k = 1; k < pumps_.size(); ++k) {
    const std::size_t i = (after + k) % pumps_.size();
    if (!pumps_[i].faulted) return i;
  }
  return std::nullopt;
}

void PumpStation::give_duty(Seconds t, std::size_t pump) {
  const std::size_t from = duty_;
  duty_ = pump;
  duty_since_ = t;
  duty_starts_ = 0;
  duty_run_ = 0.0;
  if (adaptive_ == nullptr) return;
  tell_duty_dead_input();
  const auto& model = adaptive_->model();
  const PumpRecord& old_pump = pumps_[from];
  PumpRecord& new_pump = pumps_[pump];
  // A record of the other kind (a pump learnt first-order, the plant now integrating) says
  // nothing in these units: the pump is taken over as one never run alone.
  if (new_pump.scale && model && new_pump.integrating != model->integrating()) {
    new_pump.scale.reset();
  }
  if (!model || !old_pump.scale || old_pump.integrating != model->integrating()) {
    adaptive_->start(t, switches_);  // nothing held yet that another pump could take over
    return;
  }
  // A pump never run alone is taken for one like the last (pumps of a station are of one
  // type): its constant phase, or the first correction or re-identification, shows the
  // difference, without a learning from the full range.
  if (!new_pump.scale) {
    ++first_duties_;
    new_pump.scale = old_pump.scale;
    new_pump.integrating = old_pump.integrating;
    const double configured = params_.pumps[pump].min_effective;
    new_pump.dead_input = configured > 0.0 ? configured : old_pump.dead_input;
    new_pump.dead_input_assumed = !(configured > 0.0);
  }
  adaptive_->change_pump(
      t,
      for_pump(*model, *old_pump.scale, old_pump.dead_input, *new_pump.scale, new_pump.dead_input),
      new_pump.dead_input_assumed);
}

}  // namespace abcd::control
