// abcd-plant: the plant emulator on a CAN interface (docs/emulator.md).
#include <sys/epoll.h>
#include <sys/signalfd.h>
#include <sys/timerfd.h>
#include <unistd.h>

#include <pthread.h>
#include <CLI/CLI.hpp>
#include <cerrno>
#include <cmath>

#include <csignal>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <system_error>

#include "abcd/can/socket.hpp"
#include "abcd/config/yaml_reader.hpp"
#include "abcd/sim/emulator.hpp"
#include "abcd/util/clock.hpp"
#include "abcd/util/posix.hpp"

namespace {

using abcd::util::Fd;

constexpr int kExitUsage = 64;
constexpr int kExitConfig = 78;
constexpr int kExitUnavailable = 69;
constexpr int kExitSoftware = 70;

struct Options {
  std::string scenario;
  std::string interface;
  unsigned node_id = 1;
  unsigned cycle_ms = 100;
  bool level_frame = false;
  std::string log;
  double speed = 1.0;
  double duration = 0.0;
};

int run(const Options& o) {
  const abcd::sim::Scenario scenario = abcd::sim::load_scenario(o.scenario);
  abcd::sim::EmulatorOptions emulator_options;
  emulator_options.node_id = o.node_id;
  emulator_options.cycle = o.cycle_ms / 1000.0 * o.speed;
  emulator_options.level_frame = o.level_frame;
  abcd::sim::PlantEmulator emulator(scenario, emulator_options);

  abcd::can::SocketOptions socket_options;
  socket_options.filters = {{abcd::can::layout::pump_setpoint(o.node_id).id, false},
                            {abcd::can::layout::plant_fault(o.node_id).id, true}};
  socket_options.error_frames = false;
  abcd::can::CanSocket socket(o.interface, socket_options);

  std::ofstream log;
  if (!o.log.empty()) {
    log.open(o.log);
    if (!log) throw std::runtime_error("cannot write log file " + o.log);
    log << "t,u,y,s1,s2,energy_J\n";
    log.precision(10);
    emulator.set_observer([&log](const abcd::sim::EmulatorSample& s) {
      log << s.t << ',' << s.input << ',' << s.level << ',' << (s.reported.lower ? 1 : 0) << ','
          << (s.reported.upper ? 1 : 0) << ',' << s.energy_J << '\n';
    });
  }

  // Plant time runs `speed` times faster than the monotonic clock, from 0 at start-up.
  const auto origin = abcd::util::monotonic_now();
  const auto plant_time = [&](std::chrono::nanoseconds monotonic) {
    return std::chrono::duration<double>(monotonic - origin).count() * o.speed;
  };
  const auto monotonic_at = [&](abcd::Seconds t) {
    return origin + std::chrono::duration_cast<std::chrono::nanoseconds>(
                        std::chrono::duration<double>(t / o.speed));
  };

  Fd signal_fd = abcd::util::blocked_signals({SIGINT, SIGTERM});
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

  const bool terminal = isatty(STDOUT_FILENO) == 1;
  std::uint64_t queue_full = 0;
  bool interface_down = false;
  abcd::Seconds last_status = -1.0;

  const auto flush = [&] {
    for (const auto& frame : emulator.take_outgoing()) {
      const auto status = socket.send(frame);
      if (status == abcd::can::SendStatus::kQueueFull) ++queue_full;
      if (status == abcd::can::SendStatus::kInterfaceDown) interface_down = true;
    }
  };
  const auto arm = [&] {
    abcd::Seconds next = emulator.next_wakeup();
    if (interface_down) next = std::min(next, emulator.now() + o.speed);  // retry each second
    if (o.duration > 0.0) next = std::min(next, o.duration);
    abcd::util::arm_timer(timer_fd, monotonic_at(next));
  };

  emulator.start(0.0);
  flush();
  arm();
  for (;;) {
    std::array<epoll_event, 4> events{};
    const int n = epoll_wait(epoll_fd.get(), events.data(), static_cast<int>(events.size()), -1);
    if (n < 0) {
      if (errno == EINTR) continue;
      abcd::util::throw_system_error("epoll_wait");
    }
    for (int i = 0; i < n; ++i) {
      const int fd = events[static_cast<std::size_t>(i)].data.fd;
      if (fd == signal_fd.get()) {
        if (terminal) std::cout << '\n';
        return 0;
      }
      if (fd == timer_fd.get()) {
        std::uint64_t expirations = 0;
        (void)read(timer_fd.get(), &expirations, sizeof expirations);
        if (interface_down && socket.reopen()) interface_down = false;
        emulator.on_timer(plant_time(abcd::util::monotonic_now()));
      }
      if (fd == socket.fd()) {
        for (;;) {
          const auto r = socket.receive();
          if (r.status == abcd::can::ReceiveStatus::kNoFrame) break;
          if (r.status == abcd::can::ReceiveStatus::kInterfaceDown) {
            interface_down = true;
            break;
          }
          const auto at = abcd::util::realtime_to_monotonic(r.received.timestamp);
          emulator.on_frame(plant_time(at), r.received.frame);
        }
      }
    }
    flush();
    if (o.duration > 0.0 && emulator.now() >= o.duration) break;
    arm();
    if (terminal && emulator.now() - last_status >= o.speed * 0.5) {
      last_status = emulator.now();
      const auto s = emulator.reported();
      std::printf("\r%s t=%9.1f s  y=%8.2f  u=%6.3f  s1=%d s2=%d  E=%.4f kWh%s%s   ",
                  o.interface.c_str(), emulator.now(), emulator.level(), emulator.input(),
                  s.lower ? 1 : 0, s.upper ? 1 : 0, emulator.energy_J() / 3.6e6,
                  interface_down ? "  [interface down]" : "",
                  queue_full > 0 ? "  [tx queue full]" : "");
      (void)std::fflush(stdout);  // a status line that does not show is no error
    }
  }
  if (terminal) std::cout << '\n';
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"abcd-plant: emulates a tank with two float switches and a pump on a CAN bus"};
  app.set_version_flag("--version", "abcd-plant 0.1.0");
  Options o;
  app.add_option("scenario", o.scenario, "scenario YAML file (as for abcd-sim)")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("-i,--interface", o.interface, "CAN interface, e.g. can0 or vcan0")->required();
  app.add_option("--node-id", o.node_id, "CANopen node-ID of the emulated I/O node")
      ->check(CLI::Range(1, 127));
  app.add_option("--cycle-ms", o.cycle_ms, "LevelSwitches repetition in ms")
      ->check(CLI::Range(1, 60000));
  app.add_flag("--level-frame", o.level_frame, "also send the continuous level (PlantLevel)");
  app.add_option("--log", o.log, "write t, u, y, s1, s2, energy as CSV");
  app.add_option("--speed", o.speed, "plant time per second of real time")
      ->check(CLI::Range(0.01, 1000.0));
  app.add_option("--duration", o.duration, "stop after this much plant time (s); 0: never")
      ->check(CLI::NonNegativeNumber);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : kExitUsage;
  }
  try {
    return run(o);
  } catch (const abcd::config::ConfigError& e) {
    std::cerr << "abcd-plant: " << e.what() << '\n';
    return kExitConfig;
  } catch (const abcd::can::CanError& e) {
    std::cerr << "abcd-plant: " << e.what() << '\n';
    return kExitUnavailable;
  } catch (const std::exception& e) {
    std::cerr << "abcd-plant: " << e.what() << '\n';
    return kExitSoftware;
  }
}
