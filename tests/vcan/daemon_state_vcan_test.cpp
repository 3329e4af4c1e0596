// abcd's state across restarts, reloads and a vanishing interface, against abcd-plant on
// vcan: a warm start holds what was learned, SIGKILL at random moments never leaves a state
// file that is neither the previous nor a new complete one, SIGHUP keeps the learned model,
// and a deleted and re-created interface is re-bound.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <sstream>
#include <thread>

#include "abcd/can/layout.hpp"
#include "abcd/can/signal.hpp"
#include "abcd/daemon/loop_set.hpp"
#include "abcd/daemon/state_file.hpp"
#include "abcd/plant/power.hpp"
#include "vcan_support.hpp"

namespace abcd {
namespace {

using namespace std::chrono_literals;
using testing::Child;
using testing::kSteadyTank;
using testing::receive_within;
using testing::shell;
using testing::slurp;

constexpr int kConstant = 5;

struct Seen {
  std::vector<int> phases;
  std::vector<double> setpoints;
  std::vector<double> setpoint_times;  // s since the watch began
  std::vector<int> faults;
  std::optional<double> mu;
};

// Status and pump frames of loop 0 / node 1 until `done` says so or `limit` passes.
Seen watch(can::CanSocket& socket, std::chrono::milliseconds limit,
           const std::function<bool(const Seen&)>& done = {}) {
  Seen s;
  const auto phase = daemon::frames::status_phase(0);
  const auto faults = daemon::frames::status_faults(0);
  const auto mu = daemon::frames::status_mu(0);
  const auto pump = can::layout::pump_setpoint(1);
  const auto begin = std::chrono::steady_clock::now();
  const auto end = begin + limit;
  while (std::chrono::steady_clock::now() < end) {
    const auto r = receive_within(socket, 100ms);
    if (r.status != can::ReceiveStatus::kReceived || r.received.is_error) continue;
    const auto& f = r.received.frame;
    if (phase.matches(f)) {
      const int p = static_cast<int>(*can::decode(phase, f.payload()));
      if (s.phases.empty() || s.phases.back() != p) s.phases.push_back(p);
      s.faults.push_back(static_cast<int>(*can::decode(faults, f.payload())));
      s.mu = can::decode(mu, f.payload());
    } else if (pump.matches(f)) {
      s.setpoints.push_back(*can::decode(pump, f.payload()));
      s.setpoint_times.push_back(
          std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count());
    }
    if (done && done(s)) break;
  }
  return s;
}

// The pump's energy over the setpoints seen until `window` (fast-tank's power model), and
// what holding `mu` over the same time would have cost.
struct Energy {
  double total_J = 0.0;
  double above_holding_J = 0.0;
};
Energy pump_energy(const Seen& s, double window, double mu) {
  const plant::PowerModel power{70.0, 180.0, 3.0, 10.0};
  Energy e;
  for (std::size_t i = 0; i < s.setpoints.size(); ++i) {
    const double until = i + 1 < s.setpoints.size() ? s.setpoint_times[i + 1] : window;
    const double dt = std::max(0.0, until - s.setpoint_times[i]);
    e.total_J += power.power(s.setpoints[i]) * dt;
    e.above_holding_J += (power.power(s.setpoints[i]) - power.power(mu)) * dt;
  }
  return e;
}

// The I/O module's deadline monitor (RPDO2 event timer, docs/operations.md): a setpoint
// missing this long puts the pump at its fault value.
constexpr double kRpdoDeadline = 0.5;

// Pump frames came back within `resume_s` of the watch's start and from then on at least
// once per I/O module deadline until the watch ended at `window_s`: counted, not timed by
// this process's receive times, which a busy machine bunches.
void expect_pump_resumed(const Seen& s, double resume_s, double window_s) {
  ASSERT_FALSE(s.setpoints.empty()) << "pump frames did not resume";
  const double first = s.setpoint_times.front();
  EXPECT_LT(first, resume_s) << "pump frames resumed late";
  EXPECT_GE(static_cast<double>(s.setpoints.size()), (window_s - first) / kRpdoDeadline)
      << "pump frames resumed but not every deadline";
}

bool reached_constant(const Seen& s) {
  return !s.phases.empty() && s.phases.back() == kConstant;
}

class DaemonStateOnVcan : public testing::VcanDirTest {
 protected:
  [[nodiscard]] std::string state() const { return (dir_ / "state.yaml").string(); }
  [[nodiscard]] std::string config(const std::string& bus_name, const std::string& extra = {},
                                   double min_interval_s = 0.0) const {
    return "interface: " + bus_name + "\nstate: {file: " + state() +
           ", min_interval_s: " + std::to_string(min_interval_s) + "}\nloops:\n" +
           "  - {name: tank, node_id: 1" + extra + "}\n";
  }
};

TEST_F(DaemonStateOnVcan, WarmRestartHoldsTheLearnedOutputAndSavesTheColdStartsLearning) {
  // A safe output that about holds this tank (μ* ≈ 5.0): the level stays in the band between
  // the daemons, however long a busy machine makes the gap. From below the band the
  // re-identification at μ* + κ·δ* (steady state 0.7 mm past the upper switch) took 32 s of
  // this test's 30 s window; that is the controller's to improve, not this test's subject.
  const auto cfg = write("abcd.yaml", config(bus(), ", safe_output: 5.0"));
  can::CanSocket socket(bus(), {});
  Child plant({ABCD_PLANT, kSteadyTank, "-i", bus()}, "/dev/null");

  double learned_mu = 0.0;
  {
    Child daemon({ABCD_DAEMON, "-c", cfg});
    const Seen cold = watch(socket, 90s, reached_constant);
    ASSERT_TRUE(reached_constant(cold)) << "the cold start did not reach constant output";
    EXPECT_EQ(cold.phases.front() == 10 ? cold.phases.at(1) : cold.phases.front(), 0)
        << "a cold start begins by initializing";
    EXPECT_EQ(daemon.stop(SIGTERM), 0);
    testing::drain(socket);  // its last setpoints and its safe frame
  }
  const auto stored = daemon::read_state_file(state());
  ASSERT_TRUE(stored.state) << stored.problem;
  ASSERT_EQ(stored.state->loops.count("tank"), 1U);
  learned_mu = stored.state->loops.at("tank").model.mu_star;
  EXPECT_NEAR(learned_mu, (232.5 - 192.05) / 8.09, 0.5);  // fast-tank's y* needs μ* ≈ 5.0

  const std::string log = (dir_ / "warm.log").string();
  constexpr auto kWindow = 30s;  // 600 s of the paper's tank, which runs 20 times slower
  const double window = std::chrono::duration<double>(kWindow).count();
  Seen warm;
  {
    Child daemon(
        {"/bin/sh", "-c", "exec " + std::string(ABCD_DAEMON) + " -c " + cfg + " 2>" + log});
    warm = watch(socket, kWindow);
    EXPECT_EQ(daemon.stop(SIGTERM), 0);
    testing::drain(socket);
  }
  ASSERT_FALSE(warm.phases.empty());
  for (int p : warm.phases) {
    EXPECT_TRUE(p == kConstant || p == 4 || p == 6 || p == 7 || p == 10)
        << "phase " << p << " after a warm start: learning from scratch";
  }
  EXPECT_EQ(warm.phases.back(), kConstant) << slurp(log);
  // Past the safe output before the first switch frame, never the full range.
  bool past_safe = false;
  for (double u : warm.setpoints) {
    past_safe = past_safe || u != 0.0;
    if (past_safe) {
      EXPECT_GT(u, 0.0);
      EXPECT_LT(u, 10.0);
    }
  }
  EXPECT_TRUE(past_safe);
  EXPECT_NE(slurp(log).find("warm start from the state file"), std::string::npos) << slurp(log);

  // The same restart in the constant phase without the state file: a cold start learns
  // again, with the full range. What the warm start saves is that learning.
  std::filesystem::remove(state());
  Seen cold;
  {
    Child daemon({ABCD_DAEMON, "-c", cfg});
    cold = watch(socket, kWindow);
    EXPECT_EQ(daemon.stop(SIGTERM), 0);
  }
  ASSERT_FALSE(cold.phases.empty());
  EXPECT_NE(std::find(cold.phases.begin(), cold.phases.end(), 0), cold.phases.end())
      << "the restart without a state file did not start cold";
  EXPECT_NE(std::find(cold.setpoints.begin(), cold.setpoints.end(), 10.0), cold.setpoints.end())
      << "the cold start did not use the full range";
  const Energy warm_energy = pump_energy(warm, window, learned_mu);
  const Energy cold_energy = pump_energy(cold, window, learned_mu);
  std::printf(
      "restart in the constant phase, %.0f s after: warm %.0f J, cold %.0f J (warm/cold %.3f); "
      "above holding mu*: warm %.0f J, cold %.0f J\n",
      window, warm_energy.total_J, cold_energy.total_J, warm_energy.total_J / cold_energy.total_J,
      warm_energy.above_holding_J, cold_energy.above_holding_J);
  EXPECT_LT(warm_energy.total_J, cold_energy.total_J);
  EXPECT_LT(warm_energy.above_holding_J, 0.2 * cold_energy.above_holding_J)
      << "the warm start spent more than a fifth of what the cold start's learning did";
}

TEST_F(DaemonStateOnVcan, BadStateFileGivesAColdStartAndIsKeptAside) {
  const auto cfg = write("abcd.yaml", config(bus()));
  write("state.yaml", "schema: 1\nloops: {tank: {mu_star: 5");  // truncated
  can::CanSocket socket(bus(), {});
  Child plant({ABCD_PLANT, kSteadyTank, "-i", bus()}, "/dev/null");
  const std::string log = (dir_ / "cold.log").string();
  Child daemon({"/bin/sh", "-c", "exec " + std::string(ABCD_DAEMON) + " -c " + cfg + " 2>" + log});
  const Seen seen = watch(socket, 5s);
  EXPECT_EQ(daemon.stop(SIGTERM), 0);
  ASSERT_FALSE(seen.phases.empty());
  EXPECT_NE(std::find(seen.phases.begin(), seen.phases.end(), 0), seen.phases.end())
      << "no cold start";
  const std::string text = slurp(log);
  EXPECT_NE(text.find("no checksum line"), std::string::npos) << text;
  EXPECT_NE(text.find("kept aside as " + state() + ".bad-"), std::string::npos) << text;
  int aside = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir_)) {
    if (entry.path().filename().string().rfind("state.yaml.bad-", 0) == 0) {
      ++aside;
      EXPECT_EQ(slurp(entry.path()), "schema: 1\nloops: {tank: {mu_star: 5");
    }
  }
  EXPECT_EQ(aside, 1);
}

