#include "abcd/canopen/configuration.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <utility>

#include "text.hpp"

namespace abcd::canopen {
namespace {

std::vector<std::uint8_t> little_endian(std::uint32_t value, std::size_t bytes) {
  std::vector<std::uint8_t> out(bytes);
  for (std::size_t i = 0; i < bytes; ++i) out[i] = static_cast<std::uint8_t>(value >> (8U * i));
  return out;
}

// A time as the u16 milliseconds of a PDO timer or of 0x1017.
std::uint16_t milliseconds(Seconds value, const char* what, bool zero_allowed) {
  const double ms = std::round(value * 1000.0);
  if (!(ms >= (zero_allowed ? 0.0 : 1.0) && ms <= 65535.0)) {
    throw std::invalid_argument(std::string(what) + " must be " + (zero_allowed ? "0" : "0.001") +
                                " to 65.535 s");
  }
  return static_cast<std::uint16_t>(ms);
}

std::uint16_t pdo_parameter(std::uint16_t base, unsigned number, const char* what) {
  if (number < 1 || number > 512) throw std::invalid_argument(std::string(what) + " not in 1..512");
  return static_cast<std::uint16_t>(base + number - 1);
}

}  // namespace

ObjectWrite ObjectWrite::u8(std::uint16_t index, std::uint8_t subindex, std::uint8_t value,
                            std::string name) {
  return {index, subindex, ObjectType::kUnsigned8, little_endian(value, 1), std::move(name)};
}

ObjectWrite ObjectWrite::u16(std::uint16_t index, std::uint8_t subindex, std::uint16_t value,
                             std::string name) {
  return {index, subindex, ObjectType::kUnsigned16, little_endian(value, 2), std::move(name)};
}

ObjectWrite ObjectWrite::u32(std::uint16_t index, std::uint8_t subindex, std::uint32_t value,
                             std::string name) {
  return {index, subindex, ObjectType::kUnsigned32, little_endian(value, 4), std::move(name)};
}

ObjectWrite ObjectWrite::i16(std::uint16_t index, std::uint8_t subindex, std::int16_t value,
                             std::string name) {
  return {index, subindex, ObjectType::kInteger16,
          little_endian(static_cast<std::uint16_t>(value), 2), std::move(name)};
}

ObjectWrite ObjectWrite::i32(std::uint16_t index, std::uint8_t subindex, std::int32_t value,
                             std::string name) {
  return {index, subindex, ObjectType::kInteger32,
          little_endian(static_cast<std::uint32_t>(value), 4), std::move(name)};
}

ObjectWrite ObjectWrite::of_unsigned(ObjectType type, std::uint16_t index, std::uint8_t subindex,
                                     std::uint32_t value, std::string name) {
  const auto fits = [&](std::uint32_t top) {
    if (value > top) {
      throw std::invalid_argument(text::object(index, subindex) + " = " + std::to_string(value) +
                                  " does not fit its " + std::string(enum_name(type)));
    }
  };
  switch (type) {
    case ObjectType::kUnsigned8:
      fits(0xFF);
      return u8(index, subindex, static_cast<std::uint8_t>(value), std::move(name));
    case ObjectType::kUnsigned16:
      fits(0xFFFF);
      return u16(index, subindex, static_cast<std::uint16_t>(value), std::move(name));
    case ObjectType::kUnsigned32:
      return u32(index, subindex, value, std::move(name));
    default:
      throw std::invalid_argument(text::object(index, subindex) + " is " +
                                  std::string(enum_name(type)) + ", not an unsigned integer");
  }
}

std::optional<std::int64_t> ObjectWrite::number() const {
  std::size_t expected = 0;
  switch (type) {
    case ObjectType::kUnsigned8:
      expected = 1;
      break;
    case ObjectType::kUnsigned16:
    case ObjectType::kInteger16:
      expected = 2;
      break;
    case ObjectType::kUnsigned32:
    case ObjectType::kInteger32:
      expected = 4;
      break;
    case ObjectType::kBytes:
      return std::nullopt;
  }
  if (value.size() != expected) return std::nullopt;
  std::uint32_t raw = 0;
  for (std::size_t i = 0; i < expected; ++i)
    raw |= static_cast<std::uint32_t>(value[i]) << (8U * i);
  if (type == ObjectType::kInteger32) return static_cast<std::int32_t>(raw);
  if (type == ObjectType::kInteger16) return static_cast<std::int16_t>(raw);
  return raw;
}

std::string ObjectWrite::describe() const {
  std::string out = text::object(index, subindex) + " = ";
  if (const std::optional<std::int64_t> n = number()) {
    out += std::to_string(*n);
  } else {
    out += text::bytes(value);
  }
  out += " (";
  out += enum_name(type);
  out += ")";
  if (!name.empty()) out += ": " + name;
  return out;
}

ObjectWrite analog_error_value(std::uint8_t channel, std::int32_t value,
                               const Cia401Objects& objects) {
  std::string name = "analog output " + std::to_string(channel) + " error value";
  if (objects.error_value_16bit && objects.error_value_unsigned) {
    const auto clamped = static_cast<std::uint16_t>(std::clamp(value, 0, 65535));
    return ObjectWrite::u16(object::kAnalogOutputErrorValue, channel, clamped, std::move(name));
  }
  if (objects.error_value_16bit) {
    const auto clamped = static_cast<std::int16_t>(std::clamp(value, -32768, 32767));
    return ObjectWrite::i16(object::kAnalogOutputErrorValue, channel, clamped, std::move(name));
  }
  return ObjectWrite::i32(object::kAnalogOutputErrorValue, channel, value, std::move(name));
}

namespace {

void pdo_writes(const Cia401Setup& setup, std::vector<ObjectWrite>& list) {
  const std::uint16_t tpdo = pdo_parameter(object::kTpdoCommunication, setup.tpdo, "TPDO number");
  const std::uint16_t rpdo = pdo_parameter(object::kRpdoCommunication, setup.rpdo, "RPDO number");
  const std::string tpdo_name = "TPDO" + std::to_string(setup.tpdo);
  const std::string rpdo_name = "RPDO" + std::to_string(setup.rpdo);
  list.push_back(ObjectWrite::u8(tpdo, object::kPdoTransmissionType,
                                 object::kTransmissionEventDriven,
                                 tpdo_name + " transmission type: on change and event timer"));
  if (setup.objects.tpdo_event_timer) {
    list.push_back(ObjectWrite::u16(tpdo, object::kPdoEventTimer,
                                    milliseconds(setup.switch_cycle, "switch cycle", false),
                                    tpdo_name + " event timer, ms"));
  }
  if (setup.objects.rpdo_deadline) {
    list.push_back(ObjectWrite::u16(rpdo, object::kPdoEventTimer,
                                    milliseconds(setup.rpdo_deadline, "RPDO deadline", true),
                                    rpdo_name + " deadline (event timer), ms"));
  }
}

void fault_writes(const Cia401Setup& setup, std::vector<ObjectWrite>& list) {
  if (setup.communication_error && setup.objects.error_behaviour) {
    if (*setup.communication_error > object::kErrorToStopped) {
      throw std::invalid_argument(text::hex(object::kErrorBehaviour, 4) +
                                  " communication error behaviour not in 0.." +
                                  std::to_string(object::kErrorToStopped));
    }
    list.push_back(ObjectWrite::u8(object::kErrorBehaviour, 1, *setup.communication_error,
                                   "NMT state on a communication error (0 pre-operational, "
                                   "1 no change, 2 stopped)"));
  }
  for (const AnalogOutputFault& fault : setup.analog_faults) {
    if (fault.channel < 1 || fault.channel > 254) {
      throw std::invalid_argument("analog output channel not in 1..254");
    }
    const std::string channel = "analog output " + std::to_string(fault.channel);
    if (setup.objects.error_mode) {
      list.push_back(ObjectWrite::u8(object::kAnalogOutputErrorMode, fault.channel, 1,
                                     channel + " error mode: take the error value"));
    }
    if (setup.objects.error_value) {
      list.push_back(analog_error_value(fault.channel, fault.value, setup.objects));
    }
  }
}

// After the error values, so that the node has them before its watch can run out.
void supervision_writes(const Cia401Setup& setup, std::vector<ObjectWrite>& list) {
  const Cia401Objects& o = setup.objects;
  if (setup.master_heartbeat && o.heartbeat_consumer_entries > 0) {
    const MasterHeartbeat& master = *setup.master_heartbeat;
    const std::uint16_t ms = milliseconds(master.consumer_time, "heartbeat consumer time", false);
    list.push_back(ObjectWrite::of_unsigned(
        o.heartbeat_consumer_type, object::kConsumerHeartbeat, object::kFirstConsumerEntry,
        object::consumer_heartbeat_entry(master.node, ms),
        "consumer heartbeat: node " + std::to_string(master.node) + " (abcd) within " +
            std::to_string(ms) + " ms"));
  }
  if (setup.guarding && o.node_guarding && !node_heartbeat_used(setup)) {
    const NodeGuarding& guarding = *setup.guarding;
    if (guarding.life_time_factor == 0)
      throw std::invalid_argument("life time factor must be 1 to 255");
    list.push_back(ObjectWrite::of_unsigned(o.guard_time_type, object::kGuardTime, 0,
                                            milliseconds(guarding.guard_time, "guard time", false),
                                            "guard time, ms"));
    list.push_back(ObjectWrite::of_unsigned(o.life_time_factor_type, object::kLifeTimeFactor, 0,
                                            guarding.life_time_factor, "life time factor"));
  }
}

}  // namespace

bool node_heartbeat_used(const Cia401Setup& setup) {
  return setup.objects.heartbeat_producer && setup.heartbeat && *setup.heartbeat > 0.0;
}

std::vector<ObjectWrite> cia401_configuration(const Cia401Setup& setup) {
  std::vector<ObjectWrite> list;
  pdo_writes(setup, list);
  fault_writes(setup, list);
  if (setup.heartbeat && setup.objects.heartbeat_producer) {
    list.push_back(ObjectWrite::u16(object::kProducerHeartbeat, 0,
                                    milliseconds(*setup.heartbeat, "heartbeat", true),
                                    "producer heartbeat time, ms"));
  }
  supervision_writes(setup, list);
  list.insert(list.end(), setup.extra.begin(), setup.extra.end());
  if (setup.store && setup.objects.store) {
    list.push_back(ObjectWrite::u32(object::kStoreParameters, 1, object::kSaveSignature,
                                    "store all parameters (\"save\")"));
  }
  return list;
}

}  // namespace abcd::canopen
