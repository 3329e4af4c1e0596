// The NMT master and configuration manager (CiA 302 style) for one node, as pure logic: fed
// with the node's boot-up, heartbeats, EMCYs and SDO answers and with the time, it answers
// with the frames to send (SDO requests, NMT commands) and its next wake-up, and reports
// what happened as events.
//
// A boot of the node runs at start(), at a boot-up message, at a heartbeat reporting a state
// other than operational after the node was configured, and when a lost node's heartbeat
// returns: the identity checks (0x1000, 0x1018 sub 1 and 2, as configured), the
// configuration's writes (a refused one is reported and the boot goes on), the upload of the
// digital inputs, then NMT start. A node that does not answer an SDO of a boot is tried again
// after 1 s, 2 s, 4 s ... up to 10 s, for ever. With NMT commands off ("watch only": another
// master owns the network) it sends nothing at all, not even an SDO read, which would
// collide with that master's transfers on the same SDO channel; it only tracks the node.
//
// A node whose configuration writes a guard time and a life time factor (0x100C, 0x100D)
// and no heartbeat is node-guarded once booted: a remote request on 0x700 + n every guard
// time, each answer the NMT state with a toggle bit that alternates (an answer with the
// toggle of the last one is not taken as one), and the node lost after guard time times life
// time factor without an answer, as a silent heartbeat would be.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "abcd/can/frame.hpp"
#include "abcd/canopen/configuration.hpp"
#include "abcd/canopen/emcy.hpp"
#include "abcd/canopen/protocol.hpp"
#include "abcd/canopen/sdo_client.hpp"
#include "abcd/core/types.hpp"

namespace abcd::canopen {

enum class NodeState : std::uint8_t {
  kUnknown,  // nothing heard yet, or the node went silent
  kBootUp,
  kPreOperational,
  kOperational,  // reported by its heartbeat, or commanded by this master's NMT start
  kStopped,
  kConfiguring,  // this master is booting it
};
[[nodiscard]] std::string_view to_string(NodeState state);

struct NodeManagerConfig {
  NodeId node = 1;
  // false: watch only; no NMT command and no SDO transfer is sent.
  bool nmt_commands = true;
  // The checks of the boot: 0x1000's low 16 bits (the device profile, 401 for a CiA 401
  // module) and 0x1018 sub 1 and 2. A node that fails one is not configured nor started.
  std::optional<std::uint16_t> device_profile;
  std::optional<std::uint32_t> vendor_id;
  std::optional<std::uint32_t> product_code;
  std::vector<ObjectWrite> configuration;
  // The sub-index of 0x6000 read after the writes; nullopt reads nothing.
  std::optional<std::uint8_t> inputs_subindex = 1;
  // The heartbeat consumer time. 0 derives it: heartbeat_multiplier times the producer
  // time that `configuration` writes to 0x1017 (none when it writes none or 0, or when the
  // node refuses it).
  Seconds heartbeat_timeout = 0.0;
  double heartbeat_multiplier = 3.0;
  Seconds sdo_timeout = 0.5;
  Seconds retry_first = 1.0;
  Seconds retry_max = 10.0;
  // A heartbeat sent before the node took the NMT start still says pre-operational; one
  // this soon after the start is not taken for a fall back.
  Seconds start_grace = 0.1;
  friend bool operator==(const NodeManagerConfig&, const NodeManagerConfig&) = default;
};

struct NodeEvent {
  enum class Kind : std::uint8_t {
    kStateChanged,
    kIdentityMismatch,  // a check of the boot failed: the node is left alone
    kObjectRefused,     // a configuration write was aborted (abort_code), or not answered
    kObjectWritten,     // a write of update_object() while running was confirmed
    kInputsRead,        // inputs holds 0x6000's byte
    kInputsUnread,      // the upload of 0x6000 was aborted (abort_code)
    kBootDone,          // configured, and started unless watching only
    kNotAnswering,      // an SDO of a boot timed out: the boot is tried again later
    kHeartbeatLost,
    kHeartbeatBack,
    kEmcy,       // emcy holds it
    kMalformed,  // a frame of the node that CiA 301 does not allow
  };
  Kind kind = Kind::kStateChanged;
  Seconds t = 0.0;
  std::string message;  // "node 5: ..." for the journal
  bool warning = false;
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::uint32_t abort_code = 0;
  std::optional<Emcy> emcy;
  std::optional<std::uint8_t> inputs;
};

class NodeManager {
 public:
  explicit NodeManager(NodeManagerConfig config);

  // The master starts: boots the node, or only watches it.
  void start(Seconds t);
  // Takes the node's frames (0x700+n, 0x080+n, 0x580+n); false for any other frame.
  bool on_frame(Seconds t, const can::Frame& frame);
  void on_tick(Seconds t);
  // Reads the digital inputs again (0x6000 at the configured sub-index), reported as
  // kInputsRead or kInputsUnread like the boot's read, but never booting the node again.
  // For after the bus was away (the interface down, a bus-off): a TPDO the node sent
  // meanwhile is lost, and a node whose inputs come on change only would not send them
  // again before they change. The read goes out at the node's next operational heartbeat
  // (at once when its heartbeat is not watched), after the one under way if there is one.
  // Only for a node this master configured and runs and whose heartbeat is not lost (a boot
  // reads them anyway); returns whether the inputs will be read.
  bool read_inputs_again(Seconds t);
  // The configuration's write of `write`'s object (index and sub-index) takes its value
  // from now on: every boot writes it, and a node running now gets it by SDO at once (after
  // the transfer under way). An object the configuration does not write is added to it.
  // A value whose write the running node refused or did not answer is sent again. Returns
  // whether anything is to be written.
  bool update_object(Seconds t, const ObjectWrite& write);
  [[nodiscard]] Seconds next_wakeup() const;
  [[nodiscard]] std::vector<can::Frame> take_outgoing();
  [[nodiscard]] std::vector<NodeEvent> take_events();

