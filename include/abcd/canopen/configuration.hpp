// What the NMT master writes into a node at every boot: a list of SDO downloads, and the
// list that one of abcd's loops implies for a CiA 401 I/O module (TPDO1 repeating the
// switches, the deadline of the RPDO with the pump's output, the reaction to a
// communication error, the analog output's fault value, the heartbeat).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "abcd/core/enum_names.hpp"
#include "abcd/core/types.hpp"
#include "abcd/protocol/frames.hpp"
#include "abcd/protocol/identifiers.hpp"
#include "abcd/protocol/objects.hpp"

namespace abcd::canopen {

enum class ObjectType : std::uint8_t {
  kUnsigned8,
  kUnsigned16,
  kUnsigned32,
  kInteger16,
  kInteger32,
  kBytes
};

inline constexpr std::array<EnumName<ObjectType>, 6> kObjectTypeNames{{
    {ObjectType::kUnsigned8, "u8"},
    {ObjectType::kUnsigned16, "u16"},
    {ObjectType::kUnsigned32, "u32"},
    {ObjectType::kInteger16, "i16"},
    {ObjectType::kInteger32, "i32"},
    {ObjectType::kBytes, "bytes"},
}};
constexpr const auto& enum_names(ObjectType /*tag*/) {
  return kObjectTypeNames;
}

// One SDO download of the configuration: the value as it goes on the wire (little endian).
struct ObjectWrite {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  ObjectType type = ObjectType::kBytes;
  std::vector<std::uint8_t> value;
  std::string name;  // what the object is, for --check-config and for a refusal

