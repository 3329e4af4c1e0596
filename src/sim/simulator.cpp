#include "abcd/sim/simulator.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <optional>
#include <stdexcept>

#include "abcd/control/adaptive_controller.hpp"
#include "abcd/control/baselines.hpp"
#include "abcd/control/float_diagnosis.hpp"
#include "abcd/control/pump_station.hpp"
#include "abcd/daemon/loop.hpp"
#include "abcd/protocol/values.hpp"
#include "abcd/sim/flow_check.hpp"

namespace abcd::sim {
namespace {

using control::AdaptiveController;
using control::Phase;

// The adaptive controller inside the daemon's loop, for a site with alarm floats: the floats
// override it exactly as they do in abcd. The simulation has no bus, so no switch frame is
// ever late.
class LoopController final : public control::Controller {
 public:
  explicit LoopController(const Scenario& scenario)
      : params_(params_for(scenario)), loop_(std::in_place, params_) {}

  // A (re)start is a new loop, as the daemon builds after a crash or a reboot. In the same
  // place, so that the recorder's view of it stays valid.
  void start(Seconds t, SwitchState switches) override {
    loop_.emplace(params_);
    loop_->start(t);
    on_switches(t, switches);
  }
  void resume(Seconds t, SwitchState switches, const control::LearnedModel& model) {
    loop_.emplace(params_);
    loop_->start_warm(t, model);
    on_switches(t, switches);
  }
  void on_switches(Seconds t, SwitchState switches) override {
    switches_ = switches;
    loop_->on_switches(t, switches, floats_);
    drop_messages();
  }
  // What the alarm floats report (lower: the low float, upper: the high one), at the start
  // and at every change.
  void set_floats(SwitchState floats) { floats_ = daemon::AlarmFloats{floats.upper, floats.lower}; }
  void on_floats(Seconds t, SwitchState floats) {
    set_floats(floats);
    on_switches(t, switches_);
  }
  void on_deadline(Seconds t) override {
    loop_->on_tick(t);
    drop_messages();
  }
  [[nodiscard]] Seconds next_deadline() const override { return loop_->next_deadline(); }
  [[nodiscard]] double output() const override { return loop_->output(); }
  [[nodiscard]] const daemon::Loop& loop() const { return *loop_; }

 private:
  static daemon::LoopParams params_for(const Scenario& scenario) {
    daemon::LoopParams p;
    p.name = scenario.name;
    p.duty = scenario.duty();
    p.actuator = scenario.actuator;
    p.controller = scenario.controller;
    p.safe_output = scenario.actuator.min;
    p.switch_timeout = 2.0 * scenario.duration + 1.0;
    p.high_alarm = {true, daemon::default_alarm_output(p.duty, true, p.actuator)};
    p.low_alarm = {true, daemon::default_alarm_output(p.duty, false, p.actuator)};
    return p;
  }
  // The journal's lines have no reader here.
  void drop_messages() { static_cast<void>(loop_->take_fault_messages()); }

