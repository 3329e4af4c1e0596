#include "abcd/util/reactor.hpp"

#include <poll.h>
#include <sys/signalfd.h>
#include <sys/timerfd.h>
#include <unistd.h>

#include <array>
#include <csignal>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace abcd::util {
namespace {

// What a polled descriptor is: a watched source is kFirstSource + its index.
constexpr std::uint64_t kTimer = 0;
constexpr std::uint64_t kSignals = 1;
constexpr std::uint64_t kFirstSource = 2;

// Calls `held`, taken out of its place for the call and put back after it unless the call
// registered a new one (`generation` moved on): the one running outlives its call, and
// swapping a std::function allocates nothing.
template <typename Result>
Result call_in_place(std::function<Result()>& held, const std::uint64_t& generation) {
  class PutBack {
   public:
    PutBack(std::function<Result()>& place, const std::uint64_t& generation)
        : place_(place), generation_(generation), before_(generation) {
      function_.swap(place_);
    }
    ~PutBack() {
      if (generation_ == before_) place_.swap(function_);
    }
    PutBack(const PutBack&) = delete;
    PutBack& operator=(const PutBack&) = delete;
    PutBack(PutBack&&) = delete;
    PutBack& operator=(PutBack&&) = delete;
    Result operator()() const { return function_(); }

   private:
    std::function<Result()>& place_;
    std::function<Result()> function_;
    const std::uint64_t& generation_;
    std::uint64_t before_;
  };
  const PutBack running(held, generation);
  return running();
}

}  // namespace

Reactor::Reactor()
    : timer_(timerfd_create(CLOCK_MONOTONIC, TFD_CLOEXEC | TFD_NONBLOCK), "timerfd_create") {}

void Reactor::watch(std::function<int()> descriptor, std::function<void()> on_readable) {
  sources_.push_back({std::move(descriptor), std::move(on_readable), POLLIN});
}

void Reactor::watch_writable(std::function<int()> descriptor, std::function<void()> on_writable) {
  sources_.push_back({std::move(descriptor), std::move(on_writable), POLLOUT});
}

void Reactor::on_signals(std::initializer_list<int> signals, std::function<void(int)> on_signal) {
  std::vector<int> all;  // the signals watched already and these
  all.reserve(signal_callback_of_.size() + signals.size());
  for (const auto& watched : signal_callback_of_) all.push_back(watched.first);
  for (const int s : signals) {
    all.push_back(s);
    signal_callback_of_.emplace_back(s, signal_callbacks_.size());
  }
  signal_callbacks_.push_back(std::move(on_signal));
  const sigset_t set = block_signals(all);
  if (signal_fd_.valid()) {
    // The same descriptor reads the larger set.
    if (signalfd(signal_fd_.get(), &set, 0) < 0) throw_system_error("signalfd");
    return;
  }
  signal_fd_ = Fd(signalfd(-1, &set, SFD_CLOEXEC | SFD_NONBLOCK), "signalfd");
}

void Reactor::on_timer(std::function<std::chrono::nanoseconds()> next_wakeup,
                       std::function<void()> on_timer) {
  next_wakeup_ = std::move(next_wakeup);
  on_timer_ = std::move(on_timer);
  ++timer_generation_;
}

void Reactor::after_each(std::function<void()> after) {
  after_each_.push_back(std::move(after));
}

void Reactor::stop(int exit_code) {
  exit_code_ = exit_code;
}

void Reactor::collect_descriptors() {
  // The sources first: a frame and a timer ready together, the frame is answered first.
  polled_.clear();
  tags_.clear();
  for (std::size_t i = 0; i < sources_.size(); ++i) {
    // A negative number is one poll() skips: the source has none now.
    polled_.push_back({sources_[i].descriptor(), sources_[i].events, 0});
    tags_.push_back(kFirstSource + i);
  }
  polled_.push_back({timer_.get(), POLLIN, 0});
  tags_.push_back(kTimer);
  if (signal_fd_.valid()) {
    polled_.push_back({signal_fd_.get(), POLLIN, 0});
    tags_.push_back(kSignals);
  }
}

void Reactor::arm_timer_for_next_wakeup() {
  const auto next = next_wakeup_ ? call_in_place(next_wakeup_, timer_generation_)
                                 : std::chrono::nanoseconds::max();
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
      // By index: on_signals() from the callback adds to the list.
      for (std::size_t k = 0; k < signal_callback_of_.size(); ++k) {
        if (signal_callback_of_[k].first != signo) continue;
        signal_callbacks_[signal_callback_of_[k].second](signo);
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
    if (on_timer_) call_in_place(on_timer_, timer_generation_);
  } else if (tag == kSignals) {
    read_signals();
  } else {
    sources_[tag - kFirstSource].on_ready();
  }
}

void Reactor::check_open(std::size_t polled, short revents) {
  if (tags_[polled] < kFirstSource) return;
  const std::uint64_t index = tags_[polled] - kFirstSource;
  Source& source = sources_[index];
  const int fd = polled_[polled].fd;
  if ((revents & POLLNVAL) == 0) {
    source.closed = -1;
    return;
  }
  // Once is a descriptor closed by its owner after descriptor() was asked; asked again.
  if (source.closed == fd) {
    throw std::logic_error("reactor: watched source " + std::to_string(index) +
                           " still gives descriptor " + std::to_string(fd) + ", which is not open");
  }
  source.closed = fd;
}

int Reactor::run() {
  while (!exit_code_) {
    collect_descriptors();
    arm_timer_for_next_wakeup();
    const int n = poll(polled_.data(), polled_.size(), -1);
    if (n < 0 && errno != EINTR) throw_system_error("poll");
    for (std::size_t i = 0; n > 0 && i < polled_.size() && !exit_code_; ++i) {
      check_open(i, polled_[i].revents);
      const auto ready = static_cast<short>(polled_[i].events | POLLERR | POLLHUP);
      if ((polled_[i].revents & ready) != 0) dispatch(tags_[i]);
    }
    if (exit_code_) break;
    // By index: after_each() from a callback adds to the list.
    for (std::size_t i = 0; i < after_each_.size() && !exit_code_; ++i) after_each_[i]();
  }
  const int code = *exit_code_;
  exit_code_.reset();
  return code;
}

}  // namespace abcd::util
