// Exact event-driven closed-loop simulation: between events (a switch reached, a controller
// deadline, a scheduled disturbance, a contact bounce) the input is constant and the plant
// is advanced in closed form, so the run costs a few operations per event, not per step.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "abcd/control/identification.hpp"
#include "abcd/core/enum_names.hpp"
#include "abcd/sim/flow_check.hpp"
#include "abcd/sim/scenario.hpp"

namespace abcd::sim {

enum class ControllerKind : std::uint8_t { kAdaptive, kOnOff, kPi };

// The names of the reports, the traces and abcd-sim's --controller.
inline constexpr std::array<EnumName<ControllerKind>, 3> kControllerKindNames{{
    {ControllerKind::kAdaptive, "adaptive"},
    {ControllerKind::kOnOff, "onoff"},
    {ControllerKind::kPi, "pi"},
}};
constexpr const auto& enum_names(ControllerKind /*tag*/) {
  return kControllerKindNames;
}

struct PhaseChange {
  Seconds t = 0.0;
  std::string phase;
  double mu = 0.0;
  double delta = 0.0;
};

struct TracePoint {
  Seconds t = 0.0;
  double level = 0.0;
  double output = 0.0;
  bool lower = false;
  bool upper = false;
  std::string phase;
  double mu = 0.0;
  double delta = 0.0;
  double power_W = 0.0;
  double energy_J = 0.0;
};

// One switch change seen by the controller, for comparing simulators.
struct SwitchEvent {
  Seconds t = 0.0;
  double level = 0.0;
  SwitchState state;
};

// A float or valve condition that control::FloatDiagnosis named during the run.
struct Diagnosed {
  Seconds t = 0.0;
  std::string condition;  // protocol::kDiagnosisNames
  std::string cause;
};

// One pump of a station over the run.
struct PumpRun {
  std::string name;
  std::uint64_t starts = 0;
  Seconds run_time = 0.0;
  bool faulted = false;  // latched at the end
  // What the station held of the pump's dead input at the end (0: none), and whether it was
  // still the one taken over from another pump.
  double dead_input = 0.0;
  bool dead_input_assumed = false;
  double dead_input_truth = 0.0;  // the plant's, to judge the estimate by
};

// What a station did over the run (docs/simulator.md, "Pump stations").
struct StationResult {
  std::vector<PumpRun> pumps;
  bool learns_pumps = false;  // the lead is the adaptive controller: dead_input is its estimate
  std::uint64_t alternations = 0;
  std::uint64_t failovers = 0;
  std::uint64_t assists = 0;
  std::uint64_t exercises = 0;
  Seconds assist_time = 0.0;  // two or more pumps running
  std::vector<Seconds> assist_starts;
  struct DutyChange {
    Seconds t = 0.0;
    std::string pump;  // the pump that took the duty
  };
  std::vector<DutyChange> duty_changes;
  // Duty changes to a pump never run alone (its commissioning), and learnings begun after a
  // change of duty to a pump that had run before, with no change of the plant since: what
  // "no relearning" counts.
  std::uint64_t first_duties = 0;
  std::uint64_t relearns_after_pump_change = 0;
};

struct RunResult {
  std::string controller;
  Seconds duration = 0.0;
  double energy_J = 0.0;
  std::uint64_t output_changes = 0;
  std::uint64_t output_changes_in_constant = 0;
  std::uint64_t pump_starts = 0;
  std::optional<Seconds> time_to_constant;
  std::optional<std::uint64_t> cycles_to_constant;
  Seconds constant_time = 0.0;
  double constant_squared_error = 0.0;  // ∫ (y − y*)² over the constant phases
  Seconds out_of_band = 0.0;
  Seconds longest_out_of_band = 0.0;
  Seconds longest_half_cycle = 0.0;  // longest time between reaching opposite band edges
  // The deepest the level went past a switching point once it had been in the band, as a
  // share of the band: what on-off control, turning at the switch, keeps at 0.
  double max_excursion_band = 0.0;
  // Times the adaptive controller's envelope took over (docs/algorithm.md, "The envelope").
  std::uint64_t envelope_interventions = 0;
  // Exits from the constant phase with nothing changed in the plant since it was entered.
  std::uint64_t spurious_exits = 0;
  std::vector<Seconds> spurious_exit_times;  // when each of them happened
  bool ended_in_band = false;
  // Time in the constant phase while a switch said the level was outside the band (both
  // switches wet or both dry): output held with nothing watching. 0 is the requirement.
  Seconds blind_constant = 0.0;
  // Time an alarm float held the output (adaptive, in a scenario with alarm floats).
  Seconds alarm_time = 0.0;
  std::uint64_t relearns = 0;
  std::uint64_t resets = 0;
  std::optional<control::LearnedModel> learned;
  // The adaptive controller's flow estimates against the plant's truth.
  std::optional<FlowAccuracy> flows;
  std::vector<PhaseChange> events;
  std::vector<double> settle_errors;  // |y − y*| at the end of each settling move
  std::vector<Seconds> constant_entries;
  bool ended_constant = false;
  std::vector<TracePoint> trace;
  std::vector<SwitchEvent> switch_events;
  // The adaptive controller's run only: what the float diagnosis named, in order.
  std::vector<Diagnosed> diagnoses;
  std::optional<StationResult> station;

  [[nodiscard]] double constant_output_fraction() const { return constant_time / duration; }
  [[nodiscard]] std::optional<double> level_rms_error_constant() const;
};

struct RunOptions {
  bool trace = false;
  Seconds trace_interval = 1.0;
  bool record_switch_events = false;
};

[[nodiscard]] RunResult run(const Scenario& scenario, ControllerKind kind,
                            const RunOptions& options = {});

// The same closed loop integrated with a fixed step (classic Runge-Kutta), switches sampled
// once per step: the reference the event-driven simulator is benchmarked against.
[[nodiscard]] std::vector<SwitchEvent> run_fixed_step(const Scenario& scenario, ControllerKind kind,
                                                      Seconds step);

}  // namespace abcd::sim
