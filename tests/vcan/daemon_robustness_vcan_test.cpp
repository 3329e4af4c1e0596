// The daemon under hostile input on a real bus: random and malformed frames, error frames.
#include <linux/can.h>
#include <linux/can/error.h>
#include <net/if.h>
#include <sys/socket.h>
#include <unistd.h>

#include <ctime>
#include <random>
#include <thread>

#include "abcd/can/layout.hpp"
#include "abcd/can/signal.hpp"
#include "abcd/daemon/frames.hpp"
#include "abcd/daemon/loop_set.hpp"
#include "vcan_support.hpp"

namespace abcd {
namespace {

using namespace std::chrono_literals;
using testing::Child;
using testing::receive_within;

// A raw socket that may write anything, error frames included.
class RawWriter {
 public:
  explicit RawWriter(const std::string& bus) : fd_(socket(PF_CAN, SOCK_RAW, CAN_RAW)) {
    sockaddr_can address{};
    address.can_family = AF_CAN;
    address.can_ifindex = static_cast<int>(if_nametoindex(bus.c_str()));
    ok_ = fd_ >= 0 && bind(fd_, reinterpret_cast<sockaddr*>(&address), sizeof address) == 0;
  }
  ~RawWriter() {
    if (fd_ >= 0) close(fd_);
  }
  RawWriter(const RawWriter&) = delete;
  RawWriter& operator=(const RawWriter&) = delete;
  [[nodiscard]] bool ok() const { return ok_; }
  void write(const can_frame& frame) const { (void)::write(fd_, &frame, sizeof frame); }

