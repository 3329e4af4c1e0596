// A scripted run on the bus, for the vcan tests that check a loop from its frames alone:
// shell commands at times relative to the first frame, and the loop's state (pump setpoint,
// AbcdStatus phase and faults, AbcdAlarm) as it stood after every frame.
#pragma once

#include <chrono>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "abcd/can/layout.hpp"
#include "abcd/can/signal.hpp"
#include "abcd/daemon/frames.hpp"
#include "vcan_support.hpp"

namespace abcd::testing {

struct Seen {
  double t = 0.0;
  double setpoint = -1.0;
  int phase = -1;
  int faults = -1;
  int alarms = -1;
};

using Script = std::vector<std::pair<double, std::string>>;

// Records loop 0 of node 1 for `duration` while running `script`; fails the test if the
// bus went quiet before the script ended.
inline std::vector<Seen> record(can::CanSocket& socket, std::chrono::seconds duration,
                                Script script) {
  const auto pump = can::layout::pump_setpoint(1);
  const auto phase = daemon::frames::status_phase(0);
  const auto faults = daemon::frames::status_faults(0);
  const auto alarms = daemon::frames::alarms(0);
  std::vector<Seen> seen;
  Seen now;
  double origin = -1.0;
  const auto start = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - start < duration) {
    const auto r = receive_within(socket, std::chrono::milliseconds(100));
    if (r.status == can::ReceiveStatus::kReceived && !r.received.is_error) {
      const auto& f = r.received.frame;
      const double t = std::chrono::duration<double>(r.received.timestamp).count();
      if (origin < 0) origin = t;
      now.t = t - origin;
      if (pump.matches(f)) now.setpoint = *can::decode(pump, f.payload());
      if (phase.matches(f)) {
        now.phase = static_cast<int>(*can::decode(phase, f.payload()));
        now.faults = static_cast<int>(*can::decode(faults, f.payload()));
      }
      if (alarms.matches(f)) now.alarms = static_cast<int>(*can::decode(alarms, f.payload()));
      seen.push_back(now);
    }
    const double elapsed = seen.empty() ? 0.0 : now.t;
    while (!script.empty() && elapsed >= script.front().first) {
      shell(script.front().second);
      script.erase(script.begin());
    }
  }
  EXPECT_TRUE(script.empty()) << "the bus went quiet";
  return seen;
}

inline bool any(const std::vector<Seen>& seen, double from, double to,
                const std::function<bool(const Seen&)>& what) {
  for (const Seen& s : seen) {
    if (s.t >= from && s.t < to && what(s)) return true;
  }
  return false;
}

inline bool all(const std::vector<Seen>& seen, double from, double to,
                const std::function<bool(const Seen&)>& what) {
  return !any(seen, from, to, [&](const Seen& s) { return !what(s); });
}

inline Seen last_before(const std::vector<Seen>& seen, double t) {
  Seen last;
  for (const Seen& s : seen) {
    if (s.t < t) last = s;
  }
  return last;
}

// The socket for record(): status, alarm and pump frames.
inline can::SocketOptions loop_frames() {
  can::SocketOptions options;
  options.filters = {{protocol::kStatusBase, true},
                     {daemon::frames::kAlarmBase, true},
                     {can::layout::pump_setpoint(1).id, false}};
  return options;
}

}  // namespace abcd::testing
