#include "abcd/daemon/loop.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <utility>

namespace abcd::daemon {
namespace {

constexpr Seconds kHour = 3600.0;
constexpr Seconds kSlewTick = 0.02;

void require(bool condition, const std::string& field, const char* rule) {
  if (!condition) throw std::invalid_argument(field + " " + rule);
}

// The spill and dry levels and the alarm floats in the controller's filling terms: a sump's
// spill is below its mirrored band.
control::LimitForecast limit_forecast(const LoopParams& p) {
  const double spill = p.in_bands(p.spill_above_upper);
  const double dry = p.in_bands(p.dry_below_lower);
  const bool spill_below = control::filling_side(p.duty, true) == control::LimitSide::kBelow;
  control::LimitForecast forecast(p.actuator, spill_below ? spill : dry, spill_below ? dry : spill);
  forecast.set_alarm_float(control::filling_side(p.duty, false),
                           p.in_bands(p.low_alarm_below_lower));
  forecast.set_alarm_float(control::filling_side(p.duty, true),
                           p.in_bands(p.high_alarm_above_upper));
  return forecast;
}

}  // namespace

double default_alarm_output(Duty duty, bool high, const ActuatorRange& actuator) {
  return (duty == Duty::kEmpty) == high ? actuator.max : actuator.min;
}

void LoopParams::validate() const {
  actuator.validate();
  controller.validate(actuator);
  require(safe_output >= actuator.min && safe_output <= actuator.max, "safe_output",
          "must lie inside the actuator range");
  require(switch_timeout > 0.0, "switch_timeout_s", "must be positive");
  if (station) station->validate();
  require(slew_rate >= 0.0, "slew_rate", "must be >= 0");
  require(max_starts_per_hour >= 0, "max_starts_per_hour", "must be >= 0");
  require(min_off_time >= 0.0, "min_off_time_s", "must be >= 0");
  require(min_switch_interval >= 0.0, "min_switch_interval_s", "must be >= 0");
  require(no_progress_factor > 1.0, "no_progress_factor", "must be above 1");
  require(no_progress.retry_after >= 0.0, "no_progress.retry_after_s", "must be >= 0");
  require(no_progress.max_tries >= 0, "no_progress.max_tries", "must be >= 0");
  require(max_run_time >= 0.0, "max_run_time_s", "must be >= 0");
  require(min_run_time >= 0.0, "min_run_time_s", "must be >= 0");
  require(manual_timeout >= 0.0, "manual_timeout_s", "must be >= 0");
  require(band_volume >= 0.0 && std::isfinite(band_volume), "flows.band_volume_m3", "must be >= 0");
  require(pump_power_kW >= 0.0 && std::isfinite(pump_power_kW), "flows.pump_power_kW",
          "must be >= 0");
  capacity.validate();
  for (const auto& [value, field] :
       {std::pair{band_height, "flows.band_height_m"},
        std::pair{spill_above_upper, "flows.spill_above_upper_m"},
        std::pair{dry_below_lower, "flows.dry_below_lower_m"},
        std::pair{high_alarm_above_upper, "flows.high_alarm_above_upper_m"},
        std::pair{low_alarm_below_lower, "flows.low_alarm_below_lower_m"}}) {
    require(value >= 0.0 && std::isfinite(value), field, "must be >= 0");
    require(value == 0.0 || band_height > 0.0, field, "needs flows.band_height_m");
  }
  diagnosis.validate();
  require(drive.run_feedback_timeout > 0.0 && std::isfinite(drive.run_feedback_timeout),
          "drive.run_feedback_timeout_s", "must be positive");
  for (const auto& [alarm, field] :
       {std::pair{&high_alarm, "alarms.high.output"}, std::pair{&low_alarm, "alarms.low.output"}}) {
    require(!alarm->fitted || (alarm->output >= actuator.min && alarm->output <= actuator.max),
            field, "must lie inside the actuator range");
  }
}

Controllers::Controllers(const LoopParams& params)
    : adaptive(params.actuator, params.controller, params.duty) {
  if (params.station) station.emplace(*params.station, adaptive, params.actuator, params.duty);
}

Controllers::Controllers(const Controllers& other)
    : adaptive(other.adaptive), station(other.station) {
  if (station) station->rebind(adaptive);
}

Controllers::Controllers(Controllers&& other) noexcept
    : adaptive(std::move(other.adaptive)), station(std::move(other.station)) {
  if (station) station->rebind(adaptive);
}

Controllers& Controllers::operator=(const Controllers& other) {
  if (this == &other) return *this;
  adaptive = other.adaptive;
  station = other.station;
  if (station) station->rebind(adaptive);
  return *this;
}

Controllers& Controllers::operator=(Controllers&& other) noexcept {
  adaptive = std::move(other.adaptive);
  station = std::move(other.station);
  if (station) station->rebind(adaptive);
  return *this;
}

double Loop::pump_output(std::size_t pump) const {
  if (!control_.station) return pump == 0 ? applied_ : params_.actuator.min;
  const control::PumpStation& station = *control_.station;
  if (station.pumps().at(pump).faulted) return params_.actuator.min;
  if (pump == station.duty_pump()) return applied_;
  // An alarm float that runs the pump runs every healthy pump, as float controllers do.
  const auto forced = alarm_override();
  if (forced && *forced > params_.actuator.min && mode_ != Mode::kOff) return applied_;
  // The assist pump runs beside the duty pump only as the station says, in auto.
  const bool assisting =
      station.assist_pump() == pump && mode_ == Mode::kAuto && !fail_safe() && controller_started_;
  return assisting ? applied_ : params_.actuator.min;
}

std::vector<PumpState> Loop::pump_states() const {
  std::vector<PumpState> states;
  if (!control_.station) return states;
  const control::PumpStation& station = *control_.station;
  for (std::size_t i = 0; i < station.pumps().size(); ++i) {
    states.push_back(
        {params_.station->pumps[i].name, station.pumps()[i], i == station.duty_pump()});
    // Out only until its module is up: no latched fault for a restart or a reload to keep.
    const bool waiting = i < pump_fault_inputs_.size() && pump_fault_inputs_[i].until_module_up;
    if (waiting) states.back().record.faulted = false;
  }
  return states;
}

void Loop::restore_pumps(const std::vector<PumpState>& pumps) {
  if (!control_.station) return;
  std::vector<control::PumpRecord> records = control_.station->pumps();
  std::size_t duty = control_.station->duty_pump();
  for (std::size_t i = 0; i < records.size(); ++i) {
    const auto kept = std::find_if(pumps.begin(), pumps.end(), [&](const PumpState& p) {
      return p.name == params_.station->pumps[i].name;
    });
    if (kept == pumps.end()) continue;
    records[i] = kept->record;
    if (kept->duty) duty = i;
  }
  control_.station->restore(records, duty);
  said_duty_ = duty;
}

void Loop::restore_pump_counters(const std::vector<PumpState>& pumps) {
  std::vector<PumpState> counted;
  for (const PumpState& kept : pumps) {
    PumpState pump{kept.name, {}, kept.duty};
    pump.record.starts = kept.record.starts;
    pump.record.run_time = kept.record.run_time;
    pump.record.full_speed_equivalent = kept.record.full_speed_equivalent;
    pump.record.faulted = kept.record.faulted;
    counted.push_back(std::move(pump));
  }
  restore_pumps(counted);
}

double Loop::safe_pump_output(std::size_t pump) const {
  const std::size_t duty = control_.station ? control_.station->duty_pump() : 0;
  const bool faulted = control_.station && control_.station->pumps().at(pump).faulted;
  return pump == duty && !faulted ? safe_output() : params_.actuator.min;
}

void Loop::on_pump_fault(Seconds t, std::size_t pump, bool faulted) {
  if (!control_.station || pump >= control_.station->pumps().size()) return;
  pump_fault_inputs_.resize(control_.station->pumps().size());
  pump_fault_inputs_[pump].contact = faulted;
  // An open contact clears nothing: the fault is latched until clear-fault.
  if (faulted) take_pump_out(t, pump, "");
}

void Loop::on_pump_module(Seconds t, std::size_t pump, bool failed, std::string_view cause,
                          bool latch) {
  if (!control_.station || pump >= control_.station->pumps().size()) return;
  pump_fault_inputs_.resize(control_.station->pumps().size());
  PumpFaultInputs& inputs = pump_fault_inputs_[pump];
  inputs.module = failed;
  inputs.module_cause = failed ? std::string(cause) : std::string();
  if (failed) {
    take_pump_out(t, pump, cause, latch);
    return;
  }
  if (!inputs.until_module_up) return;
  inputs.until_module_up = false;
  if (control_.station->pumps()[pump].faulted && !inputs.any()) {
    control_.station->set_pump_fault(t, pump, false);
    fault_messages_.push_back("pump " + params_.station->pumps[pump].name +
                              " back in the station: its module is up");
    update_output(t);
  }
}

void Loop::take_pump_out(Seconds t, std::size_t pump, std::string_view cause, bool latch) {
  // A latched fault stays latched (one restored faulted, after a reload, is), and one that
  // waits for its module becomes latched by a latching cause.
  if (pump < pump_fault_inputs_.size()) {
    PumpFaultInputs& inputs = pump_fault_inputs_[pump];
    const bool faulted = control_.station->pumps()[pump].faulted;
    if (latch || (faulted && !inputs.until_module_up)) inputs.latched = true;
    inputs.until_module_up = !inputs.latched;
  }
  // Before the controller runs, the station takes the fault at its start, where a failover
  // translates the model the controller starts from.
  if (control_.station->pumps()[pump].faulted || !controller_started_) return;
  const std::size_t duty = control_.station->duty_pump();
  control_.station->set_pump_fault(t, pump, true);
  std::string message = "pump " + params_.station->pumps[pump].name + " faulted";
  if (!cause.empty()) message.append(" (its module: ").append(cause).append(")");
  const bool waits = pump < pump_fault_inputs_.size() && pump_fault_inputs_[pump].until_module_up;
  message.append(waits ? ": out of the station until its module is up"
                       : ": out of the station until clear-fault");
  if (pump == duty) message.append(", the duty passes on");
  fault_messages_.push_back(std::move(message));
  if (!control_.station->any_healthy()) {
    const bool waiting = std::any_of(pump_fault_inputs_.begin(), pump_fault_inputs_.end(),
                                     [](const PumpFaultInputs& in) { return in.until_module_up; });
    fault_messages_.emplace_back(waiting ? "no healthy pump left: nothing runs until a pump's "
                                           "module is up or clear-fault"
                                         : "no healthy pump left: nothing runs until clear-fault");
  }
  update_output(t);
}

void Loop::clear_pump_faults(Seconds t) {
  if (!control_.station) return;
  for (std::size_t i = 0; i < control_.station->pumps().size(); ++i) {
    const bool held = i < pump_fault_inputs_.size() && pump_fault_inputs_[i].any();
    if (!control_.station->pumps()[i].faulted || held) continue;
    if (i < pump_fault_inputs_.size()) {
      pump_fault_inputs_[i].latched = false;
      pump_fault_inputs_[i].until_module_up = false;
    }
    control_.station->set_pump_fault(t, i, false);
    fault_messages_.push_back("cleared: pump " + params_.station->pumps[i].name +
                              " back in the station");
  }
}

Loop::Loop(LoopParams params)
    : params_(std::move(params)),
      control_(params_),
      diagnosis_(params_.diagnosis, params_.controller.debounce_s, params_.actuator),
      applied_(params_.safe_output),
      flows_(params_.actuator, params_.capacity),
      limits_(limit_forecast(params_)) {
  params_.validate();
}

void Loop::restore_counters(const RunCounters& counters) {
  counters_ = counters;
  flows_.restore(counters.pumped_bands, counters.commissioned_gain,
                 counters.commissioned_time_constant);
}

void Loop::carry_diagnosis(const Loop& previous) {
  if (previous.params_.diagnosis == params_.diagnosis &&
      previous.params_.controller.debounce_s == params_.controller.debounce_s &&
      previous.params_.actuator == params_.actuator) {
    diagnosis_ = previous.diagnosis_;
  }
}

void Loop::start(Seconds t) {
  started_ = t;
  now_ = t;
  counted_until_ = t;
  last_output_update_ = t;
  applied_ = safe_output();
  if (applied_ <= params_.actuator.min) stopped_since_ = t;
  // No switch frame yet: nothing is known about the level, so the safe output at once.
  set_fault(fault::kSwitchTimeout, true, "no switch frame received since start");
}

void Loop::start_warm(Seconds t, const control::LearnedModel& model) {
  warm_model_ = model;
  if (params_.safe_output_learned) holding_output_ = params_.actuator.clamp(model.mu_star);
  start(t);
}

void Loop::start_controller(Seconds t, SwitchState switches) {
  if (warm_model_) {
    control_.adaptive.resume(t, switches, *warm_model_);
    if (control_.station) control_.station->attach(t, switches);
  } else {
    control_.driving().start(t, switches);
  }
  controller_started_ = true;
  for (std::size_t i = 0; i < pump_fault_inputs_.size(); ++i) {
    const PumpFaultInputs& inputs = pump_fault_inputs_[i];
    if (inputs.any()) take_pump_out(t, i, inputs.module_cause, !inputs.until_module_up);
  }
}

void Loop::hold_first_start(Seconds t, Seconds until) {
  first_start_at_ = until;
  std::array<char, 96> text{};
  const int n = std::snprintf(text.data(), text.size(),
                              "the pump's first start waits %.1f s (restart_delay_s)", until - t);
  if (n > 0) fault_messages_.emplace_back(text.data());
  update_output(t);
}

void Loop::set_fault(std::uint8_t bit, bool present, std::string_view cause) {
  const bool was = (faults_ & bit) != 0;
  if (present == was) return;
  faults_ = present ? static_cast<std::uint8_t>(faults_ | bit)
                    : static_cast<std::uint8_t>(faults_ & ~bit);
  fault_messages_.push_back(std::string(present ? "fault: " : "cleared: ").append(cause));
}

std::vector<std::string> Loop::take_fault_messages() {
  return std::exchange(fault_messages_, {});
}

void Loop::on_switches(Seconds t, SwitchState switches, AlarmFloats floats) {
  now_ = std::max(now_, t);
  const bool floats_changed = floats != floats_;
  last_switch_frame_ = t;
  set_fault(fault::kSwitchTimeout, false, "switch frames arrive again");
  const bool changed = !switches_ || *switches_ != switches;
  if (changed && switches_) {
    const Seconds since = t - last_switch_change_;
    if (params_.min_switch_interval > 0.0 && since >= params_.controller.debounce_s &&
        since < params_.min_switch_interval) {
      set_fault(fault::kSensor, true,
                "a switch flipped back after " + std::to_string(since) +
                    " s, faster than the plant can move");
    }
  }
  if (changed) {
    last_switch_change_ = t;
    // What moves the switches while the pump is stopped is not the pump: the stop holds.
    if (!dry_stopped_) {
      set_fault(fault::kNoProgress, false, "the switches move again");
      dry_tries_ = 0;
    }
  }
  switches_ = switches;
  update_alarms(t, floats);
  // The floats as fitted: one that is not says nothing of the level.
  diagnosis_.on_switches(t, {switches, params_.low_alarm.fitted ? floats.low_wet : std::nullopt,
                             params_.high_alarm.fitted ? floats.high_wet : std::nullopt});
  if (!controller_started_) {
    start_controller(t, switches);
  } else if (changed) {
    control_.driving().on_switches(t, switches);
  }
  const std::string_view contradiction = float_contradiction();
  if (switches.impossible()) {
    set_fault(fault::kSensor, true, "impossible switch combination: upper wet, lower dry");
  } else if (!contradiction.empty()) {
    set_fault(fault::kSensor, true, contradiction);
  } else if ((faults_ & fault::kSensor) != 0 && (changed || floats_changed) &&
             params_.min_switch_interval <= 0.0) {
    set_fault(fault::kSensor, false, "switch states are plausible again");
  }
  update_output(t);
}

void Loop::update_alarms(Seconds t, AlarmFloats floats) {
  const bool was_overriding = alarm_override().has_value();
  floats_ = floats;
  std::uint8_t active = 0;
  if (params_.high_alarm.fitted && floats.high_wet.value_or(false)) active |= alarm::kHigh;
  if (params_.low_alarm.fitted && !floats.low_wet.value_or(true)) active |= alarm::kLow;
  const auto said = [&](std::uint8_t bit, const char* raised, const char* gone, double output) {
    if ((active & bit) == (alarms_ & bit)) return;
    std::array<char, 160> text{};
    const bool on = (active & bit) != 0;
    const int n =
        on ? std::snprintf(text.data(), text.size(), "alarm: %s: output %.3f", raised, output)
           : std::snprintf(text.data(), text.size(), "alarm over: %s (latched until clear-fault)",
                           gone);
    if (n > 0) fault_messages_.emplace_back(text.data());
  };
  said(alarm::kHigh, "the high-level float is wet", "the high-level float is dry again",
       params_.high_alarm.output);
  said(alarm::kLow, "the low-level float is dry (dry run)", "the low-level float is wet again",
       params_.low_alarm.output);
  std::uint8_t latched = alarms_ & (alarm::kHighLatched | alarm::kLowLatched);
  if ((active & alarm::kHigh) != 0) latched |= alarm::kHighLatched;
  if ((active & alarm::kLow) != 0) latched |= alarm::kLowLatched;
  // Where a float trips, the level is known beyond the band.
  if ((active & ~alarms_ & alarm::kHigh) != 0) {
    limits_.on_alarm_float(control::filling_side(params_.duty, true));
  }
  if ((active & ~alarms_ & alarm::kLow) != 0) {
    limits_.on_alarm_float(control::filling_side(params_.duty, false));
  }
  alarms_ = static_cast<std::uint8_t>(active | latched);
  // The level moved under an output the controller did not choose.
  if (was_overriding != alarm_override().has_value()) {
    on_measurement_gap(t);
    if (controller_started_) control_.adaptive.forget_constant_exits();
    full_since_ = kNever;  // a float's full output is not the pump's run without a break
  }
}

std::string_view Loop::float_contradiction() const {
  if (!switches_) return {};
  if ((alarms_ & alarm::kHigh) != 0 && !switches_->upper) {
    return "the high alarm float is wet while the upper switch is dry";
  }
  if ((alarms_ & alarm::kLow) != 0 && switches_->lower) {
    return "the low alarm float is dry while the lower switch is wet";
  }
  return {};
}

std::optional<double> Loop::alarm_override() const {
  // Stale or contradicted floats are no ground to override anything: the fail-safe rules. A
  // tripped drive runs for no float.
  if (mode_ == Mode::kOff || (faults_ & (fault::kSensor | fault::kSwitchTimeout)) != 0 ||
      drive_latched_ != 0) {
    return std::nullopt;
  }
  if ((alarms_ & alarm::kHigh) != 0) return params_.high_alarm.output;
  if ((alarms_ & alarm::kLow) != 0) return params_.low_alarm.output;
  return std::nullopt;
}

void Loop::on_measurement_gap(Seconds /*t*/) {
  if (controller_started_) control_.adaptive.discard_measurement();
}

void Loop::on_bus_problem(Seconds t, bool present) {
  set_fault(fault::kBus, present,
            present ? "CAN bus problem (bus-off, error-passive or "
                      "interface down)"
                    : "CAN bus is back");
  if (present) on_measurement_gap(t);
  update_output(t);
}

void Loop::on_node(Seconds t, bool operational, std::string_view cause) {
  now_ = std::max(now_, t);
  if (!operational && (faults_ & fault::kNode) == 0) on_measurement_gap(t);
  set_fault(fault::kNode, !operational, cause);
  update_output(t);
}

void Loop::on_node_error(Seconds t, bool present, std::string_view cause) {
  now_ = std::max(now_, t);
  set_fault(fault::kNodeError, present, cause);
}

void Loop::on_command(Seconds t, Command command, double manual_output) {
  now_ = std::max(now_, t);
  // Off or manual, the level moves under an output the controller did not choose: its
  // constant phases' bounds on μ* do not survive that.
  if ((command == Command::kOff || command == Command::kManual) && controller_started_) {
    control_.adaptive.forget_constant_exits();
  }
  switch (command) {
    case Command::kAuto:
      mode_ = Mode::kAuto;
      break;
    case Command::kOff:
      mode_ = Mode::kOff;
      break;
    case Command::kManual:
      mode_ = Mode::kManual;
      manual_output_ = params_.actuator.clamp(manual_output);
      manual_since_ = t;
      break;
    case Command::kRelearn:
      if (switches_) {
        control_.driving().start(t, *switches_);
        controller_started_ = true;
      }
      break;
    case Command::kClearFault:
      // Faults clear when their cause goes; what is latched is the no-progress verdict and
      // the pump-protection history.
      set_fault(fault::kNoProgress, false, "cleared by command");
      set_fault(fault::kPumpProtection, false, "cleared by command");
      if (drive_latched_ != 0) {
        fault_messages_.emplace_back("cleared: drive fault acknowledged by command");
      }
      drive_latched_ = 0;
      clear_pump_faults(t);
      run_missing_since_ = kNever;
      if (dry_stopped_) on_measurement_gap(t);
      dry_stopped_ = false;
      locked_out_ = false;
      dry_tries_ = 0;
      last_switch_change_ = t;  // the pump gets a whole detection period again
      if (switches_ && !switches_->impossible() && float_contradiction().empty()) {
        set_fault(fault::kSensor, false, "cleared by command");
      }
      starts_.clear();
      if (flows_.capacity_change() != control::CapacityChange::kNone) {
        fault_messages_.emplace_back(
            "cleared: pump capacity warning; the present capacity is the new reference");
      }
      flows_.clear_capacity_change();
      capacity_said_ = control::CapacityChange::kNone;
      if ((alarms_ & (alarm::kHighLatched | alarm::kLowLatched)) != 0) {
        fault_messages_.emplace_back("cleared: alarms acknowledged by command");
      }
      if (diagnosis_.conditions() != 0) {
        fault_messages_.emplace_back("cleared: float diagnosis acknowledged by command");
      }
      diagnosis_.clear();
      alarms_ &= alarm::kHigh | alarm::kLow;
      if ((alarms_ & alarm::kHigh) != 0) alarms_ |= alarm::kHighLatched;
      if ((alarms_ & alarm::kLow) != 0) alarms_ |= alarm::kLowLatched;
      break;
  }
  update_output(t);
}

Seconds Loop::hold_limit() const {
  // The learned model's worst known rate: the level moving as under the full actuator range,
  // from the band centre to a switching point.
  const auto& model = control_.adaptive.model();
  if (!model || control_.adaptive.phase() != control::Phase::kConstant) return 0.0;
  const Seconds up = model->rise_time(params_.actuator.max);
  const Seconds down = model->fall_time(params_.actuator.min);
  const Seconds fastest = std::min(up, down);
  return std::isfinite(fastest) ? 0.5 * fastest : 0.0;
}

bool Loop::fail_safe() const {
  if ((faults_ & fault::kSensor) != 0) return true;
  if ((faults_ & fault::kSwitchTimeout) != 0) {
    return now_ - last_switch_frame_ >= hold_limit();
  }
  return false;
}

double Loop::wanted_output() const {
  // A station with every pump faulted runs nothing, whatever asks for it.
  if (control_.station && !control_.station->any_healthy()) return params_.actuator.min;
  if (const auto forced = alarm_override()) return *forced;
  if (dry_stopped_) return params_.actuator.min;
  switch (mode_) {
    case Mode::kOff:
      return params_.actuator.min;
    case Mode::kManual:
      return manual_output_;
    case Mode::kAuto:
      break;
  }
  if (!controller_started_ || fail_safe()) return safe_output();
  return control_.driving().output();
}

void Loop::on_second_controller(Seconds t, const std::string& what) {
  now_ = std::max(now_, t);
  last_second_controller_ = t;
  set_fault(fault::kSecondController, true,
            "another node sends " + what +
                ": two controllers are driving one pump (abcd.service and abcd@ on one bus, "
                "or two gateways with the same loop and node_id?)");
}

void Loop::on_drive(Seconds t, DriveContacts contacts) {
  now_ = std::max(now_, t);
  contacts_ = contacts;
  update_output(t);
}

void Loop::trip_pump(Seconds t, std::uint8_t drive_fault, std::string_view cause) {
  if ((drive_latched_ & drive_fault) != 0) return;
  drive_latched_ |= drive_fault;
  const std::string text = std::string(cause).append(": pump locked out until clear-fault");
  if ((faults_ & fault::kNoProgress) != 0) fault_messages_.push_back("fault: " + text);
  set_fault(fault::kNoProgress, true, text);
  if (!dry_stopped_) on_measurement_gap(t);
  dry_stopped_ = true;
  locked_out_ = true;
  dry_stop_since_ = t;
}

void Loop::check_drive(Seconds t) {
  const DriveParams& drive = params_.drive;
  if (drive.fault && contacts_.fault.value_or(false)) {
    trip_pump(t, protocol::drive::kTripped, "the drive's fault contact says it tripped");
  }
  if (drive.running && std::isfinite(run_missing_since_) &&
      t - run_missing_since_ >= drive.run_feedback_timeout) {
    std::array<char, 128> text{};
    const int n = std::snprintf(text.data(), text.size(),
                                "no run feedback: the drive's run contact stayed open %.1f s "
                                "after it was commanded to run",
                                t - run_missing_since_);
    trip_pump(t, protocol::drive::kNoRunFeedback, n > 0 ? text.data() : "no run feedback");
  }
}

void Loop::track_run_feedback(Seconds t) {
  if (!params_.drive.running || !run_enable() || contacts_.running.value_or(false)) {
    run_missing_since_ = kNever;
  } else if (!std::isfinite(run_missing_since_)) {
    run_missing_since_ = t;
  }
}

std::uint8_t Loop::drive_bits() const {
  namespace drive = protocol::drive;
  const DriveParams& d = params_.drive;
  std::uint8_t bits = drive_latched_;
  if (d.run_enable && run_enable()) bits |= drive::kRunEnable;
  if (d.running && contacts_.running.value_or(false)) bits |= drive::kRunning;
  if (d.fault && contacts_.fault.value_or(false)) bits |= drive::kFaultInput;
  return bits;
}

void Loop::on_tick(Seconds t) {
  now_ = std::max(now_, t);
  if (t - last_second_controller_ > kSecondControllerQuiet) {
    set_fault(fault::kSecondController, false, "the other controller's frames have stopped");
  }
  if (t - last_switch_frame_ > params_.switch_timeout) {
    set_fault(fault::kSwitchTimeout, true,
              last_switch_frame_ < started_ ? "no switch frame received since start"
                                            : "switch frames stopped arriving");
  }
  if (controller_started_ && control_.driving().next_deadline() <= t) {
    control_.driving().on_deadline(t);
  }
  // No switch change for many learned half-cycles while the output should move the level.
  const auto& model = control_.adaptive.model();
  if (controller_started_ && model && mode_ == Mode::kAuto && !fail_safe() &&
      control_.adaptive.phase() != control::Phase::kConstant &&
      control_.adaptive.phase() != control::Phase::kCorrecting) {
    const double u = control_.adaptive.output();
    const Seconds expected = std::min(model->rise_time(u), model->fall_time(u));
    const Seconds reference = std::isfinite(expected) ? expected : 3.0 * model->time_constant;
    if (std::isfinite(reference) &&
        t - last_switch_change_ > params_.no_progress_factor * reference) {
      declare_no_progress(t, "no switch change for " + std::to_string(t - last_switch_change_) +
                                 " s while the output should move the level (stuck float, "
                                 "dry-running or blocked pump?)");
    }
  }
  check_run_times(t);
  update_output(t);
}

void Loop::declare_no_progress(Seconds t, const std::string& cause) {
  if (dry_stopped_) return;
  set_fault(fault::kNoProgress, true, cause);
  if (params_.no_progress.action != NoProgressAction::kStop) return;
  // A station takes out the pump that made no progress while another healthy one is left;
  // the next verdict with that one counts again from now.
  if (control_.station) {
    control::PumpStation& station = *control_.station;
    const std::size_t duty = station.duty_pump();
    if (station.next_healthy(duty)) {
      station.set_pump_fault(t, duty, true);
      fault_messages_.push_back("pump " + params_.station->pumps[duty].name +
                                " out of the station until clear-fault: no progress with it");
      // The next pump gets a whole detection period of its own.
      last_switch_change_ = t;
      if (std::isfinite(full_since_)) full_since_ = t;
      on_measurement_gap(t);
      return;
    }
  }
  dry_stopped_ = true;
  dry_stop_since_ = t;
  on_measurement_gap(t);
  const NoProgressPolicy& policy = params_.no_progress;
  locked_out_ = policy.retry_after <= 0.0 || dry_tries_ >= policy.max_tries;
  std::array<char, 128> text{};
  const int n =
      locked_out_ ? std::snprintf(text.data(), text.size(),
                                  "pump locked out after %d tries: clear-fault to run "
                                  "it again",
                                  dry_tries_)
                  : std::snprintf(text.data(), text.size(), "pump stopped: try %d of %d in %.0f s",
                                  dry_tries_ + 1, policy.max_tries, policy.retry_after);
  if (n > 0) fault_messages_.emplace_back(text.data());
}

void Loop::check_run_times(Seconds t) {
  if (dry_stopped_ && !locked_out_ && t - dry_stop_since_ >= params_.no_progress.retry_after) {
    dry_stopped_ = false;
    ++dry_tries_;
    last_switch_change_ = t;  // a whole detection period for the retry
    full_since_ = kNever;
    on_measurement_gap(t);
    set_fault(fault::kNoProgress, false,
              "retry " + std::to_string(dry_tries_) + " of " +
                  std::to_string(params_.no_progress.max_tries) + " after the no-progress stop");
  }
  if (mode_ == Mode::kManual && params_.manual_timeout > 0.0 &&
      t - manual_since_ >= params_.manual_timeout) {
    mode_ = Mode::kAuto;
    fault_messages_.emplace_back("manual mode timed out after " +
                                 std::to_string(static_cast<long>(params_.manual_timeout)) +
                                 " s (manual_timeout_s): back to auto");
  }
  if (params_.max_run_time > 0.0 && t - full_since_ >= params_.max_run_time && !alarm_override()) {
    declare_no_progress(t, "at full output for " + std::to_string(t - full_since_) +
                               " s without a break (max_run_time_s)");
    full_since_ = t;  // with the log action the next verdict is a whole period away
  }
}

std::uint8_t Loop::stop_bits() const {
  std::uint8_t bits = 0;
  if (dry_stopped_) bits |= alarm::kDryRunStop;
  if (locked_out_) bits |= alarm::kLockedOut;
  return bits;
}

void Loop::count_until(Seconds t) {
  const Seconds dt = t - counted_until_;
  if (!(dt > 0.0)) return;
  counted_until_ = t;
  counters_.in_phase[static_cast<std::size_t>(counted_phase_)] += dt;
  const ActuatorRange& range = params_.actuator;
  if (applied_ > range.min) {
    counters_.pump_run += dt;
    const double speed = (applied_ - range.min) / (range.max - range.min);
    const Seconds at_full_speed = dt * speed * speed * speed;
    counters_.full_speed_equivalent += at_full_speed;
    if (control_.station) control_.station->count_full_speed(at_full_speed);
  }
}

void Loop::say_station_changes() {
  if (!control_.station) return;
  const control::PumpStation& station = *control_.station;
  const auto& pumps = params_.station->pumps;
  if (station.duty_pump() != said_duty_) {
    // What moved it: a counter that changed, else a faulted pump's or an exercise's end.
    std::string why = station.pumps()[said_duty_].faulted ? "failover" : "exercise run ends";
    if (station.alternations() != said_alternations_) why = "alternation";
    if (station.failovers() != said_failovers_) why = "failover";
    if (station.exercises() != said_exercises_) why = "exercise run";
    if (station.start_handovers() != said_handovers_) why = "out of starts for the hour";
    fault_messages_.push_back("pump " + pumps[station.duty_pump()].name + " takes the duty from " +
                              pumps[said_duty_].name + " (" + why + ")");
  }
  if (station.assist_pump() != said_assist_) {
    fault_messages_.push_back(station.assist_pump()
                                  ? "pump " + pumps[*station.assist_pump()].name +
                                        " assists: one pump at full speed does not bring the "
                                        "level back"
                                  : "pump " + pumps[*said_assist_].name + " stops assisting");
  }
  said_duty_ = station.duty_pump();
  said_assist_ = station.assist_pump();
  said_failovers_ = station.failovers();
  said_exercises_ = station.exercises();
  said_alternations_ = station.alternations();
  said_handovers_ = station.start_handovers();
}

bool Loop::start_refused(Seconds t) {
  while (!starts_.empty() && t - starts_.front() >= kHour) starts_.pop_front();
  const bool too_soon = t - stopped_since_ < params_.min_off_time;
  const bool too_many = params_.max_starts_per_hour > 0 &&
                        static_cast<int>(starts_.size()) >= params_.max_starts_per_hour;
  if (!too_soon && !too_many) return false;
  ++counters_.starts_refused;
  if (too_many) {
    set_fault(fault::kPumpProtection, true,
              "pump start refused: " + std::to_string(params_.max_starts_per_hour) +
                  " starts in the last hour");
  }
  return true;
}

void Loop::tell_station_what_ran(Seconds t) {
  if (!control_.station) return;
  std::uint32_t ran = 0;
  for (std::size_t i = 0; i < control_.station->pumps().size(); ++i) {
    if (pump_on(pump_output(i), params_.actuator)) ran |= 1U << i;
  }
  control_.station->pumps_ran(t, ran);
}

void Loop::update_output(Seconds t) {
  // The output and phase held since the last event, up to now.
  count_until(t);
  check_drive(t);
  say_station_changes();
  double wanted = params_.actuator.clamp(wanted_output());
  const double stopped = params_.actuator.min;
  // An alarm float's output is what pump protection exists for: it is not refused.
  const bool forced = alarm_override().has_value();
  // The level moves under an output the controller did not choose (the fail-safe output, an
  // operator's): the half-cycle in progress is no measurement of the controller's input. A
  // cycle that spanned a fail-safe stretch gave a model whose half-cycles took milliseconds.
  if (controller_started_ && (mode_ != Mode::kAuto || fail_safe())) {
    control_.adaptive.discard_measurement();
  }
  const bool starting = applied_ <= stopped && wanted > stopped && !forced;
  // Once started, the pump runs its minimum time, unless an operator, a float or the
  // no-progress stop says otherwise.
  if (applied_ > stopped && wanted <= stopped && t - started_at_ < params_.min_run_time &&
      mode_ != Mode::kOff && !forced && !dry_stopped_ &&
      !(mode_ == Mode::kAuto && (!controller_started_ || fail_safe()))) {
    wanted = applied_;
  }
  // Held after a start, the pump stays stopped, the safe output too.
  const bool held = t < first_start_at_ && !forced;
  if (held) wanted = stopped;
  if (starting && !held && start_refused(t)) wanted = stopped;
  double next = wanted;
  if (params_.slew_rate > 0.0) {
    const double step = params_.slew_rate * std::max(0.0, t - last_output_update_);
    next = std::clamp(wanted, applied_ - step, applied_ + step);
  }
  next = params_.actuator.clamp(next);
  if (applied_ <= stopped && next > stopped) {
    starts_.push_back(t);
    ++counters_.pump_starts;
    started_at_ = t;
  }
  if (next < params_.actuator.max) {
    full_since_ = kNever;
  } else if (!std::isfinite(full_since_)) {
    full_since_ = t;
  }
  if (applied_ > stopped && next <= stopped) stopped_since_ = t;
  applied_ = next;
  control_.adaptive.applied_output(t, next);
  tell_station_what_ran(t);
  last_output_update_ = t;
  track_run_feedback(t);
  counted_phase_ = status().phase;
  remember_holding_output();
  diagnosis_.on_output(t, applied_, learned_model());
  take_diagnosis_findings();
  update_flows(t);
}

void Loop::update_flows(Seconds t) {
  if (!controller_started_ || !switches_) return;
  flows_.on_call(t, as_filling(*switches_, params_.duty), applied_, control_.adaptive);
  limits_.on_call(t, as_filling(*switches_, params_.duty), applied_, flows_.flows(),
                  control_.adaptive.phase() == control::Phase::kConstant);
  counters_.pumped_bands = flows_.pumped_bands();
  counters_.commissioned_gain = flows_.commissioned_gain();
  const auto& reference_t = flows_.commissioned_time_constant();
  counters_.commissioned_time_constant =
      reference_t && std::isfinite(*reference_t) ? reference_t : std::nullopt;
  const control::CapacityChange change = flows_.capacity_change();
  if (change == capacity_said_) return;
  capacity_said_ = change;
  const auto share = flows_.gain();
  const double percent =
      share && counters_.commissioned_gain ? 100.0 * *share / *counters_.commissioned_gain : 0.0;
  std::array<char, 160> text{};
  (void)std::snprintf(
      text.data(), text.size(),
      "warning: the pump moves %.0f %% of what it moved at commissioning (%s)", percent,
      change == control::CapacityChange::kLow ? "worn or clogged pump, a valve partly closed?"
                                              : "a broken pipe or a leak after the pump?");
  fault_messages_.emplace_back(text.data());
}

bool Loop::heading_to_spill() const {
  const auto side = limits_.outside();
  return side && *side == control::filling_side(params_.duty, true);
}

void Loop::take_diagnosis_findings() {
  for (const control::FloatFinding& finding : diagnosis_.take_findings()) {
    for (const protocol::BitName& named : protocol::kDiagnosisNames) {
      if (named.bit != finding.condition) continue;
      fault_messages_.push_back(std::string("diagnosis: ")
                                    .append(named.name)
                                    .append(" (latched until clear-fault): ")
                                    .append(finding.cause));
    }
  }
}

void Loop::remember_holding_output() {
  // Only an output that held the level at constant is worth holding blind; the envelope's
  // full range and a slew ramp toward it are not that output.
  if (params_.safe_output_learned && counted_phase_ == StatusPhase::kConstant &&
      !control_.adaptive.envelope_active() && applied_ == control_.adaptive.output() &&
      applied_ == control_.driving().output()) {
    holding_output_ = applied_;
  }
}

double Loop::safe_output() const {
  return holding_output_ ? *holding_output_ : params_.safe_output;
}

Seconds Loop::next_deadline() const {
  Seconds next = kNever;
  if (controller_started_) next = std::min(next, control_.driving().next_deadline());
  if (first_start_at_ > last_output_update_) next = std::min(next, first_start_at_);
  if ((faults_ & fault::kSwitchTimeout) == 0) {
    next = std::min(next, last_switch_frame_ + params_.switch_timeout + 1e-3);
  } else if (!fail_safe()) {
    next = std::min(next, last_switch_frame_ + hold_limit());
  }
  if (applied_ != params_.actuator.clamp(wanted_output())) next = std::min(next, now_ + kSlewTick);
  if (stopped_since_ > -kNever && params_.min_off_time > 0.0 &&
      now_ - stopped_since_ < params_.min_off_time) {
    next = std::min(next, stopped_since_ + params_.min_off_time);
  }
  if (applied_ > params_.actuator.min && now_ - started_at_ < params_.min_run_time) {
    next = std::min(next, started_at_ + params_.min_run_time);
  }
  if (dry_stopped_ && !locked_out_) {
    next = std::min(next, dry_stop_since_ + params_.no_progress.retry_after);
  }
  if (mode_ == Mode::kManual && params_.manual_timeout > 0.0) {
    next = std::min(next, manual_since_ + params_.manual_timeout);
  }
  if (params_.max_run_time > 0.0 && std::isfinite(full_since_) && !alarm_override()) {
    next = std::min(next, full_since_ + params_.max_run_time);
  }
  next = std::min(next, run_missing_since_ + params_.drive.run_feedback_timeout);
  return next;
}

LoopStatus Loop::status() const {
  LoopStatus s;
  if (mode_ == Mode::kOff) {
    s.phase = StatusPhase::kOff;
  } else if (alarm_override()) {
    s.phase = StatusPhase::kAlarm;
  } else if (mode_ == Mode::kManual) {
    s.phase = StatusPhase::kManual;
  } else if (!controller_started_ || fail_safe()) {
    s.phase = StatusPhase::kFailSafe;
  } else {
    s.phase = status_phase(control_.adaptive.phase());
  }
  s.cycle = static_cast<std::uint8_t>(std::min(control_.adaptive.learning_cycle(), 15));
  s.faults = faults_;
  s.mu = control_.adaptive.mu();
  s.delta = control_.adaptive.delta();
  s.output = applied_;
  s.alarms = static_cast<std::uint8_t>(alarms_ | stop_bits());
  s.diagnosis = diagnosis_.conditions();
  s.drive = drive_bits();
  return s;
}

void Loop::append_summary(std::string& line) const {
  const LoopStatus s = status();
  const std::string_view phase = to_string(s.phase);
  // Into a buffer on the stack, so that a line that keeps its capacity costs no allocation.
  std::array<char, 160> text{};
  const char* stop = locked_out_ ? " LOCKED-OUT" : dry_stopped_ ? " DRY-RUN-STOP" : "";
  const int n = std::snprintf(text.data(), text.size(), "%s: %.*s u=%.3f%s%s%s%s",
                              params_.name.c_str(), static_cast<int>(phase.size()), phase.data(),
                              applied_, faults_ != 0 ? " FAULT" : "",
                              (alarms_ & alarm::kHighLatched) != 0 ? " HIGH-LEVEL" : "",
                              (alarms_ & alarm::kLowLatched) != 0 ? " LOW-LEVEL" : "", stop);
  if (n > 0) line.append(text.data(), std::min(static_cast<std::size_t>(n), text.size() - 1));
  for (const protocol::BitName& named : protocol::kDiagnosisNames) {
    if ((s.diagnosis & named.bit) != 0) line.append(" ").append(named.name);
  }
  // What the drive's contacts made of the pump: its faults, and a trip that stands.
  for (const protocol::BitName& named : protocol::kDriveNames) {
    const bool fault = named.bit == protocol::drive::kTripped ||
                       named.bit == protocol::drive::kNoRunFeedback ||
                       named.bit == protocol::drive::kFaultInput;
    if (fault && (s.drive & named.bit) != 0) line.append(" ").append(named.name);
  }
  if (!control_.station) return;
  const control::PumpStation& station = *control_.station;
  const auto& pumps = params_.station->pumps;
  line.append(" duty ").append(pumps[station.duty_pump()].name);
  if (station.assist_pump()) line.append("+").append(pumps[*station.assist_pump()].name);
  for (std::size_t i = 0; i < pumps.size(); ++i) {
    if (station.pumps()[i].faulted) line.append(" ").append(pumps[i].name).append("-FAULTED");
  }
}

}  // namespace abcd::daemon
