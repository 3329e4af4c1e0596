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
// makes it days old. Such a stamp is taken as now (as of the last tick): no frame arrives after it
// is read, and none older than the watchdog's 5 s (abcd@.service's WatchdogSec) is still in a
// queue: a process stalled that long has been failed safe and restarted. A smaller step forward
// still moves a frame queued across it back by the step.
inline constexpr std::chrono::seconds kOldestPlausibleStamp{5};
//
// The offset is read from the coarse clocks, which the vDSO serves from the last tick's
// values: no system call, where the precise clocks cost two on a clock source the vDSO cannot
// read (an HPET, as under qemu), on the path from a switch change to the pump's answer. Both
// coarse clocks are of one tick, so their difference is the offset itself; only "now" is up
// to a tick behind, and a stamp that much ahead of it is a fresh one.
[[nodiscard]] std::chrono::nanoseconds realtime_to_monotonic(std::chrono::nanoseconds realtime);
// The same, with both clocks read at one instant (`real_now`, `mono_now`), to within
// `resolution` before the latest stamp.
[[nodiscard]] std::chrono::nanoseconds realtime_to_monotonic(
    std::chrono::nanoseconds realtime, std::chrono::nanoseconds real_now,
    std::chrono::nanoseconds mono_now,
    std::chrono::nanoseconds resolution = std::chrono::nanoseconds::zero());

// Both clocks as of the last tick, read between the same two ticks.
struct CoarseInstant {
  std::chrono::nanoseconds realtime;
  std::chrono::nanoseconds monotonic;
};
[[nodiscard]] CoarseInstant coarse_now();
// How far the coarse clocks may be behind the precise ones: a few ticks, so that a tick
// that comes late (an idle system's) still counts as one.
[[nodiscard]] std::chrono::nanoseconds coarse_lag();

}  // namespace abcd::util
