#include "abcd/sim/emulator.hpp"

#include <algorithm>
#include <cmath>

namespace abcd::sim {
namespace {

using can::layout::PlantFault;

can::Frame frame_for(const can::Signal& signal, std::uint8_t length) {
  can::Frame frame;
  frame.id = signal.id;
  frame.extended = signal.extended;
  frame.length = length;
  return frame;
}

}  // namespace

PlantEmulator::PlantEmulator(Scenario scenario, EmulatorOptions options)
    : scenario_(std::move(scenario)),
      options_(options),
      plant_(scenario_.plant.make()),
      switches_(scenario_.make_switches()),
      meter_(scenario_.power, scenario_.actuator.min),
      lower_(can::layout::lower_switch(options.node_id)),
      upper_(can::layout::upper_switch(options.node_id)),
      setpoint_(can::layout::pump_setpoint(options.node_id)),
      level_signal_(can::layout::plant_level(options.node_id)),
      fault_signal_(can::layout::plant_fault(options.node_id)),
      fault_duration_(can::layout::plant_fault_duration(options.node_id)),
      input_(scenario_.actuator.min) {
  if (!(options_.cycle > 0.0)) throw std::invalid_argument("emulator cycle must be positive");
}

void PlantEmulator::start(Seconds t) {
  start_ = t;
  now_ = t;
  plant_->set_level(scenario_.plant.initial_level);
  switches_.reset(plant_->level());
  next_cycle_ = t;
  cycles_ = 0;
  on_timer(t);
}

SwitchState PlantEmulator::reported() const {
  if (fault_ == PlantFault::kImpossibleSwitches) return {false, true};
  return switches_.reported();
}

bool PlantEmulator::sending() const {
  return fault_ != PlantFault::kStopSending && now_ >= silent_until_;
}

PlantEmulator::Due PlantEmulator::next_due() const {
  Due due;
  for (int i = 0; i < 2; ++i) {
    const Seconds at = now_ + plant_->time_to_reach(switches_.next_toggle_level(i), input_);
    if (at < due.crossing_at) {
      due.crossing_at = at;
      due.crossing = i;
    }
  }
  due.bounce_at = switches_.next_bounce();
  due.event_at =
      next_event_ < scenario_.events.size() ? start_ + scenario_.events[next_event_].t : kNever;
  return due;
}

void PlantEmulator::advance_to(Seconds t) {
  for (;;) {
    const Due due = next_due();
    const Seconds next = std::min({due.crossing_at, due.bounce_at, due.event_at});
    // Absolute times round: what is due within a few ulps of t is due at t.
    const Seconds slack = 1e-12 * std::max(1.0, std::abs(t));
    if (next > t + slack) {
      meter_.add(std::max(0.0, t - now_), input_);
      plant_->advance(std::max(0.0, t - now_), input_);
      now_ = std::max(now_, t);
      return;
    }
    const Seconds step = std::max(0.0, next - now_);
    meter_.add(step, input_);
    plant_->advance(step, input_);
    now_ = std::max(now_, next);
    const SwitchState before = reported();
    if (due.crossing >= 0 && due.crossing_at <= next) {
      plant_->set_level(switches_.next_toggle_level(due.crossing));
      switches_.toggle(due.crossing, now_);
    }
    if (switches_.next_bounce() <= now_) switches_.apply_bounce(now_);
    while (next_event_ < scenario_.events.size() &&
           start_ + scenario_.events[next_event_].t <= now_) {
      for (const auto& [name, value] : scenario_.events[next_event_].parameters) {
        plant_->set_parameter(name, value);
      }
      ++next_event_;
    }
    if (reported() != before) {
      if (sending()) emit_switches();
      notify();
    }
  }
}

void PlantEmulator::on_frame(Seconds t, const can::Frame& frame) {
  advance_to(std::max(t, now_));
  if (setpoint_.matches(frame)) {
    const auto value = can::decode(setpoint_, frame.payload());
    if (!value) {
      ++rejected_;
      return;
    }
    const double u = scenario_.actuator.clamp(*value);
    if (u != input_) {
      meter_.on_output(input_, u);
      input_ = u;
      notify();
    }
    return;
  }
  if (fault_signal_.matches(frame)) {
    const auto code = can::decode(fault_signal_, frame.payload());
    if (!code || *code > 4.0) {
      ++rejected_;
      return;
    }
    fault_ = static_cast<PlantFault>(static_cast<int>(*code));
    if (fault_ == PlantFault::kGarbage) {
      emit_garbage();
      fault_ = PlantFault::kNone;
    } else if (fault_ == PlantFault::kSilentFor) {
      const auto seconds = can::decode(fault_duration_, frame.payload());
      silent_until_ = now_ + seconds.value_or(0.0);
      fault_ = PlantFault::kNone;
    }
    if (sending()) emit_switches();  // an impossible combination shows at once
    notify();
  }
}

void PlantEmulator::on_timer(Seconds t) {
  advance_to(std::max(t, now_));
  if (now_ >= next_cycle_) {
    if (sending()) {
      emit_switches();
      if (options_.level_frame) emit_level();
    }
    notify();  // one log row per cycle: each PlantLevel frame has its logged value
    // The next multiple of the cycle after now, so that a late wake-up does not burst. An
    // integer count: a computed multiple can round back onto now.
    while (next_cycle_ <= now_)
      next_cycle_ = start_ + static_cast<double>(++cycles_) * options_.cycle;
  }
}

Seconds PlantEmulator::next_wakeup() const {
  const Due due = next_due();
  Seconds next = std::min({next_cycle_, due.crossing_at, due.bounce_at, due.event_at});
  if (silent_until_ > now_) next = std::min(next, silent_until_);
  return next;
}

std::vector<can::Frame> PlantEmulator::take_outgoing() {
  return std::exchange(outgoing_, {});
}

void PlantEmulator::emit_switches() {
  can::Frame frame = frame_for(lower_, 1);
  const SwitchState s = reported();
  can::encode(lower_, s.lower ? 1.0 : 0.0, frame.payload());
  can::encode(upper_, s.upper ? 1.0 : 0.0, frame.payload());
  outgoing_.push_back(frame);
}

void PlantEmulator::emit_level() {
  can::Frame frame = frame_for(level_signal_, 4);
  can::encode(level_signal_, plant_->level(), frame.payload());
  outgoing_.push_back(frame);
}

void PlantEmulator::emit_garbage() {
  // What a broken node might put on the switch identifier: no data, too much, all ones,
  // a remote request, and random bytes.
  const auto next = [this] {
    garbage_seed_ ^= garbage_seed_ << 13;
    garbage_seed_ ^= garbage_seed_ >> 7;
    garbage_seed_ ^= garbage_seed_ << 17;
    return static_cast<std::uint8_t>(garbage_seed_);
  };
  can::Frame empty = frame_for(lower_, 0);
  outgoing_.push_back(empty);
  can::Frame ones = frame_for(lower_, 8);
  std::fill_n(ones.data.begin(), 8, std::uint8_t{0xFF});
  outgoing_.push_back(ones);
  can::Frame remote = frame_for(lower_, 1);
  remote.remote = true;
  outgoing_.push_back(remote);
  for (int i = 0; i < 4; ++i) {
    can::Frame random = frame_for(lower_, static_cast<std::uint8_t>(next() % 9));
    for (std::uint8_t b = 0; b < random.length; ++b) random.data[b] = next();
    outgoing_.push_back(random);
  }
}

void PlantEmulator::notify() {
  if (observer_) observer_({now_, plant_->level(), input_, reported(), meter_.energy_J()});
}

}  // namespace abcd::sim
