#include "abcd/bridge/bridge.hpp"

#include <arpa/inet.h>

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <initializer_list>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <tuple>
#include <utility>

#include "abcd/can/signal.hpp"
#include "abcd/canopen/protocol.hpp"
#include "abcd/config/yaml_reader.hpp"
#include "abcd/daemon/frames.hpp"
#include "abcd/protocol/objects.hpp"
#include "abcd/protocol/values.hpp"

namespace abcd::bridge {
namespace {

using nlohmann::json;
namespace frames = daemon::frames;

// AbcdStatus.Faults and AbcdAlarm.Alarms, bit by bit, under their protocol names: the state
// topic's and Home Assistant's.
using protocol::kAlarmNames;
using protocol::kDiagnosisNames;
using protocol::kFaultNames;

// Payloads larger than any valid command are refused before they are looked at.
constexpr std::size_t kMaxCommandPayload = 32;

bool valid_name(std::string_view name) {
  return !name.empty() && name.size() <= 64 && std::all_of(name.begin(), name.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '-' ||
           c == '_';
  });
}

std::string on_off(bool on) {
  return on ? "ON" : "OFF";
}

std::string_view mode_of(std::optional<std::uint8_t> phase) {
  if (!phase) return "unknown";
  if (*phase == static_cast<std::uint8_t>(daemon::StatusPhase::kOff)) return "off";
  if (*phase == static_cast<std::uint8_t>(daemon::StatusPhase::kManual)) return "manual";
  return "auto";
}

std::string joined(std::initializer_list<std::string_view> parts) {
  std::string out;
  for (const std::string_view part : parts) out.append(part);
  return out;
}

// Rounded as the frames carry them (0.001 units), so that an unchanged report is the same text.
double milli(double value) {
  return std::round(value * 1000.0) / 1000.0;
}

// One entry of `loops`, after the ones already read.
BridgeLoop parse_loop(config::YamlMap& loop, const std::vector<BridgeLoop>& before) {
  BridgeLoop l;
  l.name = loop.string("name");
  if (!valid_name(l.name)) {
    throw loop.error("name", "'" + l.name +
                                 "' must be 1-64 letters, digits, '-' or '_' (it is part of "
                                 "MQTT topics)");
  }
  for (const auto& other : before) {
    if (other.name == l.name) throw loop.error("name", "'" + l.name + "' is given twice");
  }
  if (l.name == "bridge") {
    throw loop.error("name", "'bridge' is the bridge's own topic (abcd/bridge/availability)");
  }
  l.max_output = loop.number_or("max_output", l.max_output, {0.0, 65.535, true});
  // Several loops may share one module, as in abcd's configuration.
  if (loop.has("node_id")) {
    l.node_id = static_cast<std::uint8_t>(loop.integer_or("node_id", 1, 1, 127));
  }
  l.drive = loop.boolean_or("drive", false);
  if (loop.has("pumps")) {
    l.pumps = loop.strings("pumps");
    if (l.pumps.size() < 2 || l.pumps.size() > protocol::kStationPumpPages) {
      throw loop.error("pumps", "names " + std::to_string(l.pumps.size()) +
                                    " pumps; a station has 2 to " +
                                    std::to_string(protocol::kStationPumpPages));
    }
    for (auto pump = l.pumps.begin(); pump != l.pumps.end(); ++pump) {
      if (!valid_name(*pump)) {
        throw loop.error("pumps", "'" + *pump +
                                      "' must be 1-64 letters, digits, '-' or '_' (it is part "
                                      "of Home Assistant's entity ids)");
      }
      if (std::find(l.pumps.begin(), pump, *pump) != pump) {
        throw loop.error("pumps", "'" + *pump + "' is given twice");
      }
    }
  }
  loop.finish();
  return l;
}

// The input registers being filled: values rounded and saturated to 16 bits, addresses past
// the requested count left out.
class RegisterSheet {
 public:
  explicit RegisterSheet(std::size_t count) : values_(count, 0) {}
  void put(std::size_t address, double value) {
    if (address < values_.size()) {
      values_[address] = static_cast<std::uint16_t>(std::clamp(std::round(value), 0.0, 65535.0));
    }
  }
  // Whole, saturated at 32 bits, high word first.
  void put32(std::size_t address, double value) {
    const double v = std::clamp(std::floor(value), 0.0, 4294967295.0);
    put(address, std::floor(v / 65536.0));
    put(address + 1, std::fmod(v, 65536.0));
  }
  void put_counters(std::size_t base, const LoopCounters& c) {
    if (c.pump_run_s) put32(base + registers::kPumpRunMinutes, *c.pump_run_s / 60.0);
    if (c.pump_starts) put32(base + registers::kPumpStarts, *c.pump_starts);
    if (c.full_speed_s)
      put(base + registers::kFullSpeedHours, std::floor(*c.full_speed_s / 3600.0));
    const auto& fail_safe = c.in_phase_s[static_cast<std::size_t>(daemon::StatusPhase::kFailSafe)];
    if (fail_safe) put(base + registers::kFailSafeHours, std::floor(*fail_safe / 3600.0));
  }
  void put_flows(std::size_t base, const LoopFlows& f) {
    put(base + registers::kFlowFlags, f.flags.value_or(0));
    // 65535 is "not known": a known value saturates one below it.
    const auto put_or_unknown = [&](std::uint16_t offset, const std::optional<double>& v,
                                    double scale) {
      put(base + offset, v ? std::min(std::round(scale * *v), 65534.0) : 65535.0);
    };
    put_or_unknown(registers::kExternalFlow, f.external_flow, 10.0);
    put_or_unknown(registers::kPumpFlow, f.pump_flow, 10.0);
    put_or_unknown(registers::kPumpCapacity, f.pump_capacity, 10.0);
    put_or_unknown(registers::kCapacityShare, f.capacity_share, 1000.0);
    put32(base + registers::kPumpedVolume, f.pumped_volume.value_or(4294967295.0));
    put_or_unknown(registers::kSpecificEnergy, f.specific_energy, 1000.0);
    namespace flag = protocol::flow_flag;
    const bool spill = (f.flags.value_or(0) & flag::kTowardSpill) != 0;
    const bool dry = (f.flags.value_or(0) & flag::kTowardDry) != 0;
    put_or_unknown(registers::kTimeToSpill, spill ? f.time_to_limit : std::nullopt, 1.0);
    put_or_unknown(registers::kTimeToDry, dry ? f.time_to_limit : std::nullopt, 1.0);
  }
  void put_station_pump(std::size_t base, const std::optional<StationPumpCounters>& pump,
                        const std::optional<double>& full_speed_s) {
    put(base + registers::kPumpFullSpeedHoursOfPump,
        full_speed_s ? std::min(std::floor(*full_speed_s / 3600.0), 65534.0) : 65535.0);
    if (!pump) {
      for (std::uint16_t r = 0; r < registers::kPumpFullSpeedHoursOfPump; ++r) {
        put(base + r, 65535.0);
      }
      return;
    }
    put(base + registers::kPumpState,
        (pump->duty ? 1.0 : 0.0) + (pump->assist ? 2.0 : 0.0) + (pump->faulted ? 4.0 : 0.0));
    put32(base + registers::kPumpRunMinutesOfPump, pump->run_s / 60.0);
    put32(base + registers::kPumpStartsOfPump, pump->starts);
  }
  [[nodiscard]] std::vector<std::uint16_t> take() { return std::move(values_); }

