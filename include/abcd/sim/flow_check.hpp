// The simulator's check of abcd's flow estimates (control/flow_estimate.hpp) against the
// plant's truth: what a site would see from two floats next to what a level sensor and a
// flow meter would have measured.
#pragma once

#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <utility>
#include <vector>

#include "abcd/control/adaptive_controller.hpp"
#include "abcd/control/flow_estimate.hpp"
#include "abcd/control/limit_forecast.hpp"
#include "abcd/plant/plant.hpp"
#include "abcd/plant/switches.hpp"

namespace abcd::sim {

// One excursion beyond a switch with a forecast of the time to the limit one band further
// out (control::LimitForecast), against when the plant's level got there.
struct LimitEpisode {
  Seconds forecast_made = 0.0;  // the first forecast of the excursion
  Seconds forecast_arrival = 0.0;
  std::optional<Seconds> reached_at;  // empty: the level came back first
  // (forecast − truth) / (truth − when it was made), for an excursion that reached it.
  [[nodiscard]] std::optional<double> relative_error() const;
};

struct FlowAccuracy {
  // Time at constant output with a model to estimate from: where the ±5 % is asked.
  Seconds compared_time = 0.0;
  // Constant output after a change of the plant that the controller has not learned from yet:
  // the estimates are those of the plant before, and are not compared.
  Seconds unseen_change_time = 0.0;
  // Relative errors (estimate / truth − 1) over that time: the time-weighted mean of their
  // magnitude and the largest.
  double external_flow_mean_error = 0.0;
  double external_flow_max_error = 0.0;
  double pump_flow_mean_error = 0.0;
  double pump_flow_max_error = 0.0;
  // Over the whole run, in band volumes.
  double pumped_volume_truth = 0.0;
  double pumped_volume_estimate = 0.0;
  // The last estimates and the truth then, in level units per second.
  double external_flow_estimate = 0.0;
  double external_flow_truth = 0.0;
  double pump_capacity_estimate = 0.0;
  double pump_capacity_truth = 0.0;
  // The pump's health (FlowMonitor's capacity warning) against the truth: when the true
  // capacity first left the shares the warning uses, when the warning came, how many cycles
  // the controller completed in between, and the true capacity then as a share of its value
  // at commissioning (a share inside the warning's shares is a false warning).
  std::optional<Seconds> capacity_changed_at;
  // The controller learnt a model after it (a change that keeps the level in the band
  // shows to no float).
  bool capacity_change_learnt = false;
  std::optional<Seconds> capacity_warning_at;
  std::optional<std::uint64_t> capacity_warning_cycles;
  double capacity_true_share_at_warning = 1.0;

  // A pump that changed by no more than this share is unchanged: a warning then is false.
  static constexpr double kUnchangedPump = 0.05;
  [[nodiscard]] bool false_capacity_warning() const;
  // A warning of a pump that changed, but by less than the warning's shares.
  [[nodiscard]] bool early_capacity_warning() const;

  [[nodiscard]] std::optional<double> pumped_volume_error() const;
  std::vector<LimitEpisode> limit_episodes;
  // Excursions that reached the limit with no forecast made before.
  std::size_t limits_reached_unforecast = 0;
};

// The flow figures of many runs (a sweep's class): how many met ±5 % on the flows at constant
// output and ±3 % on the pumped volume, and the spread of the errors.
class FlowErrors {
 public:
  static constexpr double kFlowTolerance = 0.05;
  static constexpr double kVolumeTolerance = 0.03;
  // A pump's capacity change is to be warned of within this many cycles.
  static constexpr double kWarningCycles = 3.0;
  // A time to the limit within this share of the time it took.
  static constexpr double kLimitTolerance = 0.2;

  void add(const std::optional<FlowAccuracy>& flows);
  [[nodiscard]] nlohmann::json to_json() const;

 private:
  std::vector<double> external_max_;
  std::vector<double> pump_max_;
  std::vector<double> volume_;  // magnitudes
  std::size_t without_comparison_ = 0;
  std::size_t capacity_changes_ = 0;
  std::vector<double> warning_cycles_;
  std::size_t false_warnings_ = 0;
  std::size_t early_warnings_ = 0;
  std::vector<double> limit_errors_;  // magnitudes
  std::size_t limit_forecasts_ = 0;
  std::size_t limits_not_reached_ = 0;
  std::size_t limits_unforecast_ = 0;
};

class FlowCheck {
 public:
  // `low` and `high`: the switching points, in the plant's level units. The time to the
  // limit is checked against limits one band beyond them.
  FlowCheck(const control::AdaptiveController& controller, double low, double high);

  // The plant moves from its present level over dt under `output`.
  void interval(Seconds dt, double output, const plant::Plant& plant);
  // The scenario's alarm floats, which tell the forecast where the level is beyond the band.
  void set_alarm_floats(const std::optional<plant::SwitchPoint>& low,
                        const std::optional<plant::SwitchPoint>& high);
  // An alarm float went into alarm (the high one wet, the low one dry), before the controller
  // call at that time.
  void alarm_float_reached(bool high);
  // A scheduled change: the plant's parameters are not those of the last probe.
  void plant_changed();
  // After every controller call, with the switches it was given and the output it chose.
  void called(Seconds t, SwitchState switches, double output);
  // The end of the run: the last interval counted.
  void finish(Seconds t, SwitchState switches, double output, const plant::Plant& plant);
  [[nodiscard]] const FlowAccuracy& accuracy() const { return accuracy_; }

 private:
  [[nodiscard]] bool learned_since_change() const;
  void track_capacity(const plant::Plant& plant);
  void compare(Seconds dt, double output, const plant::Plant& plant,
               const control::FlowModel& flows);

  void track_limit(Seconds t);
  void reach_limit(Seconds dt, double output, const plant::Plant& plant);

  const control::AdaptiveController& controller_;
  double low_;
  double high_;
  double band_;
  control::FlowMonitor monitor_;
  control::LimitForecast limits_;
  bool episode_open_ = false;  // outside the band, with a forecast or reached
  bool reached_unforecast_ = false;
  Seconds now_ = 0.0;
  std::optional<double> commissioned_truth_;
  std::uint64_t cycles_at_change_ = 0;
  std::optional<control::LearnedModel> model_at_capacity_change_;
  bool was_constant_for_capacity_ = false;
  // The true capacity's share at each constant entry since commissioning.
  std::vector<std::pair<Seconds, double>> entry_shares_;
  // A copy of the plant to ask for its truth at levels inside an interval.
  std::unique_ptr<plant::Plant> probe_;
  FlowAccuracy accuracy_;
  bool was_constant_ = false;
  // The plant changed and the controller has learned nothing since: the floats have not told
  // it (a change that keeps the level in the band never does).
  bool unseen_change_ = false;
  std::optional<control::LearnedModel> model_at_change_;
  double external_error_integral_ = 0.0;
  double pump_error_integral_ = 0.0;
};

}  // namespace abcd::sim
