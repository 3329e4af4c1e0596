// The daemon allocates no heap memory per frame in steady state (it offers mlockall and
// SCHED_FIFO, where an allocation can page-fault or take a contended lock). Every operator new
// of this program is counted; the runner is driven through a constant phase with its switch,
// setpoint, status and STATUS= traffic, in simulated time, against two CiA 401 modules that
// it configured and watches by their heartbeats (the modules' own allocations not counted).
#include <gtest/gtest.h>
#include <spdlog/sinks/null_sink.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <cstdlib>
#include <deque>
#include <new>

#include "abcd/can/layout.hpp"
#include "abcd/canopen/cia401_device.hpp"
#include "abcd/daemon/runner.hpp"
#include "runner_fakes.hpp"

namespace {
std::atomic<std::uint64_t> allocations{0};
}  // namespace

// The replaceable global allocation functions, counting (the sized and aligned forms of
// delete fall back to these). GCC, inlining them into the library's containers, takes the
// free() of what this operator new malloc()ed for a mismatch.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif
void* operator new(std::size_t size) {
  allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;  // NOLINT(cppcoreguidelines-no-malloc)
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept {
  std::free(p);  // NOLINT(cppcoreguidelines-no-malloc)
}
void operator delete(void* p, std::size_t /*size*/) noexcept {
  std::free(p);  // NOLINT(cppcoreguidelines-no-malloc)
}
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

namespace abcd::daemon {
namespace {

using testing::FakeBus;
using testing::FakeClock;
using testing::FakeConfig;
using testing::FakeNotifier;
using testing::FakeStore;
using testing::Journal;

// The CiA 401 modules on the bus, powered on with the level in the band: what the daemon
// sends reaches them, what they send arrives at its socket. What they allocate is counted
// apart.
struct Modules {
  Modules(FakeBus& bus, const FakeClock& clock, std::initializer_list<canopen::NodeId> nodes)
      : bus_(bus), clock_(clock) {
    for (const canopen::NodeId node : nodes) devices.emplace_back(canopen::Cia401Options{node});
    bus.on_send = [this](const can::Frame& frame) {
      as_modules([&] {
        for (auto& device : devices) device.on_frame(clock_.now_, frame);
      });
    };
    as_modules([&] {
      for (auto& device : devices) {
        device.power_on(0.0);
        device.set_digital_inputs(0.0, canopen::cia401_input::kLowerSwitch);
      }
    });
  }
  void tick(Seconds t) {
    as_modules([&] {
      for (auto& device : devices) {
        if (device.next_wakeup() <= t) device.on_timer(t);
      }
    });
  }

  std::deque<canopen::Cia401Device> devices;
  std::uint64_t allocations = 0;

 private:
  template <typename Action>
  void as_modules(const Action& action) {
    const std::uint64_t before = ::allocations.load();
    action();
    for (auto& device : devices) {
      for (const can::Frame& frame : device.take_outgoing()) bus_.arrive(clock_.now_, frame);
    }
    allocations += ::allocations.load() - before;
  }
  FakeBus& bus_;
  const FakeClock& clock_;
};

TEST(SteadyState, AConstantPhaseAllocatesNothingPerFrame) {
  spdlog::set_default_logger(
      std::make_shared<spdlog::logger>("quiet", std::make_shared<spdlog::sinks::null_sink_st>()));
  Journal journal;
  FakeClock clock;
  FakeBus bus(journal, clock);
  FakeNotifier notifier(journal);
  FakeConfig config;
  config.text =
      "interface: can0\nloops:\n  - {name: tank, node_id: 1}\n  - {name: sump, node_id: 2}\n";
  FakeStore store(journal);
  const DaemonConfig parsed = config.load();
  StateFile file;
  file.written_at = clock.unix_now() - 10;
  for (const LoopConfig& loop : parsed.loops) {
    LoopState e;
    e.fingerprint = plant_fingerprint(loop);
    e.model.mu_star = 5.0;
    e.model.delta_star = 2.0;
    e.model.time_constant = 30.0;
    e.learned_at = clock.unix_now() - 10;
    file.loops.emplace(loop.params.name, e);
  }
  store.file = file;
  Modules modules(bus, clock, {1, 2});
  Runner runner(parsed, {bus, clock, notifier, config, &store}, 0);
  runner.start();

  bus.record = false;
  const auto run = [&](Seconds from, Seconds to) {
    for (int i = 0; from + 0.01 * i < to; ++i) {
      const Seconds t = from + 0.01 * i;
      clock.now_ = t;
      modules.tick(t);
      runner.on_bus_readable();
      runner.after_wakeup();
      while (runner.next_wakeup() <= t) runner.after_wakeup();
    }
  };
  // Until every loop holds its constant output and every buffer has its size.
  run(0.0, 30.0);
  ASSERT_EQ(runner.loops().loop(0).status().phase, StatusPhase::kConstant);
  ASSERT_EQ(runner.loops().loop(1).status().phase, StatusPhase::kConstant);
  const std::uint64_t frames_before = bus.frames_sent;
  const std::uint64_t before = allocations.load();
  const std::uint64_t modules_before = modules.allocations;
  run(30.0, 330.0);
  const std::uint64_t frames = bus.frames_sent - frames_before;
  const std::uint64_t counted =
      allocations.load() - before - (modules.allocations - modules_before);
  std::printf("300 s of constant phase, two loops: %llu frames sent, %llu allocations\n",
              static_cast<unsigned long long>(frames), static_cast<unsigned long long>(counted));
  EXPECT_GT(frames, 6000U);  // setpoints every 0.1 s and status every 1 s, for two loops
  EXPECT_EQ(runner.loops().loop(0).status().phase, StatusPhase::kConstant);
  for (std::size_t i = 0; i < modules.devices.size(); ++i) {
    EXPECT_EQ(modules.devices[i].state(), canopen::NmtState::kOperational);
    EXPECT_EQ(runner.loops().node(i).state(), canopen::NodeState::kOperational);
    EXPECT_LT(runner.loops().node(i).heartbeat_timeout(), kNever);  // judged by its heartbeat
  }
  EXPECT_EQ(counted, 0U);
}

}  // namespace
}  // namespace abcd::daemon
