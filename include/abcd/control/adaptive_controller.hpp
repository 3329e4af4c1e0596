// The adaptive two-switch controller of the seed paper, as a reactive state machine.
//
// Phases (docs/algorithm.md has the math and every departure from the seed):
//
//   kInitializing    cycle 0: on-off with μ0 ± δ0 from wherever the level starts
//   kMeanIteration   cycles 1..n: μ ← (4) until t⁺ ≈ t⁻ (or the iteration cap)
//   kIdentifyFirst   cycle n+1: measure at δ1 with μ held (only with reuse_mean_cycle off)
//   kIdentifySecond  cycle n+2 (and bounded extra cycles): δ2 = ρ·δ1, then T, δ*, μ*
//   kSettling        μ* ∓ κδ* from the switching point until the model reaches y*, and on
//                    until the switches confirm the band (bounded)
//   kConstant        u = μ* (γ = 0); a switch leaving the band is a disturbance
//   kCorrecting      causes 1 and 2: corrected μ*, waiting for the level to re-enter the band
//   kReidentifying   after a disturbance with T known: one cycle at known inputs gives μ*, δ*
//
// Over every phase lies the safety envelope: a switch that reports the level out of the band
// starts a clock, and if the band is not confirmed again within a bound derived from what the
// controller has seen (twice the latest return at that side, at least a quarter of the fastest
// crossing toward it), the output goes to the full range toward the band, as on-off control
// would, until the switch confirms the band. The phase then goes on with a wider amplitude
// (or, settling, as after a disturbance); what was learned is kept. A level that leaves the
// band out of a settling move, or out of the constant phase with the default rejection, gets
// the full range at once, until the switch confirms the band; the disturbance's learning goes
// on from there.
//
// Invariants: output() is always inside the actuator range; every phase that waits for a
// switch has a finite deadline unless it applies the full actuator range (the on-off
// controller, which reaches both switches by assumption); a deadline that passes falls back
// to full-range learning; the level is never out of the band for longer than the envelope's
// bound under an output that is not the full range toward the band.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <optional>
#include <string_view>
#include <utility>

#include "abcd/control/controller.hpp"
#include "abcd/control/identification.hpp"
#include "abcd/core/enum_names.hpp"

namespace abcd::control {

enum class Phase : std::uint8_t {
  kInitializing,
  kMeanIteration,
  kIdentifyFirst,
  kIdentifySecond,
  kSettling,
  kConstant,
  kCorrecting,
  kReidentifying,
};

[[nodiscard]] std::string_view to_string(Phase phase);

// How a disturbance in the constant phase is rejected (the seed's section 4.4).
enum class Rejection : std::uint8_t {
  kOffset,   // cause 1: z changed, μ* ± δ*
  kGain,     // cause 2: k changed, δ* by (20) corrected, then μ* ± δ̃*
  kRelearn,  // cause 3: learn again from the predicted μ and δ (default)
};

inline constexpr std::array<EnumName<Rejection>, 3> kRejectionNames{{
    {Rejection::kOffset, "offset"},
    {Rejection::kGain, "gain"},
    {Rejection::kRelearn, "relearn"},
}};
constexpr const auto& enum_names(Rejection /*tag*/) {
  return kRejectionNames;
}

struct AdaptiveParams {
  double kappa = 1.05;              // margin on δ*: (3.3)
  double rho = 0.8;                 // δ2 = ρ·δ1: (15)
  double symmetry_tolerance = 0.1;  // |t⁺ − t⁻| ≤ tolerance·t_m ends the iteration (4.1)
  int max_mean_iterations = 8;      // cap on cycles 1..n
  // The converged cycle n already measured the plant at known inputs, so it serves as the
  // wide cycle of the δ identification; false runs the seed's separate cycle n+1.
  bool reuse_mean_cycle = true;
  double reset_factor = 2.0;                // a half-cycle longer than factor·t_m resets: (4.3)
  int max_extra_identification_cycles = 2;  // further cycles at ρ·δ when (12) has no root
  SettlingRule settling = SettlingRule::kModelExact;
  Rejection rejection = Rejection::kRelearn;
  // After a disturbance, re-identify μ* and δ* from one cycle with the learned T instead of
  // running the whole learning again.
  bool one_cycle_reidentification = true;
  // The safety envelope over every phase (the top of this file). Off only to compare with the
  // seed's timeouts alone (abcd-sim's field classes do).
  bool envelope = true;
  // Causes 1 and 2 wait this many time constants for the level to come back into the band.
  double correction_timeout_factor = 3.0;
  // A constant phase shorter than this many time constants after a one-cycle
  // re-identification means T itself is in doubt: the next disturbance runs full learning.
  double reidentification_trust_factor = 5.0;
  // Outside the oscillating phases, a switch change this soon after that switch's previous
  // change is contact chatter, not the level: it cannot cross a hysteresis zone that fast.
  Seconds debounce_s = 0.5;
  std::optional<double> mu0;     // default: middle of the actuator range
  std::optional<double> delta0;  // default: half the actuator range

