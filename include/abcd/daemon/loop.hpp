// One control loop of the daemon, as pure logic fed with times: the adaptive controller
// plus what running it next to a real pump needs. Operating modes (auto, off, manual), the
// fail-safe output when the switches cannot be trusted, a slew-rate limit, pump protection
// (starts per hour, minimum off and run times, the no-progress stop) and the alarm floats.
// The daemon's event loop only moves frames and time in and out.
#pragma once

#include <array>
#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "abcd/control/adaptive_controller.hpp"
#include "abcd/control/float_diagnosis.hpp"
#include "abcd/control/flow_estimate.hpp"
#include "abcd/control/limit_forecast.hpp"
#include "abcd/control/pump_station.hpp"
#include "abcd/core/enum_names.hpp"
#include "abcd/daemon/frames.hpp"
#include "abcd/protocol/values.hpp"

namespace abcd::daemon {

enum class Mode : std::uint8_t { kAuto = 0, kOff = 1, kManual = 2 };

// The bits of AbcdStatus.Faults and AbcdAlarm.Alarms.
namespace fault = protocol::fault;
namespace alarm = protocol::alarm;

// What a "no progress" verdict (a dry-running or blocked pump, a stuck float) does.
enum class NoProgressAction : std::uint8_t { kLog, kStop };

inline constexpr std::array<EnumName<NoProgressAction>, 2> kNoProgressActionNames{{
    {NoProgressAction::kLog, "log"},
    {NoProgressAction::kStop, "stop"},
}};
constexpr const auto& enum_names(NoProgressAction /*tag*/) {
  return kNoProgressActionNames;
}

// The stop action as pump controllers for sumps do it (Grundfos MQ: stop, retry every
// 30 min): stopped for retry_after, then tried again; after max_tries retries that made no
// progress either, locked out until the clear-fault command.
struct NoProgressPolicy {
  NoProgressAction action = NoProgressAction::kLog;
  Seconds retry_after = 1800.0;  // 0: locked out at the first verdict
  int max_tries = 3;
  friend bool operator==(const NoProgressPolicy&, const NoProgressPolicy&) = default;
};

// An alarm float: high above the upper control switch, low below the lower one. While it
// says the level is past it (high wet, low dry) its output is applied, whatever the model
// says and whatever the mode, except off.
struct AlarmFloat {
  bool fitted = false;
  double output = 0.0;
  friend bool operator==(const AlarmFloat&, const AlarmFloat&) = default;
};

// An alarm float's output unless configured: against the level past it with all the pump has
// (a sump's high float: full speed; a tank's: off), and nothing more where the pump would
// make it worse (a sump's low float: off, the dry-run stop; a tank's: full).
[[nodiscard]] double default_alarm_output(Duty duty, bool high, const ActuatorRange& actuator);

// What the alarm floats say; empty: not fitted, or not heard from yet.
struct AlarmFloats {
  std::optional<bool> high_wet;
  std::optional<bool> low_wet;
  friend bool operator==(const AlarmFloats&, const AlarmFloats&) = default;
};

// The pump's drive (docs/operations.md, "The drive"): a run-enable output that follows the
// pump, and its run and fault contacts. What is wired is the configuration's.
struct DriveParams {
  bool run_enable = false;  // a run-enable output: on exactly while the pump is on (pump_on)
  bool running = false;     // the run contact is wired
  bool fault = false;       // the fault contact is wired
  // Commanded on, without the run contact for this long: a pump fault ("no run feedback").
  Seconds run_feedback_timeout = 3.0;
  [[nodiscard]] bool any() const { return run_enable || running || fault; }
  friend bool operator==(const DriveParams&, const DriveParams&) = default;
};

// What the drive's contacts say; empty: not wired, or not heard from yet.
struct DriveContacts {
  std::optional<bool> running;
  std::optional<bool> fault;  // true: tripped
  friend bool operator==(const DriveContacts&, const DriveContacts&) = default;
};

// The pump is on, for the run-enable and its feedback as for the run time and the starts
// (RunCounters): its output above the actuator's minimum, the output that stops it.
[[nodiscard]] inline bool pump_on(double output, const ActuatorRange& actuator) {
  return output > actuator.min;
}

// A second controller's frames are seen at least this often while it runs (its AbcdStatus
// every second); this long without one, it has gone.
inline constexpr Seconds kSecondControllerQuiet = 3.0;

struct LoopParams {
  std::string name = "loop";
  Duty duty = Duty::kFill;  // empty: the pump lowers the level (a sump)
  ActuatorRange actuator;
  control::AdaptiveParams controller;
  double safe_output = 0.0;  // applied while the switches cannot be trusted
  // safe_output: learned. Once a constant phase has held the level, its output stands in for
  // safe_output, here and as the CANopen module's fault value.
  bool safe_output_learned = false;
  Seconds switch_timeout = 0.5;  // no switch frame for this long: timeout
  double slew_rate = 0.0;        // actuator units per second; 0: unlimited
  int max_starts_per_hour = 0;   // 0: unlimited
  Seconds min_off_time = 0.0;    // once stopped, the pump stays stopped this long
  // A switch flipping back within this time is faster than the plant can move: sensor fault
  // (0: off). Chatter inside the controller's debounce_s is not counted.
  Seconds min_switch_interval = 0.0;
  // No switch change for this many times the learned half-cycle while the output should
  // move the level: a stuck float, a dry-running or blocked pump.
  double no_progress_factor = 10.0;
  NoProgressPolicy no_progress;
  // At the actuator's maximum without a break for this long is a no-progress verdict too,
  // model or not (0: no limit).
  Seconds max_run_time = 0.0;
  Seconds min_run_time = 0.0;  // once started, the pump runs at least this long
  // After abcd starts, the pump's first start waits a random time up to this (0: none), so
  // that stations on one supply do not all start at its return; an alarm float does not wait.
  Seconds restart_delay = 0.0;
  Seconds manual_timeout = 0.0;  // manual mode returns to auto after this long (0: never)
  AlarmFloat high_alarm;
  AlarmFloat low_alarm;
  // The figures of flow (docs/configuration.md, "Flows"): the volume between the switching
  // points in m³ (0: unknown, the figures are in band volumes), the pump's electrical power
  // at full speed in kW (0: unknown, no energy per m³), and when its capacity is a warning.
  double band_volume = 0.0;
  double pump_power_kW = 0.0;
  control::FlowMonitorParams capacity;
  // The distance between the switching points, where the tank spills above the upper one and
  // runs dry below the lower one, and where its alarm floats are, in m (0: not known): the
  // time to spill or to run dry (docs/configuration.md, "Flows").
  double band_height = 0.0;
  double spill_above_upper = 0.0;
  double dry_below_lower = 0.0;
  double high_alarm_above_upper = 0.0;
  double low_alarm_below_lower = 0.0;
  // A distance beyond a switching point in band heights; 0 when either is not known.
  [[nodiscard]] double in_bands(double beyond) const {
    return band_height > 0.0 ? beyond / band_height : 0.0;
  }
  // What the float and valve diagnosis names (AbcdAlarm.Diagnosis): reported, never acted on.
  control::FloatDiagnosisParams diagnosis;
  DriveParams drive;
  // Two or more pumps on the loop (docs/configuration.md, "Pump stations"); none: one pump.
  std::optional<control::StationParams> station;
  [[nodiscard]] std::size_t pump_count() const { return station ? station->pumps.size() : 1; }