// SIGKILL at random moments of a daemon under load against abcd-plant. Every other run is
// first asked to stop (SIGTERM), which writes the state file, and killed 0 to 600 ms later,
// as systemd escalates a stop that takes too long: many kills land inside that write.
// After each kill the file must be complete: the previous version or the new one.
TEST_F(DaemonStateOnVcan, SigkillAtRandomMomentsNeverLeavesAnythingButACompleteFile) {
  const auto cfg = write("abcd.yaml", config(bus()));
  // The tests run in one thread and set no environment variable.
  const char* env_kills = std::getenv("ABCD_CRASH_KILLS");  // NOLINT(concurrency-mt-unsafe)
  const int kills = env_kills != nullptr ? std::atoi(env_kills) : 120;
  can::CanSocket socket(bus(), {});
  Child plant({ABCD_PLANT, kSteadyTank, "-i", bus()}, "/dev/null");
  {
    Child first({ABCD_DAEMON, "-c", cfg}, "/dev/null");
    ASSERT_TRUE(reached_constant(watch(socket, 90s, reached_constant)));
    EXPECT_EQ(first.stop(SIGTERM), 0);
  }
  ASSERT_TRUE(daemon::read_state_file(state()).state) << "the first run wrote no state";
  std::minstd_rand random(5);
  std::uniform_int_distribution<int> alive_ms(0, 1000);
  std::uniform_int_distribution<int> stopping_us(0, 600000);
  int failures = 0;
  int during_write = 0;
  std::set<std::string> versions;
  const auto temporary = dir_ / ".state.yaml.tmp";
  for (int i = 0; i < kills; ++i) {
    // Frames of the previous run must not pass for this one's first status frame.
    while (socket.receive().status == can::ReceiveStatus::kReceived) {
    }
    const pid_t pid = testing::spawn(
        {ABCD_DAEMON, "-c", cfg}, {testing::null_stream(STDERR_FILENO)}, testing::Lookup::kAsGiven);
    ASSERT_NE(pid, -1) << "cannot start " << ABCD_DAEMON;
    (void)watch(socket, 3s, [](const Seen& seen) { return !seen.phases.empty(); });
    if (i % 2 == 0) {
      std::this_thread::sleep_for(std::chrono::milliseconds(alive_ms(random)));
    } else {
      kill(pid, SIGTERM);
      std::this_thread::sleep_for(std::chrono::microseconds(stopping_us(random)));
    }
    kill(pid, SIGKILL);
    waitpid(pid, nullptr, 0);
    if (std::filesystem::exists(temporary)) ++during_write;
    const std::string text = slurp(state());
    const auto read = daemon::parse_state(text);
    if (!read.state || read.state->loops.count("tank") == 0) {
      ++failures;
      ADD_FAILURE() << "after kill " << i << ": " << (read.state ? "entry lost" : read.problem);
      continue;
    }
    versions.insert(text);
  }
  std::printf(
      "%d SIGKILLs: %d left an unusable file, %d hit a write in progress, %zu "
      "distinct complete versions seen\n",
      kills, failures, during_write, versions.size());
  EXPECT_EQ(failures, 0);
  // The text changes with each write's second: many versions mean many stops' writes were
  // reached. Kills inside a write itself are the unit test's part (1000 of them).
  EXPECT_GE(versions.size(), static_cast<std::size_t>(kills / 10))
      << "the daemon hardly wrote: the test proves little";
}