  daemon::LoopParams params_;
  std::optional<daemon::Loop> loop_;
  SwitchState switches_;
  daemon::AlarmFloats floats_;
};

const control::PumpStation* station_of(const control::Controller& controller) {
  const auto* owning = dynamic_cast<const control::OwningStation*>(&controller);
  return owning != nullptr ? &owning->station() : nullptr;
}

control::PumpStation* station_of(control::Controller& controller) {
  auto* owning = dynamic_cast<control::OwningStation*>(&controller);
  return owning != nullptr ? &owning->station() : nullptr;
}

const AdaptiveController* adaptive_of(const control::Controller& controller) {
  if (const auto* loop = dynamic_cast<const LoopController*>(&controller)) {
    return &loop->loop().controller();
  }
  if (const auto* station = station_of(controller)) {
    return dynamic_cast<const AdaptiveController*>(&station->lead());
  }
  return dynamic_cast<const AdaptiveController*>(&controller);
}

std::unique_ptr<control::Controller> make_single_controller(const Scenario& scenario,
                                                            ControllerKind kind,
                                                            const plant::Plant& plant);

// A station runs the controller's output on its duty pump. On-off becomes the usual lead/lag
// float logic: the lead at the switches, the lag by the station's assist rule, the lead
// alternating every cycle.
std::unique_ptr<control::Controller> make_controller(const Scenario& scenario, ControllerKind kind,
                                                     const plant::Plant& plant) {
  if (!scenario.station) return make_single_controller(scenario, kind, plant);
  control::StationParams params = scenario.station->params;
  if (kind == ControllerKind::kOnOff) {
    params.alternation = control::Alternation::kStarts;
    params.alternate_every = 1.0;
  }
  return std::make_unique<control::OwningStation>(
      params, make_single_controller(scenario, kind, plant), scenario.actuator, scenario.duty());
}

std::unique_ptr<control::Controller> make_single_controller(const Scenario& scenario,
                                                            ControllerKind kind,
                                                            const plant::Plant& plant) {
  switch (kind) {
    case ControllerKind::kAdaptive:
      if (scenario.high_alarm && !scenario.station) {
        return std::make_unique<LoopController>(scenario);
      }
      return std::make_unique<AdaptiveController>(scenario.actuator, scenario.controller,
                                                  scenario.duty());
    case ControllerKind::kOnOff:
      return std::make_unique<control::OnOffController>(scenario.actuator, scenario.duty());
    case ControllerKind::kPi: {
      const double centre = 0.5 * (scenario.band_low() + scenario.band_high());
      const auto local = plant.linearized_at(centre);
      if (std::isfinite(local.time_constant)) {
        return std::make_unique<control::PiController>(
            scenario.actuator,
            control::PiParams::simc(local.gain, local.time_constant, centre,
                                    scenario.pi.tau_c_factor, scenario.pi.sample_time));
      }
      // An integrating plant has no time constant to scale τc by: the time the whole actuator
      // span takes to move the level across the band stands in for it.
      const double band = scenario.band_high() - scenario.band_low();
      const Seconds crossing = band / std::abs(local.gain * scenario.actuator.span());
      return std::make_unique<control::PiController>(
          scenario.actuator,
          control::PiParams::simc_integrating(local.gain, scenario.pi.tau_c_factor * crossing,
                                              centre, scenario.pi.sample_time));
    }
  }
  throw std::logic_error("unknown controller kind");
}

// Bookkeeping of one run, fed with every interval and every controller call.
class Recorder {
 public:
  Recorder(const Scenario& scenario, ControllerKind kind, const control::Controller& controller,
           RunOptions options)
      : controller_(controller),
        adaptive_(adaptive_of(controller)),
        loop_(loop_of(controller)),
        station_(station_of(controller)),
        options_(options),
        meter_(scenario.power, scenario.actuator.min),
        low_(scenario.band_low()),
        high_(scenario.band_high()),
        centre_(0.5 * (low_ + high_)) {
    result_.controller = std::string(enum_name(kind));
    result_.duration = scenario.duration;
    if (scenario.station) {
      for (const auto& pump : scenario.station->pumps) true_dead_inputs_.push_back(pump.dead_input);
    }
    // A station's flows are per pump, which FlowCheck does not split yet: none rather than
    // wrong ones.
    if (adaptive_ != nullptr && station_ == nullptr) {
      flow_check_.emplace(*adaptive_, low_, high_);
      flow_check_->set_alarm_floats(scenario.low_alarm, scenario.high_alarm);
    }
  }

  // An alarm float's report changed, before the call that follows: `high` the high float,
  // `alarm` whether it is in alarm.
  void alarm_float(bool high, bool alarm) {
    if (flow_check_ && alarm) flow_check_->alarm_float_reached(high);
  }

  [[nodiscard]] std::string phase() const {
    if (loop_ != nullptr && loop_->status().phase == daemon::StatusPhase::kAlarm) return "alarm";
    return adaptive_ != nullptr ? std::string(control::to_string(adaptive_->phase()))
                                : result_.controller;
  }
  [[nodiscard]] bool in_constant() const {
    return adaptive_ != nullptr &&
           (adaptive_->phase() == Phase::kConstant || adaptive_->phase() == Phase::kCorrecting);
  }

  void started(Seconds t, const plant::Plant& plant, SwitchState switches) {
    output_ = controller_.output();
    if (flow_check_) flow_check_->called(t, switches, output_);
    last_phase_ = phase();
    result_.events.push_back(phase_change(t));
    if (options_.trace) trace_point(t, plant.level(), switches);
  }