  void validate() const;  // std::invalid_argument naming the field
  friend bool operator==(const LoopParams&, const LoopParams&) = default;
};

// What a service plan needs of a pump, kept across restarts in the state file and sent in
// AbcdCounters. Times are in seconds of the daemon's clock while it ran.
struct RunCounters {
  Seconds pump_run = 0.0;  // output above the actuator's minimum
  std::uint64_t pump_starts = 0;
  std::uint64_t starts_refused = 0;  // by max_starts_per_hour or min_off_time
  // The pump's energy as seconds at full speed: the affinity laws make a pump's power go with
  // the cube of its speed, so a second at speed s (0..1 of the actuator's span) counts s^3.
  // Times the pump's rated power, it is an energy.
  Seconds full_speed_equivalent = 0.0;
  std::array<Seconds, kStatusPhaseCount> in_phase{};  // by AbcdStatus.Phase
  // What the pump moved, in band volumes (control::FlowMonitor), and its gain at
  // commissioning, the reference of the capacity warning.
  double pumped_bands = 0.0;
  std::optional<double> commissioned_gain;
  std::optional<Seconds> commissioned_time_constant;  // of that model; empty: integrating
  // The pump's counters go on after a change of the plant; its commissioned capacity,
  // measured in the old plant's bands and output units, does not.
  void forget_commissioning() {
    commissioned_gain.reset();
    commissioned_time_constant.reset();
  }
  friend bool operator==(const RunCounters&, const RunCounters&) = default;
};

// What a station knew of one pump, by its name (the state file, a reload).
struct PumpState {
  std::string name;
  control::PumpRecord record;
  bool duty = false;
};

struct LoopStatus {
  StatusPhase phase = StatusPhase::kInitializing;
  std::uint8_t cycle = 0;
  std::uint8_t faults = 0;
  double mu = 0.0;
  double delta = 0.0;
  double output = 0.0;
  std::uint8_t alarms = 0;
  std::uint8_t diagnosis = 0;  // protocol::diagnosis bits, latched until clear-fault
  std::uint8_t drive = 0;      // protocol::drive bits
};

// The loop's adaptive controller and, on a station, the station that decides which pumps get
// its output: copied together, a copy's station driving the copy's controller.
struct Controllers {
  explicit Controllers(const LoopParams& params);
  Controllers(const Controllers& other);
  Controllers(Controllers&& other) noexcept;
  Controllers& operator=(const Controllers& other);
  Controllers& operator=(Controllers&& other) noexcept;
  ~Controllers() = default;
  // What the loop's output comes from.
  [[nodiscard]] control::Controller& driving() {
    return station ? static_cast<control::Controller&>(*station) : adaptive;
  }
  [[nodiscard]] const control::Controller& driving() const {
    return station ? static_cast<const control::Controller&>(*station) : adaptive;
  }