  // Throws std::invalid_argument naming the offending field.
  void validate(const ActuatorRange& range) const;
  friend bool operator==(const AdaptiveParams&, const AdaptiveParams&) = default;
};

class AdaptiveController final : public Controller {
 public:
  // With Duty::kEmpty the controller works on the mirrored level (as_filling): every phase,
  // model and figure below is that of the mirrored, filling plant.
  AdaptiveController(ActuatorRange range, AdaptiveParams params, Duty duty = Duty::kFill);

  void start(Seconds t, SwitchState switches) override;
  // Power-up with a model learned earlier (the state file): begins like the seed's cause-3
  // restart from μ* and δ*, not from the full range.
  void start_warm(Seconds t, SwitchState switches, const LearnedModel& model);
  // A restart with a stored model (the state file, a reload): with the level inside the band
  // the learned μ* is held at once, since under it the modelled level settles at y* from
  // anywhere in the band; a switch reached later is handled like any disturbance in the
  // constant phase. At a switch, or with a model that cannot be held, as start_warm().
  void resume(Seconds t, SwitchState switches, const LearnedModel& model);
  // Another pump takes over the same plant, `model` being the plant as that pump sees it
  // (control::for_pump). Holding with the level in the band, its μ* is held at once and an
  // integrating model's drift goes on in the new pump's units, so the next exit is corrected
  // as before; otherwise as resume(). `dead_input_assumed`: the model's dead input is another
  // pump's, neither configured nor measured with this one, and a correction may measure it.
  void change_pump(Seconds t, const LearnedModel& model, bool dead_input_assumed = false);
  // The configured dead input (min_effective) of the pump on duty in a station, above the
  // range's: every start and every change_pump() floors the inputs at it. A station sets it
  // before the controller starts, and before each change of pump.
  void set_pump_dead_input(double configured);
  void on_switches(Seconds t, SwitchState switches) override;
  void on_deadline(Seconds t) override;
  // The half-cycle in progress (and the cycle it belongs to) spans a measurement gap: a
  // kernel-reported frame drop, a bus-off, a restart, an output the daemon chose instead. It
  // is not used for identification, and a return of the level under it corrects nothing.
  void discard_measurement();
  // The level moved for a while under an output the controller did not choose (an alarm
  // float's): what its constant phases showed of μ* may not hold any more.
  void forget_constant_exits();
  // From t on the pump gets u, not output(): the daemon's slew limit, a minimum run time that
  // keeps the last speed, a refused start. What an integrating model's drift adds up.
  void applied_output(Seconds t, double u);
  // From t on another pump runs beside this one at the same speed, the two moving what this
  // one alone would at `equivalent` (in its input units, possibly beyond the range): the
  // drift counts that, and the half and the return in progress measure nothing. Until
  // unassisted(), applied_output() or a change of output.
  void assisted(Seconds t, double equivalent);
  // From t on the pump gets output() again, alone.
  void unassisted(Seconds t);