  // The plant moves from t over dt under the current output.
  void interval(Seconds t, Seconds dt, const plant::Plant& plant) {
    if (!(dt > 0.0)) return;
    if (options_.trace) {
      const double energy_before = meter_.energy_J();
      const double power = meter_.model().power(output_);
      for (; next_trace_ < t + dt; next_trace_ += options_.trace_interval) {
        if (next_trace_ <= t) continue;
        trace_point(next_trace_, plant.level_after(next_trace_ - t, output_), {},
                    energy_before + power * (next_trace_ - t));
      }
    }
    add_energy(dt);
    if (flow_check_) flow_check_->interval(dt, output_, plant);
    // Between events a trajectory is monotone: its extremes are the interval's ends.
    account_excursion(plant.level());
    account_excursion(plant.level_after(dt, output_));
    if (in_constant()) {
      result_.constant_time += dt;
      result_.constant_squared_error += plant.squared_error_integral(dt, output_, centre_);
    }
    account_band(dt, plant);
    if (loop_ != nullptr && (loop_->alarms() & (daemon::alarm::kHigh | daemon::alarm::kLow)) != 0) {
      result_.alarm_time += dt;
    }
    if (adaptive_ != nullptr && adaptive_->phase() == Phase::kConstant &&
        (switches_.both_on() || switches_.both_off())) {
      result_.blind_constant += dt;
    }
  }

  // Every drive draws its idle power; each running pump its share at the shared speed.
  void add_energy(Seconds dt) {
    if (station_ == nullptr) {
      meter_.add(dt, output_);
      return;
    }
    const std::uint32_t running = station_->running();
    int count = 0;
    for (std::size_t i = 0; i < station_->pumps().size(); ++i) {
      const bool on = (running & (1U << i)) != 0;
      count += on ? 1 : 0;
      meter_.add(dt, on ? output_ : meter_.stopped_input());
    }
    if (count > 1) station_result_.assist_time += dt;
  }

  void switched(Seconds t, double level, SwitchState switches) {
    if (switches.both_on() || switches.both_off()) {
      const int edge = switches.both_on() ? 1 : -1;
      if (edge != last_edge_) {
        if (last_edge_ != 0)
          result_.longest_half_cycle = std::max(result_.longest_half_cycle, t - last_edge_time_);
        last_edge_ = edge;
        last_edge_time_ = t;
      }
    }
    if (options_.record_switch_events) result_.switch_events.push_back({t, level, switches});
  }

  // After every controller call.
  void called(Seconds t, const plant::Plant& plant, SwitchState switches, bool was_constant) {
    note_pump_change(t);
    const double next = controller_.output();
    if (next != output_) {
      ++result_.output_changes;
      if (was_constant && adaptive_ != nullptr && adaptive_->phase() == Phase::kConstant) {
        ++result_.output_changes_in_constant;
      }
      meter_.on_output(output_, next);
      output_ = next;
    }
    if (flow_check_) flow_check_->called(t, switches, output_);
    const std::string now = phase();
    if (now != last_phase_) {
      account_spurious_exit(t, now);
      if (last_phase_ == "settling" && now == "constant") {
        result_.settle_errors.push_back(std::abs(plant.level() - centre_));
      }
      if (now == "constant") {
        result_.constant_entries.push_back(t);
        if (!result_.time_to_constant) {
          result_.time_to_constant = t;
          result_.cycles_to_constant = adaptive_->completed_cycles();
        }
      }
      last_phase_ = now;
      result_.events.push_back(phase_change(t));
    }
    if (options_.trace) trace_point(t, plant.level(), switches);
  }

  // An exit is spurious when no change of the plant explains it: none since the data that
  // the held μ* rests on began. A learning's μ* rests on the learning; a correction's
  // (integrating plants: the level back at a switch) on the time since the level was last at
  // a switching point. Every exit counts, a correction's too.
  void account_spurious_exit(Seconds t, const std::string& now) {
    if (last_phase_ == "constant" && !(last_change_ >= data_start_)) {
      ++result_.spurious_exits;
      result_.spurious_exit_times.push_back(t);
    }
    const bool learning = now == "initializing" || now == "reidentifying";
    const bool was_learning = last_phase_ != "constant" && last_phase_ != "settling" &&
                              last_phase_ != "correcting" && last_phase_ != "alarm";
    if (learning && !was_learning) {
      data_start_ = t;
      if (pump_changed_at_ > last_change_) ++station_result_.relearns_after_pump_change;
    }
    if (now == "settling") reference_ = t;
    if (now == "correcting" && last_phase_ == "constant") {
      data_start_ = reference_;
      reference_ = t;
    }
  }

