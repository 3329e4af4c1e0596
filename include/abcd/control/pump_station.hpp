// Several pumps on one loop: a duty pump driven by the loop's controller, standby pumps,
// an assist pump when the duty pump at full speed cannot bring the level back, alternation
// and failover. Pure code fed with times, like the controllers it wraps.
//
// With the adaptive controller each pump keeps what was learned while it ran alone: its
// scale (δ*, or E for an integrating plant: both go as 1/k, the pump's gain) and its dead
// input. The plant's part (T, and the flow that holds the level) is shared, so a model
// learned with pump a becomes pump b's by
//     μ*_b = d_b + (μ*_a − d_a)·s_b/s_a,   δ*_b = δ*_a·s_b/s_a,   E_b = E_a·s_b/s_a
// (for_pump). A change of pump needs no learning: a pump never run alone is taken for one
// like the last, and what differs shows as a correction or a one-cycle re-identification.
#pragma once

#include <array>
#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "abcd/control/adaptive_controller.hpp"
#include "abcd/control/controller.hpp"
#include "abcd/control/identification.hpp"
#include "abcd/core/enum_names.hpp"

namespace abcd::control {

// When the duty passes to the next pump (docs/configuration.md, "Pump stations").
enum class Alternation : std::uint8_t {
  kNone,      // the first healthy pump keeps the duty
  kStarts,    // every `every` starts of the duty pump
  kRunHours,  // every `every` hours the duty pump ran
  kPeriod,    // every `every` hours
};

inline constexpr std::array<EnumName<Alternation>, 4> kAlternationNames{{
    {Alternation::kNone, "none"},
    {Alternation::kStarts, "starts"},
    {Alternation::kRunHours, "run-hours"},
    {Alternation::kPeriod, "period"},
}};
constexpr const auto& enum_names(Alternation /*tag*/) {
  return kAlternationNames;
}

// One pump as configured.
struct StationPump {
  std::string name;
  // The pump moves nothing at or below this output (0: not known, taken from the last pump
  // at its first duty, as learned there).
  double min_effective = 0.0;
  friend bool operator==(const StationPump&, const StationPump&) = default;
};

struct StationParams {
  std::vector<StationPump> pumps;  // in the order the duty passes
  Alternation alternation = Alternation::kRunHours;
  double alternate_every = 24.0;  // starts, or hours
  // The level beyond the switch the pumps work against for this long, and for twice the
  // longest return seen under one pump at full speed (ten times this until one has been
  // seen), with the duty pump at full speed for half that: the next pump assists, both at
  // full speed until the far switch, as lead/lag stations run their lag pump.
  Seconds assist_delay = 60.0;
  // A healthy pump idle for this many hours (0: never) takes the duty for exercise_s, where
  // a change disturbs least, and hands it back (a standby pump that never runs seizes).
  double exercise_after = 0.0;
  Seconds exercise_for = 120.0;
  // A pump that started this many times in the last hour (0: no limit) hands a start over to
  // a healthy pump that has starts left; with none left, the duty pump starts all the same
  // (the level comes first: the loop's own pump protection is the hard limit).
  int max_starts_per_hour = 0;