  [[nodiscard]] Seconds next_deadline() const override {
    return std::min(deadline_, envelope_deadline_);
  }
  [[nodiscard]] double output() const override;

  [[nodiscard]] Phase phase() const { return phase_; }
  // Index of the cycle within the current learning (0 = the initial cycle).
  [[nodiscard]] int learning_cycle() const { return learning_cycle_; }
  [[nodiscard]] std::uint64_t completed_cycles() const { return completed_cycles_; }
  [[nodiscard]] double mu() const { return mu_; }
  [[nodiscard]] double delta() const { return delta_; }
  [[nodiscard]] const std::optional<LearnedModel>& model() const { return model_; }
  // Disturbances seen in the settling and constant phases.
  [[nodiscard]] std::uint64_t disturbances() const { return disturbances_; }
  // Fallbacks to full-range learning after a wait ran out.
  [[nodiscard]] std::uint64_t resets() const { return resets_; }
  [[nodiscard]] bool sensor_fault() const { return sensor_fault_; }
  // The envelope holds the full range toward the band (see the top of this file).
  [[nodiscard]] bool envelope_active() const { return excursion_ && excursion_->forced; }
  // Times the envelope took over since construction.
  [[nodiscard]] std::uint64_t envelope_interventions() const { return envelope_interventions_; }
  // How long the level leaving the band now at `side` may stay out under an output that is not
  // the full range toward it: 0 out of a holding phase (at once), kNever while nothing has
  // been seen to derive it from, or with the envelope off.
  [[nodiscard]] Seconds envelope_bound(Edge side) const;
  [[nodiscard]] const ActuatorRange& range() const { return range_; }
  [[nodiscard]] const AdaptiveParams& params() const { return params_; }
  [[nodiscard]] Duty duty() const { return duty_; }
  // The highest output known to move nothing (see ActuatorRange::min_effective).
  [[nodiscard]] double dead_input() const { return floor_; }
  // The dead input is one change_pump() was told was assumed, or one measured since.
  [[nodiscard]] bool dead_input_assumed() const { return dead_input_assumed_; }
  // After a resume() with such a model (a restart): as change_pump() was told.
  void assume_dead_input() { dead_input_assumed_ = model_.has_value(); }

 private:
  enum class Direction : std::uint8_t { kFalling, kRising, kHolding };

  struct HalfInProgress {
    Seconds start = 0.0;
    double input = 0.0;
    bool valid = false;  // began at a switching point with the input it kept
  };