  // A scheduled change of the plant or a restart: what follows is no spurious exit.
  void plant_changed(Seconds t) {
    last_change_ = t;
    if (flow_check_) flow_check_->plant_changed();
  }

  RunResult finish(const plant::Plant& plant) {
    if (station_ != nullptr) finish_station();
    result_.ended_in_band = plant.level() >= low_ && plant.level() <= high_;
    result_.energy_J = meter_.energy_J();
    result_.pump_starts = station_ != nullptr ? station_starts() : meter_.starts();
    result_.longest_out_of_band = std::max(result_.longest_out_of_band, current_outside_);
    if (adaptive_ != nullptr) {
      result_.relearns = adaptive_->disturbances();
      result_.resets = adaptive_->resets();
      result_.learned = adaptive_->model();
      result_.ended_constant = in_constant();
      result_.envelope_interventions = adaptive_->envelope_interventions();
    }
    if (flow_check_) {
      flow_check_->finish(result_.duration, switches_, output_, plant);
      result_.flows = flow_check_->accuracy();
    }
    return std::move(result_);
  }

  void set_switches(SwitchState switches) { switches_ = switches; }

 private:
  // A change of duty to a pump that has run alone before: a learning that follows it with
  // the plant unchanged is the change's. A pump's first duty is its commissioning.
  void note_pump_change(Seconds t) {
    if (station_ == nullptr) return;
    if (station_->duty_pump() != duty_) {
      pump_changed_at_ = station_->first_duties() == first_duties_ ? t : -kNever;
      station_result_.duty_changes.push_back(
          {t, station_->params().pumps[station_->duty_pump()].name});
    }
    duty_ = station_->duty_pump();
    first_duties_ = station_->first_duties();
    if (station_->assist_pump() && !assisting_) station_result_.assist_starts.push_back(t);
    assisting_ = station_->assist_pump().has_value();
  }
  [[nodiscard]] std::uint64_t station_starts() const {
    std::uint64_t starts = 0;
    for (const auto& pump : station_->pumps()) starts += pump.starts;
    return starts;
  }
  void finish_station() {
    StationResult& r = station_result_;
    r.learns_pumps = adaptive_ != nullptr;
    for (std::size_t i = 0; i < station_->pumps().size(); ++i) {
      const control::PumpRecord& pump = station_->pumps()[i];
      r.pumps.push_back({station_->params().pumps[i].name, pump.starts, pump.run_time, pump.faulted,
                         pump.dead_input, pump.dead_input_assumed,
                         i < true_dead_inputs_.size() ? true_dead_inputs_[i] : 0.0});
    }
    r.alternations = station_->alternations();
    r.failovers = station_->failovers();
    r.assists = station_->assists();
    r.exercises = station_->exercises();
    r.first_duties = station_->first_duties();
    result_.station = std::move(r);
  }

  PhaseChange phase_change(Seconds t) const {
    PhaseChange change{t, phase(), 0.0, 0.0};
    if (adaptive_ != nullptr) {
      change.mu = adaptive_->mu();
      change.delta = adaptive_->delta();
    }
    return change;
  }

  void trace_point(Seconds t, double level, std::optional<SwitchState> switches = {},
                   std::optional<double> energy_J = {}) {
    const SwitchState s = switches.value_or(switches_);
    TracePoint p;
    p.t = t;
    p.level = level;
    p.output = output_;
    p.lower = s.lower;
    p.upper = s.upper;
    p.phase = last_phase_;
    if (adaptive_ != nullptr) {
      p.mu = adaptive_->mu();
      p.delta = adaptive_->delta();
    }
    p.power_W = meter_.model().power(output_);
    p.energy_J = energy_J.value_or(meter_.energy_J());
    result_.trace.push_back(std::move(p));
  }

  void account_excursion(double level) {
    if (level >= low_ && level <= high_) entered_band_ = true;
    if (!entered_band_) return;
    const double beyond = std::max(low_ - level, level - high_);
    result_.max_excursion_band = std::max(result_.max_excursion_band, beyond / (high_ - low_));
  }

