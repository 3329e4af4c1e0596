// How long until the level, outside the band and not coming back, reaches the rim (spills)
// or the floor (runs dry): docs/algorithm.md, "Time to spill or to run dry".
//
// Beyond a switch the floats say nothing of the level, so the rate comes from the last timed
// motion inside the band: from where it was last known (a switch it came in at, or the band
// centre where the constant phase holds it) to the switch it left at, under the pump flows of
// the learned model. That motion gives the external flow q as it was when the level left;
// beyond the band the level moves at p(u) − q (filling terms, in bands per second) and the
// depth past the switch is its integral. All in the controller's filling terms: for a sump
// "below the band" is above its upper switch.
#pragma once

#include <cstdint>
#include <optional>

#include "abcd/control/flow_estimate.hpp"
#include "abcd/core/types.hpp"

namespace abcd::control {

// Which limit the level is heading for, in filling terms.
enum class LimitSide : std::uint8_t { kBelow, kAbove };

// The filling-terms side of a physical one (`above`: above the band): a sump's levels above
// its band are below its mirrored band.
[[nodiscard]] constexpr LimitSide filling_side(Duty duty, bool above) {
  return (duty == Duty::kFill) == above ? LimitSide::kAbove : LimitSide::kBelow;
}

class LimitForecast {
 public:
  // The distances from the lower switching point down to the lower limit and from the upper
  // one up to the upper limit, in band heights (filling terms); 0: that limit is not known.
  LimitForecast(const ActuatorRange& range, double below_bands, double above_bands);
  // An alarm float this many band heights beyond the switch on `side` (filling terms): when
  // it trips, the level is known there, and the rise to it is a rate measured out of the band.
  void set_alarm_float(LimitSide side, double beyond_bands);

  // The alarm float on `side` went from quiet to alarm; taken at the next on_call, which
  // must carry the time it did.
  void on_alarm_float(LimitSide side);

  // After every controller call: the switches as it sees them, the output applied from t on,
  // the model's flows (empty without a model: the last model's stand) and whether it holds
  // constant output.
  void on_call(Seconds t, SwitchState filling, double applied,
               const std::optional<FlowModel>& flows, bool constant);

  // Outside the band: the side. Empty inside it.
  [[nodiscard]] std::optional<LimitSide> outside() const { return outside_; }
  // Seconds until the level reaches the limit on its side with the output that pushes back
  // hardest (the actuator's maximum below the band, its minimum above), as of the last call;
  // 0 when it should be there already. Empty inside the band, at any other output (the
  // controller has not given up on its own yet), while that output brings the level back,
  // without a model, a timed motion or that limit configured.
  [[nodiscard]] std::optional<Seconds> time_to_limit() const;
  // Outside the band at the output that pushes back hardest for longer than that push alone
  // (the pump at full output below the band, the external flow with the pump stopped above
  // it) needs to cross a whole band: it cannot keep up, or barely, whatever the estimate.
  [[nodiscard]] bool not_recovering() const;
  // How far beyond the switch the level is estimated, in band heights (outside the band, with
  // a timed motion to estimate from).
  [[nodiscard]] std::optional<double> depth() const;
  // What the last timed motion says the pump works against (bands per second).
  [[nodiscard]] const std::optional<double>& external_flow_seen() const { return q_seen_; }

 private:
  // Where the level was last known inside the band: 0 the lower switching point, 1 the
  // upper, 0.5 the centre; with the pump's flow integrated since.
  struct Known {
    double position = 0.0;
    Seconds since = 0.0;
    double pumped = 0.0;  // ∫ p(u) dt since, in bands
  };

  void integrate(Seconds dt);  // the pumping and the depth since the last call
  void follow_switches(Seconds t, SwitchState filling);
  void leave_band(Seconds t, LimitSide side);
  void take_alarm_float(Seconds t);  // an alarm float reached, at the call at t
  [[nodiscard]] double margin(LimitSide side) const;
  [[nodiscard]] double net_rate_outward() const;  // bands per second away from the band

  ActuatorRange range_;
  double below_bands_;
  double above_bands_;
  double alarm_below_bands_ = 0.0;
  double alarm_above_bands_ = 0.0;
  double pumped_outside_ = 0.0;  // ∫ p(u) dt since the level left the band
  std::optional<LimitSide> alarm_reached_;
  std::optional<FlowModel> flows_;
  std::optional<Known> known_;
  std::optional<double> q_seen_;
  std::optional<LimitSide> outside_;
  Seconds outside_since_ = 0.0;
  Seconds pushing_back_since_ = 0.0;  // at the hardest output without a break since
  bool pushing_back_ = false;
  double depth_ = 0.0;  // bands past the switch, estimated
  double applied_ = 0.0;
  Seconds last_call_ = 0.0;
  bool started_ = false;
  bool was_constant_ = false;
  SwitchState last_;
};

}  // namespace abcd::control
