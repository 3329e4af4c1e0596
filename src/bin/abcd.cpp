// abcd: the adaptive binary control daemon (docs/daemon.md).
#include <pthread.h>
#include <sched.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/sinks/systemd_sink.h>
#include <spdlog/spdlog.h>
#include <sys/epoll.h>
#include <sys/mman.h>
#include <sys/signalfd.h>
#include <sys/timerfd.h>
#include <systemd/sd-daemon.h>
#include <systemd/sd-journal.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <array>
#include <cerrno>
#include <csignal>
#include <cstdlib>
#include <iostream>
#include <map>
#include <optional>
#include <system_error>

#include "abcd/can/interface_control.hpp"
#include "abcd/can/socket.hpp"
#include "abcd/config/yaml_reader.hpp"
#include "abcd/daemon/config.hpp"
#include "abcd/daemon/service.hpp"
#include "abcd/daemon/state_file.hpp"
#include "abcd/util/clock.hpp"
#include "abcd/util/posix.hpp"

namespace {

using abcd::util::Fd;

constexpr int kExitUsage = 64;
constexpr int kExitData = 65;
constexpr int kExitUnavailable = 69;
constexpr int kExitSoftware = 70;
constexpr int kExitTempFail = 75;
constexpr int kExitConfig = 78;
constexpr const char* kDefaultConfig = "/etc/abcd/abcd.yaml";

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

// abcd::daemon::LogLevel lists spdlog's levels in spdlog's order.
spdlog::level::level_enum spdlog_level(abcd::daemon::LogLevel level) {
  using abcd::daemon::LogLevel;
  static_assert(static_cast<int>(LogLevel::kTrace) == spdlog::level::trace &&
                static_cast<int>(LogLevel::kWarning) == spdlog::level::warn &&
                static_cast<int>(LogLevel::kCritical) == spdlog::level::critical);
  return static_cast<spdlog::level::level_enum>(level);
}

void setup_logging(abcd::daemon::LogLevel level, int verbosity) {
  // Read once at start-up, before any other thread could exist.
  journal = std::getenv("JOURNAL_STREAM") != nullptr;  // NOLINT(concurrency-mt-unsafe)
  // In the journal each line keeps its priority (warnings show as such in journalctl -p).
  auto logger = journal ? std::make_shared<spdlog::logger>(
                              "abcd", std::make_shared<spdlog::sinks::systemd_sink_st>("abcd"))
                        : spdlog::stderr_color_mt("abcd");
  spdlog::set_default_logger(logger);
  auto parsed = spdlog_level(level);
  for (int i = 0; i < verbosity && parsed > spdlog::level::trace; ++i) {
    parsed = static_cast<spdlog::level::level_enum>(static_cast<int>(parsed) - 1);
  }
  spdlog::set_level(parsed);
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
  return std::chrono::duration_cast<std::chrono::seconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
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

// The entries of the state file that apply to the configured loops. Whatever is not used is
// said once; a file with any entry or part not used is kept aside for diagnosis.
std::map<std::string, abcd::daemon::LoopState> load_state(const abcd::daemon::DaemonConfig& config,
                                                          const abcd::daemon::StateConfig& state,
                                                          const std::string& path) {
  std::map<std::string, abcd::daemon::LoopState> warm;
  if (!state.enabled) return warm;
  const auto read = abcd::daemon::read_state_file(path);
  if (read.missing) {
    spdlog::info("state file {}: none yet; every loop starts by learning", path);
    return warm;
  }
  bool rejected = false;
  if (!read.state) {
    spdlog::warn("state file {}: {}; every loop starts cold", path, read.problem);
    rejected = true;
  } else {
    const std::int64_t now = unix_now();
    for (const auto& loop : config.loops) {
      const auto entry = read.state->loops.find(loop.params.name);
      if (entry == read.state->loops.end()) continue;
      const std::string problem =
          abcd::daemon::entry_problem(entry->second, loop, now, state.max_age_s());
      if (!problem.empty()) {
        spdlog::warn("{}: stored state not used ({}): starting cold", loop.params.name, problem);
        rejected = true;
        continue;
      }
      const auto& m = entry->second.model;
      spdlog::info(
          "{}: warm start from the state file: mu* = {:.3f}, delta* = {:.3f}, learned "
          "{} s ago from {} cycle(s)",
          loop.params.name, m.mu_star, m.delta_star, now - entry->second.learned_at,
          entry->second.learned_from_cycles);
      warm.emplace(entry->first, entry->second);
    }
  }
  if (rejected) {
    const std::string aside = abcd::daemon::set_aside(path, unix_now());
    if (aside.empty()) {
      spdlog::warn("state file {}: could not be kept aside ({})", path,
                   std::generic_category().message(errno));
    } else {
      spdlog::warn("state file {}: kept aside as {}", path, aside);
    }
  }
  return warm;
}

// Writes what the loops learned when it changed, at most every state.min_interval_s, and on
// a clean stop. A directory that is missing, read-only or full is said once per kind of
// failure; the controller goes on without persistence and tries again later.
class StateWriter {
 public:
  StateWriter(const abcd::daemon::StateConfig& config, std::string path)
      : enabled_(config.enabled), interval_(config.min_interval), path_(std::move(path)) {}

  [[nodiscard]] abcd::Seconds next_due(const abcd::daemon::Service& service) const {
    if (!enabled_ || !service.learned_changed()) return abcd::kNever;
    return last_ + interval_;
  }
  void maybe_write(abcd::daemon::Service& service, abcd::Seconds t) {
    if (enabled_ && service.learned_changed() && t >= last_ + interval_) write(service, t);
  }
  void write(abcd::daemon::Service& service, abcd::Seconds t) {
    if (!enabled_) return;
    last_ = t;
    const auto state = service.snapshot(t, unix_now());
    try {
      abcd::daemon::write_state_file(path_, abcd::daemon::serialize_state(state));
      if (!failure_.empty()) spdlog::info("state file {}: written again", path_);
      failure_.clear();
    } catch (const std::system_error& e) {
      if (failure_ != e.what()) {
        spdlog::warn("state file {}: {}; running on without persistence, retrying every {} s",
                     path_, e.what(), interval_);
      }
      failure_ = e.what();
      service.mark_unsaved();  // try again at the next interval
    }
  }

 private:
  bool enabled_;
  abcd::Seconds interval_;
  std::string path_;
  abcd::Seconds last_ = -abcd::kNever;
  std::string failure_;
};

int run(const std::string& path, int verbosity) {
  abcd::daemon::DaemonConfig config = abcd::daemon::load_daemon_config(path);
  setup_logging(config.log_level, verbosity);
  apply_realtime(config.realtime);

  auto service = std::make_unique<abcd::daemon::Service>(config);
  // What only a start sets up; a reload compares with this, not with the last reload.
  const abcd::daemon::DaemonConfig started_with = config;
  const std::string state_file = state_path(config);
  abcd::daemon::StateConfig persistence = config.state;
  std::optional<abcd::daemon::StateLock> state_lock;
  if (persistence.enabled) state_lock.emplace(state_file);
  if (state_lock && state_lock->other_holder()) {
    spdlog::warn(
        "state file {}: in use by another abcd (pid {}); this one neither reads nor writes "
        "it (two daemons with one configuration?)",
        state_file, *state_lock->other_holder());
    persistence.enabled = false;
  }
  const auto warm = load_state(config, persistence, state_file);
  StateWriter state_writer(persistence, state_file);
  abcd::can::SocketOptions options;
  options.filters = service->filters();
  options.error_frames = true;
  abcd::can::CanSocket socket(config.interface, options);
  abcd::can::InterfaceControl control(config.interface);
  if (config.interface_control) {
    (void)control.state();
    if (auto notice = control.notice()) spdlog::info("{}", *notice);
  }

  Fd signal_fd = abcd::util::blocked_signals({SIGINT, SIGTERM, SIGHUP});
  Fd timer_fd(timerfd_create(CLOCK_MONOTONIC, TFD_CLOEXEC | TFD_NONBLOCK), "timerfd_create");
  Fd epoll_fd(epoll_create1(EPOLL_CLOEXEC), "epoll_create1");
  const auto watch = [&](int fd) {
    epoll_event event{};
    event.events = EPOLLIN;
    event.data.fd = fd;
    if (epoll_ctl(epoll_fd.get(), EPOLL_CTL_ADD, fd, &event) < 0)
      abcd::util::throw_system_error("epoll_ctl");
  };
  watch(socket.fd());
  watch(timer_fd.get());
  watch(signal_fd.get());

  // The daemon's time: seconds on CLOCK_MONOTONIC since start.
  const auto origin = abcd::util::monotonic_now();
  const auto now = [&] {
    return std::chrono::duration<double>(abcd::util::monotonic_now() - origin).count();
  };
  const auto at = [&](std::chrono::nanoseconds monotonic) {
    return std::chrono::duration<double>(monotonic - origin).count();
  };

  std::uint64_t watchdog_usec = 0;
  const bool watchdog = sd_watchdog_enabled(0, &watchdog_usec) > 0;
  const abcd::Seconds watchdog_period =
      watchdog ? static_cast<double>(watchdog_usec) / 2e6 : abcd::kNever;
  abcd::Seconds next_watchdog = 0.0;
  abcd::Seconds next_status_line = 0.0;
  abcd::Seconds retry_interface = abcd::kNever;
  bool interface_down = false;
  std::uint32_t drops = 0;
  std::uint64_t queue_full = 0;

  const auto flush = [&] {
    for (const auto& frame : service->take_outgoing()) {
      const auto status = socket.send(frame);
      if (status == abcd::can::SendStatus::kQueueFull) ++queue_full;
      if (status == abcd::can::SendStatus::kInterfaceDown && !interface_down) {
        interface_down = true;
        service->on_interface(now(), false);
        retry_interface = now() + 1.0;
      }
    }
    for (const auto& event : service->take_log()) log_event(event);
  };

  service->start(now(), warm);
  flush();
  (void)sd_notify(0, "READY=1");
  spdlog::info("running {} loop(s) on {}", config.loops.size(), config.interface);

  for (;;) {
    abcd::Seconds next = std::min({service->next_wakeup(), next_watchdog, next_status_line,
                                   retry_interface, state_writer.next_due(*service)});
    abcd::util::arm_timer(timer_fd,
                          origin + std::chrono::duration_cast<std::chrono::nanoseconds>(
                                       std::chrono::duration<double>(std::max(next, 0.0))));
    std::array<epoll_event, 4> events{};
    const int n = epoll_wait(epoll_fd.get(), events.data(), static_cast<int>(events.size()), -1);
    if (n < 0) {
      if (errno == EINTR) continue;
      abcd::util::throw_system_error("epoll_wait");
    }
    for (int i = 0; i < n; ++i) {
      const int fd = events[static_cast<std::size_t>(i)].data.fd;
      if (fd == signal_fd.get()) {
        signalfd_siginfo info{};
        if (read(signal_fd.get(), &info, sizeof info) != sizeof info) continue;
        if (info.ssi_signo == SIGHUP) {
          (void)sd_notify(0, "RELOADING=1");
          try {
            auto fresh = abcd::daemon::load_daemon_config(path);
            spdlog::info("configuration re-read from {}; {} loop(s)", path, fresh.loops.size());
            spdlog::set_level(spdlog_level(fresh.log_level));
            // A loop whose configuration is unchanged keeps everything it learned.
            auto next_service = std::make_unique<abcd::daemon::Service>(fresh);
            const auto filters = next_service->filters();
            const bool rebind = fresh.interface != config.interface ||
                                filters.size() != options.filters.size() ||
                                !std::equal(filters.begin(), filters.end(), options.filters.begin(),
                                            [](const auto& a, const auto& b) {
                                              return a.id == b.id && a.extended == b.extended;
                                            });
            if (rebind) {
              // New loops or identifiers need the kernel filter (or interface) of the new
              // configuration; the old descriptor leaves epoll when it is closed.
              abcd::can::SocketOptions next_options = options;
              next_options.filters = filters;
              abcd::can::CanSocket next_socket(fresh.interface, next_options);
              socket = std::move(next_socket);
              options = next_options;
              watch(socket.fd());
            }
            if (fresh.interface != control.interface()) {
              control = abcd::can::InterfaceControl(fresh.interface);
              if (fresh.interface_control) (void)control.state();
              if (auto notice = control.notice()) spdlog::info("{}", *notice);
            }
            for (const auto& key : abcd::daemon::changes_for_next_start(started_with, fresh)) {
              spdlog::warn("{} changed: takes effect at the next start, not by a reload", key);
            }
            next_service->adopt(*service, now());
            service = std::move(next_service);
            config = std::move(fresh);
          } catch (const abcd::config::ConfigError& e) {
            spdlog::error("configuration not reloaded, keeping the running one: {}", e.what());
          } catch (const abcd::can::CanError& e) {
            spdlog::error("configuration not reloaded, keeping the running one: {}", e.what());
          }
          (void)sd_notify(0, "READY=1");
          continue;
        }
        (void)sd_notify(0, "STOPPING=1");
        for (const auto& frame : service->safe_frames()) (void)socket.send(frame);
        spdlog::info("stopping: pumps at their safe outputs");
        state_writer.write(*service, now());
        return 0;
      }
      if (fd == timer_fd.get()) {
        std::uint64_t expirations = 0;
        (void)read(timer_fd.get(), &expirations, sizeof expirations);
      }
      if (fd == socket.fd()) {
        for (int burst = 0; burst < 64; ++burst) {
          const auto r = socket.receive();
          if (r.status == abcd::can::ReceiveStatus::kNoFrame) break;
          if (r.status == abcd::can::ReceiveStatus::kInterfaceDown) {
            if (!interface_down) {
              interface_down = true;
              service->on_interface(now(), false);
              retry_interface = now() + 1.0;
            }
            break;
          }
          const abcd::Seconds t = at(abcd::util::realtime_to_monotonic(r.received.timestamp));
          if (r.received.drops != drops) {
            drops = r.received.drops;
            service->on_drops(t);
          }
          if (r.received.is_error) {
            service->on_bus_error(t, r.received.error);
            if (r.received.error.bus_off && config.interface_control) {
              if (control.restart()) spdlog::warn("bus-off: controller restarted");
            }
          } else {
            service->on_frame(t, r.received.frame);
          }
          // The answer to a switch change goes out before the next receive: the reaction
          // costs one wake-up, one receive and one send.
          flush();
        }
      }
    }
    const abcd::Seconds t = now();
    if (interface_down && t >= retry_interface) {
      if (socket.reopen()) {
        interface_down = false;
        retry_interface = abcd::kNever;
        watch(socket.fd());
        service->on_interface(t, true);
        spdlog::info("CAN interface {} is back", config.interface);
      } else {
        retry_interface = t + 1.0;
      }
    }
    service->on_tick(t);
    flush();
    // After this wake-up's frames are out: a write waits on the disk.
    state_writer.maybe_write(*service, t);
    if (t >= next_status_line) {
      (void)sd_notifyf(0, "STATUS=%s", service->status_line().c_str());
      next_status_line = t + 1.0;
    }
    // Only a loop that got here is healthy: the watchdog ping comes from nowhere else.
    if (watchdog && t >= next_watchdog) {
      (void)sd_notify(0, "WATCHDOG=1");
      next_watchdog = t + watchdog_period;
    } else if (!watchdog) {
      next_watchdog = abcd::kNever;
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "abcd: adaptive binary control daemon. Holds a tank level between two float "
      "switches with a constant pump speed"};
  app.set_version_flag("--version", "abcd 0.1.0");
  std::string config = kDefaultConfig;
  std::optional<std::string> check;
  int verbosity = 0;
  app.add_option("-c,--config", config, "configuration file")->capture_default_str();
  auto* check_option = app.add_option("--check-config", check,
                                      "validate FILE (default: the --config file), print the "
                                      "effective configuration and exit")
                           ->expected(0, 1);
  app.add_flag("-v,--verbose", verbosity, "more log output (repeat for more)");
  std::optional<std::string> show_state;
  auto* show_option = app.add_option("--show-state", show_state,
                                     "print what the state file (default: the configured one) "
                                     "holds and exit")
                          ->expected(0, 1);
  std::optional<std::string> forget;
  auto* forget_option =
      app.add_option("--forget", forget,
                     "remove LOOP's entry (default: every entry) from the state file and exit; "
                     "stop the daemon first, or send it the relearn command instead")
          ->expected(0, 1);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : kExitUsage;
  }
  try {
    if (*check_option) {
      const std::string path = check && !check->empty() ? *check : config;
      const auto parsed = abcd::daemon::load_daemon_config(path);
      std::cout << abcd::daemon::to_yaml(parsed);
      std::cerr << "abcd: configuration " << path << " is valid\n";
      return 0;
    }
    if (*show_option) {
      const std::string path = show_state && !show_state->empty()
                                   ? *show_state
                                   : state_path(abcd::daemon::load_daemon_config(config));
      const auto read = read_state_or_say_why(path);
      if (!read.state) return kExitData;
      std::cout << path << ": " << abcd::daemon::describe_state(*read.state);
      return 0;
    }
    if (*forget_option) {
      const std::string path = state_path(abcd::daemon::load_daemon_config(config));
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
      if (forget && !forget->empty()) {
        removed = loops.erase(*forget);
        if (removed == 0) {
          std::cerr << "abcd: state file " << path << " has no entry for loop '" << *forget
                    << "'\n";
          return kExitData;
        }
      } else {
        loops.clear();
      }
      read.state->written_at = unix_now();
      abcd::daemon::write_state_file(path, abcd::daemon::serialize_state(*read.state));
      std::cerr << "abcd: " << removed << " entr" << (removed == 1 ? "y" : "ies")
                << " removed from " << path << '\n';
      return 0;
    }
    return run(config, verbosity);
  } catch (const abcd::config::ConfigError& e) {
    std::cerr << "abcd: " << e.what() << '\n';
    return kExitConfig;
  } catch (const abcd::can::CanError& e) {
    std::cerr << "abcd: " << e.what() << '\n';
    return kExitUnavailable;
  } catch (const std::exception& e) {
    std::cerr << "abcd: " << e.what() << '\n';
    return kExitSoftware;
  }
}
