// The pump policies on a real vcan bus, read from the frames: a pump that runs dry
// (abcd-plant's PlantCommand 6) is stopped after max_run_time_s at full output, retried,
// locked out after its tries until clear-fault; and manual mode returns to auto after
// manual_timeout_s.
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "abcd/can/layout.hpp"
#include "abcd/can/signal.hpp"
#include "abcd/daemon/frames.hpp"
#include "abcd/daemon/loop.hpp"
#include "bus_record.hpp"
#include "vcan_support.hpp"

namespace abcd {
namespace {

using namespace std::chrono_literals;
using testing::Child;
using testing::Seen;

class PumpPolicyOnVcan : public testing::VcanDirTest {};

TEST_F(PumpPolicyOnVcan, ADryPumpIsStoppedRetriedLockedOutAndManualModeTimesOut) {
  const auto scenario = write("tank.yaml",
                              "name: tank\nduration: 1000\nactuator: {min: 0, max: 10}\n"
                              "switches: {lower: {w: 217.5, h: 2.5}, upper: {w: 247.5, h: 2.5}}\n"
                              "plant: {model: first-order, T: 2.7, k: 8.09, z: 192.05, y0: 200}\n");
  const auto config =
      write("abcd.yaml", "interface: " + bus() +
                             "\nloops:\n  - name: tank\n    node_id: 1\n"
                             "    pump_protection: {max_run_time_s: 6}\n"
                             "    no_progress: {action: stop, retry_after_s: 4, max_tries: 1}\n"
                             "    manual_timeout_s: 3\n");
  can::CanSocket socket(bus(), testing::loop_frames());
  Child plant({ABCD_PLANT, scenario, "-i", bus()}, "/dev/null");
  Child abcd({ABCD_DAEMON, "-c", config});
  ASSERT_TRUE(plant.running() && abcd.running());

  const std::string plant_command = "cansend " + bus() + " 18ABCF81#";
  const std::string command = "cansend " + bus() + " 18ABCE00#";
  // Full output from the start (the level is below the band) with a pump that moves
  // nothing: stopped at about 7 s, retried at 11 s, stopped and locked out at 17 s.
  const auto seen = testing::record(socket, 42s,
                                    {{0.5, plant_command + "06"},
                                     {24.0, plant_command + "00"},  // the pump works again
                                     {24.5, command + "04"},        // clear-fault
                                     {34.0, command + "028813"}});  // manual 5 V, for 3 s
  const auto any = [&](double from, double to, const std::function<bool(const Seen&)>& what) {
    return testing::any(seen, from, to, what);
  };
  const auto all = [&](double from, double to, const std::function<bool(const Seen&)>& what) {
    return testing::all(seen, from, to, what);
  };
  using daemon::alarm::kDryRunStop;
  using daemon::alarm::kLockedOut;
  // Stopped, then retried at full output, then stopped for good.
  EXPECT_TRUE(any(1.0, 9.0, [](const Seen& s) { return s.setpoint == 10.0; }));
  EXPECT_TRUE(any(5.0, 11.0, [](const Seen& s) {
    return s.setpoint == 0.0 && (s.alarms & kDryRunStop) != 0 && (s.faults & 4) != 0;
  }));
  EXPECT_TRUE(any(9.0, 17.0, [](const Seen& s) { return s.setpoint == 10.0 && s.alarms == 0; }));
  EXPECT_TRUE(all(20.0, 24.0, [](const Seen& s) {
    return s.setpoint == 0.0 && s.alarms == (kDryRunStop | kLockedOut);
  }));
  // After clear-fault the pump that works again runs and the switches move: no new stop.
  EXPECT_TRUE(any(25.0, 30.0, [](const Seen& s) { return s.setpoint == 10.0; }));
  EXPECT_TRUE(all(26.0, 34.0, [](const Seen& s) { return s.alarms == 0; }));
  // Manual 5 V for manual_timeout_s, then auto again.
  EXPECT_TRUE(any(34.5, 36.5, [](const Seen& s) { return s.phase == 9 && s.setpoint == 5.0; }));
  EXPECT_TRUE(all(39.0, 42.0, [](const Seen& s) { return s.phase != 9; }));
  EXPECT_EQ(abcd.stop(SIGTERM), 0);
}

}  // namespace
}  // namespace abcd
