#include "abcd/sim/emulator.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

#include "abcd/protocol/frames.hpp"

namespace abcd::sim {
namespace {

using protocol::PlantFault;

// An analog output's raw steps per actuator unit (0.001 V per step, as PumpSetpoint): a
// division, so that whole millivolts give exact values.
constexpr double kStepsPerUnit = 1.0 / protocol::pump_setpoint::kSetpoint.factor;
static_assert(kStepsPerUnit == 1000.0);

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
  return canopen::with_profile(device, options.profile);
}

}  // namespace

PlantEmulator::Tank::Tank(Scenario s, std::size_t output_channel, std::uint8_t lower,
                          std::uint8_t upper)
    : scenario(std::move(s)),
      plant(scenario.make_plant()),
      switches(scenario.make_switches()),
      alarm_floats(scenario.make_alarm_floats()),
      meter(scenario.power, scenario.actuator.min),
      output(output_channel),
      lower_bit(lower),
      upper_bit(upper),
      input(scenario.actuator.min),
      station(dynamic_cast<plant::StationPlant*>(plant.get())) {}

PlantEmulator::PlantEmulator(Scenario scenario, EmulatorOptions options,
                             std::optional<Scenario> second_tank)
    : options_(validated(std::move(options))),
      device_(device_options(options_)),
      lower_(can::layout::lower_switch(options_.node_id)),
      level_signal_(can::layout::plant_level(options_.node_id)),
      fault_signal_(can::layout::plant_fault(options_.node_id)),
      fault_duration_(can::layout::plant_fault_duration(options_.node_id)) {
  tanks_.reserve(kMaxTanks);
  const std::size_t first = options_.analog_output - 1;
  tanks_.emplace_back(std::move(scenario), first, canopen::cia401_input::kLowerSwitch,
                      canopen::cia401_input::kUpperSwitch);
  if (const auto& station = tanks_.front().scenario.station) {
    // The pumps on modules of their own take none of this module's outputs; the others
    // are at the first pump's output plus their place.
    const std::size_t pumps =
        station->pumps.size() > options_.pump_modules.size() + 1 ? station->pumps.size() : 1;
    if (first + pumps > canopen::kAnalogOutputs) {
      throw std::invalid_argument("a station of " + std::to_string(pumps) +
                                  " pumps from analog output " + std::to_string(first + 1) +
                                  " does not fit the module's " +
                                  std::to_string(canopen::kAnalogOutputs) + " outputs");
    }
    if (second_tank || options_.drive_feedback || options_.run_enable) {
      throw std::invalid_argument(
          "a station's fault contacts take the second tank's and the drive's inputs");
    }
  }
  if (!options_.pump_modules.empty()) {
    const auto& station = tanks_.front().scenario.station;
    if (!station || options_.pump_modules.size() >= station->pumps.size()) {
      throw std::invalid_argument(
          "pump modules need a station with a pump after the first for "
          "each (the first pump is on the module of the switches)");
    }
    for (const unsigned node : options_.pump_modules) {
      if (node < 1 || node > 127 || node == options_.node_id ||
          std::count(options_.pump_modules.begin(), options_.pump_modules.end(), node) > 1) {
        throw std::invalid_argument("pump module node-ID " + std::to_string(node) +
                                    " is not 1..127, or is taken");
      }
      EmulatorOptions module = options_;
      module.node_id = node;
      pump_modules_.emplace_back(device_options(module), can::layout::plant_fault(node));
    }
  }
  if (second_tank) {
    tanks_.emplace_back(std::move(*second_tank), (first + 1) % canopen::kAnalogOutputs,
                        canopen::cia401_input::kSecondLowerSwitch,
                        canopen::cia401_input::kSecondUpperSwitch);
  }
}

void PlantEmulator::start(Seconds t) {
  start_ = t;
  now_ = t;
  for (auto& tank : tanks_) {
    tank.plant->set_level(tank.scenario.plant.initial_level);
    tank.switches.reset(tank.plant->level());
    if (tank.alarm_floats) tank.alarm_floats->reset(tank.plant->level());
  }
  // The inputs are wired before the power comes: the module boots with them.
  sync_inputs();
  device_.power_on(bus_time(t));
  for (auto& module : pump_modules_) module.device.power_on(bus_time(t));
  collect_device_frames();
  sync_output();
  next_level_ = options_.level_frame ? t : kNever;
  level_frames_ = 0;
  on_timer(t);
}

