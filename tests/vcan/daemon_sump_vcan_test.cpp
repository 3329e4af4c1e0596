// A sump loop with both alarm floats, abcd against abcd-plant on a real vcan bus: the high
// float forces full output over manual mode, the low float stops a dry-running pump, off
// still stops it, and the alarms latch until clear-fault; all read from the frames.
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

class SumpOnVcan : public testing::VcanDirTest {};

// The seed's tank as a fast sump: z = 265 mm, so 0.5 V lets it rise over the high float
// (wet at 257 mm) and 10 V draws it under the low float (dry at 195 mm); 5 V holds it in
// the band.
constexpr const char* kSump =
    "name: sump\nduration: 1000\nduty: empty\nactuator: {min: 0, max: 10}\n"
    "switches: {lower: {w: 217.5, h: 2.5}, upper: {w: 247.5, h: 2.5}, high: {w: 255, h: 2}, "
    "low: {w: 200, h: 5}}\n"
    "plant: {model: first-order, T: 2.7, k: 8.09, z: 265, y0: 230}\n";

TEST_F(SumpOnVcan, AlarmFloatsOverrideManualModeButNotOffAndLatchUntilClearFault) {
  const auto scenario = write("sump.yaml", kSump);
  const auto config =
      write("sump-abcd.yaml", "interface: " + bus() +
                                  "\nloops:\n  - {name: sump, node_id: 1, duty: empty, "
                                  "safe_output: 5, alarms: {high: {}, low: {}}}\n");
  can::CanSocket socket(bus(), testing::loop_frames());
  Child plant({ABCD_PLANT, scenario, "-i", bus()}, "/dev/null");
  Child abcd({ABCD_DAEMON, "-c", config});
  ASSERT_TRUE(plant.running() && abcd.running());

  const std::string command = "cansend " + bus() + " 18ABCE00#";
  // Relative to the first frame. Each step waits long enough for the fast sump (T = 2.7 s)
  // to reach the float it is driven to, with margin for a busy machine.
  const auto seen = testing::record(socket, 46s,
                                    {{3.0, command + "02F401"},   // manual 0.500 V: it floods
                                     {15.0, command + "01"},      // off: stops the pump
                                     {20.0, command + "021027"},  // manual 10 V: it runs dry
                                     {32.0, command + "028813"},  // manual 5 V: in the band
                                     {40.0, command + "04"}});    // clear-fault: latches go
  const auto any = [&](double from, double to, const std::function<bool(const Seen&)>& what) {
    return testing::any(seen, from, to, what);
  };
  const auto last_before = [&](double t) { return testing::last_before(seen, t); };
  using daemon::alarm::kHigh;
  using daemon::alarm::kHighLatched;
  using daemon::alarm::kLow;
  using daemon::alarm::kLowLatched;
  // Manual 0.5 V: the level rises over the high float, and the pump runs at full speed.
  EXPECT_TRUE(any(3.0, 15.0, [](const Seen& s) { return (s.alarms & kHigh) != 0; }));
  EXPECT_TRUE(any(3.0, 15.0, [](const Seen& s) { return s.setpoint == 10.0 && s.phase == 11; }));
  EXPECT_TRUE(any(3.0, 15.0, [](const Seen& s) { return s.setpoint == 0.5; }));
  // Off: nothing but 0 V from 1.5 s after the command, flooding or not.
  EXPECT_FALSE(any(16.5, 20.0, [](const Seen& s) { return s.setpoint != 0.0; }));
  // Manual 10 V: the pump draws the level under the low float, and stops.
  EXPECT_TRUE(any(20.0, 32.0, [](const Seen& s) { return (s.alarms & kLow) != 0; }));
  EXPECT_TRUE(any(21.5, 32.0, [](const Seen& s) { return s.setpoint == 0.0 && s.phase == 11; }));
  EXPECT_TRUE(any(20.0, 32.0, [](const Seen& s) { return s.setpoint == 10.0; }));
  // Manual 5 V holds the level in the band; both alarms stay latched until clear-fault.
  const Seen settled = last_before(40.0);
  EXPECT_EQ(settled.alarms, kHighLatched | kLowLatched);
  EXPECT_EQ(settled.setpoint, 5.0);
  EXPECT_EQ(last_before(46.0).alarms, 0);
  EXPECT_TRUE(testing::all(seen, 0.0, 46.0, [](const Seen& s) { return s.setpoint <= 10.0; }));
  EXPECT_EQ(abcd.stop(SIGTERM), 0);
}

}  // namespace
}  // namespace abcd
