#include "abcd/daemon/state_file.hpp"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <optional>
#include <random>
#include <stdexcept>
#include <string>
#include <system_error>
#include <thread>

#include "../files.hpp"
#include "abcd/daemon/loop_set.hpp"

namespace abcd::daemon {
namespace {

namespace fs = std::filesystem;
constexpr std::int64_t kDay = 86400;
// A day after the source's date: a time a correct clock can read (entry_age()).
const std::int64_t kNow = earliest_plausible_unix_time() + kDay;

DaemonConfig two_loops() {
  return parse_daemon_config(
      "interface: can0\nloops:\n  - {name: tank, node_id: 1}\n  - {name: sump, node_id: 2}\n",
      "abcd.yaml");
}

StateFile learned(const DaemonConfig& config) {
  StateFile s;
  s.written_at = kNow;
  LoopState e;
  e.fingerprint = plant_fingerprint(config.loops[0]);
  e.model.mu_star = 7.472;
  e.model.delta_star = 2.163;
  e.model.time_constant = 54.0;
  e.learned_from_cycles = 3;
  e.learned_at = kNow - 3600;
  e.phase = "constant";
  e.counters.pump_starts = 12;
  e.counters.starts_refused = 2;
  e.counters.pump_run = 1234.5678901234567;
  e.counters.full_speed_equivalent = 1.0 / 3.0;
  e.counters.in_phase[static_cast<std::size_t>(StatusPhase::kConstant)] = 5000.25;
  e.counters.in_phase[static_cast<std::size_t>(StatusPhase::kFailSafe)] = 0.1;
  e.counters.pumped_bands = 1234.375 / 3.0;
  e.counters.commissioned_gain = 0.012345678901234567;
  e.counters.commissioned_time_constant = 54.25;
  s.loops.emplace("tank", e);
  return s;
}

class StateDirectory : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = abcd::testing::fresh_test_directory("abcd-state-test"); }
  void TearDown() override {
    std::error_code ec;
    fs::permissions(dir_, fs::perms::owner_all, ec);
    fs::remove_all(dir_, ec);
  }
  [[nodiscard]] std::string path() const { return (dir_ / "state.yaml").string(); }
  [[nodiscard]] std::size_t files() const {
    return static_cast<std::size_t>(std::distance(fs::directory_iterator(dir_), {}));
  }
  fs::path dir_;
};

TEST(StateFile, RoundTripKeepsEveryValueExactly) {
  const auto config = two_loops();
  StateFile s = learned(config);
  LoopState integrating;
  integrating.fingerprint = plant_fingerprint(config.loops[1]);
  integrating.model.mu_star = 3.0;
  integrating.model.delta_star = 1.0 / 3.0;
  integrating.model.crossing_effort = 123.456;
  s.loops.emplace("sump", integrating);

  const auto read = parse_state(serialize_state(s));
  ASSERT_TRUE(read.state.has_value()) << read.problem;
  ASSERT_EQ(read.state->loops.size(), 2U);
  const LoopState& tank = read.state->loops.at("tank");
  EXPECT_EQ(tank.model.mu_star, 7.472);
  EXPECT_EQ(tank.model.delta_star, 2.163);
  EXPECT_EQ(tank.model.time_constant, 54.0);
  EXPECT_EQ(tank.learned_from_cycles, 3U);
  EXPECT_EQ(tank.learned_at, kNow - 3600);
  EXPECT_EQ(tank.counters, s.loops.at("tank").counters);
  EXPECT_EQ(tank.fingerprint, plant_fingerprint(config.loops[0]));
  const LoopState& sump = read.state->loops.at("sump");
  EXPECT_TRUE(sump.model.integrating());
  EXPECT_EQ(sump.model.delta_star, 1.0 / 3.0);
  EXPECT_EQ(sump.model.crossing_effort, 123.456);
}