SwitchState PlantEmulator::reported(std::size_t tank) const {
  if (tank == 0 && fault_ == PlantFault::kImpossibleSwitches) return {false, true};
  return tanks_.at(tank).switches.reported();
}

std::uint8_t PlantEmulator::inputs() const {
  std::uint8_t bits = 0;
  for (std::size_t i = 0; i < tanks_.size(); ++i) {
    const SwitchState s = reported(i);
    if (s.lower) bits |= tanks_[i].lower_bit;
    if (s.upper) bits |= tanks_[i].upper_bit;
  }
  // The first tank's alarm floats, on inputs 3 and 4: 1 = liquid at or above the float.
  if (const auto& floats = tanks_.front().alarm_floats) {
    const SwitchState a = floats->reported();
    if (a.lower) bits |= canopen::cia401_input::kLowAlarm;
    if (a.upper) bits |= canopen::cia401_input::kHighAlarm;
  }
  const Tank& first = tanks_.front();
  for (std::size_t i = 0; first.station != nullptr && i < first.station->pumps().size(); ++i) {
    const bool on_its_module = i >= 1 && i <= pump_modules_.size();
    if (!on_its_module && (first.tripped & (1U << i)) != 0) {
      bits |=
          static_cast<std::uint8_t>(1U << (canopen::cia401_input::kStationPumpFaultFirstBit + i));
    }
  }
  if (options_.drive_feedback) {
    if (drive_running()) bits |= canopen::cia401_input::kDriveRunning;
    if (drive_tripped()) bits |= canopen::cia401_input::kDriveFault;
  }
  return bits;
}

std::uint8_t PlantEmulator::module_inputs(std::size_t m) const {
  const std::size_t pump = m + 1;
  if ((tanks_.front().tripped & (1U << pump)) == 0) return 0;
  return static_cast<std::uint8_t>(1U << (canopen::cia401_input::kStationPumpFaultFirstBit + pump));
}

double PlantEmulator::pump_counts(const Tank& tank, std::size_t pump) const {
  const std::size_t own = pump_modules_.size();
  if (&tank == &tanks_.front() && pump >= 1 && pump <= own) {
    return pump_modules_[pump - 1].device.analog_output(0);
  }
  // As abcd's default places them: the first pump's output plus the pump's place.
  return device_.analog_output(tank.output + pump);
}

bool PlantEmulator::inputs_changed() const {
  if (inputs() != device_.digital_inputs()) return true;
  for (std::size_t m = 0; m < pump_modules_.size(); ++m) {
    if (module_inputs(m) != pump_modules_[m].device.digital_inputs()) return true;
  }
  return false;
}

Seconds PlantEmulator::next_module_wakeup() const {
  Seconds next = kNever;
  for (const auto& module : pump_modules_) {
    next = std::min(next, plant_time(module.device.next_wakeup()));
  }
  return next;
}

bool PlantEmulator::on_module_command(const can::Frame& frame) {
  for (auto& module : pump_modules_) {
    if (!module.command.matches(frame)) continue;
    const auto code = can::decode(module.command, frame.payload());
    if (code && *code == static_cast<double>(PlantFault::kReboot)) {
      module.device.power_on(bus_time(now_));
    } else if (code && *code == static_cast<double>(PlantFault::kSilentFor)) {
      module.silent_until = now_ + can::decode(fault_duration_, frame.payload()).value_or(0.0);
    } else if (code && (*code == static_cast<double>(PlantFault::kDriveTrip) ||
                        *code == static_cast<double>(PlantFault::kNone))) {
      const auto m = static_cast<std::size_t>(&module - &pump_modules_.front());
      set_pump_trip(tanks_.front(), m + 1, *code != 0.0);
      sync_inputs();
    } else {
      ++rejected_;
    }
    collect_device_frames();
    sync_output();
    return true;
  }
  return false;
}

