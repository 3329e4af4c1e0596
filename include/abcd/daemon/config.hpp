// The daemon's configuration (/etc/abcd/abcd.yaml), validated before anything is sent on
// the bus: unknown keys, wrong types, out-of-range and contradictory values are errors that
// name the file, the line and the key (docs/configuration.md, "Daemon").
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "abcd/can/signal.hpp"
#include "abcd/daemon/loop.hpp"
#include "abcd/util/enum_names.hpp"

namespace abcd::daemon {

// spdlog's levels, in its order, by the names the configuration uses.
enum class LogLevel : std::uint8_t { kTrace, kDebug, kInfo, kWarning, kError, kCritical };

inline constexpr std::array<EnumName<LogLevel>, 6> kLogLevelNames{{
    {LogLevel::kTrace, "trace"},
    {LogLevel::kDebug, "debug"},
    {LogLevel::kInfo, "info"},
    {LogLevel::kWarning, "warning"},
    {LogLevel::kError, "error"},
    {LogLevel::kCritical, "critical"},
}};
constexpr const auto& enum_names(LogLevel /*tag*/) {
  return kLogLevelNames;
}

struct SwitchSignal {
  can::Signal signal;
  bool invert = false;  // a normally-closed float: 1 on the wire means dry
  friend bool operator==(const SwitchSignal&, const SwitchSignal&) = default;
};

struct LoopConfig {
  LoopParams params;
  SwitchSignal lower;
  SwitchSignal upper;
  can::Signal pump;
  unsigned index = 0;             // AbcdStatus/AbcdCommand identifier offset
  Seconds setpoint_period = 0.1;  // PumpSetpoint repetition
  Seconds status_period = 1.0;    // AbcdStatus repetition
  Seconds switch_cycle = 0.1;     // how often the I/O node repeats LevelSwitches
  friend bool operator==(const LoopConfig&, const LoopConfig&) = default;
};

struct RealTime {
  int priority = 0;  // SCHED_FIFO priority 1..99; 0: normal scheduling
  bool lock_memory = false;
  friend bool operator==(const RealTime&, const RealTime&) = default;
};

// The state file (docs/operations.md, "State file").
struct StateConfig {
  bool enabled = true;
  std::string file;  // empty: $STATE_DIRECTORY/state.yaml, else /var/lib/abcd/state.yaml
  // An older entry is not applied; 0: any age. Kept in the file's unit, so that it prints
  // as it was read.
  double max_age_days = 30.0;
  Seconds min_interval = 60.0;  // between two writes, so a flapping plant cannot wear a card
  [[nodiscard]] double max_age_s() const { return max_age_days * 86400.0; }
  // The file to use, `state_directory` being systemd's $STATE_DIRECTORY (or null).
  [[nodiscard]] std::string path(const char* state_directory) const;
  friend bool operator==(const StateConfig&, const StateConfig&) = default;
};

struct DaemonConfig {
  std::string source;
  std::string interface = "can0";
  LogLevel log_level = LogLevel::kInfo;
  bool interface_control = false;  // restart a bus-off controller through libsocketcan
  RealTime realtime;
  StateConfig state;
  std::vector<LoopConfig> loops;
  friend bool operator==(const DaemonConfig&, const DaemonConfig&) = default;
};

// Throws config::ConfigError naming the source, the line and the key.
[[nodiscard]] DaemonConfig parse_daemon_config(const std::string& text, const std::string& source);
[[nodiscard]] DaemonConfig load_daemon_config(const std::string& path);
// The effective configuration, every default filled in, as YAML (for --check-config): every
// key the parser reads, numbers in their shortest exact form, so that parsing the text gives
// back an equal configuration.
[[nodiscard]] std::string to_yaml(const DaemonConfig& config);
// The keys whose change a reload cannot apply to a running daemon (the state file, real-time
// scheduling, both set up once at start): what the reload's log says waits for a restart.
[[nodiscard]] std::vector<std::string> changes_for_next_start(const DaemonConfig& running,
                                                              const DaemonConfig& reread);

}  // namespace abcd::daemon