TEST(StateFile, FingerprintFollowsThePlantShapingConfigurationOnly) {
  const auto base = two_loops().loops[0];
  auto tuned = base;
  tuned.params.controller.kappa = 1.2;  // a controller setting: same plant
  tuned.params.safe_output = 3.0;
  EXPECT_EQ(plant_fingerprint(base), plant_fingerprint(tuned));
  auto rewired = base;
  rewired.lower.invert = true;
  EXPECT_NE(plant_fingerprint(base), plant_fingerprint(rewired));
  auto bigger = base;
  bigger.params.actuator.max = 50.0;
  EXPECT_NE(plant_fingerprint(base), plant_fingerprint(bigger));
  auto renamed = base;
  renamed.params.name = "other";
  EXPECT_NE(plant_fingerprint(base), plant_fingerprint(renamed));
  auto emptying = base;  // what was learned filling is the mirror of what emptying needs
  emptying.params.duty = Duty::kEmpty;
  EXPECT_NE(plant_fingerprint(base), plant_fingerprint(emptying));
  EXPECT_EQ(plant_fingerprint(base).size(), 16U);
}

// Each bad file of issue 5's list: not used, with a reason that names what is wrong.
TEST(StateFile, EmptyFile) {
  const auto r = parse_state("");
  EXPECT_FALSE(r.state);
  EXPECT_EQ(r.problem, "the file is empty");
}

TEST(StateFile, TruncatedFile) {
  const std::string text = serialize_state(learned(two_loops()));
  for (std::size_t keep : {std::size_t{1}, text.size() / 2, text.size() - 12}) {
    const auto r = parse_state(text.substr(0, keep));
    EXPECT_FALSE(r.state) << keep;
    EXPECT_FALSE(r.problem.empty()) << keep;
  }
  EXPECT_NE(parse_state(text.substr(0, text.size() / 2)).problem.find("truncated"),
            std::string::npos);
}

TEST(StateFile, GarbageFile) {
  const auto r =
      parse_state(std::string("\x7f"
                              "ELF\x02\x01\x01\0\0garbage",
                              16));
  EXPECT_FALSE(r.state);
  EXPECT_NE(r.problem.find("no checksum line"), std::string::npos);
}

TEST(StateFile, ChecksumMismatch) {
  std::string text = serialize_state(learned(two_loops()));
  text.replace(text.find("7.472"), 5, "9.472");
  const auto r = parse_state(text);
  EXPECT_FALSE(r.state);
  EXPECT_NE(r.problem.find("checksum mismatch"), std::string::npos);
}

// The state file of `text` with `from` replaced by `to`, sealed again: an edit whose
// checksum is right.
std::string resealed(const std::string& text, const std::string& from, const std::string& to) {
  std::string body = text.substr(0, text.rfind("checksum: "));
  const auto at = body.find(from);
  if (at == std::string::npos) throw std::logic_error("no '" + from + "' in the state file");
  body.replace(at, from.size(), to);
  return seal_state(body);
}

TEST(StateFile, AnotherSchemaVersion) {
  // A file a later abcd wrote: its checksum is right, its schema is not ours.
  const auto r =
      parse_state(resealed(serialize_state(learned(two_loops())), "schema: 4", "schema: 5"));
  EXPECT_FALSE(r.state);
  EXPECT_EQ(r.problem, "schema 5, this abcd reads schemas 1 to 4");
}

