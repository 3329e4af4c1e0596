// The daemon's event-loop decisions, driven through fakes of its seams in simulated time.
#include <gtest/gtest.h>
#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <sstream>

#include "abcd/can/layout.hpp"
#include "abcd/config/yaml_reader.hpp"
#include "abcd/daemon/runner.hpp"
#include "runner_fakes.hpp"

namespace abcd::daemon {
namespace {

using testing::FakeBus;
using testing::FakeClock;
using testing::FakeConfig;
using testing::FakeNotifier;
using testing::FakeStore;
using testing::Journal;

constexpr const char* kOneLoop =
    "interface: can0\nlog_level: info\nstate: {min_interval_s: 60}\n"
    "loops:\n  - {name: tank, node_id: 1}\n";
constexpr const char* kTwoLoops =
    "interface: can0\nlog_level: info\nstate: {min_interval_s: 60}\n"
    "loops:\n  - {name: tank, node_id: 1}\n  - {name: sump, node_id: 2}\n";

can::Frame switches(unsigned node, bool lower, bool upper) {
  can::Frame f;
  f.id = protocol::kTpdo1Base + node;
  f.length = 1;
  f.data[0] = static_cast<std::uint8_t>((lower ? 1U : 0U) | (upper ? 2U : 0U));
  return f;
}

can::Frame command(unsigned index, Command code) {
  can::Frame f;
  f.id = frames::command(index).id;
  f.extended = true;
  f.length = 3;
  f.data[0] = static_cast<std::uint8_t>(code);
  return f;
}

class RunnerTest : public ::testing::Test {
 protected:
  RunnerTest() : previous_logger_(spdlog::default_logger()) {
    log_sink_ = std::make_shared<spdlog::sinks::ostream_sink_mt>(log_);
    spdlog::set_default_logger(std::make_shared<spdlog::logger>("test", log_sink_));
    config_.text = kOneLoop;
  }
  ~RunnerTest() override { spdlog::set_default_logger(previous_logger_); }
  RunnerTest(const RunnerTest&) = delete;
  RunnerTest& operator=(const RunnerTest&) = delete;
  RunnerTest(RunnerTest&&) = delete;
  RunnerTest& operator=(RunnerTest&&) = delete;

  Runner& make(int verbosity = 0, bool persistence = true) {
    runner_.emplace(config_.load(),
                    Seams{bus_, clock_, notifier_, config_, persistence ? &store_ : nullptr},
                    verbosity);
    return *runner_;
  }
  // Advances the clock through every wake-up the runner asks for, up to `until`, feeding it
  // the frames that arrive on the way.
  void run_until(Seconds until) {
    while (true) {
      const Seconds next = std::min(runner_->next_wakeup(), until);
      if (next > clock_.now()) clock_.now_ = next;
      if (bus_.pending()) runner_->on_bus_readable();
      runner_->after_wakeup();
      if (clock_.now() >= until) break;
    }
  }
  // The switches report the level in the band every 0.1 s from now until `until`.
  void in_band_until(Seconds until, unsigned node = 1) {
    const Seconds from = clock_.now();
    for (int i = 0; from + 0.1 * i < until; ++i) {
      const Seconds t = from + 0.1 * i;
      clock_.now_ = t;
      bus_.arrive(t, switches(node, true, false));
      runner_->on_bus_readable();
      runner_->after_wakeup();
    }
    clock_.now_ = until;
  }
  [[nodiscard]] std::string log() const { return log_.str(); }
  [[nodiscard]] LoopState learned_entry(double mu) const {
    LoopState e;
    e.fingerprint = plant_fingerprint(config_for_test().loops[0]);
    e.model.mu_star = mu;
    e.model.delta_star = 2.0;
    e.model.time_constant = 30.0;
    e.learned_at = clock_.unix_now() - 100;
    e.learned_from_cycles = 3;
    return e;
  }
  [[nodiscard]] DaemonConfig config_for_test() const {
    return parse_daemon_config(config_.text, "abcd.yaml");
  }

