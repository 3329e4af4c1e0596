#include "abcd/daemon/loop_set.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <string_view>
#include <utility>

namespace abcd::daemon {
namespace {

constexpr const char* kNoFailSafe =
    "no RPDO deadline, no heartbeat consumer watching abcd's heartbeat and no node guarding "
    "(none in its EDS, refused, or turned off): if abcd or the bus goes, the module keeps the "
    "pump at its last speed";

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
  std::array<char, 160> text{};
  const int n =
      model.integrating()
          ? std::snprintf(text.data(), text.size(),
                          "phase constant: u = mu* = %.3f, T = integrating (crossing effort "
                          "%.1f), dead input %.3f",
                          model.mu_star, model.crossing_effort, model.dead_input)
          : std::snprintf(text.data(), text.size(),
                          "phase constant: u = mu* = %.3f, learned delta* = %.3f, T = %.2f s",
                          model.mu_star, model.delta_star, model.time_constant);
  return n > 0 ? std::string(text.data()) : std::string("phase constant");
}

}  // namespace

LoopSet::LoopSet(const DaemonConfig& config) {
  loops_.reserve(config.loops.size());
  for (const LoopConfig& c : config.loops)
    loops_.push_back({c, Loop(c.params), {}, {}, {}, {}, std::nullopt, std::nullopt, {}});
  for (RunningLoop& loop : loops_) loop.pump_nodes.resize(loop.config.pumps.size());
  for (NodePlan& plan : node_plans(config)) {
    for (const std::size_t i : plan.loops) {
      loops_[i].node = nodes_.size();
      for (std::size_t p = 0; p < loops_[i].config.pumps.size(); ++p) {
        if (!loops_[i].config.pumps[p].module) loops_[i].pump_nodes[p] = nodes_.size();
      }
    }
    for (const StationPump& on : plan.pumps) loops_[on.loop].pump_nodes[on.pump] = nodes_.size();
    ManagedNode node{canopen::NodeManager(std::move(plan.manager)), std::move(plan.loops)};
    node.settings = std::move(plan.settings);
    node.pumps = std::move(plan.pumps);
    nodes_.push_back(std::move(node));
  }
  build_pump_frames();
  const bool masters_a_node =
      std::any_of(config.loops.begin(), config.loops.end(),
                  [](const LoopConfig& c) { return c.canopen && c.canopen->nmt_master; });
  if (masters_a_node && config.canopen.heartbeat_ms > 0) {
    heartbeat_.emplace(static_cast<canopen::NodeId>(config.canopen.node_id),
                       config.canopen.heartbeat_ms / 1000.0);
  }
  // Every loop queues at most a setpoint, a status, a counters, a flows and an alarm frame
  // per wake-up, a node an SDO request or an NMT command (and a guarding request), abcd its
  // heartbeat.
  outgoing_.reserve(5 * loops_.size() + 2 * nodes_.size() + 3);
}

std::size_t LoopSet::pump_frame_for(const can::Signal& signal, std::size_t length) {
  const auto shared =
      std::find_if(pump_frames_.begin(), pump_frames_.end(), [&](const PumpFrame& f) {
        return f.frame.id == signal.id && f.frame.extended == signal.extended;
      });
  if (shared != pump_frames_.end()) {
    shared->frame.length = std::max(shared->frame.length, static_cast<std::uint8_t>(length));
    return static_cast<std::size_t>(shared - pump_frames_.begin());
  }
  PumpFrame frame;
  frame.frame.id = signal.id;
  frame.frame.extended = signal.extended;
  frame.frame.length = static_cast<std::uint8_t>(length);
  pump_frames_.push_back(std::move(frame));
  return pump_frames_.size() - 1;
}

void LoopSet::build_pump_frames() {
  for (std::size_t i = 0; i < loops_.size(); ++i) {
    RunningLoop& loop = loops_[i];
    const auto& canopen = loop.config.canopen;
    loop.pump_frames.clear();
    for (std::size_t p = 0; p < loop.config.params.pump_count(); ++p) {
      const can::Signal& pump = loop.config.pump_signal(p);
      std::size_t length = std::max<std::size_t>(pump.bytes_needed(), 1);
      // A module takes only an RPDO of its mapping's whole length: the pump's own module's,
      // else the loop's.
      if (canopen && (p == 0 || loop.config.pumps[p].analog_output > 0)) {
        const auto& own = p == 0 ? std::nullopt : loop.config.pumps[p].module;
        const auto& module = own ? own->module : canopen->module;
        length = module ? module->rpdo_bytes : kCia401OutputFrameLength;
      }
      loop.pump_frames.push_back(pump_frame_for(pump, length));
      pump_frames_[loop.pump_frames.back()].outputs.push_back({i, p});
    }
  }
  // After the pumps: a run-enable in a pump's RPDO goes with it, at that RPDO's length.
  for (std::size_t i = 0; i < loops_.size(); ++i) {
    RunningLoop& loop = loops_[i];
    if (!loop.config.run_enable) continue;
    loop.run_enable_frame =
        pump_frame_for(*loop.config.run_enable, loop.config.run_enable_frame_length);
    pump_frames_[*loop.run_enable_frame].run_enables.push_back(i);
  }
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
    if (loop.config.high_alarm) add(loop.config.high_alarm->signal);
    if (loop.config.low_alarm) add(loop.config.low_alarm->signal);
    if (loop.config.running) add(loop.config.running->signal);
    if (loop.config.drive_fault) add(loop.config.drive_fault->signal);
    if (loop.config.run_enable) add(*loop.config.run_enable);
    add(frames::command(loop.config.index));
    // The loop's own output frames: the kernel does not deliver a socket its own frames, so
    // one that arrives comes from a second controller.
    add(loop.config.pump);
    for (const PumpWiring& pump : loop.config.pumps) {
      add(pump.output);
      if (pump.fault) add(pump.fault->signal);
    }
    add(frames::status_phase(loop.config.index));
  }
  for (const ManagedNode& node : nodes_) {
    const canopen::NodeId n = node.manager.config().node;
    for (const std::uint32_t id :
         {canopen::heartbeat_id(n), canopen::emcy_id(n), canopen::sdo_response_id(n)}) {
      add(can::Signal{"", id, false});
    }
  }
  return filters;
}