TEST(StateFile, AStationsPumpsRoundTripAndAWarmStartContinuesWithThemAndTheDuty) {
  const DaemonConfig config = parse_daemon_config(
      "interface: can0\nloops:\n  - name: pit\n    node_id: 1\n    duty: empty\n    station:\n"
      "      pumps: [{name: P1}, {name: P2}, {name: P3}]\n",
      "abcd.yaml");
  LoopState entry;
  entry.fingerprint = plant_fingerprint(config.loops[0]);
  entry.model.mu_star = 4.25;
  entry.model.delta_star = 2.5;
  entry.model.time_constant = 50.0;
  entry.learned_at = kNow - 60;
  control::PumpRecord p1;
  p1.scale = 2.0;
  p1.dead_input = 1.25;
  p1.faulted = true;
  p1.starts = 10;
  p1.run_time = 3600.5;
  p1.full_speed_equivalent = 900.0;
  control::PumpRecord p2;
  p2.scale = 2.5;
  p2.dead_input = 1.25;
  p2.dead_input_assumed = true;
  p2.starts = 4;
  p2.run_time = 120.0;
  entry.pumps = {{"P1", p1, false}, {"P2", p2, true}, {"P3", {}, false}};
  StateFile s;
  s.written_at = kNow;
  s.loops.emplace("pit", entry);

  const std::string text = serialize_state(s);
  EXPECT_NE(text.find("schema: 4"), std::string::npos);
  const auto read = parse_state(text);
  ASSERT_TRUE(read.state.has_value()) << read.problem;
  const auto& pumps = read.state->loops.at("pit").pumps;
  ASSERT_EQ(pumps.size(), 3U);
  EXPECT_EQ(pumps[0].record.scale, 2.0);
  EXPECT_EQ(pumps[0].record.dead_input, 1.25);
  EXPECT_TRUE(pumps[0].record.faulted);
  EXPECT_EQ(pumps[0].record.starts, 10U);
  EXPECT_EQ(pumps[0].record.run_time, 3600.5);
  EXPECT_EQ(pumps[0].record.full_speed_equivalent, 900.0);
  EXPECT_EQ(pumps[1].record.full_speed_equivalent, 0.0);
  EXPECT_FALSE(pumps[0].record.dead_input_assumed);
  EXPECT_TRUE(pumps[1].duty);
  EXPECT_TRUE(pumps[1].record.dead_input_assumed);
  EXPECT_FALSE(pumps[2].record.scale.has_value());
  const std::string described = describe_state(*read.state);
  for (const char* part :
       {"pump P1: 1.00 h run, 10 starts, delta* 2.000, dead 1.250, 0.25 h at full "
        "speed, FAULTED",
        "pump P2 (duty): 0.03 h run, 4 starts, delta* 2.500, dead 1.250 "
        "(not configured: taken over or measured)",
        "pump P3: 0.00 h run, 0 "
        "starts, not run alone yet"}) {
    EXPECT_NE(described.find(part), std::string::npos) << part << " in\n" << described;
  }

  LoopSet service(config);
  service.start(0.0, read.state->loops);
  const control::PumpStation* station = service.loop(0).station();
  ASSERT_NE(station, nullptr);
  EXPECT_EQ(station->duty_pump(), 1U);
  EXPECT_TRUE(station->pumps()[0].faulted);
  EXPECT_EQ(station->pumps()[0].starts, 10U);
  const StateFile snap = service.snapshot(1.0, kNow);
  ASSERT_EQ(snap.loops.at("pit").pumps.size(), 3U);
  EXPECT_EQ(snap.loops.at("pit").pumps[1].record.scale, 2.5);
  EXPECT_TRUE(snap.loops.at("pit").pumps[1].duty);

  // A scale of both kinds is refused by name.
  const auto at = text.find("run_s: 120");
  const std::string indent = text.substr(text.rfind('\n', at) + 1, at - text.rfind('\n', at) - 1);
  const auto both =
      parse_state(resealed(text, "run_s: 120", "run_s: 120\n" + indent + "crossing_effort: 3"));
  EXPECT_FALSE(both.state);
  EXPECT_NE(both.problem.find("pumps[1].crossing_effort"), std::string::npos) << both.problem;
}

TEST(StateFile, ASchemaOneFileIsReadWithItsStartsAndCountersFromZero) {
  // What abcd wrote before the run counters: the model and the pump starts.
  const std::string body =
      "schema: 1\nwritten_at: 1800000000\nwritten_utc: 2027-01-15T08:00:00Z\nloops:\n"
      "  tank:\n    fingerprint: 0123456789abcdef\n    mu_star: 7.472\n"
      "    delta_star: 2.163\n    time_constant_s: 54\n    gain_ratio: 0.1\n"
      "    learned_from_cycles: 3\n    learned_at: 1799996400\n    phase: constant\n"
      "    faults: 0\n    pump_starts: 12\n    starts_refused: 1\n";
  const auto r = parse_state(seal_state(body));
  ASSERT_TRUE(r.state) << r.problem;
  const RunCounters& c = r.state->loops.at("tank").counters;
  EXPECT_EQ(c.pump_starts, 12U);
  EXPECT_EQ(c.starts_refused, 1U);
  EXPECT_EQ(c.pump_run, 0.0);
  EXPECT_EQ(c.in_phase, RunCounters{}.in_phase);
}

