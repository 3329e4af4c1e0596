#include "abcd/control/flow_estimate.hpp"

#include <algorithm>
#include <cmath>

namespace abcd::control {

double FlowModel::pump_flow(double output) const {
  return std::max(output - zero_flow_output, 0.0) / effort;
}

std::optional<FlowModel> flow_model(const LearnedModel& model, double zero_flow_output) {
  const double effort =
      model.integrating() ? model.crossing_effort : 2.0 * model.delta_star * model.time_constant;
  if (!(effort > 0.0) || !std::isfinite(effort) || !std::isfinite(model.mu_star)) {
    return std::nullopt;
  }
  return FlowModel{effort, std::max(zero_flow_output, model.dead_input), model.mu_star};
}

void PumpedVolume::add(Seconds dt, double output, const std::optional<FlowModel>& flows) {
  if (!(dt > 0.0)) return;
  if (flows) {
    for (const auto& [held, time] : pending_) bands_ += flows->pump_flow(held) * time;
    pending_.clear();
    bands_ += flows->pump_flow(output) * dt;
    return;
  }
  const auto same = std::find_if(pending_.begin(), pending_.end(),
                                 [output](const auto& entry) { return entry.first == output; });
  if (same != pending_.end()) {
    same->second += dt;
    return;
  }
  if (pending_.size() < kMaxPending) {
    pending_.emplace_back(output, dt);
    return;
  }
  // Above the zero-flow output the flow is linear in the output, so the time-weighted mean of
  // two outputs moves what both did: merging the nearest one loses (almost) nothing.
  auto& nearest = *std::min_element(pending_.begin(), pending_.end(),
                                    [output](const auto& a, const auto& b) {
                                      return std::abs(a.first - output) <
                                             std::abs(b.first - output);
                                    });
  const Seconds total = nearest.second + dt;
  nearest.first = (nearest.first * nearest.second + output * dt) / total;
  nearest.second = total;
}

Seconds PumpedVolume::uncounted() const {
  Seconds total = 0.0;
  for (const auto& [held, time] : pending_) {
    if (held > 0.0) total += time;
  }
  return total;
}

}  // namespace abcd::control
