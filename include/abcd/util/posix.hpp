// The few POSIX pieces both event-loop programs (abcd, abcd-plant) need.
#pragma once

#include <cerrno>
#include <chrono>
#include <initializer_list>

namespace abcd::util {

// Throws std::system_error for `what` with the error number.
[[noreturn]] void throw_system_error(const char* what, int error = errno);

// An owned file descriptor; a negative one is a failed system call, thrown at once.
class Fd {
 public:
  Fd(int fd, const char* what);
  ~Fd();
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  [[nodiscard]] int get() const { return fd_; }

 private:
  int fd_;
};

// Blocks `signals` for this thread and returns a non-blocking signalfd that reads them.
[[nodiscard]] Fd blocked_signals(std::initializer_list<int> signals);
// Arms an absolute CLOCK_MONOTONIC timerfd; an instant at or before now fires at once.
void arm_timer(const Fd& timer, std::chrono::nanoseconds monotonic);

}  // namespace abcd::util
