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
#include "abcd/core/types.hpp"

namespace abcd::control {

struct FloatDiagnosisParams {
  // A switch that stayed while the alarm float beside it (outside the band) changed this
  // many times is stuck; so is one that stayed while the other switch changed
  // stuck_switch_changes times. 0: not judged.
  int stuck_float_changes = 2;
  int stuck_switch_changes = 0;
  // This many changes, each within debounce_s of that switch's previous change, inside the
  // window: chatter.
  int chatter_changes = 10;
  Seconds chatter_window_s = 60.0;
  // After a stop, the switch the pump left tripping again within a share of the traverse to
  // the other switch below this ratio of the earlier stops' share, this many stops in a row:
  // backflow.
  double backflow_ratio = 0.1;
  int backflow_repeats = 1;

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
  // The switches are the physical ones, whatever the duty: a sump's are not mirrored.
  FloatDiagnosis(FloatDiagnosisParams params, Seconds debounce_s, ActuatorRange range);

  void on_switches(Seconds t, const FloatReading& reading);
  // The output applied from t on, and the controller's model then: at or below its dead
  // input the pump is as good as stopped.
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
  // A stop this long after a switch changed is still that switch's (a slew ramp).
  static constexpr Seconds kStopLink = 5.0;

  // Where a change of each input counts: the control switches 0 (lower), 1 (upper), the low
  // and the high alarm float 2 and 3.
  void on_change(Seconds t, int input, bool wet);
  void count_for_stuck(Seconds t, int input);
  void count_quick_change(Seconds t, int input);
  void watch_retrip(Seconds t, int input, bool wet);
  void judge_retrip(Seconds t, int input);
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
    Seconds at = 0.0;  // when the switch changed
    std::optional<Seconds> retrip_at = std::nullopt;
  };
  struct Retrips {
    std::array<double, kBackflowHistory> shares{};  // re-trip / traverse to the other switch
    std::size_t count = 0;
    int short_in_a_row = 0;
  };

  FloatDiagnosisParams params_;
  Seconds debounce_s_;
  ActuatorRange range_;
  std::uint8_t conditions_ = 0;
  std::vector<FloatFinding> findings_;
  std::array<std::optional<bool>, 4> state_;
  std::array<Seconds, 4> last_change_{-kNever, -kNever, -kNever, -kNever};
  // Per control switch: its neighbours' changes since it last changed.
  struct Neighbours {
    int other_switch = 0;
    int alarm_float = 0;
  };
  std::array<Neighbours, 2> neighbours_{};
  std::array<QuickChanges, 2> quick_;
  bool stopped_ = false;
  bool output_known_ = false;
  double output_ = 0.0;
  Seconds output_changed_ = -kNever;
  int last_changed_ = kNone;         // the control switch that changed last
  bool switch_before_stop_ = false;  // it changed after the last stop
  std::optional<Stop> stop_;
  std::array<Retrips, 2> retrips_;
};

}  // namespace abcd::control