Seconds PlantEmulator::Due::next() const {
  return std::min({crossing_at, bounce_at, event_at});
}

PlantEmulator::Due PlantEmulator::next_due(const Tank& tank) const {
  Due due;
  // Crossings 0 and 1 are the control switches', 2 and 3 the alarm floats'.
  for (int i = 0; i < 4; ++i) {
    if (i >= 2 && !tank.alarm_floats) break;
    const double level =
        i < 2 ? tank.switches.next_toggle_level(i) : tank.alarm_floats->next_toggle_level(i - 2);
    const Seconds at = now_ + tank.plant->time_to_reach(level, moving_input(tank));
    if (at < due.crossing_at) {
      due.crossing_at = at;
      due.crossing = i;
    }
  }
  due.bounce_at = tank.switches.next_bounce();
  const auto& events = tank.scenario.events;
  due.event_at = tank.next_event < events.size() ? start_ + events[tank.next_event].t : kNever;
  return due;
}

bool PlantEmulator::drive_enabled() const {
  return !options_.run_enable ||
         (device_.digital_outputs() & canopen::cia401_output::kRunEnable) != 0;
}

bool PlantEmulator::drive_running() const {
  const Tank& first = tanks_.front();
  return drive_enabled() && !drive_tripped() && first.input > first.scenario.actuator.min;
}

double PlantEmulator::driven_input(const Tank& tank) const {
  // A station's drive trip is its first pump's alone (set_pump_trip).
  const bool stopped =
      &tank == &tanks_.front() && tank.station == nullptr && (!drive_enabled() || drive_tripped());
  return stopped ? tank.scenario.actuator.min : tank.input;
}

double PlantEmulator::moving_input(const Tank& tank) const {
  const bool dry = fault_ == PlantFault::kPumpDry && &tank == &tanks_.front();
  return dry ? tank.scenario.actuator.min : driven_input(tank);
}

void PlantEmulator::step(Seconds dt) {
  for (auto& tank : tanks_) {
    tank.meter.add(dt, driven_input(tank));  // a dry pump draws its power all the same
    tank.plant->advance(dt, moving_input(tank));
  }
}

void PlantEmulator::apply_due(Tank& tank, const Due& due) {
  if (due.crossing >= 0 && due.crossing < 2 && due.crossing_at <= now_) {
    tank.plant->set_level(tank.switches.next_toggle_level(due.crossing));
    tank.switches.toggle(due.crossing, now_);
    // Waves near one switch do not reach the other: a level at this one ends that chatter.
    tank.switches.calm(1 - due.crossing);
  }
  if (due.crossing >= 2 && due.crossing_at <= now_) {
    tank.plant->set_level(tank.alarm_floats->next_toggle_level(due.crossing - 2));
    tank.alarm_floats->toggle(due.crossing - 2, now_);
  }
  if (tank.switches.next_bounce() <= now_) tank.switches.apply_bounce(now_);
  const auto& events = tank.scenario.events;
  while (tank.next_event < events.size() && start_ + events[tank.next_event].t <= now_) {
    for (const auto& [name, value] : events[tank.next_event].parameters) {
      tank.plant->set_parameter(name, value);
    }
    apply_pump_event(tank, events[tank.next_event]);
    ++tank.next_event;
  }
}

void PlantEmulator::apply_pump_event(Tank& tank, const ScheduledChange& change) {
  if (tank.station == nullptr || !tank.scenario.station) return;
  const StationSpec& spec = *tank.scenario.station;
  for (const auto& [name, faulted] :
       {std::pair{change.pump_fault, true}, std::pair{change.pump_repaired, false}}) {
    if (name.empty()) continue;
    const auto index = spec.index_of(name);
    if (index) set_pump_trip(tank, *index, faulted);
  }
}

void PlantEmulator::set_pump_trip(Tank& tank, std::size_t pump, bool tripped) {
  if (tank.station == nullptr || !tank.scenario.station) return;
  const plant::StationPump& spec = tank.scenario.station->pumps.at(pump);
  const std::uint32_t bit = 1U << pump;
  tank.tripped = tripped ? (tank.tripped | bit) : (tank.tripped & ~bit);
  tank.plant->set_parameter(spec.name + ".capacity", tripped ? 0.0 : spec.capacity);
}

