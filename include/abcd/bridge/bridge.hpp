// abcd-bridge's decisions, as pure code fed with frames and times: what abcd says on the bus
// (AbcdStatus, AbcdAlarm) becomes retained MQTT state with Home Assistant discovery, and an
// MQTT command becomes an AbcdCommand frame, only where the configuration allows commands.
// abcd-bridge itself (src/bin/abcd_bridge.cpp) moves frames and MQTT messages in and out.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "abcd/can/frame.hpp"
#include "abcd/core/types.hpp"
#include "abcd/daemon/frames.hpp"

namespace abcd::bridge {

struct BridgeLoop {
  std::string name;          // in topics and Home Assistant: letters, digits, '-' and '_'
  double max_output = 10.0;  // the manual output's upper limit offered to Home Assistant
  // The loop's CiA 401 module, as in abcd's configuration: its heartbeat's NMT state is
  // published. Empty: none (a loop on abcd's own frames).
  std::optional<std::uint8_t> node_id;
  // The loop has a run-enable or drive contacts (abcd's `drive`): Home Assistant gets their
  // entities.
  bool drive = false;
  // The loop's station pumps, as abcd's `station.pumps` names them, in its order: Home
  // Assistant gets entities and Modbus a block per pump. Empty: one pump, no station.
  std::vector<std::string> pumps;
  friend bool operator==(const BridgeLoop&, const BridgeLoop&) = default;
};

struct MqttSettings {
  std::string host = "localhost";
  int port = 1883;
  std::string client_id = "abcd-bridge";
  std::string username;  // empty: none
  std::string password;
  std::string ca_file;  // non-empty: TLS, the broker's certificate checked against it
  int keepalive_s = 30;
  std::string base_topic = "abcd";
  std::string discovery_prefix = "homeassistant";  // empty: no discovery
  bool commands = false;                           // MQTT may change the mode, relearn, clear
  friend bool operator==(const MqttSettings&, const MqttSettings&) = default;
};

// A Modbus TCP server for SCADA (docs/bridge.md, "Modbus TCP"): bound to `address`,
// localhost unless configured.
struct ModbusSettings {
  bool enabled = false;
  std::string address = "127.0.0.1";
  int port = 1502;
  bool commands = false;  // the holding registers may set the mode, relearn and clear faults
  friend bool operator==(const ModbusSettings&, const ModbusSettings&) = default;
};

// The register map: input register 0 counts the bridge's seconds (a watchdog SCADA can check),
// 1 the loops; loop i's block of 32 starts at 16 + 32·i, offsets below (30-31 are reserved
// and read 0). Values in thousandths are the frames' own resolution.
namespace registers {
inline constexpr std::uint16_t kWatchdog = 0;
inline constexpr std::uint16_t kLoops = 1;
inline constexpr std::uint16_t kFirstLoop = 16;
inline constexpr std::uint16_t kPerLoop = 32;
inline constexpr std::uint16_t kAvailable = 0;  // 1 while its AbcdStatus arrives
inline constexpr std::uint16_t kPhase = 1;      // AbcdStatus.Phase
inline constexpr std::uint16_t kCycle = 2;
inline constexpr std::uint16_t kFaults = 3;  // AbcdStatus.Faults bits
inline constexpr std::uint16_t kAlarms = 4;  // AbcdAlarm bits
inline constexpr std::uint16_t kMu = 5;      // ·1000
inline constexpr std::uint16_t kDelta = 6;   // ·1000
inline constexpr std::uint16_t kOutput = 7;  // ·1000
inline constexpr std::uint16_t kMode = 8;    // 0 auto, 1 off, 2 manual
// From AbcdCounters, once their page has arrived: saturating, 32-bit values high word first.
inline constexpr std::uint16_t kTimeConstant = 9;     // ·10 (0.1 s); 65535: none or integrating
inline constexpr std::uint16_t kPumpRunMinutes = 10;  // and 11
inline constexpr std::uint16_t kPumpStarts = 12;      // and 13
inline constexpr std::uint16_t kFullSpeedHours = 14;  // the energy estimate
inline constexpr std::uint16_t kFailSafeHours = 15;
// The NMT state of the loop's node as its heartbeat says (0 boot-up, 4 stopped,
// 5 operational, 127 pre-operational); kNoNode without a node or a recent heartbeat.
inline constexpr std::uint16_t kNodeState = 16;
inline constexpr std::uint16_t kNoNode = 65535;
// The control floats from the node's TPDO1: bit 0 the lower is wet, bit 1 the upper;
// kNoNode without a node or before its TPDO1.
inline constexpr std::uint16_t kFloats = 17;
inline constexpr std::uint16_t kDiagnosis = 18;  // AbcdAlarm.Diagnosis bits
// From AbcdFlows, once its page has arrived, in the frame's units (m³, or band volumes with
// flag band_volumes); 65535 (32-bit: both words) where the daemon says "not known".
inline constexpr std::uint16_t kFlowFlags = 19;       // AbcdFlows.Flags
inline constexpr std::uint16_t kExternalFlow = 20;    // ·10 (0.1 m³/h)
inline constexpr std::uint16_t kPumpFlow = 21;        // ·10, at the present output
inline constexpr std::uint16_t kPumpCapacity = 22;    // ·10, at full output
inline constexpr std::uint16_t kCapacityShare = 23;   // ·1000, of the commissioned capacity
inline constexpr std::uint16_t kPumpedVolume = 24;    // and 25: whole m³
inline constexpr std::uint16_t kSpecificEnergy = 26;  // Wh/m³
inline constexpr std::uint16_t kTimeToSpill = 27;     // s, saturating; 65535: not heading there
inline constexpr std::uint16_t kTimeToDry = 28;       // s, likewise
// AbcdAlarm.Drive bits (protocol::drive: run-enable, running, fault contact, tripped, no run
// feedback); kNoNode before an AbcdAlarm that carries them.
inline constexpr std::uint16_t kDrive = 29;
// A station's pumps (a loop with `pumps`): pump p of loop i has kPerPump registers at
// station_base(i) + kPerPump·p, from AbcdCounters' pump pages, each 65535 (32-bit: both
// words) before its page has arrived. Fixed addresses, above every loop's block, so that
// a loop added to the configuration moves no station's registers.
inline constexpr std::uint16_t kFirstStation = 10000;
inline constexpr std::uint16_t kPerPump = 8;
inline constexpr std::uint16_t kPerStation = kPerPump * protocol::kStationPumpPages;
inline constexpr std::uint16_t kPumpState = 0;  // bit 0 duty, 1 assisting, 2 faulted (latched)
inline constexpr std::uint16_t kPumpRunMinutesOfPump = 1;      // and 2
inline constexpr std::uint16_t kPumpStartsOfPump = 3;          // and 4
inline constexpr std::uint16_t kPumpFullSpeedHoursOfPump = 5;  // its energy estimate, whole h
[[nodiscard]] constexpr std::uint16_t station_base(std::size_t loop) {
  return static_cast<std::uint16_t>(kFirstStation + kPerStation * loop);
}
// Holding registers of loop i, at the same base: writing the command register sends
// AbcdCommand with that code (0 auto, 1 off, 2 manual at the manual output, 3 relearn,
// 4 clear fault); the manual output register (·1000) is written first.
inline constexpr std::uint16_t kCommand = 0;
inline constexpr std::uint16_t kManualOutput = 1;
[[nodiscard]] constexpr std::uint16_t base(std::size_t loop) {
  return static_cast<std::uint16_t>(kFirstLoop + kPerLoop * loop);
}
// The loop whose block holds `address`, at or above kFirstLoop.
[[nodiscard]] constexpr std::size_t loop_of(std::uint16_t address) {
  return static_cast<std::size_t>(address - kFirstLoop) / kPerLoop;
}
// The offset of `address` within its loop's block; empty below the first loop's.
[[nodiscard]] constexpr std::optional<std::uint16_t> offset_in_loop(std::uint16_t address) {
  if (address < kFirstLoop) return std::nullopt;
  return static_cast<std::uint16_t>((address - kFirstLoop) % kPerLoop);
}
}  // namespace registers

struct BridgeConfig {
  std::string interface = "can0";
  std::vector<BridgeLoop> loops;  // by loop index, as in abcd's configuration
  MqttSettings mqtt;
  ModbusSettings modbus;
  // A loop whose AbcdStatus has not been seen for this long is published unavailable.
  Seconds status_timeout = 3.0;
  friend bool operator==(const BridgeConfig&, const BridgeConfig&) = default;
};

// Throws config::ConfigError naming the source, the line and the key.
[[nodiscard]] BridgeConfig parse_bridge_config(const std::string& text, const std::string& source);
[[nodiscard]] BridgeConfig load_bridge_config(const std::string& path);

struct MqttMessage {
  std::string topic;
  std::string payload;
  bool retain = true;
  friend bool operator==(const MqttMessage&, const MqttMessage&) = default;
};

// What the bus last said of one loop.
struct LoopReport {
  std::optional<std::uint8_t> phase;  // AbcdStatus.Phase, raw
  std::uint8_t cycle = 0;
  std::uint8_t faults = 0;
  double mu = 0.0;
  double delta = 0.0;
  double output = 0.0;
  std::optional<std::uint8_t> alarms;  // AbcdAlarm, for loops that send it
  std::uint8_t diagnosis = 0;          // AbcdAlarm.Diagnosis (0 from a 1-byte AbcdAlarm)
  std::optional<std::uint8_t> drive;   // AbcdAlarm.Drive; empty from a shorter AbcdAlarm
  // The learned time constant (AbcdCounters); empty: no model, integrating, or not heard yet.
  std::optional<double> time_constant;
  // The node's last heartbeat (NMT state, raw), and whether it is older than status_timeout.
  std::optional<std::uint8_t> node_state;
  bool node_silent = true;
  // The node's TPDO1 byte 0, the control floats' bits (CiA 401 inputs 1 and 2).
  std::optional<std::uint8_t> floats;
  Seconds last_heartbeat = -kNever;
  Seconds last_status = -kNever;
  std::uint64_t status_frames = 0;
  friend bool operator==(const LoopReport&, const LoopReport&) = default;
};

// AbcdCounters as last received, each page's values empty until it arrived.
// A station pump's page of AbcdCounters as last received.
struct StationPumpCounters {
  double run_s = 0.0;
  double starts = 0.0;
  bool duty = false;
  bool assist = false;
  bool faulted = false;
  friend bool operator==(const StationPumpCounters&, const StationPumpCounters&) = default;
};

struct LoopCounters {
  std::optional<double> pump_run_s;
  std::optional<double> pump_starts;
  std::optional<double> full_speed_s;
  std::optional<double> starts_refused;
  std::optional<double> learned_ago_s;  // as the daemon sent it, at learned_page_at
  Seconds learned_page_at = 0.0;
  std::array<std::optional<double>, daemon::kStatusPhaseCount> in_phase_s;
  std::array<std::optional<StationPumpCounters>, protocol::kStationPumpPages> pumps;
  // From each pump's energy page, which comes before the pump pages.
  std::array<std::optional<double>, protocol::kStationPumpPages> pump_full_speed_s;
  // The pump pages seen in this round and in the last: a round ends with the last pump's.
  std::size_t station_pumps = 0;
  std::size_t station_pumps_last_round = 0;
  friend bool operator==(const LoopCounters&, const LoopCounters&) = default;
};

// AbcdFlows as last received, each page's values empty until it arrived or while the
// daemon says "not known".
struct LoopFlows {
  std::optional<std::uint8_t> flags;    // protocol::flow_flag
  std::optional<double> external_flow;  // m³/h (band volumes per hour with kBandVolumes)
  std::optional<double> pump_flow;
  std::optional<double> pump_capacity;
  std::optional<double> capacity_share;
  std::optional<double> pumped_volume;    // m³ (band volumes)
  std::optional<double> specific_energy;  // kWh/m³ (kWh per band volume)
  std::optional<double> time_to_limit;    // s, toward the limit the flags name
  std::optional<double> beyond_switch;    // m past the switch the level left
  friend bool operator==(const LoopFlows&, const LoopFlows&) = default;
};

// Why a Modbus write is refused, as the exception code the client gets.
enum class WriteRefusal : std::uint8_t {
  kIllegalFunction = 1,  // commands are off: no register may be written
  kIllegalAddress = 2,   // not a loop's command or manual-output register
  kIllegalValue = 3,     // a command code or an output out of range
};
struct RefusedWrite {
  WriteRefusal code;
  std::string reason;
};

class Bridge {
 public:
  explicit Bridge(BridgeConfig config);

