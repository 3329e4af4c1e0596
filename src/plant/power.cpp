#include "abcd/plant/power.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace abcd::plant {

double PowerModel::power(double u) const {
  const double speed = std::clamp(u / max_input, 0.0, 1.0);
  return idle_W + rated_W * std::pow(speed, exponent);
}

void PowerModel::validate() const {
  if (!(idle_W >= 0.0)) throw std::invalid_argument("power.idle_W must be >= 0");
  if (!(rated_W > 0.0)) throw std::invalid_argument("power.rated_W must be > 0");
  if (!(exponent >= 1.0 && exponent <= 5.0)) {
    throw std::invalid_argument("power.exponent must be in [1, 5]");
  }
}

}  // namespace abcd::plant
