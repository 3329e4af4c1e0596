// The daemon's configuration (/etc/abcd/abcd.yaml), validated before anything is sent on
// the bus: unknown keys, wrong types, out-of-range and contradictory values are errors that
// name the file, the line and the key (docs/configuration.md, "Daemon").
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "abcd/can/signal.hpp"
#include "abcd/canopen/configuration.hpp"
#include "abcd/canopen/eds.hpp"
#include "abcd/core/enum_names.hpp"
#include "abcd/daemon/loop.hpp"
#include "abcd/protocol/frames.hpp"
#include "abcd/protocol/identifiers.hpp"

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

// 0x1029 sub 1: the NMT state the node falls to on a communication error (an RPDO deadline
// missed, a heartbeat it consumes lost); kLeave writes nothing.
enum class CommunicationErrorBehaviour : std::uint8_t {
  kPreOperational = 0,
  kNoChange = 1,
  kStopped = 2,
  kLeave = 3,
};

inline constexpr std::array<EnumName<CommunicationErrorBehaviour>, 4>
    kCommunicationErrorBehaviourNames{{
        {CommunicationErrorBehaviour::kPreOperational, "pre-operational"},
        {CommunicationErrorBehaviour::kNoChange, "no-change"},
        {CommunicationErrorBehaviour::kStopped, "stopped"},
        {CommunicationErrorBehaviour::kLeave, "leave"},
    }};
constexpr const auto& enum_names(CommunicationErrorBehaviour /*tag*/) {
  return kCommunicationErrorBehaviourNames;
}

// The CiA 401 I/O module a loop's switches and pump are wired to, which abcd brings up and
// watches as its NMT master (docs/configuration.md, "CANopen"). Loops on one node share
// every setting but analog_output.
struct CanopenConfig {
  unsigned node = 1;
  // The module's EDS (as given, relative to the configuration file), and what abcd took
  // from it; none: the textbook CiA 401 module (TPDO1, RPDO2, every object).
  std::string eds;
  std::optional<canopen::Cia401Module> module;
  // The module's counts at the actuator's minimum and maximum; none: the EDS's range of the
  // output when it gives one, else 1 count per 0.001 actuator unit (mV for 0-10 V).
  std::optional<std::pair<double, double>> output_counts;
  unsigned analog_output = 1;   // the pump's channel: 0x6411 sub 1..4, 16 bits each in RPDO2
  bool nmt_master = true;       // false: another master owns the network; abcd only watches
  Seconds heartbeat = 0.1;      // written to 0x1017; 0 turns the node's heartbeat off
  Seconds rpdo_deadline = 0.5;  // 0x1401 sub 5; 0 turns the monitoring off
  // Node guarding, for a module whose own heartbeat is not in use (none in its EDS, or
  // heartbeat_s 0): 0x100C and 0x100D.
  Seconds guard_time = 0.1;
  unsigned life_time_factor = 3;
  CommunicationErrorBehaviour communication_error = CommunicationErrorBehaviour::kPreOperational;
  unsigned device_profile = 401;              // checked in 0x1000's low 16 bits; 0: not checked
  std::optional<std::uint32_t> vendor_id;     // checked in 0x1018 sub 1 when given
  std::optional<std::uint32_t> product_code;  // checked in 0x1018 sub 2 when given
  bool store = false;  // "save" to 0x1010 after configuring: wears the node's flash
  Seconds sdo_timeout = 0.5;
  std::vector<canopen::ObjectWrite> writes;  // the integrator's own, after abcd's
  friend bool operator==(const CanopenConfig&, const CanopenConfig&) = default;
};

// One pump of a station as wired: its speed output and its fault contact.
struct PumpWiring {
  can::Signal output;
  // The analog output (0x6411 sub) of the module it is on; 0: no managed module.
  unsigned analog_output = 0;
  std::optional<SwitchSignal> fault;  // 1 = tripped, after inversion
  // A CiA 401 module of its own (a station pump's `node`), of the loop's module's kind and
  // settings, on its node-ID and with this analog output; none: on the loop's module.
  std::optional<CanopenConfig> module;
  friend bool operator==(const PumpWiring&, const PumpWiring&) = default;
};

struct LoopConfig {
  LoopParams params;
  SwitchSignal lower;
  SwitchSignal upper;
  std::optional<SwitchSignal> high_alarm;  // fitted when given (params.high_alarm.fitted)
  std::optional<SwitchSignal> low_alarm;
  can::Signal pump;
  unsigned index = 0;  // AbcdStatus/AbcdCommand identifier offset
  Seconds setpoint_period = protocol::cycle_seconds(protocol::kPumpSetpoint);
  Seconds status_period = protocol::cycle_seconds(protocol::kAbcdStatus);
  // How often the I/O node repeats LevelSwitches.
  Seconds switch_cycle = protocol::cycle_seconds(protocol::kLevelSwitches);
  std::optional<CanopenConfig> canopen;  // none: the node is left to someone else
  // The pump's drive, wired where params.drive says: its run-enable (one bit, in the pump's
  // frame when it has the pump's identifier, else in a frame of its own this long), and its
  // run and fault contacts (1 = running, 1 = tripped, after inversion).
  std::optional<can::Signal> run_enable;
  std::uint8_t run_enable_frame_length = 0;
  std::optional<SwitchSignal> running;
  std::optional<SwitchSignal> drive_fault;
  // A station's pumps, in params.station's order, the first one's output being `pump` (and
  // its analog output canopen's); empty: one pump, on `pump`.
  std::vector<PumpWiring> pumps;
  [[nodiscard]] const can::Signal& pump_signal(std::size_t i) const {
    return pumps.empty() ? pump : pumps.at(i).output;
  }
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
  // The run counters are written at least this often, so that a power cut loses no more of
  // them (0: only with what was learned, and at a stop).
  Seconds counters_interval = 3600.0;
  [[nodiscard]] double max_age_s() const { return max_age_days * 86400.0; }
  // The file to use, `state_directory` being systemd's $STATE_DIRECTORY (or null).
  [[nodiscard]] std::string path(const char* state_directory) const;
  friend bool operator==(const StateConfig&, const StateConfig&) = default;
};

// abcd as a CANopen node of its own on the bus (docs/configuration.md, "CANopen").
struct CanopenMasterConfig {
  unsigned node_id = protocol::kDefaultMasterNodeId;  // abcd's heartbeat is 0x700 + it
  unsigned heartbeat_ms = 100;                        // 0: abcd produces no heartbeat
  // What each module's heartbeat consumer (0x1016) gives abcd's heartbeat: longer than the
  // default RPDO deadline, so that a module with both reacts first, as it did before abcd
  // had a heartbeat, to its deadline (EMCY 0x8250, which says abcd's frames were late).
  unsigned consumer_time_ms = 1000;
  friend bool operator==(const CanopenMasterConfig&, const CanopenMasterConfig&) = default;
};

struct DaemonConfig {
  std::string source;
  std::string interface = "can0";
  LogLevel log_level = LogLevel::kInfo;
  bool interface_control = false;  // restart a bus-off controller through libsocketcan
  RealTime realtime;
  StateConfig state;
  CanopenMasterConfig canopen;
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
