#include "abcd/sim/simulator.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <stdexcept>

#include "abcd/control/adaptive_controller.hpp"
#include "abcd/control/baselines.hpp"

namespace abcd::sim {
namespace {

using control::AdaptiveController;
using control::Phase;

std::unique_ptr<control::Controller> make_controller(const Scenario& scenario, ControllerKind kind,
                                                     const plant::Plant& plant) {
  switch (kind) {
    case ControllerKind::kAdaptive:
      return std::make_unique<AdaptiveController>(scenario.actuator, scenario.controller);
    case ControllerKind::kOnOff:
      return std::make_unique<control::OnOffController>(scenario.actuator);
    case ControllerKind::kPi: {
      const double centre = 0.5 * (scenario.band_low() + scenario.band_high());
      const auto local = plant.linearized_at(centre);
      return std::make_unique<control::PiController>(
          scenario.actuator,
          control::PiParams::simc(local.gain, local.time_constant, centre, scenario.pi.tau_c_factor,
                                  scenario.pi.sample_time));
    }
  }
  throw std::logic_error("unknown controller kind");
}

// Bookkeeping of one run, fed with every interval and every controller call.
class Recorder {
 public:
  Recorder(const Scenario& scenario, ControllerKind kind, const control::Controller& controller,
           const AdaptiveController* adaptive, RunOptions options)
      : controller_(controller),
        adaptive_(adaptive),
        options_(options),
        meter_(scenario.power, scenario.actuator.min),
        low_(scenario.band_low()),
        high_(scenario.band_high()),
        centre_(0.5 * (low_ + high_)) {
    result_.controller = std::string(enum_name(kind));
    result_.duration = scenario.duration;
  }

  [[nodiscard]] std::string phase() const {
    return adaptive_ != nullptr ? std::string(control::to_string(adaptive_->phase()))
                                : result_.controller;
  }
  [[nodiscard]] bool in_constant() const {
    return adaptive_ != nullptr &&
           (adaptive_->phase() == Phase::kConstant || adaptive_->phase() == Phase::kCorrecting);
  }

