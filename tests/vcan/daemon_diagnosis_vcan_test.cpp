// The float and valve diagnosis on a real vcan bus: abcd against abcd-plant, each fault
// injected with a PlantCommand frame and named in AbcdAlarm.Diagnosis within a bound, with
// no diagnosis bit ever set before the injection, and every bit cleared by clear-fault.
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <string>
#include <vector>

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
namespace diagnosis = protocol::diagnosis;

// The seed's tank as a fast sump (T = 2.7 s, z = 265 mm) with alarm floats close to the
// band, so that a float stuck on its way is betrayed within seconds: the high float wet at
// 258 mm (the pump off fills the pit to it), the low one dry below 206 mm (10 V draws the
// pit under it). It starts just above the band: the pump learns with full on-off cycles
// (stops at the lower switch at about 2.4 s, 7.7 s and 13.5 s, as abcd-sim says), then
// holds a constant output from about 22 s.
constexpr const char* kSump =
    "name: diagnosis-sump\nduration: 100000\nduty: empty\nactuator: {min: 0, max: 10}\n"
    "switches: {lower: {w: 217.5, h: 2.5}, upper: {w: 247.5, h: 2.5}, high: {w: 256, h: 2}, "
    "low: {w: 208, h: 2}}\n"
    "plant: {model: first-order, T: 2.7, k: 8.09, z: 265, y0: 252}\n";

// What the test knows of the loop when it decides to inject.
struct LoopView {
  double t = 0.0;
  double setpoint = -1.0;
  int phase = -1;
  int stops = 0;  // pump setpoint falling to 0
};

struct Outcome {
  double injected_at = -1.0;
  double named_at = -1.0;
  double cleared_at = -1.0;        // clear-fault sent
  std::uint8_t before = 0;         // every Diagnosis bit seen before the injection
  std::uint8_t after = 0;          // and between it and clear-fault
  int diagnosis_after_clear = -1;  // the last Diagnosis seen after clear-fault
  int frames_after_clear = 0;
};

class DiagnosisOnVcan : public testing::VcanDirTest {
 protected:
  // Runs abcd against abcd-plant for `duration`; `inject` says when (from the loop's frames)
  // to send PlantCommand `fault`; once the condition is named, the fault is ended after
  // `end_after` and clear-fault sent with it. `loop_config` adds keys to the loop's entry.
  Outcome run(const std::string& fault, const std::function<bool(const LoopView&)>& inject,
              std::uint8_t expected, std::chrono::seconds duration, double end_after = 0.5,
              const std::string& loop_config = {}) {
    const auto scenario = write("sump.yaml", kSump);
    const auto config =
        write("abcd.yaml", "interface: " + bus() +
                               "\nloops:\n  - {name: sump, node_id: 1, duty: empty, "
                               "alarms: {high: {}, low: {}}" +
                               loop_config + "}\n");
    can::CanSocket socket(bus(), loop_frames());
    Child plant({ABCD_PLANT, scenario, "-i", bus()}, "/dev/null");
    Child abcd({ABCD_DAEMON, "-c", config});
    EXPECT_TRUE(plant.running() && abcd.running());

    const auto pump = can::layout::pump_setpoint(1);
    const auto phase = daemon::frames::status_phase(0);
    const auto named = daemon::frames::diagnosis(0);
    const auto alarm = daemon::frames::alarms(0);
    LoopView view;
    Outcome out;
    double origin = -1.0;
    double end_at = -1.0;
    const std::string plant_command = "cansend " + bus() + " 18ABCF81#";
    const auto start = std::chrono::steady_clock::now();
    while (std::chrono::steady_clock::now() - start < duration) {
      const auto r = receive_within(socket, 100ms);
      if (r.status != can::ReceiveStatus::kReceived || r.received.is_error) continue;
      const auto& f = r.received.frame;
      const double t = std::chrono::duration<double>(r.received.timestamp).count();
      if (origin < 0) origin = t;
      view.t = t - origin;
      if (pump.matches(f)) {
        const double u = *can::decode(pump, f.payload());
        if (view.setpoint > 0.0 && u == 0.0) ++view.stops;
        view.setpoint = u;
      }
      if (phase.matches(f)) view.phase = static_cast<int>(*can::decode(phase, f.payload()));
      // A one-byte AbcdAlarm carries no diagnosis.
      if (alarm.matches(f) &&
          note(out, view.t, static_cast<std::uint8_t>(can::decode(named, f.payload()).value_or(0)),
               expected)) {
        end_at = view.t + end_after;
      }
      if (out.injected_at < 0 && inject(view)) {
        shell(plant_command + fault);
        out.injected_at = view.t;
      }
      if (end_at > 0 && view.t >= end_at) {
        shell(plant_command + "00");
        shell("cansend " + bus() + " 18ABCE00#04");  // clear-fault
        out.cleared_at = view.t;
        end_at = -1.0;
      }
    }
    EXPECT_EQ(abcd.stop(SIGTERM), 0);
    return out;
  }

