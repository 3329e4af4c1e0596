// The one event loop of abcd's programs: poll(2) over the descriptors they watch, one
// CLOCK_MONOTONIC timerfd and one signalfd. Single-threaded: every call, and stop(), is
// made from the thread that runs it (from its callbacks, or before run()). A call from a
// callback leaves the callback being called intact, whatever it registers or replaces.
//
// poll, not epoll: a program watches three to a few descriptors, which poll takes afresh at
// every wait, and a socket wakes a poller directly, where it wakes epoll's callback, which
// wakes the waiter (bench/LOG.md, "the wake-up through epoll", has what that is worth).
#pragma once

#include <poll.h>

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <initializer_list>
#include <optional>
#include <utility>
#include <vector>

#include "abcd/util/posix.hpp"

namespace abcd::util {

class Reactor {
 public:
  Reactor();  // throws std::system_error naming the call that failed

  // Calls on_readable() when the descriptor is readable. `descriptor` is asked again before
  // every wait, so a socket re-opened or re-bound by its owner is waited on through its new
  // number; -1 means "none now" (nothing is watched for this source until it is >= 0
  // again). Sources are served before the timer and the signals of the same wake-up. A
  // descriptor that is not open is its owner's bug: given again after poll() said so, run()
  // throws std::logic_error naming it, rather than wake up at once for ever.
  void watch(std::function<int()> descriptor, std::function<void()> on_readable);
  // The same for writability: a client with output queued gives its descriptor, and -1
  // when it has none, so that an idle connection does not wake the loop at every wait.
  void watch_writable(std::function<int()> descriptor, std::function<void()> on_writable);
  // Blocks these signals for the calling thread and calls on_signal(signo) for each one
  // that arrives (through a signalfd). A later call adds signals with their own callback.
  void on_signals(std::initializer_list<int> signals, std::function<void(int)> on_signal);
  // Before every wait, next_wakeup() gives the absolute CLOCK_MONOTONIC instant (as
  // std::chrono::nanoseconds, the value of abcd::util::monotonic_now()) at which
  // on_timer() is to be called; std::chrono::nanoseconds::max() means none. An instant at
  // or before now fires at once.
  void on_timer(std::function<std::chrono::nanoseconds()> next_wakeup,
                std::function<void()> on_timer);
  // Called once after every wake-up's callbacks (whatever woke it, including EINTR and the
  // timer), before the next wait. Several are called in the order they were given.
  void after_each(std::function<void()> after);
  // Runs until stop(); returns stop()'s code. poll's EINTR is a wake-up like any other. run()
  // returns as soon as the callback that called stop() returns: the rest of that wake-up's
  // callbacks and after_each are not called (nothing is sent after a stop's last frames).
  // An exception from a callback leaves run() as it is.
  int run();
  void stop(int exit_code);

 private:
  struct Source {
    std::function<int()> descriptor;
    std::function<void()> on_ready;
    short events = POLLIN;
    int closed = -1;  // the descriptor poll() last found not open
  };

  // Every descriptor of this wait into polled_, what each is into tags_.
  void collect_descriptors();
  void arm_timer_for_next_wakeup();
  void dispatch(std::uint64_t tag);
  void check_open(std::size_t polled, short revents);
  void read_signals();

  std::vector<pollfd> polled_;
  std::vector<std::uint64_t> tags_;
  Fd timer_;
  Fd signal_fd_;
  // Deques: a registration from a callback must not move the callback being called.
  std::deque<Source> sources_;
  std::deque<std::function<void(int)>> signal_callbacks_;
  std::vector<std::pair<int, std::size_t>> signal_callback_of_;  // signal, its callback
  std::function<std::chrono::nanoseconds()> next_wakeup_;
  std::function<void()> on_timer_;
  std::uint64_t timer_generation_ = 0;  // how many times on_timer() was called
  std::deque<std::function<void()>> after_each_;
  std::chrono::nanoseconds armed_for_ = std::chrono::nanoseconds::max();  // max: disarmed
  std::optional<int> exit_code_;
};

}  // namespace abcd::util