  // Time outside [y̲, ȳ] within the interval, and the longest uninterrupted stretch.
  void account_band(Seconds dt, const plant::Plant& plant) {
    // Between the start, the two band crossings (if inside the interval) and the end.
    std::array<Seconds, 4> cuts{0.0, dt, dt, dt};
    const Seconds to_low = plant.time_to_reach(low_, output_);
    const Seconds to_high = plant.time_to_reach(high_, output_);
    if (to_low > 0.0 && to_low < dt) cuts[1] = to_low;
    if (to_high > 0.0 && to_high < dt) cuts[2] = to_high;
    std::sort(cuts.begin(), cuts.end());
    for (std::size_t i = 0; i + 1 < cuts.size(); ++i) {
      const Seconds length = cuts[i + 1] - cuts[i];
      if (!(length > 0.0)) continue;
      const double middle = plant.level_after(0.5 * (cuts[i] + cuts[i + 1]), output_);
      if (middle < low_ || middle > high_) {
        result_.out_of_band += length;
        current_outside_ += length;
      } else {
        result_.longest_out_of_band = std::max(result_.longest_out_of_band, current_outside_);
        current_outside_ = 0.0;
      }
    }
  }

  static const daemon::Loop* loop_of(const control::Controller& controller) {
    const auto* loop = dynamic_cast<const LoopController*>(&controller);
    return loop != nullptr ? &loop->loop() : nullptr;
  }

  const control::Controller& controller_;
  const AdaptiveController* adaptive_;
  const daemon::Loop* loop_;
  const control::PumpStation* station_;
  StationResult station_result_;
  std::vector<double> true_dead_inputs_;
  std::size_t duty_ = 0;
  std::uint64_t first_duties_ = 0;
  bool assisting_ = false;
  Seconds pump_changed_at_ = -kNever;
  RunOptions options_;
  plant::EnergyMeter meter_;
  double low_;
  double high_;
  double centre_;
  std::optional<FlowCheck> flow_check_;
  RunResult result_;
  double output_ = 0.0;
  std::string last_phase_;
  Seconds current_outside_ = 0.0;
  bool entered_band_ = false;
  // For spurious exits: the latest change of the plant, and when the learning behind the held
  // μ* began.
  Seconds last_change_ = -kNever;
  Seconds data_start_ = 0.0;
  Seconds reference_ = 0.0;  // the level last at a switching point, for corrections
  Seconds next_trace_ = 0.0;
  int last_edge_ = 0;
  Seconds last_edge_time_ = 0.0;
  SwitchState switches_;
};

}  // namespace

std::optional<double> RunResult::level_rms_error_constant() const {
  if (!(constant_time > 0.0)) return std::nullopt;
  return std::sqrt(constant_squared_error / constant_time);
}

namespace {

// A controller without learned state starts over either way.
void restart(control::Controller& controller, Restart how, Seconds t, SwitchState switches) {
  const AdaptiveController* adaptive = adaptive_of(controller);
  // A station starts over with what it knows of its pumps; its controller from nothing.
  const bool station = station_of(controller) != nullptr;
  if (adaptive != nullptr && how == Restart::kWarm && adaptive->model() && !station) {
    const control::LearnedModel kept = *adaptive->model();
    if (auto* loop = dynamic_cast<LoopController*>(&controller)) {
      loop->resume(t, switches, kept);
    } else {
      dynamic_cast<AdaptiveController&>(controller).resume(t, switches, kept);
    }
  } else {
    controller.start(t, switches);
  }
}

// The output at or below which the plant's pump moves nothing: where its check valve closes.
double pump_floor(const Scenario& scenario) {
  const PlantSpec& plant = scenario.plant;
  double dead = plant.dead_input;
  if (plant.model == PlantModel::kTank) {
    dead = plant.duty == Duty::kEmpty ? plant.sump.dead_input : plant.tank.dead_input;
  }
  return std::max(scenario.actuator.min, dead);
}

std::optional<control::FloatDiagnosis> diagnosis_for(const Scenario& scenario,
                                                     ControllerKind kind) {
  if (kind != ControllerKind::kAdaptive) return std::nullopt;
  return control::FloatDiagnosis({}, scenario.controller.debounce_s, scenario.actuator);
}

std::string diagnosis_name(std::uint8_t bit) {
  for (const protocol::BitName& named : protocol::kDiagnosisNames) {
    if (named.bit == bit) return std::string(named.name);
  }
  return "?";
}

// One event-driven run: the plant moves in closed form from one event to the next (a switch
// crossing, a bounce, a controller deadline, a scheduled change or the end of the run), and
// the controller is called at the events that concern it.
class EventDrivenRun {
 public:
  EventDrivenRun(const Scenario& scenario, ControllerKind kind, const RunOptions& options)
      : scenario_(scenario),
        plant_(scenario.make_plant()),
        station_plant_(dynamic_cast<plant::StationPlant*>(plant_.get())),
        switches_(scenario.make_switches()),
        alarm_floats_(scenario.make_alarm_floats()),
        controller_(make_controller(scenario, kind, *plant_)),
        loop_(dynamic_cast<LoopController*>(controller_.get())),
        station_(station_of(*controller_)),
        recorder_(scenario, kind, *controller_, options),
        diagnosis_(diagnosis_for(scenario, kind)),
        pump_floor_(pump_floor(scenario)) {
    switches_.reset(plant_->level());
    if (alarm_floats_) alarm_floats_->reset(plant_->level());
  }

