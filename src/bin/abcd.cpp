// abcd: the adaptive binary control daemon (docs/daemon.md).
#include <pthread.h>
#include <sched.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/sinks/systemd_sink.h>
#include <spdlog/spdlog.h>
#include <sys/mman.h>
#include <systemd/sd-daemon.h>
#include <systemd/sd-journal.h>

#include <CLI/CLI.hpp>
#include <cerrno>
#include <csignal>
#include <cstdlib>
#include <iostream>
#include <optional>
#include <system_error>

#include "abcd/can/socket.hpp"
#include "abcd/config/yaml_reader.hpp"
#include "abcd/daemon/config.hpp"
#include "abcd/daemon/nodes.hpp"
#include "abcd/daemon/runner.hpp"
#include "abcd/daemon/socket_bus.hpp"
#include "abcd/daemon/state_file.hpp"
#include "abcd/daemon/state_store.hpp"
#include "abcd/programs/exit_codes.hpp"
#include "abcd/util/posix.hpp"
#include "abcd/util/reactor.hpp"

namespace {

using abcd::programs::kExitData;
using abcd::programs::kExitTempFail;
using abcd::programs::kExitUsage;
constexpr const char* kDefaultConfig = "/etc/abcd/abcd.yaml";
constexpr std::initializer_list<int> kHandledSignals = {SIGINT, SIGTERM, SIGHUP};

// Under systemd the journal gets every line with the loop and phase as fields of their own.
bool journal = false;

void log_event(const abcd::daemon::LogEvent& e) {
  const std::string text = e.loop.empty() ? e.message : e.loop + ": " + e.message;
  if (journal) {
    (void)sd_journal_send("MESSAGE=%s", text.c_str(), "PRIORITY=%d", e.warning ? 4 : 6,
                          "ABCD_LOOP=%s", e.loop.c_str(), "ABCD_PHASE=%s", e.phase.c_str(),
                          "SYSLOG_IDENTIFIER=abcd", nullptr);
  } else if (e.warning) {
    spdlog::warn("{}", text);
  } else {
    spdlog::info("{}", text);
  }
}

// The runner sets the level: from the configuration at start and at every reload.
void setup_logging() {
  // Read once at start-up, before any other thread could exist.
  journal = std::getenv("JOURNAL_STREAM") != nullptr;  // NOLINT(concurrency-mt-unsafe)
  // In the journal each line keeps its priority (warnings show as such in journalctl -p).
  auto logger = journal ? std::make_shared<spdlog::logger>(
                              "abcd", std::make_shared<spdlog::sinks::systemd_sink_st>("abcd"))
                        : spdlog::stderr_color_mt("abcd");
  spdlog::set_default_logger(logger);
}

void apply_realtime(const abcd::daemon::RealTime& rt) {
  if (rt.lock_memory && mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
    spdlog::warn("realtime.lock_memory: mlockall not permitted ({}); memory may be paged",
                 std::generic_category().message(errno));
  }
  if (rt.priority > 0) {
    sched_param param{};
    param.sched_priority = rt.priority;
    if (const int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param); e != 0) {
      spdlog::warn("realtime.priority: SCHED_FIFO {} not permitted ({}); normal scheduling",
                   rt.priority, std::generic_category().message(e));
    }
  }
}

std::int64_t unix_now() {
  return abcd::daemon::SystemClock().unix_now();
}

std::string state_path(const abcd::daemon::DaemonConfig& config) {
  // Read at start-up and by the one-shot commands, single-threaded.
  return config.state.path(std::getenv("STATE_DIRECTORY"));  // NOLINT(concurrency-mt-unsafe)
}

// The state file for --show-state and --forget; what makes it unusable goes to stderr.
abcd::daemon::StateRead read_state_or_say_why(const std::string& path) {
  auto read = abcd::daemon::read_state_file(path);
  if (!read.state) {
    std::cerr << "abcd: state file " << path << ": "
              << (read.missing ? "does not exist" : read.problem) << '\n';
  }
  return read;
}

class SystemdNotifier final : public abcd::daemon::Notifier {
 public:
  SystemdNotifier() {
    std::uint64_t usec = 0;
    if (sd_watchdog_enabled(0, &usec) > 0) interval_ = static_cast<double>(usec) / 1e6;
  }
  void ready() override { (void)sd_notify(0, "READY=1"); }
  void reloading() override { (void)sd_notify(0, "RELOADING=1"); }
  void stopping() override { (void)sd_notify(0, "STOPPING=1"); }
  void status(const std::string& line) override { (void)sd_notifyf(0, "STATUS=%s", line.c_str()); }
  void watchdog() override { (void)sd_notify(0, "WATCHDOG=1"); }
  [[nodiscard]] abcd::Seconds watchdog_interval() const override { return interval_; }
  void event(const abcd::daemon::LogEvent& e) override { log_event(e); }

 private:
  abcd::Seconds interval_ = abcd::kNever;
};