 private:
  std::vector<std::uint16_t> values_;
};

}  // namespace

BridgeConfig parse_bridge_config(const std::string& text, const std::string& source) {
  config::YamlMap root(config::parse_yaml(text, source), source, "");
  BridgeConfig c;
  c.interface = root.string_or("interface", c.interface);
  c.status_timeout = root.number_or("status_timeout_s", c.status_timeout, {0.1, 3600.0, false});
  for (config::YamlMap loop : root.sequence_of_maps("loops")) {
    c.loops.push_back(parse_loop(loop, c.loops));
  }
  if (c.loops.empty()) throw root.error("loops", "give at least one loop, as in abcd's order");
  // Loop 256's AbcdStatus identifier would be loop 0's AbcdCommand.
  if (c.loops.size() > 255) throw root.error("loops", "at most 255 loops share one bus");
  config::YamlMap mqtt = root.map_or_empty("mqtt");
  MqttSettings& m = c.mqtt;
  m.host = mqtt.string_or("host", m.host);
  m.port = static_cast<int>(mqtt.integer_or("port", m.port, 1, 65535));
  m.client_id = mqtt.string_or("client_id", m.client_id);
  if (m.client_id.empty()) throw mqtt.error("client_id", "must not be empty");
  m.username = mqtt.string_or("username", m.username);
  m.password = mqtt.string_or("password", m.password);
  m.ca_file = mqtt.string_or("ca_file", m.ca_file);
  m.keepalive_s = static_cast<int>(mqtt.integer_or("keepalive_s", m.keepalive_s, 5, 3600));
  m.base_topic = mqtt.string_or("base_topic", m.base_topic);
  m.discovery_prefix = mqtt.string_or("discovery_prefix", m.discovery_prefix);
  m.commands = mqtt.boolean_or("commands", m.commands);
  if (root.has("modbus")) {
    config::YamlMap modbus = root.map("modbus");
    c.modbus.enabled = true;
    c.modbus.address = modbus.string_or("address", c.modbus.address);
    in_addr parsed{};
    if (inet_pton(AF_INET, c.modbus.address.c_str(), &parsed) != 1) {
      throw modbus.error("address", "'" + c.modbus.address + "' is not an IPv4 address");
    }
    c.modbus.port = static_cast<int>(modbus.integer_or("port", c.modbus.port, 1, 65535));
    c.modbus.commands = modbus.boolean_or("commands", c.modbus.commands);
    modbus.finish();
  }
  for (const auto& [key, topic] : {std::pair{"base_topic", &m.base_topic},
                                   std::pair{"discovery_prefix", &m.discovery_prefix}}) {
    if (topic->find_first_of("+#") != std::string::npos ||
        (!topic->empty() && (topic->front() == '/' || topic->back() == '/'))) {
      throw mqtt.error(key, "'" + *topic + "' must not hold '+' or '#' nor begin or end with '/'");
    }
  }
  if (m.base_topic.empty()) throw mqtt.error("base_topic", "must not be empty");
  if (!m.password.empty() && m.username.empty()) {
    throw mqtt.error("password", "needs a username");
  }
  mqtt.finish();
  root.finish();
  return c;
}

BridgeConfig load_bridge_config(const std::string& path) {
  return parse_bridge_config(config::read_text_file(path), path);
}

Bridge::Bridge(BridgeConfig config)
    : config_(std::move(config)),
      reports_(config_.loops.size()),
      state_dirty_(config_.loops.size(), false),
      counters_(config_.loops.size()),
      counters_dirty_(config_.loops.size(), false),
      flows_(config_.loops.size()),
      flows_dirty_(config_.loops.size(), false),
      published_available_(config_.loops.size(), false),
      manual_output_(config_.loops.size(), 0.0) {}

