#include "abcd/daemon/config.hpp"

#include <yaml-cpp/yaml.h>

#include <array>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <string_view>
#include <tuple>

#include "abcd/can/layout.hpp"
#include "abcd/config/controller_params.hpp"
#include "abcd/config/yaml_reader.hpp"
#include "abcd/protocol/frames.hpp"
#include "abcd/protocol/identifiers.hpp"

namespace abcd::daemon {
namespace {

using config::Range;
using config::YamlMap;

can::Signal read_signal(YamlMap& map, const std::string& name, double default_factor) {
  if (!map.has("id")) throw map.error_here("missing required key 'id'");
  can::Signal s;
  s.name = name;
  s.id = static_cast<std::uint32_t>(map.integer_or("id", 0, 0, can::kMaxExtendedId));
  s.extended = map.boolean_or("extended", s.id > can::kMaxStandardId);
  s.start_bit = static_cast<unsigned>(map.integer_or("start_bit", 0, 0, 511));
  s.length = static_cast<unsigned>(map.integer_or("length", 1, 1, 64));
  s.order = map.enum_or("byte_order", can::ByteOrder::kIntel);
  s.is_signed = map.boolean_or("signed", false);
  s.factor = map.number_or("factor", default_factor, {});
  s.offset = map.number_or("offset", 0.0, {});
  s.min = map.number_or("min", -1e300, {});
  s.max = map.number_or("max", 1e300, {});
  try {
    s.validate();
  } catch (const std::invalid_argument& e) {
    throw map.error_here(e.what());
  }
  return s;
}

SwitchSignal read_switch(YamlMap map, std::string_view name) {
  SwitchSignal s;
  s.invert = map.boolean_or("invert", false);
  s.signal = read_signal(map, std::string(name), 1.0);
  map.finish();
  return s;
}

canopen::ObjectWrite read_object_write(YamlMap map) {
  if (!map.has("index")) throw map.error_here("missing required key 'index'");
  const auto index = static_cast<std::uint16_t>(map.integer_or("index", 0, 0x1000, 0xFFFF));
  const auto subindex = static_cast<std::uint8_t>(map.integer_or("subindex", 0, 0, 0xFE));
  if (!map.has("type"))
    throw map.error_here("missing required key 'type' (u8, u16, u32, i16, i32)");
  const auto type = map.enum_or("type", canopen::ObjectType::kUnsigned8);
  if (!map.has("value")) throw map.error_here("missing required key 'value'");
  std::string name = map.string_or("name", "");
  canopen::ObjectWrite write;
  switch (type) {
    case canopen::ObjectType::kUnsigned8:
      write = canopen::ObjectWrite::u8(
          index, subindex, static_cast<std::uint8_t>(map.integer_or("value", 0, 0, 0xFF)), name);
      break;
    case canopen::ObjectType::kUnsigned16:
      write = canopen::ObjectWrite::u16(
          index, subindex, static_cast<std::uint16_t>(map.integer_or("value", 0, 0, 0xFFFF)), name);
      break;
    case canopen::ObjectType::kUnsigned32:
      write = canopen::ObjectWrite::u32(
          index, subindex, static_cast<std::uint32_t>(map.integer_or("value", 0, 0, 0xFFFFFFFF)),
          name);
      break;
    case canopen::ObjectType::kInteger16:
      write = canopen::ObjectWrite::i16(
          index, subindex, static_cast<std::int16_t>(map.integer_or("value", 0, -32768, 32767)),
          name);
      break;
    case canopen::ObjectType::kInteger32:
      write = canopen::ObjectWrite::i32(index, subindex,
                                        static_cast<std::int32_t>(map.integer_or(
                                            "value", 0, std::numeric_limits<std::int32_t>::min(),
                                            std::numeric_limits<std::int32_t>::max())),
                                        name);
      break;
    case canopen::ObjectType::kBytes:
      throw map.error("type",
                      "'bytes' cannot be written from the configuration: u8, u16, u32, i16, i32");
  }
  map.finish();
  return write;
}

std::optional<std::uint32_t> optional_u32(YamlMap& map, std::string_view key) {
  if (!map.has(key)) return std::nullopt;
  return static_cast<std::uint32_t>(map.integer_or(key, 0, 0, 0xFFFFFFFF));
}

// A write of the configuration to an object the module's EDS describes: of the object's
// width, and to one that can be written.
void check_against_eds(const canopen::Eds& eds, const canopen::ObjectWrite& write,
                       const YamlMap& where) {
  const canopen::EdsEntry* entry = eds.find(write.index, write.subindex);
  if (entry == nullptr) return;  // the EDS may leave out a manufacturer's object
  const std::string object = "the EDS's " + entry->section + " (" + entry->name + ")";
  if (!entry->writable()) {
    throw where.error("index", object + " is " + entry->access + ": it cannot be written");
  }
  // A BOOLEAN travels as one byte by SDO.
  const unsigned bits = std::max(canopen::bits_of(entry->type), 8U);
  if (canopen::bits_of(entry->type) != 0 && bits != 8 * write.value.size()) {
    throw where.error("type", object + " has " + std::to_string(bits) + " bits; " +
                                  std::string(enum_name(write.type)) + " writes " +
                                  std::to_string(8 * write.value.size()));
  }
}

// The EDS named in the configuration `source`: relative to the file.
std::string eds_path(const std::string& source, const std::string& eds) {
  std::filesystem::path path(eds);
  if (path.is_relative()) path = std::filesystem::path(source).parent_path() / path;
  return path.string();
}

// The module's EDS, when `eds` names one, and what it sets: c.module, and output_counts by
// default.
std::optional<canopen::Eds> read_module(YamlMap& map, CanopenConfig& c) {
  std::optional<canopen::Eds> eds;
  if (!c.eds.empty()) {
    try {
      eds = canopen::Eds::load(eds_path(map.source(), c.eds));
      c.module = canopen::cia401_module(*eds, c.node, c.analog_output);
    } catch (const canopen::EdsError& e) {
      throw map.error("eds", e.what());
    }
  }
  if (map.has("output_counts")) {
    YamlMap counts = map.map("output_counts");
    const double lo = counts.number("min", Range::between(-2147483648.0, 4294967295.0));
    const double hi = counts.number("max", Range::between(-2147483648.0, 4294967295.0));
    if (lo == hi) throw counts.error("max", "must differ from min");
    counts.finish();
    c.output_counts = {lo, hi};
  } else if (c.module && c.module->output_low && c.module->output_high) {
    if (*c.module->output_low == *c.module->output_high) {
      throw map.error("eds", "the EDS gives analog output " + std::to_string(c.analog_output) +
                                 " the range " + std::to_string(*c.module->output_low) + " .. " +
                                 std::to_string(*c.module->output_high) +
                                 ", which scales nothing: give canopen.output_counts");
    }
    c.output_counts = {static_cast<double>(*c.module->output_low),
                       static_cast<double>(*c.module->output_high)};
  }
  return eds;
}

// The loop's `canopen` map; `node_id` is the loop's, when it gave one.
CanopenConfig read_canopen(YamlMap map, std::optional<unsigned> node_id) {
  CanopenConfig c;
  if (node_id) {
    c.node = static_cast<unsigned>(
        map.integer_or("node", *node_id, protocol::kFirstNodeId, protocol::kLastNodeId));
    if (c.node != *node_id) throw map.error("node", "differs from the loop's node_id");
  } else {
    if (!map.has("node")) throw map.error_here("missing required key 'node' (1..127)");
    c.node = static_cast<unsigned>(
        map.integer_or("node", 1, protocol::kFirstNodeId, protocol::kLastNodeId));
  }
  c.eds = map.string_or("eds", "");
  c.analog_output =
      static_cast<unsigned>(map.integer_or("analog_output", 1, 1, c.eds.empty() ? 4 : 254));
  const std::optional<canopen::Eds> eds = read_module(map, c);
  c.nmt_master = map.boolean_or("nmt_master", true);
  c.heartbeat = map.number_or("heartbeat_s", 0.1, {0.0, 65.535});
  if (c.module && !c.module->objects.tpdo_event_timer &&
      (!c.module->objects.heartbeat_producer || c.heartbeat == 0.0) && c.nmt_master) {
    throw map.error("eds",
                    "the module sends its switches on change only (no TPDO event timer) "
                    "and has no heartbeat to say it is alive in between: abcd cannot tell "
                    "a quiet module from a dead one");
  }
  c.rpdo_deadline = map.number_or("rpdo_deadline_s", 0.5, {0.0, 65.535});
  c.guard_time = map.number_or("guard_time_s", 0.1, {0.001, 65.535});
  c.life_time_factor = static_cast<unsigned>(map.integer_or("life_time_factor", 3, 1, 255));
  c.communication_error =
      map.enum_or("communication_error", CommunicationErrorBehaviour::kPreOperational);
  const std::optional<std::uint16_t> eds_profile =
      c.module ? c.module->device_profile : std::nullopt;
  c.device_profile =
      static_cast<unsigned>(map.integer_or("device_profile", eds_profile.value_or(401), 0, 0xFFFF));
  c.vendor_id = optional_u32(map, "vendor_id");
  c.product_code = optional_u32(map, "product_code");
  if (c.module) {
    if (!c.vendor_id) c.vendor_id = c.module->vendor_id;
    if (!c.product_code) c.product_code = c.module->product_code;
  }
  c.store = map.boolean_or("store", false);
  c.sdo_timeout = map.number_or("sdo_timeout_s", 0.5, {0.01, 60.0});
  for (YamlMap& write : map.sequence_of_maps("writes")) {
    const YamlMap where = write;
    c.writes.push_back(read_object_write(std::move(write)));
    if (eds) check_against_eds(*eds, c.writes.back(), where);
  }
  map.finish();
  return c;
}

// A CiA 401 module takes the pump in RPDO2's four INTEGER16 outputs: the pump signal must be
// the channel `analog_output` names, and the actuator range must fit an INTEGER16; its
// deadline must allow for a late setpoint.
void check_canopen_pump(const LoopConfig& loop, const YamlMap& map, const YamlMap& actuator) {
  const CanopenConfig& c = *loop.canopen;
  const can::Signal& pump = loop.pump;
  const unsigned first_bit =
      c.module ? c.module->output_bit : protocol::kAnalogOutputBits * (c.analog_output - 1);
  const unsigned bits = c.module ? c.module->output_bits : protocol::kAnalogOutputBits;
  const std::string pdo = c.module ? "RPDO" + std::to_string(c.module->rpdo) : "RPDO2";
  if (pump.order != can::ByteOrder::kIntel || pump.start_bit != first_bit || pump.length > bits) {
    throw map.error("canopen", "analog_output " + std::to_string(c.analog_output) + " is bits " +
                                   std::to_string(first_bit) + ".." +
                                   std::to_string(first_bit + bits - 1) + " of " + pdo +
                                   " (intel), which signals.pump is not");
  }
  // The counts the output's type holds: an INTEGER16 unless the EDS says otherwise.
  const bool type_signed = !c.module || c.module->output_signed;
  const double top = std::ldexp(1.0, static_cast<int>(bits - (type_signed ? 1 : 0))) - 1.0;
  const double bottom = type_signed ? -top - 1.0 : 0.0;
  const double raw_min = (loop.params.actuator.min - pump.offset) / pump.factor;
  const double raw_max = (loop.params.actuator.max - pump.offset) / pump.factor;
  if (std::max(raw_min, raw_max) > top + 1e-6 || std::min(raw_min, raw_max) < bottom - 1e-6) {
    const std::string message = "the module's analog output holds " + std::to_string(bottom) +
                                " .. " + std::to_string(top) +
                                " counts: the actuator's range must lie within " +
                                std::to_string(pump.offset + bottom * pump.factor) + " .. " +
                                std::to_string(pump.offset + top * pump.factor);
    if (c.output_counts) throw map.error("canopen", message + " (see output_counts)");
    throw actuator.error_here(message);
  }
  if (c.rpdo_deadline > 0.0 && !(c.rpdo_deadline >= 2.0 * loop.setpoint_period)) {
    throw map.error("canopen", "rpdo_deadline_s must be at least twice setpoint_period_s (" +
                                   std::to_string(loop.setpoint_period) +
                                   " s), or one late setpoint puts the pump at its fault value");
  }
}

// The pump's own protection: starts, run times, what a no-progress verdict does, and how
// long manual mode lasts.
void read_pump_protection(YamlMap& map, LoopParams& p) {
  YamlMap protection = map.map_or_empty("pump_protection");
  p.max_starts_per_hour =
      static_cast<int>(protection.integer_or("max_starts_per_hour", 0, 0, 3600));
  p.min_off_time = protection.number_or("min_off_time_s", 0.0, {0.0, 3600.0});
  p.min_run_time = protection.number_or("min_run_time_s", 0.0, {0.0, 3600.0});
  p.max_run_time = protection.number_or("max_run_time_s", 0.0, {0.0, 7.0 * 86400.0});
  p.restart_delay = protection.number_or("restart_delay_s", 0.0, {0.0, 3600.0});
  protection.finish();
  YamlMap no_progress = map.map_or_empty("no_progress");
  p.no_progress.action = no_progress.enum_or("action", NoProgressAction::kLog);
  p.no_progress.retry_after = no_progress.number_or("retry_after_s", 1800.0, {0.0, 7.0 * 86400.0});
  p.no_progress.max_tries = static_cast<int>(no_progress.integer_or("max_tries", 3, 0, 1000));
  no_progress.finish();
  p.manual_timeout = map.number_or("manual_timeout_s", 0.0, {0.0, 7.0 * 86400.0});
}

// The figures of flow: the band's volume (given, or as area times height), the pump's power
// and the capacity warning's shares.
void read_flows(YamlMap map, LoopParams& p) {
  if (map.has("band_volume_m3") && map.has("area_m2")) {
    throw map.error("band_volume_m3", "give the band's volume or area_m2, not both");
  }
  if (map.has("area_m2") && !map.has("band_height_m")) {
    throw map.error("area_m2", "needs band_height_m: the band's volume is their product");
  }
  p.band_volume = map.number_or("band_volume_m3", 0.0, Range::positive());
  p.band_height = map.number_or("band_height_m", 0.0, Range::positive());
  if (map.has("area_m2")) {
    p.band_volume = map.number_or("area_m2", 0.0, Range::positive()) * p.band_height;
  }
  for (const auto& [key, value] :
       {std::pair{"spill_above_upper_m", &p.spill_above_upper},
        std::pair{"dry_below_lower_m", &p.dry_below_lower},
        std::pair{"high_alarm_above_upper_m", &p.high_alarm_above_upper},
        std::pair{"low_alarm_below_lower_m", &p.low_alarm_below_lower}}) {
    if (map.has(key) && !map.has("band_height_m")) {
      throw map.error(key, "needs band_height_m: abcd measures beyond the band in band heights");
    }
    *value = map.number_or(key, 0.0, Range::positive());
  }
  p.pump_power_kW = map.number_or("pump_power_kw", 0.0, Range::positive());
  YamlMap warning = map.map_or_empty("capacity_warning");
  p.capacity.capacity_low_share =
      warning.number_or("low", p.capacity.capacity_low_share, {0.0, 1.0, true});
  p.capacity.capacity_high_share = warning.number_or(
      "high", p.capacity.capacity_high_share, {1.0, std::numeric_limits<double>::max(), true});
  if (!(p.capacity.capacity_low_share < 1.0)) throw warning.error("low", "must be below 1");
  warning.finish();
  map.finish();
}

// What the float and valve diagnosis calls stuck, chatter and backflow (docs/algorithm.md).
void read_diagnosis(YamlMap map, control::FloatDiagnosisParams& d) {
  d.stuck_float_changes =
      static_cast<int>(map.integer_or("stuck_float_changes", d.stuck_float_changes, 0, 1000));
  d.stuck_switch_changes =
      static_cast<int>(map.integer_or("stuck_switch_changes", d.stuck_switch_changes, 0, 100000));
  d.chatter_changes =
      static_cast<int>(map.integer_or("chatter_changes", d.chatter_changes, 2, 10000));
  d.chatter_window_s = map.number_or("chatter_window_s", d.chatter_window_s, {0.0, 86400.0, true});
  d.backflow_ratio = map.number_or("backflow_ratio", d.backflow_ratio, {0.0, 0.99, true});
  d.backflow_repeats =
      static_cast<int>(map.integer_or("backflow_repeats", d.backflow_repeats, 1, 100));
  map.finish();
}

// Where the alarm floats are wired: a node's CiA 401 inputs 3 and 4, or explicit signals.
struct FloatWiring {
  std::optional<SwitchSignal> high;
  std::optional<SwitchSignal> low;
  bool explicit_signals = false;  // written under signals, not a node's defaults
};

// `alarms: {high: {output}, low: {output}}`. A float is fitted when its key is given; its
// output is default_alarm_output unless given.
void read_alarm_floats(YamlMap alarms, LoopConfig& loop, FloatWiring wiring) {
  LoopParams& p = loop.params;
  const auto read = [&](const char* key, AlarmFloat& alarm, std::optional<SwitchSignal>& signal,
                        const std::optional<SwitchSignal>& wired, bool high) {
    if (!alarms.has(key)) {
      if (wired && wiring.explicit_signals) {
        throw alarms.error(key, "has a signal but no alarms entry: give one to fit the float");
      }
      return;
    }
    if (!wired) throw alarms.error(key, "needs its signal under signals (high or low)");
    YamlMap entry = alarms.map(key);
    alarm.fitted = true;
    alarm.output = entry.number_or("output", default_alarm_output(p.duty, high, p.actuator),
                                   {p.actuator.min, p.actuator.max, false});
    entry.finish();
    signal = wired;
  };
  read("high", p.high_alarm, loop.high_alarm, wiring.high, true);
  read("low", p.low_alarm, loop.low_alarm, wiring.low, false);
  alarms.finish();
}

// The pump signal that puts output_counts at the actuator's ends; signed when a count is.
void scale_signal(can::Signal& pump, std::pair<double, double> counts, const ActuatorRange& a) {
  const auto [lo, hi] = counts;
  pump.factor = (a.max - a.min) / (hi - lo);
  pump.offset = a.min - lo * pump.factor;
  pump.is_signed = std::min(lo, hi) < 0.0;
}

void scale_pump(LoopConfig& loop) {
  scale_signal(loop.pump, *loop.canopen->output_counts, loop.params.actuator);
}

// The pump signal of the node's analog output c.analog_output: RPDO2's channel of the
// textbook module, or where the module's EDS maps it, scaled by output_counts.
can::Signal node_pump_signal(const CanopenConfig& c, const ActuatorRange& actuator) {
  can::Signal pump = can::layout::pump_setpoint(c.node);
  pump.start_bit = protocol::kAnalogOutputBits * (c.analog_output - 1);
  if (c.module) {
    pump.id = c.module->rpdo_id;
    pump.start_bit = c.module->output_bit;
    pump.length = c.module->output_bits;
  }
  if (c.output_counts) scale_signal(pump, *c.output_counts, actuator);
  return pump;
}

// A loop with explicit signals and a managed node: signals.pump's factor and offset are the
// scaling, and output_counts, when given, must agree with them.
void read_signals_canopen(YamlMap& map, LoopConfig& loop, bool check_pump) {
  const bool counts_given = map.map_or_empty("canopen").has("output_counts");
  loop.canopen = read_canopen(map.map("canopen"), std::nullopt);
  if (!counts_given) {
    loop.canopen->output_counts.reset();
    return;
  }
  if (!check_pump) return;
  const can::Signal given = loop.pump;
  scale_pump(loop);
  const bool agree =
      std::abs(given.factor - loop.pump.factor) <= 1e-9 * std::abs(given.factor) &&
      std::abs(given.offset - loop.pump.offset) <= 1e-9 * (1.0 + std::abs(given.offset));
  loop.pump = given;
  if (!agree) {
    throw map.error("canopen", "output_counts contradicts signals.pump's factor and offset");
  }
}

// One of the drive's contacts on a node: `{bit, invert}`, a bit of the switches' input byte.
SwitchSignal read_contact(YamlMap map, std::string_view name, const can::Signal& inputs) {
  if (!map.has("bit")) throw map.error_here("missing required key 'bit' (0..7 of 0x6000 sub 1)");
  SwitchSignal contact;
  contact.signal = inputs;
  contact.signal.name = std::string(name);
  contact.signal.start_bit += static_cast<unsigned>(map.integer_or("bit", 0, 0, 7));
  contact.invert = map.boolean_or("invert", false);
  map.finish();
  return contact;
}

// The run-enable on a node: `{output, bit}`, bit `bit` of 0x6200 sub `output`, in the RPDO
// the module's EDS maps it into, else in the textbook module's RPDO1 (0x200 + n, one byte).
void read_node_run_enable(YamlMap map, LoopConfig& loop, const std::string& source) {
  if (!map.has("output")) {
    throw map.error_here("missing required key 'output' (0x6200 sub-index, 1..254)");
  }
  if (!map.has("bit")) throw map.error_here("missing required key 'bit' (0..7)");
  const auto output = static_cast<unsigned>(map.integer_or("output", 1, 1, 254));
  const auto bit = static_cast<unsigned>(map.integer_or("bit", 0, 0, 7));
  const CanopenConfig& c = *loop.canopen;
  canopen::DigitalOutputPlace place{1, protocol::kRpdo1Base + c.node, 0, 1};
  if (!c.eds.empty()) {
    try {
      place = canopen::digital_output_place(canopen::Eds::load(eds_path(source, c.eds)), c.node,
                                            output);
    } catch (const canopen::EdsError& e) {
      throw map.error("output", e.what());
    }
  } else if (output != 1) {
    throw map.error("output",
                    "the textbook module has one byte of digital outputs (0x6200 sub 1, RPDO1): "
                    "give canopen.eds for a module with more");
  }
  can::Signal signal;
  signal.name = "RunEnable";
  signal.id = place.rpdo_id;
  signal.start_bit = place.bit + bit;
  loop.run_enable = signal;
  loop.run_enable_frame_length = place.rpdo_bytes;
  map.finish();
}

// `drive` of a loop with a node: the run-enable and the contacts by their bits.
void read_node_drive(YamlMap& map, LoopConfig& loop, const can::Signal& inputs) {
  if (map.has("run_enable")) read_node_run_enable(map.map("run_enable"), loop, map.source());
  if (map.has("running")) loop.running = read_contact(map.map("running"), "DriveRunning", inputs);
  if (map.has("drive_fault")) {
    loop.drive_fault = read_contact(map.map("drive_fault"), "DriveFault", inputs);
  }
}

// `signals.run_enable`: a signal of one bit, and the length of its frame when that is not
// the pump's.
void read_run_enable_signal(YamlMap map, LoopConfig& loop) {
  const bool length_given = map.has("frame_length");
  const auto frame_length = static_cast<std::uint8_t>(map.integer_or("frame_length", 1, 1, 64));
  can::Signal signal = read_signal(map, "RunEnable", 1.0);
  if (signal.length != 1) throw map.error("length", "a run-enable is one bit");
  if (length_given && frame_length < signal.bytes_needed()) {
    throw map.error("frame_length", "is shorter than the signal's " +
                                        std::to_string(signal.bytes_needed()) + " bytes");
  }
  loop.run_enable_frame_length =
      length_given ? frame_length : static_cast<std::uint8_t>(signal.bytes_needed());
  loop.run_enable = signal;
  map.finish();
}

// What `drive` says beside the wiring, and what is wired, into params.drive.
void read_drive(YamlMap& map, LoopConfig& loop) {
  DriveParams& d = loop.params.drive;
  d.run_enable = loop.run_enable.has_value();
  d.running = loop.running.has_value();
  d.fault = loop.drive_fault.has_value();
  if (map.has("run_feedback_timeout_s") && !d.running) {
    throw map.error("run_feedback_timeout_s", "needs the drive's run contact (running)");
  }
  d.run_feedback_timeout =
      map.number_or("run_feedback_timeout_s", d.run_feedback_timeout, {0.0, 3600.0, true});
  map.finish();
}

// A node's CiA 401 defaults: the switches, the pump, the floats and the drive, at the
// places the module's EDS gives, else CiA 401's TPDO1 and RPDO2.
FloatWiring read_node_wiring(YamlMap& map, LoopConfig& loop, YamlMap& drive) {
  FloatWiring floats;
  const auto node = static_cast<unsigned>(
      map.integer_or("node_id", 1, protocol::kFirstNodeId, protocol::kLastNodeId));
  loop.canopen = read_canopen(map.map_or_empty("canopen"), node);
  const auto& module = loop.canopen->module;
  const auto on_module = [&module](can::Signal signal) {
    if (module) {
      signal.id = module->tpdo_id;
      signal.start_bit += module->inputs_bit;
    }
    return signal;
  };
  loop.lower.signal = on_module(can::layout::lower_switch(node));
  loop.upper.signal = on_module(can::layout::upper_switch(node));
  loop.pump = node_pump_signal(*loop.canopen, loop.params.actuator);
  YamlMap invert = map.map_or_empty("invert");
  loop.lower.invert = invert.boolean_or("lower", false);
  loop.upper.invert = invert.boolean_or("upper", false);
  floats.high =
      SwitchSignal{on_module(can::layout::high_alarm(node)), invert.boolean_or("high", false)};
  floats.low =
      SwitchSignal{on_module(can::layout::low_alarm(node)), invert.boolean_or("low", false)};
  invert.finish();
  can::Signal inputs = loop.lower.signal;
  inputs.start_bit -= loop.lower.signal.start_bit % 8;  // the input byte's bit 0
  read_node_drive(drive, loop, inputs);
  return floats;
}

// Explicit signals: the switches, the pump, the floats and the drive, each given.
FloatWiring read_signal_wiring(YamlMap& map, LoopConfig& loop, const YamlMap& drive) {
  for (const char* key : {"run_enable", "running", "drive_fault"}) {
    if (drive.has(key)) {
      throw drive.error(key, std::string("with explicit signals, give signals.") + key);
    }
  }
  FloatWiring floats;
  YamlMap signals = map.map("signals");
  loop.lower = read_switch(signals.map("lower"), protocol::level_switches::kLowerSwitch.name);
  loop.upper = read_switch(signals.map("upper"), protocol::level_switches::kUpperSwitch.name);
  floats.explicit_signals = true;
  if (signals.has("high")) {
    floats.high = read_switch(signals.map("high"), protocol::level_switches::kHighAlarm.name);
  }
  if (signals.has("low")) {
    floats.low = read_switch(signals.map("low"), protocol::level_switches::kLowAlarm.name);
  }
  if (signals.has("run_enable")) read_run_enable_signal(signals.map("run_enable"), loop);
  if (signals.has("running")) loop.running = read_switch(signals.map("running"), "DriveRunning");
  if (signals.has("drive_fault")) {
    loop.drive_fault = read_switch(signals.map("drive_fault"), "DriveFault");
  }
  // A station's pumps give their signals in its entries, checked there.
  const bool station = map.has("station");
  if (station && signals.has("pump")) {
    throw signals.error("pump", "a station's pumps give their own under station.pumps (signal)");
  }
  if (!station) {
    YamlMap pump = signals.map("pump");
    loop.pump = read_signal(pump, std::string(protocol::pump_setpoint::kSetpoint.name),
                            protocol::pump_setpoint::kSetpoint.factor);
    pump.finish();
  }
  signals.finish();
  if (map.has("canopen")) read_signals_canopen(map, loop, !station);
  return floats;
}

// The switches, the pump, the alarm floats' and the drive's wiring: a node's CiA 401
// defaults, or explicit signals.
FloatWiring read_wiring(YamlMap& map, LoopConfig& loop, YamlMap& drive) {
  const bool has_node = map.has("node_id");
  const bool has_signals = map.has("signals");
  if (has_node && has_signals) {
    throw map.error("signals", "give either node_id (CiA 401 defaults) or signals, not both");
  }
  if (!has_node && !has_signals) {
    throw map.error_here("needs node_id (CiA 401 defaults) or explicit signals");
  }
  return has_node ? read_node_wiring(map, loop, drive) : read_signal_wiring(map, loop, drive);
}

// The byte of a node's inputs that holds the switches, whose bits the contacts name.
can::Signal input_byte(const LoopConfig& loop) {
  can::Signal inputs = loop.lower.signal;
  inputs.start_bit -= loop.lower.signal.start_bit % 8;
  return inputs;
}

// The identifier of the module's inputs: its EDS's TPDO, else CiA 401's TPDO1.
std::uint32_t node_tpdo_id(const CanopenConfig& c) {
  return c.module ? c.module->tpdo_id : can::layout::lower_switch(c.node).id;
}

// The loop's module as a station pump on analog output `output` sees it: the output placed
// and scaled as the module's EDS says, unless the loop gives output_counts for all.
CanopenConfig pump_node(const CanopenConfig& loop_node, unsigned output, bool counts_given,
                        const CanopenConfig* first, YamlMap& entry) {
  CanopenConfig c = loop_node;
  c.analog_output = output;
  if (c.eds.empty()) return c;
  try {
    c.module =
        canopen::cia401_module(canopen::Eds::load(eds_path(entry.source(), c.eds)), c.node, output);
  } catch (const canopen::EdsError& e) {
    throw entry.error("analog_output", e.what());
  }
  if (first != nullptr && first->module && c.module->rpdo != first->module->rpdo) {
    throw entry.error("analog_output", "is in RPDO" + std::to_string(c.module->rpdo) +
                                           ", the station's first pump in RPDO" +
                                           std::to_string(first->module->rpdo) +
                                           ": a station's pumps share one RPDO");
  }
  if (!counts_given) {
    c.output_counts.reset();
    const auto& m = *c.module;
    if (m.output_low && m.output_high && *m.output_low != *m.output_high) {
      c.output_counts = {static_cast<double>(*m.output_low), static_cast<double>(*m.output_high)};
    }
  }
  return c;
}

// One `station.pumps` entry's wiring: on the loop's module its analog output (the loop's
// signal rules for it), else its own `signal`; and its fault contact.
// A station pump's module of its own (`node`), a node-ID other than the loop's; none: on
// the loop's module, as the first pump always is (its module reads the switches).
std::optional<unsigned> read_pump_node(YamlMap& entry, const LoopConfig& loop, std::size_t index) {
  if (!entry.has("node")) return std::nullopt;
  if (!loop.canopen) {
    throw entry.error("node",
                      "needs the loop's module (node_id or canopen): a pump's own "
                      "module is of the loop's module's kind");
  }
  const auto node = static_cast<unsigned>(
      entry.integer_or("node", 1, protocol::kFirstNodeId, protocol::kLastNodeId));
  if (node == loop.canopen->node) return std::nullopt;
  if (index == 0) {
    throw entry.error("node", "the first pump is on the loop's module (node " +
                                  std::to_string(loop.canopen->node) +
                                  "), which reads the switches; give the others a node");
  }
  return node;
}

// A station pump's analog output on its module: given, or on the loop's module the first
// pump's plus the pump's place, on a module of its own the first pump's; 0 without a module.
unsigned read_pump_output(YamlMap& entry, const LoopConfig& loop, std::size_t index,
                          bool own_module) {
  if (!loop.canopen) {
    if (entry.has("analog_output")) {
      throw entry.error("analog_output", "needs the loop's module (node_id or canopen)");
    }
    return 0;
  }
  const auto top = static_cast<long>(loop.canopen->eds.empty() ? 4 : 254);
  const std::size_t place = own_module ? 0 : index;
  const auto output = static_cast<unsigned>(entry.integer_or(
      "analog_output", static_cast<long>(loop.canopen->analog_output + place), 1, top));
  if (output > static_cast<unsigned>(top)) {
    throw entry.error("analog_output",
                      "is past the module's outputs by default (the first "
                      "pump's plus " +
                          std::to_string(index) + "): give one");
  }
  return output;
}

struct PumpEntry {
  std::size_t index = 0;
  std::string name;
  bool node_form = false;     // on the loop's node_id, else explicit signals
  bool counts_given = false;  // canopen.output_counts, for every pump
};

// A station pump's analog output; `as_pump` gets the module it is on as `canopen` (the
// loop's or, with `node`, one of its own, which `own` then holds too).
unsigned read_pump_module(YamlMap& entry, const LoopConfig& loop, const PumpEntry& pump,
                          LoopConfig& as_pump, std::optional<CanopenConfig>& own) {
  const std::optional<unsigned> own_node = read_pump_node(entry, loop, pump.index);
  const unsigned output = read_pump_output(entry, loop, pump.index, own_node.has_value());
  if (!loop.canopen) return output;
  CanopenConfig module = *loop.canopen;
  if (own_node) module.node = *own_node;
  // The RPDO that a module of its own receives is its own.
  const bool shares_rpdo = pump.index > 0 && !own_node;
  *as_pump.canopen =
      pump_node(module, output, pump.counts_given, shares_rpdo ? &*loop.canopen : nullptr, entry);
  if (own_node) own = *as_pump.canopen;
  return output;
}

PumpWiring read_pump_wiring(YamlMap& entry, const LoopConfig& loop, const PumpEntry& pump,
                            const YamlMap& loop_map) {
  PumpWiring w;
  const bool node_form = pump.node_form;
  const bool counts_given = pump.counts_given;
  const std::string name = "PumpSetpoint." + pump.name;
  LoopConfig as_pump = loop;  // the loop's checks, for this pump's output
  w.analog_output = read_pump_module(entry, loop, pump, as_pump, w.module);
  if (node_form) {
    if (entry.has("signal")) {
      throw entry.error("signal", "a pump on the loop's node is named by its analog_output");
    }
    w.output = node_pump_signal(*as_pump.canopen, loop.params.actuator);
  } else {
    if (!entry.has("signal")) throw entry.error_here("missing required key 'signal'");
    YamlMap signal = entry.map("signal");
    w.output = read_signal(signal, name, protocol::pump_setpoint::kSetpoint.factor);
    signal.finish();
    if (as_pump.canopen && counts_given) {
      can::Signal scaled = w.output;
      scale_signal(scaled, *as_pump.canopen->output_counts, loop.params.actuator);
      if (std::abs(scaled.factor - w.output.factor) > 1e-9 * std::abs(w.output.factor) ||
          std::abs(scaled.offset - w.output.offset) > 1e-9 * (1.0 + std::abs(w.output.offset))) {
        throw entry.error("signal", "contradicts canopen.output_counts (factor and offset)");
      }
    }
  }
  w.output.name = name;
  if (as_pump.canopen) {
    as_pump.pump = w.output;
    check_canopen_pump(as_pump, entry, loop_map);
  }
  if (entry.has("fault")) {
    const std::string fault = "PumpFault." + pump.name;
    can::Signal inputs = input_byte(loop);
    if (w.module) inputs.id = node_tpdo_id(*w.module);  // its own module's inputs
    w.fault = node_form ? read_contact(entry.map("fault"), fault, inputs)
                        : read_switch(entry.map("fault"), fault);
  }
  return w;
}

// `station`: two or more pumps on the loop (docs/configuration.md, "Pump stations").
void read_station(YamlMap& loop_map, LoopConfig& loop) {
  YamlMap map = loop_map.map("station");
  const bool node_form = loop_map.has("node_id");
  const YamlMap canopen = loop_map.map_or_empty("canopen");
  const bool counts_given = canopen.has("output_counts");
  const YamlMap drive = loop_map.map_or_empty("drive");
  const YamlMap signals = loop_map.map_or_empty("signals");
  for (const char* key : {"run_enable", "running", "drive_fault"}) {
    const YamlMap* given = drive.has(key) ? &drive : signals.has(key) ? &signals : nullptr;
    if (given != nullptr) {
      throw given->error(key,
                         "is for one pump: a station wires each pump's fault under its "
                         "station.pumps entry");
    }
  }
  control::StationParams station = config::read_station_rules(map);
  auto entries = map.sequence_of_maps("pumps");
  if (entries.size() < 2 || entries.size() > protocol::kStationPumpPages) {
    throw map.error("pumps", "a station has 2 to " + std::to_string(protocol::kStationPumpPages) +
                                 " pumps (one pump is the loop's own)");
  }
  for (std::size_t i = 0; i < entries.size(); ++i) {
    YamlMap& entry = entries[i];
    station.pumps.push_back(config::read_station_pump(entry, loop.params.actuator));
    const PumpEntry pump{i, station.pumps.back().name, node_form, counts_given};
    loop.pumps.push_back(read_pump_wiring(entry, loop, pump, loop_map));
    entry.finish();
    if (i == 0 && loop.canopen) {
      if (canopen.has("analog_output") &&
          loop.pumps[0].analog_output != loop.canopen->analog_output) {
        throw entry.error("analog_output", "differs from the loop's canopen.analog_output");
      }
      *loop.canopen =
          pump_node(*loop.canopen, loop.pumps[0].analog_output, counts_given, nullptr, entry);
    }
  }
  config::validate_station(station, map);
  map.finish();
  loop.params.station = std::move(station);
  loop.pump = loop.pumps.front().output;
}

void read_safe_output(YamlMap& map, LoopParams& p) {
  p.safe_output_learned = map.holds_word("safe_output", "learned");
  if (p.safe_output_learned) {
    (void)map.string("safe_output");
    p.safe_output = p.actuator.min;  // until a constant phase has held the level
    return;
  }
  p.safe_output =
      map.number_or("safe_output", p.actuator.min, {p.actuator.min, p.actuator.max, false});
}

LoopConfig read_loop(YamlMap map, unsigned index) {
  LoopConfig loop;
  loop.index = index;
  LoopParams& p = loop.params;
  p.name = map.string_or("name", "loop" + std::to_string(index));

  YamlMap actuator = map.map_or_empty("actuator");
  p.actuator = config::read_actuator_range(actuator, ActuatorRange{0.0, 10.0});
  actuator.finish();

  YamlMap drive = map.map_or_empty("drive");
  const FloatWiring floats = read_wiring(map, loop, drive);

  loop.setpoint_period = map.number_or("setpoint_period_s", loop.setpoint_period, {0.01, 10.0});
  loop.status_period = map.number_or("status_period_s", loop.status_period, {0.05, 60.0});
  loop.switch_cycle = map.number_or("switch_cycle_s", loop.switch_cycle, {0.001, 60.0});
  p.switch_timeout = map.number_or("switch_timeout_s", 5.0 * loop.switch_cycle, {0.002, 600.0});
  if (!(p.switch_timeout > loop.switch_cycle)) {
    throw map.error("switch_timeout_s", "must be longer than switch_cycle_s (" +
                                            std::to_string(loop.switch_cycle) + " s)");
  }
  p.duty = map.enum_or("duty", Duty::kFill);
  read_alarm_floats(map.map_or_empty("alarms"), loop, floats);
  read_safe_output(map, p);
  p.slew_rate = map.number_or("slew_rate", 0.0, Range::non_negative());
  p.min_switch_interval = map.number_or("min_switch_interval_s", 0.0, {0.0, 3600.0});
  p.no_progress_factor = map.number_or("no_progress_factor", 10.0, {1.0, 1000.0, true});
  read_pump_protection(map, p);
  read_flows(map.map_or_empty("flows"), p);
  read_diagnosis(map.map_or_empty("diagnosis"), p.diagnosis);
  read_drive(drive, loop);
  if (map.has("station")) read_station(map, loop);
  YamlMap controller = map.map_or_empty("controller");
  p.controller = config::read_adaptive_params(controller, p.actuator);
  map.finish();
  // The pump signals must be able to carry the whole actuator range.
  const auto carry_range = [&](can::Signal& pump) {
    const double lo = pump.offset + 0.0;
    const double raw_max = std::ldexp(1.0, static_cast<int>(std::min(pump.length, 60U))) - 1.0;
    const double hi = pump.offset + raw_max * pump.factor;
    if (!pump.is_signed && (p.actuator.min < lo - 1e-9 || p.actuator.max > hi + 1e-9)) {
      throw actuator.error_here("the pump signal " + pump.name +
                                " cannot carry this range (it holds " + std::to_string(lo) +
                                " .. " + std::to_string(hi) + ")");
    }
    pump.min = std::max(pump.min, p.actuator.min);
    pump.max = std::min(pump.max, p.actuator.max);
  };
  carry_range(loop.pump);
  for (PumpWiring& pump : loop.pumps) carry_range(pump.output);
  if (loop.canopen) check_canopen_pump(loop, map, actuator);
  const auto& module = loop.canopen ? loop.canopen->module : std::nullopt;
  if (p.safe_output_learned && module && !module->objects.error_value) {
    throw map.error("safe_output",
                    "'learned' is the module's error value (0x6444), which its "
                    "EDS does not have writable: give a number");
  }
  return loop;
}

// Two signals overlap when they share an identifier and at least one bit.
bool overlap(const can::Signal& a, const can::Signal& b) {
  if (a.id != b.id || a.extended != b.extended) return false;
  std::array<std::uint8_t, 64> bits_a{};
  std::array<std::uint8_t, 64> bits_b{};
  can::encode(
      {a.name, a.id, a.extended, a.start_bit, a.length, a.order, false, 1.0, 0.0, 0.0, 1e300},
      std::ldexp(1.0, static_cast<int>(std::min(a.length, 52U))) - 1.0, bits_a);
  can::encode(
      {b.name, b.id, b.extended, b.start_bit, b.length, b.order, false, 1.0, 0.0, 0.0, 1e300},
      std::ldexp(1.0, static_cast<int>(std::min(b.length, 52U))) - 1.0, bits_b);
  for (std::size_t i = 0; i < bits_a.size(); ++i) {
    if ((bits_a[i] & bits_b[i]) != 0) return true;
  }
  return false;
}

// The shortest text that reads back as the same number (the reader accepts finite numbers
// only, so there is no infinity to spell).
std::string exact(double value) {
  std::array<char, 32> text{};
  const auto result = std::to_chars(text.data(), text.data() + text.size(), value);
  return {text.data(), result.ptr};
}

std::string name(NamedEnum auto value) {
  return std::string(enum_name(value));
}

void emit_signal(YAML::Emitter& out, const can::Signal& s, std::optional<bool> invert = {},
                 std::optional<unsigned> frame_length = {}) {
  out << YAML::Flow << YAML::BeginMap;
  if (invert) out << YAML::Key << "invert" << YAML::Value << *invert;
  out << YAML::Key << "id" << YAML::Value << YAML::Hex << s.id << YAML::Dec;
  out << YAML::Key << "extended" << YAML::Value << s.extended;
  out << YAML::Key << "start_bit" << YAML::Value << s.start_bit;
  out << YAML::Key << "length" << YAML::Value << s.length;
  out << YAML::Key << "byte_order" << YAML::Value << name(s.order);
  out << YAML::Key << "signed" << YAML::Value << s.is_signed;
  out << YAML::Key << "factor" << YAML::Value << exact(s.factor);
  out << YAML::Key << "offset" << YAML::Value << exact(s.offset);
  out << YAML::Key << "min" << YAML::Value << exact(s.min);
  out << YAML::Key << "max" << YAML::Value << exact(s.max);
  if (frame_length) out << YAML::Key << "frame_length" << YAML::Value << *frame_length;
  out << YAML::EndMap;
}

void emit_controller(YAML::Emitter& out, const control::AdaptiveParams& a) {
  out << YAML::BeginMap;
  out << YAML::Key << "kappa" << YAML::Value << exact(a.kappa);
  out << YAML::Key << "rho" << YAML::Value << exact(a.rho);
  out << YAML::Key << "symmetry_tolerance" << YAML::Value << exact(a.symmetry_tolerance);
  out << YAML::Key << "max_mean_iterations" << YAML::Value << a.max_mean_iterations;
  out << YAML::Key << "reuse_mean_cycle" << YAML::Value << a.reuse_mean_cycle;
  out << YAML::Key << "reset_factor" << YAML::Value << exact(a.reset_factor);
  out << YAML::Key << "max_extra_identification_cycles" << YAML::Value
      << a.max_extra_identification_cycles;
  out << YAML::Key << "settling" << YAML::Value << name(a.settling);
  out << YAML::Key << "rejection" << YAML::Value << name(a.rejection);
  out << YAML::Key << "one_cycle_reidentification" << YAML::Value << a.one_cycle_reidentification;
  out << YAML::Key << "envelope" << YAML::Value << a.envelope;
  out << YAML::Key << "correction_timeout_factor" << YAML::Value
      << exact(a.correction_timeout_factor);
  out << YAML::Key << "reidentification_trust_factor" << YAML::Value
      << exact(a.reidentification_trust_factor);
  out << YAML::Key << "debounce_s" << YAML::Value << exact(a.debounce_s);
  if (a.mu0) out << YAML::Key << "mu0" << YAML::Value << exact(*a.mu0);
  if (a.delta0) out << YAML::Key << "delta0" << YAML::Value << exact(*a.delta0);
  out << YAML::EndMap;
}

void emit_canopen(YAML::Emitter& out, const CanopenConfig& c) {
  out << YAML::BeginMap;
  out << YAML::Key << "node" << YAML::Value << c.node;
  if (!c.eds.empty()) out << YAML::Key << "eds" << YAML::Value << c.eds;
  out << YAML::Key << "analog_output" << YAML::Value << c.analog_output;
  if (c.output_counts) {
    out << YAML::Key << "output_counts" << YAML::Value << YAML::Flow << YAML::BeginMap;
    out << YAML::Key << "min" << YAML::Value << exact(c.output_counts->first);
    out << YAML::Key << "max" << YAML::Value << exact(c.output_counts->second);
    out << YAML::EndMap;
  }
  out << YAML::Key << "nmt_master" << YAML::Value << c.nmt_master;
  out << YAML::Key << "heartbeat_s" << YAML::Value << exact(c.heartbeat);
  out << YAML::Key << "rpdo_deadline_s" << YAML::Value << exact(c.rpdo_deadline);
  out << YAML::Key << "guard_time_s" << YAML::Value << exact(c.guard_time);
  out << YAML::Key << "life_time_factor" << YAML::Value << c.life_time_factor;
  out << YAML::Key << "communication_error" << YAML::Value << name(c.communication_error);
  out << YAML::Key << "device_profile" << YAML::Value << c.device_profile;
  if (c.vendor_id) {
    out << YAML::Key << "vendor_id" << YAML::Value << YAML::Hex << *c.vendor_id << YAML::Dec;
  }
  if (c.product_code) {
    out << YAML::Key << "product_code" << YAML::Value << YAML::Hex << *c.product_code << YAML::Dec;
  }
  out << YAML::Key << "store" << YAML::Value << c.store;
  out << YAML::Key << "sdo_timeout_s" << YAML::Value << exact(c.sdo_timeout);
  if (!c.writes.empty()) {
    out << YAML::Key << "writes" << YAML::Value << YAML::BeginSeq;
    for (const canopen::ObjectWrite& w : c.writes) {
      out << YAML::Flow << YAML::BeginMap;
      out << YAML::Key << "index" << YAML::Value << YAML::Hex << w.index << YAML::Dec;
      out << YAML::Key << "subindex" << YAML::Value << static_cast<unsigned>(w.subindex);
      out << YAML::Key << "type" << YAML::Value << name(w.type);
      out << YAML::Key << "value" << YAML::Value << w.number().value_or(0);
      if (!w.name.empty()) out << YAML::Key << "name" << YAML::Value << w.name;
      out << YAML::EndMap;
    }
    out << YAML::EndSeq;
  }
  out << YAML::EndMap;
}

// Only what differs from the defaults, so that a configuration without flows reads as before.
void emit_flows(YAML::Emitter& out, const LoopParams& p) {
  if (!(p.band_volume > 0.0 || p.band_height > 0.0 || p.pump_power_kW > 0.0 ||
        p.capacity != control::FlowMonitorParams{})) {
    return;
  }
  out << YAML::Key << "flows" << YAML::Value << YAML::BeginMap;
  if (p.band_volume > 0.0) {
    out << YAML::Key << "band_volume_m3" << YAML::Value << exact(p.band_volume);
  }
  for (const auto& [key, value] : {std::pair{"band_height_m", p.band_height},
                                   std::pair{"spill_above_upper_m", p.spill_above_upper},
                                   std::pair{"dry_below_lower_m", p.dry_below_lower},
                                   std::pair{"high_alarm_above_upper_m", p.high_alarm_above_upper},
                                   std::pair{"low_alarm_below_lower_m", p.low_alarm_below_lower}}) {
    if (value > 0.0) out << YAML::Key << key << YAML::Value << exact(value);
  }
  if (p.pump_power_kW > 0.0) {
    out << YAML::Key << "pump_power_kw" << YAML::Value << exact(p.pump_power_kW);
  }
  out << YAML::Key << "capacity_warning" << YAML::Value << YAML::Flow << YAML::BeginMap;
  out << YAML::Key << "low" << YAML::Value << exact(p.capacity.capacity_low_share);
  out << YAML::Key << "high" << YAML::Value << exact(p.capacity.capacity_high_share);
  out << YAML::EndMap << YAML::EndMap;
}

void emit_diagnosis(YAML::Emitter& out, const control::FloatDiagnosisParams& d) {
  out << YAML::Key << "diagnosis" << YAML::Value << YAML::Flow << YAML::BeginMap;
  out << YAML::Key << "stuck_float_changes" << YAML::Value << d.stuck_float_changes;
  out << YAML::Key << "stuck_switch_changes" << YAML::Value << d.stuck_switch_changes;
  out << YAML::Key << "chatter_changes" << YAML::Value << d.chatter_changes;
  out << YAML::Key << "chatter_window_s" << YAML::Value << exact(d.chatter_window_s);
  out << YAML::Key << "backflow_ratio" << YAML::Value << exact(d.backflow_ratio);
  out << YAML::Key << "backflow_repeats" << YAML::Value << d.backflow_repeats;
  out << YAML::EndMap;
}

void emit_station(YAML::Emitter& out, const LoopConfig& l) {
  const control::StationParams& s = *l.params.station;
  out << YAML::Key << "station" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "alternation" << YAML::Value << name(s.alternation);
  out << YAML::Key << "alternate_every" << YAML::Value << exact(s.alternate_every);
  out << YAML::Key << "assist_delay_s" << YAML::Value << exact(s.assist_delay);
  out << YAML::Key << "exercise_after_h" << YAML::Value << exact(s.exercise_after);
  out << YAML::Key << "exercise_s" << YAML::Value << exact(s.exercise_for);
  out << YAML::Key << "max_starts_per_hour" << YAML::Value << s.max_starts_per_hour;
  out << YAML::Key << "pumps" << YAML::Value << YAML::BeginSeq;
  for (std::size_t i = 0; i < s.pumps.size(); ++i) {
    const PumpWiring& w = l.pumps.at(i);
    out << YAML::BeginMap;
    out << YAML::Key << "name" << YAML::Value << s.pumps[i].name;
    out << YAML::Key << "min_effective" << YAML::Value << exact(s.pumps[i].min_effective);
    if (w.module) out << YAML::Key << "node" << YAML::Value << w.module->node;
    if (w.analog_output > 0) out << YAML::Key << "analog_output" << YAML::Value << w.analog_output;
    out << YAML::Key << "signal" << YAML::Value;
    emit_signal(out, w.output);
    if (w.fault) {
      out << YAML::Key << "fault" << YAML::Value;
      emit_signal(out, w.fault->signal, w.fault->invert);
    }
    out << YAML::EndMap;
  }
  out << YAML::EndSeq << YAML::EndMap;
}

// Always as explicit signals: a node_id's CiA 401 defaults written out.
void emit_signals(YAML::Emitter& out, const LoopConfig& l) {
  out << YAML::BeginMap;
  out << YAML::Key << "lower" << YAML::Value;
  emit_signal(out, l.lower.signal, l.lower.invert);
  out << YAML::Key << "upper" << YAML::Value;
  emit_signal(out, l.upper.signal, l.upper.invert);
  for (const auto& [key, wired] :
       {std::pair{"high", &l.high_alarm}, std::pair{"low", &l.low_alarm}}) {
    if (!*wired) continue;
    out << YAML::Key << key << YAML::Value;
    emit_signal(out, (*wired)->signal, (*wired)->invert);
  }
  if (l.pumps.empty()) {
    out << YAML::Key << "pump" << YAML::Value;
    emit_signal(out, l.pump);
  }
  if (l.run_enable) {
    out << YAML::Key << "run_enable" << YAML::Value;
    emit_signal(out, *l.run_enable, std::nullopt, l.run_enable_frame_length);
  }
  for (const auto& [key, wired] :
       {std::pair{"running", &l.running}, std::pair{"drive_fault", &l.drive_fault}}) {
    if (!*wired) continue;
    out << YAML::Key << key << YAML::Value;
    emit_signal(out, (*wired)->signal, (*wired)->invert);
  }
  out << YAML::EndMap;
}

void emit_loop(YAML::Emitter& out, const LoopConfig& l) {
  const LoopParams& p = l.params;
  out << YAML::BeginMap;
  out << YAML::Key << "name" << YAML::Value << p.name;
  out << YAML::Key << "signals" << YAML::Value;
  emit_signals(out, l);
  out << YAML::Key << "actuator" << YAML::Value << YAML::Flow << YAML::BeginMap;
  out << YAML::Key << "min" << YAML::Value << exact(p.actuator.min);
  out << YAML::Key << "max" << YAML::Value << exact(p.actuator.max);
  out << YAML::Key << "min_effective" << YAML::Value << exact(p.actuator.min_effective);
  out << YAML::EndMap;
  out << YAML::Key << "setpoint_period_s" << YAML::Value << exact(l.setpoint_period);
  out << YAML::Key << "status_period_s" << YAML::Value << exact(l.status_period);
  out << YAML::Key << "switch_cycle_s" << YAML::Value << exact(l.switch_cycle);
  out << YAML::Key << "switch_timeout_s" << YAML::Value << exact(p.switch_timeout);
  out << YAML::Key << "duty" << YAML::Value << name(p.duty);
  if (p.high_alarm.fitted || p.low_alarm.fitted) {
    out << YAML::Key << "alarms" << YAML::Value << YAML::BeginMap;
    for (const auto& [key, alarm] :
         {std::pair{"high", &p.high_alarm}, std::pair{"low", &p.low_alarm}}) {
      if (!alarm->fitted) continue;
      out << YAML::Key << key << YAML::Value << YAML::Flow << YAML::BeginMap;
      out << YAML::Key << "output" << YAML::Value << exact(alarm->output);
      out << YAML::EndMap;
    }
    out << YAML::EndMap;
  }
  out << YAML::Key << "safe_output";
  if (p.safe_output_learned) {
    out << YAML::Value << "learned";
  } else {
    out << YAML::Value << exact(p.safe_output);
  }
  out << YAML::Key << "slew_rate" << YAML::Value << exact(p.slew_rate);
  out << YAML::Key << "min_switch_interval_s" << YAML::Value << exact(p.min_switch_interval);
  out << YAML::Key << "no_progress_factor" << YAML::Value << exact(p.no_progress_factor);
  out << YAML::Key << "pump_protection" << YAML::Value << YAML::Flow << YAML::BeginMap;
  out << YAML::Key << "max_starts_per_hour" << YAML::Value << p.max_starts_per_hour;
  out << YAML::Key << "min_off_time_s" << YAML::Value << exact(p.min_off_time);
  out << YAML::Key << "min_run_time_s" << YAML::Value << exact(p.min_run_time);
  out << YAML::Key << "max_run_time_s" << YAML::Value << exact(p.max_run_time);
  out << YAML::Key << "restart_delay_s" << YAML::Value << exact(p.restart_delay);
  out << YAML::EndMap;
  out << YAML::Key << "no_progress" << YAML::Value << YAML::Flow << YAML::BeginMap;
  out << YAML::Key << "action" << YAML::Value << name(p.no_progress.action);
  out << YAML::Key << "retry_after_s" << YAML::Value << exact(p.no_progress.retry_after);
  out << YAML::Key << "max_tries" << YAML::Value << p.no_progress.max_tries;
  out << YAML::EndMap;
  out << YAML::Key << "manual_timeout_s" << YAML::Value << exact(p.manual_timeout);
  emit_flows(out, p);
  emit_diagnosis(out, p.diagnosis);
  if (p.drive.running) {
    out << YAML::Key << "drive" << YAML::Value << YAML::Flow << YAML::BeginMap;
    out << YAML::Key << "run_feedback_timeout_s" << YAML::Value
        << exact(p.drive.run_feedback_timeout);
    out << YAML::EndMap;
  }
  if (p.station) emit_station(out, l);
  out << YAML::Key << "controller" << YAML::Value;
  emit_controller(out, p.controller);
  if (l.canopen) {
    out << YAML::Key << "canopen" << YAML::Value;
    emit_canopen(out, *l.canopen);
  }
  out << YAML::EndMap;
}

// The analog outputs of its module a loop drives: its pumps'.
std::vector<unsigned> analog_outputs(const LoopConfig& loop) {
  if (!loop.canopen) return {};
  if (loop.pumps.empty()) return {loop.canopen->analog_output};
  std::vector<unsigned> outputs;
  for (const PumpWiring& pump : loop.pumps) {
    if (!pump.module) outputs.push_back(pump.analog_output);
  }
  return outputs;
}

// The loop before this one that writes a pump signal overlapping one of this loop's.
const LoopConfig* same_pump_signal(const LoopConfig& loop, const std::vector<LoopConfig>& before) {
  for (const LoopConfig& other : before) {
    for (std::size_t mine = 0; mine < loop.params.pump_count(); ++mine) {
      for (std::size_t theirs = 0; theirs < other.params.pump_count(); ++theirs) {
        if (overlap(loop.pump_signal(mine), other.pump_signal(theirs))) return &other;
      }
    }
  }
  return nullptr;
}

// A station's pumps drive distinct outputs, and their fault contacts share no bit with the
// loop's switches, floats or each other.
template <typename MakeError>
void check_station_wiring(const LoopConfig& loop, const MakeError& make_error) {
  std::vector<std::pair<std::string, const can::Signal*>> inputs{
      {"the lower switch", &loop.lower.signal}, {"the upper switch", &loop.upper.signal}};
  if (loop.high_alarm) inputs.emplace_back("the high alarm float", &loop.high_alarm->signal);
  if (loop.low_alarm) inputs.emplace_back("the low alarm float", &loop.low_alarm->signal);
  for (std::size_t i = 0; i < loop.pumps.size(); ++i) {
    const PumpWiring& pump = loop.pumps[i];
    const std::string& name = loop.params.station->pumps[i].name;
    for (std::size_t j = 0; j < i; ++j) {
      if (overlap(pump.output, loop.pumps[j].output)) {
        throw make_error("pump " + name + " writes the same signal as pump " +
                         loop.params.station->pumps[j].name);
      }
    }
    if (!pump.fault) continue;
    std::string contact = "pump ";
    contact.append(name).append("'s fault");
    for (const auto& [other, signal] : inputs) {
      if (overlap(pump.fault->signal, *signal)) {
        throw make_error(std::string(contact).append(" shares bits with ").append(other));
      }
    }
    inputs.emplace_back(std::move(contact), &pump.fault->signal);
  }
}

// The node-IDs of a loop's station pumps on modules of their own.
std::vector<unsigned> pump_modules(const LoopConfig& loop) {
  std::vector<unsigned> nodes;
  for (const PumpWiring& pump : loop.pumps) {
    if (pump.module) nodes.push_back(pump.module->node);
  }
  return nodes;
}

// A pump's module of its own is that loop's alone: no other loop's, and no other loop's
// pump's.
template <typename MakeError>
void check_pump_modules(const LoopConfig& loop, const std::vector<LoopConfig>& before,
                        const MakeError& make_error) {
  if (!loop.canopen) return;
  const std::vector<unsigned> mine = pump_modules(loop);
  for (const LoopConfig& other : before) {
    if (!other.canopen) continue;
    const std::vector<unsigned> theirs = pump_modules(other);
    const auto in = [](const std::vector<unsigned>& nodes, unsigned node) {
      return std::find(nodes.begin(), nodes.end(), node) != nodes.end();
    };
    for (const unsigned node : mine) {
      if (node == other.canopen->node || in(theirs, node)) {
        throw make_error("a pump's module, node " + std::to_string(node) + ", is loop '" +
                         other.params.name + "''s too: a pump's own module serves its loop only");
      }
    }
    if (in(theirs, loop.canopen->node)) {
      throw make_error("node " + std::to_string(loop.canopen->node) +
                       " is a pump's module of loop '" + other.params.name + "'");
    }
  }
}

// Loops on one node share its configuration: all but the analog output must agree, and so
// must the switch cycle, which the node's one TPDO carries.
template <typename MakeError>
void check_shared_node(const LoopConfig& loop, const std::vector<LoopConfig>& before,
                       const MakeError& make_error) {
  if (!loop.canopen) return;
  for (const LoopConfig& other : before) {
    if (!other.canopen || other.canopen->node != loop.canopen->node) continue;
    CanopenConfig mine = *loop.canopen;
    mine.analog_output = other.canopen->analog_output;
    // What the EDS says of one output is the channel's; the module's PDOs are shared.
    if (mine.module && other.canopen->module) {
      if (mine.module->rpdo != other.canopen->module->rpdo) {
        throw make_error("analog output " + std::to_string(loop.canopen->analog_output) +
                         " is in another RPDO of node " + std::to_string(loop.canopen->node) +
                         " than loop '" + other.params.name + "''s: loops on one node share one");
      }
      mine.module = other.canopen->module;
      mine.output_counts = other.canopen->output_counts;
    }
    if (mine != *other.canopen || loop.switch_cycle != other.switch_cycle) {
      throw make_error("uses node " + std::to_string(loop.canopen->node) + " like loop '" +
                       other.params.name +
                       "' but with other settings: loops on one node may differ only in "
                       "canopen.analog_output");
    }
    for (const unsigned output : analog_outputs(loop)) {
      const auto theirs = analog_outputs(other);
      if (std::find(theirs.begin(), theirs.end(), output) != theirs.end()) {
        throw make_error("uses analog output " + std::to_string(output) + " of node " +
                         std::to_string(loop.canopen->node) + " like loop '" + other.params.name +
                         "'");
      }
    }
  }
}

// The drive's contacts share no bit with a switch, a float or each other; its run-enable
// none with a pump or another loop's run-enable.
template <typename MakeError>
void check_drive_wiring(const LoopConfig& loop, const std::vector<LoopConfig>& before,
                        const MakeError& make_error) {
  std::vector<std::pair<const char*, const can::Signal*>> inputs{
      {"the lower switch", &loop.lower.signal}, {"the upper switch", &loop.upper.signal}};
  if (loop.high_alarm) inputs.emplace_back("the high alarm float", &loop.high_alarm->signal);
  if (loop.low_alarm) inputs.emplace_back("the low alarm float", &loop.low_alarm->signal);
  for (const auto& [name, contact] :
       {std::pair{"running", &loop.running}, std::pair{"drive_fault", &loop.drive_fault}}) {
    if (!*contact) continue;
    for (const auto& [other, signal] : inputs) {
      if (overlap((*contact)->signal, *signal)) {
        throw make_error(std::string(name) + " shares bits with " + other);
      }
    }
    inputs.emplace_back(name, &(*contact)->signal);
  }
  for (const LoopConfig& other : before) {
    if (other.run_enable && overlap(loop.pump, *other.run_enable)) {
      throw make_error("the pump signal shares bits with loop '" + other.params.name +
                       "''s run_enable");
    }
  }
  if (!loop.run_enable) return;
  if (overlap(*loop.run_enable, loop.pump)) {
    throw make_error("run_enable shares bits with the loop's pump signal");
  }
  for (const LoopConfig& other : before) {
    if (overlap(*loop.run_enable, other.pump) ||
        (other.run_enable && overlap(*loop.run_enable, *other.run_enable))) {
      throw make_error("run_enable shares bits with loop '" + other.params.name + "''s pump");
    }
  }
}

// The root's `canopen`: abcd's own node-ID and heartbeat.
CanopenMasterConfig read_canopen_master(YamlMap map) {
  CanopenMasterConfig c;
  c.node_id = static_cast<unsigned>(map.integer_or("master_node_id", protocol::kDefaultMasterNodeId,
                                                   protocol::kFirstNodeId, protocol::kLastNodeId));
  c.heartbeat_ms = static_cast<unsigned>(map.integer_or("heartbeat_ms", 100, 0, 65535));
  c.consumer_time_ms = static_cast<unsigned>(map.integer_or("consumer_time_ms", 1000, 1, 65535));
  if (c.heartbeat_ms > 0 && c.consumer_time_ms < 2 * c.heartbeat_ms) {
    throw map.error("consumer_time_ms",
                    "must be at least twice heartbeat_ms (" + std::to_string(c.heartbeat_ms) +
                        "), or one late heartbeat puts the modules' pumps at their fault values");
  }
  map.finish();
  return c;
}

void check_master_node_id(const DaemonConfig& c, const YamlMap& master) {
  for (const LoopConfig& loop : c.loops) {
    std::vector<unsigned> nodes = pump_modules(loop);
    if (loop.canopen) nodes.push_back(loop.canopen->node);
    if (std::find(nodes.begin(), nodes.end(), c.canopen.node_id) != nodes.end()) {
      throw master.error("master_node_id", std::to_string(c.canopen.node_id) +
                                               " is the node-ID of a module of loop '" +
                                               loop.params.name +
                                               "': abcd's heartbeat needs its own");
    }
  }
}

}  // namespace

DaemonConfig parse_daemon_config(const std::string& text, const std::string& source) {
  YamlMap root(config::parse_yaml(text, source), source, "");
  DaemonConfig c;
  c.source = source;
  c.interface = root.string("interface");
  if (c.interface.empty() || c.interface.size() > 15) {
    throw root.error("interface", "must be a network interface name of 1 to 15 characters");
  }
  c.log_level = root.enum_or("log_level", LogLevel::kInfo);
  c.interface_control = root.boolean_or("interface_control", false);
  YamlMap realtime = root.map_or_empty("realtime");
  c.realtime.priority = static_cast<int>(realtime.integer_or("priority", 0, 0, 99));
  c.realtime.lock_memory = realtime.boolean_or("lock_memory", false);
  realtime.finish();
  YamlMap state = root.map_or_empty("state");
  c.state.enabled = state.boolean_or("enabled", true);
  c.state.file = state.string_or("file", "");
  if (!c.state.file.empty() && c.state.file.front() != '/') {
    throw state.error("file", "must be an absolute path");
  }
  c.state.max_age_days = state.number_or("max_age_days", 30.0, {0.0, 36500.0});
  c.state.min_interval = state.number_or("min_interval_s", 60.0, {0.0, 86400.0});
  c.state.counters_interval = state.number_or("counters_interval_s", 3600.0, {0.0, 7 * 86400.0});
  state.finish();
  const YamlMap master = root.map_or_empty("canopen");
  c.canopen = read_canopen_master(master);
  auto loops = root.sequence_of_maps("loops");
  if (loops.empty()) throw root.error_here("needs at least one entry in 'loops'");
  if (loops.size() > 256) throw root.error("loops", "at most 256 loops");
  std::set<std::string> names;
  for (std::size_t i = 0; i < loops.size(); ++i) {
    const int line = loops[i].line();
    const std::string path = loops[i].path();
    LoopConfig loop = read_loop(std::move(loops[i]), static_cast<unsigned>(i));
    if (!names.insert(loop.params.name).second) {
      throw config::ConfigError(source, line, path + ".name",
                                "another loop is already called '" + loop.params.name + "'");
    }
    if (const LoopConfig* other = same_pump_signal(loop, c.loops)) {
      throw config::ConfigError(source, line, path,
                                "writes the same pump signal as loop '" + other->params.name + "'");
    }
    check_station_wiring(loop, [&](const std::string& message) {
      return config::ConfigError(source, line, path + ".station", message);
    });
    check_shared_node(loop, c.loops, [&](const std::string& message) {
      return config::ConfigError(source, line, path + ".canopen", message);
    });
    check_pump_modules(loop, c.loops, [&](const std::string& message) {
      return config::ConfigError(source, line, path + ".station", message);
    });
    if (overlap(loop.lower.signal, loop.upper.signal)) {
      throw config::ConfigError(source, line, path, "lower and upper switch share bits");
    }
    for (const auto& [name, wired] :
         {std::pair{"high", &loop.high_alarm}, std::pair{"low", &loop.low_alarm}}) {
      if (*wired && (overlap((*wired)->signal, loop.lower.signal) ||
                     overlap((*wired)->signal, loop.upper.signal))) {
        throw config::ConfigError(
            source, line, path,
            std::string("the ") + name + " alarm float shares bits with a control switch");
      }
    }
    check_drive_wiring(loop, c.loops, [&](const std::string& message) {
      return config::ConfigError(source, line, path + ".drive", message);
    });
    c.loops.push_back(std::move(loop));
  }
  check_master_node_id(c, master);
  root.finish();
  return c;
}

DaemonConfig load_daemon_config(const std::string& path) {
  return parse_daemon_config(config::read_text_file(path), path);
}

std::string to_yaml(const DaemonConfig& c) {
  YAML::Emitter out;
  out << YAML::BeginMap;
  out << YAML::Key << "interface" << YAML::Value << c.interface;
  out << YAML::Key << "log_level" << YAML::Value << name(c.log_level);
  out << YAML::Key << "interface_control" << YAML::Value << c.interface_control;
  out << YAML::Key << "realtime" << YAML::Value << YAML::Flow << YAML::BeginMap;
  out << YAML::Key << "priority" << YAML::Value << c.realtime.priority;
  out << YAML::Key << "lock_memory" << YAML::Value << c.realtime.lock_memory;
  out << YAML::EndMap;
  out << YAML::Key << "state" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "enabled" << YAML::Value << c.state.enabled;
  if (!c.state.file.empty()) out << YAML::Key << "file" << YAML::Value << c.state.file;
  out << YAML::Key << "max_age_days" << YAML::Value << exact(c.state.max_age_days);
  out << YAML::Key << "min_interval_s" << YAML::Value << exact(c.state.min_interval);
  out << YAML::Key << "counters_interval_s" << YAML::Value << exact(c.state.counters_interval);
  out << YAML::EndMap;
  out << YAML::Key << "canopen" << YAML::Value << YAML::Flow << YAML::BeginMap;
  out << YAML::Key << "master_node_id" << YAML::Value << c.canopen.node_id;
  out << YAML::Key << "heartbeat_ms" << YAML::Value << c.canopen.heartbeat_ms;
  out << YAML::Key << "consumer_time_ms" << YAML::Value << c.canopen.consumer_time_ms;
  out << YAML::EndMap;
  out << YAML::Key << "loops" << YAML::Value << YAML::BeginSeq;
  for (const LoopConfig& loop : c.loops) emit_loop(out, loop);
  out << YAML::EndSeq << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

std::string StateConfig::path(const char* state_directory) const {
  if (!file.empty()) return file;
  if (state_directory != nullptr && *state_directory != '\0') {
    // systemd may list several directories separated by colons: the first is ours.
    const std::string first(state_directory, std::strcspn(state_directory, ":"));
    return first + "/state.yaml";
  }
  return "/var/lib/abcd/state.yaml";
}

std::vector<std::string> changes_for_next_start(const DaemonConfig& running,
                                                const DaemonConfig& reread) {
  std::vector<std::string> keys;
  const auto note = [&keys](bool changed, const char* key) {
    if (changed) keys.emplace_back(key);
  };
  note(running.state.enabled != reread.state.enabled, "state.enabled");
  note(running.state.file != reread.state.file, "state.file");
  note(running.state.max_age_days != reread.state.max_age_days, "state.max_age_days");
  note(running.state.min_interval != reread.state.min_interval, "state.min_interval_s");
  note(running.state.counters_interval != reread.state.counters_interval,
       "state.counters_interval_s");
  note(running.realtime.priority != reread.realtime.priority, "realtime.priority");
  note(running.realtime.lock_memory != reread.realtime.lock_memory, "realtime.lock_memory");
  return keys;
}

}  // namespace abcd::daemon
