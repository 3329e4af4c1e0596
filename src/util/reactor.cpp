#include "abcd/util/reactor.hpp"

#include <pthread.h>
#include <sys/epoll.h>
#include <sys/signalfd.h>
#include <sys/timerfd.h>
#include <unistd.h>

#include <array>
#include <csignal>
#include <cstdint>

namespace abcd::util {
namespace {

// epoll's data for the reactor's own descriptors; a watched source is kFirstSource + index.
constexpr std::uint64_t kTimer = 0;
constexpr std::uint64_t kSignals = 1;
constexpr std::uint64_t kFirstSource = 2;

void add(int epoll, int fd, std::uint64_t tag) {
  epoll_event event{};
  event.events = EPOLLIN;
  event.data.u64 = tag;
  if (epoll_ctl(epoll, EPOLL_CTL_ADD, fd, &event) < 0) throw_system_error("epoll_ctl(ADD)");
}

void remove(int epoll, int fd) {
  // A closed descriptor has left epoll by itself (EBADF, or ENOENT once its number is reused,
  // EPERM once a regular file, which epoll never takes, has it: the state writer's).
  if (epoll_ctl(epoll, EPOLL_CTL_DEL, fd, nullptr) < 0 && errno != EBADF && errno != ENOENT &&
      errno != EPERM) {
    throw_system_error("epoll_ctl(DEL)");
  }
}

}  // namespace

Reactor::Reactor()
    : epoll_(epoll_create1(EPOLL_CLOEXEC), "epoll_create1"),
      timer_(timerfd_create(CLOCK_MONOTONIC, TFD_CLOEXEC | TFD_NONBLOCK), "timerfd_create") {
  add(epoll_.get(), timer_.get(), kTimer);
}

void Reactor::watch(std::function<int()> descriptor, std::function<void()> on_readable) {
  sources_.push_back({std::move(descriptor), std::move(on_readable)});
}

void Reactor::on_signals(std::initializer_list<int> signals, std::function<void(int)> on_signal) {
  sigset_t set;
  sigemptyset(&set);
  for (const auto& watched : signal_callback_of_) sigaddset(&set, watched.first);
  for (const int s : signals) {
    sigaddset(&set, s);
    signal_callback_of_.emplace_back(s, signal_callbacks_.size());
  }
  signal_callbacks_.push_back(std::move(on_signal));
  if (const int error = pthread_sigmask(SIG_BLOCK, &set, nullptr); error != 0) {
    throw_system_error("pthread_sigmask", error);
  }
  if (signal_fd_.valid()) {
    // The same descriptor reads the larger set.
    if (signalfd(signal_fd_.get(), &set, 0) < 0) throw_system_error("signalfd");
    return;
  }
  signal_fd_ = Fd(signalfd(-1, &set, SFD_CLOEXEC | SFD_NONBLOCK), "signalfd");
  add(epoll_.get(), signal_fd_.get(), kSignals);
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

void Reactor::register_sources() {
  // Every removal before any addition: a number one source gave up may be another's now.
  for (auto& source : sources_) {
    source.wanted = source.descriptor();
    if (source.wanted != source.registered && source.registered >= 0) {
      remove(epoll_.get(), source.registered);
      source.registered = -1;
    }
  }
  for (std::size_t i = 0; i < sources_.size(); ++i) {
    auto& source = sources_[i];
    if (source.wanted >= 0 && source.wanted != source.registered) {
      add(epoll_.get(), source.wanted, kFirstSource + i);
      source.registered = source.wanted;
    }
  }
}

void Reactor::arm_timer_for_next_wakeup() {
  const auto next = next_wakeup_ ? next_wakeup_() : std::chrono::nanoseconds::max();
  if (next == armed_for_) return;  // one system call less per wake-up
  if (next == std::chrono::nanoseconds::max()) {
    const itimerspec disarm{};
    if (timerfd_settime(timer_.get(), TFD_TIMER_ABSTIME, &disarm, nullptr) < 0) {
      throw_system_error("timerfd_settime");
    }
  } else {
    arm_timer(timer_, next);
  }
  armed_for_ = next;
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

void Reactor::dispatch(std::uint64_t tag) {
  if (tag == kTimer) {
    std::uint64_t expirations = 0;
    // EAGAIN: re-armed since it fired; the new instant is still to come.
    if (read(timer_.get(), &expirations, sizeof expirations) != sizeof expirations) return;
    armed_for_ = std::chrono::nanoseconds::max();  // a one-shot timer is disarmed by firing
    if (on_timer_) on_timer_();
  } else if (tag == kSignals) {
    read_signals();
  } else {
    sources_[tag - kFirstSource].on_readable();
  }
}

int Reactor::run() {
  while (!exit_code_) {
    register_sources();
    arm_timer_for_next_wakeup();
    std::array<epoll_event, 16> events{};
    const int n = epoll_wait(epoll_.get(), events.data(), static_cast<int>(events.size()), -1);
    if (n < 0 && errno != EINTR) throw_system_error("epoll_wait");
    for (int i = 0; i < n && !exit_code_; ++i)
      dispatch(events[static_cast<std::size_t>(i)].data.u64);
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
