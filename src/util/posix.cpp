#include "abcd/util/posix.hpp"

#include <pthread.h>
#include <sys/timerfd.h>
#include <unistd.h>

#include <algorithm>
#include <csignal>
#include <system_error>

namespace abcd::util {

void throw_system_error(const char* what, int error) {
  throw std::system_error(error, std::generic_category(), what);
}

Fd::Fd(int fd, const char* what) : fd_(fd) {
  if (fd_ < 0) throw_system_error(what);
}

Fd::~Fd() {
  reset();
}

Fd& Fd::operator=(Fd&& other) noexcept {
  if (this != &other) reset(other.release());
  return *this;
}

int Fd::release() noexcept {
  const int fd = fd_;
  fd_ = -1;
  return fd;
}

void Fd::reset(int fd) noexcept {
  const int old = fd_;
  fd_ = fd < 0 ? -1 : fd;
  if (old >= 0 && old != fd_) (void)close(old);  // nothing useful to do about a failing close
}

sigset_t block_signals(std::span<const int> signals) {
  sigset_t set;
  sigemptyset(&set);
  for (const int s : signals) sigaddset(&set, s);
  if (const int error = pthread_sigmask(SIG_BLOCK, &set, nullptr); error != 0) {
    throw_system_error("pthread_sigmask", error);
  }
  return set;
}

void arm_timer(const Fd& timer, std::chrono::nanoseconds monotonic) {
  itimerspec spec{};
  const auto ns = std::max<std::chrono::nanoseconds::rep>(monotonic.count(), 1);
  spec.it_value.tv_sec = static_cast<time_t>(ns / 1'000'000'000);
  spec.it_value.tv_nsec = static_cast<long>(ns % 1'000'000'000);
  if (timerfd_settime(timer.get(), TFD_TIMER_ABSTIME, &spec, nullptr) < 0) {
    throw_system_error("timerfd_settime");
  }
}

}  // namespace abcd::util
