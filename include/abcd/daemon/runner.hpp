// Every decision of the daemon's event loop, behind small seams: when a reload re-binds the
// socket, when a lost interface is retried, how many frames one wake-up reads, when the state
// file is written, when systemd hears READY, STATUS and WATCHDOG, and what a stop leaves on
// the bus. The program (src/bin/abcd.cpp) wires the seams to SocketCAN, CLOCK_MONOTONIC,
// sd_notify and the disk, and a reactor calls the runner when a descriptor is readable, a
// signal arrived or the time it asked for came. The unit tests drive it with fakes in
// simulated time (tests/unit/runner_test.cpp).
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "abcd/can/socket.hpp"
#include "abcd/daemon/config.hpp"
#include "abcd/daemon/loop_set.hpp"
#include "abcd/daemon/state_store.hpp"

namespace abcd::daemon {

// The CAN bus: a CanSocket and libsocketcan's interface control in the daemon.
class Bus {
 public:
  virtual ~Bus() = default;
  // Binds to `interface` with `options`, replacing the socket in use only when that worked;
  // throws can::CanError naming the interface otherwise.
  virtual void open(const std::string& interface, const can::SocketOptions& options) = 0;
  [[nodiscard]] virtual can::ReceiveResult receive() = 0;
  [[nodiscard]] virtual can::SendStatus send(const can::Frame& frame) = 0;
  // Binds again by name after kInterfaceDown; false while the interface does not exist.
  [[nodiscard]] virtual bool reopen() = 0;
  // What to wait on; it changes with open() and reopen().
  [[nodiscard]] virtual int descriptor() const = 0;
  // Restarts a bus-off controller (libsocketcan); false when it could not.
  [[nodiscard]] virtual bool restart_controller() = 0;
  // Why interface control is not available here (vcan has none), said once; empty after.
  [[nodiscard]] virtual std::optional<std::string> control_notice() = 0;
};

class Clock {
 public:
  virtual ~Clock() = default;
  // The daemon's time: seconds on CLOCK_MONOTONIC since start.
  [[nodiscard]] virtual Seconds now() const = 0;
  // A kernel receive timestamp (CLOCK_REALTIME) on the daemon's time.
  [[nodiscard]] virtual Seconds at(std::chrono::nanoseconds realtime) const = 0;
  // The wall clock, seconds since 1970 (which it may still read on a gateway without RTC).
  [[nodiscard]] virtual std::int64_t unix_now() const = 0;
};

// What the daemon tells its supervisor and the journal.
class Notifier {
 public:
  virtual ~Notifier() = default;
  virtual void ready() = 0;
  virtual void reloading() = 0;
  virtual void stopping() = 0;
  virtual void status(const std::string& line) = 0;
  virtual void watchdog() = 0;
  // The interval systemd's watchdog expects a ping within; kNever when it is off.
  [[nodiscard]] virtual Seconds watchdog_interval() const = 0;
  // One of the loops' events, with the loop and phase as fields of their own.
  virtual void event(const LogEvent& event) = 0;
};

class ConfigSource {
 public:
  virtual ~ConfigSource() = default;
  // Throws config::ConfigError naming the file, line and key.
  [[nodiscard]] virtual DaemonConfig load() = 0;
  [[nodiscard]] virtual const std::string& name() const = 0;
};

struct Seams {
  Bus& bus;
  Clock& clock;
  Notifier& notifier;
  ConfigSource& config;
  // Null when the configuration turns persistence off.
  StateStore* state = nullptr;
};

// spdlog's level for the configured name lowered by -v given `verbosity` times.
[[nodiscard]] int log_level_for(LogLevel configured, int verbosity);

class Runner {
 public:
  // One wake-up reads at most this many frames, so that a flooded bus cannot starve the
  // timers; the rest waits for the next wake-up (the descriptor stays readable).
  static constexpr int kFramesPerWakeup = 64;
  // A lost interface is looked for again this often.
  static constexpr Seconds kInterfaceRetry = 1.0;
  // systemd's STATUS= line is refreshed this often.
  static constexpr Seconds kStatusLinePeriod = 1.0;
  // Frames the kernel could not queue or the loops rejected are summed up this often.
  static constexpr Seconds kCounterReportPeriod = 10.0;
  // What a stop waits for the last state write; below the units' TimeoutStopSec (5 s).
  static constexpr std::chrono::milliseconds kFinalWriteTimeout{3000};

  // Binds the bus; throws can::CanError when the interface cannot be bound.
  Runner(DaemonConfig config, Seams seams, int verbosity);

  // Reads the state file, starts the loops, sends their first frames and tells READY.
  void start();
  // The bus descriptor is readable.
  void on_bus_readable();
  // SIGHUP: re-reads the configuration; a broken one is refused and the running one stays.
  void reload();
  // SIGTERM, SIGINT: every pump at its safe output, then the last state write.
  void stop();
  // After every wake-up, whatever caused it: interface retry, timers of the loops, state
  // write, STATUS= and the watchdog ping (which only a completed iteration sends).
  void after_wakeup();

  // When after_wakeup() wants to run next, on the daemon's time.
  [[nodiscard]] Seconds next_wakeup() const;
  [[nodiscard]] bool stopped() const { return stopped_; }
  [[nodiscard]] const LoopSet& loops() const { return *loops_; }
  [[nodiscard]] const DaemonConfig& config() const { return config_; }
  [[nodiscard]] std::uint64_t frames_not_queued() const { return queue_full_; }

 private:
  void send_pending();
  void send_taken();  // sending_, emptied
  void interface_lost(Seconds t);
  void retry_interface(Seconds t);
  void read_state();
  void write_state(Seconds t);
  void collect_write_outcomes();
  void report_counters(Seconds t);
  [[nodiscard]] Seconds next_state_write() const;
  [[nodiscard]] can::SocketOptions socket_options(const LoopSet& loops) const;

  DaemonConfig config_;
  // What only a start sets up; a reload compares with this, not with the last reload.
  const DaemonConfig started_with_;
  Seams seams_;
  int verbosity_;
  std::unique_ptr<LoopSet> loops_;
  std::vector<can::Filter> filters_;
  std::vector<can::Frame> sending_;  // the frames being sent, storage reused

  bool stopped_ = false;
  bool interface_down_ = false;
  Seconds next_interface_retry_ = kNever;
  // The bus socket's cumulative drop count: a new socket starts again from 0.
  std::uint32_t drops_seen_ = 0;
  std::uint64_t queue_full_ = 0;
  std::uint64_t queue_full_reported_ = 0;
  std::uint64_t rejected_reported_ = 0;
  Seconds next_counter_report_ = 0.0;
  Seconds next_status_line_ = 0.0;
  Seconds next_watchdog_ = 0.0;
  Seconds watchdog_period_ = kNever;
  Seconds last_state_write_ = -kNever;
  Seconds counters_written_ = 0.0;  // or the start
  std::string last_write_error_;
  std::string status_line_;
};

}  // namespace abcd::daemon