TEST(StateFile, AnUnknownPhaseInTheCountersIsNamed) {
  const auto r = parse_state(
      resealed(serialize_state(learned(two_loops())), "constant: 5000.25", "boiling: 5000.25"));
  EXPECT_FALSE(r.state);
  EXPECT_NE(r.problem.find("boiling"), std::string::npos) << r.problem;
}

TEST(StateFile, EntryForAnotherFingerprintOrTooOldOrOutOfRangeIsNotApplied) {
  const auto config = two_loops();
  const LoopState entry = learned(config).loops.at("tank");
  EXPECT_EQ(entry_problem(entry, config.loops[0], kNow, 30 * 86400.0), "");
  EXPECT_NE(entry_problem(entry, config.loops[1], kNow, 30 * 86400.0).find("another plant"),
            std::string::npos);
  EXPECT_NE(entry_problem(entry, config.loops[0], kNow + 40 * kDay, 30 * 86400.0).find("stale"),
            std::string::npos);
  EXPECT_EQ(entry_problem(entry, config.loops[0], kNow + 40 * kDay, 0.0), "");  // any age
  LoopState wild = entry;
  wild.model.mu_star = 11.0;  // the actuator ends at 10
  EXPECT_NE(entry_problem(wild, config.loops[0], kNow, 0.0).find("outside the actuator"),
            std::string::npos);
}

// A gateway without an RTC: what it learns before time synchronisation is stamped 1970.
TEST(StateFileClock, LearnedWhileTheClockWasUnsetIsUsedOnceItIsSet) {
  const auto config = two_loops();
  LoopState entry = learned(config).loops.at("tank");
  entry.learned_at = 600;  // ten minutes after boot, clock unset
  const std::int64_t set_at = earliest_plausible_unix_time() + 400 * kDay;
  const EntryAge age = entry_age(entry.learned_at, set_at);
  EXPECT_FALSE(age.seconds);
  EXPECT_NE(age.unknown_because.find("1970-01-01 00:10:00 UTC"), std::string::npos)
      << age.unknown_because;
  EXPECT_NE(age.unknown_because.find("not set"), std::string::npos) << age.unknown_because;
  EXPECT_EQ(entry_problem(entry, config.loops[0], set_at, 30 * 86400.0), "");
}

TEST(StateFileClock, AGoodEntryIsUsedWhileTheClockIsNotSetYet) {
  const auto config = two_loops();
  const LoopState entry = learned(config).loops.at("tank");
  const std::int64_t unset_now = 900;  // the next boot, before time synchronisation
  const EntryAge age = entry_age(entry.learned_at, unset_now);
  EXPECT_FALSE(age.seconds);
  EXPECT_NE(age.unknown_because.find("the clock reads 1970-01-01 00:15:00 UTC"), std::string::npos)
      << age.unknown_because;
  EXPECT_EQ(entry_problem(entry, config.loops[0], unset_now, 30 * 86400.0), "");
}

TEST(StateFileClock, LearnedInTheFutureOfAClockSteppedBackIsUsed) {
  const auto config = two_loops();
  LoopState entry = learned(config).loops.at("tank");
  entry.learned_at = kNow + 90 * kDay;  // a clock that ran 90 days ahead, corrected since
  const EntryAge age = entry_age(entry.learned_at, kNow);
  EXPECT_FALSE(age.seconds);
  EXPECT_NE(age.unknown_because.find("stepped back"), std::string::npos) << age.unknown_because;
  EXPECT_EQ(entry_problem(entry, config.loops[0], kNow, 30 * 86400.0), "");
}

