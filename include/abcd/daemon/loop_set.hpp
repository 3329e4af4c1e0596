// The daemon's loops on one bus, fed with frames and times.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "abcd/can/frame.hpp"
#include "abcd/can/socket.hpp"
#include "abcd/canopen/heartbeat_producer.hpp"
#include "abcd/canopen/node_manager.hpp"
#include "abcd/daemon/config.hpp"
#include "abcd/daemon/frames.hpp"
#include "abcd/daemon/loop.hpp"
#include "abcd/daemon/nodes.hpp"
#include "abcd/daemon/state_file.hpp"

namespace abcd::daemon {

// safe_output: learned writes a node's error value at most this often.
inline constexpr Seconds kFaultValueInterval = 60.0;

struct LogEvent {
  std::string loop;
  std::string phase;
  std::string message;
  bool warning = false;
};

// The daemon's loops on one bus, everything decided at the frame level: which frame
// belongs to which loop (its own output identifiers arriving mean a second controller), when
// each PumpSetpoint and AbcdStatus goes out and what it holds, what is worth a log line, and
// what of the learned state is worth writing. It is also the NMT master of the loops'
// CANopen nodes (one canopen::NodeManager each), and tells each loop what its node does.
// The runner (runner.hpp) moves frames, time and signals in and out.
class LoopSet {
 public:
  explicit LoopSet(const DaemonConfig& config);

  // Starts every loop; one that has an entry in `warm` (by name; checked with
  // entry_problem() beforehand) begins from what it learned before the restart, and one that
  // has an entry in `counted` continues counting from its counters and its pumps' (a station
  // that starts cold keeps its pumps' counters and latched faults).
  // `now_unix` dates the entries, for AbcdCounters (0: unknown).
  void start(Seconds t, const std::map<std::string, LoopState>& warm = {},
             const std::map<std::string, LoopState>& counted = {}, std::int64_t now_unix = 0);
  // The random draws of the loops' restart delays (LoopParams::restart_delay) at start():
  // the runner's from the system's entropy, a test's fixed.
  void set_restart_seed(std::uint64_t seed) { restart_seed_ = seed; }
  // Starts in place of `previous` after a reload: a loop whose configuration did not change
  // continues as it was; one whose plant-shaping part (name, signals, actuator) did not
  // change starts warm from what it learned; the others start cold.
  void take_over(const LoopSet& previous, Seconds t);
  void on_frame(Seconds t, const can::Frame& frame);
  void on_bus_error(Seconds t, const can::BusError& error);
  // The kernel dropped frames for this socket: what was measured around now is not trusted.
  void on_drops(Seconds t);
  void on_interface(Seconds t, bool up);
  void on_tick(Seconds t);