  [[nodiscard]] NodeState state() const { return state_; }
  // A check of the boot failed: the node is left alone, whatever it reports, until its next
  // boot-up.
  [[nodiscard]] bool rejected() const { return phase_ == Phase::kRejected; }
  // What the last heartbeat or boot-up said, whatever this master is doing.
  [[nodiscard]] std::optional<NmtState> reported_state() const { return reported_; }
  // A frame came from the node since it was last found silent.
  [[nodiscard]] bool alive() const { return alive_; }
  [[nodiscard]] Seconds last_sign_of_life() const { return last_sign_of_life_; }
  // The last value read from 0x6000, at a boot or by read_inputs_again().
  [[nodiscard]] std::optional<std::uint8_t> inputs() const { return inputs_; }
  // The heartbeat consumer time in force; kNever when the node's heartbeat is not watched.
  [[nodiscard]] Seconds heartbeat_timeout() const { return consumer_timeout_; }
  // The guard time of the node guarding in force; kNever when the node is not guarded.
  [[nodiscard]] Seconds guard_time() const { return guard_time_; }
  // As configured: what a reload compares. The boot writes configuration(), which
  // update_object() changes.
  [[nodiscard]] const NodeManagerConfig& config() const { return config_; }
  [[nodiscard]] const std::vector<ObjectWrite>& configuration() const { return configuration_; }

 private:
  enum class Phase : std::uint8_t { kIdle, kWatching, kBooting, kRetryWait, kRunning, kRejected };
  enum class StepKind : std::uint8_t { kDeviceType, kVendor, kProduct, kWrite, kInputs };
  struct Step {
    StepKind kind = StepKind::kWrite;
    std::size_t write = 0;  // into config_.configuration
  };

  void on_heartbeat(Seconds t, const can::Frame& frame);
  // A guarded node's answer: whether it is one to take (its toggle bit alternated).
  bool take_guarding_answer(Seconds t, std::uint8_t byte);
  void guard(Seconds t);
  [[nodiscard]] bool guarding() const { return phase_ == Phase::kRunning && guard_time_ != kNever; }
  // The guard time and life time this boot's accepted writes set; nullopt: not guarded.
  [[nodiscard]] std::optional<std::pair<Seconds, Seconds>> derived_guarding() const;
  void on_boot_up(Seconds t);
  void on_reported_state(Seconds t, NmtState reported);
  void on_emcy(Seconds t, const can::Frame& frame);
  void boot(Seconds t, std::string_view reason);
  void run_step(Seconds t);
  void handle(Seconds t, const SdoResult& result);
  void check_identity(Seconds t, const Step& step, const SdoResult& result);
  void report_inputs(Seconds t, const SdoResult& result);
  void start_wanted_read(Seconds t);
  void start_pending_write(Seconds t);
  void report_written(Seconds t, const SdoResult& result);
  void finish_boot(Seconds t);
  void give_up_for_now(Seconds t, const SdoResult& result);
  // Moves the SDO client's frames and results on, in order, until it has nothing new.
  void pump(Seconds t);
  void send_nmt(NmtCommand command);
  void set_state(Seconds t, NodeState state, std::string_view why = {});
  void event(Seconds t, NodeEvent::Kind kind, std::string message, bool warning = false);
  void sign_of_life(Seconds t);
  [[nodiscard]] Seconds derived_heartbeat_timeout(bool refused) const;
  [[nodiscard]] bool heartbeat_watched() const;
  [[nodiscard]] std::string prefix() const;

  NodeManagerConfig config_;
  std::vector<ObjectWrite> configuration_;   // config_.configuration, as update_object() left it
  std::vector<ObjectWrite> pending_writes_;  // update_object()'s, for the running node
  std::optional<ObjectWrite> writing_;       // the one under way
  std::vector<ObjectWrite> failed_writes_;   // of those, refused or unanswered since the boot
  SdoClient sdo_;
  Phase phase_ = Phase::kIdle;
  NodeState state_ = NodeState::kUnknown;
  std::optional<NmtState> reported_;
  bool alive_ = false;
  Seconds last_sign_of_life_ = -kNever;
  std::optional<std::uint8_t> inputs_;
  bool inputs_wanted_ = false;  // read_inputs_again() asked, the read not yet started

  std::vector<Step> plan_;
  std::size_t step_ = 0;
  std::size_t refused_ = 0;
  bool heartbeat_refused_ = false;
  bool guarding_refused_ = false;
  Seconds started_at_ = -kNever;  // when NMT start went out
  Seconds retry_delay_ = 0.0;
  Seconds retry_at_ = kNever;

  Seconds consumer_timeout_ = kNever;
  Seconds last_heartbeat_ = -kNever;
  bool lost_ = false;

  Seconds guard_time_ = kNever;
  Seconds next_guard_ = kNever;
  std::optional<std::uint8_t> expected_toggle_;  // unknown until the first answer

  std::vector<can::Frame> outgoing_;
  std::vector<NodeEvent> events_;
};

// The NMT node control frame (CiA 301, 7.2.8.3.1): 0x000 {command, node} (node 0: all).
[[nodiscard]] can::Frame nmt_frame(NmtCommand command, NodeId node);
// The node guarding request (CiA 301, 7.2.8.3.2.1): a remote frame on 0x700 + n, 1 byte.
[[nodiscard]] can::Frame guarding_request(NodeId node);

}  // namespace abcd::canopen