  void validate() const;  // std::invalid_argument naming the field
  friend bool operator==(const StationParams&, const StationParams&) = default;
};

// What the station knows of one pump.
struct PumpRecord {
  // s and d of the top of this file, from the model held while the pump ran alone; taken
  // over from the previous pump until the pump has run.
  std::optional<double> scale;
  bool integrating = false;  // the scale is E, not δ*
  double dead_input = 0.0;
  // dead_input is not configured: the previous pump's, taken over at a first duty, or what a
  // correction measured since, which the next one may measure again.
  bool dead_input_assumed = false;
  bool faulted = false;  // latched until cleared
  bool running = false;
  std::uint64_t starts = 0;
  Seconds run_time = 0.0;
  // Its energy as seconds at full speed (daemon::RunCounters' law: a second at speed s counts
  // s³), as counted by count_full_speed().
  Seconds full_speed_equivalent = 0.0;
  Seconds idle_since = 0.0;           // when it last stopped (or the start)
  std::deque<Seconds> recent_starts;  // within the last hour, for max_starts_per_hour
};

// A model learned with one pump, as another pump sees the same plant (the top of this file).
// Both scales of the model's kind and positive (std::invalid_argument otherwise).
[[nodiscard]] LearnedModel for_pump(const LearnedModel& model, double from_scale, double from_dead,
                                    double to_scale, double to_dead);
// The pump's part of a model: δ*, or E for an integrating one.
[[nodiscard]] double pump_scale(const LearnedModel& model);

class PumpStation final : public Controller {
 public:
  // `lead` drives the duty pump's speed; the station decides which pumps get it. The lead is
  // the caller's and outlives the station; a copy of the station drives the same lead until
  // rebound to the copy's own.
  PumpStation(StationParams params, Controller& lead, ActuatorRange range, Duty duty);
  void rebind(Controller& lead);

  void start(Seconds t, SwitchState switches) override;
  // Like start(), for a lead the caller has started already (from a model kept earlier).
  void attach(Seconds t, SwitchState switches);
  void on_switches(Seconds t, SwitchState switches) override;
  void on_deadline(Seconds t) override;
  void observe_level(double level) override { lead_->observe_level(level); }
  [[nodiscard]] Seconds next_deadline() const override;
  // The lead's, or the full speed while a pump assists.
  [[nodiscard]] double output() const override {
    return assist_ || forced_full_ ? range_.max : lead_->output();
  }

  // Continues from what was known of the pumps before a restart (their learned parts, their
  // counters, their latched faults) with the duty on `duty`; before start() or attach(). The
  // lead's model must be in the duty pump's units.
  void restore(const std::vector<PumpRecord>& pumps, std::size_t duty);

  // A pump's fault input (a drive trip, a dry-run or blocked relay, its module gone): a
  // faulted pump is taken out at once and latched; false clears the latch.
  void set_pump_fault(Seconds t, std::size_t pump, bool faulted);

  // What the pumps actually got from then on (bit i: pump i runs), where that is not always
  // output() (a daemon's pump protection, manual and fail-safe outputs): their run times,
  // starts and idle times count it from the first call on, instead of running().
  void pumps_ran(Seconds t, std::uint32_t running);
  // `seconds` at full speed to each pump running now (the caller knows the speed they got).
  void count_full_speed(Seconds seconds);

  // Bit i: pump i runs at output().
  [[nodiscard]] std::uint32_t running() const;
  [[nodiscard]] std::size_t duty_pump() const { return duty_; }
  // The first pump after `after`, in the duty's order, that is not faulted.
  [[nodiscard]] std::optional<std::size_t> next_healthy(std::size_t after) const;
  // Some pump is not faulted.
  [[nodiscard]] bool any_healthy() const {
    return !pumps_[duty_].faulted || next_healthy(duty_).has_value();
  }
  [[nodiscard]] std::optional<std::size_t> assist_pump() const { return assist_; }
  [[nodiscard]] const std::vector<PumpRecord>& pumps() const { return pumps_; }
  [[nodiscard]] const StationParams& params() const { return params_; }
  [[nodiscard]] const Controller& lead() const { return *lead_; }
  [[nodiscard]] std::uint64_t alternations() const { return alternations_; }
  [[nodiscard]] std::uint64_t failovers() const { return failovers_; }
  [[nodiscard]] std::uint64_t assists() const { return assists_; }
  [[nodiscard]] std::uint64_t exercises() const { return exercises_; }
  // Starts handed to another pump by max_starts_per_hour, and starts beyond it (none left).
  [[nodiscard]] std::uint64_t start_handovers() const { return start_handovers_; }
  [[nodiscard]] std::uint64_t starts_over_limit() const { return starts_over_limit_; }
  // Duty changes to a pump never run alone, taken for one like the last.
  [[nodiscard]] std::uint64_t first_duties() const { return first_duties_; }

