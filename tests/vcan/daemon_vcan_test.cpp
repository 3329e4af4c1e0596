// abcd, the daemon, against abcd-plant on a real vcan bus.
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <thread>

#include "abcd/can/layout.hpp"
#include "abcd/can/signal.hpp"
#include "abcd/daemon/frames.hpp"
#include "abcd/daemon/loop_set.hpp"
#include "abcd/daemon/state_file.hpp"
#include "vcan_support.hpp"

namespace abcd {
namespace {

using namespace std::chrono_literals;
using testing::Child;
using testing::kFastTank;
using testing::kSteadyTank;
using testing::receive_within;
using testing::shell;
using testing::slurp;

// What the bus showed of one loop.
struct Observed {
  std::vector<int> phases;  // AbcdStatus.Phase, consecutive duplicates removed
  std::vector<std::pair<double, double>> setpoints;  // (time, value)
  std::vector<std::pair<double, int>> faults;        // (time, AbcdStatus.Faults)
  double first_constant = -1.0;
};

double seconds(std::chrono::nanoseconds ns) {
  return std::chrono::duration<double>(ns).count();
}

// Records status and pump frames of loop `index` / node `node` for `duration`; `act` is
// called with the elapsed time after every frame.
Observed observe(can::CanSocket& socket, std::chrono::seconds duration, unsigned index,
                 unsigned node, const std::function<void(double, const Observed&)>& act = {}) {
  Observed o;
  const auto status = daemon::frames::status_phase(index);
  const auto faults = daemon::frames::status_faults(index);
  const auto pump = can::layout::pump_setpoint(node);
  const auto start = std::chrono::steady_clock::now();
  double origin = -1.0;
  while (std::chrono::steady_clock::now() - start < duration) {
    const auto r = receive_within(socket, 200ms);
    if (r.status != can::ReceiveStatus::kReceived || r.received.is_error) continue;
    const auto& f = r.received.frame;
    const double t = seconds(r.received.timestamp);
    if (origin < 0) origin = t;
    if (status.matches(f)) {
      const int phase = static_cast<int>(*can::decode(status, f.payload()));
      if (o.phases.empty() || o.phases.back() != phase) o.phases.push_back(phase);
      if (phase == 5 && o.first_constant < 0) o.first_constant = t - origin;
      o.faults.emplace_back(t - origin, static_cast<int>(*can::decode(faults, f.payload())));
    } else if (pump.matches(f)) {
      o.setpoints.emplace_back(t - origin, *can::decode(pump, f.payload()));
    }
    if (act) act(t - origin, o);
  }
  return o;
}

// The I/O module's deadline monitor (RPDO2 event timer, docs/operations.md): a setpoint
// missing this long puts the pump at its fault value.
constexpr double kRpdoDeadline = 0.5;

// The pump frame is never out of range, and never missing for so long that the I/O module
// would put the pump at its fault value: the bound is that deadline, what the pump needs.
// How close to its 100 ms period the daemon keeps is a timing figure, measured by
// bench/run-daemon-bench (longest gap over 64 loops); under ASan in the TCG guest the gap
// was 254 ms, and 380 ms with a second guest beside it on two cores.
void expect_setpoints_sane(const Observed& o, double min, double max) {
  ASSERT_GT(o.setpoints.size(), 10U);
  double worst_gap = 0.0;
  for (std::size_t i = 0; i < o.setpoints.size(); ++i) {
    EXPECT_GE(o.setpoints[i].second, min);
    EXPECT_LE(o.setpoints[i].second, max);
    if (i > 0) worst_gap = std::max(worst_gap, o.setpoints[i].first - o.setpoints[i - 1].first);
  }
  EXPECT_LT(worst_gap, kRpdoDeadline);
  std::printf("pump frames: %zu, longest gap %.1f ms\n", o.setpoints.size(), 1e3 * worst_gap);
}

class DaemonOnVcan : public testing::VcanDirTest {};

// The phase codes abcd-sim's adaptive run passes through on the same scenario.
std::vector<int> simulated_phases(const std::string& scenario, double until, double* constant) {
  FILE* pipe = popen(
      (std::string(ABCD_SIM) + " " + scenario + " --controller adaptive --json").c_str(), "r");
  std::string text;
  std::array<char, 4096> buffer{};
  for (std::size_t n = 0; (n = fread(buffer.data(), 1, buffer.size(), pipe)) > 0;) {
    text.append(buffer.data(), n);
  }
  pclose(pipe);
  const auto report = nlohmann::json::parse(text);
  // The AbcdStatus.Phase value of a phase name, as abcd-sim's report spells it.
  const auto phase_code = [](const std::string& name) {
    int code = 0;
    while (const auto phase = daemon::status_phase_from_raw(code)) {
      if (daemon::to_string(*phase) == name) break;
      ++code;
    }
    return code;
  };
  std::vector<int> phases;
  for (const auto& e : report["controllers"]["adaptive"]["events"]) {
    if (e["t"].get<double>() > until) break;
    phases.push_back(phase_code(e["phase"].get<std::string>()));
    if (phases.back() == static_cast<int>(daemon::StatusPhase::kConstant) && *constant < 0) {
      *constant = e["t"].get<double>();
    }
  }
  return phases;
}

TEST_F(DaemonOnVcan, LearnsThePlantLikeAbcdSimRejectsTheDisturbanceAndStopsSafely) {
  double simulated_constant = -1.0;
  const auto expected = simulated_phases(kFastTank, 65.0, &simulated_constant);
  const auto config =
      write("one.yaml", "interface: " + bus() + "\nloops:\n  - {name: tank, node_id: 1}\n");
  can::SocketOptions options;
  options.filters = {{protocol::kStatusBase, true}, {0x301, false}};
  can::CanSocket socket(bus(), options);
  Child plant({ABCD_PLANT, kFastTank, "-i", bus(), "--duration", "80"}, "/dev/null");
  Child daemon({ABCD_DAEMON, "-c", config});
  ASSERT_TRUE(plant.running() && daemon.running());
  Observed o = observe(socket, 66s, 0, 1);
  EXPECT_EQ(daemon.stop(SIGTERM), 0);
  // The last PumpSetpoint after SIGTERM is the safe output.
  double last = -1.0;
  for (auto r = receive_within(socket, 500ms); r.status == can::ReceiveStatus::kReceived;
       r = receive_within(socket, 300ms)) {
    if (r.received.frame.id == 0x301) {
      last = *can::decode(can::layout::pump_setpoint(1), r.received.frame.payload());
    }
  }
  EXPECT_EQ(last, 0.0);
  ASSERT_FALSE(o.phases.empty());
  EXPECT_EQ(o.phases.front(), 10);  // fail-safe until the first switch frame
  o.phases.erase(o.phases.begin());
  EXPECT_EQ(o.phases, expected);
  // The same phases, so the same learning; the time to constant output is off by the delays
  // of the switch changes that drove it (0.85 s, 5 %, under ASan in a loaded TCG guest). A
  // tenth of abcd-sim's time (1.6 s) keeps twice that margin and still fails for a daemon
  // that spends one more switching half-cycle (1.8 s or more on this tank) before it.
  EXPECT_NEAR(o.first_constant, simulated_constant, 0.1 * simulated_constant);
  expect_setpoints_sane(o, 0.0, 10.0);
  std::printf("first constant output at %.2f s (abcd-sim: %.2f s)\n", o.first_constant,
              simulated_constant);
}

TEST_F(DaemonOnVcan, FaultsFromTheEmulatorAndCommandsFromCansend) {
  const auto scenario = write("steady.yaml",
                              "name: steady\nduration: 100\nactuator: {min: 0, max: 10}\n"
                              "switches: {lower: {w: 217.5, h: 2.5}, upper: {w: 247.5, h: 2.5}}\n"
                              "plant: {model: first-order, T: 2.7, k: 8.09, z: 192.05, y0: 200}\n");
  const auto config =
      write("faults.yaml",
            "interface: " + bus() + "\nloops:\n  - {name: tank, node_id: 1, safe_output: 1.5}\n");
  can::SocketOptions options;
  options.filters = {{protocol::kStatusBase, true}, {0x301, false}};
  can::CanSocket socket(bus(), options);
  Child plant({ABCD_PLANT, scenario, "-i", bus()}, "/dev/null");
  Child daemon({ABCD_DAEMON, "-c", config});
  ASSERT_TRUE(plant.running() && daemon.running());
  // Script, relative to the first frame: once constant, stop the switch frames, resume,
  // report the impossible combination, resume, send garbage, then drive by command.
  std::vector<std::pair<double, std::string>> script;
  double constant_at = -1.0;
  const auto act = [&](double t, const Observed& o) {
    if (constant_at < 0 && o.first_constant > 0) {
      constant_at = t;
      const std::string f = "cansend " + bus() + " 18ABCF81#";
      script = {{t + 1, f + "01"},
                {t + 6, f + "00"},
                {t + 9, f + "02"},
                {t + 11, f + "00"},
                {t + 14, f + "03"},
                {t + 16, "cansend " + bus() + " 18ABCE00#024C1D"},  // manual 7.500 V
                {t + 18, "cansend " + bus() + " 18ABCE00#01"},      // off
                {t + 20, "cansend " + bus() + " 18ABCE00#00"},      // auto
                {t + 21, "cansend " + bus() + " 18ABCE00#FF"}};     // unknown: rejected
    }
    while (!script.empty() && t >= script.front().first) {
      shell(script.front().second);
      script.erase(script.begin());
    }
  };
  const Observed o = observe(socket, 55s, 0, 1, act);
  ASSERT_GT(constant_at, 0.0) << "never reached constant output";
  const auto value_at = [&](double t) {
    double v = -1.0;
    for (const auto& [at, u] : o.setpoints) {
      if (at <= t) v = u;
    }
    return v;
  };
  const auto faults_at = [&](double t) {
    int f = -1;
    for (const auto& [at, bits] : o.faults) {
      if (at <= t) f = bits;
    }
    return f;
  };
  // Each check is 1.5 s or more after the step it checks and before the next one: a busy
  // machine delays a cansend and the daemon's answer to it, it brings none forward.
  const double mu = value_at(constant_at + 0.9);
  EXPECT_GT(mu, 1.5);
  // Switch frames stopped at +1 s: μ* held for a moment (0.5 s timeout, then the learned
  // model's hold time of about 1.3 s), then the safe output; the timeout bit is set.
  EXPECT_EQ(value_at(constant_at + 1.6), mu);
  EXPECT_EQ(value_at(constant_at + 5.5), 1.5);
  EXPECT_EQ(faults_at(constant_at + 5.5) & 1, 1);
  EXPECT_EQ(faults_at(constant_at + 8.5) & 1, 0);  // frames again: cleared
  // The impossible combination: safe output at once, sensor bit.
  EXPECT_EQ(value_at(constant_at + 10.5), 1.5);
  EXPECT_EQ(faults_at(constant_at + 10.5) & 2, 2);
  EXPECT_EQ(faults_at(constant_at + 13.5) & 2, 0);
  // Commands.
  EXPECT_EQ(value_at(constant_at + 17.5), 7.5);
  EXPECT_EQ(value_at(constant_at + 19.5), 0.0);
  EXPECT_NE(value_at(constant_at + 23.0), 0.0);
  expect_setpoints_sane(o, 0.0, 10.0);
  EXPECT_EQ(daemon.stop(SIGTERM), 0);  // survived all of it, and stops cleanly
}

TEST_F(DaemonOnVcan, TwoLoopsOnOneBusDoNotDisturbEachOther) {
  const auto second = write("second.yaml",
                            "name: second\nduration: 100\nactuator: {min: 0, max: 10}\n"
                            "switches: {lower: {w: 517.5, h: 2.5}, upper: {w: 547.5, h: 2.5}}\n"
                            "plant: {model: first-order, T: 2, k: 15, z: 487.5, y0: 600}\n");
  const auto config = write("two.yaml", "interface: " + bus() +
                                            "\nloops:\n  - {name: first, node_id: 1}\n"
                                            "  - {name: second, node_id: 2}\n");
  can::SocketOptions options;
  options.filters = {{protocol::kStatusBase + 1, true}, {0x302, false}};
  can::CanSocket socket(bus(), options);
  Child plant1({ABCD_PLANT, kFastTank, "-i", bus(), "--node-id", "1"}, "/dev/null");
  Child plant2({ABCD_PLANT, second, "-i", bus(), "--node-id", "2"}, "/dev/null");
  Child daemon({ABCD_DAEMON, "-c", config});
  const Observed o = observe(socket, 30s, 1, 2);
  ASSERT_GT(o.first_constant, 0.0);
  // The second plant needs (532.5 - 487.5) / 15 = 3 V to hold its band centre, the first
  // 5.47 V. Its half-cycles (0.5-1.6 s) are long enough that the guest's scheduling delays
  // of the switch frames move the learned output by 0.02 V at most (eight runs: 2.987-3.016);
  // with the 0.25 s halves of a faster plant they moved it by 0.06 V and more.
  ASSERT_FALSE(o.setpoints.empty());
  EXPECT_NEAR(o.setpoints.back().second, (532.5 - 487.5) / 15.0, 0.05);
  expect_setpoints_sane(o, 0.0, 10.0);
}

// abcd.service and abcd@can0 both enabled, or two gateways with the same configuration: two
// controllers write one pump's setpoint. Each notices the other's frames on the bus, and
// the one that started second leaves the state file to the first.
TEST_F(DaemonOnVcan, TwoDaemonsDrivingOnePumpBothReportTheSecondControllerUntilOneStops) {
  const auto state = dir_ / "two-daemons-state.yaml";
  std::filesystem::remove(state);
  const auto config =
      write("same.yaml", "interface: " + bus() + "\nstate: {file: " + state.string() +
                             ", min_interval_s: 0}\n" + "loops:\n  - {name: tank, node_id: 1}\n");
  const auto daemon_logging_to = [&config](const std::filesystem::path& log) {
    return std::vector<std::string>{
        "sh", "-c", "exec " + std::string(ABCD_DAEMON) + " -c " + config + " 2>" + log.string()};
  };
  const auto first_log = dir_ / "first.log";
  const auto second_log = dir_ / "second.log";
  can::SocketOptions options;
  options.filters = {{protocol::kStatusBase, true}, {0x301, false}};
  can::CanSocket socket(bus(), options);
  Child plant({ABCD_PLANT, kSteadyTank, "-i", bus()}, "/dev/null");
  Child first(daemon_logging_to(first_log));
  const pid_t first_pid = first.pid();
  const auto bit_in = [](const Observed& o, double from) {
    int with = 0;
    int without = 0;
    for (const auto& [t, bits] : o.faults) {
      if (t < from) continue;
      ((bits & daemon::fault::kSecondController) != 0 ? with : without) += 1;
    }
    return std::pair{with, without};
  };
  const Observed alone = observe(socket, 4s, 0, 1);
  EXPECT_EQ(bit_in(alone, 0.0).first, 0);

  auto second = std::make_unique<Child>(daemon_logging_to(second_log));
  const Observed both = observe(socket, 5s, 0, 1);
  // After a second, every status frame on the bus, from either daemon, has the bit.
  const auto [with, without] = bit_in(both, 1.5);
  EXPECT_GE(with, 4);
  EXPECT_EQ(without, 0);
  expect_setpoints_sane(both, 0.0, 10.0);

  EXPECT_EQ(second->stop(SIGTERM), 0);
  second.reset();
  const Observed after = observe(socket, 7s, 0, 1);
  // Quiet for kSecondControllerQuiet, then the next status frame says it is gone.
  const auto [late_with, late_without] = bit_in(after, daemon::kSecondControllerQuiet + 2.0);
  EXPECT_EQ(late_with, 0);
  EXPECT_GE(late_without, 1);
  EXPECT_EQ(first.stop(SIGTERM), 0);
  const std::string log = slurp(first_log);
  EXPECT_NE(log.find("two controllers are driving one pump"), std::string::npos) << log;
  EXPECT_NE(log.find("the other controller's frames have stopped"), std::string::npos) << log;
  const std::string second_said = slurp(second_log);
  EXPECT_NE(second_said.find("in use by another abcd (pid " + std::to_string(first_pid) + ")"),
            std::string::npos)
      << second_said;
  const auto stored = daemon::read_state_file(state.string());  // the first one's, on its stop
  EXPECT_TRUE(stored.state) << stored.problem;
}

}  // namespace
}  // namespace abcd