TEST(StateFileClock, WithBothInstantsPlausibleAStaleEntryIsStillRejected) {
  const auto config = two_loops();
  LoopState entry = learned(config).loops.at("tank");
  entry.learned_at = kNow;
  const std::int64_t later = kNow + 40 * kDay;
  EXPECT_EQ(entry_age(entry.learned_at, later).seconds, std::optional<std::int64_t>(40 * kDay));
  EXPECT_EQ(entry_problem(entry, config.loops[0], later, 30 * 86400.0),
            "stale: learned 40 days ago (state.max_age_days)");
}

TEST(StateFileClock, WithBothInstantsPlausibleAFreshEntryIsUsed) {
  const auto config = two_loops();
  LoopState entry = learned(config).loops.at("tank");
  entry.learned_at = kNow;
  const EntryAge age = entry_age(entry.learned_at, kNow + 3600);
  EXPECT_EQ(age.seconds, std::optional<std::int64_t>(3600));
  EXPECT_EQ(age.unknown_because, "");
  EXPECT_EQ(entry_problem(entry, config.loops[0], kNow + 3600, 30 * 86400.0), "");
  // The source's date itself is a time a correct clock can read.
  const std::int64_t built = earliest_plausible_unix_time();
  EXPECT_EQ(entry_age(built, built).seconds, std::optional<std::int64_t>(0));
  EXPECT_FALSE(entry_age(built - 1, built).seconds);
}

// What the identification learns of a sump whose outflow does not depend on the level.
TEST(StateFile, IntegratingEntryWithoutDeltaIsAppliedAndResumesInTheBand) {
  const auto config = two_loops();
  StateFile stored;
  stored.written_at = kNow;
  LoopState sump;
  sump.fingerprint = plant_fingerprint(config.loops[1]);
  sump.model.mu_star = 6.2;
  sump.model.crossing_effort = 90.0;  // delta_star stays 0, time_constant infinite
  sump.learned_at = kNow - 60;
  EXPECT_EQ(entry_problem(sump, config.loops[1], kNow, 0.0), "");
  LoopState broken = sump;
  broken.model.crossing_effort = 0.0;
  EXPECT_NE(entry_problem(broken, config.loops[1], kNow, 0.0), "");
  stored.loops.emplace("sump", sump);
  const auto read = parse_state(serialize_state(stored));
  ASSERT_TRUE(read.state) << read.problem;

  LoopSet service(config);
  service.start(0.0, read.state->loops);
  can::Frame in_band;
  in_band.id = 0x182;
  in_band.length = 1;
  in_band.data[0] = 0x01;
  service.on_frame(0.05, in_band);
  EXPECT_EQ(service.loop(1).controller().phase(), control::Phase::kConstant);
  EXPECT_EQ(service.loop(1).output(), 6.2);
}

TEST_F(StateDirectory, WriteReplacesTheFileAndLeavesNoTemporaryBehind) {
  const auto config = two_loops();
  StateFile first = learned(config);
  write_state_file(path(), serialize_state(first));
  first.loops.at("tank").model.mu_star = 6.0;
  write_state_file(path(), serialize_state(first));
  EXPECT_EQ(files(), 1U);
  const auto r = read_state_file(path());
  ASSERT_TRUE(r.state) << r.problem;
  EXPECT_EQ(r.state->loops.at("tank").model.mu_star, 6.0);
}

TEST_F(StateDirectory, MissingFileIsAFirstStartNotAProblem) {
  const auto r = read_state_file(path());
  EXPECT_TRUE(r.missing);
  EXPECT_TRUE(r.problem.empty());
  EXPECT_FALSE(r.state);
}

