#include "abcd/sim/emulator.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace abcd::sim {
namespace {

using can::layout::PlantFault;

// An analog output's raw steps per actuator unit (0.001 V per step, as PumpSetpoint): a
// division, so that whole millivolts give exact values.
constexpr double kStepsPerUnit = 1000.0;
constexpr std::uint16_t kTpdo1Communication = 0x1800;
constexpr std::uint8_t kCobIdSub = 1;
constexpr std::uint32_t kCobIdMask = 0x7FF;

can::Frame frame_for(const can::Signal& signal, std::uint8_t length) {
  can::Frame frame;
  frame.id = signal.id;
  frame.extended = signal.extended;
  frame.length = length;
  return frame;
}

EmulatorOptions validated(EmulatorOptions options) {
  can::layout::validate_node_id(options.node_id);
  if (options.analog_output < 1 || options.analog_output > canopen::kAnalogOutputs) {
    throw std::invalid_argument("analog output " + std::to_string(options.analog_output) +
                                " is not in 1.." + std::to_string(canopen::kAnalogOutputs));
  }
  if (!(options.speed > 0.0)) throw std::invalid_argument("emulator speed must be positive");
  if (options.level_frame && !(options.level_period > 0.0)) {
    throw std::invalid_argument("emulator level period must be positive");
  }
  return options;
}

canopen::Cia401Options device_options(const EmulatorOptions& options) {
  canopen::Cia401Options device;
  device.node_id = static_cast<canopen::NodeId>(options.node_id);
  return device;
}

}  // namespace

PlantEmulator::PlantEmulator(Scenario scenario, EmulatorOptions options)
    : scenario_(std::move(scenario)),
      options_(validated(options)),
      plant_(scenario_.plant.make()),
      switches_(scenario_.make_switches()),
      meter_(scenario_.power, scenario_.actuator.min),
      device_(device_options(options_)),
      lower_(can::layout::lower_switch(options_.node_id)),
      level_signal_(can::layout::plant_level(options_.node_id)),
      fault_signal_(can::layout::plant_fault(options_.node_id)),
      fault_duration_(can::layout::plant_fault_duration(options_.node_id)),
      input_(scenario_.actuator.min) {}

void PlantEmulator::start(Seconds t) {
  start_ = t;
  now_ = t;
  plant_->set_level(scenario_.plant.initial_level);
  switches_.reset(plant_->level());
  // The inputs are wired before the power comes: the module boots with them.
  sync_inputs();
  device_.power_on(bus_time(t));
  collect_device_frames();
  sync_output();
  next_level_ = options_.level_frame ? t : kNever;
  level_frames_ = 0;
  on_timer(t);
}

SwitchState PlantEmulator::reported() const {
  if (fault_ == PlantFault::kImpossibleSwitches) return {false, true};
  return switches_.reported();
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
  due.device_at = plant_time(device_.next_wakeup());
  return due;
}

void PlantEmulator::advance_to(Seconds t) {
  for (;;) {
    const Due due = next_due();
    const Seconds next = std::min({due.crossing_at, due.bounce_at, due.event_at, due.device_at});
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
    if (due.device_at <= next) {
      // The module's own instant, not its image in plant time: that may round below it.
      device_.on_timer(device_.next_wakeup());
      collect_device_frames();
      sync_output();
    }
    if (reported() != before) {
      sync_inputs();
      notify();
    }
  }
}

void PlantEmulator::on_frame(Seconds t, const can::Frame& frame) {
  advance_to(std::max(t, now_));
  if (fault_signal_.matches(frame)) {
    on_command(frame);
    return;
  }
  device_.on_frame(bus_time(now_), frame);
  collect_device_frames();
  sync_output();
}

void PlantEmulator::on_command(const can::Frame& frame) {
  const auto code = can::decode(fault_signal_, frame.payload());
  if (!code || *code > fault_signal_.max) {
    ++rejected_;
    return;
  }
  fault_ = static_cast<PlantFault>(static_cast<int>(*code));
  switch (fault_) {
    case PlantFault::kGarbage:
      emit_garbage();
      fault_ = PlantFault::kNone;
      break;
    case PlantFault::kSilentFor:
      silent_until_ = now_ + can::decode(fault_duration_, frame.payload()).value_or(0.0);
      fault_ = PlantFault::kNone;
      break;
    case PlantFault::kReboot:
      fault_ = PlantFault::kNone;
      power_blip(now_);
      break;
    default:
      break;
  }
  sync_inputs();  // an impossible combination shows at once, and so does its end
  notify();
}

void PlantEmulator::power_blip(Seconds t) {
  advance_to(std::max(t, now_));
  device_.power_on(bus_time(now_));
  collect_device_frames();
  sync_output();
}

void PlantEmulator::on_timer(Seconds t) {
  advance_to(std::max(t, now_));
  if (now_ >= next_level_) {
    if (!silent() && fault_ != PlantFault::kStopSending) emit_level();
    notify();  // one log row per PlantLevel: each frame has its logged value
    // The next multiple of the period after now, so that a late wake-up does not burst. An
    // integer count: a computed multiple can round back onto now.
    while (next_level_ <= now_) {
      next_level_ = start_ + static_cast<double>(++level_frames_) * options_.level_period;
    }
  }
}

Seconds PlantEmulator::next_wakeup() const {
  const Due due = next_due();
  return std::min({next_level_, due.crossing_at, due.bounce_at, due.event_at, due.device_at});
}

std::vector<can::Frame> PlantEmulator::take_outgoing() {
  return std::exchange(outgoing_, {});
}

void PlantEmulator::sync_inputs() {
  const SwitchState s = reported();
  std::uint8_t inputs = 0;
  if (s.lower) inputs |= canopen::cia401_input::kLowerSwitch;
  if (s.upper) inputs |= canopen::cia401_input::kUpperSwitch;
  device_.set_digital_inputs(bus_time(now_), inputs);
  collect_device_frames();
}

void PlantEmulator::sync_output() {
  const double raw = device_.analog_output(options_.analog_output - 1);
  const double u = scenario_.actuator.clamp(raw / kStepsPerUnit);
  if (u == input_) return;
  meter_.on_output(input_, u);
  input_ = u;
  notify();
}

void PlantEmulator::collect_device_frames() {
  if (!device_.powered()) return;  // silent, and without a dictionary yet
  const auto tpdo1 = static_cast<std::uint32_t>(
      device_.dictionary().value(kTpdo1Communication, kCobIdSub) & kCobIdMask);
  for (const auto& frame : device_.take_outgoing()) {
    if (silent()) continue;
    if (fault_ == PlantFault::kStopSending && !frame.extended && frame.id == tpdo1) continue;
    outgoing_.push_back(frame);
  }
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
