// abcd-soak: abcd against three CiA 401 modules (abcd-plant, a tank on node 1 and a sump with
// a two-pump station on node 2, its second pump on node 3's module) on a vcan bus for a given time,
// with faults from a seeded random schedule, and the invariants of docs/testbed.md, "Soak test"
// judged all along from the bus and the files.
#include <linux/can.h>
#include <linux/can/error.h>
#include <sys/socket.h>
#include <unistd.h>

#include <net/if.h>
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <thread>

#include "../unit/canopen_frames.hpp"
#include "abcd/can/layout.hpp"
#include "abcd/can/signal.hpp"
#include "abcd/can/socket.hpp"
#include "abcd/canopen/protocol.hpp"
#include "abcd/daemon/frames.hpp"
#include "abcd/util/clock.hpp"
#include "bus_watch.hpp"
#include "plan.hpp"
#include "site.hpp"

namespace abcd::soak {
namespace {

namespace fs = std::filesystem;
using protocol::PlantFault;

constexpr unsigned kLoops = 2;
constexpr double kRpdoDeadlineS = 0.5;  // the configuration's canopen.rpdo_deadline_s
constexpr double kRestartAfterS = 2.0;  // systemd's RestartSec= in abcd@.service
constexpr double kSettledForS = 3.0;    // constant this long: back
constexpr double kFirstFrameWithinS = 15.0;
constexpr unsigned kPumpModuleNode = 3;  // the sump station's second pump

struct Options {
  double seconds = 600.0;
  std::uint64_t seed = 0;
  double speed = 24.0;
  double mean_pause_s = 8.0;
  double mean_disturbance_s = 240.0;
  std::string work = "/tmp/abcd-soak";
  std::string interface;
  std::string abcd = ABCD_DAEMON;
  std::string plant = ABCD_PLANT;
  std::string summary;
  std::string only;  // fault classes, comma-separated: the others are skipped
  bool print_plan = false;
};

// How long after a fault each loop may take to be constant again (docs/testbed.md, "Soak test"):
// the recovery itself, and when the level left the band, a relearn (about three cycles at 24x). A
// plant change shows only when the level has moved: it is watched for a while first.
struct Bound {
  double without_relearn_s = 0.0;
  double with_relearn_s = 0.0;
  double watch_at_least_s = kSettledForS;
};
Bound bound_of(Fault fault) {
  switch (fault) {
    case Fault::kPlantDisturbance:
      return {90.0, 90.0, 30.0};
    case Fault::kStateFileCorrupt:
      return {90.0, 90.0};
    default:
      return {20.0, 90.0};
  }
}

// Whether it succeeded (a failure is said).
bool shell(const std::string& command) {
  // NOLINTNEXTLINE(concurrency-mt-unsafe): only the driver's main thread runs commands
  if (std::system(command.c_str()) == 0) return true;
  (void)std::printf("soak: failed: %s\n", command.c_str());
  return false;
}

void sleep_s(double s) {
  std::this_thread::sleep_for(std::chrono::duration<double>(s));
}

// The tank and the sump, with the plan's disturbances as events at plant time.
std::string scenario(unsigned loop, const Plan& plan, double speed, double seconds) {
  const bool tank = loop == 0;
  std::ostringstream s;
  s << "name: soak-" << (tank ? "tank" : "sump") << "\nduration: " << speed * (seconds + 3600)
    << "\n"
    << (tank ? "" : "duty: empty\n")
    << "actuator: {min: 0, max: 10}\n"
       "switches: {lower: {w: 217.5, h: 2.5}, upper: {w: 247.5, h: 2.5}}\n"
       "plant: {model: first-order, T: 54, k: 8.09, z: "
    << (tank ? "192.05, y0: 200}\n" : "265, y0: 260}\n");
  // The sump's two pumps, of one type: a failover needs no learning.
  if (!tank) s << "station: {pumps: [{name: P1}, {name: P2}]}\n";
  // Each disturbance steps the offset between its two values (paper-tank.yaml, paper-sump.yaml).
  bool stepped = false;
  std::string events;
  for (const Disturbance& d : plan.disturbances) {
    if (d.loop != loop) continue;
    stepped = !stepped;
    const double z = tank ? (stepped ? 172.05 : 192.05) : (stepped ? 290.0 : 265.0);
    events += "  - {t: " + std::to_string(speed * d.at_s) + ", z: " + std::to_string(z) + "}\n";
  }
  if (!events.empty()) s << "events:\n" << events;
  return s.str();
}

std::string config(const std::string& interface, const std::string& state_file,
                   double setpoint_period_s) {
  std::ostringstream c;
  c << "interface: " << interface << "\nstate: {file: " << state_file
    << ", min_interval_s: 0, counters_interval_s: 5}\nloops:\n";
  // The safe output is the pump's usual speed (the undisturbed plants' mu*: 5.0 V fills the
  // tank as fast as it drains at mid-band, 4.0 V empties the sump as fast as it fills), as an
  // integrator sets it where a stopped pump would run a tank dry or a sump over: the module
  // applies it while abcd is away, and the level stays in the band.
  c << "  - {name: tank, node_id: 1, safe_output: 5, setpoint_period_s: " << setpoint_period_s
    << "}\n";
  c << "  - name: sump\n    node_id: 2\n    duty: empty\n    safe_output: 4\n"
    << "    setpoint_period_s: " << setpoint_period_s
    << "\n    station:\n      alternation: none\n      pumps:\n"
       "        - {name: P1, fault: {bit: 4}}\n"
       "        - {name: P2, node: "
    << kPumpModuleNode << ", fault: {bit: 5}}\n";
  return c.str();
}

// What a judged fault left for the summary.
struct Outcome {
  Fault fault = Fault::kKill;
  double recovery_s = 0.0;  // the slower loop's
  bool relearned = false;
};

class Soak {
 public:
  Soak(Options options, Plan plan)
      : o_(std::move(options)),
        plan_(std::move(plan)),
        state_(o_.work + "/state/state.yaml", verdicts_) {}