  // A frame from the bus at time t; true when it changed what a loop's state topic says.
  bool on_frame(Seconds t, const can::Frame& frame);
  // The messages that changed since the last call: state topics of loops whose report
  // changed, and availability topics of loops that went quiet or came back.
  [[nodiscard]] std::vector<MqttMessage> take_changes(Seconds t);
  // Everything, for a (re)connection: the bridge online, discovery, every loop's
  // availability and state. Retained, so the broker keeps the latest for new subscribers.
  [[nodiscard]] std::vector<MqttMessage> everything(Seconds t) const;

  [[nodiscard]] std::string bridge_availability_topic() const;
  [[nodiscard]] static constexpr std::string_view online() { return "online"; }
  [[nodiscard]] static constexpr std::string_view offline() { return "offline"; }
  // The topic filter the bridge subscribes to when commands are allowed.
  [[nodiscard]] std::string command_filter() const;
  // An MQTT message on a command topic: the AbcdCommand frame it asks for, or why it is
  // refused (commands off, unknown loop or command, a payload that is not a valid value).
  [[nodiscard]] std::variant<can::Frame, std::string> command(std::string_view topic,
                                                              std::string_view payload);

  // The input registers as they are at time t (registers::*), `count` of them from 0.
  [[nodiscard]] std::vector<std::uint16_t> input_registers(Seconds t, std::size_t count) const;
  // Every loop's block, and with a station the station blocks up to the last one's.
  [[nodiscard]] std::size_t register_count() const;
  // Why a write of `value` to holding register `address` would be refused; empty when not.
  [[nodiscard]] std::optional<RefusedWrite> refuses_write(std::uint16_t address,
                                                          std::uint16_t value) const;
  // A write of `value` to holding register `address`: the frame to send when it is a loop's
  // command register, nothing for its manual output register, or why it is refused.
  [[nodiscard]] std::variant<std::monostate, can::Frame, RefusedWrite> holding_write(
      std::uint16_t address, std::uint16_t value);