 private:
  int fd_;
  bool ok_ = false;
};

class DaemonRobustnessOnVcan : public testing::VcanDirTest {
 protected:
  void SetUp() override {
    VcanDirTest::SetUp();
    if (IsSkipped() || HasFailure()) return;
    scenario_ = write("steady.yaml",
                      "name: steady\nduration: 100\nactuator: {min: 0, max: 10}\n"
                      "switches: {lower: {w: 217.5, h: 2.5}, upper: {w: 247.5, h: 2.5}}\n"
                      "plant: {model: first-order, T: 2.7, k: 8.09, z: 192.05, y0: 230}\n");
    config_ = write("abcd.yaml",
                    "interface: " + bus() +
                        "\nloops:\n  - {name: tank, node_id: 1, actuator: {min: 1, max: 9}}\n");
  }
  std::string scenario_;
  std::string config_;
};

// The I/O module's deadline monitor (RPDO2 event timer, docs/operations.md): a setpoint
// missing this long puts the pump at its fault value.
constexpr double kRpdoDeadline = 0.5;

// Every PumpSetpoint seen within `duration`: whether all are in [1, 9], and the longest gap.
void watch_pump(can::CanSocket& socket, std::chrono::milliseconds duration, int* frames,
                double* worst_gap, bool* out_of_range) {
  const auto pump = can::layout::pump_setpoint(1);
  const auto end = std::chrono::steady_clock::now() + duration;
  double last = -1.0;
  while (std::chrono::steady_clock::now() < end) {
    const auto r = receive_within(socket, 200ms);
    if (r.status != can::ReceiveStatus::kReceived || !pump.matches(r.received.frame)) continue;
    const double t = std::chrono::duration<double>(r.received.timestamp).count();
    const auto value = can::decode(pump, r.received.frame.payload());
    if (!value || *value < 1.0 || *value > 9.0) *out_of_range = true;
    if (last > 0) *worst_gap = std::max(*worst_gap, t - last);
    last = t;
    ++*frames;
  }
}

TEST_F(DaemonRobustnessOnVcan, RandomAndMalformedFramesNeitherCrashItNorPushTheOutputOut) {
  can::SocketOptions options;
  options.filters = {{0x301, false}};
  can::CanSocket pump(bus(), options);
  Child plant({ABCD_PLANT, scenario_, "-i", bus()}, "/dev/null");
  Child daemon({ABCD_DAEMON, "-c", config_}, "/dev/null");
  ASSERT_TRUE(plant.running() && daemon.running());
  std::this_thread::sleep_for(2s);

  RawWriter writer(bus());
  ASSERT_TRUE(writer.ok());
  std::atomic<bool> stop{false};
  std::atomic<long> sent{0};
  std::thread fuzz([&] {
    std::mt19937_64 random(42);
    // The daemon's inputs and the emulator's; never 0x301, the daemon's own output, which
    // the watcher below must see from the daemon alone.
    const std::array<canid_t, 3> targets{0x181, CAN_EFF_FLAG | 0x18ABCE00U,
                                         CAN_EFF_FLAG | 0x18ABCF81U};
    while (!stop) {
      can_frame f{};
      const auto kind = random() % 10;
      if (kind < 4) {
        f.can_id = targets[random() % targets.size()];  // the daemon's own identifiers
      } else if (kind < 9) {
        f.can_id = (random() % 2 == 0)
                       ? static_cast<canid_t>(random() % 0x800)
                       : CAN_EFF_FLAG | static_cast<canid_t>(random() & CAN_EFF_MASK);
      } else {
        f.can_id = CAN_ERR_FLAG | static_cast<canid_t>(random() & CAN_ERR_MASK);
      }
      if (f.can_id == 0x301) f.can_id = 0x300;
      if (random() % 20 == 0) f.can_id |= CAN_RTR_FLAG;
      f.len = static_cast<std::uint8_t>(random() % 9);
      for (auto& b : f.data) b = static_cast<std::uint8_t>(random());
      writer.write(f);
      ++sent;
      std::this_thread::sleep_for(1ms);
    }
  });
  int frames = 0;
  double worst_gap = 0.0;
  bool out_of_range = false;
  watch_pump(pump, 12s, &frames, &worst_gap, &out_of_range);
  stop = true;
  fuzz.join();
  EXPECT_FALSE(out_of_range);
  // The flood must not put the pump at its fault value: no setpoint gap as long as the I/O
  // module's deadline, and so at least one setpoint per deadline over the 12 s. How close
  // to its 100 ms period the daemon stays under load is bench/run-daemon-bench's figure.
  EXPECT_GE(frames, 12 / kRpdoDeadline);
  EXPECT_LT(worst_gap, kRpdoDeadline);
  // Still alive, still cycling within the deadline, and it stops cleanly.
  frames = 0;
  watch_pump(pump, 1s, &frames, &worst_gap, &out_of_range);
  EXPECT_GE(frames, 1 / kRpdoDeadline);
  EXPECT_LT(worst_gap, kRpdoDeadline);
  EXPECT_EQ(daemon.stop(SIGTERM), 0);
  std::printf("fuzz: %ld random frames in 12 s; pump frames in range, longest gap %.1f ms\n",
              sent.load(), 1e3 * worst_gap);
}

TEST_F(DaemonRobustnessOnVcan, BusOffSetsTheBusFaultAndARestartClearsIt) {
  can::SocketOptions options;
  options.filters = {{protocol::kStatusBase, true}};
  can::CanSocket status(bus(), options);
  Child plant({ABCD_PLANT, scenario_, "-i", bus()}, "/dev/null");
  Child daemon({ABCD_DAEMON, "-c", config_}, "/dev/null");
  ASSERT_TRUE(plant.running() && daemon.running());
  // Whether a status frame says bus fault (`on`) or not within 5 s. The daemon reports in
  // its next status frame (period 1 s) after it reads the error frame; the rest of the bound
  // is room for a daemon stalled on a busy machine (380 ms seen under ASan), not a figure.
  const auto reports_bus_fault = [&](bool on) {
    const auto end = std::chrono::steady_clock::now() + 5s;
    while (std::chrono::steady_clock::now() < end) {
      const auto r = receive_within(status, 500ms);
      if (r.status != can::ReceiveStatus::kReceived || r.received.is_error) continue;
      const auto bits = *can::decode(daemon::frames::status_faults(0), r.received.frame.payload());
      if (((static_cast<int>(bits) & 8) != 0) == on) return true;
    }
    return false;
  };
  // A status frame without the fault also shows that the daemon is up and reading the bus.
  EXPECT_TRUE(reports_bus_fault(false));
  RawWriter writer(bus());
  can_frame bus_off{};
  bus_off.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;
  bus_off.len = CAN_ERR_DLC;
  writer.write(bus_off);
  EXPECT_TRUE(reports_bus_fault(true));
  can_frame restarted{};
  restarted.can_id = CAN_ERR_FLAG | CAN_ERR_RESTARTED;
  restarted.len = CAN_ERR_DLC;
  writer.write(restarted);
  EXPECT_TRUE(reports_bus_fault(false));
  EXPECT_EQ(daemon.stop(SIGTERM), 0);
}

// Steps CLOCK_REALTIME by `by` (the test bed's guest only: it is the guest's clock).
void step_wall_clock(std::chrono::seconds by) {
  timespec now{};
  ASSERT_EQ(clock_gettime(CLOCK_REALTIME, &now), 0);
  now.tv_sec += static_cast<time_t>(by.count());
  ASSERT_EQ(clock_settime(CLOCK_REALTIME, &now), 0);
}

// What the loop and its module did for `duration`: the phases abcd reported, whether the
// module's RPDO deadline elapsed (EMCY 0x8250), and the longest gap between pump frames.
struct Held {
  bool left_constant = false;
  bool deadline_elapsed = false;
  double worst_gap_s = 0.0;
};
Held watch_holding(can::CanSocket& socket, std::chrono::milliseconds duration) {
  Held held;
  const auto phase = daemon::frames::status_phase(0);
  const auto pump = can::layout::pump_setpoint(1);
  auto last_pump = std::chrono::steady_clock::time_point{};
  const auto end = std::chrono::steady_clock::now() + duration;
  while (std::chrono::steady_clock::now() < end) {
    const auto r = receive_within(socket, 100ms);
    if (r.status != can::ReceiveStatus::kReceived || r.received.is_error) continue;
    const can::Frame& f = r.received.frame;
    // The steady clock, not the frames' stamps: the wall clock is what this test steps.
    const auto now = std::chrono::steady_clock::now();
    if (phase.matches(f) && *can::decode(phase, f.payload()) != 5) held.left_constant = true;
    if (f.id == 0x81 && f.length == 8 && f.data[0] == 0x50 && f.data[1] == 0x82) {
      held.deadline_elapsed = true;
    }
    if (pump.matches(f)) {
      if (last_pump != decltype(last_pump){}) {
        held.worst_gap_s =
            std::max(held.worst_gap_s, std::chrono::duration<double>(now - last_pump).count());
      }
      last_pump = now;
    }
  }
  return held;
}

// Found by the soak test (tests/soak): the frames waiting in a socket's queue while the wall
// clock is stepped carry stamps from before the step. Stepped back 3 days, abcd took them
// as 3 days in the future and both loops fell to fail-safe, and the modules' RPDO deadlines
// elapsed. Here abcd, then the module, is stopped for 150 ms while frames queue up for it,
// the clock is stepped, and it goes on: the loop must hold its constant output throughout.
TEST_F(DaemonRobustnessOnVcan, AWallClockSteppedWhileFramesWaitInTheQueueDisturbsNothing) {
  const char* in_vm = std::getenv("ABCD_IN_VM");  // NOLINT(concurrency-mt-unsafe)
  if (in_vm == nullptr || std::string(in_vm) != "1") {
    GTEST_SKIP() << "steps the wall clock: runs only in the test bed's guest (tests/vm/abcd-vm)";
  }
  can::SocketOptions options;
  options.filters = {{protocol::kStatusBase, true}, {0x301, false}, {0x81, false}};
  can::CanSocket watch(bus(), options);
  Child plant({ABCD_PLANT, scenario_, "-i", bus()}, "/dev/null");
  Child daemon({ABCD_DAEMON, "-c", config_}, "/dev/null");
  ASSERT_TRUE(plant.running() && daemon.running());
  const auto phase = daemon::frames::status_phase(0);
  bool constant = false;
  const auto learn_until = std::chrono::steady_clock::now() + 90s;
  while (!constant && std::chrono::steady_clock::now() < learn_until) {
    const auto r = receive_within(watch, 100ms);
    constant = r.status == can::ReceiveStatus::kReceived && phase.matches(r.received.frame) &&
               *can::decode(phase, r.received.frame.payload()) == 5;
  }
  ASSERT_TRUE(constant) << "the loop never reached constant output";
  (void)watch_holding(watch, 3s);  // settled
  const std::array<std::pair<pid_t, std::chrono::seconds>, 4> steps{{
      {daemon.pid(), -std::chrono::hours(72)},
      {daemon.pid(), std::chrono::hours(72)},
      {plant.pid(), -std::chrono::hours(72)},
      {plant.pid(), std::chrono::hours(72)},
  }};
  for (const auto& [pid, by] : steps) {
    ASSERT_EQ(kill(pid, SIGSTOP), 0);
    std::this_thread::sleep_for(150ms);  // a heartbeat or two queue up; the deadline is 500 ms
    step_wall_clock(by);
    ASSERT_EQ(kill(pid, SIGCONT), 0);
    const Held held = watch_holding(watch, 8s);
    const char* who = pid == daemon.pid() ? "abcd" : "the module";
    EXPECT_FALSE(held.left_constant) << who << ", clock stepped " << by.count() << " s";
    EXPECT_FALSE(held.deadline_elapsed) << who << ", clock stepped " << by.count() << " s";
    EXPECT_LT(held.worst_gap_s, kRpdoDeadline) << who << ", clock stepped " << by.count() << " s";
  }
  EXPECT_EQ(daemon.stop(SIGTERM), 0);
}

}  // namespace
}  // namespace abcd
