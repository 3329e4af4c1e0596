// The plant emulator's logic, fed with times like the controllers: the pump input arrives
// in PumpSetpoint frames, the plant moves exactly between events, and the emulator answers
// with the frames a CANopen I/O node would send (LevelSwitches on change and cyclically,
// optionally the continuous level) and the time it next wants to be woken. abcd-plant
// wraps it in sockets and timers.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "abcd/can/frame.hpp"
#include "abcd/can/layout.hpp"
#include "abcd/plant/power.hpp"
#include "abcd/plant/switches.hpp"
#include "abcd/sim/scenario.hpp"

namespace abcd::sim {

struct EmulatorOptions {
  unsigned node_id = 1;
  Seconds cycle = 0.1;       // LevelSwitches repetition, like a CiA 401 event timer
  bool level_frame = false;  // also send PlantLevel every cycle
};

// One row of the emulator's log: the state right after an event.
struct EmulatorSample {
  Seconds t = 0.0;
  double level = 0.0;
  double input = 0.0;
  SwitchState reported;
  double energy_J = 0.0;
};

class PlantEmulator {
 public:
  PlantEmulator(Scenario scenario, EmulatorOptions options);

  // Time origin: the plant starts at the scenario's y0 at time t.
  void start(Seconds t);
  // Any frame that reached the emulator; others than PumpSetpoint and PlantCommand are
  // ignored, and a PumpSetpoint too short to decode is rejected (counted, input kept).
  void on_frame(Seconds t, const can::Frame& frame);
  void on_timer(Seconds t);
  [[nodiscard]] Seconds next_wakeup() const;
  // Frames to transmit, in order, since the last call.
  [[nodiscard]] std::vector<can::Frame> take_outgoing();

  [[nodiscard]] double level() const { return plant_->level(); }
  [[nodiscard]] double input() const { return input_; }
  [[nodiscard]] SwitchState reported() const;
  [[nodiscard]] double energy_J() const { return meter_.energy_J(); }
  [[nodiscard]] std::uint64_t rejected_frames() const { return rejected_; }
  [[nodiscard]] can::layout::PlantFault fault() const { return fault_; }
  [[nodiscard]] Seconds now() const { return now_; }
  // Called with a sample after every event that changed something.
  void set_observer(std::function<void(const EmulatorSample&)> observer) {
    observer_ = std::move(observer);
  }

 private:
  struct Due {
    Seconds crossing_at = kNever;
    int crossing = -1;
    Seconds bounce_at = kNever;
    Seconds event_at = kNever;
  };
  [[nodiscard]] Due next_due() const;
  void advance_to(Seconds t);
  void emit_switches();
  void emit_level();
  void emit_garbage();
  void notify();
  [[nodiscard]] bool sending() const;

  Scenario scenario_;
  EmulatorOptions options_;
  std::unique_ptr<plant::Plant> plant_;
  plant::FloatSwitches switches_;
  plant::EnergyMeter meter_;
  can::Signal lower_;
  can::Signal upper_;
  can::Signal setpoint_;
  can::Signal level_signal_;
  can::Signal fault_signal_;
  can::Signal fault_duration_;
  Seconds start_ = 0.0;
  Seconds now_ = 0.0;
  Seconds next_cycle_ = kNever;
  std::uint64_t cycles_ = 0;
  std::size_t next_event_ = 0;
  double input_ = 0.0;
  can::layout::PlantFault fault_ = can::layout::PlantFault::kNone;
  Seconds silent_until_ = -kNever;
  std::uint64_t rejected_ = 0;
  std::uint64_t garbage_seed_ = 0x9E3779B97F4A7C15ULL;
  std::vector<can::Frame> outgoing_;
  std::function<void(const EmulatorSample&)> observer_;
};

}  // namespace abcd::sim
