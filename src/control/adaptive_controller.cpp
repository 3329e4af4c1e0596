#include "abcd/control/adaptive_controller.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "abcd/protocol/values.hpp"

namespace abcd::control {
namespace {

void require(bool condition, const char* field, const char* rule) {
  if (!condition) throw std::invalid_argument(std::string(field) + " " + rule);
}

// A falling half at a higher input that is no longer than one at a lower input (within
// this fraction) did not feel the pump: a rising pump speed always slows the fall.
constexpr double kDeadFallTolerance = 0.05;
// A dead input found below the known floor plus this fraction of the range is noise.
constexpr double kDeadBandMargin = 0.03;
// Inputs closer than this fraction of the range are one input to the identification.
constexpr double kInputResolution = 0.002;
// The envelope's bound at a side: this many times the latest return seen there, and at least
// this share of the fastest crossing of the band toward it. A level that crossed the band in t
// moves about a band in t: outside it for a quarter of that, it is about a quarter of a band
// beyond the switch. A bound that was too short costs a moment of full range: a return that
// the full range then completes within its own zone-crossing time was under way already.
// (The smaller of the two bounds the depth better on towers, but its false alarms bias the
// identification: docs/algorithm.md, "The envelope".)
constexpr double kReturnMargin = 2.0;
constexpr double kCrossingShare = 0.25;
// A return under the full range this much longer than the latest one at that side means the
// plant changed there.
constexpr double kStrongReturn = 1.5;
// The settling move's return through the zone may take this many learning returns.
constexpr double kSettlingReturn = 3.0;

std::size_t side_index(Edge side) {
  return side == Edge::kLower ? 0 : 1;
}

// Band crossings upward from the switching point `from` to `to`: 0, +1 or −1.
double upward_crossings(Edge from, Edge to) {
  if (from == to) return 0.0;
  return to == Edge::kUpper ? 1.0 : -1.0;
}

std::size_t distinct_inputs(std::span<const HalfCycle> halves, double resolution) {
  std::size_t count = 0;
  for (std::size_t i = 0; i < halves.size(); ++i) {
    const bool seen = std::any_of(halves.begin(), halves.begin() + static_cast<std::ptrdiff_t>(i),
                                  [&](const HalfCycle& earlier) {
                                    return std::abs(earlier.input - halves[i].input) <= resolution;
                                  });
    count += seen ? 0 : 1;
  }
  return count;
}

}  // namespace

std::string_view to_string(Phase phase) {
  // The controller's phases are the first of AbcdStatus.Phase's, value for value
  // (daemon/frames.hpp checks each).
  const auto i = static_cast<std::size_t>(phase);
  return i <= static_cast<std::size_t>(protocol::kLastControllerPhase)
             ? protocol::kStatusPhaseNames[i].name
             : "unknown";
}

void AdaptiveParams::validate(const ActuatorRange& range) const {
  require(kappa > 1.0 && kappa < 10.0, "kappa", "must be in (1, 10)");
  require(rho > 0.0 && rho < 1.0, "rho", "must be in (0, 1)");
  require(symmetry_tolerance > 0.0 && symmetry_tolerance < 1.0, "symmetry_tolerance",
          "must be in (0, 1)");
  require(max_mean_iterations >= 1 && max_mean_iterations <= 100, "max_mean_iterations",
          "must be in [1, 100]");
  require(reset_factor > 1.0 && reset_factor <= 100.0, "reset_factor", "must be in (1, 100]");
  require(max_extra_identification_cycles >= 0 && max_extra_identification_cycles <= 10,
          "max_extra_identification_cycles", "must be in [0, 10]");
  require(correction_timeout_factor > 0.0 && correction_timeout_factor <= 100.0,
          "correction_timeout_factor", "must be in (0, 100]");
  require(debounce_s >= 0.0 && debounce_s <= 60.0, "debounce_s", "must be in [0, 60]");
  require(reidentification_trust_factor >= 0.0 && reidentification_trust_factor <= 1000.0,
          "reidentification_trust_factor", "must be in [0, 1000]");
  const double mu0_value = mu0.value_or(range.mid());
  const double delta0_value = delta0.value_or(0.5 * range.span());
  require(mu0_value >= range.min && mu0_value <= range.max, "mu0",
          "must lie inside the actuator range");
  require(mu0_value - delta0_value <= range.min && mu0_value + delta0_value >= range.max, "delta0",
          "must make mu0 ± delta0 span the whole actuator range");
}

AdaptiveController::AdaptiveController(ActuatorRange range, AdaptiveParams params, Duty duty)
    : range_(range),
      params_(params),
      duty_(duty),
      mu0_(params.mu0.value_or(range.mid())),
      delta0_(params.delta0.value_or(0.5 * range.span())),
      floor_(range.effective_floor()),
      output_(range.min),
      mu_(mu0_),
      delta_(delta0_),
      rho_effective_(params.rho) {
  floor_bound_ = floor_;
  range_.validate();
  params_.validate(range_);
}

double AdaptiveController::output() const {
  if (!envelope_active()) return output_;
  return excursion_->side == Edge::kLower ? range_.max : range_.min;
}

Seconds AdaptiveController::envelope_bound(Edge side) const {
  return exit_bound(side, false);
}

Seconds AdaptiveController::exit_bound(Edge side, bool chatter) const {
  if (!params_.envelope) return kNever;
  const std::size_t i = side_index(side);
  Seconds crossing = fastest_crossing_.at(i);
  if (!(crossing > 0.0) && model_ && !model_->integrating()) {
    // From a stored model: its fastest crossing toward that side, at the range's limit.
    crossing = side == Edge::kLower ? model_->fall_time(floor_) : model_->rise_time(range_.max);
  }
  // Out of a holding phase the level left under a disturbance nobody has measured: a demand
  // that jumped fourfold at six in the morning takes it a band deep within any bound learnt
  // overnight. The envelope takes over at once there, as on-off control would at the switch,
  // and hands back when the switch confirms the band. A learning phase's returns are
  // measurements, which a false alarm would spoil: it waits for the slower of the two.
  // (Contact chatter is not the level leaving: it gets the learning phases' bound.)
  // Causes 1 and 2 reject by a corrected μ* alone (the seed's 4.4): it gets the bound too.
  // With the default rejection, a correction is an integrating model's drift correction: its
  // push leaving the band again is the same unmeasured disturbance as a constant exit, and at
  // the far switch, where the push arrives, the settling move that follows extends the bound
  // by what returns there took (enter_settling). The learning bound at the far switch instead
  // measured worse: a storm during the push took pits 0.8 bands deep (pits, seed 1: 991 of
  // 1000 within a quarter band against 998).
  const bool relearns = params_.rejection == Rejection::kRelearn;
  const bool holding = phase_ == Phase::kConstant || phase_ == Phase::kCorrecting;
  if (((holding && relearns) || phase_ == Phase::kSettling) && !chatter) {
    return 0.0;
  }
  const Seconds returned = kReturnMargin * latest_return_.at(i);
  const Seconds crossed =
      crossing > 0.0 && std::isfinite(crossing) ? kCrossingShare * crossing : 0.0;
  const Seconds bound = std::max(returned, crossed);
  return bound > 0.0 ? bound : kNever;
}

void AdaptiveController::track_excursion(Seconds t, SwitchState previous, SwitchState switches,
                                         bool chatter) {
  if (switches.in_band()) {
    if (excursion_) end_excursion(t);
    return;
  }
  const bool low = switches.both_off();
  if (!low && !switches.both_on()) return;
  const Edge side = low ? Edge::kLower : Edge::kUpper;
  if (excursion_ && excursion_->side == side && !(previous.in_band())) return;
  const Seconds bound = exit_bound(side, chatter);
  excursion_ = Excursion{side, t, false, true};
  excursion_->at_once = bound == 0.0;
  envelope_deadline_ = t + bound;
}

void AdaptiveController::end_excursion(Seconds t) {
  const Excursion ended = *excursion_;
  excursion_.reset();
  envelope_deadline_ = kNever;
  const std::size_t i = side_index(ended.side);
  // The level moved under an output someone else chose (the daemon's fail-safe, an
  // operator's): its return tells nothing of the phase's output.
  if (!ended.judged) return;
  if (ended.forced && ended.at_once) {
    // The phase's output was never tried. A return that took the full range clearly longer
    // than it takes to cross the switch's zone says the plant moved more than the learning
    // that starts now assumes.
    const Seconds full = full_return_.at(i);
    if (!(full > 0.0) || t - ended.forced_at > kStrongReturn * full) {
      after_envelope(t, ended.side);
    }
    return;
  }
  if (ended.forced) {
    // Back within what the full range needs to cross the switch's zone: the level was
    // already coming back under the phase's output, which was only slower than the bound.
    // Nothing to correct, and the bound grows to what this return took, so that the next
    // return like it is left alone; the half, part at full range, is no measurement.
    if (full_return_.at(i) > 0.0 && t - ended.forced_at <= full_return_.at(i)) {
      latest_return_.at(i) = t - ended.since;
      return;
    }
    after_envelope(t, ended.side);
  } else if (ended.from_switching_point) {
    latest_return_.at(i) = t - ended.since;
    if (full_toward_band(ended.side)) full_return_.at(i) = t - ended.since;
  }
}

bool AdaptiveController::full_toward_band(Edge side) const {
  return side == Edge::kLower ? output_ >= range_.max : output_ <= range_.min;
}

void AdaptiveController::on_envelope_deadline(Seconds t) {
  envelope_deadline_ = kNever;
  if (!excursion_ || excursion_->forced) return;
  if (full_toward_band(excursion_->side)) return;
  excursion_->forced = true;
  excursion_->forced_at = t;
  ++envelope_interventions_;
  // The half in progress no longer ran at one input.
  half_.valid = false;
}

// The level came back only under the full range: the phase's input toward the band was too
// weak for the plant as it is now. Learning goes on from the band with twice the amplitude
// (up to the full range, which is on-off control and always returns); a settling or constant
// phase treats it as the disturbance it is.
void AdaptiveController::after_envelope(Seconds t, Edge side) {
  switch (phase_) {
    case Phase::kIdentifySecond:
      retry_identification(t);
      return;
    case Phase::kReidentifying:
      widen_reidentification(t);
      return;
    case Phase::kInitializing:
    case Phase::kMeanIteration:
    case Phase::kIdentifyFirst:
      delta_ = std::min(2.0 * delta_, range_.span());
      discard_measurement();
      begin_half(t, side == Edge::kLower ? Direction::kRising : Direction::kFalling, false);
      return;
    case Phase::kSettling:
    case Phase::kConstant:
      handle_disturbance(t, side, false);
      return;
    case Phase::kCorrecting:
      return;  // the band confirmed ends the correction (on_switches_while_holding)
  }
}

void AdaptiveController::set_pump_dead_input(double configured) {
  if (!(configured >= 0.0) || !(configured < range_.max)) {
    throw std::invalid_argument("a pump's min_effective needs 0 <= min_effective < max");
  }
  pump_dead_input_ = configured;
}

double AdaptiveController::configured_floor() const {
  return std::max(range_.effective_floor(), pump_dead_input_);
}

void AdaptiveController::reset_for_start(SwitchState switches) {
  floor_ = configured_floor();
  floor_bound_ = floor_;
  dead_input_assumed_ = false;
  provisional_model_.reset();
  narrowest_delta_ = kNever;
  rho_effective_ = params_.rho;
  longest_half_ = kNever;
  settling_failed_ = false;
  switches_ = switches;
  sensor_fault_ = switches.impossible();
  excursion_.reset();
  envelope_deadline_ = kNever;
}

// Started out of the band: the envelope's clock runs from the start, but the return from
// wherever the level was is no return from a switching point, and is not recorded as one.
void AdaptiveController::begin_excursion_at_start(Seconds t) {
  if (switches_.in_band() || sensor_fault_) return;
  const Edge side = switches_.both_off() ? Edge::kLower : Edge::kUpper;
  excursion_ = Excursion{side, t, false, false};
  envelope_deadline_ = t + envelope_bound(side);
}

void AdaptiveController::start(Seconds t, SwitchState switches) {
  switches = as_filling(switches, duty_);
  model_.reset();
  reset_for_start(switches);
  begin_learning(Phase::kInitializing, mu0_, delta0_);
  begin_half(t, switches.both_off() ? Direction::kRising : Direction::kFalling, false);
  begin_excursion_at_start(t);
}

void AdaptiveController::start_warm(Seconds t, SwitchState switches, const LearnedModel& model) {
  if (model.integrating() || !(model.delta_star > 0.0)) {
    start(t, switches);
    return;
  }
  switches = as_filling(switches, duty_);
  reset_for_start(switches);
  adopt(model);
  provisional_model_ = model_;
  begin_learning(Phase::kReidentifying, model.mu_star, params_.kappa * model.delta_star);
  begin_half(t, switches.both_off() ? Direction::kRising : Direction::kFalling, false);
  begin_excursion_at_start(t);
}

void AdaptiveController::resume(Seconds t, SwitchState switches, const LearnedModel& model) {
  const bool in_band = switches.in_band();  // the same in either orientation
  // μ* holds the level where it is in either model (an integrating one balances exactly at
  // μ*), so inside the band no amplitude is needed, and an integrating model, whose entry
  // has none, can resume too.
  if (!in_band || !(model.integrating() || model.delta_star > 0.0)) {
    start_warm(t, switches, model);
    return;
  }
  reset_for_start(as_filling(switches, duty_));
  adopt(model);
  provisional_model_ = model_;
  enter_constant(t);
}

void AdaptiveController::change_pump(Seconds t, const LearnedModel& model,
                                     bool dead_input_assumed) {
  account_input(t);
  const bool holding =
      phase_ == Phase::kConstant || phase_ == Phase::kSettling || phase_ == Phase::kCorrecting;
  if (!model_ || !holding || !switches_.in_band() || model.integrating() != model_->integrating()) {
    resume(t, as_filling(switches_, duty_), model);  // as_filling is its own inverse
    dead_input_assumed_ = dead_input_assumed;
    return;
  }
  const double floor = std::max(configured_floor(), model.dead_input);
  // What the old pump moved above its dead input (its floor, as the drift counted it), the new
  // one moves in proportion to its scale: ∫(u − d) dt goes as E.
  if (drift_ && model_->crossing_effort > 0.0 && model.crossing_effort > 0.0) {
    const Seconds span = t - drift_->since;
    drift_->input_seconds = floor * span + (drift_->input_seconds - floor_ * span) *
                                               model.crossing_effort / model_->crossing_effort;
  } else {
    drift_.reset();
  }
  // The learning amplitudes (the correction's push, a relearn's) are in the old pump's units.
  const double old_scale = model_->integrating() ? model_->crossing_effort : model_->delta_star;
  const double new_scale = model.integrating() ? model.crossing_effort : model.delta_star;
  if (old_scale > 0.0 && new_scale > 0.0) {
    delta_ *= new_scale / old_scale;
    if (std::isfinite(narrowest_delta_)) narrowest_delta_ *= new_scale / old_scale;
  }
  // What the old pump's constant phases showed of μ* is in its units.
  last_exit_.reset();
  mu_bracket_.reset();
  doubted_.reset();
  doubted_dead_.reset();
  correction_drift_.reset();
  if (excursion_) excursion_->judged = false;
  half_.valid = false;
  floor_ = floor;
  floor_bound_ = configured_floor();
  dead_input_assumed_ = dead_input_assumed;
  model_ = model;
  model_->dead_input = floor_;
  // A pump that cannot hold the plant alone holds all it has; the exit corrects from there.
  model_->mu_star = clamp_working(model_->mu_star);
  provisional_model_.reset();
  enter_constant(t);
}

void AdaptiveController::begin_learning(Phase phase, double mu, double delta) {
  drift_.reset();
  doubted_.reset();
  doubted_dead_.reset();
  // A learning of many cycles supersedes what constant phases showed, and what failed.
  if (phase == Phase::kInitializing) {
    forget_constant_exits();
    settling_failed_ = false;
  }
  phase_ = phase;
  mu_ = mu;
  delta_ = delta;
  learning_cycle_ = 0;
  last_falling_.reset();
  last_rising_.reset();
  previous_mean_duration_ = kNever;
  extra_identification_cycles_ = 0;
  identification_retried_ = false;
  wide_cycle_.reset();
  reidentification_widened_ = false;
  rising_count_ = 0;
}

void AdaptiveController::adopt(const LearnedModel& model) {
  // A learning that identified a dead input of its own has measured it.
  if (model.dead_input > floor_) dead_input_assumed_ = false;
  floor_ = std::max(floor_, model.dead_input);
  model_ = model;
  model_->dead_input = floor_;
  provisional_model_.reset();
}

double AdaptiveController::clamp_working(double u) const {
  return std::clamp(u, floor_, range_.max);
}

bool AdaptiveController::oscillating() const {
  return phase_ != Phase::kSettling && phase_ != Phase::kConstant && phase_ != Phase::kCorrecting;
}

double AdaptiveController::input_for(Direction direction) const {
  switch (direction) {
    case Direction::kFalling:
      return clamp_working(mu_ - delta_);
    case Direction::kRising:
      return clamp_working(mu_ + delta_);
    case Direction::kHolding:
      break;
  }
  return clamp_working(mu_);
}

Seconds AdaptiveController::half_deadline(Seconds start, Direction direction) const {
  // A half driven by the range limit is what the on-off fallback would apply: nothing to
  // fall back to, and the measurement stays valid.
  const double u = input_for(direction);
  if ((direction == Direction::kRising && u >= range_.max) ||
      (direction == Direction::kFalling && u <= floor_)) {
    return kNever;
  }
  if (std::isfinite(previous_mean_duration_)) {
    return start + params_.reset_factor * previous_mean_duration_;
  }
  const LearnedModel* reference = provisional_model_ ? &*provisional_model_
                                  : model_           ? &*model_
                                                     : nullptr;
  if (reference == nullptr) return kNever;
  const Seconds predicted =
      direction == Direction::kRising ? reference->rise_time(u) : reference->fall_time(u);
  Seconds limit = std::isfinite(predicted) ? params_.reset_factor * predicted : kNever;
  if (!reference->integrating()) {
    // Three time constants cover 95 % of any first-order step: a level that has not reached
    // the switch by then settles inside the band and never will. A T far beyond every half
    // measured is no ground to wait that long (noise or a hidden dead band made it up): a
    // few of the longest halves seen then decide.
    Seconds settled = 3.0 * reference->time_constant;
    if (std::isfinite(longest_half_))
      settled = std::min(settled, params_.reset_factor * longest_half_);
    limit = std::isfinite(limit) ? std::max(limit, settled) : settled;
  }
  return start + limit;
}

void AdaptiveController::set_output(double u) {
  applied_.reset();  // until the daemon says it applies something else
  if (!std::isfinite(u)) {
    output_ = range_.clamp(output_);
    return;
  }
  // Below the floor the pump moves nothing: it may as well be stopped.
  output_ = u <= floor_ ? range_.min : range_.clamp(u);
}

void AdaptiveController::begin_half(Seconds t, Direction direction, bool starts_at_switch) {
  direction_ = direction;
  half_ = HalfInProgress{t, input_for(direction), starts_at_switch};
  set_output(half_.input);
  deadline_ = half_deadline(t, direction);
}

void AdaptiveController::finish_half(Seconds t) {
  std::optional<HalfCycle> measured;
  if (half_.valid && t > half_.start) {
    measured = HalfCycle{half_.input, t - half_.start};
    longest_half_ = std::isfinite(longest_half_) ? std::max(longest_half_, measured->duration)
                                                 : measured->duration;
    Seconds& fastest = fastest_crossing_.at(
        side_index(direction_ == Direction::kFalling ? Edge::kLower : Edge::kUpper));
    fastest = fastest > 0.0 ? std::min(fastest, measured->duration) : measured->duration;
  }
  if (direction_ == Direction::kFalling) last_falling_ = measured;
  if (direction_ == Direction::kRising) last_rising_ = measured;
  if (direction_ == Direction::kRising && measured) {
    if (rising_count_ == rising_halves_.size()) {
      std::shift_left(rising_halves_.begin(), rising_halves_.end(), 1);
      --rising_count_;
    }
    rising_halves_.at(rising_count_++) = *measured;
  }
}

void AdaptiveController::account_input(Seconds t) {
  if (drift_ && model_ && t > last_event_) {
    const double u = applied_.value_or(output());
    drift_->input_seconds += model_->effective(u) * (t - last_event_);
    if (u <= model_->dead_input) drift_->off_seconds += t - last_event_;
  }
  last_event_ = t;
}

void AdaptiveController::applied_output(Seconds t, double u) {
  account_input(t);
  applied_ = u;
}

void AdaptiveController::assisted(Seconds t, double equivalent) {
  applied_output(t, equivalent);
  if (excursion_) excursion_->judged = false;
  half_.valid = false;
  last_falling_.reset();
  last_rising_.reset();
}

void AdaptiveController::unassisted(Seconds t) {
  account_input(t);
  applied_.reset();
}

void AdaptiveController::on_switches(Seconds t, SwitchState switches) {
  account_input(t);
  switches = as_filling(switches, duty_);
  const SwitchState previous = switches_;
  const bool chatter = record_switch_changes(t, switches);
  sensor_fault_ = switches.impossible();
  if (sensor_fault_) return;  // hold: the daemon decides the safe output for a sensor fault
  track_excursion(t, previous, switches, chatter);

  if (!oscillating()) {
    if (!chatter) on_switches_while_holding(t, switches);
  } else if (switches.both_on() && direction_ != Direction::kFalling) {
    on_upper_point_reached(t);
  } else if (switches.both_off() && direction_ != Direction::kRising) {
    on_lower_point_reached(t);
  }
  // An envelope due at once takes over from the output the phase has just chosen.
  if (envelope_deadline_ <= t) on_envelope_deadline(t);
}

bool AdaptiveController::record_switch_changes(Seconds t, SwitchState switches) {
  const SwitchState previous = switches_;
  switches_ = switches;
  bool chatter = false;
  for (const auto& [changed, index] : {std::pair{previous.lower != switches.lower, 0},
                                       std::pair{previous.upper != switches.upper, 1}}) {
    if (!changed) continue;
    auto& last = last_change_[static_cast<std::size_t>(index)];
    chatter = chatter || t - last < params_.debounce_s;
    last = t;
  }
  return chatter;
}

void AdaptiveController::on_switches_while_holding(Seconds t, SwitchState switches) {
  if (phase_ == Phase::kCorrecting && model_->integrating()) {
    const bool at_upper = switches.both_on();
    const bool at_lower = switches.both_off();
    const Edge far = correcting_from_ == Edge::kLower ? Edge::kUpper : Edge::kLower;
    if ((far == Edge::kUpper && at_upper) || (far == Edge::kLower && at_lower)) {
      remeasure_at_far_switch(t, far);
      enter_settling(t, far);
    } else if (at_upper || at_lower) {
      handle_disturbance(t, correcting_from_);
    }
    return;
  }
  if (phase_ == Phase::kCorrecting && switches.in_band()) {
    phase_ = Phase::kConstant;  // the corrected μ* brought the level back into the band
    deadline_ = kNever;
    return;
  }
  // The settling move starts at one switching point: only the far one is an overshoot.
  const bool settling = phase_ == Phase::kSettling;
  if (settling && settling_extended_ && switches.in_band()) {
    enter_constant(t);  // the switch that held out has confirmed the band
    return;
  }
  if (switches.both_off() && !(settling && settling_from_ == Edge::kLower)) {
    handle_disturbance(t, Edge::kLower);
  }
  if (switches.both_on() && !(settling && settling_from_ == Edge::kUpper)) {
    handle_disturbance(t, Edge::kUpper);
  }
}

void AdaptiveController::on_upper_point_reached(Seconds t) {
  const bool was_rising = direction_ == Direction::kRising;
  if (was_rising) finish_half(t);
  if (phase_ == Phase::kReidentifying) {
    on_reidentification_half(t, Edge::kUpper);
    return;
  }
  if (was_rising) {
    ++completed_cycles_;
    if (phase_ == Phase::kInitializing) {
      phase_ = Phase::kMeanIteration;
      learning_cycle_ = 1;
    } else if (last_falling_ && last_rising_) {
      on_cycle_complete(t, CycleMeasurement{*last_falling_, *last_rising_});
      if (!oscillating()) return;
    }
  }
  last_falling_.reset();
  last_rising_.reset();
  begin_half(t, Direction::kFalling, true);
}

void AdaptiveController::on_lower_point_reached(Seconds t) {
  if (direction_ == Direction::kFalling) finish_half(t);
  if (phase_ == Phase::kReidentifying) {
    on_reidentification_half(t, Edge::kLower);
    return;
  }
  begin_half(t, Direction::kRising, true);
}

void AdaptiveController::on_cycle_complete(Seconds t, const CycleMeasurement& cycle) {
  narrowest_delta_ = std::min(narrowest_delta_, cycle.amplitude());
  switch (phase_) {
    case Phase::kMeanIteration: {
      // Unsaturated, |μ̃ − μ| = δ·|t⁺ − t⁻| / (t⁺ + t⁻): the seed's symmetry test. Written in
      // μ it also ends the iteration when one input saturates and t⁺ = t⁻ is out of reach.
      const double previous_mu = mu_;
      mu_ = clamp_working(mean_input(cycle));
      const bool converged =
          std::abs(mu_ - previous_mu) <= 0.5 * params_.symmetry_tolerance * cycle.amplitude();
      if (converged || learning_cycle_ >= params_.max_mean_iterations) {
        if (params_.reuse_mean_cycle) {
          wide_cycle_ = cycle;
          delta_ *= rho_effective_;
          phase_ = Phase::kIdentifySecond;
        } else {
          phase_ = Phase::kIdentifyFirst;
        }
      }
      break;
    }
    case Phase::kIdentifyFirst:
      wide_cycle_ = cycle;
      delta_ *= rho_effective_;
      phase_ = Phase::kIdentifySecond;
      break;
    case Phase::kIdentifySecond: {
      if (const auto dead_band = find_dead_band(*wide_cycle_, cycle)) {
        adopt(*dead_band);
        constant_from_reidentification_ = false;
        enter_settling(t, Edge::kUpper);
        return;
      }
      // With the pump off in every falling half, a dead band can only be told from the
      // rising halves, and they need a third input: one more, narrower cycle gives it.
      if (falling_at_floor(*wide_cycle_, cycle) &&
          distinct_inputs(std::span<const HalfCycle>(rising_halves_.data(), rising_count_),
                          kInputResolution * range_.span()) < 3 &&
          extra_identification_cycles_ < params_.max_extra_identification_cycles) {
        ++extra_identification_cycles_;
        delta_ *= rho_effective_;
        break;
      }
      const auto time_constant = identify_time_constant(*wide_cycle_, cycle);
      if (!time_constant &&
          extra_identification_cycles_ < params_.max_extra_identification_cycles) {
        ++extra_identification_cycles_;
        delta_ *= rho_effective_;
        break;
      }
      const auto model = estimate_from_cycle(cycle, time_constant.value_or(kNever));
      if (!model) {
        fall_back(t);
        return;
      }
      adopt(*model);
      constant_from_reidentification_ = false;
      enter_settling(t, Edge::kUpper);
      return;
    }
    case Phase::kInitializing:
    case Phase::kSettling:
    case Phase::kConstant:
    case Phase::kCorrecting:
    case Phase::kReidentifying:
      break;
  }
  ++learning_cycle_;
  previous_mean_duration_ = cycle.mean_duration();
}

void AdaptiveController::on_reidentification_half(Seconds t, Edge reached) {
  if (last_falling_ && last_rising_) {
    ++completed_cycles_;
    const CycleMeasurement cycle{*last_falling_, *last_rising_};
    const auto estimate = estimate_from_cycle(cycle, model_->time_constant);
    const bool plausible = estimate && estimate->mu_star > floor_ &&
                           estimate->mu_star < range_.max &&
                           estimate->delta_star < 0.5 * range_.span();
    if (!plausible) {
      fall_back(t);
      return;
    }
    narrowest_delta_ = std::min(narrowest_delta_, cycle.amplitude());
    LearnedModel learned = *estimate;
    learned.mu_star = consistent_mu(learned.mu_star);
    adopt(learned);
    constant_from_reidentification_ = true;
    enter_settling(t, reached);
    return;
  }
  begin_half(t, reached == Edge::kUpper ? Direction::kFalling : Direction::kRising, true);
}

void AdaptiveController::enter_settling(Seconds t, Edge from) {
  const LearnedModel& model = *model_;
  // An integrating model has no δ*: settle with the amplitude that was last seen to move it.
  const double amplitude = model.integrating() ? delta_ : params_.kappa * model.delta_star;
  const double sign = from == Edge::kUpper ? -1.0 : 1.0;
  const double settling_input = clamp_working(model.mu_star + sign * amplitude);
  const Seconds duration = model.settle_time(from, settling_input, params_.settling);
  mu_ = model.mu_star;
  delta_ = amplitude;
  if (!std::isfinite(duration)) {
    enter_constant(t);
    return;
  }
  // A settling move starts at a switching point with what was just learnt.
  if (model.integrating()) {
    drift_ = DriftReference{t, from, 0.0};
    last_event_ = t;
  }
  phase_ = Phase::kSettling;
  settling_from_ = from;
  settling_since_ = t;
  settling_extended_ = false;
  direction_ = Direction::kHolding;
  set_output(settling_input);
  // A model in doubt (its last settling already ended out of band: a hidden dead band, a T
  // that noise made up) can predict a move far longer than anything measured, with the level
  // stuck outside the band all along. Its move to the centre is given no longer than the
  // slowest half just measured took to cross the whole band; ended early inside the band,
  // the constant μ* takes the level on.
  Seconds believable = kNever;
  if (settling_failed_ && last_falling_ && last_rising_) {
    believable = std::max(last_falling_->duration, last_rising_->duration);
  }
  deadline_ = t + std::min(duration, believable);
  // The move starts at the switching point under the gentlest input that gets to y*: its way
  // back through the switch's zone is slower than a learning half's.
  const Seconds returned = latest_return_.at(side_index(from));
  if (excursion_ && !excursion_->forced && excursion_->side == from && returned > 0.0) {
    envelope_deadline_ = std::max(envelope_deadline_,
                                  t + std::min(0.5 * (deadline_ - t), kSettlingReturn * returned));
  }
}

// Constant output is held only while the switches say the level is in the band. A settling
// move that ends with a switch still reporting "out of band" (the level stopped inside that
// switch's hysteresis zone, or the model is wrong) is continued once for as long again,
// until that switch confirms; if it still does not, the model is wrong, and the level is
// treated as having left the band there.
void AdaptiveController::end_settling(Seconds t) {
  const bool out_of_band = switches_.both_on() || switches_.both_off();
  if (!out_of_band) {
    enter_constant(t);
    return;
  }
  if (!settling_extended_) {
    settling_extended_ = true;
    deadline_ = t + (t - settling_since_);
    return;
  }
  handle_disturbance(t, switches_.both_off() ? Edge::kLower : Edge::kUpper);
}

void AdaptiveController::enter_constant(Seconds t) {
  if (!(model_->mu_star > floor_)) {
    fall_back(t);  // μ* would hold a pump that moves nothing: the model is wrong
    return;
  }
  phase_ = Phase::kConstant;
  direction_ = Direction::kHolding;
  mu_ = model_->mu_star;
  set_output(mu_);
  deadline_ = kNever;
  constant_since_ = t;
  settling_failed_ = false;
}

void AdaptiveController::record_constant_exit(Edge crossed) {
  mu_bracket_.reset();
  if (phase_ != Phase::kConstant) {
    last_exit_.reset();
    return;
  }
  if (last_exit_ && last_exit_->edge != crossed) {
    const double too_low = crossed == Edge::kLower ? mu_ : last_exit_->mu;
    const double too_high = crossed == Edge::kUpper ? mu_ : last_exit_->mu;
    if (too_low < too_high) mu_bracket_ = std::pair{too_low, too_high};
  }
  last_exit_ = ConstantExit{mu_, crossed};
}

// One cycle of short, noisy halves, or of halves that hide a dead band, can put μ* where the
// constant phases just showed it is not. The level that fell out under μ says μ* is higher,
// and one that rose out says it is lower; the (17) prediction is then the better guess, and
// with the previous phase left by the other edge, the middle of the two.
double AdaptiveController::consistent_mu(double estimate) const {
  if (mu_bracket_) {
    const auto [low, high] = *mu_bracket_;
    return estimate > low && estimate < high ? estimate : 0.5 * (low + high);
  }
  if (!last_exit_ || !provisional_model_) return estimate;
  const bool contradicted = last_exit_->edge == Edge::kLower ? !(estimate > last_exit_->mu)
                                                             : !(estimate < last_exit_->mu);
  return contradicted ? provisional_model_->mu_star : estimate;
}

void AdaptiveController::handle_disturbance(Seconds t, Edge crossed, bool at_point) {
  ++disturbances_;
  if (phase_ == Phase::kSettling) settling_failed_ = true;
  record_constant_exit(crossed);
  LearnedModel& model = *model_;
  const bool low = crossed == Edge::kLower;
  const double sign = low ? 1.0 : -1.0;

  if (model.integrating()) {
    if (drift_correctable(t) && correct_integrating(t, crossed)) {
      return;
    }
    const double amplitude = std::isfinite(narrowest_delta_) ? narrowest_delta_ : delta0_;
    provisional_model_.reset();
    begin_learning(Phase::kInitializing, model.mu_star, amplitude);
    begin_half(t, low ? Direction::kRising : Direction::kFalling, at_point);
    return;
  }

  // The seed's (20) with its signs corrected: a level that fell out (gain dropped) needs a
  // larger amplitude, 1/δ̃* = 1/δ* − 1/μ*.
  std::optional<double> gain_corrected_delta;
  if (model.mu_star > 0.0) {
    const double inverse = 1.0 / model.delta_star - sign / model.mu_star;
    if (inverse > 0.0) gain_corrected_delta = 1.0 / inverse;
  }

  if (params_.rejection == Rejection::kOffset ||
      (params_.rejection == Rejection::kGain && gain_corrected_delta)) {
    if (params_.rejection == Rejection::kGain) model.delta_star = *gain_corrected_delta;
    model.mu_star = clamp_working(model.mu_star + sign * model.delta_star);  // (17)
    phase_ = Phase::kCorrecting;
    direction_ = Direction::kHolding;
    correcting_from_ = crossed;
    mu_ = model.mu_star;
    set_output(mu_);
    deadline_ = t + params_.correction_timeout_factor * model.time_constant;
    return;
  }

  // Cause 3: learn again from μ by (17) and δ by (20), never narrower than the amplitude the
  // last learning used (the seed's rule), so that the switches stay reachable.
  const double predicted_delta = gain_corrected_delta.value_or(model.delta_star);
  LearnedModel predicted = model;
  predicted.mu_star = clamp_working(model.mu_star + sign * model.delta_star);
  predicted.delta_star = predicted_delta;
  double amplitude = params_.kappa * predicted_delta;
  if (std::isfinite(narrowest_delta_)) amplitude = std::max(amplitude, narrowest_delta_);

  // A re-identified model that did not even reach the constant phase, or held it only
  // briefly, puts T itself in doubt.
  const bool reidentification_trusted =
      !constant_from_reidentification_ ||
      (phase_ == Phase::kConstant &&
       t - constant_since_ >= params_.reidentification_trust_factor * model.time_constant);
  const bool quick = params_.one_cycle_reidentification && reidentification_trusted;
  provisional_model_ = predicted;
  begin_learning(quick ? Phase::kReidentifying : Phase::kInitializing, predicted.mu_star,
                 amplitude);
  begin_half(t, low ? Direction::kRising : Direction::kFalling, at_point);
}

// A constant phase's or a correction's exit is corrected from the drift; so is a settling move
// that overshoots, once its drift is long enough to balance: the switch times carry an
// uncertainty of the order of the debounce (a bus's latency, a float's zone), which a drift of
// ten debounce times shrinks to a few percent of μ*; a shorter one learns again.
bool AdaptiveController::drift_correctable(Seconds t) const {
  constexpr double kBalancingDebounces = 10.0;
  if (phase_ == Phase::kConstant || phase_ == Phase::kCorrecting) return true;
  return phase_ == Phase::kSettling && drift_ &&
         t - drift_->since >= kBalancingDebounces * params_.debounce_s;
}

// An integrating plant balances at μ*: between two visits of the level to switching points
// the plant had ∫u dt = μ*·Δt + E·(band crossings upward), with E the effort to cross the
// band, so a level back at a switch says what μ* is now, whatever moved it (the inflow, or
// an estimate that was off).
std::optional<double> AdaptiveController::balancing_input(Seconds t, Edge crossed) const {
  if (!drift_ || !(t > drift_->since) || !(model_->crossing_effort > 0.0)) return std::nullopt;
  return clamp_working(
      (drift_->input_seconds - upward_crossings(drift_->side, crossed) * model_->crossing_effort) /
      (t - drift_->since));
}

// The level back at a switch under an integrating model: μ* as the drift says, and a push
// across the band to the far switch, where what the push took says what E is now (a worn
// pump shows there); the settling move from that switch takes the level to the centre. The
// envelope's full range on the way counts like any other input. A level that leaves by the
// same switch again was pushed too weakly: corrected again, from this exit.
bool AdaptiveController::correct_integrating(Seconds t, Edge crossed) {
  const auto balancing = balancing_input(t, crossed);
  if (!balancing) return false;
  LearnedModel& model = *model_;
  model.mu_star = *balancing;
  correction_drift_ = DriftBalance{t - drift_->since, drift_->input_seconds,
                                   upward_crossings(drift_->side, crossed), drift_->off_seconds};
  drift_ = DriftReference{t, crossed, 0.0, 0.0};
  last_event_ = t;
  phase_ = Phase::kCorrecting;
  correcting_from_ = crossed;
  direction_ = Direction::kHolding;
  mu_ = model.mu_star;
  const double sign = crossed == Edge::kLower ? 1.0 : -1.0;
  const double push = clamp_working(mu_ + sign * delta_);
  set_output(push);
  // The push is at least a learning amplitude off the corrected μ*, which a change during
  // the drift makes too small: the level always moves, but may take several crossings'
  // time (the same switch again if the push is on the wrong side: corrected once more).
  // A push that the range clamps onto μ* itself predicts no crossing: then the longest half
  // seen bounds it, as a learning's wait.
  constexpr double kPushPatience = 4.0;
  Seconds crossing = crossed == Edge::kLower ? model.rise_time(push) : model.fall_time(push);
  if (!std::isfinite(crossing)) crossing = longest_half_;
  deadline_ =
      std::isfinite(crossing) ? t + kPushPatience * params_.reset_factor * crossing : kNever;
  return true;
}

// At the far switch after a correction. The drift before the exit and the crossing since
// are two balances, I = μ*·Δt + E·(crossings), which fix μ* and E together if the plant
// held still through both: a worn pump's E. A change of the inflow during the drift (the
// usual reason for the exit) spoils the first balance; E, the pump's, then seems to have
// moved by far more than wear moves it, and the crossing alone, with the E known, gives
// the new μ* exactly. If it was the pump instead (clogged, worn, another impeller), that μ*
// is off and the level is out again within a few crossings, where the next correction's pair
// finds the same new E again (to 10 %): then it is taken. An inflow change holds its μ* until
// the next change, and two changes do not agree like that.
//
// A crossing with the pump still throughout (the push below the dead input) counts the
// dead input as the pump's input, and that d may be another pump's, taken over at a change
// of duty: then E solved from it is off by (d − d_true)·Δt, the other way from a crossing
// with the pump running. Such a crossing doubts d, not E: with μ* from the drift and E, it
// implies d = μ* + sign·E/Δt, taken when the next such crossing implies it again.
void AdaptiveController::remeasure_at_far_switch(Seconds t, Edge reached) {
  if (!drift_ || !correction_drift_ || !(t > drift_->since)) return;
  LearnedModel& model = *model_;
  const double crossing_sign = reached == Edge::kUpper ? 1.0 : -1.0;
  const double crossing_time = t - drift_->since;
  const double crossing_input = drift_->input_seconds;
  const auto [drift_time, drift_input, drift_crossings, drift_off] = *correction_drift_;
  // drift_crossings is 0 or −crossing_sign: det = crossing_sign·(drift_time + crossing_time).
  const double det = drift_time * crossing_sign - crossing_time * drift_crossings;
  const double mu = (drift_input * crossing_sign - crossing_input * drift_crossings) / det;
  const double effort = (drift_time * crossing_input - crossing_time * drift_input) / det;
  const bool solved = std::isfinite(mu) && std::isfinite(effort) && effort > 0.0;
  constexpr double kPlausibleEffortChange = 0.2;
  const bool plausible =
      solved && std::abs(effort / model.crossing_effort - 1.0) <= kPlausibleEffortChange;
  constexpr double kSameEffort = 0.03;
  constexpr double kDoubtCrossings = 4.0;
  constexpr double kStillShare = 0.95;
  const bool pump_still = drift_->off_seconds >= kStillShare * crossing_time &&
                          drift_off <= (1.0 - kStillShare) * drift_time;
  if (pump_still && !plausible && dead_input_assumed_) {
    if (remeasure_dead_input(crossing_sign, crossing_time, kSameEffort)) return;
    doubted_dead_ =
        DoubtedDeadInput{model.mu_star + crossing_sign * model.crossing_effort / crossing_time,
                         t + kDoubtCrossings * crossing_time};
  } else {
    const bool confirmed = solved && doubted_ && drift_->since <= doubted_->until &&
                           std::abs(effort / doubted_->effort - 1.0) <= kSameEffort;
    doubted_.reset();
    if (plausible || confirmed) {
      model.mu_star = clamp_working(mu);
      model.crossing_effort = effort;
      return;
    }
    // A μ* from the crossing with a stale E takes the level out again within a few crossings.
    if (solved) doubted_ = DoubtedEffort{effort, t + kDoubtCrossings * crossing_time};
  }
  model.mu_star =
      clamp_working((crossing_input - crossing_sign * model.crossing_effort) / crossing_time);
}

// The crossing with the pump still, μ* being the drift's: the d it implies, taken (true) when
// the doubted one agrees with it and it lies between the floor's bound and μ*.
bool AdaptiveController::remeasure_dead_input(double crossing_sign, Seconds crossing_time,
                                              double tolerance) {
  LearnedModel& model = *model_;
  const double implied = model.mu_star + crossing_sign * model.crossing_effort / crossing_time;
  const bool confirmed =
      doubted_dead_ && drift_->since <= doubted_dead_->until &&
      std::abs((model.mu_star - implied) / (model.mu_star - doubted_dead_->dead_input) - 1.0) <=
          tolerance;
  if (!confirmed || !(implied >= floor_bound_) || !(implied < model.mu_star)) return false;
  doubted_dead_.reset();
  floor_ = implied;
  model.dead_input = implied;
  return true;
}

void AdaptiveController::fall_back(Seconds t) {
  ++resets_;
  Direction direction = direction_;
  if (direction == Direction::kHolding) {
    direction = correcting_from_ == Edge::kLower ? Direction::kRising : Direction::kFalling;
  }
  // A one-cycle re-identification that missed keeps the last good model as its start: a
  // learning around its μ* at twice the amplitude that missed. Only when that one's waits run
  // out too has the plant changed beyond it, and the full range starts again.
  const bool from_reidentification = phase_ == Phase::kReidentifying && model_.has_value();
  const double mu = from_reidentification ? clamp_working(mu_) : mu0_;
  const double delta = from_reidentification ? std::min(2.0 * delta_, delta0_) : delta0_;
  provisional_model_.reset();
  narrowest_delta_ = kNever;
  begin_learning(Phase::kInitializing, mu, delta);
  begin_half(t, direction, false);
}

void AdaptiveController::forget_constant_exits() {
  last_exit_.reset();
  mu_bracket_.reset();
  drift_.reset();
}

void AdaptiveController::discard_measurement() {
  drift_.reset();
  if (excursion_) excursion_->judged = false;
  half_.valid = false;
  last_falling_.reset();
  last_rising_.reset();
}

void AdaptiveController::on_deadline(Seconds t) {
  account_input(t);
  if (t >= envelope_deadline_) on_envelope_deadline(t);
  if (t < deadline_) return;
  switch (phase_) {
    case Phase::kSettling:
      end_settling(t);
      return;
    case Phase::kConstant:
      deadline_ = kNever;
      return;
    case Phase::kIdentifySecond:
      retry_identification(t);
      return;
    case Phase::kReidentifying:
      if (!reidentification_widened_) {
        widen_reidentification(t);
        return;
      }
      fall_back(t);
      return;
    case Phase::kInitializing:
    case Phase::kMeanIteration:
    case Phase::kIdentifyFirst:
    case Phase::kCorrecting:
      fall_back(t);
      return;
  }
}

// δ2 was below δ*: the next attempt narrows less. The plant has not changed, so the rising
// halves measured so far still describe it.
void AdaptiveController::retry_identification(Seconds t) {
  const double rho_before = rho_effective_;
  rho_effective_ = 0.5 * (1.0 + rho_effective_);
  if (wide_cycle_ && !identification_retried_) {
    // The wide cycle still describes the plant: only the narrow one needs doing again, wider,
    // from where the level is now. (Wider than the one that timed out, also when the wide
    // cycle's inputs were clipped to the range.)
    identification_retried_ = true;
    delta_ =
        std::max(wide_cycle_->amplitude() * rho_effective_, delta_ * rho_effective_ / rho_before);
    extra_identification_cycles_ = 0;
    last_falling_.reset();
    last_rising_.reset();
    begin_half(t, direction_, false);
    return;
  }
  const auto rising = rising_halves_;
  const std::size_t rising_count = rising_count_;
  fall_back(t);
  rising_halves_ = rising;
  rising_count_ = rising_count;
}

// The far switch was not reached under μ ± κδ*: the stored δ* (or the one predicted from a
// disturbance) is a little small, and the level settled inside the band short of the switch.
// Twice the amplitude gets there without the full range; the half in progress is no
// measurement any more, and the cycle after it is measured at the wider amplitude.
void AdaptiveController::widen_reidentification(Seconds t) {
  reidentification_widened_ = true;
  delta_ = std::min(2.0 * delta_, range_.span());
  last_falling_.reset();
  last_rising_.reset();
  begin_half(t, direction_, false);
}

bool AdaptiveController::falling_at_floor(const CycleMeasurement& wide,
                                          const CycleMeasurement& narrow) const {
  const HalfCycle& first = wide.falling;
  const HalfCycle& second = narrow.falling;
  const bool both_at_floor = first.input <= floor_ && second.input <= floor_;
  const bool higher_no_slower =
      second.input > first.input && second.duration <= (1.0 + kDeadFallTolerance) * first.duration;
  return both_at_floor || higher_no_slower;
}

// Both falling halves of the identification ran with the pump moving nothing: both at the
// floor, or the narrow one at a higher input and no slower. Then their inputs are not what
// the plant got, and the rising halves of this learning say what the pump's dead input is.
std::optional<LearnedModel> AdaptiveController::find_dead_band(
    const CycleMeasurement& wide, const CycleMeasurement& narrow) const {
  const std::span<const HalfCycle> rising(rising_halves_.data(), rising_count_);
  if (!falling_at_floor(wide, narrow)) {
    // Only the wide fall ran at the floor: the pump may have moved nothing there either.
    if (!(wide.falling.input <= floor_) || rising.size() < 3) return std::nullopt;
    auto model = identify_with_dead_wide_fall(wide, narrow);
    if (model && !(model->dead_input < narrow.falling.input)) return std::nullopt;
    return better_with_dead_band(model, wide, narrow);
  }
  const HalfCycle& first = wide.falling;
  const HalfCycle& second = narrow.falling;
  // Pump off twice must fall alike, or the plant changed between them.
  const Seconds pump_off_fall = 0.5 * (first.duration + second.duration);
  if (std::abs(first.duration - second.duration) > kDeadFallTolerance * pump_off_fall) {
    return std::nullopt;
  }
  // Three halves at three inputs fit three unknowns whatever they are: only a fourth can
  // contradict the model.
  if (rising.size() < 4 || distinct_inputs(rising, kInputResolution * range_.span()) < 3) {
    return std::nullopt;
  }
  // A first-order model tends to the integrating one as T grows: the simpler one is taken
  // unless the first-order one predicts the rising halves clearly better.
  auto first_order = identify_with_dead_input(rising, pump_off_fall);
  auto integrating = identify_integrating_with_dead_input(rising, pump_off_fall);
  if (first_order && integrating &&
      rising_prediction_error(*first_order, rising) <
          0.5 * rising_prediction_error(*integrating, rising)) {
    integrating.reset();
  }
  return better_with_dead_band(integrating ? integrating : first_order, wide, narrow);
}

// A dead band is an extra unknown, taken only when the data ask for it: the model without
// one, identified as usual, must explain the rising halves clearly worse.
std::optional<LearnedModel> AdaptiveController::better_with_dead_band(
    std::optional<LearnedModel> model, const CycleMeasurement& wide,
    const CycleMeasurement& narrow) const {
  const std::span<const HalfCycle> rising(rising_halves_.data(), rising_count_);
  if (!model || !(model->dead_input > floor_ + kDeadBandMargin * range_.span()) ||
      !(model->mu_star < range_.max)) {
    return std::nullopt;
  }
  double plain_error = kNever;
  if (const auto T = identify_time_constant(wide, narrow)) {
    if (const auto plain = estimate_from_cycle(narrow, *T)) {
      plain_error = rising_prediction_error(*plain, rising);
    }
  }
  // Clean switching times fit to a few percent; and the plain model, where it exists, must
  // do clearly worse.
  constexpr double kAgreement = 0.05;
  const double dead_error = rising_prediction_error(*model, rising);
  if (!(dead_error <= kAgreement) || !(dead_error < 0.5 * plain_error)) return std::nullopt;
  return model;
}

}  // namespace abcd::control
