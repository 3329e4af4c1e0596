#include "abcd/plant/station.hpp"

#include <algorithm>
#include <stdexcept>

namespace abcd::plant {
namespace {

constexpr std::string_view kCapacitySuffix = ".capacity";

}  // namespace

StationPlant::StationPlant(std::unique_ptr<Plant> base, std::vector<StationPump> pumps,
                           double max_input)
    : base_(std::move(base)), pumps_(std::move(pumps)), max_input_(max_input) {
  if (pumps_.empty() || pumps_.size() > 32) {
    throw std::invalid_argument("a station has 1 to 32 pumps");
  }
  for (const StationPump& pump : pumps_) {
    if (!(pump.capacity >= 0.0)) throw std::invalid_argument(pump.name + ": capacity must be >= 0");
    if (!(pump.dead_input >= 0.0 && pump.dead_input < max_input_)) {
      throw std::invalid_argument(pump.name + ": dead_input must lie in [0, max_input)");
    }
  }
  build_names();
}

StationPlant::StationPlant(const StationPlant& other)
    : base_(other.base_->clone()),
      pumps_(other.pumps_),
      max_input_(other.max_input_),
      running_(other.running_) {
  build_names();
}

void StationPlant::build_names() {
  name_storage_.clear();
  names_.clear();
  for (const auto name : base_->parameter_names()) name_storage_.emplace_back(name);
  for (const StationPump& pump : pumps_)
    name_storage_.push_back(pump.name + kCapacitySuffix.data());
  // Views into the strings only once the vector no longer grows.
  for (const std::string& name : name_storage_) names_.emplace_back(name);
}

double StationPlant::equivalent(double u) const {
  double v = 0.0;
  for (std::size_t i = 0; i < pumps_.size(); ++i) {
    if ((running_ & (1U << i)) == 0) continue;
    const StationPump& pump = pumps_[i];
    v += pump.capacity * max_input_ * std::max(u - pump.dead_input, 0.0) /
         (max_input_ - pump.dead_input);
  }
  return v;
}

FirstOrderApproximation StationPlant::linearized_at(double level) const {
  FirstOrderApproximation local = base_->linearized_at(level);
  // dv/du of the pumps running, or of the first pump while none runs.
  double slope = 0.0;
  for (std::size_t i = 0; i < pumps_.size(); ++i) {
    const bool counted = running_ == 0 ? i == 0 : (running_ & (1U << i)) != 0;
    if (counted) slope += pumps_[i].capacity * max_input_ / (max_input_ - pumps_[i].dead_input);
  }
  local.gain *= slope;
  return local;
}

void StationPlant::set_parameter(std::string_view name, double value) {
  for (StationPump& pump : pumps_) {
    if (name.size() == pump.name.size() + kCapacitySuffix.size() && name.starts_with(pump.name) &&
        name.ends_with(kCapacitySuffix)) {
      if (!(value >= 0.0)) throw std::invalid_argument(std::string(name) + " must be >= 0");
      pump.capacity = value;
      return;
    }
  }
  base_->set_parameter(name, value);
}

}  // namespace abcd::plant