void LoopSet::restart_schedule(RunningLoop& loop, Seconds t) {
  loop.schedule.next_setpoint = t;
  loop.schedule.next_status = t;
}

void LoopSet::start(Seconds t, const std::map<std::string, LoopState>& warm,
                    const std::map<std::string, LoopState>& counted, std::int64_t now_unix) {
  std::mt19937_64 random(restart_seed_);
  std::uniform_real_distribution<double> share(0.0, 1.0);
  for (RunningLoop& loop : loops_) {
    const auto kept = counted.find(loop.config.params.name);
    if (kept != counted.end()) loop.logic.restore_counters(kept->second.counters);
    const auto entry = warm.find(loop.config.params.name);
    if (entry == warm.end()) {
      loop.logic.start(t);
      if (kept != counted.end()) loop.logic.restore_pump_counters(kept->second.pumps);
    } else {
      loop.logic.start_warm(t, entry->second.model);
      loop.logic.restore_pumps(entry->second.pumps);
      loop.learned.kept = entry->second.model;
      loop.learned.learned_unix = entry->second.learned_at;
      loop.learned.learned_from_cycles = entry->second.learned_from_cycles;
      // Known as it is, from the start: schedule_setpoint() must not take it for a new model.
      loop.learned.current = entry->second.model;
      loop.learned.current_since = t;
      const EntryAge age = entry_age(entry->second.learned_at, now_unix);
      if (age.seconds) loop.learned.learned_since = t - static_cast<Seconds>(*age.seconds);
    }
    if (loop.config.params.restart_delay > 0.0) {
      loop.logic.hold_first_start(t, t + loop.config.params.restart_delay * share(random));
    }
    restart_schedule(loop, t);
    // Into the boot's plan, before the boot: a warm start's kept μ*.
    update_fault_value(loop, t);
  }
  if (heartbeat_) {
    heartbeat_->start(t);
    if (const auto beat = heartbeat_->on_tick(t)) outgoing_.push_back(*beat);
  }
  for (ManagedNode& node : nodes_) start_node(node, t);
  publish(t);
}

bool LoopSet::usable(const ManagedNode& node) {
  return node.manager.state() == canopen::NodeState::kOperational && !node.manager.rejected();
}

std::string LoopSet::label(const ManagedNode& node) {
  return "node " + std::to_string(node.manager.config().node);
}

bool LoopSet::without_event_timer(const ManagedNode& node) {
  const auto& module = node.settings.module;
  return module && !module->objects.tpdo_event_timer;
}

bool LoopSet::fails_safe(const ManagedNode& node) const {
  const CanopenConfig& c = node.settings;
  // Watching only, the other master's configuration decides: abcd cannot tell.
  if (!c.nmt_master) return true;
  const bool has_deadline = !c.module || c.module->objects.rpdo_deadline;
  const bool deadline = c.rpdo_deadline > 0.0 && has_deadline && !node.deadline_refused;
  const bool consumer = heartbeat_.has_value() && !node.consumer_refused &&
                        plan_writes(node, canopen::object::kConsumerHeartbeat);
  const bool guarded = !node.guarding_refused && plan_writes(node, canopen::object::kGuardTime);
  return deadline || consumer || guarded;
}

bool LoopSet::plan_writes(const ManagedNode& node, std::uint16_t index) {
  const auto& plan = node.manager.configuration();
  return std::any_of(plan.begin(), plan.end(), [index](const canopen::ObjectWrite& w) {
    return w.index == index && w.subindex <= 1;
  });
}

void LoopSet::start_node(ManagedNode& node, Seconds t) {
  // Its EDS has no event timer: its inputs come on change only from the start.
  node.inputs_on_change_only = without_event_timer(node);
  for (const std::size_t i : node.loops) {
    loops_[i].logic.on_node(t, false, label(node) + " not brought up yet");
  }
  if (!fails_safe(node)) log_.push_back({"", "", label(node) + ": " + kNoFailSafe, true});
  node.manager.start(t);
  drain(node, t);
}

bool LoopSet::learned_changed() const {
  if (unsaved_) return true;
  return std::any_of(loops_.begin(), loops_.end(), [](const RunningLoop& loop) {
    return !same_model(loop.logic.learned_model(), loop.learned.kept);
  });
}