bool Bridge::on_frame(Seconds t, const can::Frame& frame) {
  if (!std::isfinite(started_)) started_ = t;
  if (frame.remote) return false;
  if (!frame.extended) return take_heartbeat(t, frame) || take_floats(frame);
  for (std::size_t i = 0; i < reports_.size(); ++i) {
    const auto index = static_cast<unsigned>(i);
    LoopReport& report = reports_[i];
    const LoopReport before = report;
    if (frames::status_phase(index).matches(frame)) {
      const auto phase = can::decode(frames::status_phase(index), frame.payload());
      const auto output = can::decode(frames::status_output(index), frame.payload());
      if (!phase || !output || !daemon::status_phase_from_raw(*phase)) return false;  // garbage
      report.phase = static_cast<std::uint8_t>(*phase);
      report.cycle = static_cast<std::uint8_t>(
          can::decode(frames::status_cycle(index), frame.payload()).value_or(0.0));
      report.faults = static_cast<std::uint8_t>(
          can::decode(frames::status_faults(index), frame.payload()).value_or(0.0));
      report.mu = milli(can::decode(frames::status_mu(index), frame.payload()).value_or(0.0));
      report.delta = milli(can::decode(frames::status_delta(index), frame.payload()).value_or(0.0));
      report.output = milli(*output);
      report.last_status = t;
      ++report.status_frames;
    } else if (frames::alarms(index).matches(frame)) {
      const auto alarms = can::decode(frames::alarms(index), frame.payload());
      if (!alarms) return false;
      report.alarms = static_cast<std::uint8_t>(*alarms);
      report.diagnosis = static_cast<std::uint8_t>(
          can::decode(frames::diagnosis(index), frame.payload()).value_or(0.0));
      const auto drive = can::decode(frames::drive(index), frame.payload());
      report.drive =
          drive ? std::optional<std::uint8_t>(static_cast<std::uint8_t>(*drive)) : std::nullopt;
    } else if (frames::counters_page(index).matches(frame)) {
      return take_counters(i, t, frame);
    } else if (frames::flows(index, protocol::flows::kPage).matches(frame)) {
      take_flows(i, frame);
      return false;
    } else {
      continue;
    }
    LoopReport compared = report;
    compared.last_status = before.last_status;
    compared.status_frames = before.status_frames;
    const bool changed = compared != before;
    if (changed) state_dirty_[i] = true;
    return changed;
  }
  return false;
}

bool Bridge::take_heartbeat(Seconds t, const can::Frame& frame) {
  if (frame.length < 1 || !canopen::nmt_state_from(frame.data[0])) return false;
  bool changed = false;
  for (std::size_t i = 0; i < reports_.size(); ++i) {
    const auto node = config_.loops[i].node_id;
    if (!node || frame.id != canopen::heartbeat_id(*node)) continue;
    LoopReport& report = reports_[i];
    if (report.node_silent || report.node_state != frame.data[0]) {
      state_dirty_[i] = true;
      changed = true;
    }
    report.node_state = frame.data[0];
    report.node_silent = false;
    report.last_heartbeat = t;
  }
  return changed;
}

bool Bridge::take_floats(const can::Frame& frame) {
  if (frame.length < 1) return false;
  const std::uint8_t floats =
      frame.data[0] & (protocol::cia401_input::kLowerSwitch | protocol::cia401_input::kUpperSwitch);
  bool changed = false;
  for (std::size_t i = 0; i < reports_.size(); ++i) {
    const auto node = config_.loops[i].node_id;
    if (!node || frame.id != protocol::kTpdo1Base + *node) continue;
    LoopReport& report = reports_[i];
    if (report.floats != floats) {
      state_dirty_[i] = true;
      changed = true;
    }
    report.floats = floats;
  }
  return changed;
}

bool Bridge::take_counters(std::size_t i, Seconds t, const can::Frame& frame) {
  const auto index = static_cast<unsigned>(i);
  const auto page_raw = can::decode(frames::counters_page(index), frame.payload());
  const auto seconds = can::decode(frames::counters_seconds(index), frame.payload());
  if (!page_raw || !seconds) return false;  // too short
  const auto page = static_cast<std::uint8_t>(*page_raw);
  const can::Signal value_signal = frames::counters_value(index, page);
  const auto value = can::decode(value_signal, frame.payload());
  if (!value) return false;
  LoopCounters& c = counters_[i];
  const bool saturated = *value >= value_signal.max;
  switch (page) {
    case frames::page::kPump:
      c.pump_run_s = *seconds;
      c.pump_starts = *value;
      // A round begins: the station's pumps are those the last round had.
      c.station_pumps_last_round = c.station_pumps;
      c.station_pumps = 0;
      return false;
    case frames::page::kEnergy: {
      c.full_speed_s = *seconds;
      const std::optional<double> time_constant =
          saturated ? std::nullopt : std::optional<double>(*value);
      LoopReport& report = reports_[i];
      if (time_constant == report.time_constant) return false;
      report.time_constant = time_constant;
      state_dirty_[i] = true;
      return true;
    }
    case frames::page::kLearning:
      c.learned_ago_s = *seconds >= frames::counters_seconds(index).max
                            ? std::nullopt
                            : std::optional<double>(*seconds);
      c.learned_page_at = t;
      c.starts_refused = *value;
      return false;
    default:
      break;
  }
  if (page >= frames::page::kStationPumpBase &&
      page < frames::page::kStationPumpBase + protocol::kStationPumpPages) {
    const auto bit = [&](const protocol::Field& field) {
      return can::decode(frames::counters_pump_bit(index, field), frame.payload()).value_or(0.0) !=
             0.0;
    };
    namespace field = protocol::counters;
    const std::size_t pump = page - frames::page::kStationPumpBase;
    c.pumps.at(pump) = StationPumpCounters{*seconds, *value, bit(field::kPumpDuty),
                                           bit(field::kPumpAssist), bit(field::kPumpFaulted)};
    // A station's round ends with its last pump's page.
    c.station_pumps = pump + 1;
    if (c.station_pumps >= c.station_pumps_last_round) counters_dirty_[i] = true;
    return false;
  }
  if (page >= frames::page::kStationPumpEnergyBase &&
      page < frames::page::kStationPumpEnergyBase + protocol::kStationPumpPages) {
    c.pump_full_speed_s.at(page - frames::page::kStationPumpEnergyBase) = *seconds;
    return false;
  }
  if (page < frames::page::kPhaseBase ||
      page >= frames::page::kPhaseBase + daemon::kStatusPhaseCount) {
    return false;  // a page this bridge does not know (a later abcd's)
  }
  c.in_phase_s[page - frames::page::kPhaseBase] = *seconds;
  // The last page of the round: the whole set is as recent as one round.
  if (page == frames::page::kPhaseBase + daemon::kStatusPhaseCount - 1 &&
      c.station_pumps_last_round == 0) {
    counters_dirty_[i] = true;
  }
  return false;
}

