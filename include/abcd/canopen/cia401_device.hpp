// A CiA 401 I/O module as it comes out of its box, from CiA 301 and CiA 401: eight digital
// inputs sent in TPDO1, eight digital outputs received in RPDO1, four 16-bit analog outputs
// received in RPDO2, NMT states with the
// boot-up message, an SDO server over its object dictionary, heartbeat, EMCY, RPDO deadline
// monitoring with the outputs' error values and 0x1029's error behaviour, the heartbeat
// consumer (0x1016) and node guarding with life guarding (0x100C, 0x100D), which apply the
// same error values, and 0x1010/0x1011.
// Like the controller it owns no socket and no clock: it is handed frames and times and
// answers with frames to send and the time it next wants to be woken. It does not know the
// tank: its caller hands it the digital-input byte and reads the outputs it has applied.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "abcd/can/frame.hpp"
#include "abcd/canopen/object_dictionary.hpp"
#include "abcd/canopen/protocol.hpp"
#include "abcd/canopen/sdo_server.hpp"
#include "abcd/core/enum_names.hpp"
#include "abcd/core/types.hpp"
#include "abcd/protocol/objects.hpp"

namespace abcd::canopen {

using protocol::kAnalogOutputs;
using protocol::kCia401DeviceType;
namespace cia401_input = protocol::cia401_input;
namespace cia401_output = protocol::cia401_output;

struct Cia401Options {
  NodeId node_id = 1;
  // 0x1018; vendor 0 is no CiA-assigned vendor, as befits an emulator.
  std::uint32_t vendor_id = 0x00000000;
  std::uint32_t product_code = 0x00000191;
  std::uint32_t revision = 0x00010000;
  std::uint32_t serial = 1;
  std::string device_name = "abcd-plant CiA 401 I/O module";  // 0x1008
  Seconds sdo_timeout = SdoServer::kDefaultTimeout;
  // What it has of CiA 301's supervision, so that it can stand for an older coupler.
  bool rpdo_deadline = true;                     // 0x1400 + i sub 5
  bool heartbeat_producer = true;                // 0x1017
  std::uint8_t heartbeat_consumers = 1;          // entries of 0x1016; 0: no 0x1016
  bool node_guarding = true;                     // 0x100C, 0x100D and answers to 0x700 + n remote
  std::string eds_file_name = "abcd-plant.eds";  // FileName of its EDS
};

// The profiles abcd-plant offers (--profile), each with its EDS in tests/eds/.
enum class Cia401Profile : std::uint8_t {
  kFull,         // every object above
  kNoDeadline,   // no RPDO deadline, but a heartbeat consumer
  kGuardingOnly  // no heartbeat at all: node guarding, and no RPDO deadline
};
inline constexpr std::array<EnumName<Cia401Profile>, 3> kCia401ProfileNames{{
    {Cia401Profile::kFull, "full"},
    {Cia401Profile::kNoDeadline, "no-deadline"},
    {Cia401Profile::kGuardingOnly, "guarding-only"},
}};
constexpr const auto& enum_names(Cia401Profile /*tag*/) {
  return kCia401ProfileNames;
}
[[nodiscard]] Cia401Options with_profile(Cia401Options options, Cia401Profile profile);

class Cia401Device {
 public:
  explicit Cia401Device(Cia401Options options);
  // Its SDO server refers to its dictionary: a copy or a move would leave it the old one.
  Cia401Device(const Cia401Device&) = delete;
  Cia401Device& operator=(const Cia401Device&) = delete;
  Cia401Device(Cia401Device&&) = delete;
  Cia401Device& operator=(Cia401Device&&) = delete;
  ~Cia401Device() = default;

  // Power on, or a reboot (a power blip): every object back to its out-of-the-box value
  // except what 0x1010 stored, the boot-up message, pre-operational. Until the first call
  // the device is unpowered and silent.
  void power_on(Seconds t);
  // Any frame on the bus; the device takes what is addressed to it.
  void on_frame(Seconds t, const can::Frame& frame);
  void on_timer(Seconds t);
  // The physical inputs (0x6000 sub 1), e.g. cia401_input::kLowerSwitch.
  void set_digital_inputs(Seconds t, std::uint8_t inputs);
  [[nodiscard]] Seconds next_wakeup() const;
  // Frames to transmit, in order, since the last call.
  [[nodiscard]] std::vector<can::Frame> take_outgoing();

