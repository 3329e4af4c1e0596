#include "abcd/util/reactor.hpp"

#include <poll.h>
#include <pthread.h>
#include <sys/signalfd.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <csignal>

#include "abcd/util/clock.hpp"

namespace abcd::util {
namespace {

timespec to_timespec(std::chrono::nanoseconds t) {
  const auto ns = t.count();
  return {static_cast<time_t>(ns / 1'000'000'000), static_cast<long>(ns % 1'000'000'000)};
}

}  // namespace

void Reactor::watch(std::function<int()> descriptor, std::function<void()> on_readable) {
  sources_.push_back({std::move(descriptor), std::move(on_readable)});
}

void Reactor::on_signals(std::initializer_list<int> signals, std::function<void(int)> on_signal) {
  sigset_t set;
  sigemptyset(&set);
  for (const auto& watched : signal_callback_of_) sigaddset(&set, watched.first);
  for (const int s : signals) sigaddset(&set, s);
  if (const int error = pthread_sigmask(SIG_BLOCK, &set, nullptr); error != 0) {
    throw_system_error("pthread_sigmask", error);
  }
  if (signal_fd_.valid()) {
    // The same descriptor reads the larger set.
    if (signalfd(signal_fd_.get(), &set, 0) < 0) throw_system_error("signalfd");
  } else {
    signal_fd_ = Fd(signalfd(-1, &set, SFD_CLOEXEC | SFD_NONBLOCK), "signalfd");
  }
  for (const int s : signals) signal_callback_of_.emplace_back(s, signal_callbacks_.size());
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
  polled_sources_ = polled_.size();
  if (signal_fd_.valid()) polled_.push_back({signal_fd_.get(), POLLIN, 0});
}

bool Reactor::wait() {
  const auto next = next_wakeup_ ? next_wakeup_() : std::chrono::nanoseconds::max();
  const bool timed = next != std::chrono::nanoseconds::max();
  timespec timeout{};
  bool due = false;
  if (timed) {
    const auto left = next - monotonic_now();
    due = left <= std::chrono::nanoseconds::zero();
    if (!due) timeout = to_timespec(left);
  }
  ready_ = ppoll(polled_.data(), polled_.size(), timed ? &timeout : nullptr, nullptr);
  if (ready_ < 0 && errno != EINTR) throw_system_error("ppoll");
  // The kernel counts a timeout from its own, later reading of the clock: ppoll returning
  // 0 means the instant has come.
  return timed && (due || ready_ == 0);
}

void Reactor::serve_sources() {
  for (std::size_t i = 0; ready_ > 0 && i < polled_sources_ && !exit_code_; ++i) {
    // POLLNVAL: closed by its owner after descriptor() was asked; asked again next time.
    if ((polled_[i].revents & (POLLIN | POLLERR | POLLHUP)) != 0) sources_[i].on_readable();
  }
}

bool Reactor::signals_ready() const {
  return ready_ > 0 && polled_.size() > polled_sources_ &&
         (polled_[polled_sources_].revents & POLLIN) != 0;
}

void Reactor::read_signals() {
  std::array<signalfd_siginfo, 8> infos{};
  for (;;) {
    const ssize_t n = read(signal_fd_.get(), infos.data(), sizeof infos);
    if (n <= 0) return;  // EAGAIN: all read
    const auto count = static_cast<std::size_t>(n) / sizeof(signalfd_siginfo);
    for (std::size_t i = 0; i < count; ++i) {
      const int signo = static_cast<int>(infos[i].ssi_signo);
      for (const auto& [s, callback] : signal_callback_of_) {
        if (s != signo) continue;
        signal_callbacks_[callback](signo);
        if (exit_code_) return;
        break;
      }
    }
  }
}

int Reactor::run() {
  while (!exit_code_) {
    collect_descriptors();
    const bool timer_due = wait();
    serve_sources();
    if (timer_due && !exit_code_ && on_timer_) on_timer_();
    if (!exit_code_ && signals_ready()) read_signals();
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