void Bridge::take_flows(std::size_t i, const can::Frame& frame) {
  const auto index = static_cast<unsigned>(i);
  const auto page = can::decode(frames::flows(index, protocol::flows::kPage), frame.payload());
  const auto flags = can::decode(frames::flows(index, protocol::flows::kFlags), frame.payload());
  if (!page || !flags || *page >= static_cast<double>(frames::kFlowPages)) return;
  const auto raw_page = static_cast<std::uint8_t>(*page);
  const auto [first_field, second_field] = frames::flow_page_fields(raw_page);
  const auto first = can::decode(frames::flows(index, first_field), frame.payload());
  const auto second = can::decode(frames::flows(index, second_field), frame.payload());
  if (!first || !second) return;  // too short
  LoopFlows& f = flows_[i];
  f.flags = static_cast<std::uint8_t>(*flags);
  const bool estimated = (*f.flags & protocol::flow_flag::kEstimated) != 0;
  const auto known = [](double value, const protocol::Field& field, bool valid) {
    return valid && value < field.max ? std::optional<double>(value) : std::nullopt;
  };
  switch (raw_page) {
    case frames::flow_page::kRates:
      f.external_flow = known(*first, first_field, estimated);
      f.pump_flow = known(*second, second_field, estimated);
      break;
    case frames::flow_page::kCapacity:
      f.pump_capacity = known(*first, first_field, estimated);
      f.capacity_share = known(*second, second_field, true);
      break;
    case frames::flow_page::kVolume:
      f.pumped_volume = known(*first, first_field, true);
      f.specific_energy = known(*second, second_field, true);
      break;
    default:
      f.time_to_limit = known(*first, first_field, true);
      f.beyond_switch = known(*second, second_field, true);
      flows_dirty_[i] = true;  // the round's last page
      break;
  }
}

std::vector<MqttMessage> Bridge::take_changes(Seconds t) {
  if (!std::isfinite(started_)) started_ = t;
  std::vector<MqttMessage> out;
  for (std::size_t i = 0; i < reports_.size(); ++i) {
    LoopReport& report = reports_[i];
    const bool silent = !node_heard(i, t);
    if (config_.loops[i].node_id && silent != report.node_silent) {
      report.node_silent = silent;
      state_dirty_[i] = true;
    }
    const bool now = available(i, t);
    if (now != published_available_[i]) {
      published_available_[i] = now;
      out.push_back(loop_availability(i, t));
    }
    if (state_dirty_[i]) {
      state_dirty_[i] = false;
      out.push_back(state_message(i));
    }
    if (counters_dirty_[i]) {
      counters_dirty_[i] = false;
      out.push_back(counters_message(i, t));
    }
    if (flows_dirty_[i]) {
      flows_dirty_[i] = false;
      out.push_back(flows_message(i));
    }
  }
  return out;
}

std::vector<MqttMessage> Bridge::everything(Seconds t) const {
  std::vector<MqttMessage> out{{bridge_availability_topic(), std::string(online()), true}};
  const std::vector<MqttMessage> configs = discovery();
  out.insert(out.end(), configs.begin(), configs.end());
  out.push_back(discovery_list(configs));
  for (std::size_t i = 0; i < reports_.size(); ++i) {
    out.push_back(loop_availability(i, t));
    if (reports_[i].phase) out.push_back(state_message(i));
    if (counters_[i].pump_run_s) out.push_back(counters_message(i, t));
    if (flows_[i].flags) out.push_back(flows_message(i));
  }
  return out;
}

std::string Bridge::bridge_availability_topic() const {
  return config_.mqtt.base_topic + "/bridge/availability";
}

std::string Bridge::loop_topic(std::size_t loop) const {
  return config_.mqtt.base_topic + "/" + config_.loops.at(loop).name;
}

std::string Bridge::command_filter() const {
  return config_.mqtt.base_topic + "/+/+/set";
}

bool Bridge::node_heard(std::size_t loop, Seconds t) const {
  const LoopReport& report = reports_.at(loop);
  return report.node_state.has_value() && t - report.last_heartbeat <= config_.status_timeout;
}

bool Bridge::available(std::size_t loop, Seconds t) const {
  const LoopReport& report = reports_.at(loop);
  return report.phase.has_value() && t - report.last_status <= config_.status_timeout;
}

MqttMessage Bridge::loop_availability(std::size_t loop, Seconds t) const {
  return {loop_topic(loop) + "/availability",
          std::string(available(loop, t) ? online() : offline()), true};
}

MqttMessage Bridge::state_message(std::size_t loop) const {
  const LoopReport& r = reports_.at(loop);
  json state;
  state["phase"] = r.phase
                       ? std::string(daemon::to_string(static_cast<daemon::StatusPhase>(*r.phase)))
                       : "unknown";
  state["mode"] = std::string(mode_of(r.phase));
  state["cycle"] = r.cycle;
  state["output"] = r.output;
  state["mu"] = r.mu;
  state["delta"] = r.delta;
  state["faults"] = r.faults;
  state["T"] = r.time_constant ? json(*r.time_constant) : json(nullptr);
  if (config_.loops.at(loop).node_id) {
    state["node"] = r.node_silent || !r.node_state
                        ? "silent"
                        : std::string(canopen::to_string(*canopen::nmt_state_from(*r.node_state)));
  } else {
    state["node"] = nullptr;
  }
  json faults = json::object();
  for (std::size_t bit = 0; bit < kFaultNames.size(); ++bit) {
    faults[std::string(kFaultNames[bit].name)] = on_off(((r.faults >> bit) & 1U) != 0);
  }
  state["fault"] = std::move(faults);
  // Always there, all off for a loop that sends no AbcdAlarm: Home Assistant's templates
  // cannot read a key of a missing object.
  json alarms = json::object();
  for (std::size_t bit = 0; bit < kAlarmNames.size(); ++bit) {
    alarms[std::string(kAlarmNames[bit].name)] = on_off(((r.alarms.value_or(0) >> bit) & 1U) != 0);
  }
  state["alarm"] = std::move(alarms);
  json diagnosis = json::object();
  for (const protocol::BitName& named : kDiagnosisNames) {
    diagnosis[std::string(named.name)] = on_off((r.diagnosis & named.bit) != 0);
  }
  state["diagnosis"] = std::move(diagnosis);
  // The control floats' inputs as the module's TPDO1 says (CiA 401 inputs 1 and 2, ON: the
  // input is on); always there, for the same reason, and null while the module is silent.
  json floats = json::object();
  for (const auto& [key, bit] : {std::pair{"lower", protocol::cia401_input::kLowerSwitch},
                                 std::pair{"upper", protocol::cia401_input::kUpperSwitch}}) {
    floats[key] = r.floats && !r.node_silent ? json(on_off((*r.floats & bit) != 0)) : json(nullptr);
  }
  state["float"] = std::move(floats);
  // The pump's drive as abcd reports it (AbcdAlarm.Drive): always there, null before abcd
  // said it.
  json drive = json::object();
  for (const protocol::BitName& named : protocol::kDriveNames) {
    drive[std::string(named.name)] =
        r.drive ? json(on_off((*r.drive & named.bit) != 0)) : json(nullptr);
  }
  state["drive"] = std::move(drive);
  return {loop_topic(loop) + "/state", state.dump(), true};
}

