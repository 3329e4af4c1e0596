// The pump's electrical power and what the simulator counts of it.
#pragma once

#include <cstdint>

#include "abcd/core/types.hpp"

namespace abcd::plant {

// P(u) = P_idle + P_rated·(u / u_max)^exponent. P_idle is drawn whenever the drive is
// powered, stopped or not: that is what makes the seed's 0.134 kWh for 50 minutes of on-off.
struct PowerModel {
  double idle_W = 70.0;
  double rated_W = 180.0;
  double exponent = 3.0;
  double max_input = 10.0;

  [[nodiscard]] double power(double u) const;
  void validate() const;
  friend bool operator==(const PowerModel&, const PowerModel&) = default;
};

// Accumulates energy exactly for piecewise-constant inputs and counts pump starts (the
// input leaving the actuator minimum, where the pump stands still).
class EnergyMeter {
 public:
  EnergyMeter(PowerModel model, double stopped_input)
      : model_(model), stopped_input_(stopped_input) {}

  void add(Seconds dt, double u) { energy_J_ += model_.power(u) * dt; }
  void on_output(double previous, double next) {
    if (previous <= stopped_input_ && next > stopped_input_) ++starts_;
  }
  [[nodiscard]] double energy_J() const { return energy_J_; }
  [[nodiscard]] std::uint64_t starts() const { return starts_; }
  [[nodiscard]] double stopped_input() const { return stopped_input_; }
  [[nodiscard]] const PowerModel& model() const { return model_; }

 private:
  PowerModel model_;
  double stopped_input_;
  double energy_J_ = 0.0;
  std::uint64_t starts_ = 0;
};

}  // namespace abcd::plant