  [[nodiscard]] bool powered() const { return powered_; }
  [[nodiscard]] NmtState state() const { return state_; }
  // The raw i16 an output stage applies (0x6411 sub channel+1), as RPDO2 carried it or as
  // the error value replaced it.
  [[nodiscard]] std::int16_t analog_output(std::size_t channel) const;
  [[nodiscard]] std::array<std::int16_t, kAnalogOutputs> analog_outputs() const;
  // The byte of digital outputs (0x6200 sub 1) as RPDO1 carried it or the error value (0x6206,
  // 0x6207) replaced it.
  [[nodiscard]] std::uint8_t digital_outputs() const;
  [[nodiscard]] std::uint8_t digital_inputs() const { return inputs_; }
  [[nodiscard]] std::uint8_t error_register() const;
  // Accepted writes of the "save" signature to 0x1010: each one a write to flash.
  [[nodiscard]] std::uint64_t saves() const { return saves_; }
  [[nodiscard]] const ObjectDictionary& dictionary() const { return od_; }
  // Its EDS (CiA 306), written from its dictionary at the defaults (after power_on()): what
  // its vendor ships.
  [[nodiscard]] std::string eds() const;
  [[nodiscard]] NodeId node_id() const { return options_.node_id; }

 private:
  static constexpr std::size_t kRpdos = 2;
  struct Rpdo {
    Seconds deadline = kNever;  // armed by the first RPDO (CiA 301, 7.5.2.35)
    bool timed_out = false;
    bool length_error = false;
    bool length_exceeded = false;
  };
  // A heartbeat consumer entry's or life guarding's watch: armed by the producer's heartbeat
  // or the master's guarding request, elapsed when none came in time.
  struct Watch {
    Seconds deadline = kNever;
    bool lost = false;
  };
  struct Tpdo {
    std::vector<std::uint8_t> last_sent;
    bool pending = false;
    Seconds inhibit_until = -kNever;
    Seconds next_event = kNever;
  };

  void build_communication_objects();
  void build_pdo_objects();
  void build_application_objects();
  void restore_stored(std::uint16_t first, std::uint16_t last);
  void reset_communication();
  void boot(Seconds t);
  void enter(NmtState state);
  void on_nmt(const can::Frame& frame);
  void on_rpdo(std::size_t rpdo, const can::Frame& frame);
  void advance(Seconds t);
  void request_tpdo();
  void send_tpdo();
  void send_heartbeat(NmtState state);
  void raise(bool& active, std::uint16_t code, std::array<std::uint8_t, 5> manufacturer);
  void clear(bool& active);
  void send_emcy(std::uint16_t code, std::array<std::uint8_t, 5> manufacturer);
  void rpdo_deadline_elapsed(std::size_t rpdo);
  // A heartbeat of node `producer` (0x700 + producer), or a remote request of its own.
  void on_heartbeat_frame(const can::Frame& frame);
  void answer_guarding();
  void supervision_elapsed(Watch& watch, std::array<std::uint8_t, 5> detail);
  void apply_error_values();
  // The RPDO deadlines, heartbeat consumer entries and life guarding that ran out by `at`.
  void expire_watches(Seconds at);
  void communication_error();
  void schedule_heartbeat();
  void schedule_event_timer();
  [[nodiscard]] AccessResult check_write(const Entry& entry, std::int64_t value) const;
  [[nodiscard]] AccessResult check_mapping(const Entry& entry, std::int64_t value) const;
  [[nodiscard]] AccessResult check_consumer_entry(const Entry& entry, std::int64_t value) const;
  void written(const Entry& entry);
  [[nodiscard]] std::uint32_t cob_id(std::uint16_t communication_index) const;
  [[nodiscard]] bool pdo_valid(std::uint16_t communication_index) const;
  [[nodiscard]] std::size_t mapped_bytes(std::uint16_t mapping_index) const;
  [[nodiscard]] bool any_error() const;
  [[nodiscard]] bool sends_pdos() const { return state_ == NmtState::kOperational; }

  Cia401Options options_;
  ObjectDictionary od_;
  SdoServer sdo_;
  bool powered_ = false;
  NmtState state_ = NmtState::kBootUp;
  Seconds now_ = 0.0;
  std::uint8_t inputs_ = 0;
  std::array<Rpdo, kRpdos> rpdos_{};
  std::vector<Watch> consumers_;  // one per 0x1016 entry
  Watch life_guard_;
  std::uint8_t guard_toggle_ = 0;
  Tpdo tpdo_;
  Seconds next_heartbeat_ = kNever;
  std::map<std::pair<std::uint16_t, std::uint8_t>, Entry> stored_;
  std::uint64_t saves_ = 0;
  std::vector<can::Frame> outgoing_;
};

}  // namespace abcd::canopen