MqttMessage Bridge::counters_message(std::size_t loop, Seconds t) const {
  const LoopCounters& c = counters_.at(loop);
  const auto hours = [](const std::optional<double>& s) {
    return s ? json(*s / 3600.0) : json(nullptr);
  };
  const auto number = [](const std::optional<double>& v) { return v ? json(*v) : json(nullptr); };
  json counters;
  counters["pump_run_h"] = hours(c.pump_run_s);
  counters["pump_starts"] = number(c.pump_starts);
  counters["starts_refused"] = number(c.starts_refused);
  counters["full_speed_equivalent_h"] = hours(c.full_speed_s);
  counters["learned_s_ago"] =
      c.learned_ago_s ? json(std::floor(*c.learned_ago_s + std::max(t - c.learned_page_at, 0.0)))
                      : json(nullptr);
  json phases = json::object();
  for (std::size_t p = 0; p < c.in_phase_s.size(); ++p) {
    phases[std::string(daemon::to_string(static_cast<daemon::StatusPhase>(p)))] =
        hours(c.in_phase_s[p]);
  }
  counters["time_in_phase_h"] = std::move(phases);
  counters["fail_safe_h"] =
      hours(c.in_phase_s[static_cast<std::size_t>(daemon::StatusPhase::kFailSafe)]);
  // A station's pumps, in the station's order, as far as their pages have come.
  json pumps = json::array();
  const std::size_t station_pumps = std::max(c.station_pumps, c.station_pumps_last_round);
  for (std::size_t p = 0; p < station_pumps; ++p) {
    const auto& pump = c.pumps.at(p);
    if (!pump) break;
    pumps.push_back({{"run_h", pump->run_s / 3600.0},
                     {"starts", pump->starts},
                     {"full_speed_equivalent_h", hours(c.pump_full_speed_s.at(p))},
                     {"duty", pump->duty},
                     {"assist", pump->assist},
                     {"faulted", pump->faulted}});
  }
  if (!pumps.empty()) counters["pumps"] = std::move(pumps);
  return {loop_topic(loop) + "/counters", counters.dump(), true};
}

MqttMessage Bridge::flows_message(std::size_t loop) const {
  const LoopFlows& f = flows_.at(loop);
  const std::uint8_t flags = f.flags.value_or(0);
  // Home Assistant's entities read the m³ fields; without geometry they stay null and the
  // figures are in the band fields.
  const bool bands = (flags & protocol::flow_flag::kBandVolumes) != 0;
  const auto number = [](const std::optional<double>& v) { return v ? json(*v) : json(nullptr); };
  json flows;
  json in_bands = json::object();
  for (const auto& [key, value] :
       {std::pair{"external_flow", &f.external_flow}, std::pair{"pump_flow", &f.pump_flow},
        std::pair{"pump_capacity", &f.pump_capacity}, std::pair{"pumped_volume", &f.pumped_volume},
        std::pair{"specific_energy", &f.specific_energy}}) {
    flows[key] = bands ? json(nullptr) : number(*value);
    if (bands) in_bands[key] = number(*value);
  }
  if (bands) flows["band_volumes"] = std::move(in_bands);
  flows["capacity_share"] = number(f.capacity_share);
  namespace flag = protocol::flow_flag;
  flows["time_to_spill_s"] = (flags & flag::kTowardSpill) != 0 ? number(f.time_to_limit) : nullptr;
  flows["time_to_dry_s"] = (flags & flag::kTowardDry) != 0 ? number(f.time_to_limit) : nullptr;
  flows["beyond_switch_m"] = number(f.beyond_switch);
  for (const protocol::BitName& named : protocol::kFlowFlagNames) {
    if (named.bit == protocol::flow_flag::kBandVolumes) continue;  // band_volumes' presence
    flows[std::string(named.name)] = on_off((flags & named.bit) != 0);
  }
  return {loop_topic(loop) + "/flows", flows.dump(), true};
}

namespace {

// One loop's Home Assistant entities: a device, its entities reading the loop's topics,
// available while both the bridge and the loop's AbcdStatus are.
class DiscoveryWriter {
 public:
  DiscoveryWriter(std::vector<MqttMessage>& out, std::string prefix, const std::string& loop,
                  const std::string& bridge_availability, const std::string& loop_base)
      : out_(out),
        prefix_(std::move(prefix)),
        id_("abcd_" + loop),
        device_({{"identifiers", json::array({id_})},
                 {"name", "abcd " + loop},
                 {"manufacturer", "abcd"},
                 {"model", "adaptive binary control daemon"}}),
        availability_(json::array(
            {{{"topic", bridge_availability}}, {{"topic", loop_base + "/availability"}}})) {}

  void add(const std::string& component, const std::string& key, const std::string& name,
           const json& extra) {
    const std::string unique = joined({id_, "_", key});
    json c = {{"name", name},
              {"unique_id", unique},
              {"default_entity_id", joined({component, ".", unique})},
              {"device", device_},
              {"availability", availability_},
              {"availability_mode", "all"}};
    for (const auto& [k, v] : extra.items()) c[k] = v;
    out_.push_back(
        {joined({prefix_, "/", component, "/", id_, "/", key, "/config"}), c.dump(), true});
  }

