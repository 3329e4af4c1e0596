// Plant models: the level y(t) of a tank under a pump input u that is constant between
// events. Every model is solved exactly between events (closed form, or a bracketing root
// of a closed-form time function), so the simulator and the emulator need no integration
// step and carry no integration error.
//
// One model serves three users: abcd-sim (offline), abcd-plant (the CAN emulator) and the
// tests.
#pragma once

#include <algorithm>
#include <memory>
#include <span>
#include <string>
#include <string_view>

#include "abcd/core/types.hpp"

namespace abcd::plant {

// The local first-order behaviour T·y' = -y + k·u + z of a model around a level.
struct FirstOrderApproximation {
  Seconds time_constant = 0.0;
  double gain = 0.0;
  double offset = 0.0;
};

class Plant {
 public:
  Plant() = default;
  Plant(const Plant&) = default;
  Plant& operator=(const Plant&) = default;
  Plant(Plant&&) = default;
  Plant& operator=(Plant&&) = default;
  virtual ~Plant() = default;

  [[nodiscard]] virtual double level() const = 0;
  virtual void set_level(double level) = 0;
  // Moves the state dt seconds ahead under the constant input u.
  virtual void advance(Seconds dt, double u) = 0;
  [[nodiscard]] virtual double level_after(Seconds dt, double u) const = 0;
  // Time until the level reaches `target` under the constant input u: 0 if it is there,
  // kNever if it never gets there. Trajectories between events are monotone.
  [[nodiscard]] virtual Seconds time_to_reach(double target, double u) const = 0;
  [[nodiscard]] virtual double steady_state(double u) const = 0;
  [[nodiscard]] virtual FirstOrderApproximation linearized_at(double level) const = 0;
  // ∫₀^dt (y(t) − reference)² dt under the constant input u.
  [[nodiscard]] virtual double squared_error_integral(Seconds dt, double u, double reference) const;
  // The truth that abcd's flow estimates are judged against, in level units per second: what
  // the pump moves at u, and what the pump works against at the present level (a tank's
  // demand, a sump's inflow), both positive in the usual case.
  [[nodiscard]] virtual double pump_flow(double u) const = 0;
  [[nodiscard]] virtual double external_flow() const = 0;

  // Scheduled disturbances change a named parameter (k, z for the first-order plant).
  [[nodiscard]] virtual std::span<const std::string_view> parameter_names() const = 0;
  // Throws std::invalid_argument for an unknown name or an invalid value.
  virtual void set_parameter(std::string_view name, double value) = 0;
  [[nodiscard]] virtual std::unique_ptr<Plant> clone() const = 0;
};

// The seed's (1): T·y' = -y + k·u + z.
// T·y' = −y + k·u + z when filling; T·y' = −y − k·u + z when emptying (k > 0 either way, z
// the level the pit would reach with the pump off). A pump with a dead input d moves nothing
// at or below it: u is then max(u − d, 0).
class FirstOrderPlant final : public Plant {
 public:
  FirstOrderPlant(Seconds time_constant, double gain, double offset, double level,
                  Duty duty = Duty::kFill, double dead_input = 0.0);

  [[nodiscard]] double level() const override { return level_; }
  void set_level(double level) override { level_ = level; }
  void advance(Seconds dt, double u) override { level_ = level_after(dt, u); }
  [[nodiscard]] double level_after(Seconds dt, double u) const override;
  [[nodiscard]] Seconds time_to_reach(double target, double u) const override;
  [[nodiscard]] double steady_state(double u) const override {
    return signed_gain() * std::max(u - dead_input_, 0.0) + offset_;
  }
  [[nodiscard]] FirstOrderApproximation linearized_at(double /*level*/) const override {
    return {time_constant_, signed_gain(), offset_};
  }
  [[nodiscard]] double squared_error_integral(Seconds dt, double u,
                                              double reference) const override;
  [[nodiscard]] double pump_flow(double u) const override {
    return gain_ * std::max(u - dead_input_, 0.0) / time_constant_;
  }
  [[nodiscard]] double external_flow() const override {
    return (duty_ == Duty::kEmpty ? offset_ - level_ : level_ - offset_) / time_constant_;
  }
  [[nodiscard]] std::span<const std::string_view> parameter_names() const override;
  void set_parameter(std::string_view name, double value) override;
  [[nodiscard]] std::unique_ptr<Plant> clone() const override {
    return std::make_unique<FirstOrderPlant>(*this);
  }

