#include "abcd/plant/switches.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace abcd::plant {

FloatSwitches::FloatSwitches(SwitchPoint lower, SwitchPoint upper, SwitchNoise noise)
    : points_{lower, upper}, noise_(noise), random_(noise.seed) {
  if (!(lower.setpoint < upper.setpoint)) {
    throw std::invalid_argument("switches: lower.w must be below upper.w");
  }
  if (!(lower.hysteresis >= 0.0) || !(upper.hysteresis >= 0.0)) {
    throw std::invalid_argument("switches: hysteresis h must be >= 0");
  }
  if (!(noise.level_std >= 0.0) || !(noise.bounce >= 0.0)) {
    throw std::invalid_argument("noise: level_std and bounce_s must be >= 0");
  }
  reset(lower.setpoint - lower.hysteresis - 1.0);
}

void FloatSwitches::reset(double level) {
  chatter_.clear();
  for (int i = 0; i < 2; ++i) {
    state_[index(i)] = level > points_[index(i)].setpoint;
    reported_[index(i)] = state_[index(i)];
    arm(i, level);
  }
}

void FloatSwitches::arm(int i, double current_level) {
  const SwitchPoint& point = points_[index(i)];
  const bool on = state_[index(i)];
  double level = on ? point.off_level() : point.on_level();
  if (noise_.level_std > 0.0) {
    level += std::normal_distribution<double>(0.0, noise_.level_std)(random_);
  }
  // The next change lies ahead of the level, never at or behind it: without hysteresis (or
  // with jitter larger than it) the switch would otherwise change back at once.
  const double margin = 1e-9 * std::max(1.0, std::abs(current_level));
  level = on ? std::min(level, current_level - margin) : std::max(level, current_level + margin);
  threshold_[index(i)] = level;
}

void FloatSwitches::toggle(int i, Seconds t) {
  const double level = threshold_[index(i)];
  state_[index(i)] = !state_[index(i)];
  arm(i, level);
  if (stuck_[index(i)]) return;
  reported_[index(i)] = state_[index(i)];
  std::erase_if(chatter_, [i](const Chatter& c) { return c.which == i; });
  if (noise_.bounce > 0.0) {
    std::uniform_int_distribution<int> pairs(1, 2);
    std::uniform_real_distribution<double> when(0.0, noise_.bounce);
    std::vector<Seconds> times(static_cast<std::size_t>(2 * pairs(random_)));
    for (auto& at : times) at = t + when(random_);
    std::sort(times.begin(), times.end());
    for (const Seconds at : times) schedule_chatter(i, at);
  }
}

bool FloatSwitches::toggle_passed(double level, Seconds t) {
  bool toggled = false;
  for (int i = 0; i < 2; ++i) {
    const bool on = state_[index(i)];
    const double threshold = threshold_[index(i)];
    if ((!on && level >= threshold) || (on && level <= threshold)) {
      toggle(i, t);
      toggled = true;
    }
  }
  return toggled;
}

void FloatSwitches::schedule_chatter(int i, Seconds at) {
  const auto later = std::upper_bound(chatter_.begin(), chatter_.end(), at,
                                      [](Seconds t, const Chatter& c) { return t < c.at; });
  chatter_.insert(later, {at, i});
}

void FloatSwitches::stick(int i) {
  stuck_[index(i)] = true;
  std::erase_if(chatter_, [i](const Chatter& c) { return c.which == i; });
}

void FloatSwitches::release(int i) {
  stuck_[index(i)] = false;
  reported_[index(i)] = state_[index(i)];
}

void FloatSwitches::chatter(int i, Seconds t, Seconds period, Seconds duration) {
  if (stuck_[index(i)] || !(period > 0.0)) return;
  // An even number of flips: the report ends where it began.
  const auto flips = 2 * static_cast<long>(std::floor(0.5 * duration / period));
  for (long k = 1; k <= flips; ++k) schedule_chatter(i, t + static_cast<double>(k) * period);
}

void FloatSwitches::calm(int i) {
  std::erase_if(chatter_, [i](const Chatter& c) { return c.which == i; });
  if (!stuck_[index(i)]) reported_[index(i)] = state_[index(i)];
}

Seconds FloatSwitches::next_bounce() const {
  return chatter_.empty() ? kNever : chatter_.front().at;
}

void FloatSwitches::apply_bounce(Seconds t) {
  while (!chatter_.empty() && chatter_.front().at <= t) {
    const auto which = index(chatter_.front().which);
    reported_[which] = !reported_[which];
    chatter_.pop_front();
  }
}

}  // namespace abcd::plant