bool LoopSet::has_learned() const {
  return std::any_of(loops_.begin(), loops_.end(), [](const RunningLoop& loop) {
    return loop.logic.learned_model().has_value();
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
    e.counters = loop.logic.counters();
    e.pumps = loop.logic.pump_states();
    state.loops.emplace(loop.config.params.name, e);
  }
  return state;
}

void LoopSet::take_over_node(ManagedNode& node, const LoopSet& previous, Seconds t) {
  const auto old = std::find_if(
      previous.nodes_.begin(), previous.nodes_.end(),
      [&node](const ManagedNode& o) { return o.manager.config() == node.manager.config(); });
  if (old == previous.nodes_.end()) {
    // Other settings, the same module: one that was up and is gone now is gone, not slow.
    const auto same_module =
        std::find_if(previous.nodes_.begin(), previous.nodes_.end(), [&node](const ManagedNode& o) {
          return o.manager.config().node == node.manager.config().node;
        });
    if (same_module != previous.nodes_.end()) node.ever_usable = same_module->ever_usable;
    start_node(node, t);
    // A new manager boots the node from the configuration: what the loops gave the old
    // one (safe_output: learned) is given again.
    for (const std::size_t i : node.loops) {
      loops_[i].fault_value.reset();
      loops_[i].next_fault_value = t;
      loops_[i].fault_duty = 0;  // the configuration's: the first pump's
    }
    for (const StationPump& on : node.pumps) loops_[on.loop].fault_duty = 0;
    return;
  }
  node.was_usable = old->was_usable;
  node.ever_usable = old->ever_usable;
  node.manager = old->manager;
  // A loop that started anew kept its pumps' latched faults but not what holds them: a
  // faulted pump whose module is still down stays held, and one whose module has not been
  // up yet is out until it is.
  if (!usable(node)) {
    for (const StationPump& on : node.pumps) {
      const control::PumpStation* station = loops_[on.loop].logic.station();
      if (station != nullptr && (station->pumps().at(on.pump).faulted || !node.ever_usable)) {
        loops_[on.loop].logic.on_pump_module(t, on.pump, true, label(node) + " still down",
                                             node.ever_usable);
      }
    }
  }
  node.inputs_on_change_only = old->inputs_on_change_only;
  node.deadline_refused = old->deadline_refused;
  node.consumer_refused = old->consumer_refused;
  node.guarding_refused = old->guarding_refused;
  const bool operational = usable(node);
  for (const std::size_t i : node.loops) {
    loops_[i].logic.on_node(t, operational,
                            label(node) + " " + std::string(to_string(node.manager.state())));
  }
}

void LoopSet::take_over(const LoopSet& previous, Seconds t) {
  // A write that failed before the reload is still owed.
  unsaved_ = previous.unsaved_;
  if (heartbeat_) {
    heartbeat_->start(t);
    if (previous.heartbeat_) heartbeat_->continue_from(*previous.heartbeat_);
  }
  for (RunningLoop& loop : loops_) {
    const LoopConfig& c = loop.config;
    // The counters go with the name: a loop whose plant changed still runs the same pump.
    const auto same_name =
        std::find_if(previous.loops_.begin(), previous.loops_.end(),
                     [&c](const RunningLoop& o) { return o.config.params.name == c.params.name; });
    const auto old = std::find_if(previous.loops_.begin(), previous.loops_.end(),
                                  [&c](const RunningLoop& o) { return same_plant(o.config, c); });
    if (same_name != previous.loops_.end()) {
      RunCounters kept = same_name->logic.counters();
      if (old == previous.loops_.end()) kept.forget_commissioning();
      loop.logic.restore_counters(kept);
      // The floats are the loop's: what was named of them stays latched, and what the bus was
      // told stays known, so that a clearing is sent.
      loop.logic.carry_diagnosis(same_name->logic);
      loop.schedule.diagnosis_sent = same_name->schedule.diagnosis_sent;
    }
    if (old == previous.loops_.end()) {
      loop.logic.start(t);
      if (same_name != previous.loops_.end()) {
        loop.logic.restore_pump_counters(same_name->logic.pump_states());
      }
      restart_schedule(loop, t);
      log_.push_back({c.params.name, "", "new or changed plant: learning from scratch", false});
      continue;
    }
    if (old->config == c) {
      continue_as(loop, *old);
      continue;
    }
    const auto& model = old->logic.learned_model();
    if (model) {
      loop.logic.start_warm(t, *model);
      loop.logic.restore_pumps(old->logic.pump_states());
      // The switches are where they were a moment ago: without them the loop would sit at
      // its safe output until the next switch frame.
      loop.switches = old->switches;
      feed_switches(loop, t);
      loop.learned = old->learned;
      log_.push_back(
          {c.params.name, "", "settings changed: starting from what was learned", false});
    } else {
      loop.logic.start(t);
      loop.logic.restore_pump_counters(old->logic.pump_states());
    }
    restart_schedule(loop, t);
  }
  for (ManagedNode& node : nodes_) take_over_node(node, previous, t);
  publish(t);
}

void LoopSet::continue_as(RunningLoop& loop, const RunningLoop& old) {
  // The frames and the node are this set's.
  const std::vector<std::size_t> pump_frames = loop.pump_frames;
  const std::optional<std::size_t> run_enable_frame = loop.run_enable_frame;
  const std::optional<std::size_t> node = loop.node;
  const std::vector<std::optional<std::size_t>> pump_nodes = loop.pump_nodes;
  loop = old;
  loop.pump_frames = pump_frames;
  loop.run_enable_frame = run_enable_frame;
  loop.node = node;
  loop.pump_nodes = pump_nodes;
}

void LoopSet::feed_switches(RunningLoop& loop, Seconds t) {
  const SwitchMemory& m = loop.switches;
  if (m.lower && m.upper) loop.logic.on_switches(t, {*m.lower, *m.upper}, m.floats);
}

bool LoopSet::take_switch_frame(RunningLoop& loop, Seconds t, const can::Frame& frame) {
  const LoopConfig& c = loop.config;
  const auto carries = [&](const std::optional<SwitchSignal>& s) {
    return s && s->signal.matches(frame);
  };
  const bool lower = c.lower.signal.matches(frame);
  const bool upper = c.upper.signal.matches(frame);
  const bool high = carries(c.high_alarm);
  const bool low = carries(c.low_alarm);
  const bool running = carries(c.running);
  const bool drive_fault = carries(c.drive_fault);
  const bool pump_faults = take_pump_faults(loop, t, frame);
  if (!lower && !upper && !high && !low && !running && !drive_fault) return pump_faults;
  bool valid = true;
  const auto take = [&](const SwitchSignal& signal, std::optional<bool>& memory) {
    const auto value = read_switch(signal, frame);
    valid = valid && value.has_value();
    if (value) memory = value;
  };
  if (lower) take(c.lower, loop.switches.lower);
  if (upper) take(c.upper, loop.switches.upper);
  if (high) take(*c.high_alarm, loop.switches.floats.high_wet);
  if (low) take(*c.low_alarm, loop.switches.floats.low_wet);
  if (running) take(*c.running, loop.switches.contacts.running);
  if (drive_fault) take(*c.drive_fault, loop.switches.contacts.fault);
  if (!valid) {
    ++rejected_;
    return true;
  }
  // A trip first: the switches of the same frame find the pump stopped.
  if (running || drive_fault) loop.logic.on_drive(t, loop.switches.contacts);
  if (lower || upper || high || low) feed_switches(loop, t);
  return true;
}

bool LoopSet::take_pump_faults(RunningLoop& loop, Seconds t, const can::Frame& frame) {
  bool carried = false;
  for (std::size_t p = 0; p < loop.config.pumps.size(); ++p) {
    const auto& contact = loop.config.pumps[p].fault;
    if (!contact || !contact->signal.matches(frame)) continue;
    carried = true;
    const auto tripped = read_switch(*contact, frame);
    if (!tripped) {
      ++rejected_;
      continue;
    }
    loop.logic.on_pump_fault(t, p, *tripped);
  }
  return carried;
}

bool LoopSet::take_own_frame(RunningLoop& loop, Seconds t, const can::Frame& frame) {
  const auto second_controller_if = [&](const can::Signal& own, std::string_view name) {
    if (!own.matches(frame)) return false;
    std::array<char, 64> what{};
    const int n = std::snprintf(what.data(), what.size(), "this loop's %.*s (0x%X)",
                                static_cast<int>(name.size()), name.data(), own.id);
    loop.logic.on_second_controller(t, n > 0 ? std::string(what.data()) : std::string(name));
    return true;
  };
  const bool pump = second_controller_if(loop.config.pump, protocol::kPumpSetpoint.name);
  const bool status = second_controller_if(loop.own_status, protocol::kAbcdStatus.name);
  const bool run_enable =
      !pump && loop.config.run_enable && second_controller_if(*loop.config.run_enable, "RunEnable");
  return pump || status || run_enable;
}

bool LoopSet::take_command_frame(RunningLoop& loop, Seconds t, const can::Frame& frame) {
  const can::Signal& command = loop.command;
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

bool LoopSet::take_node_frame(ManagedNode& node, Seconds t, const can::Frame& frame) {
  if (!node.manager.on_frame(t, frame)) return false;
  const canopen::NodeId n = node.manager.config().node;
  // A node whose inputs come on change only says by its heartbeat that they have not
  // changed: the switches it sent last still hold.
  if (node.inputs_on_change_only && frame.id == canopen::heartbeat_id(n) && frame.length >= 1 &&
      (frame.data[0] & 0x7FU) == static_cast<std::uint8_t>(canopen::NmtState::kOperational)) {
    for (const std::size_t i : node.loops) {
      feed_switches(loops_[i], t);
    }
  }
  drain(node, t);
  return true;
}

void LoopSet::drain(ManagedNode& node, Seconds t) {
  for (const can::Frame& frame : node.manager.take_outgoing()) outgoing_.push_back(frame);
  for (const canopen::NodeEvent& event : node.manager.take_events()) apply(node, t, event);
}

// The duty pump's error value refused on `node` at `channel`: written again after a while.
void LoopSet::retry_error_value(const ManagedNode& node, Seconds t, unsigned channel) {
  for (RunningLoop& loop : loops_) {
    const auto at = duty_error_value_at(loop);
    if (!at || &nodes_[at->node] != &node || at->channel != channel) continue;
    loop.fault_value.reset();
    loop.next_fault_value = t + kFaultValueInterval;
  }
}

void LoopSet::on_object_refused(ManagedNode& node, Seconds t, const canopen::NodeEvent& event) {
  if (event.index >= canopen::object::kTpdoCommunication &&
      event.index < canopen::object::kTpdoMapping &&
      event.subindex == canopen::object::kPdoEventTimer) {
    node.inputs_on_change_only = true;
    log_.push_back({"", "",
                    label(node) + ": its inputs come on change only; its heartbeat is taken as the "
                                  "sign that they have not changed",
                    true});
  }
  // safe_output: learned's update, refused or unanswered while running: tried again.
  if (event.index == canopen::object::kAnalogOutputErrorValue &&
      node.manager.state() == canopen::NodeState::kOperational) {
    retry_error_value(node, t, event.subindex);
  }
  const bool could_fail_safe = fails_safe(node);
  if (event.index >= canopen::object::kRpdoCommunication &&
      event.index < canopen::object::kRpdoMapping &&
      event.subindex == canopen::object::kPdoEventTimer) {
    node.deadline_refused = true;
  }
  if (event.index == canopen::object::kConsumerHeartbeat) node.consumer_refused = true;
  if (event.index == canopen::object::kGuardTime ||
      event.index == canopen::object::kLifeTimeFactor) {
    node.guarding_refused = true;
  }
  if (could_fail_safe && !fails_safe(node)) {
    log_.push_back({"", "", label(node) + ": " + kNoFailSafe, true});
  }
}

can::Frame LoopSet::inputs_frame(const ManagedNode& node, const canopen::NodeEvent& event) {
  // As if the node had sent them in its TPDO: its first one may have gone out before abcd
  // listened. In the TPDO and at the place the module's EDS gives, or CiA 401's TPDO1.
  const auto& module = node.settings.module;
  can::Frame inputs;
  inputs.id = module ? module->tpdo_id : canopen::kTpdo1Base + node.manager.config().node;
  const std::size_t byte = module ? module->inputs_bit / 8 : 0;
  inputs.length = static_cast<std::uint8_t>(byte + 1);
  inputs.data.at(byte) = event.inputs.value_or(0);
  return inputs;
}

void LoopSet::apply_to_pumps(ManagedNode& node, Seconds t, const canopen::NodeEvent& event) {
  using Kind = canopen::NodeEvent::Kind;
  const auto each_pump = [&](bool failed, std::string_view cause, bool latch = true) {
    for (const StationPump& on : node.pumps) {
      loops_[on.loop].logic.on_pump_module(t, on.pump, failed, cause, latch);
    }
  };
  switch (event.kind) {
    case Kind::kStateChanged:
    case Kind::kNotAnswering:
    case Kind::kHeartbeatLost:
    case Kind::kIdentityMismatch: {
      const bool now = usable(node);
      // Booting for the first time is not failing, nor falling silent while abcd's own bus
      // is gone: a module gone, rebooted, refused or stopped after it was up, or one that
      // does not answer its boot or is another, is.
      const bool refused = (event.kind == Kind::kNotAnswering && !bus_problem_) ||
                           event.kind == Kind::kIdentityMismatch;
      const bool never_up = event.kind == Kind::kNotAnswering && !node.ever_usable;
      if (now || refused || (node.was_usable && !bus_problem_)) {
        each_pump(!now, event.message, !never_up);
      }
      node.was_usable = now && !bus_problem_;
      node.ever_usable = node.ever_usable || node.was_usable;
      break;
    }
    case Kind::kInputsRead: {
      const can::Frame inputs = inputs_frame(node, event);
      for (const StationPump& on : node.pumps) (void)take_pump_faults(loops_[on.loop], t, inputs);
      break;
    }
    case Kind::kEmcy:
      // The module's own error (its outputs, supply, hardware), not CiA 301's monitoring
      // (0x8xxx: abcd's frames late or lost, which its absence explains) nor a reset.
      if (event.emcy && event.emcy->error_code >= 0x1000U &&
          (event.emcy->error_code & 0xF000U) != 0x8000U) {
        each_pump(true, event.message);
      } else if (event.emcy && event.emcy->is_reset() && event.emcy->error_register == 0 &&
                 usable(node)) {
        each_pump(false, event.message);  // no error left: clear-fault may bring it back
      }
      break;
    case Kind::kBootDone:
    case Kind::kObjectRefused:
    case Kind::kMalformed:
    case Kind::kInputsUnread:
    case Kind::kHeartbeatBack:
    case Kind::kObjectWritten:
      break;
  }
}

void LoopSet::apply(ManagedNode& node, Seconds t, const canopen::NodeEvent& event) {
  using Kind = canopen::NodeEvent::Kind;
  log_.push_back({"", "", event.message, event.warning});
  if (!node.pumps.empty()) apply_to_pumps(node, t, event);
  const auto each_loop = [&](const auto& action) {
    for (const std::size_t i : node.loops) action(loops_[i]);
  };
  switch (event.kind) {
    case Kind::kStateChanged:
    case Kind::kNotAnswering:
    case Kind::kHeartbeatLost:
    case Kind::kIdentityMismatch: {
      // A boot starts from the node's defaults: whether its event timer is refused is found
      // out again.
      if (node.manager.state() == canopen::NodeState::kConfiguring) {
        node.inputs_on_change_only = without_event_timer(node);
        node.deadline_refused = false;
        node.consumer_refused = false;
        node.guarding_refused = false;
      }
      const bool operational = usable(node);
      each_loop([&](RunningLoop& loop) { loop.logic.on_node(t, operational, event.message); });
      break;
    }
    case Kind::kBootDone:
      // Configured after a boot-up or a reset: the errors it reported before are gone.
      each_loop([&](RunningLoop& loop) {
        loop.logic.on_node_error(t, false, label(node) + ": configured again");
      });
      break;
    case Kind::kObjectRefused:
      on_object_refused(node, t, event);
      break;
    case Kind::kInputsRead: {
      const can::Frame inputs = inputs_frame(node, event);
      each_loop([&](RunningLoop& loop) { (void)take_switch_frame(loop, t, inputs); });
      break;
    }
    case Kind::kEmcy:
      if (event.emcy) {
        // An error reset with a non-zero error register: other errors remain.
        const bool reset = event.emcy->is_reset() && event.emcy->error_register == 0;
        std::string cause = event.message;
        if (event.emcy->error_code == canopen::emcy::kRpdoTimeout) {
          cause += ": abcd's pump frames reached the node later than its RPDO deadline";
          log_.push_back({"", "", cause, true});
        }
        each_loop([&](RunningLoop& loop) { loop.logic.on_node_error(t, !reset, cause); });
      }
      break;
    case Kind::kMalformed:
      ++rejected_;
      break;
    case Kind::kInputsUnread:
    case Kind::kHeartbeatBack:
    case Kind::kObjectWritten:
      break;
  }
}

void LoopSet::on_frame(Seconds t, const can::Frame& frame) {
  flush_reports();
  bool matched = false;
  for (ManagedNode& node : nodes_) matched = take_node_frame(node, t, frame) || matched;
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
  flush_reports();
  const bool problem = error.bus_off || error.error_passive;
  if (error.restarted || problem) {
    bus_problem_ = problem;
    forget_usable_pump_modules();
    for (RunningLoop& loop : loops_) loop.logic.on_bus_problem(t, problem);
  }
  if (error.restarted) read_inputs_again(t);
  publish(t);
}

void LoopSet::on_drops(Seconds t) {
  flush_reports();
  for (RunningLoop& loop : loops_) loop.logic.on_measurement_gap(t);
  log_.push_back({"", "", "the kernel dropped frames: the current half-cycles are not used", true});
}

void LoopSet::on_interface(Seconds t, bool up) {
  flush_reports();
  bus_problem_ = !up;
  forget_usable_pump_modules();
  for (RunningLoop& loop : loops_) loop.logic.on_bus_problem(t, !up);
  if (up) read_inputs_again(t);
  publish(t);
}

void LoopSet::forget_usable_pump_modules() {
  // What the bus problem hides is abcd's, not the modules': they are judged again from what
  // they are once it is over (a module the outage was too short to lose is still up).
  for (ManagedNode& node : nodes_) node.was_usable = !bus_problem_ && usable(node);
}

void LoopSet::read_inputs_again(Seconds t) {
  for (ManagedNode& node : nodes_) {
    if (node.manager.read_inputs_again(t)) drain(node, t);
  }
}

void LoopSet::on_tick(Seconds t) {
  flush_reports();
  // Every loop, whether or not it asked: switch timeouts are checked at every tick.
  for (RunningLoop& loop : loops_) loop.logic.on_tick(t);
  if (heartbeat_) {
    if (const auto beat = heartbeat_->on_tick(t)) outgoing_.push_back(*beat);
  }
  for (ManagedNode& node : nodes_) {
    if (node.manager.next_wakeup() <= t) {
      node.manager.on_tick(t);
      drain(node, t);
    }
  }
  publish(t);
}

void LoopSet::publish(Seconds t) {
  // An event's reports are never overwritten by the next publish(): start() and take_over()
  // come here without an event handler's flush first.
  flush_reports();
  for (RunningLoop& loop : loops_) {
    schedule_setpoint(loop, t);
    update_fault_value(loop, t);
  }
  queue_pump_frames(t);
  reports_pending_at_ = t;
}

void LoopSet::flush_reports() {
  if (!reports_pending_at_) return;
  const Seconds t = *reports_pending_at_;
  reports_pending_at_.reset();
  for (RunningLoop& loop : loops_) queue_reports(loop, t);
}

void LoopSet::queue_pump_frames(Seconds t) {
  for (PumpFrame& pump : pump_frames_) {
    if (!pump.due) continue;
    outgoing_.push_back(pump_frame(pump, false));
    pump.due = false;
    // The frame carries every loop's value: each loop's repetition starts again with it.
    for (const PumpOutput& output : pump.outputs) {
      RunningLoop& loop = loops_[output.loop];
      loop.schedule.next_setpoint = t + loop.config.setpoint_period;
    }
  }
}

can::Frame LoopSet::pump_frame(const PumpFrame& pump, bool safe) const {
  can::Frame f = pump.frame;
  f.data.fill(0);
  for (const PumpOutput& output : pump.outputs) {
    const RunningLoop& loop = loops_[output.loop];
    const auto& sent = loop.schedule.pump_sent;
    const double value = safe                        ? loop.logic.safe_pump_output(output.pump)
                         : output.pump < sent.size() ? sent[output.pump]
                                                     : loop.config.params.actuator.min;
    // The signal's range is the actuator's: encode clamps again, whatever the loop said.
    can::encode(loop.config.pump_signal(output.pump), value, f.payload());
  }
  // The run-enable follows the output the same frames give the pump.
  for (const std::size_t i : pump.run_enables) {
    const RunningLoop& loop = loops_[i];
    const double output = safe ? loop.logic.safe_output() : loop.schedule.setpoint_sent;
    can::encode(*loop.config.run_enable, pump_on(output, loop.config.params.actuator) ? 1.0 : 0.0,
                f.payload());
  }
  return f;
}

void LoopSet::schedule_setpoint(RunningLoop& loop, Seconds t) {
  if (!same_model(loop.logic.learned_model(), loop.learned.current)) {
    loop.learned.current = loop.logic.learned_model();
    loop.learned.current_since = t;
    loop.learned.learned_since =
        loop.learned.current ? std::optional<Seconds>(t) : std::optional<Seconds>();
  }
  SendSchedule& schedule = loop.schedule;
  const double u = loop.logic.output();
  bool changed = u != schedule.setpoint_sent;
  schedule.pump_sent.resize(loop.pump_frames.size(), -1.0);
  for (std::size_t p = 0; p < loop.pump_frames.size(); ++p) {
    const double share = loop.logic.pump_output(p);
    changed = changed || share != schedule.pump_sent[p];
    schedule.pump_sent[p] = share;
  }
  if (changed || t >= schedule.next_setpoint) {
    for (const std::size_t frame : loop.pump_frames) pump_frames_[frame].due = true;
    if (loop.run_enable_frame) pump_frames_[*loop.run_enable_frame].due = true;
    schedule.setpoint_sent = u;
  }
}

std::size_t LoopSet::duty_of(const RunningLoop& loop) {
  const control::PumpStation* station = loop.logic.station();
  return station != nullptr ? station->duty_pump() : 0;
}

std::optional<std::int32_t> LoopSet::wanted_fault_value(const RunningLoop& loop) {
  if (!loop.config.params.safe_output_learned || !loop.node) return std::nullopt;
  return raw_output(loop.config.pump_signal(duty_of(loop)), loop.logic.safe_output());
}

// A station's error values follow its duty: when abcd is gone the duty pump holds the safe
// output and the others stand still, whichever pump has the duty now.
void LoopSet::update_station_fault_values(RunningLoop& loop, Seconds t) {
  const std::size_t duty = duty_of(loop);
  if (!loop.node || loop.config.pumps.empty() || duty == loop.fault_duty) return;
  const auto& module = loop.config.canopen->module;
  const canopen::Cia401Objects objects = module ? module->objects : canopen::Cia401Objects{};
  const std::size_t before = loop.fault_duty;
  loop.fault_duty = duty;
  loop.fault_value = wanted_fault_value(loop);
  for (const auto& [pump, value] : {std::pair{before, loop.config.params.actuator.min},
                                    std::pair{duty, loop.logic.safe_output()}}) {
    const PumpWiring& wiring = loop.config.pumps[pump];
    if (wiring.analog_output == 0 || !loop.pump_nodes[pump]) continue;
    ManagedNode& node = nodes_[*loop.pump_nodes[pump]];
    (void)node.manager.update_object(
        t, canopen::analog_error_value(static_cast<std::uint8_t>(wiring.analog_output),
                                       raw_output(wiring.output, value), objects));
    drain(node, t);
  }
}

std::optional<LoopSet::ErrorValuePlace> LoopSet::duty_error_value_at(const RunningLoop& loop) {
  const std::size_t duty = duty_of(loop);
  const bool single = loop.config.pumps.empty();
  const std::optional<std::size_t> on = single ? loop.node : loop.pump_nodes.at(duty);
  if (!on) return std::nullopt;
  return ErrorValuePlace{
      *on, single ? loop.config.canopen->analog_output : loop.config.pumps[duty].analog_output};
}

void LoopSet::update_fault_value(RunningLoop& loop, Seconds t) {
  update_station_fault_values(loop, t);
  const std::optional<std::int32_t> wanted = wanted_fault_value(loop);
  if (!wanted || wanted == loop.fault_value || t < loop.next_fault_value) return;
  const auto at = duty_error_value_at(loop);
  if (!at) return;
  ManagedNode& node = nodes_[at->node];
  const auto channel = static_cast<std::uint8_t>(at->channel);
  const auto& module = loop.config.canopen->module;
  const canopen::Cia401Objects objects = module ? module->objects : canopen::Cia401Objects{};
  if (node.manager.update_object(t, canopen::analog_error_value(channel, *wanted, objects))) {
    loop.next_fault_value = t + kFaultValueInterval;
  }
  loop.fault_value = wanted;
  drain(node, t);
}

void LoopSet::queue_reports(RunningLoop& loop, Seconds t) {
  const LoopConfig& c = loop.config;
  SendSchedule& schedule = loop.schedule;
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
    outgoing_.push_back(counters_frame(loop, t));
    outgoing_.push_back(flows_frame(loop));
    ++schedule.counters_sent;
    schedule.phase_sent = s.phase;
    schedule.next_status = t + c.status_period;
    schedule.alarms_sent.reset();  // AbcdAlarm goes with every AbcdStatus
    schedule.drive_sent.reset();
  }
  const bool unsupervised = loop.node && !fails_safe(nodes_[*loop.node]);
  const auto alarms =
      static_cast<std::uint8_t>(s.alarms | (unsupervised ? alarm::kNoFailSafe : 0U));
  const bool has_alarms = c.high_alarm || c.low_alarm || unsupervised ||
                          c.params.no_progress.action == NoProgressAction::kStop ||
                          c.params.drive.any();
  // Any loop reports a named float diagnosis, and once more that it was cleared.
  const bool diagnosed = s.diagnosis != 0 || schedule.diagnosis_sent != 0;
  if ((has_alarms || diagnosed) &&
      (schedule.alarms_sent != alarms || schedule.diagnosis_sent != s.diagnosis ||
       schedule.drive_sent != s.drive)) {
    can::Frame f;
    f.id = frames::kAlarmBase + c.index;
    f.extended = true;
    f.length = protocol::kAbcdAlarm.length;
    can::encode(frames::alarms(c.index), alarms, f.payload());
    can::encode(frames::diagnosis(c.index), s.diagnosis, f.payload());
    can::encode(frames::drive(c.index), s.drive, f.payload());
    outgoing_.push_back(f);
    schedule.alarms_sent = alarms;
    schedule.drive_sent = s.drive;
    schedule.diagnosis_sent = s.diagnosis;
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
  for (const ManagedNode& node : nodes_) next = std::min(next, node.manager.next_wakeup());
  if (heartbeat_) next = std::min(next, heartbeat_->next_wakeup());
  for (const RunningLoop& loop : loops_) {
    const std::optional<std::int32_t> wanted = wanted_fault_value(loop);
    if (wanted && wanted != loop.fault_value) next = std::min(next, loop.next_fault_value);
  }
  return next;
}

void LoopSet::take_outgoing(std::vector<can::Frame>& into) {
  flush_reports();
  take_outgoing_before_reports(into);
}

const std::vector<can::Frame>& LoopSet::outgoing() {
  flush_reports();
  return outgoing_;
}

std::vector<LogEvent> LoopSet::take_log() {
  flush_reports();
  return std::exchange(log_, {});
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

can::Frame LoopSet::counters_frame(const RunningLoop& loop, Seconds t) {
  const unsigned index = loop.config.index;
  const std::uint8_t page =
      frames::counters_page_at(loop.schedule.counters_sent, loop.config.pumps.size());
  const RunCounters& c = loop.logic.counters();
  const can::Signal value_signal = frames::counters_value(index, page);
  double seconds = 0.0;
  double value = 0.0;
  switch (page) {
    case frames::page::kPump:
      seconds = c.pump_run;
      value = static_cast<double>(c.pump_starts);
      break;
    case frames::page::kEnergy: {
      seconds = c.full_speed_equivalent;
      const auto& model = loop.logic.learned_model();
      value = model && !model->integrating() ? model->time_constant : value_signal.max;  // none
      break;
    }
    case frames::page::kLearning:
      seconds = loop.learned.learned_since ? t - *loop.learned.learned_since
                                           : frames::counters_seconds(index).max;
      value = static_cast<double>(c.starts_refused);
      break;
    default:
      if (page < frames::page::kStationPumpBase) {
        seconds = c.in_phase[page - frames::page::kPhaseBase];
      } else if (page >= frames::page::kStationPumpEnergyBase) {
        seconds = loop.logic.station()
                      ->pumps()
                      .at(page - frames::page::kStationPumpEnergyBase)
                      .full_speed_equivalent;
      }
      break;
  }
  can::Frame f;
  f.id = frames::kCountersBase + index;
  f.extended = true;
  f.length = 8;
  can::encode(frames::counters_page(index), page, f.payload());
  if (page >= frames::page::kStationPumpBase && page < frames::page::kStationPumpEnergyBase) {
    const std::size_t pump = page - frames::page::kStationPumpBase;
    const control::PumpStation& station = *loop.logic.station();
    const control::PumpRecord& record = station.pumps().at(pump);
    seconds = record.run_time;
    value = static_cast<double>(record.starts);
    namespace field = protocol::counters;
    for (const auto& [bit, on] : {std::pair{field::kPumpDuty, station.duty_pump() == pump},
                                  std::pair{field::kPumpAssist, station.assist_pump() == pump},
                                  std::pair{field::kPumpFaulted, record.faulted}}) {
      can::encode(frames::counters_pump_bit(index, bit), on ? 1.0 : 0.0, f.payload());
    }
  }
  // Whole seconds, rounded down: a counter never shows more than was counted.
  can::encode(frames::counters_seconds(index), std::floor(seconds), f.payload());
  can::encode(value_signal, value, f.payload());
  return f;
}

namespace {

// The flags of AbcdFlows for a loop.
std::uint8_t flow_flags(const Loop& logic) {
  const LoopParams& p = logic.params();
  const control::FlowMonitor& flows = logic.flows();
  namespace flag = protocol::flow_flag;
  std::uint8_t bits = 0;
  if (flows.flows()) bits |= flag::kEstimated;
  if (!(p.band_volume > 0.0)) bits |= flag::kBandVolumes;
  if (flows.capacity_change() == control::CapacityChange::kLow) bits |= flag::kCapacityLow;
  if (flows.capacity_change() == control::CapacityChange::kHigh) bits |= flag::kCapacityHigh;
  if (!(p.pump_power_kW > 0.0)) bits |= flag::kNoEnergy;
  if (logic.limits().outside())
    bits |= logic.heading_to_spill() ? flag::kTowardSpill : flag::kTowardDry;
  if (logic.limits().not_recovering()) bits |= flag::kNotRecovering;
  return bits;
}

// The two figures of an AbcdFlows page; a field's maximum says "not known".
std::pair<double, double> flow_figures(const Loop& logic, std::uint8_t page,
                                       const std::pair<protocol::Field, protocol::Field>& fields) {
  const LoopParams& p = logic.params();
  const control::FlowMonitor& monitor = logic.flows();
  const double volume = p.band_volume > 0.0 ? p.band_volume : 1.0;  // m³ per band
  const double per_hour = 3600.0 * volume;
  const auto& flows = monitor.flows();
  switch (page) {
    case frames::flow_page::kCapacity: {
      const auto gain = monitor.gain();
      const auto& commissioned = monitor.commissioned_gain();
      return {flows ? *monitor.capacity() * per_hour : 0.0,
              gain && commissioned ? *gain / *commissioned : fields.second.max};
    }
    case frames::flow_page::kLimit: {
      const auto to_limit = logic.limits().time_to_limit();
      const auto depth = logic.limits().depth();
      return {to_limit ? std::floor(*to_limit) : fields.first.max,
              depth && p.band_height > 0.0 ? *depth * p.band_height : fields.second.max};
    }
    case frames::flow_page::kVolume: {
      const double pumped = monitor.pumped_bands() * volume;
      const double kWh = p.pump_power_kW * logic.counters().full_speed_equivalent / 3600.0;
      return {pumped, p.pump_power_kW > 0.0 && pumped > 0.0 ? kWh / pumped : fields.second.max};
    }
    default:
      if (!flows) return {0.0, 0.0};
      return {flows->external_flow() * per_hour, flows->pump_flow(logic.output()) * per_hour};
  }
}

}  // namespace

can::Frame LoopSet::flows_frame(const RunningLoop& loop) {
  const unsigned index = loop.config.index;
  const auto page = static_cast<std::uint8_t>(loop.schedule.counters_sent % frames::kFlowPages);
  const auto fields = frames::flow_page_fields(page);
  const auto [first, second] = flow_figures(loop.logic, page, fields);
  can::Frame f;
  f.id = frames::kFlowsBase + index;
  f.extended = true;
  f.length = 8;
  can::encode(frames::flows(index, protocol::flows::kPage), page, f.payload());
  can::encode(frames::flows(index, protocol::flows::kFlags), flow_flags(loop.logic), f.payload());
  can::encode(frames::flows(index, fields.first), first, f.payload());
  can::encode(frames::flows(index, fields.second), second, f.payload());
  return f;
}

std::vector<can::Frame> LoopSet::safe_frames() const {
  std::vector<can::Frame> out;
  out.reserve(pump_frames_.size());
  for (const PumpFrame& pump : pump_frames_) out.push_back(pump_frame(pump, true));
  return out;
}

void LoopSet::write_status_line(std::string& line) const {
  line.clear();
  for (const RunningLoop& loop : loops_) {
    if (!line.empty()) line += "; ";
    loop.logic.append_summary(line);
    if (loop.node) {
      const canopen::NodeManager& node = nodes_[*loop.node].manager;
      line += " [node ";
      std::array<char, 4> number{};
      const int n = std::snprintf(number.data(), number.size(), "%u", node.config().node);
      if (n > 0) line.append(number.data(), static_cast<std::size_t>(n));
      line += ' ';
      line += to_string(node.state());
      if (!fails_safe(nodes_[*loop.node])) line += ", no fail-safe";
      line += ']';
    }
  }
  if (bus_problem_) line += " [bus problem]";
}

}  // namespace abcd::daemon
