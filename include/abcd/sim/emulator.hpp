// The plant emulator's logic, fed with times like the controllers: a tank with its pump and
// float switches, wired to a CiA 401 I/O module (canopen::Cia401Device) as abcd-plant plays
// it. The switches are the module's digital inputs, the pump runs at one of its analog
// outputs, and every frame of the bus goes to the module; the emulator answers with the
// module's frames (filtered by the injected faults), optionally the continuous level, and
// the time it next wants to be woken. abcd-plant wraps it in sockets and timers.
#pragma once

#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <optional>
#include <vector>

#include "abcd/can/frame.hpp"
#include "abcd/can/layout.hpp"
#include "abcd/canopen/cia401_device.hpp"
#include "abcd/plant/power.hpp"
#include "abcd/plant/station.hpp"
#include "abcd/plant/switches.hpp"
#include "abcd/protocol/frames.hpp"
#include "abcd/sim/scenario.hpp"

namespace abcd::sim {

struct EmulatorOptions {
  unsigned node_id = 1;
  // The module's output (1..4, 0x6411 sub) that drives the pump; a station scenario's pumps
  // are on it and the outputs after it, their fault contacts on digital inputs bit 4 + i
  // (cia401_input::kStationPumpFaultFirstBit).
  unsigned analog_output = 1;
  // Plant seconds per second of the bus: the module's timers (event timer, deadline,
  // heartbeat, SDO timeout) run on the bus's clock, as the master that set them expects.
  double speed = 1.0;
  bool level_frame = false;  // also send PlantLevel every level_period
  Seconds level_period = protocol::cycle_seconds(protocol::kPlantLevel);  // plant time
  // Which of CiA 301's supervision objects the module has (abcd-plant --profile).
  canopen::Cia401Profile profile = canopen::Cia401Profile::kFull;
  // The first tank's pump has a drive with a run-enable input: it runs only while digital
  // output bit 0 (0x6200 sub 1, cia401_output::kRunEnable) is set (abcd-plant --run-enable).
  bool run_enable = false;
  // The drive's run and fault contacts are digital inputs bits 6 and 7
  // (cia401_input::kDriveRunning, kDriveFault; abcd-plant --drive-feedback).
  bool drive_feedback = false;
  // A station's pumps after the first on CiA 401 modules of their own, these node-IDs in
  // order (abcd-plant --pump-node): each pump on its module's analog output 1, its fault
  // contact on that module's input bit 4 + its place, as on the first module. The pumps
  // after them stay on the first module, at the first pump's output plus their place. PlantCommand
  // with a pump module's node-ID reboots it (PlantFault 5), silences it (4, for its DurationS),
  // trips its pump (11) or resets that trip (0); PlantFault 11 to the first module trips
  // the station's first pump.
  std::vector<unsigned> pump_modules{};
};

struct TankSample {
  double level = 0.0;
  double input = 0.0;
  SwitchState reported;
  double energy_J = 0.0;
};

// One row of the emulator's log: the state right after an event.
struct EmulatorSample {
  Seconds t = 0.0;
  double level = 0.0;
  double input = 0.0;
  SwitchState reported;
  double energy_J = 0.0;
  std::optional<TankSample> second_tank;
};

class PlantEmulator {
 public:
  // Throws std::invalid_argument naming an option out of its range. A second scenario is a
  // second, independent tank on the same module: its pump at the analog output after
  // options.analog_output (4 wraps to 1), its switches digital inputs bit 4 (lower) and
  // bit 5 (upper).
  PlantEmulator(Scenario scenario, EmulatorOptions options,
                std::optional<Scenario> second_tank = std::nullopt);

  // Time origin: the plant starts at the scenario's y0 and the module is powered on (its
  // boot-up message, pre-operational) at time t.
  void start(Seconds t);
  // Any frame that reached the emulator: PlantCommand is the emulator's, the rest goes to
  // the module.
  void on_frame(Seconds t, const can::Frame& frame);
  void on_timer(Seconds t);
  // A blip of the module's power supply: it boots again with its out-of-the-box objects.
  // The tank goes on as it is.
  void power_blip(Seconds t);
  [[nodiscard]] Seconds next_wakeup() const;
  // Frames to transmit, in order, since the last call.
  [[nodiscard]] std::vector<can::Frame> take_outgoing();

  // Tank 0 is the scenario's, tank 1 the second scenario's.
  [[nodiscard]] std::size_t tanks() const { return tanks_.size(); }
  [[nodiscard]] double level(std::size_t tank = 0) const { return tanks_.at(tank).plant->level(); }
  // The pump's input: the module's analog output × 0.001, within the actuator's range.
  [[nodiscard]] double input(std::size_t tank = 0) const { return tanks_.at(tank).input; }
  // The switches as the module's inputs say (PlantCommand 2 lies about tank 0's).
  [[nodiscard]] SwitchState reported(std::size_t tank = 0) const;
  [[nodiscard]] double energy_J(std::size_t tank = 0) const {
    return tanks_.at(tank).meter.energy_J();
  }
  // The analog output (1..4) that drives a tank's pump.
  [[nodiscard]] unsigned analog_output(std::size_t tank = 0) const {
    return static_cast<unsigned>(tanks_.at(tank).output + 1);
  }
  // The first tank's drive: enabled (always, without options.run_enable), running (an input
  // above the actuator's minimum, enabled and not tripped), tripped (PlantCommand 11).
  [[nodiscard]] bool drive_enabled() const;
  [[nodiscard]] bool drive_running() const;
  [[nodiscard]] bool drive_tripped() const { return fault_ == can::layout::PlantFault::kDriveTrip; }
  // PlantCommand frames with no valid fault code.
  [[nodiscard]] std::uint64_t rejected_commands() const { return rejected_; }
  [[nodiscard]] can::layout::PlantFault fault() const { return fault_; }
  [[nodiscard]] const canopen::Cia401Device& device() const { return device_; }
  // The station's pump modules (options.pump_modules), in order.
  [[nodiscard]] const canopen::Cia401Device& pump_module(std::size_t i) const {
    return pump_modules_.at(i).device;
  }
  [[nodiscard]] Seconds now() const { return now_; }
  // Called with a sample after every event that changed something.
  void set_observer(std::function<void(const EmulatorSample&)> observer) {
    observer_ = std::move(observer);
  }

