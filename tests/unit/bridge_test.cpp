// abcd-bridge's logic: AbcdStatus and AbcdAlarm frames become retained MQTT state and Home
// Assistant discovery; MQTT commands become AbcdCommand frames, only when allowed, and
// whatever else arrives on a command topic is refused with a reason.
#include <gtest/gtest.h>

#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <variant>

#include "abcd/bridge/bridge.hpp"
#include "abcd/can/signal.hpp"
#include "abcd/config/yaml_reader.hpp"
#include "abcd/daemon/frames.hpp"
#include "abcd/daemon/loop_set.hpp"
#include "abcd/protocol/values.hpp"

namespace abcd::bridge {
namespace {

namespace frames = daemon::frames;
using nlohmann::json;

// A tank and a sump (max_output 8), and `section`: the configuration's mqtt or modbus part.
BridgeConfig tank_and_sump(const std::string& section, bool commands) {
  return parse_bridge_config(
      "interface: vcan0\nloops: [{name: tank}, {name: sump, max_output: 8}]\n" + section +
          ", commands: " + (commands ? "true" : "false") + "}\n",
      "test.yaml");
}

BridgeConfig two_loops(bool commands) {
  return tank_and_sump("mqtt: {host: broker, port: 1884", commands);
}

can::Frame status(unsigned loop, daemon::StatusPhase phase, double mu, double output,
                  std::uint8_t faults = 0) {
  can::Frame f;
  f.id = frames::status_phase(loop).id;
  f.extended = true;
  f.length = 8;
  can::encode(frames::status_phase(loop), static_cast<double>(phase), f.data);
  can::encode(frames::status_cycle(loop), 3, f.data);
  can::encode(frames::status_faults(loop), faults, f.data);
  can::encode(frames::status_mu(loop), mu, f.data);
  can::encode(frames::status_delta(loop), 2.163, f.data);
  can::encode(frames::status_output(loop), output, f.data);
  return f;
}

// As an abcd before the float diagnosis sent it: one byte.
can::Frame alarm(unsigned loop, std::uint8_t bits) {
  can::Frame f;
  f.id = frames::alarms(loop).id;
  f.extended = true;
  f.length = 1;
  f.data[0] = bits;
  return f;
}

can::Frame alarm_with_diagnosis(unsigned loop, std::uint8_t alarms, std::uint8_t diagnosis) {
  can::Frame f = alarm(loop, alarms);
  f.length = protocol::kAbcdAlarm.length;
  f.data[1] = diagnosis;
  return f;
}

json state_of(const Bridge& bridge, std::size_t loop) {
  return json::parse(bridge.state_message(loop).payload);
}

TEST(BridgeConfig, ReadsTheLoopsAndTheBrokerAndNamesWhatIsWrong) {
  const BridgeConfig c = two_loops(true);
  ASSERT_EQ(c.loops.size(), 2U);
  EXPECT_EQ(c.loops[1].name, "sump");
  EXPECT_EQ(c.loops[1].max_output, 8.0);
  EXPECT_EQ(c.mqtt.host, "broker");
  EXPECT_EQ(c.mqtt.port, 1884);
  EXPECT_TRUE(c.mqtt.commands);
  const auto error = [](const std::string& text) {
    try {
      (void)parse_bridge_config(text, "bad.yaml");
    } catch (const config::ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_NE(error("loops: [{name: 'a/b'}]").find("loops[0].name"), std::string::npos);
  EXPECT_NE(error("loops: [{name: a}, {name: a}]").find("given twice"), std::string::npos);
  EXPECT_NE(error("loops: []").find("at least one loop"), std::string::npos);
  EXPECT_NE(error("loops: [{name: a}]\nmqtt: {base_topic: 'x/#'}").find("mqtt.base_topic"),
            std::string::npos);
  EXPECT_NE(error("loops: [{name: a}]\nmqtt: {port: 0}").find("mqtt.port"), std::string::npos);
  EXPECT_NE(error("loops: [{name: a}]\nmqtt: {password: x}").find("needs a username"),
            std::string::npos);
  EXPECT_NE(error("loops: [{name: a}]\nmqtt: {colour: red}").find("colour"), std::string::npos);
  EXPECT_NE(error("loops: [{name: bridge}]").find("bridge's own topic"), std::string::npos);
  EXPECT_NE(error("loops: [{name: a}]\nmqtt: {client_id: ''}").find("mqtt.client_id"),
            std::string::npos);
  EXPECT_NE(error("loops: [{name: a}]\nmodbus: {address: scada.local}").find("IPv4"),
            std::string::npos);
}

// The state topic's fault and alarm keys are the protocol's names of the bits, bit by bit.
TEST(Bridge, TheStatesFaultAndAlarmKeysAreTheProtocolsBitNames) {
  Bridge bridge(two_loops(false));
  double t = 1.0;
  for (const protocol::BitName& fault : protocol::kFaultNames) {
    (void)bridge.on_frame(t += 1.0, status(0, daemon::StatusPhase::kConstant, 5, 5, fault.bit));
    const json state = state_of(bridge, 0);
    ASSERT_EQ(state["fault"].size(), protocol::kFaultNames.size());
    for (const protocol::BitName& other : protocol::kFaultNames) {
      EXPECT_EQ(state["fault"][std::string(other.name)], other.bit == fault.bit ? "ON" : "OFF")
          << fault.name << " set, " << other.name << " read";
    }
  }
  for (const protocol::BitName& alarm_bit : protocol::kAlarmNames) {
    (void)bridge.on_frame(t += 1.0, alarm(0, alarm_bit.bit));
    const json state = state_of(bridge, 0);
    ASSERT_EQ(state["alarm"].size(), protocol::kAlarmNames.size());
    for (const protocol::BitName& other : protocol::kAlarmNames) {
      EXPECT_EQ(state["alarm"][std::string(other.name)], other.bit == alarm_bit.bit ? "ON" : "OFF")
          << alarm_bit.name << " set, " << other.name << " read";
    }
  }
}

// The diagnosis keys too, from AbcdAlarm's second byte; a one-byte AbcdAlarm says none.
TEST(Bridge, TheStatesDiagnosisKeysAreTheProtocolsBitNames) {
  Bridge bridge(two_loops(false));
  double t = 1.0;
  (void)bridge.on_frame(t, status(0, daemon::StatusPhase::kConstant, 5, 5, 0));
  for (const protocol::BitName& condition : protocol::kDiagnosisNames) {
    (void)bridge.on_frame(t += 1.0, alarm_with_diagnosis(0, 0, condition.bit));
    const json state = state_of(bridge, 0);
    ASSERT_EQ(state["diagnosis"].size(), protocol::kDiagnosisNames.size());
    for (const protocol::BitName& other : protocol::kDiagnosisNames) {
      EXPECT_EQ(state["diagnosis"][std::string(other.name)],
                other.bit == condition.bit ? "ON" : "OFF")
          << condition.name << " set, " << other.name << " read";
    }
    const auto input = bridge.input_registers(t, bridge.register_count());
    EXPECT_EQ(input.at(registers::base(0) + registers::kDiagnosis), condition.bit);
  }
  (void)bridge.on_frame(t += 1.0, alarm(0, 0));
  EXPECT_EQ(state_of(bridge, 0)["diagnosis"]["backflow"], "OFF");
}

// The drive's keys from AbcdAlarm's third byte, null before abcd said them; Modbus
// register 29; Home Assistant entities for a loop with `drive`.
TEST(Bridge, TheDrivesStateComesFromAbcdAlarmsThirdByte) {
  Bridge bridge(parse_bridge_config(
      "interface: vcan0\nloops: [{name: tank, drive: true}, {name: sump}]\nmqtt: {host: b}\n",
      "test.yaml"));
  double t = 1.0;
  (void)bridge.on_frame(t, status(0, daemon::StatusPhase::kConstant, 5, 5, 0));
  can::Frame before_drive = alarm_with_diagnosis(0, 0, 0);
  before_drive.length = 2;  // as an abcd before the drive sent it
  (void)bridge.on_frame(t, before_drive);
  json state = state_of(bridge, 0);
  ASSERT_EQ(state["drive"].size(), protocol::kDriveNames.size());
  EXPECT_TRUE(state["drive"]["running"].is_null()) << "a two-byte AbcdAlarm says nothing";
  auto input = bridge.input_registers(t, bridge.register_count());
  EXPECT_EQ(input.at(registers::base(0) + registers::kDrive), registers::kNoNode);
  for (const protocol::BitName& named : protocol::kDriveNames) {
    can::Frame f = alarm_with_diagnosis(0, 0, 0);
    f.data[2] = named.bit;
    (void)bridge.on_frame(t += 1.0, f);
    state = state_of(bridge, 0);
    for (const protocol::BitName& other : protocol::kDriveNames) {
      EXPECT_EQ(state["drive"][std::string(other.name)], other.bit == named.bit ? "ON" : "OFF")
          << named.name << " set, " << other.name << " read";
    }
    input = bridge.input_registers(t, bridge.register_count());
    EXPECT_EQ(input.at(registers::base(0) + registers::kDrive), named.bit);
  }
  int tank_entities = 0;
  int sump_entities = 0;
  for (const auto& m : bridge.everything(t)) {
    if (m.topic.find("/drive_") == std::string::npos) continue;
    tank_entities += m.topic.find("abcd_tank") != std::string::npos ? 1 : 0;
    sump_entities += m.topic.find("abcd_sump") != std::string::npos ? 1 : 0;
  }
  EXPECT_EQ(tank_entities, static_cast<int>(protocol::kDriveNames.size()));
  EXPECT_EQ(sump_entities, 0);
}

TEST(Bridge, AStatusFrameBecomesTheLoopsRetainedStateAndOnlyChangesArePublished) {
  Bridge bridge(two_loops(false));
  EXPECT_TRUE(bridge.on_frame(1.0, status(1, daemon::StatusPhase::kConstant, 7.117, 7.117, 0x05)));
  auto changes = bridge.take_changes(1.0);
  ASSERT_EQ(changes.size(), 2U);  // sump online, and its state
  EXPECT_EQ(changes[0].topic, "abcd/sump/availability");
  EXPECT_EQ(changes[0].payload, "online");
  EXPECT_EQ(changes[1].topic, "abcd/sump/state");
  EXPECT_TRUE(changes[1].retain);
  const json state = state_of(bridge, 1);
  EXPECT_EQ(state["phase"], "constant");
  EXPECT_EQ(state["mode"], "auto");
  EXPECT_EQ(state["mu"], 7.117);
  EXPECT_EQ(state["output"], 7.117);
  EXPECT_EQ(state["cycle"], 3);
  EXPECT_EQ(state["fault"]["switch_timeout"], "ON");
  EXPECT_EQ(state["fault"]["sensor"], "OFF");
  EXPECT_EQ(state["fault"]["no_progress"], "ON");
  EXPECT_EQ(state["alarm"]["high_level"], "OFF");  // no AbcdAlarm yet: all off

  // The same status once a second changes nothing.
  EXPECT_FALSE(bridge.on_frame(2.0, status(1, daemon::StatusPhase::kConstant, 7.117, 7.117, 0x05)));
  EXPECT_TRUE(bridge.take_changes(2.0).empty());
  EXPECT_TRUE(bridge.on_frame(2.5, alarm(1, 0x05)));
  changes = bridge.take_changes(2.5);
  ASSERT_EQ(changes.size(), 1U);
  EXPECT_EQ(state_of(bridge, 1)["alarm"]["high_level"], "ON");
  EXPECT_EQ(state_of(bridge, 1)["alarm"]["high_latched"], "ON");
  EXPECT_EQ(state_of(bridge, 1)["alarm"]["low_level"], "OFF");
}

TEST(Bridge, ALoopWhoseStatusStopsGoesUnavailableAndComesBack) {
  Bridge bridge(two_loops(false));
  (void)bridge.on_frame(1.0, status(0, daemon::StatusPhase::kSettling, 5.0, 3.9));
  (void)bridge.take_changes(1.0);
  EXPECT_TRUE(bridge.take_changes(3.9).empty());
  const auto gone = bridge.take_changes(4.1);
  ASSERT_EQ(gone.size(), 1U);
  EXPECT_EQ(gone[0].topic, "abcd/tank/availability");
  EXPECT_EQ(gone[0].payload, "offline");
  (void)bridge.on_frame(9.0, status(0, daemon::StatusPhase::kSettling, 5.0, 3.9));
  const auto back = bridge.take_changes(9.0);
  ASSERT_EQ(back.size(), 1U);
  EXPECT_EQ(back[0].payload, "online");
}

TEST(Bridge, GarbageAndForeignFramesChangeNothing) {
  Bridge bridge(two_loops(false));
  can::Frame short_status = status(0, daemon::StatusPhase::kConstant, 5.0, 5.0);
  short_status.length = 2;
  EXPECT_FALSE(bridge.on_frame(1.0, short_status));
  can::Frame bad_phase = status(0, daemon::StatusPhase::kConstant, 5.0, 5.0);
  bad_phase.data[0] = 0x0F;  // phase 15: no such phase
  EXPECT_FALSE(bridge.on_frame(1.0, bad_phase));
  can::Frame standard = status(0, daemon::StatusPhase::kConstant, 5.0, 5.0);
  standard.extended = false;
  EXPECT_FALSE(bridge.on_frame(1.0, standard));
  can::Frame other = status(5, daemon::StatusPhase::kConstant, 5.0, 5.0);  // loop 5: not ours
  EXPECT_FALSE(bridge.on_frame(1.0, other));
  EXPECT_TRUE(bridge.take_changes(1.0).empty());
  EXPECT_FALSE(bridge.report(0).phase.has_value());
}

can::Frame flows(unsigned loop, std::uint8_t page, std::uint8_t flags, double first,
                 double second) {
  can::Frame f;
  f.id = frames::kFlowsBase + loop;
  f.extended = true;
  f.length = protocol::kAbcdFlows.length;
  const auto [first_field, second_field] = frames::flow_page_fields(page);
  can::encode(frames::flows(loop, protocol::flows::kPage), page, f.payload());
  can::encode(frames::flows(loop, protocol::flows::kFlags), flags, f.payload());
  can::encode(frames::flows(loop, first_field), first, f.payload());
  can::encode(frames::flows(loop, second_field), second, f.payload());
  return f;
}

// AbcdFlows' three pages become the flows topic once the round is complete, and the
// registers; "not known" is null and 65535; without geometry the m³ fields stay null.
TEST(Bridge, AbcdFlowsBecomeTheFlowsTopicAndRegisters) {
  namespace flag = protocol::flow_flag;
  Bridge bridge(two_loops(false));
  (void)bridge.on_frame(1.0, status(1, daemon::StatusPhase::kConstant, 5, 5, 0));
  (void)bridge.take_changes(1.0);
  const auto before = bridge.input_registers(1.0, bridge.register_count());
  for (const std::uint16_t offset : {registers::kExternalFlow, registers::kPumpedVolume,
                                     registers::kTimeToSpill, registers::kTimeToDry}) {
    EXPECT_EQ(before.at(registers::base(1) + offset), 65535) << "before AbcdFlows: " << offset;
  }
  const std::uint8_t known = flag::kEstimated | flag::kCapacityLow;
  (void)bridge.on_frame(1.0, flows(1, frames::flow_page::kRates, known, 12.5, 13.25));
  (void)bridge.on_frame(2.0, flows(1, frames::flow_page::kCapacity, known, 20.0, 0.78));
  const auto flows_topic = [&](Seconds t) -> std::optional<json> {
    for (const auto& m : bridge.take_changes(t)) {
      if (m.topic == "abcd/sump/flows") return json::parse(m.payload);
    }
    return std::nullopt;
  };
  (void)bridge.on_frame(3.0, flows(1, frames::flow_page::kVolume, known, 1234.56,
                                   protocol::flows::kSpecificEnergy.max));
  EXPECT_FALSE(flows_topic(3.0)) << "published before the round's last page";
  (void)bridge.on_frame(
      3.0, flows(1, frames::flow_page::kLimit, known | flag::kTowardSpill, 600.0, 0.25));
  const auto state = flows_topic(3.0);
  ASSERT_TRUE(state);
  EXPECT_DOUBLE_EQ((*state)["external_flow"].get<double>(), 12.5);
  EXPECT_DOUBLE_EQ((*state)["pump_flow"].get<double>(), 13.25);
  EXPECT_DOUBLE_EQ((*state)["pump_capacity"].get<double>(), 20.0);
  EXPECT_DOUBLE_EQ((*state)["capacity_share"].get<double>(), 0.78);
  EXPECT_NEAR((*state)["pumped_volume"].get<double>(), 1234.56, 1e-9);
  EXPECT_TRUE((*state)["specific_energy"].is_null());
  EXPECT_EQ((*state)["capacity_low"], "ON");
  EXPECT_EQ((*state)["capacity_high"], "OFF");
  EXPECT_FALSE(state->contains("band_volumes"));
  EXPECT_DOUBLE_EQ((*state)["time_to_spill_s"].get<double>(), 600.0);
  EXPECT_TRUE((*state)["time_to_dry_s"].is_null());
  EXPECT_DOUBLE_EQ((*state)["beyond_switch_m"].get<double>(), 0.25);
  EXPECT_EQ((*state)["toward_spill"], "ON");
  const auto input = bridge.input_registers(3.0, bridge.register_count());
  const std::size_t b = registers::base(1);
  EXPECT_EQ(input.at(b + registers::kFlowFlags), known | flag::kTowardSpill);
  EXPECT_EQ(input.at(b + registers::kTimeToSpill), 600);
  EXPECT_EQ(input.at(b + registers::kTimeToDry), 65535);
  EXPECT_EQ(input.at(b + registers::kExternalFlow), 125);
  EXPECT_EQ(input.at(b + registers::kPumpFlow), 133);  // 132.5 rounded half away from zero
  EXPECT_EQ(input.at(b + registers::kPumpCapacity), 200);
  EXPECT_EQ(input.at(b + registers::kCapacityShare), 780);
  EXPECT_EQ(input.at(b + registers::kPumpedVolume), 0);
  EXPECT_EQ(input.at(b + registers::kPumpedVolume + 1), 1234);
  EXPECT_EQ(input.at(b + registers::kSpecificEnergy), 65535);
  EXPECT_EQ(input.at(registers::base(0) + registers::kFlowFlags), 0) << "loop 0 sent none";

  // Before a model, without geometry: no flows; the volume in band volumes only.
  const std::uint8_t bands = flag::kBandVolumes | flag::kNoEnergy;
  (void)bridge.on_frame(4.0, flows(1, frames::flow_page::kRates, bands, 0.0, 0.0));
  (void)bridge.on_frame(5.0, flows(1, frames::flow_page::kVolume, bands, 3.5, 0.0));
  (void)bridge.on_frame(
      5.0, flows(1, frames::flow_page::kLimit, bands, protocol::flows::kTimeToLimit.max,
                 protocol::flows::kBeyondSwitch.max));
  const auto in_bands = flows_topic(5.0);
  ASSERT_TRUE(in_bands);
  EXPECT_TRUE((*in_bands)["external_flow"].is_null());
  EXPECT_TRUE((*in_bands)["pumped_volume"].is_null());
  EXPECT_DOUBLE_EQ((*in_bands)["band_volumes"]["pumped_volume"].get<double>(), 3.5);
  EXPECT_TRUE((*in_bands)["band_volumes"]["external_flow"].is_null());
  EXPECT_EQ((*in_bands)["no_energy"], "ON");
  EXPECT_TRUE((*in_bands)["time_to_spill_s"].is_null());
  EXPECT_TRUE((*in_bands)["beyond_switch_m"].is_null());
  // A page this bridge does not know, or a short frame, changes nothing.
  can::Frame later = flows(1, frames::flow_page::kRates, known, 1.0, 1.0);
  later.data[0] = 7;
  EXPECT_FALSE(bridge.on_frame(6.0, later));
  can::Frame short_frame = flows(1, frames::flow_page::kVolume, known, 9.0, 0.0);
  short_frame.length = 2;
  EXPECT_FALSE(bridge.on_frame(6.0, short_frame));
  EXPECT_FALSE(flows_topic(6.0));
}

// A sensor's device class takes only the units Home Assistant lists for it (its sensor
// documentation's table), and a volume meter counts up. Returns the class.
std::string expect_a_unit_of_its_class(const json& c, const std::string& topic) {
  static const std::map<std::string, std::set<std::string>> kUnitsOfClass = {
      {"duration", {"d", "h", "min", "s", "ms"}},
      {"volume_flow_rate",
       {"m³/h", "m³/min", "m³/s", "ft³/min", "L/h", "L/min", "L/s", "gal/min", "mL/s"}},
      {"volume", {"L", "mL", "gal", "fl. oz.", "m³", "ft³", "CCF", "MCF"}}};
  std::string device_class = c["device_class"];
  const auto units = kUnitsOfClass.find(device_class);
  if (units == kUnitsOfClass.end()) {
    ADD_FAILURE() << topic << ": device class " << device_class;
    return device_class;
  }
  EXPECT_TRUE(units->second.contains(c.value("unit_of_measurement", ""))) << topic;
  if (device_class == "volume") {
    EXPECT_EQ(c["state_class"], "total_increasing") << topic;
  }
  return device_class;
}

TEST(Bridge, DiscoveryDescribesEveryEntityWithTheKeysHomeAssistantReads) {
  Bridge bridge(two_loops(true));
  int selects = 0;
  int buttons = 0;
  int numbers = 0;
  int binary_sensors = 0;
  std::map<std::string, int> sensors_by_class;
  for (const auto& m : bridge.everything(0.0)) {
    if (m.topic.rfind("homeassistant/", 0) != 0) continue;
    EXPECT_TRUE(m.retain);
    const json c = json::parse(m.payload);
    const std::string component = m.topic.substr(14, m.topic.find('/', 14) - 14);
    for (const char* key : {"name", "unique_id", "device", "availability"}) {
      EXPECT_TRUE(c.contains(key)) << m.topic << " lacks " << key;
    }
    EXPECT_EQ(c["availability_mode"], "all");
    // Every key one that Home Assistant's MQTT integration documents for the component
    // (its schemas refuse the others).
    static const std::map<std::string, std::set<std::string>> kDocumented = {
        {"sensor",
         {"state_topic", "value_template", "unit_of_measurement", "state_class", "device_class"}},
        {"binary_sensor", {"state_topic", "value_template", "device_class"}},
        {"select", {"state_topic", "value_template", "command_topic", "options"}},
        {"number", {"command_topic", "min", "max", "step", "mode"}},
        {"button", {"command_topic"}}};
    ASSERT_TRUE(kDocumented.contains(component)) << m.topic;
    for (const auto& [key, value] : c.items()) {
      const bool common = key == "name" || key == "unique_id" || key == "default_entity_id" ||
                          key == "device" || key == "availability" || key == "availability_mode";
      EXPECT_TRUE(common || kDocumented.at(component).contains(key)) << m.topic << ": " << key;
    }
    for (const auto& [key, value] : c["device"].items()) {
      EXPECT_TRUE(key == "identifiers" || key == "name" || key == "manufacturer" || key == "model")
          << m.topic << ": device " << key;
    }
    // Home Assistant 2026.4 dropped object_id for default_entity_id, "<component>.<id>".
    EXPECT_FALSE(c.contains("object_id")) << m.topic;
    EXPECT_EQ(c.value("default_entity_id", ""), component + "." + c.value("unique_id", ""));
    EXPECT_EQ(c["availability"][0]["topic"], "abcd/bridge/availability");
    if (component == "sensor" || component == "binary_sensor") {
      EXPECT_TRUE(c.contains("state_topic")) << m.topic;
      EXPECT_TRUE(c.contains("value_template")) << m.topic;
    }
    if (component == "select") {
      ++selects;
      EXPECT_EQ(c["options"], json::array({"auto", "off", "manual"}));
      EXPECT_TRUE(c.contains("command_topic"));
    }
    if (component == "number") {
      ++numbers;
      EXPECT_TRUE(c.contains("command_topic"));
      EXPECT_EQ(c["min"], 0.0);
    }
    if (component == "button") {
      ++buttons;
      EXPECT_TRUE(c.contains("command_topic"));
    }
    if (component == "binary_sensor") {
      ++binary_sensors;
      EXPECT_EQ(c["device_class"], "problem");
    }
    if (component == "sensor" && c.contains("device_class")) {
      ++sensors_by_class[expect_a_unit_of_its_class(c, m.topic)];
    }
  }
  EXPECT_EQ(sensors_by_class["volume_flow_rate"], 2 * 3);
  EXPECT_EQ(sensors_by_class["volume"], 2 * 1);
  EXPECT_EQ(selects, 2);
  EXPECT_EQ(numbers, 2);
  EXPECT_EQ(buttons, 4);
  EXPECT_EQ(binary_sensors, 2 * (8 + 7 + 3 + 5));

  Bridge watching_only(two_loops(false));
  for (const auto& m : watching_only.everything(0.0)) {
    EXPECT_EQ(m.topic.find("/select/"), std::string::npos) << m.topic;
    EXPECT_EQ(m.topic.find("/button/"), std::string::npos) << m.topic;
  }
}

TEST(Bridge, CommandsBecomeAbcdCommandFramesForTheRightLoop) {
  Bridge bridge(two_loops(true));
  const auto frame_of = [&](const std::string& topic, const std::string& payload) {
    auto result = bridge.command(topic, payload);
    EXPECT_TRUE(std::holds_alternative<can::Frame>(result))
        << topic << " " << payload << ": " << std::get<std::string>(result);
    return std::get<can::Frame>(result);
  };
  const can::Frame off = frame_of("abcd/sump/mode/set", "off");
  EXPECT_EQ(off.id, frames::command(1).id);
  EXPECT_TRUE(off.extended);
  EXPECT_EQ(can::decode(frames::command(1), off.payload()), 1.0);
  const can::Frame manual = frame_of("abcd/sump/manual_output/set", "6.5");
  EXPECT_EQ(can::decode(frames::command(1), manual.payload()), 2.0);
  EXPECT_EQ(can::decode(frames::manual_speed(1), manual.payload()), 6.5);
  // Selecting manual again applies the output last set.
  const can::Frame again = frame_of("abcd/sump/mode/set", "manual");
  EXPECT_EQ(can::decode(frames::manual_speed(1), again.payload()), 6.5);
  EXPECT_EQ(can::decode(frames::command(0), frame_of("abcd/tank/relearn/set", "PRESS").payload()),
            3.0);
  EXPECT_EQ(
      can::decode(frames::command(0), frame_of("abcd/tank/clear_fault/set", "PRESS").payload()),
      4.0);
  EXPECT_EQ(can::decode(frames::command(0), frame_of("abcd/tank/mode/set", "auto").payload()), 0.0);
}

TEST(Bridge, WhatIsNotAValidCommandIsRefusedWithAReason) {
  Bridge bridge(two_loops(true));
  const auto refusal = [&](const std::string& topic, const std::string& payload) {
    auto result = bridge.command(topic, payload);
    return std::holds_alternative<std::string>(result) ? std::get<std::string>(result)
                                                       : std::string("sent");
  };
  EXPECT_NE(refusal("abcd/sump/mode/set", "turbo").find("not auto, off or manual"),
            std::string::npos);
  EXPECT_NE(refusal("abcd/sump/manual_output/set", "9").find("[0, 8"), std::string::npos);
  EXPECT_NE(refusal("abcd/sump/manual_output/set", "-1").find("not a number"), std::string::npos);
  EXPECT_NE(refusal("abcd/sump/manual_output/set", "nan").find("not a number"), std::string::npos);
  EXPECT_NE(refusal("abcd/sump/manual_output/set", "5V").find("not a number"), std::string::npos);
  EXPECT_NE(refusal("abcd/pit/mode/set", "off").find("no loop named 'pit'"), std::string::npos);
  EXPECT_NE(refusal("abcd/sump/speed/set", "1").find("no command 'speed'"), std::string::npos);
  EXPECT_NE(refusal("abcd/sump/mode/set", std::string(4096, 'a')).find("4096 bytes"),
            std::string::npos);
  EXPECT_NE(refusal("abcd/sump/mode/set", std::string("o\0f", 3)).find("not printable"),
            std::string::npos);
  EXPECT_NE(refusal("elsewhere/sump/mode/set", "off").find("not a command topic"),
            std::string::npos);

  Bridge watching_only(two_loops(false));
  const auto result = watching_only.command("abcd/sump/mode/set", "off");
  ASSERT_TRUE(std::holds_alternative<std::string>(result));
  EXPECT_NE(std::get<std::string>(result).find("commands are off"), std::string::npos);
}

BridgeConfig with_modbus(bool commands) {
  return tank_and_sump("modbus: {port: 1502", commands);
}

TEST(BridgeModbus, TheInputRegistersHoldEachLoopsStateAndAWatchdogThatCounts) {
  const BridgeConfig config = with_modbus(false);
  EXPECT_TRUE(config.modbus.enabled);
  EXPECT_EQ(config.modbus.address, "127.0.0.1");  // localhost unless configured
  Bridge bridge(config);
  (void)bridge.take_changes(100.0);
  (void)bridge.on_frame(101.0, status(1, daemon::StatusPhase::kManual, 7.117, 6.5, 0x04));
  (void)bridge.on_frame(101.0, alarm(1, 0x30));
  const auto r = bridge.input_registers(103.4, bridge.register_count());
  ASSERT_EQ(r.size(), 16U + 2 * 32U);
  EXPECT_EQ(registers::base(0), 16);  // loop 0 where it always was
  EXPECT_EQ(registers::base(1), 48);
  EXPECT_EQ(r[registers::kWatchdog], 3);
  EXPECT_EQ(r[registers::kLoops], 2);
  EXPECT_EQ(r[registers::base(0) + registers::kAvailable], 0);  // the tank said nothing
  const std::size_t sump = registers::base(1);
  EXPECT_EQ(r[sump + registers::kAvailable], 1);
  EXPECT_EQ(r[sump + registers::kPhase], static_cast<std::uint16_t>(daemon::StatusPhase::kManual));
  EXPECT_EQ(r[sump + registers::kFaults], 0x04);
  EXPECT_EQ(r[sump + registers::kAlarms], 0x30);
  EXPECT_EQ(r[sump + registers::kMu], 7117);
  EXPECT_EQ(r[sump + registers::kOutput], 6500);
  EXPECT_EQ(r[sump + registers::kMode], 2);
  EXPECT_EQ(r[sump + registers::kNodeState], registers::kNoNode);  // no node configured
  EXPECT_EQ(bridge.input_registers(104.4, 1)[0], 4);
}

TEST(BridgeModbus, AWriteToACommandRegisterIsAFrameAndEverythingElseIsRefused) {
  Bridge bridge(with_modbus(true));
  const std::uint16_t sump = registers::base(1);
  EXPECT_TRUE(std::holds_alternative<std::monostate>(
      bridge.holding_write(sump + registers::kManualOutput, 5250)));
  const auto manual = bridge.holding_write(sump + registers::kCommand, 2);
  ASSERT_TRUE(std::holds_alternative<can::Frame>(manual));
  const can::Frame& frame = std::get<can::Frame>(manual);
  EXPECT_EQ(frame.id, frames::command(1).id);
  EXPECT_EQ(can::decode(frames::command(1), frame.payload()), 2.0);
  EXPECT_EQ(can::decode(frames::manual_speed(1), frame.payload()), 5.25);
  // Each refusal with the reason and the exception code the client gets.
  const auto refused = [&](Bridge& b, std::uint16_t address, std::uint16_t value,
                           WriteRefusal code) {
    EXPECT_TRUE(b.refuses_write(address, value).has_value()) << address << " " << value;
    auto result = b.holding_write(address, value);
    if (!std::holds_alternative<RefusedWrite>(result)) return std::string("accepted");
    EXPECT_EQ(std::get<RefusedWrite>(result).code, code) << address << " " << value;
    return std::get<RefusedWrite>(result).reason;
  };
  const auto value = WriteRefusal::kIllegalValue;
  const auto address = WriteRefusal::kIllegalAddress;
  EXPECT_NE(refused(bridge, sump + registers::kCommand, 9, value).find("not 0-4"),
            std::string::npos);
  EXPECT_NE(refused(bridge, sump + registers::kManualOutput, 9000, value).find("max_output"),
            std::string::npos);
  EXPECT_NE(refused(bridge, 3, 1, address).find("no loop's"), std::string::npos);
  EXPECT_NE(refused(bridge, registers::base(2), 1, address).find("no loop's"), std::string::npos);
  EXPECT_NE(refused(bridge, sump + 5, 1, address).find("not a command register"),
            std::string::npos);
  EXPECT_NE(refused(bridge, sump + registers::kNodeState, 1, address).find("not a command"),
            std::string::npos);
  EXPECT_FALSE(bridge.refuses_write(sump + registers::kCommand, 4).has_value());
  Bridge read_only(with_modbus(false));
  EXPECT_NE(refused(read_only, sump + registers::kCommand, 1, WriteRefusal::kIllegalFunction)
                .find("commands are off"),
            std::string::npos);
}

can::Frame heartbeat(unsigned node, std::uint8_t state) {
  can::Frame f;
  f.id = 0x700 + node;
  f.length = 1;
  f.data[0] = state;
  return f;
}

TEST(Bridge, TheNodesHeartbeatIsItsNmtStateAndSilenceIsSaid) {
  Bridge bridge(
      parse_bridge_config("interface: vcan0\nloops: [{name: tank, node_id: 5}, {name: sump}]\n"
                          "modbus: {port: 1502}\n",
                          "test.yaml"));
  EXPECT_EQ(bridge.config().loops[0].node_id, 5);
  EXPECT_FALSE(bridge.config().loops[1].node_id.has_value());
  (void)bridge.take_changes(0.0);
  EXPECT_EQ(state_of(bridge, 0)["node"], "silent");
  EXPECT_TRUE(state_of(bridge, 1)["node"].is_null());
  EXPECT_TRUE(bridge.on_frame(1.0, heartbeat(5, 0x7F)));
  EXPECT_EQ(state_of(bridge, 0)["node"], "pre-operational");
  EXPECT_FALSE(bridge.on_frame(1.1, heartbeat(5, 0x7F)));  // the same state: nothing new
  EXPECT_TRUE(bridge.on_frame(1.2, heartbeat(5, 0x05)));
  EXPECT_EQ(state_of(bridge, 0)["node"], "operational");
  // Another node's, one that is no NMT state, an empty one: nothing.
  EXPECT_FALSE(bridge.on_frame(1.3, heartbeat(6, 0x04)));
  EXPECT_FALSE(bridge.on_frame(1.3, heartbeat(5, 0x42)));
  can::Frame empty = heartbeat(5, 0x04);
  empty.length = 0;
  EXPECT_FALSE(bridge.on_frame(1.3, empty));
  EXPECT_EQ(state_of(bridge, 0)["node"], "operational");
  auto changes = bridge.take_changes(1.4);
  ASSERT_EQ(changes.size(), 1U);
  EXPECT_EQ(json::parse(changes[0].payload)["node"], "operational");
  EXPECT_EQ(bridge.input_registers(
                2.0, bridge.register_count())[registers::base(0) + registers::kNodeState],
            5);
  // No heartbeat for longer than status_timeout (3 s): silent, in MQTT and in Modbus.
  EXPECT_TRUE(bridge.take_changes(4.0).empty());
  changes = bridge.take_changes(4.3);
  ASSERT_EQ(changes.size(), 1U);
  EXPECT_EQ(json::parse(changes[0].payload)["node"], "silent");
  EXPECT_EQ(bridge.input_registers(
                4.3, bridge.register_count())[registers::base(0) + registers::kNodeState],
            registers::kNoNode);
  EXPECT_TRUE(bridge.on_frame(5.0, heartbeat(5, 0x00)));  // it rebooted
  EXPECT_EQ(state_of(bridge, 0)["node"], "boot-up");
  // Home Assistant: a node-state sensor for the loop with a node only.
  int node_sensors = 0;
  for (const auto& m : bridge.everything(5.0)) {
    if (m.topic.find("/node/config") != std::string::npos) {
      ++node_sensors;
      EXPECT_NE(m.topic.find("abcd_tank"), std::string::npos) << m.topic;
    }
  }
  EXPECT_EQ(node_sensors, 1);
  // Two loops on one module: both see its state.
  Bridge shared(
      parse_bridge_config("loops: [{name: a, node_id: 5}, {name: b, node_id: 5}]\n", "test.yaml"));
  EXPECT_TRUE(shared.on_frame(1.0, heartbeat(5, 0x05)));
  EXPECT_EQ(state_of(shared, 0)["node"], "operational");
  EXPECT_EQ(state_of(shared, 1)["node"], "operational");
  EXPECT_THROW((void)parse_bridge_config("loops: [{name: a, node_id: 128}]\n", "test.yaml"),
               config::ConfigError);
}

TEST(Bridge, TheControlFloatsComeFromTheNodesTpdo1ToMqttAndModbus) {
  Bridge bridge(parse_bridge_config(
      "interface: vcan0\nloops: [{name: pit, node_id: 5}, {name: tank}]\n", "test.yaml"));
  (void)bridge.take_changes(0.0);
  EXPECT_TRUE(state_of(bridge, 0)["float"]["lower"].is_null());  // not heard yet
  const std::size_t pit = registers::base(0);
  EXPECT_EQ(bridge.input_registers(0.5, bridge.register_count())[pit + registers::kFloats],
            registers::kNoNode);
  can::Frame tpdo1;
  tpdo1.id = 0x185;
  tpdo1.length = 1;
  tpdo1.data[0] = 0x05;  // lower wet, upper dry, the high alarm float wet
  EXPECT_TRUE(bridge.on_frame(1.0, tpdo1));
  EXPECT_TRUE(state_of(bridge, 0)["float"]["lower"].is_null());  // its heartbeat not yet
  EXPECT_TRUE(bridge.on_frame(1.0, heartbeat(5, 0x05)));
  EXPECT_FALSE(bridge.on_frame(1.1, tpdo1));  // the same floats: nothing new
  EXPECT_EQ(state_of(bridge, 0)["float"]["lower"], "ON");
  EXPECT_EQ(state_of(bridge, 0)["float"]["upper"], "OFF");
  EXPECT_EQ(bridge.input_registers(1.2, bridge.register_count())[pit + registers::kFloats], 1);
  tpdo1.data[0] = 0x03;
  EXPECT_TRUE(bridge.on_frame(1.3, tpdo1));
  EXPECT_EQ(state_of(bridge, 0)["float"]["upper"], "ON");
  EXPECT_EQ(bridge.input_registers(1.4, bridge.register_count())[pit + registers::kFloats], 3);
  tpdo1.id = 0x186;  // another node's
  tpdo1.data[0] = 0x00;
  EXPECT_FALSE(bridge.on_frame(1.5, tpdo1));
  EXPECT_TRUE(state_of(bridge, 1)["float"]["lower"].is_null());  // no node: never known
  // Home Assistant: two moisture sensors for the loop with a node, none for the other.
  int floats = 0;
  for (const auto& m : bridge.everything(2.0)) {
    if (m.topic.find("/float_") == std::string::npos) continue;
    ++floats;
    EXPECT_NE(m.topic.find("abcd_pit"), std::string::npos) << m.topic;
    EXPECT_EQ(json::parse(m.payload)["device_class"], "moisture");
  }
  EXPECT_EQ(floats, 2);
  // The module falls silent: its floats are not known any more.
  (void)bridge.take_changes(2.0);
  (void)bridge.take_changes(10.0);
  EXPECT_TRUE(state_of(bridge, 0)["float"]["lower"].is_null());
  EXPECT_EQ(bridge.input_registers(10.0, bridge.register_count())[pit + registers::kFloats],
            registers::kNoNode);
}

TEST(Bridge, DiscoveryOfEntitiesNoLongerConfiguredIsRetired) {
  Bridge before(two_loops(true));
  std::string list;
  for (const auto& m : before.everything(0.0)) {
    if (m.topic == before.discovery_list_topic()) list = m.payload;
  }
  ASSERT_FALSE(list.empty());
  EXPECT_TRUE(before.retire_stale_discovery(list).empty());  // the same configuration
  // Commands turned off: the select, the number and the buttons of both loops go.
  Bridge after(two_loops(false));
  const auto retired = after.retire_stale_discovery(list);
  EXPECT_EQ(retired.size(), 2U * 4U);
  for (const auto& m : retired) {
    EXPECT_TRUE(m.retain);
    EXPECT_TRUE(m.payload.empty()) << m.topic;
    EXPECT_TRUE(m.topic.find("/select/") != std::string::npos ||
                m.topic.find("/number/") != std::string::npos ||
                m.topic.find("/button/") != std::string::npos)
        << m.topic;
  }
  // A list that is not one, or names topics that are not an abcd device's: nothing cleared.
  EXPECT_TRUE(after.retire_stale_discovery("not json").empty());
  EXPECT_TRUE(after.retire_stale_discovery(R"({"a": 1})").empty());
  EXPECT_TRUE(after
                  .retire_stale_discovery(R"(["homeassistant/sensor/other/x/config", 7,
      "abcd/tank/state", "homeassistant/sensor/abcd_#/x/config"])")
                  .empty());
}

// AbcdCommand: loop `loop` to manual at `volts`.
can::Frame manual_command(unsigned loop, double volts) {
  can::Frame manual;
  manual.id = frames::command(loop).id;
  manual.extended = true;
  manual.length = 3;
  can::encode(frames::command(loop), static_cast<double>(daemon::Command::kManual), manual.data);
  can::encode(frames::manual_speed(loop), volts, manual.data);
  return manual;
}

// The daemon's frames through the bridge every 100 ms for `steps` steps, `command` at the
// tenth: what the bridge published on abcd/sump/counters.
std::vector<json> sump_counters(daemon::LoopSet& service, Bridge& bridge, const can::Frame& command,
                                int steps) {
  std::vector<json> published;
  for (int step = 0; step <= steps; ++step) {
    const Seconds t = 0.1 * step;
    if (step == 10) service.on_frame(t, command);
    service.on_tick(t);
    for (const can::Frame& f : service.outgoing()) (void)bridge.on_frame(t, f);
    service.clear_outgoing();
    for (const auto& m : bridge.take_changes(t)) {
      if (m.topic == "abcd/sump/counters") published.push_back(json::parse(m.payload));
    }
  }
  return published;
}

// The daemon's AbcdCounters pages, as LoopSet sends them, decoded by the bridge.
TEST(Bridge, TheDaemonsRunCountersArriveInTheCountersTopicOncePerRound) {
  daemon::LoopSet service(daemon::parse_daemon_config(
      "interface: can0\nloops:\n  - {name: tank, node_id: 1}\n  - {name: sump, node_id: 2}\n",
      "abcd.yaml"));
  Bridge bridge(two_loops(false));
  service.start(0.0);
  const can::Frame manual = manual_command(1, 5.0);  // half of the sump's 10
  const std::vector<json> published = sump_counters(service, bridge, manual, 600);
  // 60 s of AbcdStatus at 1 Hz, one page each, 15 pages a round.
  ASSERT_GE(published.size(), 3U);
  ASSERT_LE(published.size(), 4U);
  const json& c = published.back();
  const daemon::RunCounters& counted = service.loop(1).counters();
  EXPECT_EQ(c["pump_starts"], 1);
  // Each page as it was when sent, at most a round (15 s) before, in whole seconds.
  const double run_s = 3600.0 * c["pump_run_h"].get<double>();
  EXPECT_LE(run_s, counted.pump_run);
  EXPECT_GE(run_s, counted.pump_run - 16.0);
  EXPECT_NEAR(3600.0 * c["full_speed_equivalent_h"].get<double>(), run_s / 8.0, 2.0);
  double phases_s = 0.0;
  for (const auto& [phase, hours] : c["time_in_phase_h"].items())
    phases_s += 3600.0 * hours.get<double>();
  EXPECT_NEAR(phases_s, 60.0, 16.0);
  EXPECT_TRUE(c["learned_s_ago"].is_null());  // nothing learned in manual mode
  EXPECT_TRUE(state_of(bridge, 1)["T"].is_null());
  const auto r = bridge.input_registers(60.0, bridge.register_count());
  const std::size_t sump = registers::base(1);
  EXPECT_EQ(r[sump + registers::kPumpStarts + 1], 1);
  EXPECT_EQ(r[sump + registers::kTimeConstant], 65535);
}

// A station's pumps each have a page of AbcdCounters: the bridge gives them in the counters
// topic, in the station's order, with the duty and the fault.
TEST(Bridge, AStationsPumpsArriveInTheCountersTopicWithTheirDutyAndFault) {
  daemon::LoopSet service(daemon::parse_daemon_config(
      "interface: can0\nloops:\n  - {name: tank, node_id: 1}\n  - {name: sump, node_id: 2, "
      "station: {pumps: [{name: P1}, {name: P2}]}}\n",
      "abcd.yaml"));
  Bridge bridge(two_loops(false));
  service.start(0.0);
  const can::Frame manual = manual_command(1, 5.0);
  const std::vector<json> published = sump_counters(service, bridge, manual, 800);
  // 19 pages a round: the station's two energy pages and two pump pages after the phases.
  ASSERT_GE(published.size(), 3U);
  const json& pumps = published.back()["pumps"];
  ASSERT_EQ(pumps.size(), 2U) << published.back().dump();
  EXPECT_EQ(pumps[0]["duty"], true);
  EXPECT_EQ(pumps[1]["duty"], false);
  EXPECT_EQ(pumps[0]["starts"], 1);  // manual 5 V runs the duty pump alone
  EXPECT_EQ(pumps[1]["starts"], 0);
  EXPECT_EQ(pumps[0]["faulted"], false);
  const double run_s = 3600.0 * pumps[0]["run_h"].get<double>();
  const control::PumpRecord& p1 = service.loop(1).station()->pumps()[0];
  EXPECT_LE(run_s, p1.run_time);
  EXPECT_GE(run_s, p1.run_time - 20.0);  // sent at most a round (19 s) before the end
  EXPECT_GT(run_s, 40.0);
  EXPECT_EQ(pumps[1]["run_h"], 0.0);
  // Its energy estimate: at 5 V of 0..10 V a second counts 0.5³, for P1 alone.
  const double full_speed_s = 3600.0 * pumps[0]["full_speed_equivalent_h"].get<double>();
  EXPECT_NEAR(p1.full_speed_equivalent, 0.125 * p1.run_time, 1e-6 * p1.run_time);
  EXPECT_LE(full_speed_s, p1.full_speed_equivalent);
  EXPECT_GE(full_speed_s, p1.full_speed_equivalent - 0.125 * 20.0);
  EXPECT_EQ(pumps[1]["full_speed_equivalent_h"], 0.0);
}

// With the station's pump names in its configuration, the bridge gives each pump Home
// Assistant entities that read the counters topic's `pumps`, and Modbus a block of its own.
TEST(Bridge, AStationsPumpsHaveEntitiesAndRegistersOfTheirOwn) {
  daemon::LoopSet service(daemon::parse_daemon_config(
      "interface: can0\nloops:\n  - {name: tank, node_id: 1}\n  - {name: sump, node_id: 2, "
      "station: {pumps: [{name: P1}, {name: P2}]}}\n",
      "abcd.yaml"));
  Bridge bridge(
      parse_bridge_config("interface: vcan0\nloops: [{name: tank}, {name: sump, pumps: [P1, P2]}]\n"
                          "mqtt: {host: broker}\nmodbus: {port: 1502}\n",
                          "test.yaml"));
  service.start(0.0);
  const std::vector<json> published = sump_counters(service, bridge, manual_command(1, 5.0), 800);
  ASSERT_FALSE(published.empty());
  const json& counters = published.back();

  std::set<std::string> keys;
  for (const auto& m : bridge.everything(80.0)) {
    if (m.topic.rfind("homeassistant/", 0) != 0) continue;
    const json c = json::parse(m.payload);
    const std::string id = c["unique_id"];
    if (id.rfind("abcd_sump_pump_P", 0) != 0) continue;  // not the loop's pump_run_h
    keys.insert(id.substr(15));
    EXPECT_EQ(c["state_topic"], "abcd/sump/counters") << id;
    // The template's path into the counters topic exists there.
    const std::string tmpl = c["value_template"];
    const std::size_t at = tmpl.find("pumps[");
    ASSERT_NE(at, std::string::npos) << tmpl;
    const auto pump = static_cast<std::size_t>(tmpl[at + 6] - '0');
    const std::size_t field_at = tmpl.find(']', at) + 2;
    const std::string field = tmpl.substr(field_at, tmpl.find_first_of(" }", field_at) - field_at);
    EXPECT_TRUE(counters["pumps"].at(pump).contains(field)) << tmpl;
    EXPECT_NE(id.find(pump == 0 ? "P1" : "P2"), std::string::npos) << id;
  }
  EXPECT_EQ(keys,
            (std::set<std::string>{"P1_run_h", "P1_starts", "P1_duty", "P1_assist", "P1_faulted",
                                   "P1_full_speed_equivalent_h", "P2_run_h", "P2_starts", "P2_duty",
                                   "P2_assist", "P2_faulted", "P2_full_speed_equivalent_h"}));

  ASSERT_EQ(bridge.register_count(), registers::station_base(2));
  const auto r = bridge.input_registers(80.0, bridge.register_count());
  const std::size_t p1 = registers::station_base(1);
  const std::size_t p2 = p1 + registers::kPerPump;
  EXPECT_EQ(r[p1 + registers::kPumpState], 1);  // on duty
  EXPECT_EQ(r[p2 + registers::kPumpState], 0);
  EXPECT_EQ(r[p1 + registers::kPumpStartsOfPump], 0);
  EXPECT_EQ(r[p1 + registers::kPumpStartsOfPump + 1], 1);
  const double minutes = 3600.0 * counters["pumps"][0]["run_h"].get<double>() / 60.0;
  EXPECT_EQ(r[p1 + registers::kPumpRunMinutesOfPump + 1], static_cast<std::uint16_t>(minutes));
  EXPECT_EQ(r[p1 + registers::kPumpFullSpeedHoursOfPump], 0);  // seconds so far
  EXPECT_EQ(r[p2 + registers::kPumpFullSpeedHoursOfPump], 0);
  // The tank has no station: its block reads nothing, and the third and fourth pump of the
  // sump's read "not yet" like a pump whose page has not arrived.
  EXPECT_EQ(r[registers::station_base(0) + registers::kPumpState], 0);
  EXPECT_EQ(r[p1 + std::size_t{2} * registers::kPerPump + registers::kPumpState], 0);
  // The station's registers take no command.
  EXPECT_TRUE(std::holds_alternative<RefusedWrite>(
      bridge.holding_write(static_cast<std::uint16_t>(p1), 0)));
}

TEST(BridgeConfig, AStationsPumpsAreTwoToFourNamesEachOnce) {
  for (const char* pumps : {"[P1]", "[P1, P2, P3, P4, P5]", "[P1, P1]", "[P1, 'a b']", "P1"}) {
    EXPECT_THROW(
        (void)parse_bridge_config(std::string("interface: vcan0\nloops: [{name: sump, pumps: ") +
                                      pumps + "}]\nmqtt: {host: broker}\n",
                                  "test.yaml"),
        config::ConfigError)
        << pumps;
  }
  const BridgeConfig four = parse_bridge_config(
      "interface: vcan0\nloops: [{name: sump, pumps: [a, b, c, d]}]\nmqtt: {host: broker}\n",
      "test.yaml");
  EXPECT_EQ(four.loops[0].pumps.size(), 4U);
}

}  // namespace
}  // namespace abcd::bridge