  // What every power-up forgets, cold or warm.
  void reset_for_start(SwitchState switches);
  void begin_learning(Phase phase, double mu, double delta);
  void begin_half(Seconds t, Direction direction, bool starts_at_switch);
  void finish_half(Seconds t);
  // Notes when each switch changed; true when one changed within debounce_s of its last change.
  bool record_switch_changes(Seconds t, SwitchState switches);
  // Settling, constant or correcting: a switch that leaves the band is a disturbance.
  void on_switches_while_holding(Seconds t, SwitchState switches);
  // Learning: the level reached ȳ (both on) or y̲ (both off), one half ends, the other begins.
  void on_upper_point_reached(Seconds t);
  void on_lower_point_reached(Seconds t);
  void on_cycle_complete(Seconds t, const CycleMeasurement& cycle);
  void on_reidentification_half(Seconds t, Edge reached);
  void enter_settling(Seconds t, Edge from);
  void end_settling(Seconds t);
  void enter_constant(Seconds t);
  // at_point: the level is at the switching point (it just left the band), so the half that
  // begins is a measurement.
  void handle_disturbance(Seconds t, Edge crossed, bool at_point = true);
  [[nodiscard]] bool drift_correctable(Seconds t) const;
  [[nodiscard]] std::optional<double> balancing_input(Seconds t, Edge crossed) const;
  [[nodiscard]] bool correct_integrating(Seconds t, Edge crossed);
  void remeasure_at_far_switch(Seconds t, Edge reached);
  [[nodiscard]] bool remeasure_dead_input(double crossing_sign, Seconds crossing_time,
                                          double tolerance);
  // Adds what the output applied since the last event did to the drift reference.
  void account_input(Seconds t);
  // The envelope: an exit starts its clock, a confirmed band stops it.
  void track_excursion(Seconds t, SwitchState previous, SwitchState switches, bool chatter);
  // The switch confirms the band: what the return says of the phase's output.
  void end_excursion(Seconds t);
  [[nodiscard]] Seconds exit_bound(Edge side, bool chatter) const;
  void on_envelope_deadline(Seconds t);
  void begin_excursion_at_start(Seconds t);
  // The phase's output did not bring the level back from `side`: go on from the band with more.
  void after_envelope(Seconds t, Edge side);
  [[nodiscard]] bool full_toward_band(Edge side) const;
  void retry_identification(Seconds t);
  void record_constant_exit(Edge crossed);
  [[nodiscard]] double consistent_mu(double estimate) const;
  void fall_back(Seconds t);
  void widen_reidentification(Seconds t);
  void set_output(double u);
  [[nodiscard]] bool oscillating() const;
  // A learned model becomes the controller's, with the dead input it knows.
  void adopt(const LearnedModel& model);
  [[nodiscard]] double clamp_working(double u) const;
  [[nodiscard]] double configured_floor() const;
  [[nodiscard]] bool falling_at_floor(const CycleMeasurement& wide,
                                      const CycleMeasurement& narrow) const;
  [[nodiscard]] std::optional<LearnedModel> find_dead_band(const CycleMeasurement& wide,
                                                           const CycleMeasurement& narrow) const;
  [[nodiscard]] std::optional<LearnedModel> better_with_dead_band(
      std::optional<LearnedModel> model, const CycleMeasurement& wide,
      const CycleMeasurement& narrow) const;
  [[nodiscard]] double input_for(Direction direction) const;
  [[nodiscard]] Seconds half_deadline(Seconds start, Direction direction) const;

  ActuatorRange range_;
  AdaptiveParams params_;
  Duty duty_;
  double mu0_;
  double delta0_;
  // The highest input known to move nothing: configured (min_effective) or identified.
  // Inputs are applied, and measured, as at least this; wanting it or less stops the pump.
  double floor_;
  double pump_dead_input_ = 0.0;

  Phase phase_ = Phase::kInitializing;
  Direction direction_ = Direction::kHolding;
  SwitchState switches_;
  double output_;
  double mu_;
  double delta_;
  double rho_effective_;
  Seconds deadline_ = kNever;
  int learning_cycle_ = 0;
  std::uint64_t completed_cycles_ = 0;
  std::uint64_t disturbances_ = 0;
  std::uint64_t resets_ = 0;
  bool sensor_fault_ = false;

  HalfInProgress half_;
  std::optional<HalfCycle> last_falling_;
  std::optional<HalfCycle> last_rising_;
  Seconds previous_mean_duration_ = kNever;  // t_m of the previous cycle
  Seconds longest_half_ = kNever;            // the longest half measured since the start
  int extra_identification_cycles_ = 0;
  bool identification_retried_ = false;  // the narrow cycle ran out of time once already
  bool reidentification_widened_ = false;
  std::optional<CycleMeasurement> wide_cycle_;  // cycle n+1
  // The valid rising halves of the current learning, the latest last (for find_dead_band).
  std::array<HalfCycle, 8> rising_halves_{};
  std::size_t rising_count_ = 0;
  double narrowest_delta_ = 0.0;  // smallest δ that completed a learning cycle