  int run();

 private:
  void set_up();
  void start_abcd();
  void tick();
  void pause(double s);
  bool wait_settled(double within_s);
  void run_step(const Step& step);
  void disturbance(const Disturbance& d);
  void judge(Fault fault, unsigned loop, double started, double ended,
             std::array<bool, kLoops> plant_changed);
  void expect_fault_bit(Fault fault, unsigned loop, int bit, double ended);
  void stop_abcd(int signal);
  void restart_abcd();
  void send(const can::Frame& frame);
  [[nodiscard]] static can::Frame plant_command(unsigned node, PlantFault code);
  [[nodiscard]] static can::Frame clear_fault(unsigned loop);
  void send_error(std::uint32_t error_class);
  void judge_logs();
  [[nodiscard]] std::string summary() const;

  // The faults.
  void module_reboot(const Step& step);
  void interface_down(const Step& step);
  void interface_recreate();
  void reload_changed();
  void reload_invalid(const Step& step);
  void state_dir(bool full);
  void corrupt_state(const Step& step);
  void garbage(const Step& step);
  void clock_jump(const Step& step);
  void set_wall_clock(std::chrono::nanoseconds realtime);
  void second_controller(const Step& step);
  void emcy_burst(const Step& step);
  void pump_trip(const Step& step);