  RunResult run() {
    start();
    after_calls();
    while (t_ < scenario_.duration) step();
    RunResult result = recorder_.finish(*plant_);
    result.diagnoses = std::move(diagnoses_);
    return result;
  }

 private:
  struct Crossing {
    Seconds at = kNever;
    int index = -1;
  };

  void start() {
    seen_ = switches_.reported();
    if (loop_ != nullptr) loop_->set_floats(alarm_floats_->reported());
    recorder_.set_switches(seen_);
    controller_->observe_level(plant_->level());
    controller_->start(t_, seen_);
    recorder_.started(t_, *plant_, seen_);
  }

  void step() {
    const double u = controller_->output();
    const Crossing crossing = next_crossing(u);
    advance_to(
        std::max(t_, std::min({crossing.at, controller_->next_deadline(), switches_.next_bounce(),
                               next_change_time(), backflow_at_, scenario_.duration})),
        u);
    if (crossing.at <= t_) toggle(crossing.index);
    if (switches_.next_bounce() <= t_) switches_.apply_bounce(t_);
    apply_due_changes();
    if (backflow_at_ <= t_) run_back();
    if (switches_.reported() != seen_) report_switches();
    if (controller_->next_deadline() <= t_) report_deadline();
    after_calls();
  }

  // What the pump and the floats did at this instant: a stop arms the backflow, and the
  // diagnosis hears the switches and the output as the daemon's loop would.
  void after_calls() {
    if (station_ != nullptr) station_plant_->set_running(station_->running());
    const double u = controller_->output();
    const bool running = u > pump_floor_;
    if (pump_running_ && !running && backflow_) backflow_at_ = t_ + backflow_->after_s;
    pump_running_ = running;
    if (!diagnosis_) return;
    control::FloatReading reading{seen_, std::nullopt, std::nullopt};
    if (alarm_floats_) {
      reading.low_alarm_wet = alarm_floats_->reported().lower;
      reading.high_alarm_wet = alarm_floats_->reported().upper;
    }
    diagnosis_->on_switches(t_, reading);
    diagnosis_->on_output(t_, u, adaptive_of(*controller_)->model());
    for (auto& finding : diagnosis_->take_findings()) {
      diagnoses_.push_back(
          {finding.t, diagnosis_name(finding.condition), std::move(finding.cause)});
    }
  }

  // The column runs back through the check valve while the pump stands.
  void run_back() {
    backflow_at_ = kNever;
    if (pump_running_ || !backflow_) return;
    const double back = scenario_.duty() == Duty::kFill ? -backflow_->level : backflow_->level;
    plant_->set_level(plant_->level() + back);
    switches_.toggle_passed(plant_->level(), t_);
    if (alarm_floats_ && alarm_floats_->toggle_passed(plant_->level(), t_) && loop_ != nullptr) {
      loop_->on_floats(t_, alarm_floats_->reported());
    }
  }

