#include "abcd/util/reactor.hpp"

#include <poll.h>
#include <pthread.h>

#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdint>
#include <stdexcept>
#include <string>

#include "abcd/util/clock.hpp"
#include "abcd/util/posix.hpp"

namespace abcd::util {
namespace {

// The watched signals that arrived and are not served yet, one bit each: written by the
// handler, taken by the reactor after each wait.
std::atomic<std::uint64_t> arrived_signals{0};
static_assert(std::atomic<std::uint64_t>::is_always_lock_free, "set from a signal handler");

extern "C" void note_arrival(int signo) {
  arrived_signals.fetch_or(std::uint64_t{1} << static_cast<unsigned>(signo),
                           std::memory_order_relaxed);
}

timespec to_timespec(std::chrono::nanoseconds t) {
  const auto ns = t.count();
  return {static_cast<time_t>(ns / 1'000'000'000), static_cast<long>(ns % 1'000'000'000)};
}

}  // namespace

Reactor::~Reactor() {
  // Backwards: a signal watched twice gets back the action from before the first call.
  for (auto it = replaced_actions_.rbegin(); it != replaced_actions_.rend(); ++it) {
    (void)sigaction(it->first, &it->second, nullptr);
  }
}

void Reactor::watch(std::function<int()> descriptor, std::function<void()> on_readable) {
  sources_.push_back({std::move(descriptor), std::move(on_readable)});
}

void Reactor::on_signals(std::initializer_list<int> signals, std::function<void(int)> on_signal) {
  sigset_t set;
  sigemptyset(&set);
  for (const int s : signals) {
    if (s <= 0 || s >= 64) throw std::invalid_argument("signal " + std::to_string(s));
    sigaddset(&set, s);
  }
  sigset_t before;
  if (const int error = pthread_sigmask(SIG_BLOCK, &set, &before); error != 0) {
    throw_system_error("pthread_sigmask", error);
  }
  if (!wait_mask_) wait_mask_ = before;
  struct sigaction noting {};
  noting.sa_handler = note_arrival;
  sigfillset(&noting.sa_mask);
  for (const int s : signals) {
    struct sigaction previous {};
    if (sigaction(s, &noting, &previous) < 0) throw_system_error("sigaction");
    replaced_actions_.emplace_back(s, previous);
    sigdelset(&*wait_mask_, s);
    signal_callback_of_.emplace_back(s, signal_callbacks_.size());
  }
  signal_callbacks_.push_back(std::move(on_signal));
}

void Reactor::on_timer(std::function<std::chrono::nanoseconds()> next_wakeup,
                       std::function<void()> on_timer) {
  next_wakeup_ = std::move(next_wakeup);
  on_timer_ = std::move(on_timer);
}

void Reactor::after_each(std::function<void()> after) {
  after_each_.push_back(std::move(after));
}

void Reactor::stop(int exit_code) {
  exit_code_ = exit_code;
}

void Reactor::collect_descriptors() {
  polled_.clear();
  // A negative number is one ppoll() skips: the source has none now.
  for (const Source& source : sources_) polled_.push_back({source.descriptor(), POLLIN, 0});
}

bool Reactor::wait() {
  const auto next = next_wakeup_ ? next_wakeup_() : std::chrono::nanoseconds::max();
  timespec timeout{};
  bool due = false;
  if (next != std::chrono::nanoseconds::max()) {
    const auto left = next - monotonic_now();
    due = left <= std::chrono::nanoseconds::zero();
    if (!due) timeout = to_timespec(left);
  }
  const bool timed = next != std::chrono::nanoseconds::max();
  ready_ = ppoll(polled_.data(), polled_.size(), timed ? &timeout : nullptr,
                 wait_mask_ ? &*wait_mask_ : nullptr);
  if (ready_ < 0 && errno != EINTR) throw_system_error("ppoll");
  // The kernel counts a timeout from its own, later reading of the clock: ppoll returning
  // 0 means the instant has come.
  return timed && (due || ready_ == 0);
}

void Reactor::serve_sources() {
  for (std::size_t i = 0; ready_ > 0 && i < polled_.size() && !exit_code_; ++i) {
    // POLLNVAL: closed by its owner after descriptor() was asked; asked again next time.
    if ((polled_[i].revents & (POLLIN | POLLERR | POLLHUP)) != 0) sources_[i].on_readable();
  }
}

void Reactor::serve_signals() {
  const std::uint64_t arrived = arrived_signals.exchange(0, std::memory_order_relaxed);
  for (const auto& [signo, callback] : signal_callback_of_) {
    if (exit_code_) return;
    if ((arrived & (std::uint64_t{1} << static_cast<unsigned>(signo))) != 0) {
      signal_callbacks_[callback](signo);
    }
  }
}

int Reactor::run() {
  while (!exit_code_) {
    collect_descriptors();
    const bool timer_due = wait();
    serve_sources();
    if (timer_due && !exit_code_ && on_timer_) on_timer_();
    if (!exit_code_) serve_signals();
    if (exit_code_) break;
    for (const auto& after : after_each_) {
      after();
      if (exit_code_) break;
    }
  }
  const int code = *exit_code_;
  exit_code_.reset();
  return code;
}

}  // namespace abcd::util
