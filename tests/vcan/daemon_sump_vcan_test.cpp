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
#include "vcan_support.hpp"

namespace abcd {
namespace {

using namespace std::chrono_literals;
using testing::Child;
using testing::receive_within;
using testing::shell;

class SumpOnVcan : public testing::VcanDirTest {};

struct Seen {
  double t = 0.0;
  double setpoint = -1.0;
  int phase = -1;
  int alarms = -1;
};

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
  can::SocketOptions options;
  options.filters = {
      {can::layout::kStatusBase, true}, {daemon::frames::kAlarmBase, true}, {0x301, false}};
  can::CanSocket socket(bus(), options);
  Child plant({ABCD_PLANT, scenario, "-i", bus()}, "/dev/null");
  Child abcd({ABCD_DAEMON, "-c", config});
  ASSERT_TRUE(plant.running() && abcd.running());

  const auto pump = can::layout::pump_setpoint(1);
  const auto phase = daemon::frames::status_phase(0);
  const auto alarms = daemon::frames::alarms(0);
  const std::string command = "cansend " + bus() + " 18ABCE00#";
  // Relative to the first frame. Each step waits long enough for the fast sump (T = 2.7 s)
  // to reach the float it is driven to, with margin for a busy machine.
  std::vector<std::pair<double, std::string>> script = {
      {3.0, command + "02F401"},   // manual 0.500 V: the sump floods
      {15.0, command + "01"},      // off: stops the pump even while flooding
      {20.0, command + "021027"},  // manual 10.000 V: the sump runs dry
      {32.0, command + "028813"},  // manual 5.000 V: in the band, the floats recover
      {40.0, command + "04"}};     // clear-fault: the latches go
  std::vector<Seen> seen;
  Seen now;
  double origin = -1.0;
  const auto start = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - start < 46s) {
    const auto r = receive_within(socket, 100ms);
    if (r.status == can::ReceiveStatus::kReceived && !r.received.is_error) {
      const auto& f = r.received.frame;
      const double t = std::chrono::duration<double>(r.received.timestamp).count();
      if (origin < 0) origin = t;
      now.t = t - origin;
      if (pump.matches(f)) now.setpoint = *can::decode(pump, f.payload());
      if (phase.matches(f)) now.phase = static_cast<int>(*can::decode(phase, f.payload()));
      if (alarms.matches(f)) now.alarms = static_cast<int>(*can::decode(alarms, f.payload()));
      seen.push_back(now);
    }
    const double elapsed = seen.empty() ? 0.0 : now.t;
    while (!script.empty() && elapsed >= script.front().first) {
      shell(script.front().second);
      script.erase(script.begin());
    }
  }
  ASSERT_TRUE(script.empty()) << "the bus went quiet";
  const auto any = [&](double from, double to, const std::function<bool(const Seen&)>& what) {
    for (const Seen& s : seen) {
      if (s.t >= from && s.t < to && what(s)) return true;
    }
    return false;
  };
  const auto last_before = [&](double t) {
    Seen last;
    for (const Seen& s : seen) {
      if (s.t < t) last = s;
    }
    return last;
  };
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
  for (const Seen& s : seen) {
    if (s.setpoint >= 0.0) {
      EXPECT_GE(s.setpoint, 0.0);
      EXPECT_LE(s.setpoint, 10.0);
    }
  }
  EXPECT_EQ(abcd.stop(SIGTERM), 0);
}

}  // namespace
}  // namespace abcd
