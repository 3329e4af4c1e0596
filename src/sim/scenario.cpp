#include "abcd/sim/scenario.hpp"

#include <algorithm>
#include <stdexcept>

#include "abcd/config/controller_params.hpp"
#include "abcd/config/yaml_reader.hpp"

namespace abcd::sim {
namespace {

using config::Range;
using config::YamlMap;

plant::SwitchPoint read_switch(YamlMap map) {
  plant::SwitchPoint point;
  point.setpoint = map.number("w", {});
  point.hysteresis = map.number_or("h", 0.0, Range::non_negative());
  map.finish();
  return point;
}

double read_dead_input(YamlMap& map, const ActuatorRange& actuator) {
  const double dead_input =
      map.number_or("dead_input", actuator.min, {actuator.min, actuator.max, false});
  if (!(dead_input < actuator.max)) throw map.error("dead_input", "must be below actuator.max");
  return dead_input;
}

PlantSpec read_plant(YamlMap map, const ActuatorRange& actuator, Duty duty) {
  PlantSpec spec;
  spec.model = map.enum_or("model", PlantModel::kFirstOrder);
  spec.duty = duty;
  spec.initial_level = map.number("y0", {});
  if (spec.model == PlantModel::kFirstOrder) {
    spec.time_constant = map.number("T", Range::positive());
    spec.gain = map.number("k", Range::positive());
    spec.offset = map.number_or("z", 0.0, {});
    spec.dead_input = map.number_or("dead_input", 0.0, {0.0, actuator.max, false});
  } else if (duty == Duty::kEmpty) {
    spec.sump.inflow = map.number("inflow", Range::non_negative());
    spec.sump.max_outflow = map.number("max_outflow", Range::positive());
    spec.sump.dead_input = read_dead_input(map, actuator);
    spec.sump.max_input = actuator.max;
    spec.sump.floor_level = map.number_or("floor_level", 0.0, {});
  } else {
    spec.tank.outlet_level = map.number_or("outlet_level", 0.0, {});
    spec.tank.outflow_coefficient = map.number("outflow_coefficient", Range::positive());
    spec.tank.max_inflow = map.number("max_inflow", Range::positive());
    spec.tank.dead_input = read_dead_input(map, actuator);
    spec.tank.max_input = actuator.max;
  }
  map.finish();
  return spec;
}

// The control switches and, in pairs, the alarm floats outside them.
void read_switches(YamlMap switches, Scenario& s) {
  s.lower = read_switch(switches.map("lower"));
  s.upper = read_switch(switches.map("upper"));
  if (!(s.lower.on_level() < s.upper.off_level())) {
    throw switches.error("upper",
                         "the hysteresis zones overlap: lower.w + lower.h must lie "
                         "below upper.w - upper.h");
  }
  if (switches.has("high") != switches.has("low")) {
    throw switches.error(switches.has("high") ? "high" : "low",
                         "alarm floats come in pairs: give both high and low, or neither");
  }
  if (switches.has("high")) {
    s.high_alarm = read_switch(switches.map("high"));
    s.low_alarm = read_switch(switches.map("low"));
    if (!(s.upper.on_level() < s.high_alarm->off_level())) {
      throw switches.error("high", "must lie above the upper switch, zones apart");
    }
    if (!(s.low_alarm->on_level() < s.lower.off_level())) {
      throw switches.error("low", "must lie below the lower switch, zones apart");
    }
  }
  switches.finish();
}

// An event's fault injections (docs/configuration.md, the events keys).
void read_faults(YamlMap& event, ScheduledChange& change) {
  if (event.has("stuck")) change.stuck = event.enum_or("stuck", SwitchName::kLower);
  if (event.has("freed")) change.freed = event.enum_or("freed", SwitchName::kLower);
  if (event.has("chatter")) {
    YamlMap chatter = event.map("chatter");
    ChatterFault fault;
    fault.which = chatter.enum_or("switch", fault.which);
    fault.period_s = chatter.number_or("period_s", fault.period_s, {0.001, 60.0, false});
    fault.for_s = chatter.number_or("for_s", fault.for_s, Range::positive());
    chatter.finish();
    change.chatter = fault;
  }
  if (event.has("pump_fault")) change.pump_fault = event.string("pump_fault");
  if (event.has("pump_repaired")) change.pump_repaired = event.string("pump_repaired");
  if (event.has("backflow")) {
    YamlMap backflow = event.map("backflow");
    BackflowFault fault;
    fault.level = backflow.number("level", Range::non_negative());
    fault.after_s = backflow.number_or("after_s", fault.after_s, Range::non_negative());
    backflow.finish();
    change.backflow = fault;
  }
}

StationSpec read_station(YamlMap map, const ActuatorRange& actuator) {
  StationSpec spec;
  for (YamlMap pump : map.sequence_of_maps("pumps")) {
    // What the integrator configured, which the plant's truth need not be.
    spec.params.pumps.push_back(config::read_station_pump(pump, actuator));
    plant::StationPump p;
    p.name = spec.params.pumps.back().name;
    p.capacity = pump.number_or("capacity", 1.0, Range::positive());
    p.dead_input = pump.number_or("dead_input", 0.0, {0.0, actuator.max, false});
    if (!(p.dead_input < actuator.max)) {
      throw pump.error("dead_input", "must be below actuator.max");
    }
    pump.finish();
    spec.pumps.push_back(std::move(p));
  }
  spec.params = config::read_station_rules(map, std::move(spec.params));
  config::validate_station(spec.params, map);
  map.finish();
  return spec;
}

// A pump fault names a pump of the station.
void check_pump_events(const YamlMap& event, const ScheduledChange& change,
                       const std::optional<StationSpec>& station) {
  for (const auto& [key, name] : {std::pair{"pump_fault", change.pump_fault},
                                  std::pair{"pump_repaired", change.pump_repaired}}) {
    if (name.empty()) continue;
    if (!station) throw event.error(key, "needs a station (the station key)");
    if (!station->index_of(name))
      throw event.error(key, "no pump of the station is called " + name);
  }
}

// The plant, and a station of pumps on it: the pumps' own dead inputs replace the plant's.
void read_plant_and_station(YamlMap& root, Duty duty, Scenario& s) {
  YamlMap plant = root.map("plant");
  const bool plant_dead_input = plant.has("dead_input");
  s.plant = read_plant(plant, s.actuator, duty);
  if (!root.has("station")) return;
  if (plant_dead_input) {
    throw plant.error("dead_input", "a station's pumps each have their own dead_input");
  }
  if (s.high_alarm) throw root.error("station", "a station with alarm floats is not simulated yet");
  s.plant.dead_input = s.plant.sump.dead_input = s.plant.tank.dead_input = 0.0;
  s.station = read_station(root.map("station"), s.actuator);
}

// One of `events`, its parameters checked on a copy of the plant.
ScheduledChange read_event(YamlMap& event, const plant::Plant& probe, const Scenario& s) {
  ScheduledChange change;
  change.t = event.number("t", {0.0, s.duration});
  for (const auto name : probe.parameter_names()) {
    if (const auto value = event.optional_number(name, {})) {
      if (s.station && name == "max_outflow") {
        throw event.error(name, "a station's pumps change by NAME.capacity");
      }
      try {
        probe.clone()->set_parameter(name, *value);
      } catch (const std::invalid_argument& e) {
        throw event.error(name, e.what());
      }
      change.parameters.emplace_back(std::string(name), *value);
    }
  }
  if (event.has("restart")) change.restart = event.enum_or("restart", Restart::kWarm);
  read_faults(event, change);
  check_pump_events(event, change, s.station);
  event.finish();
  if (change.parameters.empty() && !change.restart && !change.injects_fault()) {
    throw event.error_here(
        "an event must change at least one of the plant's parameters, restart the "
        "controller or inject a fault");
  }
  return change;
}

}  // namespace

std::optional<std::size_t> StationSpec::index_of(const std::string& pump) const {
  for (std::size_t i = 0; i < pumps.size(); ++i) {
    if (pumps[i].name == pump) return i;
  }
  return std::nullopt;
}

std::unique_ptr<plant::Plant> Scenario::make_plant() const {
  if (!station) return plant.make();
  // The pumps together move more than one at full speed: the base's law, linear from 0,
  // extends past max_input with the same slope.
  PlantSpec base = plant;
  double stretch = 0.0;
  for (const plant::StationPump& pump : station->pumps) {
    stretch += pump.capacity * actuator.max / (actuator.max - pump.dead_input);
  }
  stretch = std::max(stretch, 1.0);
  base.sump.max_input *= stretch;
  base.sump.max_outflow *= stretch;
  return std::make_unique<plant::StationPlant>(base.make(), station->pumps, actuator.max);
}

std::unique_ptr<plant::Plant> PlantSpec::make() const {
  if (model == PlantModel::kTank && duty == Duty::kEmpty) {
    return std::make_unique<plant::SumpPlant>(sump, initial_level);
  }
  if (model == PlantModel::kTank) return std::make_unique<plant::TankPlant>(tank, initial_level);
  return std::make_unique<plant::FirstOrderPlant>(time_constant, gain, offset, initial_level, duty,
                                                  dead_input);
}

std::optional<plant::FloatSwitches> Scenario::make_alarm_floats() const {
  if (!low_alarm || !high_alarm) return std::nullopt;
  return plant::FloatSwitches(*low_alarm, *high_alarm);
}

Scenario parse_scenario(const std::string& text, const std::string& source) {
  YamlMap root(config::parse_yaml(text, source), source, "");
  Scenario s;
  s.source = source;
  s.name = root.string("name");
  s.duration = root.number("duration", {0.0, 1e8, true});
  const Duty duty = root.enum_or("duty", Duty::kFill);

  YamlMap actuator = root.map("actuator");
  s.actuator = config::read_actuator_range(actuator, std::nullopt);
  actuator.finish();

  read_switches(root.map("switches"), s);

  read_plant_and_station(root, duty, s);
  const auto probe = s.make_plant();
  for (YamlMap event : root.sequence_of_maps("events")) {
    s.events.push_back(read_event(event, *probe, s));
  }
  std::stable_sort(s.events.begin(), s.events.end(),
                   [](const ScheduledChange& a, const ScheduledChange& b) { return a.t < b.t; });

  YamlMap noise = root.map_or_empty("noise");
  s.noise.level_std = noise.number_or("level_std", 0.0, Range::non_negative());
  s.noise.bounce = noise.number_or("bounce_s", 0.0, Range::between(0.0, 10.0));
  s.noise.seed = static_cast<std::uint64_t>(noise.integer_or("seed", 1, 0, 1L << 62));
  noise.finish();

  YamlMap power = root.map_or_empty("power");
  s.power.idle_W = power.number_or("idle_W", s.power.idle_W, Range::non_negative());
  s.power.rated_W = power.number_or("rated_W", s.power.rated_W, Range::positive());
  s.power.exponent = power.number_or("exponent", s.power.exponent, Range::between(1.0, 5.0));
  s.power.max_input = s.actuator.max;
  power.finish();

  YamlMap pi = root.map_or_empty("pi");
  s.pi.tau_c_factor = pi.number_or("tau_c_factor", s.pi.tau_c_factor, {0.01, 100.0, false});
  s.pi.sample_time = pi.number_or("sample_time", s.pi.sample_time, {0.001, 60.0, false});
  pi.finish();

  YamlMap controller = root.map_or_empty("controller");
  s.controller = config::read_adaptive_params(controller, s.actuator);
  root.finish();
  return s;
}

Scenario load_scenario(const std::string& path) {
  return parse_scenario(config::read_text_file(path), path);
}

}  // namespace abcd::sim
