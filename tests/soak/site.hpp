// What the soak test runs and watches besides the bus: the processes (abcd and two CiA 401
// modules with their tanks), the state file and abcd's resources.
#pragma once

#include <sys/types.h>

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "bus_watch.hpp"

namespace abcd::soak {

// A child process with its standard error in a log file.
class Process {
 public:
  Process() = default;
  ~Process();
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;

  void start(const std::vector<std::string>& argv, const std::string& log);
  [[nodiscard]] pid_t pid() const { return pid_; }
  [[nodiscard]] bool running() const { return pid_ > 0; }
  void signal(int number) const;
  // Sends `number` and reaps; the exit status (128 + signal for a signal's death, -1 when it
  // had to be killed after `within_s`).
  int stop(int number, double within_s);
  // Reaps a child that ended by itself: its status then, else empty.
  std::optional<int> ended();

 private:
  pid_t pid_ = -1;
};

// The state file as abcd's next start would read it, checked from the file alone.
class StateWatch {
 public:
  StateWatch(std::string path, Verdicts& verdicts) : path_(std::move(path)), verdicts_(verdicts) {}
  // Reads the file and judges it: it parses (but in a window where the driver broke it), and
  // no loop's run counters are behind those the last clean stop left.
  void check();
  // After a clean stop: the file must parse now, and is the new floor.
  void clean_stop();
  // The driver damaged the file: no verdict on it until abcd has written a good one again.
  void damaged();
  // Replacements of the file seen by check() (a write renames a new file over the old).
  [[nodiscard]] std::uint64_t writes() const { return writes_; }
  [[nodiscard]] const std::string& path() const { return path_; }

 private:
  std::string path_;
  Verdicts& verdicts_;
  bool ever_written_ = false;
  bool damaged_ = false;
  std::uint64_t writes_ = 0;
  std::uint64_t inode_ = 0;
  std::map<std::string, double> floor_pump_run_s_;  // by loop, at the last clean stop
};

// abcd's resident memory and open descriptors, sampled; one series per process.
class ResourceWatch {
 public:
  struct Sample {
    double t = 0.0;
    long rss_kib = 0;
    long fds = 0;
  };
  void sample(pid_t pid);
  // Flat: within each process that lived long enough, the memory and descriptors a minute
  // in are where they stay (a small margin for buffers that grow once).
  void judge(Verdicts& verdicts) const;
  [[nodiscard]] std::string describe() const;

 private:
  std::map<pid_t, std::vector<Sample>> series_;
};

}  // namespace abcd::soak
