// The two clocks a CAN program deals with: kernel receive timestamps are CLOCK_REALTIME,
// timers and deadlines are CLOCK_MONOTONIC.
#pragma once

#include <chrono>

namespace abcd::util {

[[nodiscard]] std::chrono::nanoseconds monotonic_now();
[[nodiscard]] std::chrono::nanoseconds realtime_now();
// A CLOCK_REALTIME instant on the monotonic clock, through the offset between the clocks
// now (exact unless the wall clock is stepped between the two readings).
[[nodiscard]] std::chrono::nanoseconds realtime_to_monotonic(std::chrono::nanoseconds realtime);

}  // namespace abcd::util
