// The two float switches of the seed's (2), with optional jitter and contact bounce.
#pragma once

#include <array>
#include <cstdint>
#include <deque>
#include <random>

#include "abcd/core/types.hpp"

namespace abcd::plant {

struct SwitchPoint {
  double setpoint = 0.0;    // w
  double hysteresis = 0.0;  // h: turns on above w + h, off below w − h

  [[nodiscard]] double on_level() const { return setpoint + hysteresis; }
  [[nodiscard]] double off_level() const { return setpoint - hysteresis; }
  friend bool operator==(const SwitchPoint&, const SwitchPoint&) = default;
};

struct SwitchNoise {
  // The level at which a switch changes state jitters by N(0, σ) from one switching to the
  // next: the event-driven form of measurement noise on the level.
  double level_std = 0.0;
  // After every change the contact chatters for up to this long (an even number of extra
  // changes, so that it settles in the new state).
  Seconds bounce = 0.0;
  std::uint64_t seed = 1;
  friend bool operator==(const SwitchNoise&, const SwitchNoise&) = default;
};

class FloatSwitches {
 public:
  static constexpr int kLower = 0;
  static constexpr int kUpper = 1;

  // Throws std::invalid_argument unless lower.w < upper.w and both h ≥ 0.
  FloatSwitches(SwitchPoint lower, SwitchPoint upper, SwitchNoise noise = {});

  // Puts both switches in the state a level would give them (inside a hysteresis zone: the
  // state it has when the liquid came from below).
  void reset(double level);
  [[nodiscard]] SwitchState reported() const { return {reported_[0], reported_[1]}; }
  [[nodiscard]] SwitchState settled() const { return {state_[0], state_[1]}; }
  // The level at which switch i changes its settled state next.
  [[nodiscard]] double next_toggle_level(int i) const { return threshold_[index(i)]; }
  // The level reached switch i's toggle level at time t.
  void toggle(int i, Seconds t);
  [[nodiscard]] Seconds next_bounce() const;
  void apply_bounce(Seconds t);
  // A level that jumped at time t (a column running back) toggles every switch whose toggle
  // level it passed; whether any did.
  bool toggle_passed(double level, Seconds t);

  // Fault injection. A stuck switch goes on reporting what it reports now, whatever the
  // level does (a float hung up on its cable, greased solid), until released.
  void stick(int i);
  void release(int i);
  [[nodiscard]] bool stuck(int i) const { return stuck_[index(i)]; }
  // Waves at the float: from t on, switch i's report flips every `period` s for `duration` s
  // and settles in the state it had (cut short, as bounce is, when the level crosses it).
  void chatter(int i, Seconds t, Seconds period, Seconds duration);
  // The waves no longer reach switch i: its chatter ends, and it reports its state again.
  void calm(int i);

  // ȳ, y̲, H and y* of the seed.
  [[nodiscard]] double band_low() const { return points_[0].off_level(); }
  [[nodiscard]] double band_high() const { return points_[1].on_level(); }
  [[nodiscard]] double band_span() const { return band_high() - band_low(); }
  [[nodiscard]] double band_centre() const { return 0.5 * (band_low() + band_high()); }
  [[nodiscard]] const SwitchPoint& point(int i) const { return points_[index(i)]; }

 private:
  struct Chatter {
    Seconds at;
    int which;
  };
  static std::size_t index(int i) { return static_cast<std::size_t>(i); }
  void arm(int i, double current_level);
  void schedule_chatter(int i, Seconds at);

  std::array<SwitchPoint, 2> points_;
  SwitchNoise noise_;
  std::mt19937_64 random_;
  std::array<bool, 2> state_{};
  std::array<bool, 2> reported_{};
  std::array<double, 2> threshold_{};
  std::array<bool, 2> stuck_{};
  std::deque<Chatter> chatter_;
};

}  // namespace abcd::plant