 private:
  [[nodiscard]] double signed_gain() const { return duty_ == Duty::kEmpty ? -gain_ : gain_; }

  Seconds time_constant_;
  double gain_;
  double offset_;
  double level_;
  Duty duty_;
  double dead_input_;
};

struct TankParams {
  double outlet_level = 0.0;         // mm: the outflow pipe's height; nothing drains below it
  double outflow_coefficient = 0.2;  // c in q_out = c·√(y − outlet), mm^0.5/s
  double max_inflow = 3.0;           // mm/s of level rise at u = max_input
  double dead_input = 1.0;           // the pump moves nothing at or below this input
  double max_input = 10.0;
  friend bool operator==(const TankParams&, const TankParams&) = default;
};

// A tank that drains through an outlet by Torricelli's law and is filled by a pump that
// moves nothing below a minimum speed: y' = q(u) − c·√(y − outlet) above the outlet,
// y' = q(u) below it, with q(u) = max_inflow·(u − dead)/(max − dead) above the dead input.
// The mismatch against the first-order model is deliberate: it is the seed's laboratory.
class TankPlant final : public Plant {
 public:
  TankPlant(TankParams params, double level);

  [[nodiscard]] double level() const override { return level_; }
  void set_level(double level) override { level_ = level; }
  void advance(Seconds dt, double u) override { level_ = level_after(dt, u); }
  [[nodiscard]] double level_after(Seconds dt, double u) const override;
  [[nodiscard]] Seconds time_to_reach(double target, double u) const override;
  [[nodiscard]] double steady_state(double u) const override;
  [[nodiscard]] FirstOrderApproximation linearized_at(double level) const override;
  [[nodiscard]] double pump_flow(double u) const override { return inflow(u); }
  [[nodiscard]] double external_flow() const override;
  [[nodiscard]] std::span<const std::string_view> parameter_names() const override;
  void set_parameter(std::string_view name, double value) override;
  [[nodiscard]] std::unique_ptr<Plant> clone() const override {
    return std::make_unique<TankPlant>(*this);
  }
  [[nodiscard]] double inflow(double u) const;

 private:
  // Time for the height above the outlet to go from √x0 to √x1 under inflow q (x ≥ 0).
  [[nodiscard]] Seconds draining_time(double root0, double root1, double inflow_rate) const;

  TankParams params_;
  double level_;
};

// A sump, a lift station or a cellar pit emptied by a pump: the level rises with the inflow
// and falls with the pump's outflow, which does not depend on the level,
//     y' = q_in − q_out(u),   q_out(u) = max_outflow·(u − dead_input)/(max_input − dead_input)
// above the dead input and 0 at or below it. An integrating plant: no level holds itself.
// At the floor the pump runs dry and the level stays there.
struct SumpParams {
  double inflow = 0.5;       // level units per second flowing in
  double max_outflow = 1.0;  // level units per second the pump removes at max_input
  double dead_input = 0.0;   // the pump moves nothing at or below this input
  double max_input = 10.0;
  double floor_level = 0.0;  // the pit's bottom, where the pump runs dry
  friend bool operator==(const SumpParams&, const SumpParams&) = default;
};

class SumpPlant final : public Plant {
 public:
  SumpPlant(SumpParams params, double level);

  [[nodiscard]] double level() const override { return level_; }
  void set_level(double level) override { level_ = level; }
  void advance(Seconds dt, double u) override { level_ = level_after(dt, u); }
  [[nodiscard]] double level_after(Seconds dt, double u) const override;
  [[nodiscard]] Seconds time_to_reach(double target, double u) const override;
  // Where the level ends under u: the floor if the pump wins, without bound if the inflow does.
  [[nodiscard]] double steady_state(double u) const override;
  // The integrating limit: an infinite time constant, and as gain the level's rate per input.
  [[nodiscard]] FirstOrderApproximation linearized_at(double level) const override;
  [[nodiscard]] double pump_flow(double u) const override { return outflow(u); }
  [[nodiscard]] double external_flow() const override { return params_.inflow; }
  [[nodiscard]] std::span<const std::string_view> parameter_names() const override;
  void set_parameter(std::string_view name, double value) override;
  [[nodiscard]] std::unique_ptr<Plant> clone() const override {
    return std::make_unique<SumpPlant>(*this);
  }
  [[nodiscard]] double outflow(double u) const;

 private:
  [[nodiscard]] double rate(double u) const { return params_.inflow - outflow(u); }

  SumpParams params_;
  double level_;
};

}  // namespace abcd::plant