 private:
  struct Tank {
    Tank(Scenario scenario, std::size_t output, std::uint8_t lower_bit, std::uint8_t upper_bit);
    Scenario scenario;
    std::unique_ptr<plant::Plant> plant;
    plant::FloatSwitches switches;
    std::optional<plant::FloatSwitches> alarm_floats;  // (low, high); the first tank only
    plant::EnergyMeter meter;
    std::size_t output;  // 0x6411 sub output + 1
    std::uint8_t lower_bit;
    std::uint8_t upper_bit;
    std::size_t next_event = 0;
    double input = 0.0;
    // A station's pumps: which run (their outputs above the actuator's minimum; they share
    // the highest as their speed), and which tripped (a pump_fault event).
    plant::StationPlant* station = nullptr;
    std::uint32_t running = 0;
    std::uint32_t tripped = 0;
  };
  struct Due {
    Seconds crossing_at = kNever;
    int crossing = -1;
    Seconds bounce_at = kNever;
    Seconds event_at = kNever;
    [[nodiscard]] Seconds next() const;
  };
  struct PumpModule {
    PumpModule(const canopen::Cia401Options& options, can::Signal plant_command)
        : device(options), command(std::move(plant_command)) {}
    canopen::Cia401Device device;
    can::Signal command;  // PlantCommand with its node-ID
    Seconds silent_until = -kNever;
  };
  static constexpr std::size_t kMaxTanks = 2;
  // Station pump i's output, in counts: on its module's first output, or on the first
  // module's.
  [[nodiscard]] double pump_counts(const Tank& tank, std::size_t pump) const;
  // The inputs of pump module m: its pump's fault contact.
  [[nodiscard]] std::uint8_t module_inputs(std::size_t m) const;
  // Whether a module's inputs are not yet what the tanks and pumps say.
  [[nodiscard]] bool inputs_changed() const;
  // A PlantCommand to a pump module: whether it was one.
  bool on_module_command(const can::Frame& frame);
  [[nodiscard]] Seconds next_module_wakeup() const;
  [[nodiscard]] Due next_due(const Tank& tank) const;
  // What the tank's pump is driven with: its input, or the actuator's minimum while its drive
  // is not enabled or tripped (the first tank's).
  [[nodiscard]] double driven_input(const Tank& tank) const;
  // What moves the tank's level: the driven input, or nothing while PlantFault 6 holds.
  [[nodiscard]] double moving_input(const Tank& tank) const;
  void step(Seconds dt);
  void apply_due(Tank& tank, const Due& due);
  // A scenario event's pump_fault or pump_repaired: the pump moves nothing and its fault
  // contact closes, or both are undone.
  static void apply_pump_event(Tank& tank, const ScheduledChange& change);
  // A station pump trips (it moves nothing, its fault contact closes) or is reset.
  static void set_pump_trip(Tank& tank, std::size_t pump, bool tripped);
  // The station tank's pumps from their outputs: which run, and the speed they share (the
  // highest output); whether which run changed.
  struct StationOutputs {
    double speed = 0.0;
    bool running_changed = false;
  };
  [[nodiscard]] StationOutputs read_station_outputs(Tank& tank) const;
  [[nodiscard]] std::uint8_t inputs() const;
  [[nodiscard]] TankSample sample(std::size_t tank) const;
  [[nodiscard]] Seconds bus_time(Seconds t) const { return t / options_.speed; }
  [[nodiscard]] Seconds plant_time(Seconds bus) const { return bus * options_.speed; }
  void advance_to(Seconds t);
  void on_command(const can::Frame& frame);
  // PlantFault 9: the float nearer the level flips its report for `duration` (plant s; 0:
  // protocol::kChatterDefaultS).
  void start_chatter(Tank& tank, Seconds duration);
  // PlantFault 10, at a stop of the pump: the level runs back protocol::kBackflowShare of
  // the band, and the switches it passed change.
  void run_back(Tank& tank);
  // After every call into the module: its inputs from the switches, the pump from its
  // output, its frames to the outgoing ones.
  void sync_inputs();
  void sync_output();
  void collect_device_frames();
  void emit_level();
  void emit_garbage();
  void notify();
  [[nodiscard]] bool silent() const { return now_ < silent_until_; }

  EmulatorOptions options_;
  std::vector<Tank> tanks_;
  canopen::Cia401Device device_;
  std::deque<PumpModule> pump_modules_;  // a module cannot move
  can::Signal lower_;
  can::Signal level_signal_;
  can::Signal fault_signal_;
  can::Signal fault_duration_;
  Seconds start_ = 0.0;
  Seconds now_ = 0.0;
  Seconds next_level_ = kNever;
  std::uint64_t level_frames_ = 0;
  can::layout::PlantFault fault_ = can::layout::PlantFault::kNone;
  Seconds silent_until_ = -kNever;
  std::uint64_t rejected_ = 0;
  std::uint64_t garbage_seed_ = 0x9E3779B97F4A7C15ULL;
  std::vector<can::Frame> outgoing_;
  std::function<void(const EmulatorSample&)> observer_;
};

}  // namespace abcd::sim
