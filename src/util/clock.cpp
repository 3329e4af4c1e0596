#include "abcd/util/clock.hpp"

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

std::chrono::nanoseconds realtime_to_monotonic(std::chrono::nanoseconds realtime) {
  const auto mono = monotonic_now();
  const auto real = realtime_now();
  return realtime_to_monotonic(realtime, real, mono);
}

std::chrono::nanoseconds realtime_to_monotonic(std::chrono::nanoseconds realtime,
                                               std::chrono::nanoseconds real_now,
                                               std::chrono::nanoseconds mono_now) {
  const auto age = real_now - realtime;
  if (age < std::chrono::nanoseconds::zero() || age > kOldestPlausibleStamp) return mono_now;
  return mono_now - age;
}

}  // namespace abcd::util
