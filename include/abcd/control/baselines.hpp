// The two controllers the adaptive one is measured against.
#pragma once

#include "abcd/control/controller.hpp"

namespace abcd::control {

// The conventional two-switch controller: for filling, full output when both switches are
// dry, minimum when both are wet, hold in between; for emptying the other way round.
class OnOffController final : public Controller {
 public:
  explicit OnOffController(ActuatorRange range, Duty duty = Duty::kFill);

  void start(Seconds t, SwitchState switches) override;
  void on_switches(Seconds t, SwitchState switches) override;
  void on_deadline(Seconds /*t*/) override {}

  [[nodiscard]] Seconds next_deadline() const override { return kNever; }
  [[nodiscard]] double output() const override { return output_; }

 private:
  ActuatorRange range_;
  Duty duty_;
  double output_;
};

struct PiParams {
  double setpoint = 0.0;
  double gain = 1.0;            // Kc, actuator units per level unit
  Seconds integral_time = 1.0;  // Ti
  Seconds sample_time = 0.1;    // the sampled controller's period (zero-order hold)

  // SIMC (Skogestad 2003) for a first-order plant without delay: Kc = T / (k·τc),
  // Ti = min(T, 4·τc), with the closed-loop time constant τc = factor·T.
  // A negative plant gain (a pump that empties) gives a negative Kc: reverse action.
  static PiParams simc(double plant_gain, Seconds plant_time_constant, double setpoint,
                       double tau_c_factor, Seconds sample_time);
  // SIMC for an integrating plant y' = k'·u + d: Kc = 1/(k'·τc), Ti = 4·τc.
  static PiParams simc_integrating(double rate_gain, Seconds tau_c, double setpoint,
                                   Seconds sample_time);
};

// A sampled PI controller on the continuous level (the seed's benchmark, which needs a
// level sensor the binary controllers do without). Anti-windup by conditional integration:
// the integrator does not move further into a saturated direction.
class PiController final : public Controller {
 public:
  PiController(ActuatorRange range, PiParams params);

  void start(Seconds t, SwitchState switches) override;
  void on_switches(Seconds /*t*/, SwitchState /*switches*/) override {}
  void on_deadline(Seconds t) override;
  void observe_level(double level) override { level_ = level; }

  [[nodiscard]] Seconds next_deadline() const override { return next_sample_; }
  [[nodiscard]] double output() const override { return output_; }
  [[nodiscard]] const PiParams& params() const { return params_; }

 private:
  ActuatorRange range_;
  PiParams params_;
  double integral_;
  double output_;
  double level_ = 0.0;
  Seconds next_sample_ = kNever;
};

}  // namespace abcd::control