PlantEmulator::StationOutputs PlantEmulator::read_station_outputs(Tank& tank) const {
  std::uint32_t running = 0;
  double speed = tank.scenario.actuator.min;
  for (std::size_t i = 0; i < tank.station->pumps().size(); ++i) {
    const double u = tank.scenario.actuator.clamp(pump_counts(tank, i) / kStepsPerUnit);
    if (u > tank.scenario.actuator.min) running |= 1U << i;
    speed = std::max(speed, u);
  }
  const bool changed = running != tank.running;
  tank.running = running;
  tank.station->set_running(running);
  return {speed, changed};
}

void PlantEmulator::advance_to(Seconds t) {
  for (;;) {
    std::array<Due, kMaxTanks> dues{};
    const Seconds device_at = plant_time(device_.next_wakeup());
    const Seconds modules_at = next_module_wakeup();
    Seconds next = std::min(device_at, modules_at);
    for (std::size_t i = 0; i < tanks_.size(); ++i) {
      dues.at(i) = next_due(tanks_[i]);
      next = std::min(next, dues.at(i).next());
    }
    // Absolute times round: what is due within a few ulps of t is due at t.
    const Seconds slack = 1e-12 * std::max(1.0, std::abs(t));
    if (next > t + slack) {
      step(std::max(0.0, t - now_));
      now_ = std::max(now_, t);
      return;
    }
    step(std::max(0.0, next - now_));
    now_ = std::max(now_, next);
    for (std::size_t i = 0; i < tanks_.size(); ++i) {
      if (dues.at(i).next() <= next) apply_due(tanks_[i], dues.at(i));
    }
    if (device_at <= next) {
      // The module's own instant, not its image in plant time: that may round below it.
      device_.on_timer(device_.next_wakeup());
      collect_device_frames();
      sync_output();
    }
    if (modules_at <= next) {
      for (auto& module : pump_modules_) {
        if (plant_time(module.device.next_wakeup()) <= next) {
          module.device.on_timer(module.device.next_wakeup());
        }
      }
      collect_device_frames();
      sync_output();
    }
    if (inputs_changed()) {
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
  if (on_module_command(frame)) return;
  device_.on_frame(bus_time(now_), frame);
  for (auto& module : pump_modules_) module.device.on_frame(bus_time(now_), frame);
  collect_device_frames();
  sync_output();
}

void PlantEmulator::on_command(const can::Frame& frame) {
  const auto code = can::decode(fault_signal_, frame.payload());
  if (!code || *code > fault_signal_.max) {
    ++rejected_;
    return;
  }
  // A new command ends a standing fault: a stuck float reports the level again.
  Tank& first = tanks_.front();
  if (fault_ == PlantFault::kStuckLower) first.switches.release(plant::FloatSwitches::kLower);
  if (fault_ == PlantFault::kStuckUpper) first.switches.release(plant::FloatSwitches::kUpper);
  if (fault_ == PlantFault::kDriveTrip) set_pump_trip(first, 0, false);
  fault_ = static_cast<PlantFault>(static_cast<int>(*code));
  if (fault_ == PlantFault::kDriveTrip) set_pump_trip(first, 0, true);
  switch (fault_) {
    case PlantFault::kStuckLower:
      first.switches.stick(plant::FloatSwitches::kLower);
      break;
    case PlantFault::kStuckUpper:
      first.switches.stick(plant::FloatSwitches::kUpper);
      break;
    case PlantFault::kFloatChatter:
      start_chatter(first, can::decode(fault_duration_, frame.payload()).value_or(0.0));
      fault_ = PlantFault::kNone;
      break;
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

void PlantEmulator::start_chatter(Tank& tank, Seconds duration) {
  // Waves reach the float whose switching point is nearer the level.
  const double y = tank.plant->level();
  const auto distance = [&](int i) { return std::abs(y - tank.switches.point(i).setpoint); };
  const int which = distance(plant::FloatSwitches::kLower) < distance(plant::FloatSwitches::kUpper)
                        ? plant::FloatSwitches::kLower
                        : plant::FloatSwitches::kUpper;
  // The period is the bus's, as the debounce it must beat is the master's.
  tank.switches.chatter(which, now_, plant_time(protocol::kChatterPeriodS),
                        duration > 0.0 ? duration : protocol::kChatterDefaultS);
}

void PlantEmulator::run_back(Tank& tank) {
  // The column in the pipe falls back through the check valve: a tank that the pump fills
  // loses level, a sump that it empties gains it.
  const double back = protocol::kBackflowShare * tank.switches.band_span();
  const double sign = tank.scenario.duty() == Duty::kFill ? -1.0 : 1.0;
  tank.plant->set_level(tank.plant->level() + sign * back);
  tank.switches.toggle_passed(tank.plant->level(), now_);
  if (tank.alarm_floats) tank.alarm_floats->toggle_passed(tank.plant->level(), now_);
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
  Seconds next = std::min({next_level_, plant_time(device_.next_wakeup()), next_module_wakeup()});
  for (const auto& tank : tanks_) next = std::min(next, next_due(tank).next());
  return next;
}

std::vector<can::Frame> PlantEmulator::take_outgoing() {
  return std::exchange(outgoing_, {});
}

void PlantEmulator::sync_inputs() {
  device_.set_digital_inputs(bus_time(now_), inputs());
  for (std::size_t m = 0; m < pump_modules_.size(); ++m) {
    pump_modules_[m].device.set_digital_inputs(bus_time(now_), module_inputs(m));
  }
  collect_device_frames();
}

void PlantEmulator::sync_output() {
  bool changed = false;
  bool ran_back = false;
  for (auto& tank : tanks_) {
    double u = tank.scenario.actuator.clamp(device_.analog_output(tank.output) / kStepsPerUnit);
    if (tank.station != nullptr) {
      const StationOutputs outputs = read_station_outputs(tank);
      changed = outputs.running_changed || changed;
      u = outputs.speed;
    }
    if (u == tank.input) continue;
    const double floor = tank.scenario.actuator.effective_floor();
    const bool stops = tank.input > floor && u <= floor;
    tank.meter.on_output(tank.input, u);
    tank.input = u;
    changed = true;
    if (stops && fault_ == PlantFault::kBackflow && &tank == &tanks_.front()) {
      run_back(tank);
      ran_back = true;
    }
  }
  // The switches the column passed, and the drive's run contact, go out with the frames of
  // this instant.
  const bool contacts_changed = inputs_changed();
  if (ran_back || contacts_changed) sync_inputs();
  changed = changed || contacts_changed;
  if (changed) notify();
}

void PlantEmulator::collect_device_frames() {
  for (auto& module : pump_modules_) {
    if (!module.device.powered()) continue;
    for (const auto& frame : module.device.take_outgoing()) {
      if (now_ >= module.silent_until) outgoing_.push_back(frame);
    }
  }
  if (!device_.powered()) return;  // silent, and without a dictionary yet
  const auto tpdo1 =
      static_cast<std::uint32_t>(device_.dictionary().value(protocol::object::kTpdoCommunication,
                                                            protocol::object::kPdoCobId) &
                                 protocol::object::kCobIdMask);
  for (const auto& frame : device_.take_outgoing()) {
    if (silent()) continue;
    if (fault_ == PlantFault::kStopSending && !frame.extended && frame.id == tpdo1) continue;
    outgoing_.push_back(frame);
  }
}

void PlantEmulator::emit_level() {
  can::Frame frame = frame_for(level_signal_, 4);
  can::encode(level_signal_, level(), frame.payload());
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

TankSample PlantEmulator::sample(std::size_t tank) const {
  return {level(tank), input(tank), reported(tank), energy_J(tank)};
}

void PlantEmulator::notify() {
  if (!observer_) return;
  const TankSample first = sample(0);
  EmulatorSample s{now_, first.level, first.input, first.reported, first.energy_J, std::nullopt};
  if (tanks_.size() > 1) s.second_tank = sample(1);
  observer_(s);
}

}  // namespace abcd::sim
