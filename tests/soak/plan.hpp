// The soak test's fault schedule: which fault comes next, on which loop, after how long a
// pause, and when the plants change. Pure and seeded, so that a seed printed by a failing
// run replays the same schedule (docs/testbed.md, "Soak test").
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace abcd::soak {

enum class Fault : std::uint8_t {
  kModuleReboot,       // the I/O module's power blips (SIGUSR1 to abcd-plant)
  kNmtReset,           // someone sends NMT reset node or reset communication to the module
  kEmcyBurst,          // a burst of EMCYs from the module's identifier, then their reset
  kBusOff,             // error frames: bus-off, then the controller restarted
  kInterfaceDown,      // ip link set down, then up
  kInterfaceRecreate,  // ip link delete, then add again (a new interface index)
  kKill,               // SIGKILL of abcd, started again 2 s later (Restart=, RestartSec=2)
  kCleanRestart,       // SIGTERM, started again 2 s later (systemctl restart)
  kReloadChanged,      // SIGHUP with a changed, valid configuration
  kReloadInvalid,      // SIGHUP with a configuration that does not parse or check
  kStateDirFull,       // the state directory's file system full for a while
  kStateDirReadOnly,   // the state directory's file system read-only for a while
  kStateFileCorrupt,   // abcd killed, its state file damaged, abcd started again
  kGarbage,            // malformed frames at the identifiers abcd reads
  kClockJump,          // the wall clock set days ahead, then back
  kSecondController,   // another controller's AbcdStatus frames for a loop, for a while
  kPumpTrip,           // a station pump's drive trips, is reset a while later, clear-fault
  kPlantDisturbance,   // the plant's offset steps (an outflow change): only at planned times
};
inline constexpr std::size_t kFaultCount = 18;

[[nodiscard]] std::string_view to_string(Fault fault);

struct Step {
  Fault fault = Fault::kKill;
  unsigned loop = 0;          // the loop (and node) the fault aims at, where it aims at one
  double pause_s = 0.0;       // before the fault, after the previous one has been judged
  std::uint32_t variant = 0;  // a fault's own choice (reset kind, jump size, garbage seed)
};

struct Disturbance {
  double at_s = 0.0;  // since the plants started
  unsigned loop = 0;
};

struct Plan {
  std::uint64_t seed = 0;
  std::vector<Step> steps;  // in order; each waits for the one before it to be judged
  std::vector<Disturbance> disturbances;
};

struct PlanShape {
  double duration_s = 600.0;
  double mean_pause_s = 10.0;          // exponential pauses between faults
  double mean_disturbance_s = 240.0;   // exponential intervals between plant disturbances
  double first_disturbance_s = 120.0;  // none before: the loops learn first
  unsigned loops = 2;
};

// Every fault class but the plant disturbance in rounds, each round a fresh shuffle of them
// all (so a short run meets each class), enough rounds for `shape.duration_s`; disturbances
// alternate between the loops.
[[nodiscard]] Plan make_plan(std::uint64_t seed, const PlanShape& shape);

// One line per step and disturbance, for the log and for replaying.
[[nodiscard]] std::string describe(const Plan& plan);

}  // namespace abcd::soak
