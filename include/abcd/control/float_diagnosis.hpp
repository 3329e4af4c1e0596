// What the switching times say of the floats and the check valve, as pure logic fed with
// times like the controller: a float that stays while the others move (stuck), an order of
// states that no level gives, chatter that the debounce does not absorb, and a switch that
// trips again right after a stop (backflow through the check valve). Each is a bit of
// protocol::diagnosis, latched until clear(); none changes what the controller does.
// docs/algorithm.md, "Float and valve diagnosis", has the rules and their thresholds.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "abcd/control/identification.hpp"
#include "abcd/control/types.hpp"

namespace abcd::control {

struct FloatDiagnosisParams {
  // A switch that stayed while its neighbours (the other switch, the alarm float on its
  // side) changed this many times is stuck.
  int stuck_changes = 8;
  // This many changes, each within debounce_s of that switch's previous change, inside the
  // window: chatter.
  int chatter_changes = 10;
  Seconds chatter_window_s = 60.0;
  // A re-trip after a stop shorter than this share of the earlier ones, this many stops in a
  // row: backflow.
  double backflow_ratio = 0.25;
  int backflow_repeats = 2;

  // Throws std::invalid_argument naming the offending field.
  void validate() const;
  friend bool operator==(const FloatDiagnosisParams&, const FloatDiagnosisParams&) = default;
};

// One switch frame: the control switches and, where fitted, the alarm floats.
struct FloatReading {
  SwitchState switches;
  std::optional<bool> low_alarm_wet;
  std::optional<bool> high_alarm_wet;
};

// A condition named, with the time and the evidence, for the journal.
struct FloatFinding {
  std::uint8_t condition = 0;  // a protocol::diagnosis bit
  Seconds t = 0.0;
  std::string cause;
};

class FloatDiagnosis {
 public:
  // debounce_s is the controller's: what it calls chatter, this counts.
  FloatDiagnosis(FloatDiagnosisParams params, Seconds debounce_s, ActuatorRange range, Duty duty);

  void on_switches(Seconds t, const FloatReading& reading);
  // The output applied from t on, and the controller's model then (in its filling
  // orientation, as AdaptiveController::model() gives it).
  void on_output(Seconds t, double output, const std::optional<LearnedModel>& model);
  // The clear-fault command: the conditions and the evidence toward them start again; the
  // re-trips measured before a backflow stay the reference.
  void clear();

  // protocol::diagnosis bits.
  [[nodiscard]] std::uint8_t conditions() const { return conditions_; }
  // The conditions named since the last call, once each.
  [[nodiscard]] std::vector<FloatFinding> take_findings();
  [[nodiscard]] const FloatDiagnosisParams& params() const { return params_; }

 private:
  static constexpr std::size_t kBackflowHistory = 4;
  static constexpr int kNone = -1;

  // Where a change of each input counts: the control switches 0 (lower), 1 (upper), the low
  // and the high alarm float 2 and 3.
  void on_change(Seconds t, int input, bool wet);
  void count_for_stuck(Seconds t, int input);
  void count_quick_change(Seconds t, int input);
  void watch_retrip(Seconds t, int input, bool wet);
  void judge_retrip(Seconds t, int input, Seconds retrip);
  // The level's modelled rate at the switch under the stopped pump: re-trips measured under
  // different models compare as the zone of the float they crossed. 1 without a model.
  [[nodiscard]] double rate_at(int input, const std::optional<LearnedModel>& model) const;
  void name(Seconds t, std::uint8_t condition, std::string cause);

  // Latest changes of each switch that fall in the chatter window, oldest first.
  struct QuickChanges {
    std::vector<Seconds> times;  // a ring of chatter_changes entries
    std::size_t next = 0;
    std::size_t count = 0;
  };
  // After a stop: the switch the pump left, its state then, and the re-trips seen before.
  struct Stop {
    int input = kNone;
    bool wet = false;
    Seconds at = 0.0;
    double rate = 1.0;
  };
  struct Retrips {
    std::array<double, kBackflowHistory> zones{};  // re-trip time × modelled rate
    std::size_t count = 0;
    int short_in_a_row = 0;
  };

  FloatDiagnosisParams params_;
  Seconds debounce_s_;
  ActuatorRange range_;
  Duty duty_;
  std::uint8_t conditions_ = 0;
  std::vector<FloatFinding> findings_;
  std::array<std::optional<bool>, 4> state_;
  std::array<Seconds, 4> last_change_{-kNever, -kNever, -kNever, -kNever};
  // Per control switch: neighbour changes since it last changed.
  std::array<int, 2> neighbour_changes_{};
  std::array<QuickChanges, 2> quick_;
  bool stopped_ = false;
  bool output_known_ = false;
  int last_changed_ = kNone;         // the control switch that changed last
  bool switch_before_stop_ = false;  // it changed after the last stop
  std::optional<Stop> stop_;
  std::array<Retrips, 2> retrips_;
};

}  // namespace abcd::control