  control::AdaptiveController adaptive;
  std::optional<control::PumpStation> station;
};

class Loop {
 public:
  explicit Loop(LoopParams params);

  void start(Seconds t);
  // Like start(), but the controller begins from a model learned earlier (a reload, the
  // state file) instead of the full actuator range.
  void start_warm(Seconds t, const control::LearnedModel& model);
  // The pump's first start waits until `until` (restart_delay's random share, after a start).
  void hold_first_start(Seconds t, Seconds until);
  // A decoded switch frame (inversion already applied) that arrived at time t, with what
  // the alarm floats said in it (or last said, when their frames are others).
  void on_switches(Seconds t, SwitchState switches, AlarmFloats floats = {});
  // A switching interval that contains this instant must not be used for identification
  // (a kernel-reported frame drop, a bus-off, a restart).
  void on_measurement_gap(Seconds t);
  void on_bus_problem(Seconds t, bool present);
  void on_command(Seconds t, Command command, double manual_output);
  // The loop's I/O node left operational (or was never brought there), or came back. What it
  // measured across the absence is not used; the switch timeout decides the output.
  void on_node(Seconds t, bool operational, std::string_view cause);
  // The node reported an error (EMCY), or that its errors are gone.
  void on_node_error(Seconds t, bool present, std::string_view cause);
  // Another node sent a frame only this loop should send (`what` names it): two controllers
  // are driving one pump. The output is left as it is: which one should yield is the
  // integrator's decision, and both report the fault.
  void on_second_controller(Seconds t, const std::string& what);
  // What the drive's contacts said in a frame that arrived at time t (inversion applied). A
  // fault contact that closes is a pump fault at once: the pump stopped and locked out until
  // clear-fault, like the no-progress stop's last try.
  void on_drive(Seconds t, DriveContacts contacts);
  void on_tick(Seconds t);