 private:
  std::vector<MqttMessage>& out_;
  std::string prefix_;
  std::string id_;
  json device_;
  json availability_;
};

// A unit of time makes the sensor a duration, which Home Assistant converts and displays.
void with_unit(json& extra, std::string_view unit) {
  if (unit.empty()) return;
  extra["unit_of_measurement"] = unit;
  if (unit == "s" || unit == "h") extra["device_class"] = "duration";
}

json reading(const std::string& topic, const std::string& field) {
  return json{{"state_topic", topic}, {"value_template", "{{ value_json." + field + " }}"}};
}

void state_entities(DiscoveryWriter& entity, const std::string& state, bool has_node) {
  entity.add("sensor", "phase", "Phase", reading(state, "phase"));
  entity.add("sensor", "cycle", "Learning cycle", reading(state, "cycle"));
  if (has_node) {
    entity.add("sensor", "node", "Node state", reading(state, "node"));
    for (const auto& [key, name] :
         {std::pair{"lower", "Lower float"}, std::pair{"upper", "Upper float"}}) {
      json extra = reading(state, "float." + std::string(key));
      extra["device_class"] = "moisture";  // on: the float is wet
      entity.add("binary_sensor", "float_" + std::string(key), name, extra);
    }
  }
  // The state's field, the entity's key, its name and its unit.
  for (const auto& [field, key, name, unit] :
       {std::tuple{"output", "output", "Pump output", ""},
        std::tuple{"mu", "mu", "Learned mu*", ""},
        std::tuple{"delta", "delta", "Learned delta*", ""},
        std::tuple{"T", "time_constant", "Learned time constant T", "s"}}) {
    json extra = reading(state, field);
    extra["state_class"] = "measurement";
    with_unit(extra, unit);
    entity.add("sensor", key, name, extra);
  }
  for (const protocol::BitName& named : kFaultNames) {
    const std::string_view fault = named.name;
    json extra = reading(state, "fault." + std::string(fault));
    extra["device_class"] = "problem";
    entity.add("binary_sensor", "fault_" + std::string(fault), "Fault " + std::string(fault),
               extra);
  }
  for (const protocol::BitName& named : kAlarmNames) {
    const std::string_view alarm = named.name;
    json extra = reading(state, "alarm." + std::string(alarm));
    extra["device_class"] = "problem";
    entity.add("binary_sensor", "alarm_" + std::string(alarm), "Alarm " + std::string(alarm),
               extra);
  }
  for (const protocol::BitName& named : kDiagnosisNames) {
    const std::string condition(named.name);
    json extra = reading(state, "diagnosis." + condition);
    extra["device_class"] = "problem";
    entity.add("binary_sensor", "diagnosis_" + condition, "Diagnosis " + condition, extra);
  }
}

// The drive's entities (a loop with `drive`): the run-enable and the run contact as running
// sensors, the fault contact and the two latched pump faults as problems.
void drive_entities(DiscoveryWriter& entity, const std::string& state) {
  for (const protocol::BitName& named : protocol::kDriveNames) {
    const std::string key(named.name);
    json extra = reading(state, "drive." + key);
    const bool state_of_pump =
        named.bit == protocol::drive::kRunEnable || named.bit == protocol::drive::kRunning;
    extra["device_class"] = state_of_pump ? "running" : "problem";
    entity.add("binary_sensor", "drive_" + key, "Drive " + key, extra);
  }
}

void counter_entities(DiscoveryWriter& entity, const std::string& counters) {
  for (const auto& [key, name, unit] :
       {std::tuple{"pump_run_h", "Pump run time", "h"},
        std::tuple{"pump_starts", "Pump starts", ""},
        std::tuple{"full_speed_equivalent_h", "Energy estimate (hours at full speed)", "h"},
        std::tuple{"fail_safe_h", "Time at fail-safe", "h"}}) {
    json extra = reading(counters, key);
    extra["state_class"] = "total_increasing";
    with_unit(extra, unit);
    entity.add("sensor", key, name, extra);
  }
  json learned = reading(counters, "learned_s_ago");
  learned["unit_of_measurement"] = "s";
  learned["device_class"] = "duration";
  entity.add("sensor", "learned_s_ago", "Learned, seconds ago", learned);
}

// A station's pumps, in the loop's device: each pump's run time and starts, and whether it
// is on duty, assisting or faulted (the counters' `pumps` list, in the station's order).
void pump_entities(DiscoveryWriter& entity, const std::string& counters,
                   const std::vector<std::string>& pumps) {
  for (std::size_t p = 0; p < pumps.size(); ++p) {
    const std::string field = "pumps[" + std::to_string(p) + "].";
    const std::string key = "pump_" + pumps[p] + "_";
    const std::string name = "Pump " + pumps[p] + " ";
    for (const auto& [what, label, unit] :
         {std::tuple{"run_h", "run time", "h"}, std::tuple{"starts", "starts", ""},
          std::tuple{"full_speed_equivalent_h", "energy estimate (hours at full speed)", "h"}}) {
      json extra = reading(counters, field + what);
      extra["state_class"] = "total_increasing";
      with_unit(extra, unit);
      entity.add("sensor", key + what, name + label, extra);
    }
    for (const auto& [what, label, device_class] :
         {std::tuple{"duty", "on duty", ""}, std::tuple{"assist", "assisting", "running"},
          std::tuple{"faulted", "faulted", "problem"}}) {
      json extra = {{"state_topic", counters},
                    {"value_template", "{{ 'ON' if value_json." + field + what + " else 'OFF' }}"}};
      if (*device_class != '\0') extra["device_class"] = device_class;
      entity.add("binary_sensor", key + what, name + label, extra);
    }
  }
}

// What HA knows: volume_flow_rate in m³/h, volume in m³ (a meter: total_increasing), no
// device class for energy per volume.
void flow_entities(DiscoveryWriter& entity, const std::string& flows) {
  for (const auto& [key, name, device_class, unit, state_class] :
       {std::tuple{"external_flow", "Inflow or demand", "volume_flow_rate", "m³/h", "measurement"},
        std::tuple{"pump_flow", "Pump flow", "volume_flow_rate", "m³/h", "measurement"},
        std::tuple{"pump_capacity", "Pump capacity at full output", "volume_flow_rate", "m³/h",
                   "measurement"},
        std::tuple{"pumped_volume", "Pumped volume", "volume", "m³", "total_increasing"},
        std::tuple{"specific_energy", "Energy per m³", "", "kWh/m³", "measurement"}}) {
    json extra = reading(flows, key);
    extra["state_class"] = state_class;
    extra["unit_of_measurement"] = unit;
    if (*device_class != '\0') extra["device_class"] = device_class;
    entity.add("sensor", key, name, extra);
  }
  json share = reading(flows, "capacity_share");
  share["state_class"] = "measurement";
  entity.add("sensor", "capacity_share", "Pump capacity, share of commissioning", share);
  for (const auto& [key, name] : {std::pair{"time_to_spill_s", "Time to spill"},
                                  std::pair{"time_to_dry_s", "Time to run dry"}}) {
    json extra = reading(flows, key);
    extra["state_class"] = "measurement";
    with_unit(extra, "s");
    entity.add("sensor", key, name, extra);
  }
  for (const auto& [key, name] : {std::pair{"capacity_low", "Pump capacity low"},
                                  std::pair{"capacity_high", "Pump capacity high"},
                                  std::pair{"not_recovering", "Level not recovering"}}) {
    json extra = reading(flows, key);
    extra["device_class"] = "problem";
    entity.add("binary_sensor", key, name, extra);
  }
}

void command_entities(DiscoveryWriter& entity, const std::string& base, const std::string& state,
                      double max_output) {
  json mode = reading(state, "mode");
  mode["command_topic"] = base + "/mode/set";
  mode["options"] = json::array({"auto", "off", "manual"});
  entity.add("select", "mode", "Mode", mode);
  entity.add("number", "manual_output", "Manual output",
             {{"command_topic", base + "/manual_output/set"},
              {"min", 0.0},
              {"max", max_output},
              {"step", 0.001},
              {"mode", "box"}});
  entity.add("button", "relearn", "Relearn", {{"command_topic", base + "/relearn/set"}});
  entity.add("button", "clear_fault", "Clear fault",
             {{"command_topic", base + "/clear_fault/set"}});
}

}  // namespace

