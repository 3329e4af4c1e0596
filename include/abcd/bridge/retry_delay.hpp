// How long abcd-bridge waits before it tries the broker again: 1 s after a failure, doubled
// after each further one up to 30 s, and 1 s again once a connection is accepted. A broker
// that is restarting is back within seconds; one that is down for long is not hammered.
#pragma once

#include <algorithm>
#include <chrono>

namespace abcd::bridge {

class RetryDelay {
 public:
  static constexpr std::chrono::seconds kFirst{1};
  static constexpr std::chrono::seconds kLongest{30};

  // The wait after this failure; the next failure's is twice as long, up to kLongest.
  [[nodiscard]] std::chrono::seconds after_failure() {
    const std::chrono::seconds delay = next_;
    next_ = std::min(2 * next_, kLongest);
    return delay;
  }
  // A connection was accepted: the next failure waits kFirst again.
  void on_connected() { next_ = kFirst; }

 private:
  std::chrono::seconds next_ = kFirst;
};

}  // namespace abcd::bridge
