// What each loop learned, kept across restarts and power loss (docs/operations.md, "State
// file"). The text carries a schema version and a CRC-32 of everything above its last line;
// each loop's entry is bound to the fingerprint of the configuration that shapes its plant.
// Writing is crash-safe: a temporary file in the same directory, fsync, rename over the old
// file, fsync of the directory. Reading never throws: what is wrong is said in words.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "abcd/control/identification.hpp"
#include "abcd/daemon/config.hpp"
#include "abcd/daemon/loop.hpp"
#include "abcd/util/posix.hpp"

namespace abcd::daemon {

// 2 added the run counters, 3 a station's pumps; older files are still read (their counters
// start at zero, a station's pumps as new).
inline constexpr int kStateSchema = 4;

struct LoopState {
  std::string fingerprint;
  control::LearnedModel model;
  std::uint64_t learned_from_cycles = 0;  // switching cycles the controller completed
  std::int64_t learned_at = 0;            // Unix time, seconds
  std::string phase;
  std::uint8_t faults = 0;
  RunCounters counters;
  std::vector<PumpState> pumps;  // a station's; the model is the duty pump's
};

struct StateFile {
  std::int64_t written_at = 0;             // Unix time, seconds
  std::map<std::string, LoopState> loops;  // by loop name
};

// The configuration that shapes a loop's plant (name, switch and pump signals, inversion,
// actuator range), as 16 hex digits: change any of it and an old entry no longer applies.
[[nodiscard]] std::string plant_fingerprint(const LoopConfig& loop);

[[nodiscard]] std::string serialize_state(const StateFile& state);
// `body` followed by its checksum line: what serialize_state() ends with.
[[nodiscard]] std::string seal_state(const std::string& body);

struct StateRead {
  std::optional<StateFile> state;  // empty when there is no usable file
  bool missing = false;            // no file: a first start, not a problem
  std::string problem;             // why the file is not usable (empty when it is)
};
[[nodiscard]] StateRead parse_state(const std::string& text);
[[nodiscard]] StateRead read_state_file(const std::string& path);

// Crash-safe replacement of `path` by `text`; throws std::system_error naming the step.
void write_state_file(const std::string& path, const std::string& text);

// One writer per state file: an flock on .NAME.lock beside it, held for the owner's lifetime
// and released by the kernel however the process ends. Two daemons sharing a file would
// overwrite each other's learning (and their temporary files), and `abcd --forget` under a
// running daemon would be undone by its next write.
class StateLock {
 public:
  // Never throws: what went wrong is in problem() or other_holder().
  explicit StateLock(const std::string& state_path);

  [[nodiscard]] bool held() const { return fd_.valid(); }
  // Another process holds the lock: its process ID as it wrote it (0 when unreadable).
  [[nodiscard]] std::optional<long> other_holder() const { return other_holder_; }
  // Why the lock file could not be opened (a missing or read-only directory): nobody can
  // write the state file then, so there is nothing to protect.
  [[nodiscard]] const std::string& problem() const { return problem_; }
  [[nodiscard]] const std::string& path() const { return path_; }

 private:
  std::string path_;
  util::Fd fd_;  // closing it releases the lock
  std::optional<long> other_holder_;
  std::string problem_;
};

// Renames a file that could not be used to PATH.bad-YYYYMMDDTHHMMSSZ for diagnosis; the
// name it got, or empty when renaming failed too.
[[nodiscard]] std::string set_aside(const std::string& path, std::int64_t now_unix);

// No correct clock reads earlier than this (the date of abcd's source, fixed at build time):
// an instant before it comes from a clock not yet set, like a gateway's without an RTC
// before time synchronisation, which reads 1970 or the date its systemd was built.
[[nodiscard]] std::int64_t earliest_plausible_unix_time();

// How old an entry learned at `learned_at` is at `now_unix`. Known only when both instants
// are plausible (at or after `plausible_from`) and in order; otherwise the clock was unset at
// one of them or has been stepped back since, and `unknown_because` says which.
struct EntryAge {
  std::optional<std::int64_t> seconds;
  std::string unknown_because;
};
[[nodiscard]] EntryAge entry_age(std::int64_t learned_at, std::int64_t now_unix,
                                 std::int64_t plausible_from = earliest_plausible_unix_time());

// Whether an entry applies to `loop` now: empty when it does, else the reason it does not.
// An entry of unknown age (entry_age()) is never stale: a clock that was wrong must not
// throw away what was learned.
[[nodiscard]] std::string entry_problem(const LoopState& entry, const LoopConfig& loop,
                                        std::int64_t now_unix, double max_age_s);

// A human-readable account of the file (abcd --show-state).
[[nodiscard]] std::string describe_state(const StateFile& state);

}  // namespace abcd::daemon