TEST_F(StateDirectory, BadFileIsKeptAsideWithATimestamp) {
  std::ofstream(path()) << "garbage";
  const std::string aside = set_aside(path(), 1'800'000'000);
  EXPECT_EQ(aside, path() + ".bad-20270115T080000Z");
  EXPECT_FALSE(fs::exists(path()));
  EXPECT_EQ(abcd::testing::slurp(aside), "garbage");
}

TEST_F(StateDirectory, ReadOnlyOrMissingDirectoryIsAnErrorNamingTheStep) {
  if (geteuid() == 0) {
    // root writes into a read-only directory anyway; the missing directory still fails.
    EXPECT_THROW(write_state_file((dir_ / "missing" / "state.yaml").string(), "x"),
                 std::system_error);
    return;
  }
  fs::permissions(dir_, fs::perms::owner_read | fs::perms::owner_exec);
  try {
    write_state_file(path(), "x");
    FAIL() << "wrote into a read-only directory";
  } catch (const std::system_error& e) {
    EXPECT_NE(std::string(e.what()).find("state file: open temporary file"), std::string::npos);
  }
  EXPECT_THROW(write_state_file((dir_ / "missing" / "state.yaml").string(), "x"),
               std::system_error);
}

TEST_F(StateDirectory, OneLockHolderAtATimeAndTheOthersLearnWhoHoldsIt) {
  std::optional<StateLock> first(std::in_place, path());
  EXPECT_TRUE(first->held());
  EXPECT_EQ(first->path(), (dir_ / ".state.yaml.lock").string());
  // flock locks belong to the open file, so a second open in this process is refused too.
  const StateLock second(path());
  EXPECT_FALSE(second.held());
  ASSERT_TRUE(second.other_holder().has_value());
  EXPECT_EQ(*second.other_holder(), static_cast<long>(getpid()));
  EXPECT_TRUE(second.problem().empty());
  first.reset();
  const StateLock third(path());
  EXPECT_TRUE(third.held());
  EXPECT_FALSE(third.other_holder());
}

TEST_F(StateDirectory, LockInAMissingDirectoryIsAProblemNotAHolder) {
  const StateLock lock((dir_ / "missing" / "state.yaml").string());
  EXPECT_FALSE(lock.held());
  EXPECT_FALSE(lock.other_holder());
  EXPECT_NE(lock.problem().find("No such file"), std::string::npos) << lock.problem();
}

// A writer rewriting the file as fast as it can, killed with SIGKILL 1000 times at random
// moments (most of them inside a write): the file is always complete, and always either the
// version seen after the previous kill or a newer one.
TEST_F(StateDirectory, SigkillDuringWritesLeavesThePreviousOrTheNewFileNeverAMix) {
  const auto config = two_loops();
  std::minstd_rand random(7);
  const auto temporary = dir_ / ".state.yaml.tmp";
  std::int64_t last_seen = -1;
  int failures = 0;
  int during_write = 0;
  int advanced = 0;  // kills after which a newer version was there
  constexpr int kKills = 1000;
  // Writes here first: under an emulator (qemu-user runs the arm64 build) the children
  // inherit the translated code of the write path instead of each translating it anew, and
  // the children live long enough for several writes however slow a write is here.
  const auto before = std::chrono::steady_clock::now();
  constexpr int kWarmWrites = 5;
  for (int version = 0; version < kWarmWrites; ++version) {
    StateFile s = learned(config);
    s.written_at = version;
    write_state_file(path(), serialize_state(s));
  }
  last_seen = kWarmWrites - 1;
  const auto write_us = std::chrono::duration_cast<std::chrono::microseconds>(
                            std::chrono::steady_clock::now() - before)
                            .count() /
                        kWarmWrites;
  std::uniform_int_distribution<int> alive_us(
      200, std::max(20000, static_cast<int>(std::min<std::int64_t>(10 * write_us, 1000000))));
  for (int kill_number = 0; kill_number < kKills; ++kill_number) {
    const pid_t child = fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      StateFile s = learned(config);
      for (std::int64_t version = std::max<std::int64_t>(last_seen, 0) + 1;; ++version) {
        s.written_at = version;
        s.loops.at("tank").model.mu_star = 5.0 + static_cast<double>(version % 1000) / 1000.0;
        write_state_file(path(), serialize_state(s));
      }
    }
    std::this_thread::sleep_for(std::chrono::microseconds(alive_us(random)));
    kill(child, SIGKILL);
    waitpid(child, nullptr, 0);
    if (fs::exists(temporary)) ++during_write;
    if (!fs::exists(path())) continue;  // killed before its first rename
    const auto read = read_state_file(path());
    if (!read.state || read.state->written_at < last_seen) {
      ++failures;
      ADD_FAILURE() << "after kill " << kill_number << ": "
                    << (read.state ? "an older version came back" : read.problem);
      continue;
    }
    if (read.state->written_at > last_seen) ++advanced;
    last_seen = read.state->written_at;
  }
  std::printf(
      "%d SIGKILLs of a writer: %d inside a write, %d after a newer version, %d "
      "failures\n",
      kKills, during_write, advanced, failures);
  EXPECT_EQ(failures, 0);
  // At least a tenth inside a write: under qemu-user (the arm64 run) serializing is slowed
  // tenfold and the disk's fsync is not, so fewer kills land inside one (166 of 1000 seen).
  EXPECT_GT(during_write, kKills / 10) << "too few kills landed inside a write";
  EXPECT_GT(advanced, 50) << "too few writes completed between kills";
}

