// The pump's drive on a real vcan bus: abcd against abcd-plant with a run-enable (0x6200 sub 1
// bit 0 in RPDO1) and the drive's run and fault contacts (inputs 6 and 7). The run-enable on
// the bus follows the pump setpoint frame by frame, the drive's run contact answers it, a drive
// trip (PlantCommand 11) is a pump fault within 1 s of the command's frame, and clear-fault
// after the trip was reset gives the pump back to the controller.
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <string>

#include "abcd/can/layout.hpp"
#include "abcd/can/signal.hpp"
#include "abcd/daemon/frames.hpp"
#include "abcd/protocol/values.hpp"
#include "vcan_support.hpp"

namespace abcd {
namespace {

using namespace std::chrono_literals;
using testing::Child;
using testing::receive_within;
using testing::shell;
namespace drive = protocol::drive;

// The diagnosis suite's fast sump (T = 2.7 s), started above its band: the pump cycles on
// and off within seconds while it learns.
constexpr const char* kSump =
    "name: drive-sump\nduration: 100000\nduty: empty\nactuator: {min: 0, max: 10}\n"
    "switches: {lower: {w: 217.5, h: 2.5}, upper: {w: 247.5, h: 2.5}}\n"
    "plant: {model: first-order, T: 2.7, k: 8.09, z: 265, y0: 252}\n";

// What the bus said, as the test saw it.
struct DriveRecord {
  double setpoint = -1.0;  // the last PumpSetpoint
  int stops = 0;           // setpoints falling to 0
  int enable_frames = 0;
  int enable_on = 0;
  int enable_mismatches = 0;        // a run-enable that disagrees with the setpoint before it
  bool running_seen = false;        // AbcdAlarm.Drive said the run contact is closed
  double injected_at = -1.0;        // PlantCommand 11's frame
  double tripped_at = -1.0;         // AbcdAlarm.Drive's kTripped
  bool stopped_after_trip = false;  // the setpoint and the run-enable at 0 after it
  double reset_at = -1.0;           // PlantCommand 0 and clear-fault sent
  std::uint8_t drive_after_clear = 0xFF;
  double setpoint_after_clear = -1.0;  // the highest setpoint after clear-fault
  bool enable_after_clear = false;     // the run-enable on again after it
};

class DriveOnVcan : public testing::VcanDirTest {
 protected:
  static can::SocketOptions drive_frames() {
    can::SocketOptions options;
    options.filters = {{daemon::frames::kAlarmBase, true},
                       {can::layout::pump_setpoint(1).id, false},
                       {protocol::kRpdo1Base + 1, false},
                       {can::layout::plant_fault(1).id, true}};
    return options;
  }

  static void note_setpoint(DriveRecord& r, double t, double u) {
    if (r.setpoint > 0.0 && u == 0.0) ++r.stops;
    r.setpoint = u;
    if (r.reset_at > 0 && t > r.reset_at)
      r.setpoint_after_clear = std::max(r.setpoint_after_clear, u);
  }

  static void note_run_enable(DriveRecord& r, double t, bool on) {
    ++r.enable_frames;
    r.enable_on += on ? 1 : 0;
    // The run-enable goes out right after the setpoint of the same wake-up.
    if (on != (r.setpoint > 0.0)) ++r.enable_mismatches;
    if (r.tripped_at > 0 && r.reset_at < 0 && !on && r.setpoint == 0.0) r.stopped_after_trip = true;
    if (r.reset_at > 0 && t > r.reset_at && on) r.enable_after_clear = true;
  }

  static void note_drive(DriveRecord& r, double t, std::uint8_t bits) {
    if ((bits & drive::kRunning) != 0) r.running_seen = true;
    if (r.injected_at > 0 && r.tripped_at < 0 && (bits & drive::kTripped) != 0) r.tripped_at = t;
    if (r.reset_at > 0 && t > r.reset_at + 0.5) r.drive_after_clear = bits;
  }

