#include "abcd/daemon/loop_set.hpp"

#include <algorithm>
#include <array>
#include <cstdio>
#include <utility>

namespace abcd::daemon {
namespace {

bool same_model(const std::optional<control::LearnedModel>& a,
                const std::optional<control::LearnedModel>& b) {
  if (a.has_value() != b.has_value()) return false;
  return !a || (a->mu_star == b->mu_star && a->delta_star == b->delta_star &&
                a->time_constant == b->time_constant && a->crossing_effort == b->crossing_effort);
}

bool same_plant(const LoopConfig& a, const LoopConfig& b) {
  return plant_fingerprint(a) == plant_fingerprint(b);
}

std::optional<bool> read_switch(const SwitchSignal& s, const can::Frame& frame) {
  const auto raw = can::decode_raw(s.signal, frame.payload());
  if (!raw) return std::nullopt;
  return (*raw != 0) != s.invert;
}

std::string constant_phase_message(const control::LearnedModel& model) {
  std::array<char, 128> text{};
  const int n = std::snprintf(text.data(), text.size(),
                              "phase constant: u = mu* = %.3f, learned delta* = %.3f, T = %.2f s",
                              model.mu_star, model.delta_star, model.time_constant);
  return n > 0 ? std::string(text.data()) : std::string("phase constant");
}

}  // namespace

LoopSet::LoopSet(const DaemonConfig& config) {
  loops_.reserve(config.loops.size());
  for (const LoopConfig& c : config.loops) loops_.push_back({c, Loop(c.params), {}, {}, {}});
  // Every loop queues at most a setpoint and a status frame per wake-up.
  outgoing_.reserve(2 * loops_.size() + 2);
}

std::vector<can::Filter> LoopSet::filters() const {
  std::vector<can::Filter> filters;
  const auto add = [&filters](const can::Signal& s) {
    const can::Filter f{s.id, s.extended};
    if (std::none_of(filters.begin(), filters.end(), [&](const can::Filter& g) {
          return g.id == f.id && g.extended == f.extended;
        })) {
      filters.push_back(f);
    }
  };
  for (const RunningLoop& loop : loops_) {
    add(loop.config.lower.signal);
    add(loop.config.upper.signal);
    add(frames::command(loop.config.index));
    // The loop's own output frames: the kernel does not deliver a socket its own frames, so
    // one that arrives comes from a second controller.
    add(loop.config.pump);
    add(frames::status_phase(loop.config.index));
  }
  return filters;
}

void LoopSet::restart_schedule(RunningLoop& loop, Seconds t) {
  loop.schedule.next_setpoint = t;
  loop.schedule.next_status = t;
}

void LoopSet::start(Seconds t, const std::map<std::string, LoopState>& warm) {
  for (RunningLoop& loop : loops_) {
    const auto entry = warm.find(loop.config.params.name);
    if (entry == warm.end()) {
      loop.logic.start(t);
    } else {
      loop.logic.start_warm(t, entry->second.model);
      loop.learned.kept = entry->second.model;
      loop.learned.learned_unix = entry->second.learned_at;
      loop.learned.learned_from_cycles = entry->second.learned_from_cycles;
    }
    restart_schedule(loop, t);
  }
  publish(t);
}

bool LoopSet::learned_changed() const {
  if (unsaved_) return true;
  return std::any_of(loops_.begin(), loops_.end(), [](const RunningLoop& loop) {
    return !same_model(loop.logic.learned_model(), loop.learned.kept);
  });
}

StateFile LoopSet::snapshot(Seconds t, std::int64_t now_unix) {
  StateFile state;
  state.written_at = now_unix;
  unsaved_ = false;
  for (RunningLoop& loop : loops_) {
    LearnedRecord& learned = loop.learned;
    const auto& model = loop.logic.learned_model();
    if (!same_model(model, learned.kept)) {
      learned.kept = model;
      learned.learned_unix.reset();
      learned.learned_from_cycles = loop.logic.controller().completed_cycles();
    }
    if (!model) continue;
    LoopState e;
    e.fingerprint = plant_fingerprint(loop.config);
    e.model = *model;
    e.learned_from_cycles = learned.learned_from_cycles;
    e.learned_at = learned.learned_unix.value_or(
        now_unix - static_cast<std::int64_t>(t - learned.current_since));
    e.phase = to_string(loop.logic.status().phase);
    e.faults = loop.logic.faults();
    e.pump_starts = loop.logic.pump_starts();
    e.starts_refused = loop.logic.starts_refused();
    state.loops.emplace(loop.config.params.name, e);
  }
  return state;
}

void LoopSet::take_over(const LoopSet& previous, Seconds t) {
  // A write that failed before the reload is still owed.
  unsaved_ = previous.unsaved_;
  for (RunningLoop& loop : loops_) {
    const LoopConfig& c = loop.config;
    const auto old = std::find_if(previous.loops_.begin(), previous.loops_.end(),
                                  [&c](const RunningLoop& o) { return same_plant(o.config, c); });
    if (old == previous.loops_.end()) {
      loop.logic.start(t);
      restart_schedule(loop, t);
      log_.push_back({c.params.name, "", "new or changed plant: learning from scratch", false});
      continue;
    }
    if (old->config == c) {
      loop = *old;
      continue;
    }
    const auto& model = old->logic.learned_model();
    if (model) {
      loop.logic.start_warm(t, *model);
      // The switches are where they were a moment ago: without them the loop would sit at
      // its safe output until the next switch frame.
      if (old->switches.lower && old->switches.upper) {
        loop.switches = old->switches;
        loop.logic.on_switches(t, {*old->switches.lower, *old->switches.upper});
      }
      loop.learned = old->learned;
      log_.push_back(
          {c.params.name, "", "settings changed: starting from what was learned", false});
    } else {
      loop.logic.start(t);
    }
    restart_schedule(loop, t);
  }
  publish(t);
}

bool LoopSet::take_switch_frame(RunningLoop& loop, Seconds t, const can::Frame& frame) {
  const LoopConfig& c = loop.config;
  const bool lower = c.lower.signal.matches(frame);
  const bool upper = c.upper.signal.matches(frame);
  if (!lower && !upper) return false;
  bool valid = true;
  const auto take = [&](const SwitchSignal& signal, std::optional<bool>& memory) {
    const auto value = read_switch(signal, frame);
    valid = valid && value.has_value();
    if (value) memory = value;
  };
  if (lower) take(c.lower, loop.switches.lower);
  if (upper) take(c.upper, loop.switches.upper);
  if (!valid) {
    ++rejected_;
  } else if (loop.switches.lower && loop.switches.upper) {
    loop.logic.on_switches(t, {*loop.switches.lower, *loop.switches.upper});
  }
  return true;
}

bool LoopSet::take_own_frame(RunningLoop& loop, Seconds t, const can::Frame& frame) {
  const auto second_controller_if = [&](const can::Signal& own, const char* name) {
    if (!own.matches(frame)) return false;
    std::array<char, 64> what{};
    const int n = std::snprintf(what.data(), what.size(), "this loop's %s (0x%X)", name, own.id);
    loop.logic.on_second_controller(t, n > 0 ? what.data() : name);
    return true;
  };
  const bool pump = second_controller_if(loop.config.pump, "PumpSetpoint");
  const bool status = second_controller_if(frames::status_phase(loop.config.index), "AbcdStatus");
  return pump || status;
}

bool LoopSet::take_command_frame(RunningLoop& loop, Seconds t, const can::Frame& frame) {
  const can::Signal command = frames::command(loop.config.index);
  if (!command.matches(frame)) return false;
  const std::string& name = loop.config.params.name;
  const auto code = can::decode(command, frame.payload());
  if (!code || *code > static_cast<double>(kLastCommand)) {
    ++rejected_;
    log_.push_back({name, "", "command frame rejected (too short or unknown code)", true});
    return true;
  }
  const double speed =
      can::decode(frames::manual_speed(loop.config.index), frame.payload()).value_or(0.0);
  const auto which = static_cast<Command>(static_cast<std::uint8_t>(*code));
  loop.logic.on_command(t, which, speed);
  log_.push_back(
      {name, "", "command " + std::to_string(static_cast<int>(*code)) + " received", false});
  return true;
}

void LoopSet::on_frame(Seconds t, const can::Frame& frame) {
  bool matched = false;
  for (RunningLoop& loop : loops_) {
    // Every loop is asked: two loops may share a node's switch frame.
    matched = take_switch_frame(loop, t, frame) || matched;
    matched = take_own_frame(loop, t, frame) || matched;
    matched = take_command_frame(loop, t, frame) || matched;
  }
  if (!matched) ++rejected_;
  publish(t);
}

void LoopSet::on_bus_error(Seconds t, const can::BusError& error) {
  const bool problem = error.bus_off || error.error_passive;
  if (error.restarted || problem) {
    bus_problem_ = problem;
    for (RunningLoop& loop : loops_) loop.logic.on_bus_problem(t, problem);
  }
  publish(t);
}

void LoopSet::on_drops(Seconds t) {
  for (RunningLoop& loop : loops_) loop.logic.on_measurement_gap(t);
  log_.push_back({"", "", "the kernel dropped frames: the current half-cycles are not used", true});
}

void LoopSet::on_interface(Seconds t, bool up) {
  bus_problem_ = !up;
  for (RunningLoop& loop : loops_) loop.logic.on_bus_problem(t, !up);
  publish(t);
}

void LoopSet::on_tick(Seconds t) {
  // Every loop, whether or not it asked: switch timeouts are checked at every tick.
  for (RunningLoop& loop : loops_) loop.logic.on_tick(t);
  publish(t);
}

void LoopSet::publish(Seconds t) {
  for (RunningLoop& loop : loops_) publish(loop, t);
}

void LoopSet::publish(RunningLoop& loop, Seconds t) {
  const LoopConfig& c = loop.config;
  SendSchedule& schedule = loop.schedule;
  if (!same_model(loop.logic.learned_model(), loop.learned.current)) {
    loop.learned.current = loop.logic.learned_model();
    loop.learned.current_since = t;
  }
  const double u = loop.logic.output();
  if (u != schedule.setpoint_sent || t >= schedule.next_setpoint) {
    outgoing_.push_back(setpoint_frame(loop, u));
    schedule.setpoint_sent = u;
    schedule.next_setpoint = t + c.setpoint_period;
  }
  const LoopStatus s = loop.logic.status();
  const std::string_view phase = to_string(s.phase);
  if (s.phase != schedule.phase_sent || t >= schedule.next_status) {
    if (s.phase != schedule.phase_sent) {
      const auto& model = loop.logic.controller().model();
      log_.push_back({c.params.name, std::string(phase),
                      s.phase == StatusPhase::kConstant && model ? constant_phase_message(*model)
                                                                 : "phase " + std::string(phase),
                      false});
    }
    outgoing_.push_back(status_frame(loop));
    schedule.phase_sent = s.phase;
    schedule.next_status = t + c.status_period;
  }
  for (auto& message : loop.logic.take_fault_messages()) {
    log_.push_back({c.params.name, std::string(phase), std::move(message), true});
  }
}

Seconds LoopSet::next_wakeup() const {
  Seconds next = kNever;
  for (const RunningLoop& loop : loops_) {
    next = std::min(
        {next, loop.logic.next_deadline(), loop.schedule.next_setpoint, loop.schedule.next_status});
  }
  return next;
}

std::vector<LogEvent> LoopSet::take_log() {
  return std::exchange(log_, {});
}

can::Frame LoopSet::setpoint_frame(const RunningLoop& loop, double value) {
  const can::Signal& pump = loop.config.pump;
  can::Frame f;
  f.id = pump.id;
  f.extended = pump.extended;
  f.length = static_cast<std::uint8_t>(std::max<std::size_t>(pump.bytes_needed(), 1));
  // The signal's range is the actuator's: encode clamps again, whatever the loop said.
  can::encode(pump, value, f.payload());
  return f;
}

can::Frame LoopSet::status_frame(const RunningLoop& loop) {
  const unsigned index = loop.config.index;
  const LoopStatus s = loop.logic.status();
  can::Frame f;
  f.id = frames::kStatusBase + index;
  f.extended = true;
  f.length = 8;
  can::encode(frames::status_phase(index), static_cast<std::uint8_t>(s.phase), f.payload());
  can::encode(frames::status_cycle(index), s.cycle, f.payload());
  can::encode(frames::status_faults(index), s.faults, f.payload());
  can::encode(frames::status_mu(index), s.mu, f.payload());
  can::encode(frames::status_delta(index), s.delta, f.payload());
  can::encode(frames::status_output(index), s.output, f.payload());
  return f;
}

std::vector<can::Frame> LoopSet::safe_frames() const {
  std::vector<can::Frame> out;
  out.reserve(loops_.size());
  for (const RunningLoop& loop : loops_) {
    out.push_back(setpoint_frame(loop, loop.config.params.safe_output));
  }
  return out;
}

void LoopSet::write_status_line(std::string& line) const {
  line.clear();
  for (const RunningLoop& loop : loops_) {
    if (!line.empty()) line += "; ";
    loop.logic.append_summary(line);
  }
  if (bus_problem_) line += " [bus problem]";
}

}  // namespace abcd::daemon