  [[nodiscard]] static ObjectWrite u8(std::uint16_t index, std::uint8_t subindex,
                                      std::uint8_t value, std::string name);
  [[nodiscard]] static ObjectWrite u16(std::uint16_t index, std::uint8_t subindex,
                                       std::uint16_t value, std::string name);
  [[nodiscard]] static ObjectWrite u32(std::uint16_t index, std::uint8_t subindex,
                                       std::uint32_t value, std::string name);
  [[nodiscard]] static ObjectWrite i16(std::uint16_t index, std::uint8_t subindex,
                                       std::int16_t value, std::string name);
  [[nodiscard]] static ObjectWrite i32(std::uint16_t index, std::uint8_t subindex,
                                       std::int32_t value, std::string name);
  // An unsigned value in the width `type` gives (u8, u16 or u32, as a module's EDS says);
  // std::invalid_argument when the type is another or cannot hold the value.
  [[nodiscard]] static ObjectWrite of_unsigned(ObjectType type, std::uint16_t index,
                                               std::uint8_t subindex, std::uint32_t value,
                                               std::string name);
  // The value read back as its type, for a number (nullopt for kBytes or a wrong length).
  [[nodiscard]] std::optional<std::int64_t> number() const;
  // "0x1800 sub 5 = 100 (u16): TPDO1 event timer, ms"
  [[nodiscard]] std::string describe() const;
  friend bool operator==(const ObjectWrite&, const ObjectWrite&) = default;
};

// One analog output's behaviour when the node detects an error (CiA 401 0x6443/0x6444).
struct AnalogOutputFault {
  std::uint8_t channel = 1;  // 1-based: the sub-index of 0x6411, 0x6443 and 0x6444
  std::int32_t value = 0;    // in the output's raw units (0x6411's integer16 scale)
};

// The few numbers a loop's configuration gives; a zero or negative time is rejected
// (std::invalid_argument) except where a member says otherwise.
// Which of the objects cia401_configuration() writes a module has: all of them on the
// textbook module; a module's EDS says for another (eds.hpp).
struct Cia401Objects {
  bool tpdo_event_timer = true;       // 0x1800 + tpdo - 1, sub 5
  bool rpdo_deadline = true;          // 0x1400 + rpdo - 1, sub 5
  bool error_behaviour = true;        // 0x1029 sub 1
  bool error_mode = true;             // 0x6443
  bool error_value = true;            // 0x6444
  bool error_value_16bit = false;     // 0x6444 is 16 bits wide, not CiA 401's INTEGER32
  bool error_value_unsigned = false;  // and an UNSIGNED16
  bool heartbeat_producer = true;     // 0x1017
  // 0x1016's entries (0: no heartbeat consumer) and their type as the EDS gives it.
  std::uint8_t heartbeat_consumer_entries = 1;
  ObjectType heartbeat_consumer_type = ObjectType::kUnsigned32;
  bool node_guarding = true;  // 0x100C guard time and 0x100D life time factor, of these types
  ObjectType guard_time_type = ObjectType::kUnsigned16;
  ObjectType life_time_factor_type = ObjectType::kUnsigned8;
  bool store = true;  // 0x1010 sub 1
  friend bool operator==(const Cia401Objects&, const Cia401Objects&) = default;
};

// abcd's own heartbeat as the node's heartbeat consumer watches it (0x1016 sub 1): when it
// stops for consumer_time, the node raises EMCY 0x8130, applies its error values and 0x1029.
struct MasterHeartbeat {
  std::uint8_t node = protocol::kDefaultMasterNodeId;
  Seconds consumer_time = 1.0;
  friend bool operator==(const MasterHeartbeat&, const MasterHeartbeat&) = default;
};

// Node guarding (0x100C, 0x100D): the master asks every guard_time; the node's life
// guarding reacts like its heartbeat consumer after guard_time * life_time_factor without.
struct NodeGuarding {
  Seconds guard_time = 0.1;
  std::uint8_t life_time_factor = 3;
  friend bool operator==(const NodeGuarding&, const NodeGuarding&) = default;
};

struct Cia401Setup {
  unsigned tpdo = 1;  // the TPDO with the switches: 0x1800 + tpdo - 1
  unsigned rpdo = 2;  // the RPDO with the analog outputs: 0x1400 + rpdo - 1
  // TPDO event timer: the switches repeat at this interval as well as on change.
  Seconds switch_cycle = protocol::cycle_seconds(protocol::kLevelSwitches);
  // RPDO deadline monitoring: the node raises EMCY 0x8250 when no RPDO came for this long.
  // 0 turns the monitoring off.
  Seconds rpdo_deadline = 0.5;
  // 0x1029 sub 1, the NMT state the node falls to on a communication error: 0 = pre-
  // operational, 1 = no change, 2 = stopped; nullopt leaves it as it is.
  std::optional<std::uint8_t> communication_error = 0x00;
  std::vector<AnalogOutputFault> analog_faults;
  Cia401Objects objects;  // what is written of the above
  // The producer heartbeat time (0x1017); nullopt leaves it as it is, 0 turns it off.
  std::optional<Seconds> heartbeat;
  // Written where the node has 0x1016; nullopt: abcd produces no heartbeat.
  std::optional<MasterHeartbeat> master_heartbeat;
  // Written where the node has 0x100C and 0x100D and no heartbeat of its own is in use
  // (none in `objects`, or `heartbeat` 0); nullopt: no guarding.
  std::optional<NodeGuarding> guarding;
  std::vector<ObjectWrite> extra;  // the loop configuration's own writes, after the above
  // Sends "save" to 0x1010 sub 1 last. Off by default: every save wears the node's flash.
  bool store = false;
};

[[nodiscard]] std::vector<ObjectWrite> cia401_configuration(const Cia401Setup& setup);
// Whether the node's own heartbeat is in use: what decides between heartbeat and guarding.
[[nodiscard]] bool node_heartbeat_used(const Cia401Setup& setup);
// The write of one analog output's error value (0x6444 sub `channel`), raw units, as an
// INTEGER32 (CiA 401) or as the 16-bit type a module's EDS gives it (`objects`), clamped to
// that type's range.
[[nodiscard]] ObjectWrite analog_error_value(std::uint8_t channel, std::int32_t value,
                                             const Cia401Objects& objects = {});

// The CiA 301 and 401 objects, by name.
namespace object = protocol::object;

}  // namespace abcd::canopen
