// A closed-loop experiment: plant, switches, actuator, disturbances, noise and power, as
// read from a scenario YAML file (docs/configuration.md, "Scenarios"). abcd-sim and
// abcd-plant read the same files.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "abcd/control/adaptive_controller.hpp"
#include "abcd/control/pump_station.hpp"
#include "abcd/core/enum_names.hpp"
#include "abcd/plant/plant.hpp"
#include "abcd/plant/power.hpp"
#include "abcd/plant/station.hpp"
#include "abcd/plant/switches.hpp"

namespace abcd::sim {

enum class PlantModel : std::uint8_t { kFirstOrder, kTank };

inline constexpr std::array<EnumName<PlantModel>, 2> kPlantModelNames{{
    {PlantModel::kFirstOrder, "first-order"},
    {PlantModel::kTank, "tank"},
}};
constexpr const auto& enum_names(PlantModel /*tag*/) {
  return kPlantModelNames;
}

// With Duty::kEmpty the first-order plant is the emptying one and the tank is a sump
// (plant::SumpPlant): an inflow, and a pump that takes the liquid out.
struct PlantSpec {
  PlantModel model = PlantModel::kFirstOrder;
  Duty duty = Duty::kFill;
  Seconds time_constant = 54.0;
  double gain = 8.09;
  double offset = 192.05;
  double dead_input = 0.0;  // first order: the pump moves nothing at or below it
  plant::TankParams tank;
  plant::SumpParams sump;
  double initial_level = 0.0;

  [[nodiscard]] std::unique_ptr<plant::Plant> make() const;
  friend bool operator==(const PlantSpec&, const PlantSpec&) = default;
};

// The controller restarting, as the daemon does after a crash or a reboot: warm from what
// its state file holds (the model learned so far), or cold, from nothing.
enum class Restart : std::uint8_t { kWarm, kCold };

inline constexpr std::array<EnumName<Restart>, 2> kRestartNames{{
    {Restart::kWarm, "warm"},
    {Restart::kCold, "cold"},
}};
constexpr const auto& enum_names(Restart /*tag*/) {
  return kRestartNames;
}

// A control switch, as the fault injections name it.
enum class SwitchName : std::uint8_t { kLower, kUpper };

inline constexpr std::array<EnumName<SwitchName>, 2> kSwitchNameNames{{
    {SwitchName::kLower, "lower"},
    {SwitchName::kUpper, "upper"},
}};
constexpr const auto& enum_names(SwitchName /*tag*/) {
  return kSwitchNameNames;
}
// The plant::FloatSwitches index of a switch.
[[nodiscard]] constexpr int switch_index(SwitchName name) {
  return name == SwitchName::kLower ? plant::FloatSwitches::kLower : plant::FloatSwitches::kUpper;
}

// Waves at a float: its report flips every period_s for for_s.
struct ChatterFault {
  SwitchName which = SwitchName::kUpper;
  Seconds period_s = 0.2;
  Seconds for_s = 30.0;
  friend bool operator==(const ChatterFault&, const ChatterFault&) = default;
};

// A check valve that lets the column run back: after_s after every stop of the pump, the
// level moves back by `level` (down for a pump that fills, up for one that empties). A level
// of 0 is the valve repaired.
struct BackflowFault {
  double level = 0.0;
  Seconds after_s = 1.0;
  friend bool operator==(const BackflowFault&, const BackflowFault&) = default;
};

// At time t, set the named plant parameters, restart the controller and/or inject a fault.
struct ScheduledChange {
  Seconds t = 0.0;
  std::vector<std::pair<std::string, double>> parameters;
  std::optional<Restart> restart = std::nullopt;
  std::optional<SwitchName> stuck = std::nullopt;  // from t on it reports what it reports at t
  std::optional<SwitchName> freed = std::nullopt;  // a stuck switch reports the level again
  std::optional<ChatterFault> chatter = std::nullopt;
  std::optional<BackflowFault> backflow = std::nullopt;
  // A station's pump trips (it moves nothing, and its fault input tells the station), or is
  // repaired and its fault cleared (the pump's name; empty: none).
  std::string pump_fault{};
  std::string pump_repaired{};
  [[nodiscard]] bool injects_fault() const {
    return stuck || freed || chatter || backflow || !pump_fault.empty() || !pump_repaired.empty();
  }
  friend bool operator==(const ScheduledChange&, const ScheduledChange&) = default;
};

struct PiSpec {
  double tau_c_factor = 0.5;
  Seconds sample_time = 0.1;
  friend bool operator==(const PiSpec&, const PiSpec&) = default;
};

// Several pumps on the plant (plant::StationPlant) and the station logic that runs them
// (control::PumpStation). The plant's own pump law is the reference the capacities scale.
struct StationSpec {
  std::vector<plant::StationPump> pumps;
  control::StationParams params;
  [[nodiscard]] std::optional<std::size_t> index_of(const std::string& pump) const;
  friend bool operator==(const StationSpec&, const StationSpec&) = default;
};

struct Scenario {
  std::string name;
  std::string source;
  Seconds duration = 3000.0;
  ActuatorRange actuator;
  plant::SwitchPoint lower;
  plant::SwitchPoint upper;
  // The alarm floats, below the lower and above the upper switch: both or neither. abcd-plant
  // reports them (CiA 401 inputs 3 and 4); abcd-sim runs the adaptive controller inside the
  // daemon's loop when they are given, with each float's default output.
  std::optional<plant::SwitchPoint> low_alarm;
  std::optional<plant::SwitchPoint> high_alarm;
  PlantSpec plant;
  std::vector<ScheduledChange> events;  // sorted by time
  plant::SwitchNoise noise;
  plant::PowerModel power;
  control::AdaptiveParams controller;
  PiSpec pi;
  std::optional<StationSpec> station;

  // The plant, with the station's pumps when there is one.
  [[nodiscard]] std::unique_ptr<plant::Plant> make_plant() const;
  [[nodiscard]] plant::FloatSwitches make_switches() const { return {lower, upper, noise}; }
  // The alarm floats as a pair of switches (low, high), if the scenario has them.
  [[nodiscard]] std::optional<plant::FloatSwitches> make_alarm_floats() const;
  [[nodiscard]] Duty duty() const { return plant.duty; }
  [[nodiscard]] double band_low() const { return lower.off_level(); }
  [[nodiscard]] double band_high() const { return upper.on_level(); }
  friend bool operator==(const Scenario&, const Scenario&) = default;
};

// Throws config::ConfigError naming the source, the line and the key.
[[nodiscard]] Scenario parse_scenario(const std::string& text, const std::string& source);
[[nodiscard]] Scenario load_scenario(const std::string& path);

}  // namespace abcd::sim
