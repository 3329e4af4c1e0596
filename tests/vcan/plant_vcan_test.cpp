// abcd-plant on a real vcan bus, driven with raw frames as a CANopen master would: NMT
// start, SDO downloads, 8-byte RPDO2.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fcntl.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <thread>
#include <vector>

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

class PlantOnVcan : public testing::VcanDirTest {
 protected:
  void SetUp() override {
    VcanDirTest::SetUp();
    if (IsSkipped() || HasFailure()) return;
    // T = 2 s: the paper tank, 27 times faster. Starts at its u = 0 steady state.
    scenario_ = write("fast.yaml",
                      "name: fast\nduration: 100\nactuator: {min: 0, max: 10}\n"
                      "switches: {lower: {w: 217.5, h: 2.5}, upper: {w: 247.5, h: 2.5}}\n"
                      "plant: {model: first-order, T: 2, k: 8.09, z: 192.05, y0: 192.05}\n");
  }
  std::filesystem::path scenario_;
};

double to_seconds(std::chrono::nanoseconds ns) {
  return std::chrono::duration<double>(ns).count();
}

using Bytes = std::vector<std::uint8_t>;

Bytes bytes(const can::Frame& f) {
  return {f.data.begin(), f.data.begin() + f.length};
}

// The next frame with identifier `id` within `timeout`, others skipped.
std::optional<can::Received> next_with_id(can::CanSocket& socket, std::uint32_t id,
                                          std::chrono::milliseconds timeout = 5s) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    const auto r = receive_within(socket, std::chrono::duration_cast<std::chrono::milliseconds>(
                                              deadline - std::chrono::steady_clock::now()));
    if (r.status == can::ReceiveStatus::kReceived && r.received.frame.id == id) return r.received;
  }
  return std::nullopt;
}

// The kernel time of the next TPDO1 whose inputs differ from `from`.
std::pair<double, std::uint8_t> next_change(can::CanSocket& socket, std::uint8_t from) {
  for (;;) {
    const auto r = next_with_id(socket, 0x181);
    if (!r) return {-1.0, from};
    if (r->frame.length >= 1 && r->frame.data[0] != from) {
      return {to_seconds(r->timestamp), r->frame.data[0]};
    }
  }
}

void expect_boot_up(can::CanSocket& socket) {
  const auto boot = next_with_id(socket, 0x701);
  ASSERT_TRUE(boot) << "no boot-up message";
  EXPECT_EQ(bytes(boot->frame), Bytes{0x00});
}

// What a CANopen master does with the module once it has booted: NMT start (the first
// TPDO1 at once) and the TPDO1 event timer over SDO, answered.
void start_node(can::CanSocket& socket, const std::string& bus) {
  shell("cansend " + bus + " 000#0101");
  const auto first = next_with_id(socket, 0x181, 2s);
  ASSERT_TRUE(first) << "no TPDO1 after NMT start";
  shell("cansend " + bus + " 601#2B00180564000000");  // 0x1800 sub 5 = 100 ms
  const auto answer = next_with_id(socket, 0x581, 2s);
  ASSERT_TRUE(answer) << "no SDO answer";
  EXPECT_EQ(bytes(answer->frame), (Bytes{0x60, 0x00, 0x18, 0x05, 0, 0, 0, 0}));
}

can::SocketOptions node_frames() {
  can::SocketOptions options;
  options.filters = {
      {0x081, false}, {0x181, false}, {0x301, false}, {0x581, false}, {0x701, false}};
  return options;
}

// The input u (second column) of the last row of abcd-plant's --log; none for an empty log.
std::optional<double> last_logged_input(const std::filesystem::path& log) {
  std::ifstream in(log);
  std::string last;
  for (std::string line; std::getline(in, line);) last = line;
  if (last.empty()) return std::nullopt;
  return std::stod(last.substr(last.find(',') + 1));
}

