// A pump station: several pumps on one tank, run at one shared speed (as booster sets and
// variable-speed lift stations run them), each with its own capacity and dead input.
#pragma once

#include <cstddef>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "abcd/plant/plant.hpp"

namespace abcd::plant {

struct StationPump {
  std::string name;
  // Its flow at full speed as a share of the base plant's pump at full speed (wear, another
  // impeller, another head: pumps of one type differ).
  double capacity = 1.0;
  double dead_input = 0.0;  // it moves nothing at or below this input
  friend bool operator==(const StationPump&, const StationPump&) = default;
};

// The base plant's own pump law must be linear from 0 (its dead input 0): then the pumps
// running at u move what the base pump moves at the equivalent input
//     v(u) = Σ_running capacity_i · max_input · max(u − d_i, 0) / (max_input − d_i),
// each pump reaching its capacity at max_input. Every Plant function is the base's at v(u).
// A pump's capacity is the parameter "NAME.capacity" (0: it moves nothing, blocked or dry).
class StationPlant final : public Plant {
 public:
  StationPlant(std::unique_ptr<Plant> base, std::vector<StationPump> pumps, double max_input);
  StationPlant(const StationPlant& other);
  StationPlant& operator=(const StationPlant&) = delete;
  StationPlant(StationPlant&&) = default;
  StationPlant& operator=(StationPlant&&) = default;
  ~StationPlant() override = default;

  // Which pumps run (bit i: pump i).
  void set_running(std::uint32_t running) { running_ = running; }
  [[nodiscard]] std::uint32_t running() const { return running_; }
  [[nodiscard]] const std::vector<StationPump>& pumps() const { return pumps_; }

  [[nodiscard]] double level() const override { return base_->level(); }
  void set_level(double level) override { base_->set_level(level); }
  void advance(Seconds dt, double u) override { base_->advance(dt, equivalent(u)); }
  [[nodiscard]] double level_after(Seconds dt, double u) const override {
    return base_->level_after(dt, equivalent(u));
  }
  [[nodiscard]] Seconds time_to_reach(double target, double u) const override {
    return base_->time_to_reach(target, equivalent(u));
  }
  [[nodiscard]] double steady_state(double u) const override {
    return base_->steady_state(equivalent(u));
  }
  [[nodiscard]] FirstOrderApproximation linearized_at(double level) const override;
  [[nodiscard]] double squared_error_integral(Seconds dt, double u,
                                              double reference) const override {
    return base_->squared_error_integral(dt, equivalent(u), reference);
  }
  [[nodiscard]] double pump_flow(double u) const override {
    return base_->pump_flow(equivalent(u));
  }
  [[nodiscard]] double external_flow() const override { return base_->external_flow(); }
  [[nodiscard]] std::span<const std::string_view> parameter_names() const override {
    return names_;
  }
  void set_parameter(std::string_view name, double value) override;
  [[nodiscard]] std::unique_ptr<Plant> clone() const override {
    return std::make_unique<StationPlant>(*this);
  }

  [[nodiscard]] double equivalent(double u) const;

 private:
  std::unique_ptr<Plant> base_;
  std::vector<StationPump> pumps_;
  double max_input_;
  std::uint32_t running_ = 0;
  std::vector<std::string> name_storage_;
  std::vector<std::string_view> names_;
  void build_names();
};

}  // namespace abcd::plant