  void inject_faults(const ScheduledChange& change) {
    if (change.stuck) switches_.stick(switch_index(*change.stuck));
    if (change.freed) switches_.release(switch_index(*change.freed));
    if (change.chatter) {
      switches_.chatter(switch_index(change.chatter->which), t_, change.chatter->period_s,
                        change.chatter->for_s);
    }
    if (change.backflow) {
      backflow_ = change.backflow->level > 0.0 ? change.backflow : std::nullopt;
    }
    if (!change.pump_fault.empty()) set_pump_fault(change.pump_fault, true);
    if (!change.pump_repaired.empty()) set_pump_fault(change.pump_repaired, false);
  }

  // The pump moves nothing while tripped; its fault input tells the station at once. Repaired,
  // it moves what it moved before the trip.
  void set_pump_fault(const std::string& name, bool faulted) {
    const std::size_t index = *scenario_.station->index_of(name);
    if (tripped_capacity_.empty()) tripped_capacity_.assign(scenario_.station->pumps.size(), -1.0);
    double& before = tripped_capacity_[index];
    if (faulted && before < 0.0) before = station_plant_->pumps()[index].capacity;
    if (!faulted && before < 0.0) return;  // not tripped
    plant_->set_parameter(name + ".capacity", faulted ? 0.0 : before);
    if (!faulted) before = -1.0;
    if (station_ == nullptr) return;
    const bool was_constant = recorder_.in_constant();
    station_->set_pump_fault(t_, index, faulted);
    recorder_.called(t_, *plant_, seen_, was_constant);
  }

  // The first switch the level reaches under the output u, if any: 0 and 1 are the control
  // switches, 2 and 3 the alarm floats.
  [[nodiscard]] Crossing next_crossing(double u) const {
    Crossing first;
    for (int i = 0; i < (alarm_floats_ ? 4 : 2); ++i) {
      const Seconds at = t_ + plant_->time_to_reach(toggle_level(i), u);
      if (at < first.at) first = {at, i};
    }
    return first;
  }
  [[nodiscard]] double toggle_level(int i) const {
    return i < 2 ? switches_.next_toggle_level(i) : alarm_floats_->next_toggle_level(i - 2);
  }

  void toggle(int i) {
    plant_->set_level(toggle_level(i));
    if (i < 2) {
      switches_.toggle(i, t_);
      return;
    }
    alarm_floats_->toggle(i - 2, t_);
    const SwitchState floats = alarm_floats_->reported();
    recorder_.alarm_float(i == 3, i == 3 ? floats.upper : !floats.lower);
    if (loop_ == nullptr) return;
    const bool was_constant = recorder_.in_constant();
    loop_->on_floats(t_, alarm_floats_->reported());
    recorder_.called(t_, *plant_, seen_, was_constant);
  }

  [[nodiscard]] Seconds next_change_time() const {
    return next_change_ < scenario_.events.size() ? scenario_.events[next_change_].t : kNever;
  }

  void advance_to(Seconds t_next, double u) {
    if (t_next > t_) {
      calls_without_progress_ = 0;
    } else if (++calls_without_progress_ > 1000) {
      throw std::logic_error("simulation made no progress at t = " + std::to_string(t_));
    }
    recorder_.interval(t_, t_next - t_, *plant_);
    plant_->advance(t_next - t_, u);
    t_ = t_next;
  }

  void apply_due_changes() {
    for (; next_change_ < scenario_.events.size() && scenario_.events[next_change_].t <= t_;
         ++next_change_) {
      const ScheduledChange& change = scenario_.events[next_change_];
      recorder_.plant_changed(t_);
      for (const auto& [name, value] : change.parameters) plant_->set_parameter(name, value);
      inject_faults(change);
      if (change.restart) {
        const bool was_constant = recorder_.in_constant();
        restart(*controller_, *change.restart, t_, switches_.reported());
        recorder_.called(t_, *plant_, switches_.reported(), was_constant);
      }
    }
  }

  void report_switches() {
    seen_ = switches_.reported();
    recorder_.set_switches(seen_);
    recorder_.switched(t_, plant_->level(), seen_);
    const bool was_constant = recorder_.in_constant();
    controller_->observe_level(plant_->level());
    controller_->on_switches(t_, seen_);
    recorder_.called(t_, *plant_, seen_, was_constant);
  }

  void report_deadline() {
    const bool was_constant = recorder_.in_constant();
    controller_->observe_level(plant_->level());
    controller_->on_deadline(t_);
    recorder_.called(t_, *plant_, seen_, was_constant);
  }