  [[nodiscard]] Seconds next_wakeup() const;
  // The frames due now, in order; clear_outgoing() once they are sent. The storage is kept,
  // so that steady traffic costs no allocation. Each event's PumpSetpoints come before its
  // AbcdStatus, AbcdCounters and AbcdAlarm frames.
  [[nodiscard]] const std::vector<can::Frame>& outgoing();
  void clear_outgoing() { outgoing_.clear(); }
  // Moves the frames due now into `into` (cleared first), whose storage the set keeps for the
  // next ones: sending them may queue more (a lost interface puts the pumps at their safe
  // outputs) without touching the frames being sent.
  void take_outgoing(std::vector<can::Frame>& into);
  // The same, without the last event's reports (AbcdStatus, AbcdCounters, AbcdAlarm and their
  // log lines), which take_outgoing() composes next: the pump frames that answer a switch
  // change can go out before a single report is built.
  void take_outgoing_before_reports(std::vector<can::Frame>& into) {
    into.clear();
    into.swap(outgoing_);
  }
  [[nodiscard]] std::vector<LogEvent> take_log();
  // The last frames before stopping: every pump at its safe output.
  [[nodiscard]] std::vector<can::Frame> safe_frames() const;
  // Whether what the loops learned changed since the last snapshot: a new or corrected
  // model, or one forgotten by a relearn.
  [[nodiscard]] bool learned_changed() const;
  // Whether any loop has a model: only those have an entry in the state file.
  [[nodiscard]] bool has_learned() const;
  // Everything worth keeping, `t` being now on the daemon's clock and `now_unix` the same
  // instant in Unix time; clears learned_changed().
  [[nodiscard]] StateFile snapshot(Seconds t, std::int64_t now_unix);
  // The last snapshot did not reach the disk: learned_changed() until the next one.
  void mark_unsaved() { unsaved_ = true; }
  // systemd's STATUS= line, written into `line` (whose capacity is reused).
  void write_status_line(std::string& line) const;
  [[nodiscard]] std::string status_line() const {
    std::string line;
    write_status_line(line);
    return line;
  }
  [[nodiscard]] std::size_t size() const { return loops_.size(); }
  [[nodiscard]] const Loop& loop(std::size_t i) const { return loops_[i].logic; }
  [[nodiscard]] std::size_t node_count() const { return nodes_.size(); }
  [[nodiscard]] const canopen::NodeManager& node(std::size_t i) const { return nodes_[i].manager; }
  [[nodiscard]] const std::optional<canopen::HeartbeatProducer>& heartbeat() const {
    return heartbeat_;
  }
  [[nodiscard]] std::uint64_t rejected_frames() const { return rejected_; }
  // The frame identifiers the daemon reads: the kernel filter.
  [[nodiscard]] std::vector<can::Filter> filters() const;

 private:
  // The last value each switch signal carried: one frame may carry only one of them.
  struct SwitchMemory {
    std::optional<bool> lower;
    std::optional<bool> upper;
    AlarmFloats floats;
    DriveContacts contacts;
  };
  // When this loop's frames go out next, and what the last ones said.
  struct SendSchedule {
    double setpoint_sent = -1.0;
    std::vector<double> pump_sent;  // each pump's share of it (a station's idle ones: none)
    Seconds next_setpoint = 0.0;
    Seconds next_status = 0.0;
    std::optional<StatusPhase> phase_sent;
    std::optional<std::uint8_t> alarms_sent;
    std::optional<std::uint8_t> drive_sent;  // AbcdAlarm.Drive, like alarms_sent
    std::uint8_t diagnosis_sent = 0;         // not cleared with each status, unlike alarms_sent
    std::size_t counters_sent = 0;           // AbcdCounters pages, for the rotation
  };
  // What the loop learned, as the state file sees it.
  struct LearnedRecord {
    // The model as schedule_setpoint() last saw it, and since when (daemon clock).
    std::optional<control::LearnedModel> current;
    Seconds current_since = 0.0;
    // What the state file holds for this loop; for an entry loaded at start, when it was
    // learned (Unix time).
    std::optional<control::LearnedModel> kept;
    std::optional<std::int64_t> learned_unix;
    std::uint64_t learned_from_cycles = 0;
    // When the current model was learned (daemon clock); empty: no model, or unknown.
    std::optional<Seconds> learned_since;
  };
  struct RunningLoop {
    LoopConfig config;
    Loop logic;
    SwitchMemory switches;
    SendSchedule schedule;
    LearnedRecord learned;
    std::vector<std::size_t> pump_frames;  // each pump's, into pump_frames_
    // The frame with the run-enable (the pump's, or one of its own); none without one.
    std::optional<std::size_t> run_enable_frame;
    std::optional<std::size_t> node;  // into nodes_
    // Each station pump's module, into nodes_: the loop's `node` but for a module of its own.
    std::vector<std::optional<std::size_t>> pump_nodes;
    // safe_output: learned: the error value (raw) last given to the node, and when the next
    // may go (the node's flash or EEPROM is not written at every small correction).
    std::optional<std::int32_t> fault_value = std::nullopt;
    Seconds next_fault_value = 0.0;
    // A station's pump whose output holds the safe output in the node's error values.
    std::size_t fault_duty = 0;
    // Built once: every frame is tried against them.
    can::Signal own_status = frames::status_phase(config.index);
    can::Signal command = frames::command(config.index);
  };
  // One frame per pump identifier: loops on one node's analog outputs share it, and so do
  // the run-enables with that identifier; a run-enable elsewhere has a frame of its own.
  struct PumpOutput {
    std::size_t loop = 0;
    std::size_t pump = 0;
  };
  struct PumpFrame {
    can::Frame frame;
    std::vector<PumpOutput> outputs;
    std::vector<std::size_t> run_enables;  // loops whose run-enable bit it carries
    bool due = false;
  };
  struct ManagedNode {
    canopen::NodeManager manager;
    std::vector<std::size_t> loops;
    // The node refused the TPDO event timer: its inputs come on change only, and its
    // heartbeat is what says that silence means "no change".
    bool inputs_on_change_only = false;
    // The node refused at this boot its RPDO deadline, its heartbeat consumer entry for
    // abcd's heartbeat, its guard time or life time factor: those do not make it fail safe.
    bool deadline_refused = false;
    bool consumer_refused = false;
    bool guarding_refused = false;
    CanopenConfig settings{};
    // A station pump's module of its own drives these pumps and reads their fault contacts;
    // it is their failure (gone, in error) that it reports, not its loops'.
    std::vector<StationPump> pumps{};
    bool was_usable = false;  // since its last boot: a module not up yet has not failed
    // Up at least once since abcd started: one that does not answer before (slower to boot
    // after a power return than abcd) keeps its pumps out only until it is up.
    bool ever_usable = false;
  };