 private:
  void after_call(Seconds t);
  void account(Seconds t);
  void count_running(Seconds t, std::uint32_t bits);
  // A start of the duty pump about to happen: handed to a pump with starts left.
  void limit_starts(Seconds t);
  [[nodiscard]] bool starts_left(std::size_t pump, Seconds t);
  void record_learned();
  void update_assist(Seconds t);
  void start_assist(Seconds t, std::size_t pump);
  void back_in_band(Seconds t);
  void end_assist(Seconds t);
  void fail_over(Seconds t);
  void exercise(Seconds t);
  [[nodiscard]] std::optional<std::size_t> exercise_due(Seconds t) const;
  [[nodiscard]] bool may_exercise(std::size_t pump) const;
  [[nodiscard]] Seconds assist_due() const;
  [[nodiscard]] Seconds beyond_wait() const;
  [[nodiscard]] bool holding() const;
  void tell_assisted(Seconds t);
  [[nodiscard]] bool alternation_due(Seconds t) const;
  [[nodiscard]] bool may_change_now() const;
  void give_duty(Seconds t, std::size_t pump);
  // The controller floors its inputs at the duty pump's configured dead input.
  void tell_duty_dead_input();
  [[nodiscard]] bool pump_on() const { return output() > range_.min; }

  StationParams params_;
  Controller* lead_;
  AdaptiveController* adaptive_;  // the lead, when it is the adaptive controller
  ActuatorRange range_;
  Duty duty_kind_;
  std::vector<PumpRecord> pumps_;
  std::size_t duty_ = 0;
  std::optional<std::size_t> assist_;
  SwitchState switches_;
  Seconds last_t_ = 0.0;
  // Since the duty pump took over: its starts and run time, and when.
  std::uint64_t duty_starts_ = 0;
  Seconds duty_run_ = 0.0;
  Seconds duty_since_ = 0.0;
  // The level beyond the switch the pumps work against since, and the lead at full speed since.
  Seconds beyond_since_ = kNever;
  Seconds full_since_ = kNever;
  bool forced_full_ = false;   // the duty pump at full speed by the station's own bound
  Seconds full_return_ = 0.0;  // the longest return under the full speed without assist
  std::uint64_t alternations_ = 0;
  std::uint64_t failovers_ = 0;
  std::uint64_t assists_ = 0;
  std::uint64_t exercises_ = 0;
  // An exercise run under way: until when, and the pump that gets the duty back.
  Seconds exercise_until_ = kNever;
  std::size_t exercise_return_ = 0;
  std::uint64_t first_duties_ = 0;
  std::optional<std::uint32_t> ran_;  // pumps_ran()'s, once called
  std::uint64_t start_handovers_ = 0;
  std::uint64_t starts_over_limit_ = 0;
};

// A station with a lead of its own (the simulator's): movable, the lead staying where it is.
class OwningStation final : public Controller {
 public:
  OwningStation(StationParams params, std::unique_ptr<Controller> lead, ActuatorRange range,
                Duty duty)
      : lead_(std::move(lead)), station_(std::move(params), *lead_, range, duty) {}

  void start(Seconds t, SwitchState switches) override { station_.start(t, switches); }
  void on_switches(Seconds t, SwitchState switches) override { station_.on_switches(t, switches); }
  void on_deadline(Seconds t) override { station_.on_deadline(t); }
  void observe_level(double level) override { station_.observe_level(level); }
  [[nodiscard]] Seconds next_deadline() const override { return station_.next_deadline(); }
  [[nodiscard]] double output() const override { return station_.output(); }

  [[nodiscard]] PumpStation& station() { return station_; }
  [[nodiscard]] const PumpStation& station() const { return station_; }

 private:
  std::unique_ptr<Controller> lead_;
  PumpStation station_;
};

}  // namespace abcd::control