  const Scenario& scenario_;
  std::unique_ptr<plant::Plant> plant_;
  plant::StationPlant* station_plant_;  // the plant, when it is a station
  plant::FloatSwitches switches_;
  std::optional<plant::FloatSwitches> alarm_floats_;
  std::unique_ptr<control::Controller> controller_;
  LoopController* loop_;  // when the adaptive controller runs in the daemon's loop
  control::PumpStation* station_;
  std::vector<double> tripped_capacity_;  // per pump, its capacity before a trip (-1: none)
  Recorder recorder_;
  Seconds t_ = 0.0;
  SwitchState seen_;
  std::size_t next_change_ = 0;
  int calls_without_progress_ = 0;
  std::optional<control::FloatDiagnosis> diagnosis_;
  std::vector<Diagnosed> diagnoses_;
  double pump_floor_;
  bool pump_running_ = false;
  std::optional<BackflowFault> backflow_;
  Seconds backflow_at_ = kNever;
};

// The first-order plant T·y' = −y + k·max(u − d, 0) + z, for the fixed-step reference.
struct FirstOrderRk4 {
  double time_constant;
  double gain;
  double offset;
  double dead_input;

  [[nodiscard]] double slope(double level, double u) const {
    return (-level + gain * std::max(u - dead_input, 0.0) + offset) / time_constant;
  }

  // The level one classic Runge-Kutta step of length h after y, under the output u.
  [[nodiscard]] double step(double y, double u, Seconds h) const {
    const double k1 = slope(y, u);
    const double k2 = slope(y + 0.5 * h * k1, u);
    const double k3 = slope(y + 0.5 * h * k2, u);
    const double k4 = slope(y + h * k3, u);
    return y + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  }

  void set_parameter(const std::string& name, double value) {
    if (name == "k") gain = std::copysign(value, gain);  // the duty keeps its sign
    if (name == "z") offset = value;
    if (name == "T") time_constant = value;
  }
};

// A switch changes its settled state once the sampled level is past its threshold.
void toggle_passed_switches(plant::FloatSwitches& switches, double level, Seconds t) {
  for (int s = 0; s < 2; ++s) {
    const double threshold = switches.next_toggle_level(s);
    const bool on = s == 0 ? switches.settled().lower : switches.settled().upper;
    if ((!on && level > threshold) || (on && level < threshold)) switches.toggle(s, t);
  }
}

}  // namespace

RunResult run(const Scenario& scenario, ControllerKind kind, const RunOptions& options) {
  return EventDrivenRun(scenario, kind, options).run();
}

std::vector<SwitchEvent> run_fixed_step(const Scenario& scenario, ControllerKind kind,
                                        Seconds step) {
  if (scenario.plant.model != PlantModel::kFirstOrder || scenario.station) {
    throw std::invalid_argument(
        "the fixed-step reference integrates the first-order plant, one pump, only");
  }
  auto plant = scenario.plant.make();
  auto switches = scenario.make_switches();
  const auto controller = make_controller(scenario, kind, *plant);
  // The plant's own gain, with the sign its duty gives it.
  const double gain = plant->linearized_at(scenario.plant.initial_level).gain;
  FirstOrderRk4 model{scenario.plant.time_constant, gain, scenario.plant.offset,
                      scenario.plant.dead_input};
  double y = scenario.plant.initial_level;
  switches.reset(y);
  SwitchState seen = switches.reported();
  controller->observe_level(y);
  controller->start(0.0, seen);
  std::vector<SwitchEvent> events;
  std::size_t next_event = 0;
  const auto steps = static_cast<std::uint64_t>(std::ceil(scenario.duration / step));
  for (std::uint64_t i = 1; i <= steps; ++i) {
    const Seconds t = static_cast<double>(i) * step;
    y = model.step(y, controller->output(), step);
    for (; next_event < scenario.events.size() && scenario.events[next_event].t <= t;
         ++next_event) {
      for (const auto& [name, value] : scenario.events[next_event].parameters) {
        model.set_parameter(name, value);
      }
    }
    toggle_passed_switches(switches, y, t);
    if (switches.reported() != seen) {
      seen = switches.reported();
      events.push_back({t, y, seen});
      controller->observe_level(y);
      controller->on_switches(t, seen);
    }
    if (controller->next_deadline() <= t) {
      controller->observe_level(y);
      controller->on_deadline(t);
    }
  }
  return events;
}

}  // namespace abcd::sim
