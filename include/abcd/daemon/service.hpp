// Everything the daemon decides, fed with frames and times: which frames belong to which
// loop, when each PumpSetpoint and AbcdStatus goes out, what goes into them, and what is
// worth a log line. The binary (src/bin/abcd.cpp) moves frames, time and signals in and out.
#pragma once

#include <string>
#include <vector>

#include "abcd/can/frame.hpp"
#include "abcd/can/socket.hpp"
#include "abcd/daemon/config.hpp"
#include "abcd/daemon/loop.hpp"
#include "abcd/daemon/state_file.hpp"

namespace abcd::daemon {

struct LogEvent {
  std::string loop;
  std::string phase;
  std::string message;
  bool warning = false;
};

class Service {
 public:
  explicit Service(const DaemonConfig& config);

  void start(Seconds t);
  // Like start(), each loop that has an entry in `warm` (by name; checked with
  // entry_problem() beforehand) beginning from what it learned before the restart.
  void start(Seconds t, const std::map<std::string, LoopState>& warm);
  // Starts in place of `previous` after a reload: a loop whose configuration did not change
  // continues as it was; one whose plant-shaping part (name, signals, actuator) did not
  // change starts warm from what it learned; the others start cold.
  void adopt(const Service& previous, Seconds t);
  void on_frame(Seconds t, const can::Frame& frame);
  void on_bus_error(Seconds t, const can::BusError& error);
  // The kernel dropped frames for this socket: what was measured around now is not trusted.
  void on_drops(Seconds t);
  void on_interface(Seconds t, bool up);
  void on_tick(Seconds t);

  [[nodiscard]] Seconds next_wakeup() const;
  [[nodiscard]] std::vector<can::Frame> take_outgoing();
  [[nodiscard]] std::vector<LogEvent> take_log();
  // The last frames before stopping: every pump at its safe output.
  [[nodiscard]] std::vector<can::Frame> safe_frames() const;
  // Whether what the loops learned changed since the last snapshot: a new or corrected
  // model, or one forgotten by a relearn.
  [[nodiscard]] bool learned_changed() const;
  // Everything worth keeping, `t` being now on the daemon's clock and `now_unix` the same
  // instant in Unix time; clears learned_changed().
  [[nodiscard]] StateFile snapshot(Seconds t, std::int64_t now_unix);
  // The last snapshot did not reach the disk: learned_changed() until the next one.
  void mark_unsaved() { unsaved_ = true; }
  // One line for systemd's STATUS=.
  [[nodiscard]] std::string status_line() const;
  [[nodiscard]] const std::vector<Loop>& loops() const { return loops_; }
  [[nodiscard]] std::uint64_t rejected_frames() const { return rejected_; }
  // The frame identifiers the daemon reads: the kernel filter.
  [[nodiscard]] std::vector<can::Filter> filters() const;

 private:
  struct Outputs {
    double sent = -1.0;
    Seconds next_setpoint = 0.0;
    Seconds next_status = 0.0;
    std::uint8_t phase = 0xFF;
    std::optional<bool> lower;
    std::optional<bool> upper;
    // The model as collect() last saw it, and since when (daemon clock).
    std::optional<control::LearnedModel> current;
    Seconds current_since = 0.0;
    // What the state file holds for this loop; for an entry loaded at start, when it was
    // learned (Unix time).
    std::optional<control::LearnedModel> kept;
    std::optional<std::int64_t> learned_unix;
    std::uint64_t learned_from_cycles = 0;
  };
  void collect(Seconds t);
  [[nodiscard]] can::Frame setpoint_frame(std::size_t i, double value) const;
  [[nodiscard]] can::Frame status_frame(std::size_t i) const;

  std::vector<LoopConfig> configs_;
  std::vector<Loop> loops_;
  std::vector<Outputs> outputs_;
  std::vector<can::Frame> outgoing_;
  std::vector<LogEvent> log_;
  std::uint64_t rejected_ = 0;
  bool bus_problem_ = false;
  bool unsaved_ = false;
};

// The AbcdStatus and AbcdCommand signals of loop `index` (docs/abcd.dbc).
namespace frames {
[[nodiscard]] can::Signal status_phase(unsigned index);
[[nodiscard]] can::Signal status_cycle(unsigned index);
[[nodiscard]] can::Signal status_faults(unsigned index);
[[nodiscard]] can::Signal status_mu(unsigned index);
[[nodiscard]] can::Signal status_delta(unsigned index);
[[nodiscard]] can::Signal status_output(unsigned index);
[[nodiscard]] can::Signal command(unsigned index);
[[nodiscard]] can::Signal manual_speed(unsigned index);
}  // namespace frames

}  // namespace abcd::daemon
