#include "abcd/control/float_diagnosis.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <span>
#include <stdexcept>
#include <utility>

#include "abcd/protocol/values.hpp"

namespace abcd::control {
namespace {

namespace diagnosis = protocol::diagnosis;

constexpr int kLower = 0;
constexpr int kUpper = 1;
constexpr int kLowAlarm = 2;
constexpr int kHighAlarm = 3;
constexpr std::array<const char*, 4> kInputNames{"lower switch", "upper switch", "low alarm float",
                                                 "high alarm float"};

const char* input_name(int input) {
  return kInputNames.at(static_cast<std::size_t>(input));
}

const char* wet_or_dry(bool wet) {
  return wet ? "wet" : "dry";
}

void require(bool condition, const char* field, const char* rule) {
  if (!condition) throw std::invalid_argument(std::string(field) + " " + rule);
}

// The text of a finding, on the stack until it is kept.
template <typename... Args>
std::string format(const char* pattern, Args... args) {
  std::array<char, 200> text{};
  const int n = std::snprintf(text.data(), text.size(), pattern, args...);
  return n > 0 ? std::string(text.data()) : std::string(pattern);
}

}  // namespace

void FloatDiagnosisParams::validate() const {
  require(stuck_changes >= 2, "diagnosis.stuck_changes", "must be >= 2");
  require(chatter_changes >= 2, "diagnosis.chatter_changes", "must be >= 2");
  require(chatter_window_s > 0.0, "diagnosis.chatter_window_s", "must be positive");
  require(backflow_ratio > 0.0 && backflow_ratio < 1.0, "diagnosis.backflow_ratio",
          "must be in (0, 1)");
  require(backflow_repeats >= 1, "diagnosis.backflow_repeats", "must be >= 1");
}

FloatDiagnosis::FloatDiagnosis(FloatDiagnosisParams params, Seconds debounce_s, ActuatorRange range,
                               Duty duty)
    : params_(params), debounce_s_(debounce_s), range_(range), duty_(duty) {
  params_.validate();
  for (QuickChanges& quick : quick_) {
    quick.times.assign(static_cast<std::size_t>(params_.chatter_changes), 0.0);
  }
}

void FloatDiagnosis::on_switches(Seconds t, const FloatReading& reading) {
  const std::array<std::optional<bool>, 4> now{reading.switches.lower, reading.switches.upper,
                                               reading.low_alarm_wet, reading.high_alarm_wet};
  for (int input = 0; input < 4; ++input) {
    const auto& was = state_.at(static_cast<std::size_t>(input));
    const auto& is = now.at(static_cast<std::size_t>(input));
    if (is && was && *is != *was) on_change(t, input, *is);
  }
  // Only a reading can be told apart from a lost one: a float not reported keeps its state.
  for (std::size_t input = 0; input < now.size(); ++input) {
    if (now.at(input)) state_.at(input) = now.at(input);
  }
  if (reading.switches.impossible()) {
    name(t, diagnosis::kSwitchOrder,
         "the upper switch is wet while the lower one is dry: one of them is stuck or wired "
         "the wrong way round");
  }
}

void FloatDiagnosis::on_change(Seconds t, int input, bool wet) {
  auto& last = last_change_.at(static_cast<std::size_t>(input));
  const bool quick = t - last < debounce_s_;
  last = t;
  if (input <= kUpper && quick) count_quick_change(t, input);
  // A bounce moves no level: it is no evidence that the level passed a neighbour, nor a
  // return through the zone.
  if (quick) return;
  if (input <= kUpper) watch_retrip(t, input, wet);
  count_for_stuck(t, input);
}

void FloatDiagnosis::count_for_stuck(Seconds t, int input) {
  if (input <= kUpper) neighbour_changes_.at(static_cast<std::size_t>(input)) = 0;
  // The lower switch's neighbours are the upper switch and the low alarm float below it; the
  // upper's, the lower switch and the high alarm float above it. Neither float can change
  // without the level passing the switch between them and the band.
  const int stayed = (input == kUpper || input == kLowAlarm) ? kLower : kUpper;
  int& changes = neighbour_changes_.at(static_cast<std::size_t>(stayed));
  if (++changes < params_.stuck_changes) return;
  const bool wet = state_.at(static_cast<std::size_t>(stayed)).value_or(false);
  const std::uint8_t bit = stayed == kLower ? diagnosis::kLowerStuck : diagnosis::kUpperStuck;
  name(t, bit,
       format("the %s stayed %s while the %s and the %s changed %d times", input_name(stayed),
              wet_or_dry(wet), input_name(stayed == kLower ? kUpper : kLower),
              input_name(stayed == kLower ? kLowAlarm : kHighAlarm), changes));
}

void FloatDiagnosis::count_quick_change(Seconds t, int input) {
  QuickChanges& quick = quick_.at(static_cast<std::size_t>(input));
  const std::size_t size = quick.times.size();
  quick.times.at(quick.next) = t;
  quick.next = (quick.next + 1) % size;
  quick.count = std::min(quick.count + 1, size);
  if (quick.count < size) return;
  const Seconds oldest = quick.times.at(quick.next);  // the ring is full: next is the oldest
  if (t - oldest > params_.chatter_window_s) return;
  name(t, diagnosis::kChatter,
       format("the %s changed %zu times within %.3g s, each within debounce_s (%.3g s) of its "
              "previous change",
              input_name(input), size, t - oldest, debounce_s_));
}

void FloatDiagnosis::on_output(Seconds t, double output, const std::optional<LearnedModel>& model) {
  const double floor = std::max(range_.effective_floor(), model ? model->dead_input : 0.0);
  const bool stopped = output <= floor;
  const bool stopping = stopped && !stopped_ && output_known_;
  stopped_ = stopped;
  output_known_ = true;
  if (!stopped) {
    stop_.reset();  // running again before the re-trip: nothing measured
    return;
  }
  // Only the first stop after a switch changed is that switch's: a pump that ran on and
  // stopped again left no switch.
  if (!stopping || !switch_before_stop_) return;
  switch_before_stop_ = false;
  const bool wet = state_.at(static_cast<std::size_t>(last_changed_)).value_or(false);
  stop_ = Stop{last_changed_, wet, t, rate_at(last_changed_, model)};
}

double FloatDiagnosis::rate_at(int input, const std::optional<LearnedModel>& model) const {
  if (!model || !(model->delta_star > 0.0)) return 1.0;
  const double stopped = model->effective(range_.min);
  double rate = 0.0;
  if (!model->integrating()) {
    // In the filling orientation an emptying plant's lower switch is the upper point.
    const bool upper_point = (input == kUpper) == (duty_ == Duty::kFill);
    const double point = model->mu_star + (upper_point ? model->delta_star : -model->delta_star);
    rate = std::abs(point - stopped) / model->time_constant;
  } else if (model->crossing_effort > 0.0) {
    rate = std::abs(model->mu_star - stopped) * 2.0 * model->delta_star / model->crossing_effort;
  }
  return std::isfinite(rate) && rate > 0.0 ? rate : 1.0;
}

void FloatDiagnosis::watch_retrip(Seconds t, int input, bool wet) {
  last_changed_ = input;
  switch_before_stop_ = true;
  if (!stop_ || !stopped_ || stop_->input != input || wet == stop_->wet) return;
  const Seconds retrip = t - stop_->at;
  judge_retrip(t, input, retrip);
  stop_.reset();
}

void FloatDiagnosis::judge_retrip(Seconds t, int input, Seconds retrip) {
  Retrips& seen = retrips_.at(static_cast<std::size_t>(input));
  const double zone = retrip * stop_->rate;
  const auto earlier = std::span(seen.zones).first(std::min(seen.count, kBackflowHistory));
  if (!earlier.empty()) {
    const double reference = *std::min_element(earlier.begin(), earlier.end());
    if (zone < params_.backflow_ratio * reference) {
      if (++seen.short_in_a_row >= params_.backflow_repeats) {
        name(t, diagnosis::kBackflow,
             format("the %s tripped again %.3g s after the pump stopped, %d times in a row "
                    "under %.2g of the earlier re-trips: the check valve lets the column run back",
                    input_name(input), retrip, seen.short_in_a_row, params_.backflow_ratio));
      }
      return;
    }
  }
  seen.short_in_a_row = 0;
  seen.zones.at(seen.count % kBackflowHistory) = zone;
  ++seen.count;
}

void FloatDiagnosis::name(Seconds t, std::uint8_t condition, std::string cause) {
  if ((conditions_ & condition) != 0) return;
  conditions_ = static_cast<std::uint8_t>(conditions_ | condition);
  findings_.push_back({condition, t, std::move(cause)});
}

std::vector<FloatFinding> FloatDiagnosis::take_findings() {
  return std::exchange(findings_, {});
}

void FloatDiagnosis::clear() {
  conditions_ = 0;
  neighbour_changes_ = {};
  for (QuickChanges& quick : quick_) {
    quick.count = 0;
    quick.next = 0;
  }
  // The earlier re-trips stay: they are the float's normal, which a check valve that still
  // leaks must be named against again.
  for (Retrips& seen : retrips_) seen.short_in_a_row = 0;
  stop_.reset();
  switch_before_stop_ = false;
}

}  // namespace abcd::control
