// The few POSIX pieces abcd's programs need: an owned descriptor, the one signal mask helper
// and the timerfd set-up under abcd::util::Reactor.
#pragma once

#include <cerrno>
#include <chrono>
#include <csignal>
#include <span>

namespace abcd::util {

// Throws std::system_error for `what` with the error number.
[[noreturn]] void throw_system_error(const char* what, int error = errno);

// An owned file descriptor, or none (-1). Moving hands it over; the owner closes it.
// Replacing one (move assignment, reset) closes the old one only after the new one is
// open, so that the two never share a number.
class Fd {
 public:
  Fd() = default;
  // Takes `fd`; a negative one is a failed system call, thrown at once naming `what`.
  Fd(int fd, const char* what);
  // Takes `fd`; a negative one leaves none.
  explicit Fd(int fd) noexcept : fd_(fd < 0 ? -1 : fd) {}
  ~Fd();
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  Fd(Fd&& other) noexcept : fd_(other.release()) {}
  Fd& operator=(Fd&& other) noexcept;

  [[nodiscard]] int get() const { return fd_; }
  [[nodiscard]] bool valid() const { return fd_ >= 0; }
  // Gives the descriptor up without closing it; none is left.
  [[nodiscard]] int release() noexcept;
  // Closes the one held (if any) and takes `fd` (none when negative).
  void reset(int fd = -1) noexcept;

 private:
  int fd_ = -1;
};

// Blocks `signals` for the calling thread (and so for the threads it starts afterwards,
// which inherit its mask), on top of those blocked already; the set of `signals`, for a
// signalfd to read them.
sigset_t block_signals(std::span<const int> signals);
// Arms an absolute CLOCK_MONOTONIC timerfd; an instant at or before now fires at once.
void arm_timer(const Fd& timer, std::chrono::nanoseconds monotonic);

}  // namespace abcd::util
