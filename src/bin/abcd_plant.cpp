// abcd-plant: the plant emulator on a CAN interface (docs/emulator.md).
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <string>
#include <string_view>

#include "abcd/can/socket.hpp"
#include "abcd/canopen/cia401_device.hpp"
#include "abcd/programs/exit_codes.hpp"
#include "abcd/protocol/identifiers.hpp"
#include "abcd/sim/emulator.hpp"
#include "abcd/util/clock.hpp"
#include "abcd/util/reactor.hpp"

namespace {

struct Options {
  std::string scenario;
  std::string second_scenario;
  std::string interface;
  unsigned node_id = 1;
  unsigned analog_output = 1;
  bool level_frame = false;
  unsigned level_period_ms = abcd::protocol::kPlantLevel.cycle_ms;
  std::string log;
  double speed = 1.0;
  double duration = 0.0;
  abcd::canopen::Cia401Profile profile = abcd::canopen::Cia401Profile::kFull;
  bool run_enable = false;
  bool drive_feedback = false;
  std::vector<unsigned> pump_nodes;
};

// Writes the emulator's samples to `path` as CSV (--log).
void log_samples(abcd::sim::PlantEmulator& emulator, std::ofstream& log, const std::string& path) {
  log.open(path);
  if (!log) throw std::runtime_error("cannot write log file " + path);
  log << "t,u,y,s1,s2,energy_J" << (emulator.tanks() > 1 ? ",u2,y2,s3,s4,energy2_J" : "") << '\n';
  log.precision(10);
  emulator.set_observer([&log](const abcd::sim::EmulatorSample& s) {
    log << s.t << ',' << s.input << ',' << s.level << ',' << (s.reported.lower ? 1 : 0) << ','
        << (s.reported.upper ? 1 : 0) << ',' << s.energy_J;
    if (const auto& t = s.second_tank) {
      log << ',' << t->input << ',' << t->level << ',' << (t->reported.lower ? 1 : 0) << ','
          << (t->reported.upper ? 1 : 0) << ',' << t->energy_J;
    }
    log << '\n';
  });
}

void print_status(const Options& o, const abcd::sim::PlantEmulator& emulator, bool interface_down,
                  bool queue_full) {
  const auto s = emulator.reported();
  const std::string_view state = abcd::canopen::to_string(emulator.device().state());
  std::printf("\r%s %.*s t=%9.1f s  y=%8.2f  u=%6.3f  s1=%d s2=%d  E=%.4f kWh%s%s   ",
              o.interface.c_str(), static_cast<int>(state.size()), state.data(), emulator.now(),
              emulator.level(), emulator.input(), s.lower ? 1 : 0, s.upper ? 1 : 0,
              emulator.energy_J() / 3.6e6, interface_down ? "  [interface down]" : "",
              queue_full ? "  [tx queue full]" : "");
  if (emulator.tanks() > 1) {
    const auto s2 = emulator.reported(1);
    std::printf("| y2=%8.2f  u2=%6.3f  s3=%d s4=%d   ", emulator.level(1), emulator.input(1),
                s2.lower ? 1 : 0, s2.upper ? 1 : 0);
  }
  (void)std::fflush(stdout);  // a status line that does not show is no error
}

abcd::sim::EmulatorOptions emulator_options(const Options& o) {
  abcd::sim::EmulatorOptions options;
  options.node_id = o.node_id;
  options.analog_output = o.analog_output;
  options.speed = o.speed;
  options.level_frame = o.level_frame;
  options.level_period = o.level_period_ms / 1000.0 * o.speed;
  options.profile = o.profile;
  options.run_enable = o.run_enable;
  options.drive_feedback = o.drive_feedback;
  options.pump_modules = o.pump_nodes;
  return options;
}

abcd::can::SocketOptions socket_options(const Options& o) {
  namespace canopen = abcd::canopen;
  // What the CiA 401 module takes: NMT, its SDO requests, its RPDOs, remote requests of its
  // TPDO1, every node's heartbeat (its consumer's entries may name any), the master's node
  // guarding requests; and the emulator's PlantCommand.
  abcd::can::SocketOptions options;
  options.filters = {{canopen::kNmtId, false},
                     {canopen::kHeartbeatBase, false, abcd::protocol::kFunctionCodeMask}};
  // The same for each station pump's module of its own.
  std::vector<unsigned> nodes{o.node_id};
  nodes.insert(nodes.end(), o.pump_nodes.begin(), o.pump_nodes.end());
  for (const unsigned node : nodes) {
    const auto n = static_cast<canopen::NodeId>(node);
    for (const abcd::can::Filter& f :
         {abcd::can::Filter{canopen::sdo_request_id(n), false},
          abcd::can::Filter{canopen::kRpdo1Base + n, false},
          abcd::can::Filter{canopen::kRpdo2Base + n, false},
          abcd::can::Filter{canopen::kTpdo1Base + n, false, 0, true},
          abcd::can::Filter{canopen::heartbeat_id(n), false, 0, true},
          abcd::can::Filter{abcd::can::layout::plant_fault(node).id, true}}) {
      options.filters.push_back(f);
    }
  }
  options.error_frames = false;
  return options;
}

// The emulator on its CAN interface, driven by one reactor. Plant time runs `speed` times
// faster than the monotonic clock, from 0 at start-up.
class PlantOnBus {
 public:
  PlantOnBus(const Options& o, const abcd::sim::Scenario& scenario,
             std::optional<abcd::sim::Scenario> second_tank)
      : o_(o),
        emulator_(scenario, emulator_options(o), std::move(second_tank)),
        socket_(o.interface, socket_options(o)) {
    if (!o.log.empty()) log_samples(emulator_, log_, o.log);
    origin_ = abcd::util::monotonic_now();
  }
  PlantOnBus(const PlantOnBus&) = delete;
  PlantOnBus& operator=(const PlantOnBus&) = delete;