TEST(StateFile, DescriptionNamesEveryLearnedValue) {
  const std::string text = describe_state(learned(two_loops()));
  for (const char* part :
       {"loop tank", "mu*    7.472", "delta* 2.163", "T      54.000 s", "from 3 switching cycle(s)",
        "0.34 h run, 12 starts (2 refused)", "pumped 411.46 band volumes",
        "gain at commissioning 0.0123457", "time in phases: constant 1.39 h fail-safe 0.00 h"}) {
    EXPECT_NE(text.find(part), std::string::npos) << part << " in\n" << text;
  }
}

// The service: a warm start begins from the stored μ*, δ*, never from the full range, and
// what it learned is what it snapshots.
TEST(ServiceState, WarmStartBeginsFromTheStoredModelAndSnapshotsIt) {
  const auto config = two_loops();
  const StateFile stored = learned(config);
  LoopSet service(config);
  service.start(0.0, stored.loops);
  EXPECT_FALSE(service.learned_changed());  // the stored entry is what it knows

  can::Frame in_band;
  in_band.id = 0x181;
  in_band.length = 1;
  in_band.data[0] = 0x01;
  service.on_frame(0.05, in_band);
  const Loop& tank = service.loop(0);
  // In the band: μ* held at once, no learning cycle at all.
  EXPECT_EQ(tank.controller().phase(), control::Phase::kConstant);
  EXPECT_EQ(tank.output(), 7.472);

  const StateFile snap = service.snapshot(1.0, kNow);
  ASSERT_EQ(snap.loops.size(), 1U);  // the sump has learned nothing yet
  EXPECT_EQ(snap.loops.at("tank").model.mu_star, 7.472);
  EXPECT_EQ(snap.loops.at("tank").learned_at, kNow - 3600);  // still the old learning
}

TEST(ServiceState, WarmStartAtASwitchConfirmsWithTheStoredAmplitudeNotTheFullRange) {
  const auto config = two_loops();
  LoopSet service(config);
  service.start(0.0, learned(config).loops);
  can::Frame dry;
  dry.id = 0x181;
  dry.length = 1;
  dry.data[0] = 0x00;  // below the lower switch
  service.on_frame(0.05, dry);
  const Loop& tank = service.loop(0);
  EXPECT_EQ(tank.controller().phase(), control::Phase::kReidentifying);
  EXPECT_NEAR(tank.output(), 7.472 + tank.params().controller.kappa * 2.163, 1e-9);
  EXPECT_LT(tank.output(), 10.0);
}

TEST(ServiceState, RelearnForgetsTheEntry) {
  const auto config = two_loops();
  LoopSet service(config);
  service.start(0.0, learned(config).loops);
  can::Frame in_band;
  in_band.id = 0x181;
  in_band.length = 1;
  in_band.data[0] = 0x01;
  service.on_frame(0.05, in_band);
  can::Frame relearn;
  relearn.id = frames::command(0).id;
  relearn.extended = true;
  relearn.length = 3;
  relearn.data[0] = 3;
  service.on_frame(0.1, relearn);
  EXPECT_TRUE(service.learned_changed());
  EXPECT_TRUE(service.snapshot(0.2, kNow).loops.empty());
  EXPECT_FALSE(service.learned_changed());
}

}  // namespace
}  // namespace abcd::daemon
