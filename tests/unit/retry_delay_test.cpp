// How long abcd-bridge waits before trying the broker again: 1 s, doubled after each failure
// up to 30 s, and 1 s again after an accepted connection.
#include "abcd/bridge/retry_delay.hpp"

#include <gtest/gtest.h>

#include <vector>

namespace abcd::bridge {
namespace {

using std::chrono::seconds;

TEST(RetryDelay, DoublesAfterEachFailureUpToThirtySeconds) {
  RetryDelay delay;
  std::vector<seconds> waits;
  waits.reserve(8);
  for (int i = 0; i < 8; ++i) waits.push_back(delay.after_failure());
  EXPECT_EQ(waits, (std::vector<seconds>{seconds(1), seconds(2), seconds(4), seconds(8),
                                         seconds(16), seconds(30), seconds(30), seconds(30)}));
}

TEST(RetryDelay, AnAcceptedConnectionStartsAgainFromOneSecond) {
  RetryDelay delay;
  (void)delay.after_failure();
  (void)delay.after_failure();
  (void)delay.after_failure();
  delay.on_connected();
  EXPECT_EQ(delay.after_failure(), seconds(1));
  EXPECT_EQ(delay.after_failure(), seconds(2));
}

}  // namespace
}  // namespace abcd::bridge