  int run() {
    abcd::util::Reactor reactor;
    reactor.on_signals({SIGINT, SIGTERM}, [&](int) { reactor.stop(0); });
    reactor.on_signals(
        {SIGUSR1}, [this](int) { emulator_.power_blip(plant_time(abcd::util::monotonic_now())); });
    // A re-opened socket has a new descriptor: the reactor asks for it before every wait.
    reactor.watch([this] { return socket_.fd(); }, [this] { receive_all(); });
    reactor.on_timer([this] { return next_wakeup(); }, [this] { on_timer(); });
    reactor.after_each([&] {
      flush();
      if (o_.duration > 0.0 && emulator_.now() >= o_.duration) {
        reactor.stop(0);
      } else if (terminal_ && emulator_.now() - last_status_ >= o_.speed * 0.5) {
        last_status_ = emulator_.now();
        print_status(o_, emulator_, interface_down_, queue_full_ > 0);
      }
    });

    emulator_.start(0.0);
    flush();
    const int code = reactor.run();
    if (terminal_) std::cout << '\n';
    return code;
  }

 private:
  [[nodiscard]] abcd::Seconds plant_time(std::chrono::nanoseconds monotonic) const {
    return std::chrono::duration<double>(monotonic - origin_).count() * o_.speed;
  }

  [[nodiscard]] std::chrono::nanoseconds monotonic_at(abcd::Seconds t) const {
    if (!std::isfinite(t)) return std::chrono::nanoseconds::max();
    return origin_ + std::chrono::duration_cast<std::chrono::nanoseconds>(
                         std::chrono::duration<double>(t / o_.speed));
  }

  void receive_all() {
    for (;;) {
      const auto r = socket_.receive();
      if (r.status == abcd::can::ReceiveStatus::kNoFrame) return;
      if (r.status == abcd::can::ReceiveStatus::kInterfaceDown) {
        interface_down_ = true;
        return;
      }
      const auto at = abcd::util::realtime_to_monotonic(r.received.timestamp);
      emulator_.on_frame(plant_time(at), r.received.frame);
    }
  }

  [[nodiscard]] std::chrono::nanoseconds next_wakeup() const {
    abcd::Seconds next = emulator_.next_wakeup();
    if (interface_down_) next = std::min(next, emulator_.now() + o_.speed);  // retry each second
    if (o_.duration > 0.0) next = std::min(next, o_.duration);
    return monotonic_at(next);
  }

  void on_timer() {
    if (interface_down_ && socket_.reopen()) interface_down_ = false;
    emulator_.on_timer(plant_time(abcd::util::monotonic_now()));
  }

  void flush() {
    for (const auto& frame : emulator_.take_outgoing()) {
      const auto status = socket_.send(frame);
      if (status == abcd::can::SendStatus::kQueueFull) ++queue_full_;
      if (status == abcd::can::SendStatus::kInterfaceDown) interface_down_ = true;
    }
  }

