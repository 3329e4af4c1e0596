#include "abcd/daemon/service.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <utility>

#include "abcd/can/layout.hpp"

namespace abcd::daemon {
namespace frames {
namespace {

can::Signal field(const char* name, std::uint32_t base, unsigned index, unsigned start,
                  unsigned length, double factor) {
  can::Signal s;
  s.name = name;
  s.id = base + index;
  s.extended = true;
  s.start_bit = start;
  s.length = length;
  s.factor = factor;
  s.min = 0.0;
  s.max = factor * (std::ldexp(1.0, static_cast<int>(length)) - 1.0);
  return s;
}

}  // namespace

can::Signal status_phase(unsigned i) {
  return field("Phase", can::layout::kStatusBase, i, 0, 4, 1);
}
can::Signal status_cycle(unsigned i) {
  return field("Cycle", can::layout::kStatusBase, i, 4, 4, 1);
}
can::Signal status_faults(unsigned i) {
  return field("Faults", can::layout::kStatusBase, i, 8, 8, 1);
}
can::Signal status_mu(unsigned i) {
  return field("Mu", can::layout::kStatusBase, i, 16, 16, 0.001);
}
can::Signal status_delta(unsigned i) {
  return field("Delta", can::layout::kStatusBase, i, 32, 16, 0.001);
}
can::Signal status_output(unsigned i) {
  return field("Output", can::layout::kStatusBase, i, 48, 16, 0.001);
}
can::Signal command(unsigned i) {
  return field("Command", can::layout::kCommandBase, i, 0, 8, 1);
}
can::Signal manual_speed(unsigned i) {
  return field("ManualSpeed", can::layout::kCommandBase, i, 8, 16, 0.001);
}

}  // namespace frames

namespace {

const char* phase_name(std::uint8_t phase) {
  static constexpr const char* kNames[] = {"initializing",    "mean-iteration", "identify-first",
                                           "identify-second", "settling",       "constant",
                                           "correcting",      "reidentifying",  "off",
                                           "manual",          "fail-safe"};
  return phase < std::size(kNames) ? kNames[phase] : "unknown";
}

}  // namespace

Service::Service(const DaemonConfig& config) : configs_(config.loops) {
  for (const LoopConfig& c : configs_) loops_.emplace_back(c.params);
  outputs_.resize(loops_.size());
}

std::vector<can::Filter> Service::filters() const {
  std::vector<can::Filter> filters;
  const auto add = [&filters](const can::Signal& s) {
    const can::Filter f{s.id, s.extended};
    if (std::none_of(filters.begin(), filters.end(), [&](const can::Filter& g) {
          return g.id == f.id && g.extended == f.extended;
        })) {
      filters.push_back(f);
    }
  };
  for (std::size_t i = 0; i < configs_.size(); ++i) {
    add(configs_[i].lower.signal);
    add(configs_[i].upper.signal);
    add(frames::command(configs_[i].index));
    // The loop's own output frames: the kernel does not deliver a socket its own frames, so
    // one that arrives comes from a second controller.
    add(configs_[i].pump);
    add(frames::status_phase(configs_[i].index));
  }
  return filters;
}

void Service::start(Seconds t) {
  start(t, {});
}

void Service::start(Seconds t, const std::map<std::string, LoopState>& warm) {
  for (std::size_t i = 0; i < loops_.size(); ++i) {
    Outputs& o = outputs_[i];
    const auto entry = warm.find(configs_[i].params.name);
    if (entry == warm.end()) {
      loops_[i].start(t);
    } else {
      loops_[i].start_warm(t, entry->second.model);
      o.kept = entry->second.model;
      o.learned_unix = entry->second.learned_at;
      o.learned_from_cycles = entry->second.learned_from_cycles;
    }
    o.next_setpoint = t;
    o.next_status = t;
  }
  collect(t);
}

namespace {

bool same_model(const std::optional<control::LearnedModel>& a,
                const std::optional<control::LearnedModel>& b) {
  if (a.has_value() != b.has_value()) return false;
  return !a || (a->mu_star == b->mu_star && a->delta_star == b->delta_star &&
                a->time_constant == b->time_constant && a->crossing_effort == b->crossing_effort);
}

}  // namespace

bool Service::learned_changed() const {
  if (unsaved_) return true;
  for (std::size_t i = 0; i < loops_.size(); ++i) {
    if (!same_model(loops_[i].learned_model(), outputs_[i].kept)) return true;
  }
  return false;
}

StateFile Service::snapshot(Seconds t, std::int64_t now_unix) {
  StateFile state;
  state.written_at = now_unix;
  unsaved_ = false;
  for (std::size_t i = 0; i < loops_.size(); ++i) {
    const Loop& loop = loops_[i];
    Outputs& o = outputs_[i];
    const auto& model = loop.learned_model();
    if (!same_model(model, o.kept)) {
      o.kept = model;
      o.learned_unix.reset();
      o.learned_from_cycles = loop.controller().completed_cycles();
    }
    if (!model) continue;
    LoopState e;
    e.fingerprint = plant_fingerprint(configs_[i]);
    e.model = *model;
    e.learned_from_cycles = o.learned_from_cycles;
    e.learned_at =
        o.learned_unix.value_or(now_unix - static_cast<std::int64_t>(t - o.current_since));
    e.phase = phase_name(loop.status().phase);
    e.faults = loop.faults();
    e.pump_starts = loop.pump_starts();
    e.starts_refused = loop.starts_refused();
    state.loops.emplace(configs_[i].params.name, e);
  }
  return state;
}

namespace {

bool same_plant(const LoopConfig& a, const LoopConfig& b) {
  return plant_fingerprint(a) == plant_fingerprint(b);
}

std::string describe(const LoopConfig& loop) {
  DaemonConfig single;
  single.loops = {loop};
  return to_yaml(single);
}

}  // namespace

void Service::adopt(const Service& previous, Seconds t) {
  for (std::size_t i = 0; i < loops_.size(); ++i) {
    const LoopConfig& c = configs_[i];
    const auto old = std::find_if(previous.configs_.begin(), previous.configs_.end(),
                                  [&c](const LoopConfig& o) { return same_plant(o, c); });
    if (old == previous.configs_.end()) {
      loops_[i].start(t);
      outputs_[i].next_setpoint = t;
      outputs_[i].next_status = t;
      log_.push_back({c.params.name, "", "new or changed plant: learning from scratch", false});
      continue;
    }
    const auto j = static_cast<std::size_t>(old - previous.configs_.begin());
    if (describe(*old) == describe(c)) {
      loops_[i] = previous.loops_[j];
      outputs_[i] = previous.outputs_[j];
      continue;
    }
    const auto& model = previous.loops_[j].learned_model();
    if (model) {
      loops_[i].start_warm(t, *model);
      // The switches are where they were a moment ago: without them the loop would sit at
      // its safe output until the next switch frame.
      const Outputs& before = previous.outputs_[j];
      if (before.lower && before.upper) {
        outputs_[i].lower = before.lower;
        outputs_[i].upper = before.upper;
        loops_[i].on_switches(t, {*before.lower, *before.upper});
      }
      outputs_[i].kept = previous.outputs_[j].kept;
      outputs_[i].current = previous.outputs_[j].current;
      outputs_[i].current_since = previous.outputs_[j].current_since;
      outputs_[i].learned_unix = previous.outputs_[j].learned_unix;
      outputs_[i].learned_from_cycles = previous.outputs_[j].learned_from_cycles;
      log_.push_back(
          {c.params.name, "", "settings changed: starting from what was learned", false});
    } else {
      loops_[i].start(t);
    }
    outputs_[i].next_setpoint = t;
    outputs_[i].next_status = t;
  }
  collect(t);
}

void Service::on_frame(Seconds t, const can::Frame& frame) {
  bool matched = false;
  for (std::size_t i = 0; i < loops_.size(); ++i) {
    const LoopConfig& c = configs_[i];
    Outputs& o = outputs_[i];
    const bool lower = c.lower.signal.matches(frame);
    const bool upper = c.upper.signal.matches(frame);
    if (lower || upper) {
      matched = true;
      const auto read = [&frame](const SwitchSignal& s) -> std::optional<bool> {
        const auto raw = can::decode_raw(s.signal, frame.payload());
        if (!raw) return std::nullopt;
        return (*raw != 0) != s.invert;
      };
      bool valid = true;
      if (lower) {
        const auto v = read(c.lower);
        valid = valid && v.has_value();
        if (v) o.lower = v;
      }
      if (upper) {
        const auto v = read(c.upper);
        valid = valid && v.has_value();
        if (v) o.upper = v;
      }
      if (!valid) {
        ++rejected_;
      } else if (o.lower && o.upper) {
        loops_[i].on_switches(t, {*o.lower, *o.upper});
      }
    }
    const auto second_controller_if = [&](const can::Signal& own, const char* name) {
      if (!own.matches(frame)) return;
      matched = true;
      char what[64];
      const int n = std::snprintf(what, sizeof what, "this loop's %s (0x%X)", name, own.id);
      loops_[i].on_second_controller(t, n > 0 ? what : name);
    };
    second_controller_if(c.pump, "PumpSetpoint");
    second_controller_if(frames::status_phase(c.index), "AbcdStatus");
    const can::Signal command = frames::command(c.index);
    if (command.matches(frame)) {
      matched = true;
      const auto code = can::decode(command, frame.payload());
      if (!code || *code > 4.0) {
        ++rejected_;
        log_.push_back(
            {c.params.name, "", "command frame rejected (too short or unknown code)", true});
      } else {
        const double speed =
            can::decode(frames::manual_speed(c.index), frame.payload()).value_or(0.0);
        loops_[i].on_command(t, static_cast<Command>(static_cast<int>(*code)), speed);
        log_.push_back({c.params.name, "",
                        "command " + std::to_string(static_cast<int>(*code)) + " received", false});
      }
    }
  }
  if (!matched) ++rejected_;
  collect(t);
}

void Service::on_bus_error(Seconds t, const can::BusError& error) {
  const bool problem = error.bus_off || error.error_passive;
  if (error.restarted || problem) {
    bus_problem_ = problem;
    for (Loop& loop : loops_) loop.on_bus_problem(t, problem);
  }
  collect(t);
}

void Service::on_drops(Seconds t) {
  for (Loop& loop : loops_) loop.on_measurement_gap(t);
  log_.push_back({"", "", "the kernel dropped frames: the current half-cycles are not used", true});
}

void Service::on_interface(Seconds t, bool up) {
  bus_problem_ = !up;
  for (Loop& loop : loops_) loop.on_bus_problem(t, !up);
  collect(t);
}

void Service::on_tick(Seconds t) {
  // Every loop, whether or not it asked: switch timeouts are checked at every tick.
  for (Loop& loop : loops_) loop.on_tick(t);
  collect(t);
}

void Service::collect(Seconds t) {
  for (std::size_t i = 0; i < loops_.size(); ++i) {
    Loop& loop = loops_[i];
    Outputs& o = outputs_[i];
    const LoopConfig& c = configs_[i];
    if (!same_model(loop.learned_model(), o.current)) {
      o.current = loop.learned_model();
      o.current_since = t;
    }
    const double u = loop.output();
    if (u != o.sent || t >= o.next_setpoint) {
      outgoing_.push_back(setpoint_frame(i, u));
      o.sent = u;
      o.next_setpoint = t + c.setpoint_period;
    }
    const LoopStatus s = loop.status();
    if (s.phase != o.phase || t >= o.next_status) {
      if (s.phase != o.phase) {
        std::string message = std::string("phase ") + phase_name(s.phase);
        const auto& model = loop.controller().model();
        if (s.phase == static_cast<std::uint8_t>(control::Phase::kConstant) && model) {
          char learned[128];
          const int n = std::snprintf(learned, sizeof learned,
                                      ": u = mu* = %.3f, learned delta* = %.3f, T = %.2f s",
                                      model->mu_star, model->delta_star, model->time_constant);
          if (n > 0) message += learned;
        }
        log_.push_back({c.params.name, phase_name(s.phase), std::move(message), false});
      }
      outgoing_.push_back(status_frame(i));
      o.phase = s.phase;
      o.next_status = t + c.status_period;
    }
    for (auto& message : loop.take_fault_messages()) {
      log_.push_back({c.params.name, phase_name(s.phase), std::move(message), true});
    }
  }
}

Seconds Service::next_wakeup() const {
  Seconds next = kNever;
  for (std::size_t i = 0; i < loops_.size(); ++i) {
    next = std::min(
        {next, loops_[i].next_deadline(), outputs_[i].next_setpoint, outputs_[i].next_status});
  }
  return next;
}

std::vector<can::Frame> Service::take_outgoing() {
  return std::exchange(outgoing_, {});
}
std::vector<LogEvent> Service::take_log() {
  return std::exchange(log_, {});
}

can::Frame Service::setpoint_frame(std::size_t i, double value) const {
  const can::Signal& pump = configs_[i].pump;
  can::Frame f;
  f.id = pump.id;
  f.extended = pump.extended;
  f.length = static_cast<std::uint8_t>(std::max<std::size_t>(pump.bytes_needed(), 1));
  // The signal's range is the actuator's: encode clamps again, whatever the loop said.
  can::encode(pump, value, f.payload());
  return f;
}

can::Frame Service::status_frame(std::size_t i) const {
  const unsigned index = configs_[i].index;
  const LoopStatus s = loops_[i].status();
  can::Frame f;
  f.id = can::layout::kStatusBase + index;
  f.extended = true;
  f.length = 8;
  can::encode(frames::status_phase(index), s.phase, f.payload());
  can::encode(frames::status_cycle(index), s.cycle, f.payload());
  can::encode(frames::status_faults(index), s.faults, f.payload());
  can::encode(frames::status_mu(index), s.mu, f.payload());
  can::encode(frames::status_delta(index), s.delta, f.payload());
  can::encode(frames::status_output(index), s.output, f.payload());
  return f;
}

std::vector<can::Frame> Service::safe_frames() const {
  std::vector<can::Frame> out;
  for (std::size_t i = 0; i < loops_.size(); ++i) {
    out.push_back(setpoint_frame(i, configs_[i].params.safe_output));
  }
  return out;
}

std::string Service::status_line() const {
  std::string line;
  for (const Loop& loop : loops_) line += (line.empty() ? "" : "; ") + loop.summary();
  if (bus_problem_) line += " [bus problem]";
  return line;
}

}  // namespace abcd::daemon