  Options o_;
  Plan plan_;
  Verdicts verdicts_;
  StateWatch state_;
  ResourceWatch resources_;
  std::optional<BusWatch> bus_;
  Process abcd_;
  std::array<Process, kLoops> plants_;
  double plants_started_ = 0.0;
  double next_state_check_ = 0.0;
  double next_sample_ = 0.0;
  bool changed_config_ = false;
  std::size_t next_disturbance_ = 0;
  std::vector<Outcome> outcomes_;
  std::string config_path_;
  std::string abcd_log_;
};

void Soak::set_up() {
  shell("umount " + o_.work + "/state 2>/dev/null; rm -rf " + o_.work);
  fs::create_directories(o_.work + "/state");
  // Its own small file system: the faults fill it and make it read-only.
  if (!shell("mount -t tmpfs -o size=256k,mode=0755 soak-state " + o_.work + "/state")) {
    throw std::runtime_error("cannot mount the state directory's tmpfs (abcd-soak runs as root)");
  }
  config_path_ = o_.work + "/abcd.yaml";
  abcd_log_ = o_.work + "/abcd.log";
  std::ofstream(config_path_) << config(o_.interface, state_.path(), 0.1);
  for (unsigned loop = 0; loop < kLoops; ++loop) {
    const std::string file = o_.work + "/plant" + std::to_string(loop + 1) + ".yaml";
    std::ofstream(file) << scenario(loop, plan_, o_.speed, o_.seconds);
    std::ostringstream speed;
    speed << o_.speed;
    std::vector<std::string> argv{o_.plant,     file,        "-i",
                                  o_.interface, "--node-id", std::to_string(loop + 1),
                                  "--speed",    speed.str()};
    if (loop == 1) {
      argv.emplace_back("--pump-node");
      argv.push_back(std::to_string(kPumpModuleNode));
    }
    plants_[loop].start(argv, o_.work + "/plant" + std::to_string(loop + 1) + ".log");
  }
  plants_started_ = now_s();
  bus_.emplace(o_.interface, kLoops, kRpdoDeadlineS, verdicts_);
  start_abcd();
}

void Soak::start_abcd() {
  abcd_.start({o_.abcd, "-c", config_path_}, abcd_log_);
}

// The watching the driver does between its moves: abcd still running, the state file, the
// resources.
void Soak::tick() {
  if (const auto status = abcd_.ended()) {
    verdicts_.fail("abcd ended by itself with status " + std::to_string(*status) +
                   " (journal: " + abcd_log_ + ")");
    bus_->begin_outage();
    sleep_s(kRestartAfterS);
    start_abcd();
    bus_->end_outage(kFirstFrameWithinS);
  }
  for (unsigned loop = 0; loop < kLoops; ++loop) {
    if (const auto status = plants_[loop].ended()) {
      verdicts_.fail("abcd-plant of node " + std::to_string(loop + 1) + " ended with status " +
                     std::to_string(*status));
    }
  }
  const double now = now_s();
  if (now >= next_state_check_) {
    state_.check();
    next_state_check_ = now + 1.0;
  }
  if (now >= next_sample_) {
    resources_.sample(abcd_.pid());
    next_sample_ = now + 10.0;
  }
}

void Soak::pause(double s) {
  const double end = now_s() + s;
  while (now_s() < end) {
    tick();
    sleep_s(std::min(0.1, std::max(0.0, end - now_s())));
  }
}

bool Soak::wait_settled(double within_s) {
  const double end = now_s() + within_s;
  while (now_s() < end) {
    if (bus_->all_settled(kSettledForS)) return true;
    pause(0.2);
  }
  return bus_->all_settled(kSettledForS);
}

can::Frame Soak::plant_command(unsigned node, PlantFault code) {
  const can::Signal signal = can::layout::plant_fault(node);
  can::Frame f;
  f.id = signal.id;
  f.extended = signal.extended;
  f.length = 3;
  can::encode(signal, static_cast<double>(code), f.payload());
  return f;
}

can::Frame Soak::clear_fault(unsigned loop) {
  const can::Signal signal = daemon::frames::command(loop);
  can::Frame f;
  f.id = signal.id;
  f.extended = signal.extended;
  f.length = protocol::kAbcdCommand.length;
  can::encode(signal, static_cast<double>(protocol::Command::kClearFault), f.payload());
  return f;
}

void Soak::send(const can::Frame& frame) {
  try {
    can::CanSocket socket(o_.interface, {});
    (void)socket.send(frame);
  } catch (const can::CanError& e) {
    (void)std::printf("soak: cannot send: %s\n", e.what());
  }
}

void Soak::send_error(std::uint32_t error_class) {
  const int fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
  sockaddr_can address{};
  address.can_family = AF_CAN;
  address.can_ifindex = static_cast<int>(if_nametoindex(o_.interface.c_str()));
  can_frame frame{};
  frame.can_id = CAN_ERR_FLAG | error_class;
  frame.len = CAN_ERR_DLC;
  if (fd >= 0 && bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof address) == 0) {
    (void)::write(fd, &frame, sizeof frame);
  }
  if (fd >= 0) close(fd);
}

// SIGKILL (a crash) or SIGTERM (a clean stop, which must exit 0 and leave a valid state file).
void Soak::stop_abcd(int signal) {
  bus_->begin_outage();
  const int status = abcd_.stop(signal, 10.0);
  if (signal == SIGTERM) {
    if (status != 0)
      verdicts_.fail("abcd's clean stop ended with status " + std::to_string(status));
    state_.clean_stop();
  }
}

// As systemd's Restart= would.
void Soak::restart_abcd() {
  sleep_s(kRestartAfterS);
  start_abcd();
  bus_->end_outage(kFirstFrameWithinS);
}

// Every other one blips again 50-350 ms after the first boot-up: while abcd configures the
// module over SDO.
void Soak::module_reboot(const Step& step) {
  // Every fourth one at the sump is its second pump's module: that pump is out until the
  // clear-fault, the first pump runs on.
  if (step.loop == 1 && (step.variant >> 2U) % 4 == 0) {
    send(plant_command(kPumpModuleNode, PlantFault::kReboot));
    pause(3.0);
    send(clear_fault(1));
    return;
  }
  plants_.at(step.loop).signal(SIGUSR1);
  if (step.variant % 2 == 1) {
    sleep_s(0.05 + 0.001 * static_cast<double>((step.variant >> 1U) % 300));
    plants_.at(step.loop).signal(SIGUSR1);
  }
}

// Every third one with a reload of a changed configuration while the interface is down.
void Soak::interface_down(const Step& step) {
  bus_->begin_outage();
  (void)shell("ip link set " + o_.interface + " down");
  const double down_s = 1.0 + (step.variant % 3);
  if (step.variant % 3 == 0) {
    sleep_s(down_s / 2);
    reload_changed();
    sleep_s(down_s / 2);
  } else {
    sleep_s(down_s);
  }
  (void)shell("ip link set " + o_.interface + " up");
  bus_->end_outage(kFirstFrameWithinS);
}

void Soak::interface_recreate() {
  bus_->begin_outage();
  shell("ip link delete " + o_.interface);
  sleep_s(1.0);
  shell("ip link add dev " + o_.interface + " type vcan && ip link set " + o_.interface + " up");
  bus_->end_outage(kFirstFrameWithinS);
}

void Soak::reload_changed() {
  changed_config_ = !changed_config_;
  std::ofstream(config_path_) << config(o_.interface, state_.path(), changed_config_ ? 0.08 : 0.1);
  abcd_.signal(SIGHUP);
}

void Soak::reload_invalid(const Step& step) {
  static const std::array<std::string, 3> kBroken{
      "interface: " + o_.interface + "\nloops: [\n",
      "interface: " + o_.interface + "\nloops:\n  - {name: tank, node_id: 200}\n",
      "interface: " + o_.interface + "\nloops:\n  - {name: tank, node_id: 1, speed: 3}\n"};
  const std::string good = config(o_.interface, state_.path(), changed_config_ ? 0.08 : 0.1);
  std::ofstream(config_path_) << kBroken.at(step.variant % kBroken.size());
  abcd_.signal(SIGHUP);
  pause(2.0);
  std::ofstream(config_path_) << good;
}

void Soak::state_dir(bool full) {
  const std::string dir = o_.work + "/state";
  bool bound_over = false;
  if (full) {
    (void)shell("dd if=/dev/zero of=" + dir + "/filler bs=4k 2>/dev/null; true");
  } else {
    // A read-only view of the directory over it: a remount would be refused while abcd holds
    // its lock file open for writing (a file system remounted read-only on errors is not).
    bound_over = shell("mount --bind " + dir + " " + dir);
    if (bound_over) (void)shell("mount -o remount,bind,ro " + dir);
  }
  state_.check();  // a write just before counts before
  const std::uint64_t writes = state_.writes();
  pause(12.0);  // two or three of abcd's 5 s counter writes fail
  if (full) {
    (void)shell("rm -f " + dir + "/filler");
  } else if (bound_over) {
    (void)shell("umount " + dir);
  }
  if (state_.writes() != writes) {
    verdicts_.fail("the state file was replaced while its file system was " +
                   std::string(full ? "full" : "read-only"));
  }
  // abcd writes again once it can.
  const double end = now_s() + 15.0;
  while (state_.writes() == writes && now_s() < end) pause(0.5);
  if (state_.writes() == writes) {
    verdicts_.fail("no state write in 15 s after the state directory was writable again");
  }
}

void Soak::corrupt_state(const Step& step) {
  stop_abcd(SIGKILL);
  std::string text;
  {
    std::ifstream in(state_.path());
    text.assign(std::istreambuf_iterator<char>(in), {});
  }
  if (step.variant % 2 == 0) {
    text.resize(text.size() / 2);  // a write cut short
  } else if (!text.empty()) {
    text[(step.variant >> 1U) % text.size()] ^= 0x20;  // a flipped bit
  }
  std::ofstream(state_.path(), std::ios::trunc) << text;
  state_.damaged();
  restart_abcd();
}

// Frames at the identifiers abcd reads, each malformed: a length no such frame has, or a
// value no sender would put there.
can::Frame garbage_frame(std::mt19937& random, unsigned loop) {
  const auto below = [&](unsigned n) { return static_cast<std::uint8_t>(random() % n); };
  const auto node = static_cast<canopen::NodeId>(loop + 1);
  can::Frame f;
  switch (below(6)) {
    case 0:  // the inputs without their byte
      f.id = canopen::kTpdo1Base + node;
      break;
    case 1:  // a heartbeat of no length or of three bytes
      f.id = canopen::heartbeat_id(node);
      f.length = below(2) == 0 ? 0 : 3;
      break;
    case 2:  // an EMCY cut short
      f.id = canopen::emcy_id(node);
      f.length = below(8);
      break;
    case 3:  // an SDO answer nobody asked for
      f.id = canopen::sdo_response_id(node);
      f.length = below(9);
      break;
    case 4:  // NMT with a command CiA 301 does not have
      f.id = canopen::kNmtId;
      f.length = below(2) == 0 ? 1 : 5;
      break;
    default:  // AbcdCommand is 3 bytes
      f.id = daemon::frames::kCommandBase + loop;
      f.extended = true;
      f.length = below(3);
      break;
  }
  for (std::size_t b = 0; b < f.length; ++b) f.data.at(b) = static_cast<std::uint8_t>(random());
  if (f.id == canopen::kNmtId) f.data[0] = 0x77;
  // Command codes above clear-fault (4): a code abcd knows would be an operator's command.
  if (f.extended && f.length > 0) f.data[0] = static_cast<std::uint8_t>(5 + random() % 251);
  return f;
}

void Soak::garbage(const Step& step) {
  std::mt19937 random(step.variant);
  for (int i = 0; i < 300; ++i) {
    send(garbage_frame(random, step.loop));
    if (i % 20 == 0) sleep_s(0.05);
  }
}

void Soak::set_wall_clock(std::chrono::nanoseconds realtime) {
  const auto seconds = std::chrono::floor<std::chrono::seconds>(realtime);
  const timespec to{static_cast<time_t>(seconds.count()),
                    static_cast<long>((realtime - seconds).count())};
  bus_->begin_outage();
  if (clock_settime(CLOCK_REALTIME, &to) != 0) verdicts_.fail("clock_settime failed");
  bus_->end_outage(kFirstFrameWithinS);
}

void Soak::clock_jump(const Step& step) {
  const auto real_before = util::realtime_now();
  const auto mono_before = util::monotonic_now();
  set_wall_clock(real_before + std::chrono::hours(24 * (1 + step.variant % 30)));
  pause(10.0);
  set_wall_clock(real_before + (util::monotonic_now() - mono_before));
}

void Soak::second_controller(const Step& step) {
  for (int i = 0; i < 8; ++i) {
    can::Frame f;
    const can::Signal phase = daemon::frames::status_phase(step.loop);
    f.id = phase.id;
    f.extended = phase.extended;
    f.length = 8;
    (void)can::encode(phase, 5, f.payload());
    (void)can::encode(daemon::frames::status_mu(step.loop), 1.0 + i, f.payload());
    bus_->expect_foreign(f);
    send(f);
    pause(1.0);
  }
}

void Soak::emcy_burst(const Step& step) {
  static constexpr std::array<std::uint16_t, 5> kCodes{0x8110, 0x8120, 0x1000, 0x3100, 0xFF00};
  const auto id = canopen::emcy_id(static_cast<canopen::NodeId>(step.loop + 1));
  for (std::size_t i = 0; i < 30; ++i) {
    const std::uint16_t code = kCodes.at((step.variant + i) % kCodes.size());
    send(canopen::testing::frame(id, {static_cast<std::uint8_t>(code & 0xFFU),
                                      static_cast<std::uint8_t>(code >> 8U), 0x11, 0, 0, 0, 0, 0}));
    sleep_s(0.02);
  }
  pause(1.0);
  send(canopen::testing::frame(id, {0, 0, 0, 0, 0, 0, 0, 0}));
}

void Soak::run_step(const Step& step) {
  const auto node = static_cast<std::uint8_t>(step.loop + 1);
  switch (step.fault) {
    case Fault::kModuleReboot:
      module_reboot(step);
      break;
    case Fault::kNmtReset:
      send(canopen::testing::frame(
          canopen::kNmtId, {static_cast<std::uint8_t>(step.variant % 2 == 0 ? 0x81 : 0x82), node}));
      break;
    case Fault::kEmcyBurst:
      emcy_burst(step);
      break;
    case Fault::kBusOff:
      send_error(CAN_ERR_BUSOFF);
      pause(2.0);
      send_error(CAN_ERR_RESTARTED);
      break;
    case Fault::kInterfaceDown:
      interface_down(step);
      break;
    case Fault::kInterfaceRecreate:
      interface_recreate();
      break;
    case Fault::kKill:
    case Fault::kCleanRestart:
      stop_abcd(step.fault == Fault::kKill ? SIGKILL : SIGTERM);
      restart_abcd();
      break;
    case Fault::kReloadChanged:
      reload_changed();
      break;
    case Fault::kReloadInvalid:
      reload_invalid(step);
      break;
    case Fault::kStateDirFull:
      state_dir(true);
      break;
    case Fault::kStateDirReadOnly:
      state_dir(false);
      break;
    case Fault::kStateFileCorrupt:
      corrupt_state(step);
      break;
    case Fault::kGarbage:
      garbage(step);
      break;
    case Fault::kClockJump:
      clock_jump(step);
      break;
    case Fault::kSecondController:
      second_controller(step);
      break;
    case Fault::kPumpTrip:
      pump_trip(step);
      break;
    case Fault::kPlantDisturbance:
      break;
  }
}

// The sump's duty pump or its standby trips (PlantCommand 11 to its module), its drive is reset
// a few seconds later, and the operator clears the fault.
void Soak::pump_trip(const Step& step) {
  const unsigned node = step.variant % 2 == 0 ? 2 : kPumpModuleNode;
  send(plant_command(node, PlantFault::kDriveTrip));
  pause(1.0 + static_cast<double>((step.variant >> 1U) % 4));
  send(plant_command(node, PlantFault::kNone));
  pause(1.0);
  send(clear_fault(step.loop));
}

// A fault bit abcd must have shown during the fault and cleared after it: within 5 s (the
// second controller's bit clears 3 s after the other's last frame, said in the next status).
void Soak::expect_fault_bit(Fault fault, unsigned loop, int bit, double ended) {
  while (now_s() < ended + 5.0 && (bus_->view(loop).faults & bit) != 0) pause(0.1);
  const LoopView v = bus_->view(loop);
  const std::string what = std::string(to_string(fault)) + ", loop " + std::to_string(loop);
  if ((v.fault_bits_seen & bit) == 0)
    verdicts_.fail(what + ": fault bit " + std::to_string(bit) + " never shown");
  if ((v.faults & bit) != 0)
    verdicts_.fail(what + ": fault bit " + std::to_string(bit) + " still set");
}

void Soak::judge(Fault fault, unsigned loop, double started, double ended,
                 std::array<bool, kLoops> plant_changed) {
  const Bound bound = bound_of(fault);
  const double end = ended + bound.with_relearn_s;
  while (now_s() < end &&
         !(now_s() > ended + bound.watch_at_least_s && bus_->all_settled(kSettledForS, ended))) {
    pause(0.2);
  }
  const bool settled = bus_->all_settled(kSettledForS, ended);
  // A disturbance that came during the fault changed its loop's plant too.
  for (const Disturbance& d : plan_.disturbances) {
    const double at = plants_started_ + d.at_s;
    if (at >= started && at <= now_s()) plant_changed.at(d.loop) = true;
  }
  Outcome outcome{fault, 0.0, false};
  for (unsigned l = 0; l < kLoops; ++l) {
    const LoopView v = bus_->view(l);
    const std::string what = std::string(to_string(fault)) + " (aimed at loop " +
                             std::to_string(loop) + "), loop " + std::to_string(l);
    const bool may_relearn =
        plant_changed.at(l) || v.left_band || fault == Fault::kStateFileCorrupt;
    const double recovery =
        v.last_unsettled_t < started ? 0.0 : std::max(0.0, v.settled_since_t - ended);
    const double allowed = may_relearn ? bound.with_relearn_s : bound.without_relearn_s;
    if (!settled || v.phase != static_cast<int>(daemon::StatusPhase::kConstant) ||
        v.settled_since_t < 0 || recovery > allowed) {
      verdicts_.fail(what + ": not constant again within " + std::to_string(allowed) +
                     " s (phase " + std::to_string(v.phase) + ")");
    }
    if (v.learned && !may_relearn) {
      verdicts_.fail(what +
                     ": relearned, though the plant did not change and the level stayed in "
                     "the band");
    }
    outcome.recovery_s = std::max(outcome.recovery_s, recovery);
    outcome.relearned = outcome.relearned || v.learned;
  }
  if (fault == Fault::kEmcyBurst) expect_fault_bit(fault, loop, 0x80, ended);
  if (fault == Fault::kSecondController) expect_fault_bit(fault, loop, 0x20, ended);
  if (fault == Fault::kBusOff) expect_fault_bit(fault, loop, 0x08, ended);
  (void)std::printf("soak: %7.1f s  %-19s loop %u  back after %5.1f s%s\n", now_s(),
                    std::string(to_string(fault)).c_str(), loop, outcome.recovery_s,
                    outcome.relearned ? "  (relearned)" : "");
  (void)std::fflush(stdout);
  outcomes_.push_back(outcome);
}

void Soak::disturbance(const Disturbance& d) {
  const double at = plants_started_ + d.at_s;
  pause(std::max(0.0, at - now_s()));
  bus_->mark();
  std::array<bool, kLoops> changed{};
  changed.at(d.loop) = true;
  judge(Fault::kPlantDisturbance, d.loop, at, at, changed);
}

int Soak::run() {
  (void)std::printf("soak: %.0f s at %.0fx plant speed (%.1f h of plant time), seed %llu\n",
                    o_.seconds, o_.speed, o_.seconds * o_.speed / 3600.0,
                    static_cast<unsigned long long>(plan_.seed));
  (void)std::printf(
      "soak: replay with: abcd-soak --seconds %g --seed %llu --speed %g --mean-pause %g "
      "--mean-disturbance %g%s%s\n",
      o_.seconds, static_cast<unsigned long long>(plan_.seed), o_.speed, o_.mean_pause_s,
      o_.mean_disturbance_s, o_.only.empty() ? "" : " --only ", o_.only.c_str());
  set_up();
  if (!wait_settled(180.0)) verdicts_.fail("the loops did not reach constant output in 180 s");
  const double end = plants_started_ + o_.seconds;
  for (const Step& step : plan_.steps) {
    if (!o_.only.empty() && o_.only.find(std::string(to_string(step.fault))) == std::string::npos) {
      continue;
    }
    if (!bus_->all_settled(kSettledForS) && !wait_settled(120.0)) {
      verdicts_.fail("the loops were not constant before " + std::string(to_string(step.fault)));
    }
    pause(step.pause_s);
    // A planned plant change is judged alone: no fault may run into it.
    while (next_disturbance_ < plan_.disturbances.size() &&
           plants_started_ + plan_.disturbances[next_disturbance_].at_s < now_s() + 40.0) {
      disturbance(plan_.disturbances[next_disturbance_++]);
    }
    if (now_s() > end - 30.0) break;
    bus_->mark();
    const double started = now_s();
    (void)std::printf("soak: %7.1f s  step %zu: %s, loop %u, #%08x\n", started,
                      static_cast<std::size_t>(&step - plan_.steps.data()),
                      std::string(to_string(step.fault)).c_str(), step.loop, step.variant);
    run_step(step);
    judge(step.fault, step.loop, started, now_s(), {});
  }
  stop_abcd(SIGTERM);
  for (Process& plant : plants_) (void)plant.stop(SIGTERM, 5.0);
  bus_.reset();
  (void)shell("umount " + o_.work + "/state");
  resources_.judge(verdicts_);
  judge_logs();
  if (verdicts_.count() > 0) {
    // The guest's /tmp goes with it: what the journals said at the end, for the diagnosis.
    (void)shell("tail -n 80 " + abcd_log_ + " " + o_.work + "/plant1.log " + o_.work +
                "/plant2.log");
  }
  const std::string text = summary();
  (void)std::printf("%s", text.c_str());
  if (!o_.summary.empty()) std::ofstream(o_.summary) << text;
  return verdicts_.count() == 0 ? 0 : 1;
}

// A sanitized build reports to standard error, which is in these logs.
void Soak::judge_logs() {
  static constexpr std::array<std::string_view, 4> kReports{
      "ERROR: AddressSanitizer", "ERROR: LeakSanitizer",
      "runtime error:", "UndefinedBehaviorSanitizer"};
  std::vector<std::string> logs{abcd_log_};
  for (unsigned loop = 0; loop < kLoops; ++loop) {
    logs.push_back(o_.work + "/plant" + std::to_string(loop + 1) + ".log");
  }
  for (const std::string& log : logs) {
    std::ifstream in(log);
    std::size_t number = 0;
    for (std::string line; std::getline(in, line);) {
      ++number;
      for (const std::string_view report : kReports) {
        if (line.find(report) != std::string::npos) {
          std::string what = "a sanitizer report in " + log;
          what += ":" + std::to_string(number) + ": " + line;
          verdicts_.fail(what);
          break;
        }
      }
    }
  }
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

std::string Soak::summary() const {
  std::map<Fault, std::vector<const Outcome*>> by_class;
  for (const Outcome& o : outcomes_) by_class[o.fault].push_back(&o);
  std::ostringstream out;
  out << "\nsoak summary: seed " << plan_.seed << ", " << o_.seconds << " s at " << o_.speed
      << "x (" << o_.seconds * o_.speed / 3600.0 << " h of plant time)\n";
  std::array<char, 200> line{};
  (void)std::snprintf(line.data(), line.size(), "  %-20s %6s %9s %9s %9s\n", "fault", "count",
                      "median s", "worst s", "relearned");
  out << line.data();
  for (const auto& [fault, outcomes] : by_class) {
    std::vector<double> times;
    int relearned = 0;
    for (const Outcome* o : outcomes) {
      times.push_back(o->recovery_s);
      relearned += o->relearned ? 1 : 0;
    }
    (void)std::snprintf(line.data(), line.size(), "  %-20s %6zu %9.1f %9.1f %9d\n",
                        std::string(to_string(fault)).c_str(), outcomes.size(), median(times),
                        *std::max_element(times.begin(), times.end()), relearned);
    out << line.data();
  }
  const BusTotals totals = bus_->totals();
  out << "  frames " << totals.frames << ", pump frames " << totals.pump_frames
      << ", longest judged pump gap " << std::lround(1e3 * totals.worst_gap_s) << " ms\n";
  out << "  state file replaced " << state_.writes() << " times\n";
  out << "  " << resources_.describe() << "\n";
  std::string missing;
  for (std::size_t i = 0; i < kFaultCount; ++i) {
    if (by_class.count(static_cast<Fault>(i)) == 0) {
      missing += " " + std::string(to_string(static_cast<Fault>(i)));
    }
  }
  if (!missing.empty()) out << "  classes not met in this run:" << missing << "\n";
  const auto failures = verdicts_.all();
  out << "  " << failures.size() << " invariant violations\n";
  for (const auto& f : failures) out << "    " << f << "\n";
  return out.str();
}

}  // namespace
}  // namespace abcd::soak