TEST_F(PlantOnVcan, BootsPreOperationalTakesNmtSdoAndRpdo2AndSwitchFramesFollowTheModel) {
  const auto log = dir_ / "plant.csv";
  const auto dump = dir_ / "candump.log";
  Child candump({"candump", "-L", bus()}, dump.string());
  ASSERT_TRUE(candump.running());
  can::CanSocket socket(bus(), node_frames());  // before the plant: its boot-up is seen
  Child plant({ABCD_PLANT, scenario_.string(), "-i", bus(), "--level-frame", "--log", log.string(),
               "--duration", "14"},
              "/dev/null");
  ASSERT_TRUE(plant.running());
  expect_boot_up(socket);
  if (HasFatalFailure()) return;
  EXPECT_FALSE(next_with_id(socket, 0x181, 500ms)) << "a TPDO1 in pre-operational";

  shell("cansend " + bus() + " 000#0101");
  const auto first = next_with_id(socket, 0x181, 2s);
  ASSERT_TRUE(first) << "no TPDO1 after NMT start";
  EXPECT_EQ(bytes(first->frame), Bytes{0x00});  // both switches dry
  EXPECT_FALSE(next_with_id(socket, 0x181, 500ms)) << "event-driven: no repetition yet";
  shell("cansend " + bus() + " 601#2B00180564000000");  // 0x1800 sub 5 = 100 ms
  const auto answer = next_with_id(socket, 0x581, 2s);
  ASSERT_TRUE(answer) << "no SDO answer";
  EXPECT_EQ(bytes(answer->frame), (Bytes{0x60, 0x00, 0x18, 0x05, 0, 0, 0, 0}));
  const auto repeat1 = next_with_id(socket, 0x181, 1s);
  const auto repeat2 = next_with_id(socket, 0x181, 1s);
  ASSERT_TRUE(repeat1 && repeat2) << "the event timer does not repeat TPDO1";
  const double period = to_seconds(repeat2->timestamp - repeat1->timestamp);
  EXPECT_GT(period, 0.09);
  EXPECT_LT(period, 0.3);

  shell("cansend " + bus() + " 301#1027000000000000");  // output 1 at 10.000 V
  const auto filling = next_with_id(socket, 0x301, 2s);
  ASSERT_TRUE(filling);
  const double filling_from = to_seconds(filling->timestamp);
  const auto [lower_on, state1] = next_change(socket, 0b00);
  const auto [upper_on, state2] = next_change(socket, state1);
  EXPECT_EQ(state1, 0b01);
  EXPECT_EQ(state2, 0b11);

  shell("cansend " + bus() + " 301#0000000000000000");
  const auto draining = next_with_id(socket, 0x301, 2s);
  ASSERT_TRUE(draining);
  const double draining_from = to_seconds(draining->timestamp);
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

TEST_F(PlantOnVcan, AShortRpdoIsRefusedWithEmcyAndAPowerBlipBootsTheModuleAgain) {
  const auto log = dir_ / "blip.csv";
  can::CanSocket socket(bus(), node_frames());
  Child plant({ABCD_PLANT, scenario_.string(), "-i", bus(), "--log", log.string()}, "/dev/null");
  ASSERT_TRUE(plant.running());
  expect_boot_up(socket);
  start_node(socket, bus());
  if (HasFatalFailure()) return;
  shell("cansend " + bus() + " 301#1027000000000000");
  EXPECT_EQ(next_change(socket, 0b00).second, 0b01) << "the pump RPDO did not fill the tank";

  shell("cansend " + bus() + " 301#0000");  // the old two-byte PumpSetpoint
  const auto emcy = next_with_id(socket, 0x081, 2s);
  ASSERT_TRUE(emcy) << "no EMCY for a short RPDO2";
  EXPECT_EQ(bytes(emcy->frame), (Bytes{0x10, 0x82, 0x11, 0x02, 0x02, 0x08, 0x00, 0x00}));
  EXPECT_EQ(next_change(socket, 0b01).second, 0b11) << "the pump did not keep its input";

  ASSERT_EQ(kill(plant.pid(), SIGUSR1), 0);
  const auto blip = next_with_id(socket, 0x701, 2s);
  ASSERT_TRUE(blip) << "no boot-up after SIGUSR1";
  EXPECT_EQ(bytes(blip->frame), Bytes{0x00});
  EXPECT_FALSE(next_with_id(socket, 0x181, 500ms)) << "pre-operational again: no TPDO1";

  start_node(socket, bus());
  if (HasFatalFailure()) return;
  shell("cansend " + bus() + " 18ABCF81#05");  // PlantCommand reboot
  const auto reboot = next_with_id(socket, 0x701, 2s);
  ASSERT_TRUE(reboot) << "no boot-up after PlantCommand reboot";
  EXPECT_EQ(bytes(reboot->frame), Bytes{0x00});
  EXPECT_EQ(plant.stop(), 0);

  // The blip put the pump's output back at 0: the log's last input.
  const auto u = last_logged_input(log);
  ASSERT_TRUE(u);
  EXPECT_EQ(*u, 0.0);
}

TEST_F(PlantOnVcan, RecreatedInterfaceStillDeliversSetpointsToThePlant) {
  const std::string name = bus(1);
  const auto log = dir_ / "recreated.csv";
  std::optional<can::CanSocket> before(std::in_place, name, node_frames());
  Child plant({ABCD_PLANT, scenario_.string(), "-i", name, "--log", log.string()}, "/dev/null");
  ASSERT_TRUE(plant.running());
  expect_boot_up(*before);
  start_node(*before, name);
  if (HasFatalFailure()) return;
  before.reset();

  shell("ip link delete dev " + name);
  std::this_thread::sleep_for(2s);  // the plant finds it gone and retries every second
  shell("ip link add dev " + name + " type vcan && ip link set " + name + " up");
  can::CanSocket socket(name, node_frames());
  // Its event-timer TPDO1 on the new interface: it has re-opened its socket, and the module
  // stayed operational.
  const auto again = next_with_id(socket, 0x181, 5s);
  ASSERT_TRUE(again) << "the plant did not re-open the interface";
  EXPECT_EQ(bytes(again->frame), Bytes{0x00});

  // Full speed fills the tank past the lower switch within a second of plant time.
  shell("cansend " + name + " 301#1027000000000000");  // 10.000 V
  EXPECT_EQ(next_change(socket, 0b00).second, 0b01)
      << "the plant did not follow an RPDO2 sent after the re-creation";
  EXPECT_EQ(plant.stop(), 0);

  // And its log shows the input it received.
  const auto u = last_logged_input(log);
  ASSERT_TRUE(u);
  EXPECT_NEAR(*u, 10.0, 1e-6);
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
