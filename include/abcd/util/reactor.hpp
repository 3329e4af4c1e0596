// The one event loop of abcd's programs: ppoll(2) over the descriptors they watch, with the
// next timer instant as its timeout and their signals let in only while it waits.
// Single-threaded: every call, and stop(), is made from the thread that runs it (from its
// callbacks, or before run()).
//
// ppoll with nothing but the watched descriptors, not epoll with a timerfd and a signalfd:
// a socket wakes a poller directly, where it wakes epoll's callback, which wakes the waiter,
// and every descriptor polled costs at each wait (docs/daemon.md, "Performance").
#pragma once

#include <poll.h>

#include <chrono>
#include <csignal>
#include <cstddef>
#include <deque>
#include <functional>
#include <initializer_list>
#include <optional>
#include <utility>
#include <vector>

namespace abcd::util {

class Reactor {
 public:
  Reactor() = default;
  // Puts back the signal actions on_signals() replaced (the signals stay blocked).
  ~Reactor();
  Reactor(const Reactor&) = delete;
  Reactor& operator=(const Reactor&) = delete;
  Reactor(Reactor&&) = delete;
  Reactor& operator=(Reactor&&) = delete;

  // Calls on_readable() when the descriptor is readable. `descriptor` is asked again before
  // every wait, so a socket re-opened or re-bound by its owner is waited on through its new
  // number; -1 means "none now" (nothing is watched for this source until it is >= 0
  // again). Sources are served before the timer and the signals of the same wake-up.
  void watch(std::function<int()> descriptor, std::function<void()> on_readable);
  // Blocks these signals for the calling thread (block them before starting other threads,
  // which inherit the mask, so that none of those takes them) and calls on_signal(signo)
  // for each one that arrives: they are let in only while run() waits, and a handler notes
  // them. One reactor in a process watches signals. A later call adds signals with their
  // own callback. Throws std::system_error naming the call that failed.
  void on_signals(std::initializer_list<int> signals, std::function<void(int)> on_signal);
  // Before every wait, next_wakeup() gives the absolute CLOCK_MONOTONIC instant (as
  // std::chrono::nanoseconds, the value of abcd::util::monotonic_now()) at which
  // on_timer() is to be called; std::chrono::nanoseconds::max() means none. An instant at
  // or before now fires at once. One that comes while sources are being served fires at
  // the next wait, which returns at once.
  void on_timer(std::function<std::chrono::nanoseconds()> next_wakeup,
                std::function<void()> on_timer);
  // Called once after every wake-up's callbacks (whatever woke it, including EINTR and the
  // timer), before the next wait. Several are called in the order they were given.
  void after_each(std::function<void()> after);
  // Runs until stop(); returns stop()'s code. ppoll's EINTR is a wake-up like any other.
  // run() returns as soon as the callback that called stop() returns: the rest of that
  // wake-up's callbacks and after_each are not called (nothing is sent after a stop's last
  // frames). An exception from a callback leaves run() as it is.
  int run();
  void stop(int exit_code);

 private:
  struct Source {
    std::function<int()> descriptor;
    std::function<void()> on_readable;
  };

  // Every source's descriptor of this wait into polled_, in the order of sources_.
  void collect_descriptors();
  // Waits for the sources, the timer's instant and the signals; true when the timer is due.
  [[nodiscard]] bool wait();
  void serve_sources();
  void serve_signals();

  std::vector<pollfd> polled_;
  int ready_ = 0;  // what the last wait returned
  // A deque: watch() from a callback must not move the source being called.
  std::deque<Source> sources_;
  std::vector<std::function<void(int)>> signal_callbacks_;
  std::vector<std::pair<int, std::size_t>> signal_callback_of_;  // signal, its callback
  std::vector<std::pair<int, struct sigaction>> replaced_actions_;
  std::optional<sigset_t> wait_mask_;  // while waiting; none when no signal is watched
  std::function<std::chrono::nanoseconds()> next_wakeup_;
  std::function<void()> on_timer_;
  std::vector<std::function<void()>> after_each_;
  std::optional<int> exit_code_;
};

}  // namespace abcd::util
