// What the learned model tells of the flows through a plant that only two float switches
// watch (docs/algorithm.md, "Flows from the learned model").
//
// In the model's input units the level moves at (k/T)·(u − ℓ(y)) with k = H/(2δ*), H the
// height of the band between the switching points. Measured in bands (H = 1) the pump
// therefore moves (u_eff − d)/(2δ*T) bands per second at the output u, d being the output at
// which it moves nothing, and what it works against (a tank's demand, a sump's inflow) is
// what it moves at μ*, the output that holds the band centre. An integrating model has
// 2δ*T = crossing_effort. A band's volume turns a band per second into a volume flow.
#pragma once

#include <optional>
#include <utility>
#include <vector>

#include "abcd/control/adaptive_controller.hpp"
#include "abcd/control/identification.hpp"
#include "abcd/core/types.hpp"

namespace abcd::control {

struct FlowModel {
  // Output·seconds that move the level across the whole band: 2δ*T.
  double effort = 0.0;
  // The output at and below which the pump moves nothing.
  double zero_flow_output = 0.0;
  double mu_star = 0.0;

  // Bands per second the pump moves at `output`.
  [[nodiscard]] double pump_flow(double output) const;
  // Bands per second the pump works against (demand or inflow) with the level at the band
  // centre: what it moves at μ*.
  [[nodiscard]] double external_flow() const { return pump_flow(mu_star); }
};

// The flows of a learned model whose pump moves nothing at `zero_flow_output` (the larger of
// the configured min_effective and the dead input found); empty for a model that cannot say.
[[nodiscard]] std::optional<FlowModel> flow_model(const LearnedModel& model,
                                                  double zero_flow_output);

// The output at which the pump moves nothing, from the falls that ran with the pump stopped
// (in filling terms: from ȳ to y̲ at the actuator's minimum): the model says which output would
// have given that fall, d = μ* − δ*·coth(t⁻/2T) (μ* − effort/t⁻ when integrating). Only a
// fall of the learning that produced the model is used, since what the pump works against
// may have changed since an older one. Without such a fall, the configured min_effective or
// the model's dead input.
class ZeroFlowOutput {
 public:
  ZeroFlowOutput(double stopped_output, double configured)
      : stopped_output_(stopped_output), configured_(configured) {}

  // After every controller call: the switches in filling terms and the output it chose.
  void on_output(Seconds t, SwitchState filling, double output);
  // After every controller call too: the model it holds now.
  void on_model(Seconds t, const std::optional<LearnedModel>& model);
  [[nodiscard]] double value(const LearnedModel& model) const;

 private:
  double stopped_output_;
  double configured_;
  std::optional<Seconds> fall_start_;  // at ȳ with the pump stopped, the output kept since
  Seconds fall_end_ = -kNever;
  Seconds fall_duration_ = 0.0;
  SwitchState last_switches_;
  std::optional<LearnedModel> model_;
  Seconds model_since_ = -kNever;
  std::optional<double> measured_;
};

// The volume the pump moved, in band volumes, counted interval by interval with the flows the
// model gave at the time. Intervals before the first model are kept (as output and time, a
// few distinct outputs) and counted once a model is there, so that learning from nothing
// loses none of its pumping.
class PumpedVolume {
 public:
  void add(Seconds dt, double output, const std::optional<FlowModel>& flows);
  [[nodiscard]] double bands() const { return bands_; }
  // Continues from a count kept before a restart.
  void restore(double bands) { bands_ = bands; }
  // Time pumped at an output above zero that no model has counted yet.
  [[nodiscard]] Seconds uncounted() const;

 private:
  static constexpr std::size_t kMaxPending = 64;
  std::vector<std::pair<double, Seconds>> pending_;
  double bands_ = 0.0;
};

// The pump's capacity (its flow at full output) against what it was at commissioning: a
// pump that moves less (clogging, wear) or more (a broken pipe after it) than then.
enum class CapacityChange : std::uint8_t { kNone, kLow, kHigh };

struct FlowMonitorParams {
  double capacity_low_share = 0.85;   // below this share of the commissioned gain: kLow
  double capacity_high_share = 1.25;  // above it: kHigh
  void validate() const;              // std::invalid_argument naming the field
  friend bool operator==(const FlowMonitorParams&, const FlowMonitorParams&) = default;
};

// The flows, the pumped volume and the pump's health of one loop, fed after every call of its
// controller with the output the pump got. The commissioned gain is that of the first model
// held at constant output; a model proven at constant output later is compared with it, so
// that a demand or inflow change (μ*) is never taken for a pump change (δ*T).
class FlowMonitor {
 public:
  FlowMonitor(const ActuatorRange& range, FlowMonitorParams params);

  // `filling`: the switches as the controller sees them (as_filling).
  void on_call(Seconds t, SwitchState filling, double applied,
               const AdaptiveController& controller);
  // Continues from what a state file kept.
  // Without the commissioned time constant (an older state file, an integrating model) any
  // model's gain is compared.
  void restore(double pumped_bands, std::optional<double> commissioned_gain,
               std::optional<Seconds> commissioned_time_constant);
  // The clear-fault command: the warning goes, and the present gain becomes the reference (a
  // pump replaced or repaired).
  void clear_capacity_change();

  [[nodiscard]] const std::optional<FlowModel>& flows() const { return flows_; }
  [[nodiscard]] double pumped_bands() const { return volume_.bands(); }
  // Bands per second at full output.
  [[nodiscard]] std::optional<double> capacity() const;
  // Bands per second per output unit above the zero-flow output: what the pump's health is
  // judged on, since the zero-flow output read from one fall is the less certain part.
  [[nodiscard]] std::optional<double> gain() const;
  [[nodiscard]] const std::optional<double>& commissioned_gain() const { return commissioned_; }
  [[nodiscard]] const std::optional<Seconds>& commissioned_time_constant() const {
    return commissioned_time_constant_;
  }
  // Latched until clear_capacity_change().
  [[nodiscard]] CapacityChange capacity_change() const { return change_; }
  // When the constant phase whose model showed the change began.
  [[nodiscard]] Seconds capacity_change_seen_at() const { return change_seen_at_; }

 private:
  // A model whose time constant is not the commissioned one's is another reading of the
  // plant, not of the pump: on plants whose T drifts with the level (a water tower) or that
  // learnt across a change of the demand, the gains of such readings differ by 30 %.
  static constexpr double kTimeConstantAgreement = 0.1;

  // A changed gain is believed once the constant phase of its model has held this many times
  // the model's full-range cycle.
  static constexpr double kHoldCrossings = 6.0;

  void check_capacity(Seconds t, const AdaptiveController& controller);
  [[nodiscard]] bool same_time_constant(Seconds time_constant) const;

  ActuatorRange range_;
  FlowMonitorParams params_;
  ZeroFlowOutput zero_flow_;
  PumpedVolume volume_;
  std::optional<FlowModel> flows_;
  std::optional<double> commissioned_;
  std::optional<Seconds> commissioned_time_constant_;
  CapacityChange change_ = CapacityChange::kNone;
  CapacityChange pending_ = CapacityChange::kNone;  // seen at the last constant entry
  Seconds pending_since_ = 0.0;
  Seconds pending_hold_ = 0.0;
  Seconds change_seen_at_ = 0.0;
  Seconds last_call_ = 0.0;
  double applied_ = 0.0;
  bool started_ = false;
  bool was_constant_ = false;
  bool clear_requested_ = false;
};

}  // namespace abcd::control