class ConfigFile final : public abcd::daemon::ConfigSource {
 public:
  explicit ConfigFile(std::string path) : path_(std::move(path)) {}
  [[nodiscard]] abcd::daemon::DaemonConfig load() override {
    return abcd::daemon::load_daemon_config(path_);
  }
  [[nodiscard]] const std::string& name() const override { return path_; }

 private:
  std::string path_;
};

int run(const std::string& path, int verbosity) {
  // Blocked before any thread exists (the state writer's), so that every thread inherits
  // the mask and these signals reach the reactor's signalfd only: one delivered to a thread
  // that has them unblocked would end the process without its safe frames.
  abcd::util::block_signals(kHandledSignals);
  ConfigFile source(path);
  abcd::daemon::DaemonConfig config = source.load();
  setup_logging();
  apply_realtime(config.realtime);

  std::optional<abcd::daemon::FileStateStore> store;
  if (config.state.enabled) store.emplace(state_path(config));
  abcd::daemon::SocketBus bus;
  abcd::daemon::SystemClock clock;
  SystemdNotifier notifier;
  abcd::daemon::Runner runner(std::move(config),
                              {bus, clock, notifier, source, store ? &*store : nullptr}, verbosity);

  abcd::util::Reactor reactor;
  reactor.on_signals(kHandledSignals, [&](int signal) {
    if (signal == SIGHUP) {
      runner.reload();
      return;
    }
    runner.stop();
    reactor.stop(0);
  });
  reactor.watch([&bus] { return bus.descriptor(); }, [&runner] { runner.on_bus_readable(); });
  reactor.on_timer([&] { return clock.monotonic(runner.next_wakeup()); }, [] {});
  reactor.after_each([&runner] { runner.after_wakeup(); });
  runner.start();
  return reactor.run();
}

}  // namespace

int check_config(const std::string& path) {
  const auto parsed = abcd::daemon::load_daemon_config(path);
  std::cout << abcd::daemon::to_yaml(parsed)
            << abcd::daemon::describe_node_plans(abcd::daemon::node_plans(parsed), parsed);
  std::cerr << "abcd: configuration " << path << " is valid\n";
  return 0;
}

int show_state(const std::string& path) {
  const auto read = read_state_or_say_why(path);
  if (!read.state) return kExitData;
  std::cout << path << ": " << abcd::daemon::describe_state(*read.state);
  return 0;
}

// Removes `loop`'s entry, or every entry when `loop` is empty.
int forget(const std::string& path, const std::string& loop) {
  const abcd::daemon::StateLock lock(path);
  if (const auto pid = lock.other_holder()) {
    // Its next write would put the entry back.
    std::cerr << "abcd: state file " << path << " is in use by a running abcd (pid " << *pid
              << "): stop it first, or send it the relearn command (docs/can-protocol.md)\n";
    return kExitTempFail;
  }
  auto read = read_state_or_say_why(path);
  if (!read.state) return read.missing ? 0 : kExitData;
  auto& loops = read.state->loops;
  std::size_t removed = loops.size();
  if (!loop.empty()) {
    removed = loops.erase(loop);
    if (removed == 0) {
      std::cerr << "abcd: state file " << path << " has no entry for loop '" << loop << "'\n";
      return kExitData;
    }
  } else {
    loops.clear();
  }
  read.state->written_at = unix_now();
  abcd::daemon::write_state_file(path, abcd::daemon::serialize_state(*read.state));
  std::cerr << "abcd: " << removed << " entr" << (removed == 1 ? "y" : "ies") << " removed from "
            << path << '\n';
  return 0;
}

int main(int argc, char** argv) {
  CLI::App app{
      "abcd: adaptive binary control daemon. Holds a tank level between two float "
      "switches with a constant pump speed"};
  app.set_version_flag("--version", "abcd " ABCD_VERSION);
  std::string config = kDefaultConfig;
  std::optional<std::string> check;
  int verbosity = 0;
  app.add_option("-c,--config", config, "configuration file")->capture_default_str();
  auto* check_option = app.add_option("--check-config", check,
                                      "validate FILE (default: the --config file), print the "
                                      "effective configuration and exit")
                           ->expected(0, 1);
  app.add_flag("-v,--verbose", verbosity, "more log output (repeat for more)");
  std::optional<std::string> show;
  auto* show_option = app.add_option("--show-state", show,
                                     "print what the state file (default: the configured one) "
                                     "holds and exit")
                          ->expected(0, 1);
  std::optional<std::string> loop;
  auto* forget_option =
      app.add_option("--forget", loop,
                     "remove LOOP's entry (default: every entry) from the state file and exit; "
                     "stop the daemon first, or send it the relearn command instead")
          ->expected(0, 1);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : kExitUsage;
  }
  const auto given = [](const std::optional<std::string>& value) {
    return value && !value->empty();
  };
  return abcd::programs::exit_code_of("abcd", [&] {
    if (*check_option) return check_config(given(check) ? *check : config);
    if (*show_option) {
      return show_state(given(show) ? *show : state_path(abcd::daemon::load_daemon_config(config)));
    }
    if (*forget_option) {
      return forget(state_path(abcd::daemon::load_daemon_config(config)), loop.value_or(""));
    }
    return run(config, verbosity);
  });
}