  // One frame at t (seconds since the first) into the record.
  static void note(DriveRecord& r, double t, const can::Frame& f) {
    static const auto pump = can::layout::pump_setpoint(1);
    static const auto alarm = daemon::frames::drive(0);
    static const auto command = can::layout::plant_fault(1);
    if (pump.matches(f)) {
      note_setpoint(r, t, can::decode(pump, f.payload()).value_or(-1.0));
    } else if (f.id == protocol::kRpdo1Base + 1 && !f.extended && f.length == 1) {
      note_run_enable(r, t, (f.data[0] & 0x01U) != 0);
    } else if (command.matches(f)) {
      if (f.data[0] == static_cast<std::uint8_t>(protocol::PlantFault::kDriveTrip)) {
        r.injected_at = t;
      }
    } else if (alarm.matches(f)) {
      note_drive(r, t, static_cast<std::uint8_t>(can::decode(alarm, f.payload()).value_or(0)));
    }
  }
};

TEST_F(DriveOnVcan, TheRunEnableFollowsThePumpATripIsAFaultWithinASecondAndClearFaultRestores) {
  const auto scenario = write("sump.yaml", kSump);
  const auto config =
      write("abcd.yaml", "interface: " + bus() +
                             "\nloops:\n  - {name: sump, node_id: 1, duty: empty, drive: "
                             "{run_enable: {output: 1, bit: 0}, running: {bit: 6}, "
                             "drive_fault: {bit: 7}, run_feedback_timeout_s: 2}}\n");
  can::CanSocket socket(bus(), drive_frames());
  Child plant({ABCD_PLANT, scenario, "-i", bus(), "--run-enable", "--drive-feedback"}, "/dev/null");
  Child abcd({ABCD_DAEMON, "-c", config});
  ASSERT_TRUE(plant.running() && abcd.running());

  DriveRecord r;
  double origin = -1.0;
  bool trip_sent = false;
  const std::string plant_command = "cansend " + bus() + " 18ABCF81#";
  const auto start = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - start < 30s) {
    const auto got = receive_within(socket, 100ms);
    if (got.status != can::ReceiveStatus::kReceived || got.received.is_error) continue;
    const double stamp = std::chrono::duration<double>(got.received.timestamp).count();
    if (origin < 0) origin = stamp;
    const double t = stamp - origin;
    note(r, t, got.received.frame);
    // Tripped while the pump runs, after a whole on-off cycle.
    if (!trip_sent && r.stops >= 1 && r.setpoint > 0.0 && t > 5.0) {
      shell(plant_command + "0B");
      trip_sent = true;
    }
    // Reset at the drive 2 s after abcd named the trip, and the fault cleared with it.
    if (r.tripped_at > 0 && r.reset_at < 0 && t > r.tripped_at + 2.0) {
      shell(plant_command + "00");
      shell("cansend " + bus() + " 18ABCE00#04");
      r.reset_at = t;
    }
    if (r.reset_at > 0 && t > r.reset_at + 8.0) break;
  }
  EXPECT_EQ(abcd.stop(SIGTERM), 0);

  EXPECT_GT(r.enable_frames, 50);
  EXPECT_GT(r.enable_on, 0);
  EXPECT_LT(r.enable_on, r.enable_frames) << "the run-enable never went off";
  EXPECT_EQ(r.enable_mismatches, 0) << "a run-enable that is not the setpoint's";
  EXPECT_TRUE(r.running_seen) << "the drive's run contact never reached AbcdAlarm.Drive";
  ASSERT_GT(r.injected_at, 0.0) << "the trip's PlantCommand was not seen";
  ASSERT_GT(r.tripped_at, 0.0) << "the trip never became a fault";
  const double latency = r.tripped_at - r.injected_at;
  EXPECT_LE(latency, 1.0);
  EXPECT_TRUE(r.stopped_after_trip) << "the pump and its run-enable did not go off";
  ASSERT_GT(r.reset_at, 0.0);
  EXPECT_EQ(r.drive_after_clear & (drive::kTripped | drive::kNoRunFeedback | drive::kFaultInput), 0)
      << "clear-fault after the reset left a drive fault";
  EXPECT_GT(r.setpoint_after_clear, 0.0) << "the pump did not run again after clear-fault";
  EXPECT_TRUE(r.enable_after_clear) << "the run-enable did not come back after clear-fault";
  std::printf(
      "drive trip: PlantCommand at %.3f s, AbcdAlarm.Drive tripped %.1f ms later (bound 1000 ms); "
      "%d run-enable frames, %d on, %d disagreeing with the setpoint\n",
      r.injected_at, 1000.0 * latency, r.enable_frames, r.enable_on, r.enable_mismatches);
}

}  // namespace
}  // namespace abcd