int main(int argc, char** argv) {
  CLI::App app{"abcd-soak: abcd against two CiA 401 modules on vcan, with faults at random"};
  abcd::soak::Options o;
  app.add_option("--seconds", o.seconds, "how long to run (wall clock)")
      ->check(CLI::PositiveNumber);
  app.add_option("--seed", o.seed, "the schedule's seed (0: from the clock)");
  app.add_option("--speed", o.speed, "plant time per second (abcd-plant --speed)");
  app.add_option("--mean-pause", o.mean_pause_s, "mean pause between faults, s");
  app.add_option("--mean-disturbance", o.mean_disturbance_s, "mean interval of plant changes, s");
  app.add_option("--work", o.work, "working directory (its state/ becomes a small tmpfs)");
  app.add_option("-i,--interface", o.interface,
                 "the vcan interface (default: the first of "
                 "ABCD_VCAN_INTERFACES)");
  app.add_option("--abcd", o.abcd, "the abcd program");
  app.add_option("--plant", o.plant, "the abcd-plant program");
  app.add_option("--summary", o.summary, "also write the summary to this file");
  app.add_option("--only", o.only, "run only these fault classes (comma-separated names)");
  app.add_flag("--print-plan", o.print_plan, "print the schedule and exit");
  CLI11_PARSE(app, argc, argv);
  if (o.seed == 0) o.seed = static_cast<std::uint64_t>(std::time(nullptr));
  if (o.interface.empty()) {
    const char* names = std::getenv("ABCD_VCAN_INTERFACES");  // NOLINT(concurrency-mt-unsafe)
    std::istringstream in(names == nullptr ? "" : names);
    in >> o.interface;
  }
  abcd::soak::PlanShape shape;
  shape.duration_s = o.seconds;
  shape.mean_pause_s = o.mean_pause_s;
  shape.mean_disturbance_s = o.mean_disturbance_s;
  abcd::soak::Plan plan = abcd::soak::make_plan(o.seed, shape);
  if (o.print_plan) {
    (void)std::printf("%s", abcd::soak::describe(plan).c_str());
    return 0;
  }
  if (o.interface.empty()) {
    (void)std::fprintf(stderr, "abcd-soak: no interface: give -i or run under tests/vm/abcd-vm\n");
    return 2;
  }
  // It steps the wall clock and mounts file systems: only in the test bed's guest.
  const char* in_vm = std::getenv("ABCD_IN_VM");  // NOLINT(concurrency-mt-unsafe)
  if (in_vm == nullptr || std::string(in_vm) != "1") {
    (void)std::fprintf(stderr,
                       "abcd-soak: it steps the wall clock and mounts file systems: run it in "
                       "the test bed's guest (tests/vm/abcd-vm --vm, scripts/soak)\n");
    return 2;
  }
  (void)std::signal(SIGPIPE, SIG_IGN);
  try {
    return abcd::soak::Soak(std::move(o), std::move(plan)).run();
  } catch (const std::exception& e) {
    (void)std::fprintf(stderr, "abcd-soak: %s\n", e.what());
    return 1;
  }
}
