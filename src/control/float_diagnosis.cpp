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
  require(stuck_float_changes >= 0, "diagnosis.stuck_float_changes", "must be >= 0");
  require(stuck_switch_changes >= 0, "diagnosis.stuck_switch_changes", "must be >= 0");
  require(chatter_changes >= 2, "diagnosis.chatter_changes", "must be >= 2");
  require(chatter_window_s > 0.0, "diagnosis.chatter_window_s", "must be positive");
  require(backflow_ratio > 0.0 && backflow_ratio < 1.0, "diagnosis.backflow_ratio",
          "must be in (0, 1)");
  require(backflow_repeats >= 1, "diagnosis.backflow_repeats", "must be >= 1");
}

FloatDiagnosis::FloatDiagnosis(FloatDiagnosisParams params, Seconds debounce_s, ActuatorRange range)
    : params_(params), debounce_s_(debounce_s), range_(range) {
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
  // Under a constant output the level is monotone: a switch that changes back without the
  // output having changed since its previous change did not follow the level. One that the
  // output turned back (a fast plant, the controller's own reversal at the switch) did.
  const bool unexplained = quick && output_changed_ < last;
  last = t;
  // A bounce moves no level: it is no evidence that the level passed a neighbour, and what
  // it flipped first was no return through the zone.
  if (unexplained) {
    if (input > kUpper) return;
    count_quick_change(t, input);
    if (stop_ && stop_->input == input) stop_->retrip_at.reset();
    return;
  }
  if (input <= kUpper) watch_retrip(t, input, wet);
  count_for_stuck(t, input);
}

void FloatDiagnosis::count_for_stuck(Seconds t, int input) {
  if (input <= kUpper) {
    auto& own = neighbours_.at(static_cast<std::size_t>(input));
    own = {};
  }
  // The lower switch's neighbours are the upper switch and the low alarm float below it; the
  // upper's, the lower switch and the high alarm float above it. An alarm float cannot
  // change while the switch beside it says the level is on the band's side of it (the lower
  // wet, the upper dry); the other switch can (a level held in the band that leaves it at
  // one side only, as a water tower's does every morning), so its count is off unless
  // configured.
  const int stayed = (input == kUpper || input == kLowAlarm) ? kLower : kUpper;
  const bool alarm_float = input >= kLowAlarm;
  const bool band_side =
      state_.at(static_cast<std::size_t>(stayed)).value_or(stayed == kUpper) == (stayed == kLower);
  if (alarm_float && !band_side) return;
  Neighbours& seen = neighbours_.at(static_cast<std::size_t>(stayed));
  int& changes = alarm_float ? seen.alarm_float : seen.other_switch;
  const int limit = alarm_float ? params_.stuck_float_changes : params_.stuck_switch_changes;
  if (limit <= 0 || ++changes < limit) return;
  const bool wet = state_.at(static_cast<std::size_t>(stayed)).value_or(false);
  const std::uint8_t bit = stayed == kLower ? diagnosis::kLowerStuck : diagnosis::kUpperStuck;
  name(t, bit,
       format("the %s stayed %s while the %s changed %d times", input_name(stayed), wet_or_dry(wet),
              input_name(input), changes));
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
  if (!output_known_ || output != output_) output_changed_ = t;
  output_ = output;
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
  // A stop long after the switch is the controller's later choice, not the switch's: the
  // level may be on its way back already.
  if (t - last_change_.at(static_cast<std::size_t>(last_changed_)) > kStopLink) return;
  const bool wet = state_.at(static_cast<std::size_t>(last_changed_)).value_or(false);
  stop_ = Stop{last_changed_, wet, last_change_.at(static_cast<std::size_t>(last_changed_))};
}

void FloatDiagnosis::watch_retrip(Seconds t, int input, bool wet) {
  last_changed_ = input;
  switch_before_stop_ = true;
  if (!stop_ || !stopped_) return;
  if (stop_->input == input && wet != stop_->wet && !stop_->retrip_at) {
    stop_->retrip_at = t;
  } else if (stop_->input != input && stop_->retrip_at) {
    // The other switch, still stopped: the traverse of the band is complete.
    judge_retrip(t, stop_->input);
    stop_.reset();
  }
}

void FloatDiagnosis::judge_retrip(Seconds t, int input) {
  // The share of the traverse spent in the switch's own zone: a higher inflow or demand
  // shortens both alike, a column running back only the first.
  const Seconds retrip = *stop_->retrip_at - stop_->at;
  const double share = retrip / (t - stop_->at);
  Retrips& seen = retrips_.at(static_cast<std::size_t>(input));
  const auto earlier = std::span(seen.shares).first(std::min(seen.count, kBackflowHistory));
  if (!earlier.empty()) {
    const double reference = *std::min_element(earlier.begin(), earlier.end());
    if (share < params_.backflow_ratio * reference) {
      if (++seen.short_in_a_row >= params_.backflow_repeats) {
        name(t, diagnosis::kBackflow,
             format("the %s tripped again %.3g s after the pump stopped (%.2g of the way to the "
                    "%s, the earlier stops at least %.2g), %d stop%s in a row: the check valve "
                    "lets the column run back",
                    input_name(input), retrip, share, input_name(input == kLower ? kUpper : kLower),
                    reference, seen.short_in_a_row, seen.short_in_a_row == 1 ? "" : "s"));
      }
      return;
    }
  }
  seen.short_in_a_row = 0;
  seen.shares.at(seen.count % kBackflowHistory) = share;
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
  neighbours_ = {};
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
