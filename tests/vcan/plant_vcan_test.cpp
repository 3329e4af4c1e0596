// abcd-plant on a real vcan bus, driven by cansend pump frames.
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fcntl.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include "abcd/can/layout.hpp"
#include "abcd/can/signal.hpp"
#include "abcd/plant/plant.hpp"
#include "vcan_support.hpp"

namespace abcd {
namespace {

using namespace std::chrono_literals;
using testing::Child;
using testing::receive_within;
using testing::shell;

class PlantOnVcan : public testing::VcanTest {
 protected:
  void SetUp() override {
    VcanTest::SetUp();
    if (IsSkipped() || HasFailure()) return;
    dir_ = std::filesystem::temp_directory_path() / "abcd-plant-vcan";
    std::filesystem::create_directories(dir_);
    scenario_ = dir_ / "fast.yaml";
    // T = 2 s: the paper tank, 27 times faster. Starts at its u = 0 steady state.
    std::ofstream(scenario_)
        << "name: fast\nduration: 100\nactuator: {min: 0, max: 10}\n"
           "switches: {lower: {w: 217.5, h: 2.5}, upper: {w: 247.5, h: 2.5}}\n"
           "plant: {model: first-order, T: 2, k: 8.09, z: 192.05, y0: 192.05}\n";
  }
  std::filesystem::path dir_;
  std::filesystem::path scenario_;
};

double to_seconds(std::chrono::nanoseconds ns) {
  return std::chrono::duration<double>(ns).count();
}

// The kernel time of the next LevelSwitches frame whose state differs from `from`.
std::pair<double, std::uint8_t> next_change(can::CanSocket& socket, std::uint8_t from) {
  for (;;) {
    const auto r = receive_within(socket, 5s);
    if (r.status != can::ReceiveStatus::kReceived) return {-1.0, from};
    const auto& f = r.received.frame;
    if (f.id == 0x181 && f.length >= 1 && f.data[0] != from) {
      return {to_seconds(r.received.timestamp), f.data[0]};
    }
  }
}

TEST_F(PlantOnVcan, PumpFramesFillAndDrainTheTankAndSwitchFramesFollowTheModel) {
  const auto log = dir_ / "plant.csv";
  const auto dump = dir_ / "candump.log";
  Child candump({"candump", "-L", bus()}, dump.string());
  ASSERT_TRUE(candump.running());
  Child plant({ABCD_PLANT, scenario_.string(), "-i", bus(), "--level-frame", "--log", log.string(),
               "--duration", "12"},
              "/dev/null");
  ASSERT_TRUE(plant.running());

  can::SocketOptions options;
  options.filters = {{0x181, false}, {0x301, false}};
  can::CanSocket socket(bus(), options);
  ASSERT_EQ(next_change(socket, 0xFF).second, 0b00);  // the node is up, both switches dry
  std::this_thread::sleep_for(300ms);

  shell("cansend " + bus() + " 301#1027");  // 10.000 V
  auto setpoint = receive_within(socket, 2s);
  while (setpoint.status == can::ReceiveStatus::kReceived && setpoint.received.frame.id != 0x301) {
    setpoint = receive_within(socket, 2s);
  }
  ASSERT_EQ(setpoint.status, can::ReceiveStatus::kReceived);
  const double filling_from = to_seconds(setpoint.received.timestamp);
  const auto [lower_on, state1] = next_change(socket, 0b00);
  const auto [upper_on, state2] = next_change(socket, state1);
  EXPECT_EQ(state1, 0b01);
  EXPECT_EQ(state2, 0b11);

  shell("cansend " + bus() + " 301#0000");
  const auto stop = receive_within(socket, 2s);
  double draining_from = -1.0;
  for (auto r = stop; r.status == can::ReceiveStatus::kReceived; r = receive_within(socket, 2s)) {
    if (r.received.frame.id == 0x301) {
      draining_from = to_seconds(r.received.timestamp);
      break;
    }
  }
  ASSERT_GT(draining_from, 0.0);
  const auto [upper_off, state3] = next_change(socket, 0b11);
  const auto [lower_off, state4] = next_change(socket, state3);
  EXPECT_EQ(state3, 0b01);
  EXPECT_EQ(state4, 0b00);

  // The model's times, from the kernel timestamps of the pump frames.
  plant::FirstOrderPlant model(2.0, 8.09, 192.05, 192.05);
  const double predicted_lower_on = model.time_to_reach(220.0, 10.0);
  model.set_level(220.0);
  const double predicted_upper_on = predicted_lower_on + model.time_to_reach(250.0, 10.0);
  model.set_level(192.05);
  model.advance(draining_from - filling_from, 10.0);
  const double predicted_upper_off = model.time_to_reach(245.0, 0.0);
  model.set_level(245.0);
  const double predicted_lower_off = predicted_upper_off + model.time_to_reach(215.0, 0.0);
  // abcd-plant takes a pump frame's kernel timestamp as the moment its input changed, so a
  // switch edge early against the model means the model is wrong (half the hysteresis,
  // 2.5 units, moves an edge by 90 ms or more here): 25 ms bounds that. A late edge is also
  // the wake-up of a process, a few ms in an idle TCG guest, but 380 ms was seen for a
  // process stalled under ASan on a busy machine; 0.5 s is room for that and fails an edge
  // that is lost or far off the model. How late edges come is the figure printed below.
  constexpr double kEarly = 0.025;
  constexpr double kLate = 0.5;
  const auto expect_on_time = [](double seen, double predicted) {
    EXPECT_GE(seen, predicted - kEarly) << "a switch edge before the model's";
    EXPECT_LE(seen, predicted + kLate) << "a switch edge long after the model's";
  };
  expect_on_time(lower_on - filling_from, predicted_lower_on);
  expect_on_time(upper_on - filling_from, predicted_upper_on);
  expect_on_time(upper_off - draining_from, predicted_upper_off);
  expect_on_time(lower_off - draining_from, predicted_lower_off);
  std::printf(
      "switch frame times minus the model's (ms): lower on %+.2f, upper on %+.2f, "
      "upper off %+.2f, lower off %+.2f\n",
      1e3 * (lower_on - filling_from - predicted_lower_on),
      1e3 * (upper_on - filling_from - predicted_upper_on),
      1e3 * (upper_off - draining_from - predicted_upper_off),
      1e3 * (lower_off - draining_from - predicted_lower_off));

  EXPECT_EQ(plant.wait(), 0);
  candump.stop();
  // The bus log decodes through the DBC, with a decoder abcd did not write, to what the
  // emulator logged.
  shell("/usr/bin/python3 " ABCD_SOURCE_DIR "/tests/vcan/decode_candump.py " + dump.string() + " " +
        log.string() + " " ABCD_SOURCE_DIR "/docs/abcd.dbc");
}

// Whether a LevelSwitches frame reporting `state` arrives within `timeout`.
bool switches_reach(can::CanSocket& socket, std::uint8_t state, std::chrono::seconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    const auto r = receive_within(socket, 1s);
    if (r.status != can::ReceiveStatus::kReceived) continue;
    const auto& f = r.received.frame;
    if (f.id == 0x181 && f.length >= 1 && f.data[0] == state) return true;
  }
  return false;
}

TEST_F(PlantOnVcan, RecreatedInterfaceStillDeliversSetpointsToThePlant) {
  const std::string name = bus(1);
  const auto log = dir_ / "recreated.csv";
  Child plant({ABCD_PLANT, scenario_.string(), "-i", name, "--log", log.string()}, "/dev/null");
  ASSERT_TRUE(plant.running());
  {
    can::CanSocket socket(name, {});
    ASSERT_TRUE(switches_reach(socket, 0b00, 5s)) << "the plant did not start";
  }

  shell("ip link delete dev " + name);
  std::this_thread::sleep_for(2s);  // the plant finds it gone and retries every second
  shell("ip link add dev " + name + " type vcan && ip link set " + name + " up");
  can::CanSocket socket(name, {});
  // Its switch frames on the new interface: it has re-opened its socket.
  ASSERT_TRUE(switches_reach(socket, 0b00, 5s)) << "the plant did not re-open the interface";

  // Full speed fills the tank past the lower switch within a second of plant time.
  shell("cansend " + name + " 301#1027");  // 10.000 V
  EXPECT_TRUE(switches_reach(socket, 0b01, 10s))
      << "the plant did not follow a PumpSetpoint sent after the re-creation";
  EXPECT_EQ(plant.stop(), 0);

  // And its log shows the input it received.
  std::ifstream in(log);
  std::string line;
  std::string last;
  while (std::getline(in, line)) last = line;
  ASSERT_FALSE(last.empty());
  const auto u = std::stod(last.substr(last.find(',') + 1));
  EXPECT_NEAR(u, 10.0, 1e-6);
}

TEST_F(PlantOnVcan, MissingInterfaceExitsWithAClearMessage) {
  const auto out = dir_ / "missing.txt";
  const std::string command =
      std::string(ABCD_PLANT) + " " + scenario_.string() + " -i abcdnone0 2>" + out.string();
  const int status = std::system(command.c_str());  // NOLINT(concurrency-mt-unsafe): one thread
  EXPECT_EQ(WEXITSTATUS(status), 69);
  std::ifstream in(out);
  std::string message;
  std::getline(in, message);
  EXPECT_EQ(message, "abcd-plant: CAN interface abcdnone0: No such device");
}

}  // namespace
}  // namespace abcd
