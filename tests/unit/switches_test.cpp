#include "abcd/plant/switches.hpp"

#include <gtest/gtest.h>

namespace abcd::plant {
namespace {

TEST(FloatSwitches, HysteresisFollowsTheSeedsEquation2) {
  FloatSwitches switches({217.5, 2.5}, {247.5, 2.5});
  switches.reset(200.0);
  EXPECT_EQ(switches.reported(), (SwitchState{false, false}));
  EXPECT_DOUBLE_EQ(switches.next_toggle_level(FloatSwitches::kLower), 220.0);
  switches.toggle(FloatSwitches::kLower, 1.0);
  EXPECT_EQ(switches.reported(), (SwitchState{true, false}));
  EXPECT_DOUBLE_EQ(switches.next_toggle_level(FloatSwitches::kLower), 215.0);
  EXPECT_DOUBLE_EQ(switches.band_span(), 35.0);
  EXPECT_DOUBLE_EQ(switches.band_centre(), 232.5);
}

TEST(FloatSwitches, ResetInsideAHysteresisZoneComparesWithTheSetpoint) {
  FloatSwitches switches({217.5, 2.5}, {247.5, 2.5});
  switches.reset(218.0);
  EXPECT_EQ(switches.reported(), (SwitchState{true, false}));
  switches.reset(251.0);
  EXPECT_EQ(switches.reported(), (SwitchState{true, true}));
}

TEST(FloatSwitches, BounceChattersAndSettlesInTheNewState) {
  SwitchNoise noise;
  noise.bounce = 0.2;
  FloatSwitches switches({217.5, 2.5}, {247.5, 2.5}, noise);
  switches.reset(230.0);
  switches.toggle(FloatSwitches::kUpper, 10.0);
  int changes = 0;
  bool last = switches.reported().upper;
  while (switches.next_bounce() != kNever) {
    const Seconds at = switches.next_bounce();
    EXPECT_GE(at, 10.0);
    EXPECT_LE(at, 10.2);
    switches.apply_bounce(at);
    if (switches.reported().upper != last) ++changes;
    last = switches.reported().upper;
  }
  EXPECT_GT(changes, 0);
  EXPECT_EQ(changes % 2, 0);
  EXPECT_TRUE(switches.reported().upper);
}

TEST(FloatSwitches, JitteredThresholdsStayAheadOfTheLevel) {
  SwitchNoise noise;
  noise.level_std = 5.0;  // larger than the hysteresis on purpose
  noise.seed = 7;
  FloatSwitches switches({217.5, 2.5}, {247.5, 2.5}, noise);
  switches.reset(200.0);
  for (int i = 0; i < 200; ++i) {
    const double level = switches.next_toggle_level(FloatSwitches::kLower);
    const bool was_on = switches.settled().lower;
    switches.toggle(FloatSwitches::kLower, i);
    const double next = switches.next_toggle_level(FloatSwitches::kLower);
    if (was_on) {
      EXPECT_GT(next, level);  // now off: turns on above where it turned off
    } else {
      EXPECT_LT(next, level);
    }
  }
}

TEST(FloatSwitches, RejectsSwappedSwitches) {
  EXPECT_THROW(FloatSwitches({247.5, 2.5}, {217.5, 2.5}), std::invalid_argument);
  EXPECT_THROW(FloatSwitches({217.5, -1.0}, {247.5, 2.5}), std::invalid_argument);
}

TEST(FloatSwitches, AStuckSwitchReportsWhatItDidUntilReleased) {
  FloatSwitches switches({217.5, 2.5}, {247.5, 2.5});
  switches.reset(230.0);
  switches.stick(FloatSwitches::kLower);
  EXPECT_TRUE(switches.stuck(FloatSwitches::kLower));
  switches.toggle(FloatSwitches::kLower, 1.0);  // the level fell below the switch
  EXPECT_EQ(switches.reported(), (SwitchState{true, false}));
  EXPECT_EQ(switches.settled(), (SwitchState{false, false}));
  // It still knows where its next change would be: the level's, not the report's.
  EXPECT_DOUBLE_EQ(switches.next_toggle_level(FloatSwitches::kLower), 220.0);
  switches.release(FloatSwitches::kLower);
  EXPECT_EQ(switches.reported(), (SwitchState{false, false}));
}

TEST(FloatSwitches, ChatterFlipsAtItsPeriodAndSettlesWhereItBegan) {
  FloatSwitches switches({217.5, 2.5}, {247.5, 2.5});
  switches.reset(230.0);
  switches.chatter(FloatSwitches::kUpper, 100.0, 0.2, 3.0);
  int flips = 0;
  bool last = switches.reported().upper;
  Seconds previous = 100.0;
  while (switches.next_bounce() != kNever) {
    const Seconds at = switches.next_bounce();
    EXPECT_NEAR(at - previous, 0.2, 1e-9);
    previous = at;
    switches.apply_bounce(at);
    EXPECT_NE(switches.reported().upper, last);
    last = switches.reported().upper;
    ++flips;
  }
  EXPECT_EQ(flips, 14);  // the even number that fits in 3 s
  EXPECT_FALSE(switches.reported().upper);
  EXPECT_EQ(switches.reported().lower, true) << "the other switch is left alone";
}

}  // namespace
}  // namespace abcd::plant
