#include "abcd/can/layout.hpp"

#include <stdexcept>
#include <string>
#include <utility>

namespace abcd::can::layout {
namespace {

Signal make(std::string name, std::uint32_t id, bool extended, unsigned start, unsigned length,
            double factor, double min, double max) {
  Signal s;
  s.name = std::move(name);
  s.id = id;
  s.extended = extended;
  s.start_bit = start;
  s.length = length;
  s.factor = factor;
  s.min = min;
  s.max = max;
  return s;
}

}  // namespace

void validate_node_id(unsigned node_id) {
  if (node_id < 1 || node_id > 127) {
    throw std::invalid_argument("node_id " + std::to_string(node_id) + " is not in 1..127");
  }
}

namespace {

// Digital input `bit` + 1 of the node's TPDO1, one bit.
Signal digital_input(std::string name, unsigned node_id, unsigned bit) {
  validate_node_id(node_id);
  return make(std::move(name), kTpdo1Base + node_id, false, bit, 1, 1.0, 0.0, 1.0);
}

}  // namespace

Signal lower_switch(unsigned node_id) {
  return digital_input("LowerSwitch", node_id, 0);
}

Signal upper_switch(unsigned node_id) {
  return digital_input("UpperSwitch", node_id, 1);
}

Signal high_alarm(unsigned node_id) {
  return digital_input("HighAlarm", node_id, 2);
}

Signal low_alarm(unsigned node_id) {
  return digital_input("LowAlarm", node_id, 3);
}

Signal pump_setpoint(unsigned node_id) {
  validate_node_id(node_id);
  return make("PumpSetpoint", kRpdo2Base + node_id, false, 0, 16, 0.001, 0.0, 65.535);
}

Signal plant_level(unsigned node_id) {
  validate_node_id(node_id);
  return make("Level", kPlantLevelBase + node_id, true, 0, 32, 0.001, 0.0, 4294967.295);
}

Signal plant_fault(unsigned node_id) {
  validate_node_id(node_id);
  return make("Fault", kPlantCommandBase + node_id, true, 0, 8, 1.0, 0.0,
              static_cast<double>(PlantFault::kPumpDry));
}

Signal plant_fault_duration(unsigned node_id) {
  validate_node_id(node_id);
  return make("DurationS", kPlantCommandBase + node_id, true, 8, 16, 1.0, 0.0, 65535.0);
}

}  // namespace abcd::can::layout
