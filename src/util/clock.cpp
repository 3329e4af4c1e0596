#include "abcd/util/clock.hpp"

#include <algorithm>
#include <ctime>

namespace abcd::util {
namespace {

std::chrono::nanoseconds read(clockid_t clock) {
  timespec ts{};
  // Both clocks always exist on Linux; clock_gettime cannot fail for them.
  (void)clock_gettime(clock, &ts);
  return std::chrono::seconds(ts.tv_sec) + std::chrono::nanoseconds(ts.tv_nsec);
}

}  // namespace

std::chrono::nanoseconds monotonic_now() {
  return read(CLOCK_MONOTONIC);
}
std::chrono::nanoseconds realtime_now() {
  return read(CLOCK_REALTIME);
}

CoarseInstant coarse_now() {
  for (;;) {
    const auto before = read(CLOCK_MONOTONIC_COARSE);
    const auto real = read(CLOCK_REALTIME_COARSE);
    // A tick between the two readings would put them a tick apart: read both again.
    if (read(CLOCK_MONOTONIC_COARSE) == before) return {real, before};
  }
}

std::chrono::nanoseconds coarse_lag() {
  static const std::chrono::nanoseconds lag = [] {
    timespec tick{};
    (void)clock_getres(CLOCK_MONOTONIC_COARSE, &tick);
    const auto one = std::chrono::seconds(tick.tv_sec) + std::chrono::nanoseconds(tick.tv_nsec);
    return 4 * std::max(one, std::chrono::nanoseconds(std::chrono::milliseconds(1)));
  }();
  return lag;
}

std::chrono::nanoseconds realtime_to_monotonic(std::chrono::nanoseconds realtime) {
  const CoarseInstant now = coarse_now();
  return realtime_to_monotonic(realtime, now.realtime, now.monotonic, coarse_lag());
}

std::chrono::nanoseconds realtime_to_monotonic(std::chrono::nanoseconds realtime,
                                               std::chrono::nanoseconds real_now,
                                               std::chrono::nanoseconds mono_now,
                                               std::chrono::nanoseconds resolution) {
  const auto age = real_now - realtime;
  if (age < -resolution || age > kOldestPlausibleStamp) return mono_now;
  return mono_now - age;
}

}  // namespace abcd::util