  // Home Assistant discovery configs outlive a configuration that dropped their entity (a
  // loop renamed, commands turned off). The bridge keeps the list of the config topics it
  // published in a retained message of its own; the list of a previous run, as the broker
  // kept it, gives the topics to clear (an empty retained message removes the entity).
  [[nodiscard]] std::string discovery_list_topic() const;
  [[nodiscard]] std::vector<MqttMessage> retire_stale_discovery(std::string_view previous) const;

  [[nodiscard]] const BridgeConfig& config() const { return config_; }
  [[nodiscard]] const LoopReport& report(std::size_t loop) const { return reports_.at(loop); }
  [[nodiscard]] MqttMessage state_message(std::size_t loop) const;
  [[nodiscard]] const LoopCounters& counters(std::size_t loop) const { return counters_.at(loop); }
  // Retained, once per round of AbcdCounters pages (15 s), so that an idle state topic stays
  // idle while the run time counts.
  [[nodiscard]] MqttMessage counters_message(std::size_t loop, Seconds t) const;
  [[nodiscard]] MqttMessage flows_message(std::size_t loop) const;

 private:
  [[nodiscard]] std::vector<MqttMessage> discovery() const;
  // The list of `configs`' topics (discovery()'s, made once for both).
  [[nodiscard]] MqttMessage discovery_list(const std::vector<MqttMessage>& configs) const;
  // A heartbeat (NMT error control) frame: whether it was one of a configured node.
  bool take_heartbeat(Seconds t, const can::Frame& frame);
  // A module's TPDO1: whether it changed a configured loop's floats.
  bool take_floats(const can::Frame& frame);
  [[nodiscard]] MqttMessage loop_availability(std::size_t loop, Seconds t) const;
  [[nodiscard]] bool available(std::size_t loop, Seconds t) const;
  // Whether the loop's node sent a heartbeat within status_timeout (the state topic says it
  // from the last round's verdict, node_silent).
  [[nodiscard]] bool node_heard(std::size_t loop, Seconds t) const;
  [[nodiscard]] std::string loop_topic(std::size_t loop) const;
  [[nodiscard]] can::Frame command_frame(std::size_t loop, std::uint8_t code, double speed) const;
  // An AbcdCounters frame of loop `i`; whether it changed the state topic (T).
  bool take_counters(std::size_t i, Seconds t, const can::Frame& frame);
  void take_flows(std::size_t i, const can::Frame& frame);

  BridgeConfig config_;
  std::vector<LoopReport> reports_;
  std::vector<bool> state_dirty_;
  std::vector<LoopCounters> counters_;
  std::vector<bool> counters_dirty_;
  std::vector<LoopFlows> flows_;
  std::vector<bool> flows_dirty_;
  std::vector<bool> published_available_;
  std::vector<double> manual_output_;  // what manual mode will apply when it is selected
  Seconds started_ = kNever;           // the first call that knew the time: the watchdog's zero
};

}  // namespace abcd::bridge