  // The switches as last heard, to the loop, once both control switches have been.
  static void feed_switches(RunningLoop& loop, Seconds t);
  // A loop whose configuration is unchanged by a reload goes on as `old` was.
  static void continue_as(RunningLoop& loop, const RunningLoop& old);
  // A node after a reload: as it was, if its configuration did not change; else booted anew.
  void take_over_node(ManagedNode& node, const LoopSet& previous, Seconds t);
  // Queues the pump frames that are due or whose value changed and records model changes;
  // the reports (AbcdStatus, AbcdCounters, AbcdAlarm, log lines) wait for flush_reports().
  void publish(Seconds t);
  // Marks the loop's pump frame due if its output changed or its repetition is due; records
  // a model change.
  void schedule_setpoint(RunningLoop& loop, Seconds t);
  // The loop's AbcdStatus, AbcdCounters and AbcdAlarm frames and its log lines.
  void queue_reports(RunningLoop& loop, Seconds t);
  // Queues the reports of the last publish(), if not yet done. Every event handler calls it
  // first, so that an event's reports say what that event left, not what the next one did.
  void flush_reports();
  // Each returns whether the frame was one of the loop's.
  bool take_switch_frame(RunningLoop& loop, Seconds t, const can::Frame& frame);
  // A station pump's fault contacts in the frame; false: none, or the frame is too short.
  bool take_pump_faults(RunningLoop& loop, Seconds t, const can::Frame& frame);
  bool take_command_frame(RunningLoop& loop, Seconds t, const can::Frame& frame);
  bool take_own_frame(RunningLoop& loop, Seconds t, const can::Frame& frame);
  static void restart_schedule(RunningLoop& loop, Seconds t);
  void build_pump_frames();
  // The pump frame with this identifier, made `length` bytes long at least; its index.
  std::size_t pump_frame_for(const can::Signal& signal, std::size_t length);
  void queue_pump_frames(Seconds t);
  [[nodiscard]] can::Frame pump_frame(const PumpFrame& pump, bool safe) const;
  // Feeds a node's frame to its manager; whether it was the node's.
  bool take_node_frame(ManagedNode& node, Seconds t, const can::Frame& frame);
  // Moves a manager's frames out and applies what it reports to the node's loops.
  void drain(ManagedNode& node, Seconds t);
  void apply(ManagedNode& node, Seconds t, const canopen::NodeEvent& event);
  // The same for the station pumps on a module of their own: a module that is gone, fails its
  // boot or reports an error faults them; its inputs carry their fault contacts.
  void apply_to_pumps(ManagedNode& node, Seconds t, const canopen::NodeEvent& event);
  // The frame of inputs a node's boot read (kInputsRead), as its TPDO would carry them.
  [[nodiscard]] static can::Frame inputs_frame(const ManagedNode& node,
                                               const canopen::NodeEvent& event);
  void on_object_refused(ManagedNode& node, Seconds t, const canopen::NodeEvent& event);
  void retry_error_value(const ManagedNode& node, Seconds t, unsigned channel);
  void start_node(ManagedNode& node, Seconds t);
  // Whether the node puts the pump at its fault value by itself when abcd's frames stop:
  // an RPDO deadline, a heartbeat consumer of abcd's heartbeat, or life guarding.
  [[nodiscard]] bool fails_safe(const ManagedNode& node) const;
  // Whether the node's boot writes `index` sub 0 or 1 (an object of CiA 301's supervision).
  [[nodiscard]] static bool plan_writes(const ManagedNode& node, std::uint16_t index);
  // The node's EDS has no writable TPDO event timer: its switches come on change only.
  [[nodiscard]] static bool without_event_timer(const ManagedNode& node);
  // safe_output: learned: gives the loop's node the loop's safe output as its error value,
  // when it changed and the last one is old enough.
  void update_fault_value(RunningLoop& loop, Seconds t);
  void update_station_fault_values(RunningLoop& loop, Seconds t);
  [[nodiscard]] static std::size_t duty_of(const RunningLoop& loop);
  // Where the duty pump's error value lives: its node (into nodes_) and analog output.
  struct ErrorValuePlace {
    std::size_t node = 0;
    unsigned channel = 0;
  };
  [[nodiscard]] static std::optional<ErrorValuePlace> duty_error_value_at(const RunningLoop& loop);
  // The raw error value the loop wants its node to hold; nullopt: not safe_output: learned.
  [[nodiscard]] static std::optional<std::int32_t> wanted_fault_value(const RunningLoop& loop);
  // While abcd's own bus is gone (its interface down, bus-off), a pump module's silence is
  // no failure of the module; after it, each module is judged from what it is then.
  void forget_usable_pump_modules();
  // The bus is back: what the nodes sent while it was away is lost, their inputs are read.
  void read_inputs_again(Seconds t);
  // Configured and running: a node whose identity check failed is not, whatever it reports.
  [[nodiscard]] static bool usable(const ManagedNode& node);
  // "node 5", as the node manager's journal lines begin.
  [[nodiscard]] static std::string label(const ManagedNode& node);
  [[nodiscard]] static can::Frame status_frame(const RunningLoop& loop);
  [[nodiscard]] static can::Frame counters_frame(const RunningLoop& loop, Seconds t);
  [[nodiscard]] static can::Frame flows_frame(const RunningLoop& loop);

  std::vector<RunningLoop> loops_;
  std::vector<PumpFrame> pump_frames_;
  std::vector<ManagedNode> nodes_;
  // abcd's own heartbeat, for the modules' heartbeat consumers; none when heartbeat_ms is 0
  // or abcd is the NMT master of no node.
  std::optional<canopen::HeartbeatProducer> heartbeat_;
  std::vector<can::Frame> outgoing_;
  std::vector<LogEvent> log_;
  std::optional<Seconds> reports_pending_at_;  // publish()'s time, until flush_reports()
  std::uint64_t rejected_ = 0;
  std::uint64_t restart_seed_ = 0;
  bool bus_problem_ = false;
  bool unsaved_ = false;
};

}  // namespace abcd::daemon