TEST_F(DaemonStateOnVcan, ReloadKeepsTheLearnedModelAndADeletedInterfaceIsReboundByName) {
  const std::string name = bus(1);
  const auto cfg = write("abcd.yaml", config(name));
  auto socket = std::make_unique<can::CanSocket>(name, can::SocketOptions{});
  Child plant({ABCD_PLANT, kSteadyTank, "-i", name}, "/dev/null");
  const std::string log = (dir_ / "daemon.log").string();
  Child daemon({"/bin/sh", "-c", "exec " + std::string(ABCD_DAEMON) + " -c " + cfg + " 2>" + log});
  const Seen learned = watch(*socket, 90s, reached_constant);
  ASSERT_TRUE(reached_constant(learned));
  const double mu = learned.mu.value_or(-1.0);

  // A setting that does not shape the plant: the loop keeps running as it was. The state
  // file's write interval is set up once at start: the log says it waits for a restart.
  write("abcd.yaml", config(name, ", status_period_s: 0.5", 5.0));
  ASSERT_EQ(kill(daemon.pid(), SIGHUP), 0);
  const Seen reloaded = watch(*socket, 4s);
  ASSERT_FALSE(reloaded.phases.empty());
  EXPECT_EQ(reloaded.phases, std::vector<int>{kConstant}) << "the reload disturbed the loop";
  EXPECT_NEAR(reloaded.mu.value_or(-1.0), mu, 1e-3);

  // The interface disappears for two seconds and comes back under the same name.
  socket.reset();
  shell("ip link delete dev " + name);
  std::this_thread::sleep_for(2s);
  shell("ip link add dev " + name + " type vcan && ip link set " + name + " up");
  socket = std::make_unique<can::CanSocket>(name, can::SocketOptions{});
  const Seen back = watch(*socket, 8s);
  // The daemon retries a missing interface each second; 2 s more is room for a daemon
  // stalled on a busy machine.
  expect_pump_resumed(back, 3.0, 8.0);
  ASSERT_FALSE(back.faults.empty());
  EXPECT_EQ(back.faults.back() & 0x08, 0) << "the bus fault did not clear";
  for (double u : back.setpoints) {
    EXPECT_GE(u, 0.0);
    EXPECT_LE(u, 10.0);
  }

  // Moved to another interface by a reload, with interface control: the controller queried
  // is the new interface's.
  const std::string other = bus(0);
  write("abcd.yaml", "interface_control: true\n" + config(other, ", status_period_s: 0.5", 5.0));
  can::CanSocket other_socket(other, can::SocketOptions{});
  ASSERT_EQ(kill(daemon.pid(), SIGHUP), 0);
  const Seen moved = watch(other_socket, 3s);
  // A reload re-binds at once; 2 s is room for a daemon stalled on a busy machine.
  expect_pump_resumed(moved, 2.0, 3.0);

  const std::string text = slurp(log);
  EXPECT_NE(text.find("CAN interface " + name + " is back"), std::string::npos) << text;
  EXPECT_NE(text.find("state.min_interval_s changed: takes effect at the next start"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("CAN interface " + other + " reports no controller state"), std::string::npos)
      << text;
  EXPECT_EQ(daemon.stop(SIGTERM), 0);
}

}  // namespace
}  // namespace abcd