  [[nodiscard]] Seconds next_deadline() const;
  // The output to put in the PumpSetpoint frame now: always inside the actuator range.
  [[nodiscard]] double output() const { return applied_; }
  // The run-enable output to send with it: the pump is on.
  [[nodiscard]] bool run_enable() const { return pump_on(applied_, params_.actuator); }
  // What pump i of a station gets (pump 0 of a loop with one pump: output()): output() for
  // the duty pump and an assisting one, and for every healthy pump while an alarm float runs
  // them; the actuator's minimum for the others.
  [[nodiscard]] double pump_output(std::size_t pump) const;
  // What pump i gets while abcd cannot control (its module's fault value, a stop): the safe
  // output on the duty pump, nothing on the others.
  [[nodiscard]] double safe_pump_output(std::size_t pump) const;
  // The station, when the loop has several pumps.
  [[nodiscard]] const control::PumpStation* station() const {
    return control_.station ? &*control_.station : nullptr;
  }
  // A pump's fault input (its drive's fault contact): the station takes it out at once, the
  // next healthy pump takes the duty; false clears it (latched in the station until then).
  void on_pump_fault(Seconds t, std::size_t pump, bool faulted);
  // A pump's module of its own failed (gone, rebooted, refused, in error: `cause` says
  // which), or is up again: a fault like its contact's, latched until clear-fault, which
  // clears it only while the module is up. Not `latch`ed (a module that has not been up yet),
  // the pump is out only until its module is up.
  void on_pump_module(Seconds t, std::size_t pump, bool failed, std::string_view cause,
                      bool latch = true);
  // What the pump gets while the switches cannot be trusted: the configured safe_output or,
  // with safe_output: learned, the output that last held the level at constant (after a warm
  // start, the kept model's μ*) once there is one. What the loop's module holds as its fault
  // value too.
  [[nodiscard]] double safe_output() const;
  [[nodiscard]] LoopStatus status() const;
  [[nodiscard]] std::uint8_t faults() const { return faults_; }
  [[nodiscard]] std::uint8_t alarms() const { return alarms_; }
  [[nodiscard]] const control::FloatDiagnosis& diagnosis() const { return diagnosis_; }
  [[nodiscard]] Mode mode() const { return mode_; }
  [[nodiscard]] const control::AdaptiveController& controller() const { return control_.adaptive; }
  // What the loop knows of its plant: the controller's model, or, until the first switch
  // frame starts the controller, the one it will start warm from.
  [[nodiscard]] const std::optional<control::LearnedModel>& learned_model() const {
    return controller_started_ ? control_.adaptive.model() : warm_model_;
  }
  [[nodiscard]] const LoopParams& params() const { return params_; }
  [[nodiscard]] std::uint64_t pump_starts() const { return counters_.pump_starts; }
  [[nodiscard]] std::uint64_t starts_refused() const { return counters_.starts_refused; }
  // Counted up to the last event; the phase and output since then are counted at the next.
  [[nodiscard]] const RunCounters& counters() const { return counters_; }
  // Continues from counters kept before a restart or a reload.
  void restore_counters(const RunCounters& counters);
  // A station's pumps, by name: what each learned, its counters, its latched fault, which
  // has the duty. Empty for a loop with one pump.
  [[nodiscard]] std::vector<PumpState> pump_states() const;
  // Continues from them before the first switch frame: a pump not named starts as new, the
  // duty stays with the first pump unless a named one had it. The warm model must be the
  // duty pump's.
  void restore_pumps(const std::vector<PumpState>& pumps);
  // A cold start of a station: what the pumps learned is of another model and goes, but
  // their counters and latched faults go on (they are still the same pumps), and so does
  // the duty.
  void restore_pump_counters(const std::vector<PumpState>& pumps);
  // A reload: the float diagnosis's findings go on under unchanged diagnosis settings.
  void carry_diagnosis(const Loop& previous);
  // The flows, the pumped volume and the pump's health from the learned model.
  [[nodiscard]] const control::FlowMonitor& flows() const { return flows_; }
  // The time to spill or to run dry while the level is out of the band, in filling terms
  // (limit_side() says which limit that is).
  [[nodiscard]] const control::LimitForecast& limits() const { return limits_; }
  // True when the limit the level heads for is where the tank spills (else it runs dry).
  [[nodiscard]] bool heading_to_spill() const;
  // Human-readable fault causes that appeared since the last call (for the log, once each).
  [[nodiscard]] std::vector<std::string> take_fault_messages();
  // Appends a one-line summary for systemd's STATUS= to `line`.
  void append_summary(std::string& line) const;