  void started(Seconds t, const plant::Plant& plant, SwitchState switches) {
    output_ = controller_.output();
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
    meter_.add(dt, output_);
    if (in_constant()) {
      result_.constant_time += dt;
      result_.constant_squared_error += plant.squared_error_integral(dt, output_, centre_);
    }
    account_band(dt, plant);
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
    const double next = controller_.output();
    if (next != output_) {
      ++result_.output_changes;
      if (was_constant && adaptive_ != nullptr && adaptive_->phase() == Phase::kConstant) {
        ++result_.output_changes_in_constant;
      }
      meter_.on_output(output_, next);
      output_ = next;
    }
    const std::string now = phase();
    if (now != last_phase_) {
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

  RunResult finish() {
    result_.energy_J = meter_.energy_J();
    result_.pump_starts = meter_.starts();
    result_.longest_out_of_band = std::max(result_.longest_out_of_band, current_outside_);
    if (adaptive_ != nullptr) {
      result_.relearns = adaptive_->disturbances();
      result_.resets = adaptive_->resets();
      result_.learned = adaptive_->model();
      result_.ended_constant = in_constant();
    }
    return std::move(result_);
  }

  void set_switches(SwitchState switches) { switches_ = switches; }

 private:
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

  const control::Controller& controller_;
  const AdaptiveController* adaptive_;
  RunOptions options_;
  plant::EnergyMeter meter_;
  double low_;
  double high_;
  double centre_;
  RunResult result_;
  double output_ = 0.0;
  std::string last_phase_;
  Seconds current_outside_ = 0.0;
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

// A controller without learned state starts over either way.
void restart(control::Controller& controller, Restart how, Seconds t, SwitchState switches) {
  auto* adaptive = dynamic_cast<AdaptiveController*>(&controller);
  if (adaptive != nullptr && how == Restart::kWarm && adaptive->model()) {
    const control::LearnedModel kept = *adaptive->model();
    adaptive->resume(t, switches, kept);
  } else {
    controller.start(t, switches);
  }
}

RunResult run(const Scenario& scenario, ControllerKind kind, const RunOptions& options) {
  auto plant = scenario.plant.make();
  auto switches = scenario.make_switches();
  switches.reset(plant->level());
  const auto controller = make_controller(scenario, kind, *plant);
  const auto* adaptive = dynamic_cast<const AdaptiveController*>(controller.get());
  Recorder recorder(scenario, kind, *controller, adaptive, options);

  Seconds t = 0.0;
  SwitchState seen = switches.reported();
  recorder.set_switches(seen);
  controller->observe_level(plant->level());
  controller->start(t, seen);
  recorder.started(t, *plant, seen);

  std::size_t next_event = 0;
  int calls_without_progress = 0;
  while (t < scenario.duration) {
    const double u = controller->output();
    int crossing = -1;
    Seconds t_crossing = kNever;
    for (int i = 0; i < 2; ++i) {
      const Seconds at = t + plant->time_to_reach(switches.next_toggle_level(i), u);
      if (at < t_crossing) {
        t_crossing = at;
        crossing = i;
      }
    }
    const Seconds t_event =
        next_event < scenario.events.size() ? scenario.events[next_event].t : kNever;
    const Seconds t_next =
        std::max(t, std::min({t_crossing, controller->next_deadline(), switches.next_bounce(),
                              t_event, scenario.duration}));
    if (t_next > t) {
      calls_without_progress = 0;
    } else if (++calls_without_progress > 1000) {
      throw std::logic_error("simulation made no progress at t = " + std::to_string(t));
    }
    recorder.interval(t, t_next - t, *plant);
    plant->advance(t_next - t, u);
    t = t_next;

    if (t_crossing <= t) {
      plant->set_level(switches.next_toggle_level(crossing));
      switches.toggle(crossing, t);
    }
    if (switches.next_bounce() <= t) switches.apply_bounce(t);
    while (next_event < scenario.events.size() && scenario.events[next_event].t <= t) {
      const ScheduledChange& change = scenario.events[next_event];
      for (const auto& [name, value] : change.parameters) plant->set_parameter(name, value);
      if (change.restart) {
        const bool was_constant = recorder.in_constant();
        restart(*controller, *change.restart, t, switches.reported());
        recorder.called(t, *plant, switches.reported(), was_constant);
      }
      ++next_event;
    }
    if (switches.reported() != seen) {
      seen = switches.reported();
      recorder.set_switches(seen);
      recorder.switched(t, plant->level(), seen);
      const bool was_constant = recorder.in_constant();
      controller->observe_level(plant->level());
      controller->on_switches(t, seen);
      recorder.called(t, *plant, seen, was_constant);
    }
    if (controller->next_deadline() <= t) {
      const bool was_constant = recorder.in_constant();
      controller->observe_level(plant->level());
      controller->on_deadline(t);
      recorder.called(t, *plant, seen, was_constant);
    }
  }
  return recorder.finish();
}

std::vector<SwitchEvent> run_fixed_step(const Scenario& scenario, ControllerKind kind,
                                        Seconds step) {
  if (scenario.plant.model != PlantModel::kFirstOrder) {
    throw std::invalid_argument("the fixed-step reference integrates the first-order plant only");
  }
  auto plant = scenario.plant.make();
  auto switches = scenario.make_switches();
  const auto controller = make_controller(scenario, kind, *plant);
  double T = scenario.plant.time_constant;
  double k = scenario.plant.gain;
  double z = scenario.plant.offset;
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
    const double u = controller->output();
    const auto slope = [&](double level) { return (-level + k * u + z) / T; };
    const double k1 = slope(y);
    const double k2 = slope(y + 0.5 * step * k1);
    const double k3 = slope(y + 0.5 * step * k2);
    const double k4 = slope(y + step * k3);
    y += step / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    while (next_event < scenario.events.size() && scenario.events[next_event].t <= t) {
      for (const auto& [name, value] : scenario.events[next_event].parameters) {
        if (name == "k") k = value;
        if (name == "z") z = value;
        if (name == "T") T = value;
      }
      ++next_event;
    }
    for (int s = 0; s < 2; ++s) {
      const double threshold = switches.next_toggle_level(s);
      const bool on = s == 0 ? switches.settled().lower : switches.settled().upper;
      if ((!on && y > threshold) || (on && y < threshold)) switches.toggle(s, t);
    }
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
