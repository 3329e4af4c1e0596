// The two clocks a CAN program deals with: kernel receive timestamps are CLOCK_REALTIME,
// timers and deadlines are CLOCK_MONOTONIC.
#pragma once

#include <chrono>

namespace abcd::util {

[[nodiscard]] std::chrono::nanoseconds monotonic_now();
[[nodiscard]] std::chrono::nanoseconds realtime_now();
// A CLOCK_REALTIME instant on the monotonic clock, through the offset between the clocks
// now (exact unless the wall clock is stepped between the two readings).
//
// A frame that waited in the socket's queue while the wall clock was stepped carries a stamp
// from before the step: one stepped back makes it lie in the future, one stepped forward
// makes it days old. Such a stamp is taken as now: no frame arrives after it is read, and
// none older than the watchdog's 5 s (abcd@.service's WatchdogSec) is still in a queue: a
// process stalled that long has been failed safe and restarted. A smaller step forward still
// moves a frame queued across it back by the step.
inline constexpr std::chrono::seconds kOldestPlausibleStamp{5};
[[nodiscard]] std::chrono::nanoseconds realtime_to_monotonic(std::chrono::nanoseconds realtime);
// The same, with both clocks' readings given.
[[nodiscard]] std::chrono::nanoseconds realtime_to_monotonic(std::chrono::nanoseconds realtime,
                                                             std::chrono::nanoseconds real_now,
                                                             std::chrono::nanoseconds mono_now);

}  // namespace abcd::util