  // One AbcdAlarm's Diagnosis bits at t, into the outcome; whether they name `expected`
  // for the first time.
  static bool note(Outcome& out, double t, std::uint8_t bits, std::uint8_t expected) {
    if (out.injected_at < 0) {
      out.before |= bits;
    } else if (out.cleared_at < 0) {
      out.after |= bits;
      if (out.named_at < 0 && (bits & expected) != 0) {
        out.named_at = t;
        return true;
      }
    } else if (t > out.cleared_at) {
      out.diagnosis_after_clear = bits;
      ++out.frames_after_clear;
    }
    return false;
  }

  static can::SocketOptions loop_frames() {
    can::SocketOptions options;
    options.filters = {{protocol::kStatusBase, true},
                       {daemon::frames::kAlarmBase, true},
                       {can::layout::pump_setpoint(1).id, false}};
    return options;
  }

  // Named within `bound` of the injection, nothing else named, nothing before, all cleared.
  static void expect_named(const Outcome& o, std::uint8_t expected, double bound,
                           const char* what) {
    ASSERT_GE(o.injected_at, 0.0) << "never injected";
    EXPECT_EQ(o.before, 0) << "a diagnosis bit before the injection: a false report";
    ASSERT_GE(o.named_at, 0.0) << what << " never named";
    EXPECT_EQ(o.after, expected) << "named something else as well";
    EXPECT_LE(o.named_at - o.injected_at, bound);
    ASSERT_GE(o.cleared_at, 0.0);
    EXPECT_GT(o.frames_after_clear, 0) << "no AbcdAlarm after clear-fault";
    EXPECT_EQ(o.diagnosis_after_clear, 0) << "clear-fault left a bit";
    std::printf("%s: injected at %.2f s, named %.2f s later (bound %.0f s)\n", what, o.injected_at,
                o.named_at - o.injected_at, bound);
  }
};

// Stuck wet while the pump drains the pit past it (injected as the pump starts at the upper
// switch after the first stop): the level goes on down to the low float (10 V from 250 mm: 3.0 s),
// which stops the pump; the inflow lifts it over the float again (0.2 s). Two changes of the low
// float with the lower switch unchanged name it; the bound, 10 s, is three times that path.
TEST_F(DiagnosisOnVcan, AStuckLowerFloatIsNamedWhenTheLowAlarmFloatChangesTwice) {
  const Outcome o = run(
      "07", [](const LoopView& v) { return v.stops == 1 && v.setpoint > 0.0; },
      diagnosis::kLowerStuck, 25s);
  expect_named(o, diagnosis::kLowerStuck, 10.0, "lower_float_stuck");
}

// Stuck dry while the inflow fills the pit past it (injected as the pump stops at the lower
// switch): the level rises to the high float (the pump off from 215 mm: 5.3 s). The wet high
// float over a dry upper switch is a contradiction, which puts the loop at its safe output:
// 6 V here, one that drains the pit (the default 0 would leave it over the float), and
// under the float again (1 s) the second change names it. Bound 12 s: twice that path.
TEST_F(DiagnosisOnVcan, AStuckUpperFloatIsNamedWhenTheHighAlarmFloatChangesTwice) {
  const Outcome o = run(
      "08", [](const LoopView& v) { return v.stops == 2 && v.setpoint == 0.0; },
      diagnosis::kUpperStuck, 28s, 0.5, ", safe_output: 6");
  expect_named(o, diagnosis::kUpperStuck, 12.0, "upper_float_stuck");
}

// Waves at a float while the output is constant: ten flips 0.1 s apart (abcd's debounce_s
// is 0.5 s) name it after 1 s; the bound, 3 s, leaves 2 s for the frames of a busy guest.
// The chatter runs 2 s (DurationS) and is over before clear-fault.
TEST_F(DiagnosisOnVcan, FloatChatterAtConstantOutputIsNamedWithinThreeSeconds) {
  const Outcome o = run(
      "090200", [](const LoopView& v) { return v.phase == 5 && v.t > 24.0; }, diagnosis::kChatter,
      34s, 2.5);
  expect_named(o, diagnosis::kChatter, 3.0, "float_chatter");
}

// A leaking check valve, injected once two learning stops have been judged (the start after
// the second): at the third stop the column lifts the level over the lower switch at once, and
// the next trip of the upper switch (the pump off from 225.5 mm: 2.6 s) completes the
// traverse that names it. Bound 12 s: the wait for that stop (about 5 s) and the traverse,
// doubled. Normal stops re-trip after 8.7 % of the traverse; a backflow's re-trip is only
// the bus's delay, a few ms, but on a tank twenty times faster than the seed's those weigh
// twenty times more, so the test takes backflow_ratio 0.3 (a share under 2.6 %) rather than
// the default 0.1 (under 0.87 %, 23 ms here), which a loaded guest can exceed.
TEST_F(DiagnosisOnVcan, ABackflowAfterAStopIsNamedAtTheNextTraverse) {
  const Outcome o = run(
      "0A", [](const LoopView& v) { return v.stops == 2 && v.setpoint > 0.0; },
      diagnosis::kBackflow, 30s, 0.5, ", diagnosis: {backflow_ratio: 0.3}");
  expect_named(o, diagnosis::kBackflow, 12.0, "backflow");
}

}  // namespace
}  // namespace abcd