// Home Assistant MQTT discovery: one device per loop (DiscoveryWriter).
std::vector<MqttMessage> Bridge::discovery() const {
  std::vector<MqttMessage> out;
  const std::string& prefix = config_.mqtt.discovery_prefix;
  if (prefix.empty()) return out;
  for (std::size_t i = 0; i < config_.loops.size(); ++i) {
    const std::string base = loop_topic(i);
    DiscoveryWriter entity(out, prefix, config_.loops[i].name, bridge_availability_topic(), base);
    state_entities(entity, base + "/state", config_.loops[i].node_id.has_value());
    if (config_.loops[i].drive) drive_entities(entity, base + "/state");
    counter_entities(entity, base + "/counters");
    pump_entities(entity, base + "/counters", config_.loops[i].pumps);
    flow_entities(entity, base + "/flows");
    if (config_.mqtt.commands) {
      command_entities(entity, base, base + "/state", config_.loops[i].max_output);
    }
  }
  return out;
}

std::string Bridge::discovery_list_topic() const {
  return config_.mqtt.base_topic + "/bridge/discovery";
}

MqttMessage Bridge::discovery_list(const std::vector<MqttMessage>& configs) const {
  json topics = json::array();
  for (const auto& message : configs) topics.push_back(message.topic);
  return {discovery_list_topic(), topics.dump(), true};
}

std::vector<MqttMessage> Bridge::retire_stale_discovery(std::string_view previous) const {
  std::vector<MqttMessage> out;
  const json listed = json::parse(previous, nullptr, false);
  if (!listed.is_array()) return out;
  std::vector<std::string> current;
  for (const auto& message : discovery()) current.push_back(message.topic);
  for (const auto& topic : listed) {
    // Only what this bridge can have published: a discovery config of an abcd device.
    if (!topic.is_string()) continue;
    const auto& name = topic.get_ref<const std::string&>();
    const bool ours = name.find("/abcd_") != std::string::npos && name.ends_with("/config") &&
                      name.find_first_of("+#") == std::string::npos;
    if (ours && std::find(current.begin(), current.end(), name) == current.end()) {
      out.push_back({name, "", true});
    }
  }
  return out;
}

std::variant<can::Frame, std::string> Bridge::command(std::string_view topic,
                                                      std::string_view payload) {
  if (!config_.mqtt.commands) return std::string("commands are off (mqtt.commands: false)");
  if (payload.size() > kMaxCommandPayload) {
    return "payload of " + std::to_string(payload.size()) + " bytes: no command is longer than " +
           std::to_string(kMaxCommandPayload);
  }
  if (!std::all_of(payload.begin(), payload.end(), [](char c) { return c >= 0x20 && c < 0x7f; })) {
    return std::string("payload is not printable text");
  }
  const std::string prefix = config_.mqtt.base_topic + "/";
  if (topic.substr(0, prefix.size()) != prefix || topic.size() < prefix.size() + 5 ||
      topic.substr(topic.size() - 4) != "/set") {
    return "not a command topic: " + std::string(topic);
  }
  const std::string_view rest = topic.substr(prefix.size(), topic.size() - prefix.size() - 4);
  const auto slash = rest.find('/');
  if (slash == std::string_view::npos) return "not a command topic: " + std::string(topic);
  const std::string_view loop_name = rest.substr(0, slash);
  const std::string_view what = rest.substr(slash + 1);
  const auto loop = std::find_if(config_.loops.begin(), config_.loops.end(),
                                 [&](const BridgeLoop& l) { return l.name == loop_name; });
  if (loop == config_.loops.end()) return "no loop named '" + std::string(loop_name) + "'";
  const auto index = static_cast<std::size_t>(loop - config_.loops.begin());

  daemon::Command code = daemon::Command::kAuto;
  double speed = 0.0;
  if (what == "mode") {
    if (payload == "auto") {
      code = daemon::Command::kAuto;
    } else if (payload == "off") {
      code = daemon::Command::kOff;
    } else if (payload == "manual") {
      code = daemon::Command::kManual;
      speed = manual_output_[index];
    } else {
      return "mode '" + std::string(payload) + "' is not auto, off or manual";
    }
  } else if (what == "manual_output") {
    double value = 0.0;
    const auto [end, error] =
        std::from_chars(payload.data(), payload.data() + payload.size(), value);
    if (error != std::errc{} || end != payload.data() + payload.size() || !std::isfinite(value) ||
        value < 0.0 || value > loop->max_output) {
      return "manual output '" + std::string(payload) + "' is not a number in [0, " +
             std::to_string(loop->max_output) + "]";
    }
    manual_output_[index] = value;
    code = daemon::Command::kManual;
    speed = value;
  } else if (what == "relearn") {
    code = daemon::Command::kRelearn;
  } else if (what == "clear_fault") {
    code = daemon::Command::kClearFault;
  } else {
    return "no command '" + std::string(what) + "' (mode, manual_output, relearn, clear_fault)";
  }
  return command_frame(index, static_cast<std::uint8_t>(code), speed);
}

