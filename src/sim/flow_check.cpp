#include "abcd/sim/flow_check.hpp"

#include <algorithm>
#include <cmath>

namespace abcd::sim {
namespace {

// Points per interval at which a level-dependent truth is sampled: a constant phase may be
// one interval from a switching point to the band centre.
constexpr int kSamplesPerInterval = 8;

double relative_error(double estimate, double truth) {
  return std::abs(truth) > 0.0 ? std::abs(estimate / truth - 1.0) : 0.0;
}

// Median, 95th percentile and largest of the values, and how many are within the tolerance.
nlohmann::json spread(std::vector<double> values, double tolerance) {
  if (values.empty()) return nullptr;
  std::sort(values.begin(), values.end());
  const auto at = [&values](double share) {
    return values[std::min(values.size() - 1,
                           static_cast<std::size_t>(share * static_cast<double>(values.size())))];
  };
  const auto within =
      std::count_if(values.begin(), values.end(), [tolerance](double v) { return v <= tolerance; });
  return {{"median", at(0.5)}, {"p95", at(0.95)}, {"max", values.back()}, {"within", within}};
}

}  // namespace

void FlowErrors::add(const std::optional<FlowAccuracy>& flows) {
  if (!flows) return;
  if (flows->compared_time > 0.0) {
    external_max_.push_back(flows->external_flow_max_error);
    pump_max_.push_back(flows->pump_flow_max_error);
  } else {
    ++without_comparison_;
  }
  if (const auto volume = flows->pumped_volume_error()) volume_.push_back(std::abs(*volume));
  for (const LimitEpisode& episode : flows->limit_episodes) {
    ++limit_forecasts_;
    if (const auto error = episode.relative_error()) {
      limit_errors_.push_back(std::abs(*error));
    } else if (!episode.reached_at) {
      ++limits_not_reached_;
    }
  }
  limits_unforecast_ += flows->limits_reached_unforecast;
  false_warnings_ += flows->false_capacity_warning() ? 1U : 0U;
  early_warnings_ += flows->early_capacity_warning() ? 1U : 0U;
  if (flows->capacity_changed_at && flows->capacity_change_learnt) {
    ++capacity_changes_;
    if (flows->capacity_warning_cycles) {
      warning_cycles_.push_back(static_cast<double>(*flows->capacity_warning_cycles));
    }
  }
}

nlohmann::json FlowErrors::to_json() const {
  return {{"external_flow_max_error", spread(external_max_, kFlowTolerance)},
          {"pump_flow_max_error", spread(pump_max_, kFlowTolerance)},
          {"pumped_volume_error", spread(volume_, kVolumeTolerance)},
          {"runs_without_constant_to_compare", without_comparison_},
          {"capacity_changes_learnt", capacity_changes_},
          {"capacity_changes_warned", warning_cycles_.size()},
          {"capacity_warning_cycles", spread(warning_cycles_, kWarningCycles)},
          {"false_capacity_warnings", false_warnings_},
          {"early_capacity_warnings", early_warnings_},
          {"limit_forecasts", limit_forecasts_},
          {"limit_forecast_error", spread(limit_errors_, kLimitTolerance)},
          {"limit_forecasts_not_reached", limits_not_reached_},
          {"limits_reached_unforecast", limits_unforecast_}};
}

bool FlowAccuracy::false_capacity_warning() const {
  return capacity_warning_at && std::abs(capacity_true_share_at_warning - 1.0) <= kUnchangedPump;
}

bool FlowAccuracy::early_capacity_warning() const {
  const control::FlowMonitorParams shares;
  return capacity_warning_at && !false_capacity_warning() &&
         capacity_true_share_at_warning >= shares.capacity_low_share &&
         capacity_true_share_at_warning <= shares.capacity_high_share;
}

std::optional<double> FlowAccuracy::pumped_volume_error() const {
  if (!(pumped_volume_truth > 0.0)) return std::nullopt;
  return pumped_volume_estimate / pumped_volume_truth - 1.0;
}

std::optional<double> LimitEpisode::relative_error() const {
  if (!reached_at || !(*reached_at > forecast_made)) return std::nullopt;
  return (forecast_arrival - *reached_at) / (*reached_at - forecast_made);
}

FlowCheck::FlowCheck(const control::AdaptiveController& controller, double low, double high)
    : controller_(controller),
      low_(low),
      high_(high),
      band_(high - low),
      monitor_(controller.range(), control::FlowMonitorParams{}),
      limits_(controller.range(), 1.0, 1.0) {}

void FlowCheck::set_alarm_floats(const std::optional<plant::SwitchPoint>& low,
                                 const std::optional<plant::SwitchPoint>& high) {
  if (low) {
    limits_.set_alarm_float(control::filling_side(controller_.duty(), false),
                            (low_ - low->off_level()) / band_);
  }
  if (high) {
    limits_.set_alarm_float(control::filling_side(controller_.duty(), true),
                            (high->on_level() - high_) / band_);
  }
}

void FlowCheck::alarm_float_reached(bool high) {
  limits_.on_alarm_float(control::filling_side(controller_.duty(), high));
}

void FlowCheck::called(Seconds t, SwitchState switches, double output) {
  const SwitchState filling = as_filling(switches, controller_.duty());
  monitor_.on_call(t, filling, output, controller_);
  limits_.on_call(t, filling, output, monitor_.flows(),
                  controller_.phase() == control::Phase::kConstant);
  track_limit(t);
}

void FlowCheck::track_limit(Seconds t) {
  if (!limits_.outside()) {
    episode_open_ = false;
    reached_unforecast_ = false;
    return;
  }
  const auto forecast = limits_.time_to_limit();
  if (episode_open_ || !forecast || reached_unforecast_) return;
  episode_open_ = true;
  accuracy_.limit_episodes.push_back({t, t + *forecast, std::nullopt});
}

void FlowCheck::reach_limit(Seconds dt, double output, const plant::Plant& plant) {
  if (!limits_.outside()) return;
  const bool physically_below =
      *limits_.outside() == control::filling_side(controller_.duty(), false);
  const double limit = physically_below ? low_ - band_ : high_ + band_;
  const Seconds to_reach = plant.time_to_reach(limit, output);
  if (!(to_reach <= dt)) return;
  if (episode_open_) {
    LimitEpisode& episode = accuracy_.limit_episodes.back();
    if (!episode.reached_at) episode.reached_at = now_ + to_reach;
  } else if (!reached_unforecast_) {
    reached_unforecast_ = true;
    ++accuracy_.limits_reached_unforecast;
  }
}

void FlowCheck::finish(Seconds t, SwitchState switches, double output, const plant::Plant& plant) {
  called(t, switches, output);
  track_capacity(plant);
  accuracy_.pumped_volume_estimate = monitor_.pumped_bands();
}

void FlowCheck::plant_changed() {
  probe_.reset();
  unseen_change_ = true;
  model_at_change_ = controller_.model();
}

bool FlowCheck::learned_since_change() const {
  const auto& now = controller_.model();
  if (!now || !model_at_change_) return now.has_value();
  return now->mu_star != model_at_change_->mu_star ||
         now->delta_star != model_at_change_->delta_star ||
         now->time_constant != model_at_change_->time_constant;
}

void FlowCheck::interval(Seconds dt, double output, const plant::Plant& plant) {
  if (!(dt > 0.0)) return;
  track_capacity(plant);
  reach_limit(dt, output, plant);
  now_ += dt;
  accuracy_.pumped_volume_truth += plant.pump_flow(output) * dt / band_;
  const bool constant = controller_.phase() == control::Phase::kConstant;
  if (constant && !was_constant_ && learned_since_change()) unseen_change_ = false;
  was_constant_ = constant;
  const auto& model_flows = monitor_.flows();
  if (!model_flows || !constant) return;
  if (unseen_change_) {
    accuracy_.unseen_change_time += dt;
    return;
  }
  compare(dt, output, plant, *model_flows);
}

void FlowCheck::track_capacity(const plant::Plant& plant) {
  const double truth = plant.pump_flow(controller_.range().max);
  if (monitor_.commissioned_gain() && !commissioned_truth_) commissioned_truth_ = truth;
  if (!commissioned_truth_) return;
  const double share = truth / *commissioned_truth_;
  const bool constant = controller_.phase() == control::Phase::kConstant;
  if (constant && !was_constant_for_capacity_) entry_shares_.emplace_back(now_, share);
  was_constant_for_capacity_ = constant;
  const control::FlowMonitorParams shares;
  const bool changed = share < shares.capacity_low_share || share > shares.capacity_high_share;
  if (changed && !accuracy_.capacity_changed_at) {
    accuracy_.capacity_changed_at = now_;
    cycles_at_change_ = controller_.completed_cycles();
    model_at_capacity_change_ = controller_.model();
  }
  if (accuracy_.capacity_changed_at && !accuracy_.capacity_change_learnt) {
    const auto& model = controller_.model();
    accuracy_.capacity_change_learnt =
        model &&
        (!model_at_capacity_change_ || model->delta_star != model_at_capacity_change_->delta_star ||
         model->mu_star != model_at_capacity_change_->mu_star);
  }
  if (monitor_.capacity_change() == control::CapacityChange::kNone ||
      accuracy_.capacity_warning_at) {
    return;
  }
  accuracy_.capacity_warning_at = now_;
  // The truth when the model that showed the change was held, not when it was believed.
  accuracy_.capacity_true_share_at_warning = share;
  // now_ sums the intervals, the monitor has the calls' times: they differ by rounding.
  const Seconds seen = monitor_.capacity_change_seen_at();
  const Seconds rounding = 1e-9 * std::max(1.0, std::abs(seen));
  for (const auto& [at, entry_share] : entry_shares_) {
    if (at <= seen + rounding) accuracy_.capacity_true_share_at_warning = entry_share;
  }
  if (accuracy_.capacity_changed_at) {
    accuracy_.capacity_warning_cycles = controller_.completed_cycles() - cycles_at_change_;
  }
}

void FlowCheck::compare(Seconds dt, double output, const plant::Plant& plant,
                        const control::FlowModel& flows) {
  if (!probe_) probe_ = plant.clone();
  const double external_estimate = flows.external_flow() * band_;
  const double pump_estimate = flows.pump_flow(output) * band_;
  const double pump_error = relative_error(pump_estimate, plant.pump_flow(output));
  const Seconds step = dt / kSamplesPerInterval;
  for (int i = 0; i < kSamplesPerInterval; ++i) {
    probe_->set_level(plant.level_after((i + 0.5) * step, output));
    const double external_error = relative_error(external_estimate, probe_->external_flow());
    external_error_integral_ += external_error * step;
    accuracy_.external_flow_max_error = std::max(accuracy_.external_flow_max_error, external_error);
  }
  pump_error_integral_ += pump_error * dt;
  accuracy_.pump_flow_max_error = std::max(accuracy_.pump_flow_max_error, pump_error);
  accuracy_.compared_time += dt;
  accuracy_.external_flow_mean_error = external_error_integral_ / accuracy_.compared_time;
  accuracy_.pump_flow_mean_error = pump_error_integral_ / accuracy_.compared_time;
  probe_->set_level(plant.level_after(dt, output));
  accuracy_.pumped_volume_estimate = monitor_.pumped_bands();
  accuracy_.external_flow_estimate = external_estimate;
  accuracy_.external_flow_truth = probe_->external_flow();
  const double full = controller_.range().max;
  accuracy_.pump_capacity_estimate = flows.pump_flow(full) * band_;
  accuracy_.pump_capacity_truth = plant.pump_flow(full);
}

}  // namespace abcd::sim