 private:
  // A view, so that the messages of faults that did not change cost nothing.
  void set_fault(std::uint8_t bit, bool present, std::string_view cause);
  void update_output(Seconds t);
  // At the first switch frame: warm from the kept model, or from nothing; then the pump
  // faults heard before it.
  void start_controller(Seconds t, SwitchState switches);
  // A start pump protection refuses now (min_off_time, max_starts_per_hour), counted.
  [[nodiscard]] bool start_refused(Seconds t);
  // A station's pumps, from what each now gets (its run times and starts).
  void tell_station_what_ran(Seconds t);
  void remember_holding_output();
  void update_flows(Seconds t);
  // Adds the time since the last event to the counters, at the phase and output it had.
  void count_until(Seconds t);
  [[nodiscard]] double wanted_output() const;
  // The output an alarm float imposes now, if one does.
  [[nodiscard]] std::optional<double> alarm_override() const;
  void update_alarms(Seconds t, AlarmFloats floats);
  // The diagnosis's new findings, for the journal.
  void take_diagnosis_findings();
  // An alarm float that contradicts the control switches: the cause, else empty.
  [[nodiscard]] std::string_view float_contradiction() const;
  void declare_no_progress(Seconds t, const std::string& cause);
  void check_run_times(Seconds t);
  // The state of the no-progress stop, as alarm bits.
  [[nodiscard]] std::uint8_t stop_bits() const;
  // The drive's state as AbcdAlarm.Drive bits.
  [[nodiscard]] std::uint8_t drive_bits() const;
  // A drive fault (protocol::drive::kTripped or kNoRunFeedback): the no-progress fault bit,
  // the pump stopped and locked out until clear-fault.
  void trip_pump(Seconds t, std::uint8_t drive_fault, std::string_view cause);
  // Before an output is chosen: the fault contact, and a run contact missing for too long.
  void check_drive(Seconds t);
  void clear_pump_faults(Seconds t);
  // A station's duty changes and assists, for the journal, once each.
  void say_station_changes();
  // After: since when the pump is on without its run contact.
  void track_run_feedback(Seconds t);
  [[nodiscard]] bool fail_safe() const;
  [[nodiscard]] Seconds hold_limit() const;

  LoopParams params_;
  Controllers control_;
  // What holds each pump faulted: its contact as last heard, its own module's failure.
  struct PumpFaultInputs {
    bool contact = false;
    bool module = false;
    std::string module_cause;
    bool until_module_up = false;  // out, not latched: back when the module is up (never both)
    bool latched = false;          // a latching cause since the last clear-fault
    [[nodiscard]] bool any() const { return contact || module; }
  };
  std::vector<PumpFaultInputs> pump_fault_inputs_;
  // Takes a pump out on a new fault input, `cause` saying which (empty: its contact), latched
  // until clear-fault or (not `latch`ed) until its module is up.
  void take_pump_out(Seconds t, std::size_t pump, std::string_view cause, bool latch = true);
  // What the journal was last told of the station.
  std::size_t said_duty_ = 0;
  std::optional<std::size_t> said_assist_;
  std::uint64_t said_failovers_ = 0;
  std::uint64_t said_exercises_ = 0;
  std::uint64_t said_alternations_ = 0;
  std::uint64_t said_handovers_ = 0;
  control::FloatDiagnosis diagnosis_;
  Mode mode_ = Mode::kAuto;
  double manual_output_ = 0.0;
  std::uint8_t faults_ = 0;
  std::uint8_t alarms_ = 0;
  control::CapacityChange capacity_said_ = control::CapacityChange::kNone;  // journalled
  StatusPhase counted_phase_ = StatusPhase::kFailSafe;                      // since counted_until_
  AlarmFloats floats_;
  Seconds manual_since_ = 0.0;
  Seconds started_at_ = -kNever;      // the pump's last start
  Seconds first_start_at_ = -kNever;  // no start before (hold_first_start)
  Seconds full_since_ = kNever;       // at the actuator's maximum without a break since
  bool dry_stopped_ = false;          // the no-progress stop holds
  bool locked_out_ = false;
  std::uint8_t drive_latched_ = 0;  // protocol::drive::kTripped, kNoRunFeedback
  DriveContacts contacts_;
  Seconds dry_stop_since_ = 0.0;
  int dry_tries_ = 0;                   // retries since the last progress
  Seconds run_missing_since_ = kNever;  // on without the run contact since
  std::vector<std::string> fault_messages_;
  std::optional<double> holding_output_;  // safe_output: learned, once constant
  std::optional<SwitchState> switches_;
  Seconds last_switch_frame_ = -kNever;
  Seconds last_switch_change_ = -kNever;
  Seconds last_second_controller_ = -kNever;
  Seconds started_ = 0.0;
  Seconds now_ = 0.0;
  bool controller_started_ = false;
  std::optional<control::LearnedModel> warm_model_;
  double applied_ = 0.0;
  Seconds last_output_update_ = 0.0;
  Seconds stopped_since_ = -kNever;
  std::deque<Seconds> starts_;
  RunCounters counters_;
  Seconds counted_until_ = 0.0;
  control::FlowMonitor flows_;
  control::LimitForecast limits_;
};

}  // namespace abcd::daemon