can::Frame Bridge::command_frame(std::size_t loop, std::uint8_t code, double speed) const {
  const auto i = static_cast<unsigned>(loop);
  can::Frame frame;
  frame.id = frames::command(i).id;
  frame.extended = true;
  frame.length = static_cast<std::uint8_t>(frames::manual_speed(i).bytes_needed());
  can::encode(frames::command(i), static_cast<double>(code), frame.data);
  can::encode(frames::manual_speed(i), speed, frame.data);
  return frame;
}

std::vector<std::uint16_t> Bridge::input_registers(Seconds t, std::size_t count) const {
  RegisterSheet sheet(count);
  const auto put = [&sheet](std::size_t address, double value) { sheet.put(address, value); };
  const Seconds since = std::isfinite(started_) ? std::max(t - started_, 0.0) : 0.0;
  put(registers::kWatchdog, std::fmod(std::floor(since), 65536.0));
  put(registers::kLoops, static_cast<double>(reports_.size()));
  for (std::size_t i = 0; i < reports_.size(); ++i) {
    const LoopReport& r = reports_[i];
    const std::size_t b = registers::base(i);
    put(b + registers::kAvailable, available(i, t) ? 1.0 : 0.0);
    put(b + registers::kNodeState, node_heard(i, t) ? *r.node_state : registers::kNoNode);
    put(b + registers::kFloats, r.floats && node_heard(i, t) ? *r.floats : registers::kNoNode);
    if (!r.phase) continue;
    put(b + registers::kPhase, *r.phase);
    put(b + registers::kCycle, r.cycle);
    put(b + registers::kFaults, r.faults);
    put(b + registers::kAlarms, r.alarms.value_or(0));
    put(b + registers::kDiagnosis, r.diagnosis);
    put(b + registers::kDrive, r.drive ? *r.drive : registers::kNoNode);
    put(b + registers::kMu, 1000.0 * r.mu);
    put(b + registers::kDelta, 1000.0 * r.delta);
    put(b + registers::kOutput, 1000.0 * r.output);
    const std::string_view mode = mode_of(r.phase);
    put(b + registers::kMode, mode == "off" ? 1.0 : mode == "manual" ? 2.0 : 0.0);
    put(b + registers::kTimeConstant, r.time_constant ? 10.0 * *r.time_constant : 65535.0);
    sheet.put_counters(b, counters_[i]);
    sheet.put_flows(b, flows_[i]);
  }
  for (std::size_t i = 0; i < reports_.size(); ++i) {
    for (std::size_t p = 0; p < config_.loops[i].pumps.size(); ++p) {
      sheet.put_station_pump(registers::station_base(i) + registers::kPerPump * p,
                             counters_[i].pumps.at(p), counters_[i].pump_full_speed_s.at(p));
    }
  }
  return sheet.take();
}

std::size_t Bridge::register_count() const {
  std::size_t count = registers::base(reports_.size());
  for (std::size_t i = 0; i < config_.loops.size(); ++i) {
    if (!config_.loops[i].pumps.empty()) count = registers::station_base(i + 1);
  }
  return count;
}

std::optional<RefusedWrite> Bridge::refuses_write(std::uint16_t address,
                                                  std::uint16_t value) const {
  if (!config_.modbus.commands) {
    return RefusedWrite{WriteRefusal::kIllegalFunction,
                        "commands are off (modbus.commands: false)"};
  }
  const auto offset = registers::offset_in_loop(address);
  if (!offset || address >= registers::base(reports_.size())) {
    return RefusedWrite{WriteRefusal::kIllegalAddress,
                        "holding register " + std::to_string(address) + " is no loop's"};
  }
  const std::size_t loop = registers::loop_of(address);
  if (*offset == registers::kManualOutput) {
    const double output = value / 1000.0;
    if (output > config_.loops[loop].max_output) {
      return RefusedWrite{WriteRefusal::kIllegalValue, "manual output " + std::to_string(output) +
                                                           " is above the loop's max_output"};
    }
    return std::nullopt;
  }
  if (*offset != registers::kCommand) {
    return RefusedWrite{
        WriteRefusal::kIllegalAddress,
        "holding register " + std::to_string(address) + " is not a command register"};
  }
  if (value > static_cast<std::uint16_t>(daemon::kLastCommand)) {
    return RefusedWrite{WriteRefusal::kIllegalValue,
                        "command " + std::to_string(value) + " is not 0-4"};
  }
  return std::nullopt;
}

std::variant<std::monostate, can::Frame, RefusedWrite> Bridge::holding_write(std::uint16_t address,
                                                                             std::uint16_t value) {
  if (auto refused = refuses_write(address, value)) return std::move(*refused);
  const std::size_t loop = registers::loop_of(address);
  if (registers::offset_in_loop(address) == registers::kManualOutput) {
    manual_output_[loop] = value / 1000.0;
    return std::monostate{};
  }
  return command_frame(loop, static_cast<std::uint8_t>(value), manual_output_[loop]);
}

}  // namespace abcd::bridge