  std::optional<LearnedModel> model_;
  // A model predicted from a disturbance, used only to bound the waits of the cycles that
  // check it.
  std::optional<LearnedModel> provisional_model_;
  std::array<Seconds, 2> last_change_{-kNever, -kNever};  // lower, upper
  Edge settling_from_ = Edge::kUpper;
  Seconds settling_since_ = 0.0;
  bool settling_extended_ = false;  // the settling ended out of band and was continued once
  bool settling_failed_ = false;    // since the last constant phase, a settling ended out of band
  Seconds constant_since_ = 0.0;
  bool constant_from_reidentification_ = false;
  // The μ* the last constant phase held and the edge by which the level left it. Two phases
  // in a row that the level left by opposite edges bracket the μ* that holds it: above the
  // one it fell out of, below the one it rose out of.
  struct ConstantExit {
    double mu = 0.0;
    Edge edge = Edge::kLower;
  };
  std::optional<ConstantExit> last_exit_;
  std::optional<std::pair<double, double>> mu_bracket_;
  Edge correcting_from_ = Edge::kLower;
  // An integrating model only: the level was at the switching point `side` at `since`, and
  // the plant has had `input_seconds` (∫ effective output dt) since. Back at a switching
  // point, the μ* that balances the plant follows (balancing_input).
  struct DriftReference {
    Seconds since = 0.0;
    Edge side = Edge::kLower;
    double input_seconds = 0.0;
    Seconds off_seconds = 0.0;  // with the output at or below the dead input: the pump still
  };
  std::optional<DriftReference> drift_;
  // The drift that the correction under way was computed from: its time, ∫u dt, crossings.
  struct DriftBalance {
    Seconds time = 0.0;
    double input_seconds = 0.0;
    double crossings = 0.0;
    Seconds off_seconds = 0.0;
  };
  std::optional<DriftBalance> correction_drift_;
  // The E of the last correction's pair when it was further off than wear moves E: not taken
  // then, taken if the next correction's pair, from an exit before `until`, finds it again.
  struct DoubtedEffort {
    double effort = 0.0;
    Seconds until = 0.0;
  };
  std::optional<DoubtedEffort> doubted_;
  // Likewise the dead input that a crossing with the pump still implied, when its pair's E
  // was implausible: taken if the next such crossing, from an exit before `until`, implies
  // it again (a pump whose dead input was taken over from another pump).
  struct DoubtedDeadInput {
    double dead_input = 0.0;
    Seconds until = 0.0;
  };
  std::optional<DoubtedDeadInput> doubted_dead_;
  // The lowest floor a measured dead input may set: the configured one (the range's, the
  // pump's).
  double floor_bound_ = 0.0;
  bool dead_input_assumed_ = false;
  Seconds last_event_ = 0.0;
  std::optional<double> applied_;  // what the pump gets, when the daemon says so

  // The level out of the band at `side` since `since`; forced once the envelope holds the
  // full range toward the band.
  struct Excursion {
    Edge side = Edge::kLower;
    Seconds since = 0.0;
    bool forced = false;
    bool from_switching_point = true;
    Seconds forced_at = 0.0;
    bool at_once = false;  // out of a holding phase: the phase's output never tried
    // Not under a measurement gap (discard_measurement): the return says something of the
    // controller's own output, and may correct the phase.
    bool judged = true;
  };
  std::optional<Excursion> excursion_;
  Seconds envelope_deadline_ = kNever;
  // Per side (lower, upper): the latest return into the band from the switching point without
  // the envelope, and the fastest half that crossed the band toward that side (0: not seen).
  std::array<Seconds, 2> latest_return_{};
  // Per side: the latest return under the full range toward the band (on-off's), the
  // longest a forced return can take when the level was already coming back.
  std::array<Seconds, 2> full_return_{};
  std::array<Seconds, 2> fastest_crossing_{};
  std::uint64_t envelope_interventions_ = 0;
};

}  // namespace abcd::control