  const Options& o_;
  abcd::sim::PlantEmulator emulator_;
  abcd::can::CanSocket socket_;
  std::ofstream log_;
  std::chrono::nanoseconds origin_{};
  bool terminal_ = isatty(STDOUT_FILENO) == 1;
  std::uint64_t queue_full_ = 0;
  bool interface_down_ = false;
  abcd::Seconds last_status_ = -1.0;
};

int run(const Options& o) {
  const abcd::sim::Scenario scenario = abcd::sim::load_scenario(o.scenario);
  std::optional<abcd::sim::Scenario> second_tank;
  if (!o.second_scenario.empty()) second_tank = abcd::sim::load_scenario(o.second_scenario);
  return PlantOnBus(o, scenario, std::move(second_tank)).run();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "abcd-plant: emulates a tank with two float switches and a pump behind a CiA 401 I/O "
      "module on a CAN bus"};
  app.set_version_flag("--version", "abcd-plant " ABCD_VERSION);
  Options o;
  bool eds = false;
  app.add_flag("--eds", eds, "print the emulated module's EDS (CiA 306) for --node-id and exit");
  app.add_option("scenario", o.scenario, "scenario YAML file (as for abcd-sim)")
      ->check(CLI::ExistingFile);
  app.add_option("-i,--interface", o.interface, "CAN interface, e.g. can0 or vcan0");
  app.add_option("--node-id", o.node_id, "CANopen node-ID of the emulated I/O node")
      ->check(CLI::Range(abcd::protocol::kFirstNodeId, abcd::protocol::kLastNodeId));
  app.add_option("--second-scenario", o.second_scenario,
                 "a second tank on the same module: its pump at the next analog output, its "
                 "switches digital inputs 4 and 5")
      ->check(CLI::ExistingFile);
  app.add_option("--pump-node", o.pump_nodes,
                 "a station scenario's pumps after the first on modules of their own, with "
                 "these node-IDs (repeat): each on its analog output 1, its fault contact on "
                 "its input bit 4 + its place; PlantCommand to that node-ID reboots (5), "
                 "silences (4), trips its pump (11) or resets it (0)")
      ->check(CLI::Range(abcd::protocol::kFirstNodeId, abcd::protocol::kLastNodeId));
  app.add_option("--analog-output", o.analog_output,
                 "the module's analog output (0x6411 sub) that drives the pump")
      ->check(CLI::Range(1, 4));
  app.add_option("--profile", o.profile,
                 "the module's supervision objects: full (RPDO deadline, heartbeat producer and "
                 "consumer, node guarding), no-deadline (no RPDO deadline, no guarding), "
                 "guarding-only (node guarding, no heartbeat, no RPDO deadline)")
      ->transform(CLI::CheckedTransformer(
          std::map<std::string, abcd::canopen::Cia401Profile>{
              {"full", abcd::canopen::Cia401Profile::kFull},
              {"no-deadline", abcd::canopen::Cia401Profile::kNoDeadline},
              {"guarding-only", abcd::canopen::Cia401Profile::kGuardingOnly}},
          CLI::ignore_case));
  app.add_flag("--run-enable", o.run_enable,
               "the first pump's drive runs only while digital output 0x6200 sub 1 bit 0 is set");
  app.add_flag("--drive-feedback", o.drive_feedback,
               "the first pump's drive contacts as digital inputs: bit 6 running, bit 7 fault "
               "(PlantCommand 11 trips it)");
  app.add_flag("--level-frame", o.level_frame, "also send the continuous level (PlantLevel)");
  app.add_option("--level-period-ms", o.level_period_ms, "PlantLevel repetition in ms")
      ->check(CLI::Range(1, 60000));
  app.add_option("--log", o.log, "write t, u, y, s1, s2, energy as CSV");
  app.add_option("--speed", o.speed, "plant time per second of real time")
      ->check(CLI::Range(0.01, 1000.0));
  app.add_option("--duration", o.duration, "stop after this much plant time (s); 0: never")
      ->check(CLI::NonNegativeNumber);
  try {
    app.parse(argc, argv);
    if (!eds && (o.scenario.empty() || o.interface.empty())) {
      throw CLI::RequiredError(o.scenario.empty() ? "scenario" : "--interface");
    }
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : abcd::programs::kExitUsage;
  }
  if (eds) {
    abcd::canopen::Cia401Options device;
    device.node_id = static_cast<abcd::canopen::NodeId>(o.node_id);
    abcd::canopen::Cia401Device module(abcd::canopen::with_profile(device, o.profile));
    module.power_on(0.0);  // its dictionary as it comes out of its box
    std::cout << module.eds();
    return 0;
  }
  return abcd::programs::exit_code_of("abcd-plant", [&] { return run(o); });
}
