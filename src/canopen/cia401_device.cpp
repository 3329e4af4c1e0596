#include "abcd/canopen/cia401_device.hpp"

#include "abcd/canopen/eds.hpp"

#include <algorithm>
#include <limits>

namespace abcd::canopen {

namespace {

using enum DataType;
using enum Access;
namespace object = protocol::object;

constexpr Seconds kInhibitUnit = 100e-6;  // 0x1800 sub 3 counts 100 µs
constexpr Seconds kMillisecond = 1e-3;

struct Range {
  std::uint16_t first;
  std::uint16_t last;
};
constexpr Range kCommunicationArea{object::kCommunicationAreaFirst, object::kCommunicationAreaLast};
constexpr Range kApplicationArea{object::kApplicationAreaFirst, object::kApplicationAreaLast};

constexpr std::uint32_t mapping(std::uint16_t index, std::uint8_t subindex, std::uint8_t bits) {
  return (static_cast<std::uint32_t>(index) << 16U) | (static_cast<std::uint32_t>(subindex) << 8U) |
         bits;
}

bool is_pdo_communication(std::uint16_t index) {
  return (index >= object::kRpdoCommunication && index < object::kRpdoCommunication + 2) ||
         index == object::kTpdoCommunication;
}
bool is_pdo_mapping(std::uint16_t index) {
  return (index >= object::kRpdoMapping && index < object::kRpdoMapping + 2) ||
         index == object::kTpdoMapping;
}

Range store_range(std::uint8_t subindex) {
  switch (subindex) {
    case object::kStoreCommunication:
      return kCommunicationArea;
    case object::kStoreApplication:
      return kApplicationArea;
    default:
      return {kCommunicationArea.first, kApplicationArea.last};
  }
}

}  // namespace

Cia401Options with_profile(Cia401Options options, Cia401Profile profile) {
  switch (profile) {
    case Cia401Profile::kFull:
      break;
    case Cia401Profile::kNoDeadline:
      options.rpdo_deadline = false;
      options.node_guarding = false;
      options.eds_file_name = "abcd-plant-no-deadline.eds";
      options.device_name = "abcd-plant CiA 401, no RPDO deadline";
      break;
    case Cia401Profile::kGuardingOnly:
      options.rpdo_deadline = false;
      options.heartbeat_producer = false;
      options.heartbeat_consumers = 0;
      options.eds_file_name = "abcd-plant-guarding-only.eds";
      options.device_name = "abcd-plant CiA 401, node guarding only";
      break;
  }
  return options;
}

Cia401Device::Cia401Device(Cia401Options options)
    : options_(std::move(options)), sdo_(options_.node_id, od_, options_.sdo_timeout) {}

void Cia401Device::build_communication_objects() {
  const NodeId n = options_.node_id;
  od_.add_numeric(object::kDeviceType, 0, kUnsigned32, kConst, kCia401DeviceType);
  od_.add_numeric(object::kErrorRegister, 0, kUnsigned8, kReadOnly, 0);
  od_.add_string(object::kDeviceName, 0, kConst, options_.device_name);
  for (std::uint16_t index : {object::kStoreParameters, object::kRestoreParameters}) {
    od_.add_numeric(index, 0, kUnsigned8, kReadOnly, object::kStoreApplication);
    for (std::uint8_t sub = object::kStoreAll; sub <= object::kStoreApplication; ++sub) {
      od_.add_numeric(index, sub, kUnsigned32, kReadWrite, object::kSavesOnCommand);
    }
  }
  if (options_.node_guarding) {
    od_.add_numeric(object::kGuardTime, 0, kUnsigned16, kReadWrite, 0);
    od_.add_numeric(object::kLifeTimeFactor, 0, kUnsigned8, kReadWrite, 0);
  }
  od_.add_numeric(object::kEmcyCobId, 0, kUnsigned32, kReadOnly, emcy_id(n));
  if (options_.heartbeat_consumers > 0) {
    od_.add_numeric(object::kConsumerHeartbeat, 0, kUnsigned8, kReadOnly,
                    options_.heartbeat_consumers);
    for (std::uint8_t sub = 1; sub <= options_.heartbeat_consumers; ++sub) {
      od_.add_numeric(object::kConsumerHeartbeat, sub, kUnsigned32, kReadWrite, 0);
    }
  }
  if (options_.heartbeat_producer) {
    od_.add_numeric(object::kProducerHeartbeat, 0, kUnsigned16, kReadWrite, 0);
  }
  od_.add_numeric(object::kIdentity, 0, kUnsigned8, kReadOnly, 4);
  od_.add_numeric(object::kIdentity, 1, kUnsigned32, kReadOnly, options_.vendor_id);
  od_.add_numeric(object::kIdentity, 2, kUnsigned32, kReadOnly, options_.product_code);
  od_.add_numeric(object::kIdentity, 3, kUnsigned32, kReadOnly, options_.revision);
  od_.add_numeric(object::kIdentity, 4, kUnsigned32, kReadOnly, options_.serial);
  od_.add_numeric(object::kErrorBehaviour, 0, kUnsigned8, kReadOnly, 1);
  od_.add_numeric(object::kErrorBehaviour, 1, kUnsigned8, kReadWrite,
                  object::kErrorToPreOperational, false, 0, object::kErrorToStopped);
}

void Cia401Device::build_pdo_objects() {
  const NodeId n = options_.node_id;
  // CiA 401's defaults: RPDO1 the digital outputs, RPDO2 the analog ones.
  const std::array<std::uint32_t, kRpdos> rpdo_ids{kRpdo1Base + n, kRpdo2Base + n};
  for (std::uint16_t i = 0; i < kRpdos; ++i) {
    const auto comm = static_cast<std::uint16_t>(object::kRpdoCommunication + i);
    od_.add_numeric(comm, 0, kUnsigned8, kReadOnly,
                    options_.rpdo_deadline ? object::kPdoEventTimer : object::kPdoTransmissionType);
    od_.add_numeric(comm, object::kPdoCobId, kUnsigned32, kReadWrite, rpdo_ids.at(i));
    od_.add_numeric(comm, object::kPdoTransmissionType, kUnsigned8, kReadWrite,
                    object::kTransmissionEventDriven);
    if (options_.rpdo_deadline) {
      od_.add_numeric(comm, object::kPdoEventTimer, kUnsigned16, kReadWrite, 0);
    }
    const auto map = static_cast<std::uint16_t>(object::kRpdoMapping + i);
    od_.add_numeric(map, 0, kUnsigned8, kReadWrite, 0, false, 0, object::kMaxMappedObjects);
    for (std::uint8_t sub = 1; sub <= object::kMaxMappedObjects; ++sub) {
      od_.add_numeric(map, sub, kUnsigned32, kReadWrite, 0);
    }
  }
  // RPDO1: the one byte of digital outputs (0x6200 sub 1), one byte long.
  od_.set_value(object::kRpdoMapping, 0, 1);
  od_.set_value(object::kRpdoMapping, 1, mapping(object::kDigitalOutputs8, 1, 8));
  // RPDO2: CiA 401's default mapping, the four 16-bit analog outputs.
  const auto rpdo2_map = static_cast<std::uint16_t>(object::kRpdoMapping + 1);
  od_.set_value(rpdo2_map, 0, kAnalogOutputs);
  for (std::uint8_t ch = 1; ch <= kAnalogOutputs; ++ch) {
    od_.set_value(rpdo2_map, ch,
                  mapping(object::kAnalogOutputs16, ch, protocol::kAnalogOutputBits));
  }

  od_.add_numeric(object::kTpdoCommunication, 0, kUnsigned8, kReadOnly, object::kPdoEventTimer);
  od_.add_numeric(object::kTpdoCommunication, object::kPdoCobId, kUnsigned32, kReadWrite,
                  kTpdo1Base + n);
  od_.add_numeric(object::kTpdoCommunication, object::kPdoTransmissionType, kUnsigned8, kReadWrite,
                  object::kTransmissionEventDriven);
  od_.add_numeric(object::kTpdoCommunication, object::kPdoInhibitTime, kUnsigned16, kReadWrite, 0);
  od_.add_numeric(object::kTpdoCommunication, object::kPdoEventTimer, kUnsigned16, kReadWrite, 0);
  od_.add_numeric(object::kTpdoMapping, 0, kUnsigned8, kReadWrite, 1, false, 0,
                  object::kMaxMappedObjects);
  od_.add_numeric(object::kTpdoMapping, 1, kUnsigned32, kReadWrite,
                  mapping(object::kDigitalInputs8, 1, 8));
  for (std::uint8_t sub = 2; sub <= object::kMaxMappedObjects; ++sub) {
    od_.add_numeric(object::kTpdoMapping, sub, kUnsigned32, kReadWrite, 0);
  }
}

void Cia401Device::build_application_objects() {
  od_.add_numeric(object::kDigitalInputs8, 0, kUnsigned8, kReadOnly, 1);
  od_.add_numeric(object::kDigitalInputs8, 1, kUnsigned8, kReadOnly, inputs_, true);
  for (std::uint16_t index : {object::kDigitalOutputs8, object::kDigitalOutputErrorMode,
                              object::kDigitalOutputErrorValue}) {
    od_.add_numeric(index, 0, kUnsigned8, kReadOnly, 1);
  }
  od_.add_numeric(object::kDigitalOutputs8, 1, kUnsigned8, kReadWrite, 0, true);
  od_.add_numeric(object::kDigitalOutputErrorMode, 1, kUnsigned8, kReadWrite,
                  object::kAllBitsTakeErrorValue);
  od_.add_numeric(object::kDigitalOutputErrorValue, 1, kUnsigned8, kReadWrite, 0);
  for (std::uint16_t index : {object::kAnalogOutputs16, object::kAnalogOutputErrorMode,
                              object::kAnalogOutputErrorValue}) {
    od_.add_numeric(index, 0, kUnsigned8, kReadOnly, kAnalogOutputs);
  }
  for (std::uint8_t ch = 1; ch <= kAnalogOutputs; ++ch) {
    od_.add_numeric(object::kAnalogOutputs16, ch, kInteger16, kReadWrite, 0, true);
    od_.add_numeric(object::kAnalogOutputErrorMode, ch, kUnsigned8, kReadWrite,
                    object::kApplyErrorValue, false, 0, object::kApplyErrorValue);
    od_.add_numeric(object::kAnalogOutputErrorValue, ch, kInteger32, kReadWrite, 0);
  }
}

void Cia401Device::restore_stored(std::uint16_t first, std::uint16_t last) {
  for (const auto& [key, entry] : stored_) {
    if (key.first >= first && key.first <= last) od_.add(entry);
  }
}

void Cia401Device::power_on(Seconds t) {
  if (powered_) advance(t);  // what was due before the blip went out
  powered_ = true;
  now_ = t;
  od_ = ObjectDictionary{};
  od_.set_write_check(
      [this](const Entry& entry, std::int64_t value) { return check_write(entry, value); });
  od_.set_write_observer([this](const Entry& entry) { written(entry); });
  build_application_objects();
  restore_stored(kApplicationArea.first, kApplicationArea.last);
  reset_communication();
  boot(t);
}

void Cia401Device::reset_communication() {
  build_communication_objects();
  build_pdo_objects();
  restore_stored(kCommunicationArea.first, kCommunicationArea.last);
  sdo_.reset();
  rpdos_ = {};
  tpdo_ = {};
  consumers_.assign(options_.heartbeat_consumers, Watch{});
  life_guard_ = {};
  guard_toggle_ = 0;
}

void Cia401Device::boot(Seconds t) {
  now_ = t;
  state_ = NmtState::kPreOperational;
  send_heartbeat(NmtState::kBootUp);
  schedule_heartbeat();
}

void Cia401Device::enter(NmtState state) {
  if (state == state_) return;
  const bool was_operational = state_ == NmtState::kOperational;
  state_ = state;
  if (state == NmtState::kStopped) sdo_.reset();
  if (state == NmtState::kOperational) {
    request_tpdo();  // the first TPDO right after entering operational
    if (tpdo_.next_event == kNever) schedule_event_timer();
  } else if (was_operational) {
    tpdo_.pending = false;
    tpdo_.next_event = kNever;
    for (auto& r : rpdos_) r.deadline = kNever;
  }
}

void Cia401Device::on_nmt(const can::Frame& frame) {
  if (frame.length != 2) return;
  const std::uint8_t target = frame.data[1];
  if (target != 0 && target != options_.node_id) return;
  switch (static_cast<NmtCommand>(frame.data[0])) {
    case NmtCommand::kStart:
      enter(NmtState::kOperational);
      break;
    case NmtCommand::kStop:
      enter(NmtState::kStopped);
      break;
    case NmtCommand::kEnterPreOperational:
      enter(NmtState::kPreOperational);
      break;
    case NmtCommand::kResetNode:
      power_on(now_);
      break;
    case NmtCommand::kResetCommunication:
      reset_communication();
      boot(now_);
      break;
  }
}

void Cia401Device::on_frame(Seconds t, const can::Frame& frame) {
  if (!powered_) return;
  advance(t);
  if (frame.extended || frame.fd) return;  // a CAN 2.0A device
  const NodeId n = options_.node_id;
  if (frame.id == kNmtId) {
    if (!frame.remote) on_nmt(frame);
    return;
  }
  if ((frame.id & ~protocol::kFunctionCodeMask) != 0 &&
      (frame.id & protocol::kFunctionCodeMask) == kHeartbeatBase) {
    on_heartbeat_frame(frame);
    return;
  }
  if (frame.id == sdo_request_id(n)) {
    if (state_ == NmtState::kStopped) return;
    if (auto answer = sdo_.on_request(t, frame)) outgoing_.push_back(*answer);
    return;
  }
  for (std::size_t i = 0; i < kRpdos; ++i) {
    const auto comm = static_cast<std::uint16_t>(object::kRpdoCommunication + i);
    if (pdo_valid(comm) && !frame.remote && (cob_id(comm) & object::kCobIdMask) == frame.id) {
      on_rpdo(i, frame);
      return;
    }
  }
  const std::uint32_t tpdo_id = cob_id(object::kTpdoCommunication);
  if (frame.remote && pdo_valid(object::kTpdoCommunication) &&
      (tpdo_id & object::kCobIdNoRtr) == 0 && (tpdo_id & object::kCobIdMask) == frame.id &&
      sends_pdos()) {
    send_tpdo();
  }
}

void Cia401Device::on_rpdo(std::size_t rpdo, const can::Frame& frame) {
  if (!sends_pdos()) return;  // PDOs only in operational
  const auto map = static_cast<std::uint16_t>(object::kRpdoMapping + rpdo);
  const std::size_t size = mapped_bytes(map);
  if (size == 0) return;
  Rpdo& r = rpdos_.at(rpdo);
  const std::array<std::uint8_t, 5> detail{static_cast<std::uint8_t>(rpdo + 1), frame.length,
                                           static_cast<std::uint8_t>(size), 0, 0};
  if (frame.length < size) {
    raise(r.length_error, emcy::kPdoLength, detail);  // not processed (CiA 301, 7.2.2.2)
    return;
  }
  clear(r.length_error);
  // Longer than mapped: the first bytes are used, and the excess is reported.
  if (frame.length > size) {
    raise(r.length_exceeded, emcy::kPdoLengthExceeded, detail);
  } else {
    clear(r.length_exceeded);
  }
  std::size_t offset = 0;
  const auto objects = static_cast<std::uint8_t>(od_.value(map, 0));
  for (std::uint8_t sub = 1; sub <= objects; ++sub) {
    const auto target = static_cast<std::uint32_t>(od_.value(map, sub));
    const std::size_t bytes = (target & 0xFFU) / 8;
    const auto index = static_cast<std::uint16_t>(target >> 16U);
    const auto subindex = static_cast<std::uint8_t>((target >> 8U) & 0xFFU);
    (void)od_.write(index, subindex, {&frame.data.at(offset), bytes});
    offset += bytes;
  }
  const auto comm = static_cast<std::uint16_t>(object::kRpdoCommunication + rpdo);
  const std::int64_t deadline_ms =
      options_.rpdo_deadline ? od_.value(comm, object::kPdoEventTimer) : 0;
  r.deadline = deadline_ms > 0 ? now_ + static_cast<Seconds>(deadline_ms) * kMillisecond : kNever;
  clear(r.timed_out);
}

void Cia401Device::rpdo_deadline_elapsed(std::size_t rpdo) {
  Rpdo& r = rpdos_.at(rpdo);
  r.deadline = kNever;  // armed again by the next RPDO
  raise(r.timed_out, emcy::kRpdoTimeout, {static_cast<std::uint8_t>(rpdo + 1), 0, 0, 0, 0});
  apply_error_values();
  communication_error();
}

void Cia401Device::apply_error_values() {
  // The digital outputs bit by bit: those whose error mode is set take the error value's bit.
  const std::int64_t mode = od_.value(object::kDigitalOutputErrorMode, 1);
  const std::int64_t error_bits = od_.value(object::kDigitalOutputErrorValue, 1);
  od_.set_value(object::kDigitalOutputs8, 1,
                (od_.value(object::kDigitalOutputs8, 1) & ~mode & 0xFF) | (error_bits & mode));
  for (std::uint8_t ch = 1; ch <= kAnalogOutputs; ++ch) {
    if (od_.value(object::kAnalogOutputErrorMode, ch) != object::kApplyErrorValue) continue;
    const std::int64_t fallback = std::clamp<std::int64_t>(
        od_.value(object::kAnalogOutputErrorValue, ch), std::numeric_limits<std::int16_t>::min(),
        std::numeric_limits<std::int16_t>::max());
    od_.set_value(object::kAnalogOutputs16, ch, fallback);
  }
}

void Cia401Device::on_heartbeat_frame(const can::Frame& frame) {
  if (frame.remote) {
    if (frame.id == heartbeat_id(options_.node_id) && options_.node_guarding) answer_guarding();
    return;
  }
  if (frame.length < 1) return;
  const auto producer = static_cast<std::uint8_t>(frame.id & ~protocol::kFunctionCodeMask);
  for (std::size_t i = 0; i < consumers_.size(); ++i) {
    const auto entry = static_cast<std::uint32_t>(
        od_.value(object::kConsumerHeartbeat, static_cast<std::uint8_t>(i + 1)));
    const std::uint16_t ms = object::consumer_entry_time_ms(entry);
    if (object::consumer_entry_node(entry) != producer || ms == 0) continue;
    // CiA 301: the consumer's watch starts with the producer's first heartbeat.
    consumers_[i].deadline = now_ + static_cast<Seconds>(ms) * kMillisecond;
    clear(consumers_[i].lost);
  }
}

void Cia401Device::answer_guarding() {
  can::Frame f;
  f.id = heartbeat_id(options_.node_id);
  f.length = 1;
  f.data[0] = static_cast<std::uint8_t>(static_cast<std::uint8_t>(state_) | guard_toggle_);
  guard_toggle_ ^= object::kGuardToggleBit;
  outgoing_.push_back(f);
  // Life guarding starts with the master's first request, and only when both are set.
  const std::int64_t life_ms =
      od_.value(object::kGuardTime, 0) * od_.value(object::kLifeTimeFactor, 0);
  life_guard_.deadline = life_ms > 0 ? now_ + static_cast<Seconds>(life_ms) * kMillisecond : kNever;
  clear(life_guard_.lost);
}

void Cia401Device::supervision_elapsed(Watch& watch, std::array<std::uint8_t, 5> detail) {
  watch.deadline = kNever;  // armed again by the next heartbeat or guarding request
  raise(watch.lost, emcy::kHeartbeatLoss, detail);
  apply_error_values();
  communication_error();
}

void Cia401Device::communication_error() {
  switch (od_.value(object::kErrorBehaviour, 1)) {
    case object::kErrorToPreOperational:
      if (state_ == NmtState::kOperational) enter(NmtState::kPreOperational);
      break;
    case object::kErrorToStopped:
      enter(NmtState::kStopped);
      break;
    default:  // 1: no change of state
      break;
  }
}

void Cia401Device::set_digital_inputs(Seconds t, std::uint8_t inputs) {
  if (!powered_) {
    inputs_ = inputs;
    return;
  }
  advance(t);
  if (inputs == inputs_) return;
  inputs_ = inputs;
  od_.set_value(object::kDigitalInputs8, 1, inputs);
  request_tpdo();
}

void Cia401Device::on_timer(Seconds t) {
  if (!powered_) return;
  advance(t);
}

void Cia401Device::advance(Seconds t) {
  while (next_wakeup() <= t) {
    const Seconds at = next_wakeup();
    now_ = at;
    if (sdo_.next_wakeup() <= at) {
      if (auto abort = sdo_.on_timer(at)) outgoing_.push_back(*abort);
    }
    if (next_heartbeat_ <= at) {
      send_heartbeat(state_);
      const Seconds period =
          static_cast<Seconds>(od_.value(object::kProducerHeartbeat, 0)) * kMillisecond;
      next_heartbeat_ += period;  // on the original grid, unless a long gap lost it
      if (next_heartbeat_ <= at) next_heartbeat_ = period > 0 ? at + period : kNever;
    }
    if (tpdo_.next_event <= at) {
      tpdo_.next_event = kNever;  // armed again by the transmission
      request_tpdo();
    }
    if (tpdo_.pending && tpdo_.inhibit_until <= at) {
      tpdo_.pending = false;
      request_tpdo();  // unless the PDO was made invalid meanwhile
    }
    expire_watches(at);
  }
  now_ = std::max(now_, t);
}

void Cia401Device::expire_watches(Seconds at) {
  for (std::size_t i = 0; i < kRpdos; ++i) {
    if (rpdos_.at(i).deadline <= at) rpdo_deadline_elapsed(i);
  }
  for (std::size_t i = 0; i < consumers_.size(); ++i) {
    // EMCY byte 3: 1 a consumed heartbeat (byte 4 its 0x1016 entry), 2 life guarding.
    if (consumers_[i].deadline <= at) {
      supervision_elapsed(consumers_[i], {1, static_cast<std::uint8_t>(i + 1), 0, 0, 0});
    }
  }
  if (life_guard_.deadline <= at) supervision_elapsed(life_guard_, {2, 0, 0, 0, 0});
}

Seconds Cia401Device::next_wakeup() const {
  if (!powered_) return kNever;
  Seconds next = std::min({sdo_.next_wakeup(), next_heartbeat_, tpdo_.next_event});
  if (tpdo_.pending) next = std::min(next, tpdo_.inhibit_until);
  for (const auto& r : rpdos_) next = std::min(next, r.deadline);
  for (const auto& w : consumers_) next = std::min(next, w.deadline);
  return std::min(next, life_guard_.deadline);
}

std::vector<can::Frame> Cia401Device::take_outgoing() {
  return std::exchange(outgoing_, {});
}

void Cia401Device::request_tpdo() {
  if (!sends_pdos() || !pdo_valid(object::kTpdoCommunication)) return;
  if (now_ >= tpdo_.inhibit_until) {
    send_tpdo();
  } else {
    tpdo_.pending = true;
  }
}

void Cia401Device::send_tpdo() {
  can::Frame f;
  f.id = cob_id(object::kTpdoCommunication) & object::kCobIdMask;
  const auto objects = static_cast<std::uint8_t>(od_.value(object::kTpdoMapping, 0));
  for (std::uint8_t sub = 1; sub <= objects; ++sub) {
    const auto target = static_cast<std::uint32_t>(od_.value(object::kTpdoMapping, sub));
    const Entry* e = od_.find(static_cast<std::uint16_t>(target >> 16U),
                              static_cast<std::uint8_t>((target >> 8U) & 0xFFU));
    if (e == nullptr) continue;  // refused when mapped; kept for safety
    for (std::uint8_t byte : e->bytes()) f.data.at(f.length++) = byte;
  }
  outgoing_.push_back(f);
  tpdo_.last_sent.assign(f.data.begin(), f.data.begin() + f.length);
  tpdo_.pending = false;
  tpdo_.inhibit_until =
      now_ + static_cast<Seconds>(od_.value(object::kTpdoCommunication, object::kPdoInhibitTime)) *
                 kInhibitUnit;
  schedule_event_timer();
}

void Cia401Device::schedule_event_timer() {
  const std::int64_t ms = od_.value(object::kTpdoCommunication, object::kPdoEventTimer);
  tpdo_.next_event =
      sends_pdos() && ms > 0 ? now_ + static_cast<Seconds>(ms) * kMillisecond : kNever;
}

void Cia401Device::schedule_heartbeat() {
  const std::int64_t ms =
      options_.heartbeat_producer ? od_.value(object::kProducerHeartbeat, 0) : 0;
  next_heartbeat_ = ms > 0 ? now_ + static_cast<Seconds>(ms) * kMillisecond : kNever;
}

void Cia401Device::send_heartbeat(NmtState state) {
  can::Frame f;
  f.id = heartbeat_id(options_.node_id);
  f.length = 1;
  f.data[0] = static_cast<std::uint8_t>(state);
  outgoing_.push_back(f);
}

bool Cia401Device::any_error() const {
  return life_guard_.lost ||
         std::any_of(consumers_.begin(), consumers_.end(), [](const Watch& w) { return w.lost; }) ||
         std::any_of(rpdos_.begin(), rpdos_.end(), [](const Rpdo& r) {
           return r.timed_out || r.length_error || r.length_exceeded;
         });
}

std::uint8_t Cia401Device::error_register() const {
  return static_cast<std::uint8_t>(od_.value(object::kErrorRegister, 0));
}

void Cia401Device::raise(bool& active, std::uint16_t code,
                         std::array<std::uint8_t, 5> manufacturer) {
  if (active) return;  // an EMCY tells of an error's arrival, not of its persistence
  active = true;
  send_emcy(code, manufacturer);
}

void Cia401Device::clear(bool& active) {
  if (!active) return;
  active = false;
  send_emcy(emcy::kErrorReset, {});
}

void Cia401Device::send_emcy(std::uint16_t code, std::array<std::uint8_t, 5> manufacturer) {
  const std::uint8_t reg =
      any_error() ? (object::kErrorRegisterGeneric | object::kErrorRegisterCommunication) : 0;
  od_.set_value(object::kErrorRegister, 0, reg);
  if (state_ == NmtState::kStopped) return;  // EMCY is not produced in stopped
  can::Frame f;
  f.id = static_cast<std::uint32_t>(od_.value(object::kEmcyCobId, 0)) & object::kCobIdMask;
  f.length = 8;
  f.data[0] = static_cast<std::uint8_t>(code & 0xFFU);
  f.data[1] = static_cast<std::uint8_t>(code >> 8U);
  f.data[2] = reg;
  std::copy(manufacturer.begin(), manufacturer.end(), &f.data[3]);
  outgoing_.push_back(f);
}

std::uint32_t Cia401Device::cob_id(std::uint16_t communication_index) const {
  return static_cast<std::uint32_t>(od_.value(communication_index, object::kPdoCobId));
}

bool Cia401Device::pdo_valid(std::uint16_t communication_index) const {
  return (cob_id(communication_index) & object::kCobIdInvalid) == 0;
}

std::size_t Cia401Device::mapped_bytes(std::uint16_t mapping_index) const {
  std::size_t bits = 0;
  const std::int64_t objects = od_.value(mapping_index, 0);
  for (std::int64_t sub = 1; sub <= objects; ++sub) {
    bits += static_cast<std::uint32_t>(od_.value(mapping_index, static_cast<std::uint8_t>(sub))) &
            0xFFU;
  }
  return bits / 8;
}

AccessResult Cia401Device::check_write(const Entry& entry, std::int64_t value) const {
  const std::uint16_t index = entry.index;
  const std::uint8_t sub = entry.subindex;
  if (index == object::kStoreParameters) {
    return value == object::kSaveSignature ? AccessResult{} : sdo::Abort::kCannotStore;
  }
  if (index == object::kRestoreParameters) {
    return value == object::kLoadSignature ? AccessResult{} : sdo::Abort::kCannotStore;
  }
  if (is_pdo_mapping(index)) return check_mapping(entry, value);
  if (index == object::kConsumerHeartbeat) return check_consumer_entry(entry, value);
  if (!is_pdo_communication(index)) return std::nullopt;
  const auto v = static_cast<std::uint32_t>(value);
  switch (sub) {
    case object::kPdoCobId: {
      // 11-bit identifiers only; the identifier of a valid PDO stays as it is.
      if ((v & object::kCobIdExtended) != 0 ||
          (v & ~(object::kCobIdInvalid | object::kCobIdNoRtr | object::kCobIdMask)) != 0) {
        return sdo::Abort::kInvalidValue;
      }
      const bool stays_valid = pdo_valid(index) && (v & object::kCobIdInvalid) == 0;
      if (stays_valid && (v & object::kCobIdMask) != (cob_id(index) & object::kCobIdMask)) {
        return sdo::Abort::kInvalidValue;
      }
      return std::nullopt;
    }
    case object::kPdoTransmissionType:  // no SYNC, no RTR-only: the event-driven types
      return value == object::kTransmissionEventDrivenManufacturer ||
                     value == object::kTransmissionEventDriven
                 ? AccessResult{}
                 : sdo::Abort::kInvalidValue;
    case object::kPdoInhibitTime:  // CiA 301: not while the PDO exists
      return pdo_valid(index) ? sdo::Abort::kInvalidValue : AccessResult{};
    default:
      return std::nullopt;
  }
}

// CiA 301, 7.5.2.36: a mapping changes only while its PDO is invalid and its subindex 0 is 0;
// each entry names a mappable object by its whole length, and the PDO fits 8 bytes.
AccessResult Cia401Device::check_mapping(const Entry& entry, std::int64_t value) const {
  const std::uint16_t map = entry.index;
  const bool receive = map != object::kTpdoMapping;
  if (pdo_valid(static_cast<std::uint16_t>(map - object::kMappingToCommunication))) {
    return sdo::Abort::kUnsupportedAccess;
  }
  if (entry.subindex == 0) {
    std::size_t bits = 0;
    for (std::int64_t sub = 1; sub <= value; ++sub) {
      const auto target =
          static_cast<std::uint32_t>(od_.value(map, static_cast<std::uint8_t>(sub)));
      if (target == 0) return sdo::Abort::kCannotMap;
      bits += target & 0xFFU;
    }
    return bits > object::kMaxPdoBits ? sdo::Abort::kPdoTooLong : AccessResult{};
  }
  if (od_.value(map, 0) != 0) return sdo::Abort::kUnsupportedAccess;
  const auto target = static_cast<std::uint32_t>(value);
  if (target == 0) return std::nullopt;
  const Entry* object = od_.find(static_cast<std::uint16_t>(target >> 16U),
                                 static_cast<std::uint8_t>((target >> 8U) & 0xFFU));
  const bool usable = object != nullptr && object->pdo_mappable &&
                      object->bit_length() == (target & 0xFFU) &&
                      (receive ? object->access == kReadWrite || object->access == kWriteOnly
                               : object->access != kWriteOnly);
  return usable ? AccessResult{} : sdo::Abort::kCannotMap;
}

// CiA 301, 7.5.2.21: two entries watching one producer are refused.
AccessResult Cia401Device::check_consumer_entry(const Entry& entry, std::int64_t value) const {
  const auto wanted = static_cast<std::uint32_t>(value);
  if (object::consumer_entry_node(wanted) == 0 || object::consumer_entry_time_ms(wanted) == 0) {
    return std::nullopt;
  }
  for (std::size_t i = 1; i <= consumers_.size(); ++i) {
    const auto sub = static_cast<std::uint8_t>(i);
    if (sub == entry.subindex) continue;
    const auto other = static_cast<std::uint32_t>(od_.value(object::kConsumerHeartbeat, sub));
    if (object::consumer_entry_time_ms(other) != 0 &&
        object::consumer_entry_node(other) == object::consumer_entry_node(wanted)) {
      return sdo::Abort::kIncompatible;
    }
  }
  return std::nullopt;
}

void Cia401Device::written(const Entry& entry) {
  const std::uint16_t index = entry.index;
  const std::uint8_t sub = entry.subindex;
  if (index == object::kProducerHeartbeat) {
    schedule_heartbeat();
  } else if (index == object::kTpdoCommunication && sub == object::kPdoEventTimer) {
    schedule_event_timer();
  } else if (index == object::kConsumerHeartbeat && sub >= 1 && sub <= consumers_.size()) {
    consumers_[sub - 1].deadline = kNever;  // watched from the producer's next heartbeat
  } else if ((index == object::kGuardTime || index == object::kLifeTimeFactor) &&
             od_.value(object::kGuardTime, 0) * od_.value(object::kLifeTimeFactor, 0) == 0) {
    life_guard_.deadline = kNever;
  } else if (index >= object::kRpdoCommunication && index < object::kRpdoCommunication + kRpdos) {
    rpdos_.at(index - object::kRpdoCommunication).deadline = kNever;  // armed by the next RPDO
  } else if (index == object::kStoreParameters) {
    ++saves_;
    const Range range = store_range(sub);
    for (const auto& [key, e] : od_.entries()) {
      const bool in_range = key.first >= range.first && key.first <= range.last;
      if (in_range && e.access == kReadWrite && key.first != object::kStoreParameters &&
          key.first != object::kRestoreParameters) {
        stored_.insert_or_assign(key, e);
      }
    }
    od_.set_value(object::kStoreParameters, sub, object::kSavesOnCommand);
  } else if (index == object::kRestoreParameters) {
    const Range range = store_range(sub);
    std::erase_if(stored_, [&](const auto& kv) {
      return kv.first.first >= range.first && kv.first.first <= range.last;
    });
    od_.set_value(object::kRestoreParameters, sub, object::kSavesOnCommand);
  }
}

std::uint8_t Cia401Device::digital_outputs() const {
  if (!powered_) return 0;
  return static_cast<std::uint8_t>(od_.value(object::kDigitalOutputs8, 1));
}

std::int16_t Cia401Device::analog_output(std::size_t channel) const {
  return static_cast<std::int16_t>(
      od_.value(object::kAnalogOutputs16, static_cast<std::uint8_t>(channel + 1)));
}

std::array<std::int16_t, kAnalogOutputs> Cia401Device::analog_outputs() const {
  std::array<std::int16_t, kAnalogOutputs> out{};
  for (std::size_t ch = 0; ch < kAnalogOutputs; ++ch) out.at(ch) = analog_output(ch);
  return out;
}

std::string Cia401Device::eds() const {
  EdsDeviceInfo info;
  info.file_name = options_.eds_file_name;
  info.vendor_name = "abcd (emulator)";
  info.vendor_id = options_.vendor_id;
  info.product_name = options_.device_name;
  info.product_code = options_.product_code;
  info.revision = options_.revision;
  info.node = options_.node_id;
  return write_eds(od_, info);
}

}  // namespace abcd::canopen
