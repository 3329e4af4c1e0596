#include "abcd/can/layout.hpp"

#include <stdexcept>
#include <string>

namespace abcd::can::layout {

Signal signal(const protocol::Message& message, const protocol::Field& field, unsigned offset) {
  Signal s;
  s.name = std::string(field.name);
  s.id = message.base + offset;
  s.extended = message.extended;
  s.start_bit = field.start_bit;
  s.length = field.length;
  s.factor = field.factor;
  s.min = 0.0;
  s.max = field.max;
  return s;
}

void validate_node_id(unsigned node_id) {
  if (node_id < protocol::kFirstNodeId || node_id > protocol::kLastNodeId) {
    throw std::invalid_argument("node_id " + std::to_string(node_id) + " is not in 1..127");
  }
}

namespace {

Signal node_signal(const protocol::Message& message, const protocol::Field& field,
                   unsigned node_id) {
  validate_node_id(node_id);
  return signal(message, field, node_id);
}

}  // namespace

Signal lower_switch(unsigned node_id) {
  return node_signal(protocol::kLevelSwitches, protocol::level_switches::kLowerSwitch, node_id);
}

Signal upper_switch(unsigned node_id) {
  return node_signal(protocol::kLevelSwitches, protocol::level_switches::kUpperSwitch, node_id);
}

Signal high_alarm(unsigned node_id) {
  return node_signal(protocol::kLevelSwitches, protocol::level_switches::kHighAlarm, node_id);
}

Signal low_alarm(unsigned node_id) {
  return node_signal(protocol::kLevelSwitches, protocol::level_switches::kLowAlarm, node_id);
}

Signal pump_setpoint(unsigned node_id) {
  return node_signal(protocol::kPumpSetpoint, protocol::pump_setpoint::kSetpoint, node_id);
}

Signal plant_level(unsigned node_id) {
  return node_signal(protocol::kPlantLevel, protocol::plant_level::kLevel, node_id);
}

Signal plant_fault(unsigned node_id) {
  return node_signal(protocol::kPlantCommand, protocol::plant_command::kFault, node_id);
}

Signal plant_fault_duration(unsigned node_id) {
  return node_signal(protocol::kPlantCommand, protocol::plant_command::kDurationS, node_id);
}

}  // namespace abcd::can::layout
