#include "abcd/canopen/node_manager.hpp"

#include <algorithm>
#include <stdexcept>
#include <utility>

#include "text.hpp"

namespace abcd::canopen {
namespace {

std::uint32_t le32(const std::vector<std::uint8_t>& data) {
  std::uint32_t value = 0;
  for (std::size_t i = 0; i < std::min<std::size_t>(data.size(), 4); ++i) {
    value |= static_cast<std::uint32_t>(data[i]) << (8U * i);
  }
  return value;
}

std::string seconds_text(Seconds s) {
  char buffer[32];
  (void)std::snprintf(buffer, sizeof buffer, "%g s", s);
  return buffer;
}

NodeState node_state(NmtState reported) {
  switch (reported) {
    case NmtState::kBootUp:
      return NodeState::kBootUp;
    case NmtState::kStopped:
      return NodeState::kStopped;
    case NmtState::kOperational:
      return NodeState::kOperational;
    case NmtState::kPreOperational:
      return NodeState::kPreOperational;
  }
  return NodeState::kUnknown;
}

}  // namespace

std::string_view to_string(NodeState state) {
  switch (state) {
    case NodeState::kUnknown:
      return "unknown";
    case NodeState::kBootUp:
      return "boot-up";
    case NodeState::kPreOperational:
      return "pre-operational";
    case NodeState::kOperational:
      return "operational";
    case NodeState::kStopped:
      return "stopped";
    case NodeState::kConfiguring:
      return "configuring";
  }
  return "unknown";
}

can::Frame nmt_frame(NmtCommand command, NodeId node) {
  can::Frame frame;
  frame.id = kNmtId;
  frame.length = 2;
  frame.data[0] = static_cast<std::uint8_t>(command);
  frame.data[1] = node;
  return frame;
}

can::Frame guarding_request(NodeId node) {
  can::Frame frame;
  frame.id = heartbeat_id(node);
  frame.remote = true;
  frame.length = 1;
  return frame;
}

NodeManager::NodeManager(NodeManagerConfig config)
    : config_(std::move(config)),
      configuration_(config_.configuration),
      sdo_(config_.node, SdoClient::Options{config_.sdo_timeout, 4096}),
      retry_delay_(config_.retry_first) {
  if (!(config_.retry_first > 0.0 && config_.retry_max >= config_.retry_first)) {
    throw std::invalid_argument("NMT retry delays must satisfy 0 < first <= max");
  }
}

std::string NodeManager::prefix() const {
  return "node " + std::to_string(config_.node) + ": ";
}

void NodeManager::start(Seconds t) {
  if (!config_.nmt_commands) {
    phase_ = Phase::kWatching;
    consumer_timeout_ = derived_heartbeat_timeout(false);
    return;
  }
  boot(t, "start of the master");
}

bool NodeManager::on_frame(Seconds t, const can::Frame& frame) {
  if (frame.extended || frame.fd) return false;
  if (frame.id == heartbeat_id(config_.node)) {
    // A remote frame here is somebody's node guarding request, not the node speaking.
    if (!frame.remote) on_heartbeat(t, frame);
    return true;
  }
  if (frame.id == emcy_id(config_.node)) {
    on_emcy(t, frame);
    return true;
  }
  if (frame.id == sdo_response_id(config_.node)) {
    if (!frame.remote) sign_of_life(t);
    (void)sdo_.on_frame(t, frame);
    pump(t);
    return true;
  }
  return false;
}

bool NodeManager::read_inputs_again(Seconds t) {
  // A lost node's returning heartbeat boots it, and the boot reads them.
  if (phase_ != Phase::kRunning || lost_ || !config_.inputs_subindex) return false;
  inputs_wanted_ = true;
  // With its heartbeat watched, the read waits for the next one: an interface that is back
  // only in name would take a request and time it out at every retry.
  if (!heartbeat_watched()) start_wanted_read(t);
  return true;
}

bool NodeManager::update_object(Seconds t, const ObjectWrite& write) {
  const auto same_object = [&write](const ObjectWrite& w) {
    return w.index == write.index && w.subindex == write.subindex;
  };
  const auto entry = std::find_if(configuration_.begin(), configuration_.end(), same_object);
  const auto failed = std::find_if(failed_writes_.begin(), failed_writes_.end(), same_object);
  if (entry == configuration_.end()) {
    configuration_.push_back(write);
  } else if (*entry == write && failed == failed_writes_.end()) {
    return false;
  } else {
    *entry = write;
  }
  if (failed != failed_writes_.end()) failed_writes_.erase(failed);
  // A boot to come writes the configuration whole (a lost node gets one at its return); one
  // under way may have written this object already, so the write follows it.
  if ((phase_ != Phase::kRunning && phase_ != Phase::kBooting) || lost_) return true;
  std::erase_if(pending_writes_, same_object);
  pending_writes_.push_back(write);
  start_pending_write(t);
  return true;
}

void NodeManager::start_pending_write(Seconds t) {
  if (pending_writes_.empty() || !sdo_.idle() || phase_ != Phase::kRunning || lost_) return;
  writing_ = pending_writes_.front();
  pending_writes_.erase(pending_writes_.begin());
  sdo_.download(t, writing_->index, writing_->subindex, writing_->value);
  pump(t);
}

void NodeManager::report_written(Seconds t, const SdoResult& result) {
  const ObjectWrite write = *std::exchange(writing_, std::nullopt);
  if (result.ok()) {
    event(t, NodeEvent::Kind::kObjectWritten, prefix() + "written: " + write.describe());
  } else {
    // Not in force: the next boot writes it again, and so does the next update_object() of
    // it, even with the same value.
    failed_writes_.push_back(write);
    event(t, NodeEvent::Kind::kObjectRefused,
          prefix() + result.describe(config_.node) + "; not in force: " + write.describe(), true);
    events_.back().abort_code = result.abort_code;
  }
  events_.back().index = write.index;
  events_.back().subindex = write.subindex;
}

void NodeManager::start_wanted_read(Seconds t) {
  // While running, the SDO transfers are this read and update_object()'s writes, one at a
  // time; one asked for during another follows it.
  if (!inputs_wanted_ || !sdo_.idle() || phase_ != Phase::kRunning || lost_) return;
  inputs_wanted_ = false;
  sdo_.upload(t, object::kDigitalInputs8, *config_.inputs_subindex);
  pump(t);
}

void NodeManager::on_tick(Seconds t) {
  sdo_.on_tick(t);
  pump(t);
  if (phase_ == Phase::kRetryWait && t >= retry_at_) {
    boot(t, "trying again");
    return;
  }
  if (guarding() && t >= next_guard_) guard(t);
  if (heartbeat_watched() && t >= last_heartbeat_ + consumer_timeout_) {
    // The boot at its return reads the inputs and writes the configuration; nothing goes to
    // a lost node.
    inputs_wanted_ = false;
    pending_writes_.clear();
    writing_.reset();
    sdo_.clear();
    lost_ = true;
    alive_ = false;
    expected_toggle_.reset();
    event(t, NodeEvent::Kind::kHeartbeatLost,
          prefix() + (guarding()
                          ? "node guarding: no answer for " + seconds_text(t - last_heartbeat_) +
                                " (life time " + seconds_text(consumer_timeout_) + ")"
                          : "heartbeat lost: silent for " + seconds_text(t - last_heartbeat_) +
                                " (consumer time " + seconds_text(consumer_timeout_) + ")"),
          true);
    set_state(t, NodeState::kUnknown);
  }
}

Seconds NodeManager::next_wakeup() const {
  Seconds next = sdo_.next_wakeup();
  if (phase_ == Phase::kRetryWait) next = std::min(next, retry_at_);
  if (heartbeat_watched()) next = std::min(next, last_heartbeat_ + consumer_timeout_);
  if (guarding()) next = std::min(next, next_guard_);
  return next;
}

void NodeManager::guard(Seconds t) {
  outgoing_.push_back(guarding_request(config_.node));
  next_guard_ += guard_time_;  // on the grid, unless a long gap lost it
  if (next_guard_ <= t) next_guard_ = t + guard_time_;
}

bool NodeManager::take_guarding_answer(Seconds t, std::uint8_t byte) {
  const auto toggle = static_cast<std::uint8_t>(byte & object::kGuardToggleBit);
  if (expected_toggle_ && toggle != *expected_toggle_) {
    event(t, NodeEvent::Kind::kMalformed,
          prefix() + "node guarding answer " + text::hex(byte, 2) +
              " repeats the last toggle bit; not taken as an answer",
          true);
    return false;
  }
  expected_toggle_ = static_cast<std::uint8_t>(toggle ^ object::kGuardToggleBit);
  return true;
}

bool NodeManager::heartbeat_watched() const {
  // Watching only, the consumer starts with the first heartbeat; after a boot, at its end.
  return (phase_ == Phase::kRunning || phase_ == Phase::kWatching) && !lost_ &&
         consumer_timeout_ != kNever && last_heartbeat_ != -kNever;
}

std::vector<can::Frame> NodeManager::take_outgoing() {
  return std::exchange(outgoing_, {});
}
std::vector<NodeEvent> NodeManager::take_events() {
  return std::exchange(events_, {});
}

void NodeManager::sign_of_life(Seconds t) {
  alive_ = true;
  last_sign_of_life_ = t;
}

void NodeManager::on_heartbeat(Seconds t, const can::Frame& frame) {
  std::uint8_t byte = frame.length >= 1 ? frame.data[0] : 0xFF;
  // A boot-up message is 0x00 whatever the guarding: no answer has state 0.
  if (guarding() && frame.length >= 1 && byte != 0x00) {
    if (!take_guarding_answer(t, byte)) return;
    byte &= object::kGuardStateMask;
  }
  const std::optional<NmtState> reported = frame.length >= 1 ? nmt_state_from(byte) : std::nullopt;
  if (!reported) {
    event(t, NodeEvent::Kind::kMalformed,
          prefix() + "heartbeat " + text::bytes(frame.payload()) + " reports no NMT state", true);
    return;
  }
  sign_of_life(t);
  last_heartbeat_ = t;
  reported_ = reported;
  if (*reported == NmtState::kBootUp) {
    on_boot_up(t);
    return;
  }
  const bool was_lost = std::exchange(lost_, false);
  if (was_lost) {
    event(t, NodeEvent::Kind::kHeartbeatBack,
          prefix() + "heartbeat back, " + std::string(to_string(*reported)));
    if (phase_ == Phase::kRunning) {
      boot(t, "heartbeat back");
      return;
    }
  }
  on_reported_state(t, *reported);
}

void NodeManager::on_reported_state(Seconds t, NmtState reported) {
  switch (phase_) {
    case Phase::kIdle:
    case Phase::kWatching:
    case Phase::kRejected:
      set_state(t, node_state(reported));
      return;
    case Phase::kBooting:
      return;  // the node is pre-operational while it is configured: expected
    case Phase::kRetryWait:
      // Alive again but it did not answer the SDO: the back-off runs on, or a node that
      // beats but never answers would be configured without pause.
      set_state(t, node_state(reported));
      return;
    case Phase::kRunning:
      if (reported == NmtState::kOperational) {
        set_state(t, NodeState::kOperational);
        start_wanted_read(t);
      } else if (t >= started_at_ + config_.start_grace) {
        set_state(t, node_state(reported));
        boot(t, "heartbeat reports " + std::string(to_string(reported)));
      }
      return;
  }
}

void NodeManager::on_boot_up(Seconds t) {
  if (std::exchange(lost_, false)) {
    event(t, NodeEvent::Kind::kHeartbeatBack, prefix() + "back with a boot-up message");
  }
  if (phase_ == Phase::kIdle || phase_ == Phase::kWatching) {
    set_state(t, NodeState::kBootUp);
    return;
  }
  retry_delay_ = config_.retry_first;  // a fresh node: the back-off starts again
  boot(t, "boot-up message");
}

void NodeManager::on_emcy(Seconds t, const can::Frame& frame) {
  const std::optional<Emcy> emcy = decode_emcy(frame);
  if (!emcy) {
    event(t, NodeEvent::Kind::kMalformed, prefix() + emcy_problem(frame), true);
    return;
  }
  sign_of_life(t);
  event(t, NodeEvent::Kind::kEmcy, prefix() + emcy->describe(), !emcy->is_reset());
  events_.back().emcy = emcy;
  // The node's RPDO deadline ran out, so its 0x1029 may have taken it out of operational.
  // Without a heartbeat nothing else would tell: boot it again to be sure.
  if (emcy->error_code == emcy::kRpdoTimeout && phase_ == Phase::kRunning && !heartbeat_watched()) {
    boot(t, "its RPDO deadline ran out and no heartbeat tells its state");
  }
}

void NodeManager::boot(Seconds t, std::string_view reason) {
  inputs_wanted_ = false;
  pending_writes_.clear();  // the boot writes configuration_ whole
  failed_writes_.clear();
  writing_.reset();
  sdo_.clear();
  (void)sdo_.take_outgoing();
  (void)sdo_.take_results();
  phase_ = Phase::kBooting;
  retry_at_ = kNever;
  refused_ = 0;
  heartbeat_refused_ = false;
  guarding_refused_ = false;
  consumer_timeout_ = kNever;
  guard_time_ = kNever;
  next_guard_ = kNever;
  expected_toggle_.reset();
  set_state(t, NodeState::kConfiguring, reason);
  // A stopped node answers no SDO (CiA 301, 7.3.2.2).
  if (reported_ == NmtState::kStopped) send_nmt(NmtCommand::kEnterPreOperational);

  plan_.clear();
  if (config_.device_profile) plan_.push_back({StepKind::kDeviceType, 0});
  if (config_.vendor_id) plan_.push_back({StepKind::kVendor, 0});
  if (config_.product_code) plan_.push_back({StepKind::kProduct, 0});
  for (std::size_t i = 0; i < configuration_.size(); ++i) plan_.push_back({StepKind::kWrite, i});
  if (config_.inputs_subindex) plan_.push_back({StepKind::kInputs, 0});
  step_ = 0;
  run_step(t);
  pump(t);
}

void NodeManager::run_step(Seconds t) {
  if (step_ == plan_.size()) {
    finish_boot(t);
    return;
  }
  const Step& step = plan_[step_];
  switch (step.kind) {
    case StepKind::kDeviceType:
      sdo_.upload(t, object::kDeviceType, 0);
      return;
    case StepKind::kVendor:
      sdo_.upload(t, object::kIdentity, 1);
      return;
    case StepKind::kProduct:
      sdo_.upload(t, object::kIdentity, 2);
      return;
    case StepKind::kWrite: {
      const ObjectWrite& write = configuration_[step.write];
      sdo_.download(t, write.index, write.subindex, write.value);
      return;
    }
    case StepKind::kInputs:
      sdo_.upload(t, object::kDigitalInputs8, *config_.inputs_subindex);
      return;
  }
}

void NodeManager::pump(Seconds t) {
  for (;;) {
    std::vector<can::Frame> frames = sdo_.take_outgoing();
    outgoing_.insert(outgoing_.end(), frames.begin(), frames.end());
    const std::vector<SdoResult> results = sdo_.take_results();
    if (results.empty()) return;
    for (const SdoResult& result : results) {
      // Results of a boot that another boot replaced were cleared with it; one arriving
      // outside a boot is a transfer nobody waits for, but while running: a read of the
      // inputs or a write of update_object().
      if (phase_ == Phase::kBooting) {
        handle(t, result);
      } else if (phase_ == Phase::kRunning) {
        // Not answering is for the heartbeat to judge: the node is not booted again for it.
        if (writing_) {
          report_written(t, result);
        } else {
          report_inputs(t, result);
        }
        start_pending_write(t);
        if (!heartbeat_watched()) start_wanted_read(t);
      }
    }
  }
}

void NodeManager::handle(Seconds t, const SdoResult& result) {
  if (result.timed_out()) {
    give_up_for_now(t, result);
    return;
  }
  const Step& step = plan_[step_];
  switch (step.kind) {
    case StepKind::kDeviceType:
    case StepKind::kVendor:
    case StepKind::kProduct:
      check_identity(t, step, result);
      if (phase_ != Phase::kBooting) return;
      break;
    case StepKind::kWrite:
      if (!result.ok()) {
        const ObjectWrite& write = configuration_[step.write];
        ++refused_;
        if (write.index == object::kProducerHeartbeat && write.subindex == 0) {
          heartbeat_refused_ = true;
        }
        if (write.index == object::kGuardTime || write.index == object::kLifeTimeFactor) {
          guarding_refused_ = true;
        }
        event(t, NodeEvent::Kind::kObjectRefused,
              prefix() + result.describe(config_.node) + "; left as it is: " + write.describe(),
              true);
        events_.back().index = result.index;
        events_.back().subindex = result.subindex;
        events_.back().abort_code = result.abort_code;
      }
      break;
    case StepKind::kInputs:
      report_inputs(t, result);
      break;
  }
  ++step_;
  run_step(t);
}

void NodeManager::report_inputs(Seconds t, const SdoResult& result) {
  if (result.ok() && !result.data.empty()) {
    inputs_ = result.data[0];
    event(t, NodeEvent::Kind::kInputsRead,
          prefix() + "inputs " + text::object(result.index, result.subindex) + " = " +
              text::hex(result.data[0], 2));
    events_.back().inputs = inputs_;
  } else {
    event(t, NodeEvent::Kind::kInputsUnread, prefix() + result.describe(config_.node), true);
    events_.back().abort_code = result.abort_code;
  }
}

void NodeManager::check_identity(Seconds t, const Step& step, const SdoResult& result) {
  std::string problem;
  if (!result.ok()) {
    problem = result.describe(config_.node);
  } else if (result.data.size() != 4) {
    problem = text::object(result.index, result.subindex) + " has " +
              std::to_string(result.data.size()) + " bytes, not 4";
  } else {
    const std::uint32_t value = le32(result.data);
    if (step.kind == StepKind::kDeviceType && (value & 0xFFFFU) != *config_.device_profile) {
      problem = "device type " + text::hex(value, 8) + " is not profile " +
                std::to_string(*config_.device_profile);
    } else if (step.kind == StepKind::kVendor && value != *config_.vendor_id) {
      problem =
          "vendor-ID " + text::hex(value, 8) + ", expected " + text::hex(*config_.vendor_id, 8);
    } else if (step.kind == StepKind::kProduct && value != *config_.product_code) {
      problem = "product code " + text::hex(value, 8) + ", expected " +
                text::hex(*config_.product_code, 8);
    }
  }
  if (problem.empty()) return;
  phase_ = Phase::kRejected;
  event(t, NodeEvent::Kind::kIdentityMismatch,
        prefix() + problem + "; not configured nor started until its next boot-up", true);
  events_.back().abort_code = result.abort_code;
  set_state(t, reported_ ? node_state(*reported_) : NodeState::kUnknown);
}

void NodeManager::give_up_for_now(Seconds t, const SdoResult& result) {
  sdo_.clear();
  phase_ = Phase::kRetryWait;
  alive_ = false;
  retry_at_ = t + retry_delay_;
  event(t, NodeEvent::Kind::kNotAnswering,
        prefix() + "does not answer (" + result.describe(config_.node) + "); trying again in " +
            seconds_text(retry_delay_),
        true);
  retry_delay_ = std::min(retry_delay_ * 2.0, config_.retry_max);
  set_state(t, NodeState::kUnknown);
}

void NodeManager::finish_boot(Seconds t) {
  phase_ = Phase::kRunning;
  retry_delay_ = config_.retry_first;
  consumer_timeout_ = derived_heartbeat_timeout(heartbeat_refused_);
  last_heartbeat_ = t;  // the consumer's time runs from the end of the configuration
  lost_ = false;
  send_nmt(NmtCommand::kStart);
  started_at_ = t;
  std::string message = prefix() + "configured";
  if (refused_ > 0) message += " (" + std::to_string(refused_) + " objects refused)";
  const auto guarded = consumer_timeout_ == kNever ? derived_guarding() : std::nullopt;
  if (guarded) {
    guard_time_ = guarded->first;
    consumer_timeout_ = guarded->second;
    next_guard_ = t;
    guard(t);  // after the NMT start: the first answer says operational
    message += ", started; node guarded every " + seconds_text(guard_time_) + ", life time " +
               seconds_text(consumer_timeout_);
  } else {
    message += ", started; heartbeat ";
    message += consumer_timeout_ == kNever
                   ? "not watched"
                   : "watched, consumer time " + seconds_text(consumer_timeout_);
  }
  event(t, NodeEvent::Kind::kBootDone, std::move(message), refused_ > 0);
  set_state(t, NodeState::kOperational);
  start_pending_write(t);
}

Seconds NodeManager::derived_heartbeat_timeout(bool refused) const {
  if (config_.heartbeat_timeout > 0.0) return config_.heartbeat_timeout;
  if (refused) return kNever;
  for (const ObjectWrite& write : configuration_) {
    if (write.index != object::kProducerHeartbeat || write.subindex != 0) continue;
    const std::optional<std::int64_t> ms = write.number();
    if (ms && *ms > 0) return config_.heartbeat_multiplier * static_cast<double>(*ms) / 1000.0;
  }
  return kNever;
}

std::optional<std::pair<Seconds, Seconds>> NodeManager::derived_guarding() const {
  if (guarding_refused_ || !config_.nmt_commands) return std::nullopt;
  std::optional<std::int64_t> guard_ms;
  std::optional<std::int64_t> factor;
  for (const ObjectWrite& write : configuration_) {
    if (write.index == object::kGuardTime && write.subindex == 0) guard_ms = write.number();
    if (write.index == object::kLifeTimeFactor && write.subindex == 0) factor = write.number();
  }
  if (!guard_ms || !factor || *guard_ms <= 0 || *factor <= 0) return std::nullopt;
  const Seconds guard_time = static_cast<double>(*guard_ms) / 1000.0;
  return std::pair{guard_time, guard_time * static_cast<double>(*factor)};
}

void NodeManager::send_nmt(NmtCommand command) {
  std::vector<can::Frame> frames = sdo_.take_outgoing();
  outgoing_.insert(outgoing_.end(), frames.begin(), frames.end());
  outgoing_.push_back(nmt_frame(command, config_.node));
}

void NodeManager::set_state(Seconds t, NodeState state, std::string_view why) {
  if (state == state_ && why.empty()) return;
  state_ = state;
  std::string message = prefix() + std::string(to_string(state));
  if (!why.empty()) message += " (" + std::string(why) + ")";
  event(t, NodeEvent::Kind::kStateChanged, std::move(message));
}

void NodeManager::event(Seconds t, NodeEvent::Kind kind, std::string message, bool warning) {
  NodeEvent e;
  e.kind = kind;
  e.t = t;
  e.message = std::move(message);
  e.warning = warning;
  events_.push_back(std::move(e));
}

}  // namespace abcd::canopen