  Journal journal_;
  FakeClock clock_;
  FakeBus bus_{journal_, clock_};
  FakeNotifier notifier_{journal_};
  FakeConfig config_;
  FakeStore store_{journal_};
  std::optional<Runner> runner_;
  std::ostringstream log_;
  std::shared_ptr<spdlog::sinks::ostream_sink_mt> log_sink_;
  std::shared_ptr<spdlog::logger> previous_logger_;
};

TEST_F(RunnerTest, StartSendsTheFirstFramesBeforeTellingReady) {
  make().start();
  ASSERT_FALSE(bus_.sent.empty());
  EXPECT_LT(journal_.index_of("send " + std::to_string(protocol::kRpdo2Base + 1)),
            journal_.index_of("READY"));
  EXPECT_EQ(bus_.opens, 1);
}

TEST_F(RunnerTest, AReloadThatChangesNoIdentifierKeepsTheSocket) {
  make().start();
  in_band_until(1.0);
  config_.text = std::string(kOneLoop) + "# a comment changes nothing\n";
  runner_->reload();
  EXPECT_EQ(bus_.opens, 1);
  EXPECT_EQ(journal_.count("READY"), 2U);
  EXPECT_LT(journal_.index_of("RELOADING"), journal_.lines.size());
}

TEST_F(RunnerTest, AReloadWithANewLoopRebindsWithItsIdentifiers) {
  make().start();
  config_.text = kTwoLoops;
  runner_->reload();
  EXPECT_EQ(bus_.opens, 2);
  EXPECT_TRUE(std::any_of(bus_.filters.begin(), bus_.filters.end(),
                          [](const can::Filter& f) { return f.id == protocol::kTpdo1Base + 2; }));
  EXPECT_EQ(runner_->loops().size(), 2U);
}

TEST_F(RunnerTest, AReloadWhoseSocketCannotBeBoundKeepsTheRunningConfiguration) {
  make().start();
  config_.text = kTwoLoops;
  bus_.refuse_open = true;
  runner_->reload();
  EXPECT_EQ(runner_->loops().size(), 1U);
  EXPECT_NE(log().find("configuration not reloaded"), std::string::npos);
  EXPECT_EQ(journal_.count("READY"), 2U);
}

TEST_F(RunnerTest, ABrokenConfigurationIsRefusedAndTheRunningOneStays) {
  make().start();
  config_.text = "interface: can0\nloops: 5\n";
  runner_->reload();
  EXPECT_EQ(runner_->loops().size(), 1U);
  EXPECT_NE(log().find("configuration not reloaded"), std::string::npos);
}

TEST_F(RunnerTest, VerbosityFromTheCommandLineSurvivesAReload) {
  make(/*verbosity=*/1).start();
  EXPECT_EQ(spdlog::get_level(), spdlog::level::debug);
  runner_->reload();
  EXPECT_EQ(spdlog::get_level(), spdlog::level::debug);
  config_.text = std::string(kOneLoop) + "log_level: warning\n";
  config_.text = "interface: can0\nlog_level: warning\nloops:\n  - {name: tank, node_id: 1}\n";
  runner_->reload();
  EXPECT_EQ(spdlog::get_level(), spdlog::level::info);
}

TEST_F(RunnerTest, ALostInterfaceIsLookedForEverySecondUntilItIsBack) {
  make().start();
  in_band_until(1.0);
  bus_.up = false;
  bus_.arrive(1.0, switches(1, true, false));
  runner_->on_bus_readable();
  runner_->after_wakeup();
  EXPECT_EQ(runner_->loops().loop(0).output(), 0.0);  // the safe output
  clock_.now_ = 1.5;
  runner_->after_wakeup();
  EXPECT_EQ(bus_.reopens, 0);
  run_until(3.05);
  EXPECT_EQ(bus_.reopens, 2);  // at 2.0 and 3.0
  bus_.up = true;
  run_until(4.05);
  EXPECT_EQ(bus_.reopens, 3);
  EXPECT_NE(log().find("is back"), std::string::npos);
  EXPECT_EQ(notifier_.last_status.find("[bus problem]"), std::string::npos);
}

TEST_F(RunnerTest, AReloadThatRebindsAfterTheInterfaceWasLostLeavesNoLoopAtItsSafeOutput) {
  make().start();
  in_band_until(1.0);
  bus_.up = false;
  bus_.arrive(1.0, switches(1, true, false));
  runner_->on_bus_readable();
  ASSERT_NE(runner_->loops().loop(0).faults() & fault::kBus, 0);
  // Back within the retry interval, and a reload with a new loop binds a new socket.
  bus_.up = true;
  config_.text = kTwoLoops;
  runner_->reload();
  ASSERT_EQ(bus_.opens, 2);
  in_band_until(2.0);
  EXPECT_EQ(runner_->loops().loop(0).faults() & fault::kBus, 0);
  EXPECT_EQ(notifier_.last_status.find("[bus problem]"), std::string::npos);
}

TEST_F(RunnerTest, AReloadWhileTheInterfaceIsLostTellsEveryLoopIncludingNewOnes) {
  make().start();
  in_band_until(1.0);
  bus_.up = false;
  bus_.refuse_open = true;  // the new socket cannot be bound either
  bus_.arrive(1.0, switches(1, true, false));
  runner_->on_bus_readable();
  config_.text = std::string(kOneLoop) + "# the same loop\n";
  runner_->reload();
  EXPECT_NE(runner_->loops().loop(0).faults() & fault::kBus, 0);
  bus_.up = true;
  run_until(3.0);
  EXPECT_EQ(runner_->loops().loop(0).faults() & fault::kBus, 0);
}

TEST_F(RunnerTest, LosingTheInterfaceWhileManyFramesAreDueSendsNothingStale) {
  config_.text =
      "interface: can0\nloops:\n  - {name: a, node_id: 1}\n  - {name: b, node_id: 2}\n"
      "  - {name: c, node_id: 3}\n  - {name: d, node_id: 4}\n";
  make().start();
  for (unsigned node = 1; node <= 4; ++node) bus_.arrive(0.05, switches(node, true, false));
  runner_->on_bus_readable();
  run_until(0.95);
  const std::size_t before = bus_.sent.size();
  // Every setpoint and status is due at 1.0 s; the first send finds the interface gone, and
  // putting every pump at its safe output queues as many frames again while they are sent.
  bus_.up = false;
  run_until(1.0);
  EXPECT_EQ(bus_.sent.size(), before);
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_NE(runner_->loops().loop(i).faults() & fault::kBus, 0);
  }
  bus_.up = true;
  run_until(2.5);
  EXPECT_GT(bus_.sent.size(), before);
}

TEST_F(RunnerTest, ARebindStartsTheDropCounterAgainWithoutAFalseDropEvent) {
  make().start();
  bus_.drop(5);
  bus_.arrive(0.1, switches(1, true, false));
  runner_->on_bus_readable();
  const auto drop_events = [this] {
    return std::count_if(notifier_.events.begin(), notifier_.events.end(), [](const LogEvent& e) {
      return e.message.find("dropped") != std::string::npos;
    });
  };
  EXPECT_EQ(drop_events(), 1);
  config_.text = kTwoLoops;
  runner_->reload();  // a new socket, whose counter starts at 0
  bus_.arrive(0.2, switches(1, true, false));
  runner_->on_bus_readable();
  EXPECT_EQ(drop_events(), 1);
}

TEST_F(RunnerTest, AFloodedBusIsReadAtMostABurstPerWakeUp) {
  make().start();
  for (int i = 0; i < 3 * Runner::kFramesPerWakeup; ++i)
    bus_.arrive(0.01, switches(1, true, false));
  runner_->on_bus_readable();
  EXPECT_EQ(bus_.received, Runner::kFramesPerWakeup);
}

TEST_F(RunnerTest, TheWatchdogIsPingedOnlyByACompletedIteration) {
  make().start();
  for (int i = 0; i < 10; ++i) {
    clock_.now_ = 0.1 * i;
    bus_.arrive(clock_.now_, switches(1, true, false));
    runner_->on_bus_readable();
  }
  EXPECT_EQ(notifier_.watchdog_pings, 0);
  runner_->after_wakeup();
  EXPECT_EQ(notifier_.watchdog_pings, 1);
  run_until(10.0);
  // Twice per 5 s interval: at 0.9, 3.4, 5.9 and 8.4 s.
  EXPECT_EQ(notifier_.watchdog_pings, 4);
}

TEST_F(RunnerTest, NoWatchdogNoPing) {
  notifier_.interval = kNever;
  make().start();
  run_until(10.0);
  EXPECT_EQ(notifier_.watchdog_pings, 0);
  EXPECT_LT(runner_->next_wakeup(), kNever);
}

TEST_F(RunnerTest, AWarmStartWritesNothingUntilSomethingWasLearnedOrForgotten) {
  store_.file = StateFile{};
  store_.file->written_at = clock_.unix_now() - 50;
  store_.file->loops.emplace("tank", learned_entry(5.0));
  make().start();
  in_band_until(5.0);
  EXPECT_TRUE(store_.submitted.empty());
  EXPECT_EQ(runner_->loops().loop(0).output(), 5.0);
  // A relearn forgets the model: that is worth writing, at once (no write for 60 s before).
  bus_.arrive(5.0, command(0, Command::kRelearn));
  runner_->on_bus_readable();
  runner_->after_wakeup();
  ASSERT_EQ(store_.submitted.size(), 1U);
  EXPECT_TRUE(store_.submitted[0].loops.empty());
}

TEST_F(RunnerTest, ASwitchChangeIsAnsweredByThePumpFrameBeforeAnyReportOfIt) {
  store_.file = StateFile{};
  store_.file->loops.emplace("tank", learned_entry(5.0));
  make().start();
  in_band_until(5.0);
  ASSERT_EQ(runner_->loops().loop(0).status().phase, StatusPhase::kConstant);
  const auto from = static_cast<std::ptrdiff_t>(journal_.lines.size());
  bus_.arrive(5.0, switches(1, true, true));  // out of the band: a new output and phase
  runner_->on_bus_readable();
  ASSERT_NE(runner_->loops().loop(0).output(), 5.0);
  ASSERT_NE(runner_->loops().loop(0).status().phase, StatusPhase::kConstant);
  const std::vector<std::string> sent(journal_.lines.begin() + from, journal_.lines.end());
  const std::string pump = "send " + std::to_string(protocol::kRpdo2Base + 1);
  const std::string status = "send " + std::to_string(frames::kStatusBase);
  ASSERT_FALSE(sent.empty());
  EXPECT_EQ(sent.front(), pump);
  EXPECT_NE(std::find(sent.begin(), sent.end(), status), sent.end());
}

TEST_F(RunnerTest, AFailedWriteIsSaidOnceAndRetriedAtTheNextInterval) {
  store_.file = StateFile{};
  store_.file->loops.emplace("tank", learned_entry(5.0));
  store_.failure = "write /var/lib/abcd/.state.yaml.tmp: No space left on device";
  make().start();
  in_band_until(1.0);
  bus_.arrive(1.0, command(0, Command::kRelearn));
  runner_->on_bus_readable();
  runner_->after_wakeup();
  ASSERT_EQ(store_.submitted.size(), 1U);
  run_until(60.5);
  EXPECT_EQ(store_.submitted.size(), 1U);  // not before the interval
  run_until(61.5);
  EXPECT_EQ(store_.submitted.size(), 2U);
  run_until(121.5);
  EXPECT_EQ(store_.submitted.size(), 3U);
  const auto said = [this](const std::string& what) {
    const std::string text = log();
    std::size_t n = 0;
    for (auto at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
    return n;
  };
  EXPECT_EQ(said("No space left on device"), 1U);
  store_.failure.clear();
  run_until(182.0);
  EXPECT_EQ(store_.submitted.size(), 4U);
  EXPECT_EQ(said("written again"), 1U);
  run_until(300.0);
  EXPECT_EQ(store_.submitted.size(), 4U);  // nothing new to write
}

TEST_F(RunnerTest, StopSendsTheSafeFramesFirstAndTheLastWriteAfter) {
  make().start();
  in_band_until(2.0);
  runner_->stop();
  EXPECT_TRUE(runner_->stopped());
  const auto stopping = journal_.index_of("STOPPING");
  const auto submit = journal_.index_of("submit");
  const auto drain = journal_.index_of("drain");
  ASSERT_LT(drain, journal_.lines.size());
  EXPECT_LT(stopping, submit);
  EXPECT_LT(submit, drain);
  // The last frame before the write is the pump's safe output.
  ASSERT_GT(submit, 0U);
  EXPECT_EQ(journal_.lines[submit - 1], "send " + std::to_string(protocol::kRpdo2Base + 1));
  EXPECT_EQ(bus_.sent.back().frame.data[0], 0);
  EXPECT_EQ(bus_.sent.back().frame.data[1], 0);
}

TEST_F(RunnerTest, AStateFileHeldByAnotherDaemonIsNeitherReadNorWritten) {
  store_.holder = 4242;
  store_.file = StateFile{};
  store_.file->loops.emplace("tank", learned_entry(5.0));
  make().start();
  in_band_until(2.0);
  EXPECT_NE(runner_->loops().loop(0).output(), 5.0);
  runner_->stop();
  EXPECT_TRUE(store_.submitted.empty());
  EXPECT_NE(log().find("pid 4242"), std::string::npos);
}

TEST_F(RunnerTest, RejectedFramesAndAFullQueueAreReported) {
  make().start();
  for (int i = 0; i < 5; ++i) {
    can::Frame garbage = switches(1, true, false);
    garbage.length = 0;
    bus_.arrive(0.1, garbage);
  }
  runner_->on_bus_readable();
  bus_.queue_full = true;
  run_until(10.5);
  const std::string text = log();
  EXPECT_NE(text.find("5 frame(s) rejected"), std::string::npos) << text;
  EXPECT_NE(text.find("transmit queue full"), std::string::npos) << text;
  EXPECT_GT(runner_->frames_not_queued(), 0U);
}

TEST_F(RunnerTest, TheRunCountersContinueFromTheStateFileAndAreWrittenHourly) {
  store_.file = StateFile{};
  LoopState kept = learned_entry(5.0);
  kept.counters.pump_starts = 41;
  kept.counters.pump_run = 7200.0;
  store_.file->loops.emplace("tank", kept);
  make().start();
  in_band_until(3599.0);
  EXPECT_TRUE(store_.submitted.empty());  // nothing learned, and not an hour yet
  in_band_until(3601.0);
  ASSERT_EQ(store_.submitted.size(), 1U);
  const RunCounters& written = store_.submitted[0].loops.at("tank").counters;
  EXPECT_EQ(written.pump_starts, 42U);  // the start at the first switch frame
  EXPECT_NEAR(written.pump_run, 7200.0 + 3600.0, 0.2);
  EXPECT_NEAR(written.in_phase[static_cast<std::size_t>(StatusPhase::kConstant)], 3600.0, 0.2);
}

}  // namespace
}  // namespace abcd::daemon
