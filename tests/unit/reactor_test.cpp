#include "abcd/util/reactor.hpp"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <pthread.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <csignal>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "abcd/util/clock.hpp"

namespace abcd::util {
namespace {

using namespace std::chrono_literals;
constexpr auto kNone = std::chrono::nanoseconds::max();

// A non-blocking pipe: readable after put(), not after drain().
struct Pipe {
  Pipe() {
    std::array<int, 2> ends{};
    if (pipe2(ends.data(), O_NONBLOCK | O_CLOEXEC) != 0) throw_system_error("pipe2");
    read_end.reset(ends[0]);
    write_end.reset(ends[1]);
  }
  void put() const { ASSERT_EQ(write(write_end.get(), "x", 1), 1); }
  void drain() const {
    char buffer[16];
    while (read(read_end.get(), buffer, sizeof buffer) > 0) {
    }
  }
  Fd read_end;
  Fd write_end;
};

// The timer ends run() with 1 once `timer_at` (kNone: never) is reached, and is disarmed.
void stop_with_1_when_due(Reactor& reactor, std::chrono::nanoseconds& timer_at) {
  reactor.on_timer([&timer_at] { return timer_at; },
                   [&reactor, &timer_at] {
                     timer_at = kNone;
                     reactor.stop(1);
                   });
}

// A kernel receive timestamp is CLOCK_REALTIME: on the monotonic clock it is where the
// monotonic clock was at that instant, and one instant converts the same way every time.
TEST(Clock, ARealtimeInstantConvertsToTheMonotonicClockAtThatInstant) {
  using namespace std::chrono_literals;
  const auto real = realtime_now();
  const auto mono = monotonic_now();
  const auto converted = realtime_to_monotonic(real);
  EXPECT_LT(std::chrono::abs(converted - mono), 100ms);
  const auto earlier = realtime_to_monotonic(real - 3s);
  // Apart by the 3 s, give or take a pause between the clock readings of one conversion.
  EXPECT_LT(std::chrono::abs(converted - earlier - 3s), 50ms);
}

// Found by the soak test: a frame queued while the wall clock was stepped back 3 days came
// out 3 days in the future, and one queued before a step forward days old; both loops of
// abcd fell to fail-safe and both modules' RPDO deadlines elapsed. Such a stamp is now.
TEST(Clock, AStampFromBeforeAWallClockStepIsTakenAsNow) {
  using namespace std::chrono_literals;
  constexpr auto kRealNow = std::chrono::nanoseconds(1'800'000'000s);
  constexpr auto kMonoNow = std::chrono::nanoseconds(5000s);
  // An ordinary frame, 200 ms in the queue.
  EXPECT_EQ(realtime_to_monotonic(kRealNow - 200ms, kRealNow, kMonoNow), kMonoNow - 200ms);
  // Queued before the clock was stepped back 3 days: stamped in the future.
  EXPECT_EQ(realtime_to_monotonic(kRealNow + 72h, kRealNow, kMonoNow), kMonoNow);
  // Queued before it was stepped forward 3 days: stamped days ago.
  EXPECT_EQ(realtime_to_monotonic(kRealNow - 72h, kRealNow, kMonoNow), kMonoNow);
  // A process stalled for a while still gets its frames' real age, up to the bound.
  EXPECT_EQ(realtime_to_monotonic(kRealNow - kOldestPlausibleStamp, kRealNow, kMonoNow),
            kMonoNow - kOldestPlausibleStamp);
}

// The coarse clocks' readings are a tick behind, and a fresh stamp may be ahead of them: it is
// converted, not taken for one from before a clock step.
TEST(Clock, AStampAheadOfTheCoarseClocksByLessThanTheirLagIsAFreshOne) {
  using namespace std::chrono_literals;
  constexpr auto kRealNow = std::chrono::nanoseconds(1'800'000'000s);
  constexpr auto kMonoNow = std::chrono::nanoseconds(5000s);
  EXPECT_EQ(realtime_to_monotonic(kRealNow + 3ms, kRealNow, kMonoNow, 16ms), kMonoNow + 3ms);
  EXPECT_EQ(realtime_to_monotonic(kRealNow + 17ms, kRealNow, kMonoNow, 16ms), kMonoNow);
  EXPECT_GE(coarse_lag(), 1ms);
  EXPECT_LE(coarse_lag(), 200ms);
}

// The offset between the clocks is what converts: the coarse clocks' is the precise ones'.
TEST(Clock, TheCoarseClocksOffsetIsThePreciseOnes) {
  using namespace std::chrono_literals;
  const CoarseInstant coarse = coarse_now();
  const auto precise_real = realtime_now();
  const auto precise_mono = monotonic_now();
  EXPECT_LT(std::chrono::abs((coarse.realtime - coarse.monotonic) - (precise_real - precise_mono)),
            1ms);
  EXPECT_LE(coarse.monotonic, precise_mono);
  EXPECT_GT(coarse.monotonic, precise_mono - 1s);
}

TEST(Reactor, ReadableSourceCallsBack) {
  Reactor reactor;
  const Pipe pipe;
  int calls = 0;
  reactor.watch([&] { return pipe.read_end.get(); },
                [&] {
                  ++calls;
                  pipe.drain();
                  reactor.stop(7);
                });
  pipe.put();
  EXPECT_EQ(reactor.run(), 7);
  EXPECT_EQ(calls, 1);
}

// An empty pipe is writable at once: the write end is served while it gives its
// descriptor, and an end that gives -1 (nothing queued) is not waited on.
TEST(Reactor, WritableSourceIsServedOnlyWhileItGivesItsDescriptor) {
  Reactor reactor;
  const Pipe pipe;
  bool wants_to_write = true;
  int writes = 0;
  int idle_calls = 0;
  reactor.watch_writable([&] { return wants_to_write ? pipe.write_end.get() : -1; },
                         [&] {
                           ++writes;
                           wants_to_write = false;
                         });
  reactor.watch_writable([] { return -1; }, [&] { ++idle_calls; });
  auto timer_at = monotonic_now() + 50ms;
  reactor.on_timer([&] { return timer_at; }, [&] { reactor.stop(3); });
  EXPECT_EQ(reactor.run(), 3);
  EXPECT_EQ(writes, 1);
  EXPECT_EQ(idle_calls, 0);
}

// A switch frame and a due timer in the same wake-up: the frame is answered first, so that
// the pump's answer does not wait for the timer's work.
TEST(Reactor, AReadySourceIsServedBeforeTheTimerOfTheSameWakeUp) {
  Reactor reactor;
  const Pipe pipe;
  std::vector<std::string> order;
  reactor.watch([&] { return pipe.read_end.get(); },
                [&] {
                  order.emplace_back("source");
                  pipe.drain();
                });
  reactor.on_timer([] { return 0ns; },
                   [&] {
                     order.emplace_back("timer");
                     reactor.stop(3);
                   });
  pipe.put();
  EXPECT_EQ(reactor.run(), 3);
  EXPECT_EQ(order, (std::vector<std::string>{"source", "timer"}));
}

TEST(Reactor, ChangedDescriptorIsRegisteredAndTheOldOneIsNoLongerServed) {
  Reactor reactor;
  const Pipe first;
  const Pipe second;
  int watched = first.read_end.get();
  int from_first = 0;
  int from_second = 0;
  auto timer_at = kNone;
  reactor.watch([&] { return watched; },
                [&] {
                  if (watched == first.read_end.get()) {
                    ++from_first;
                    first.drain();
                    watched = second.read_end.get();  // the owner re-bound
                    first.put();                      // readable, but no longer ours
                    timer_at = 0ns;                   // one wake-up to show it is not served
                  } else {
                    ++from_second;
                    second.drain();
                    reactor.stop(2);
                  }
                });
  stop_with_1_when_due(reactor, timer_at);
  first.put();
  EXPECT_EQ(reactor.run(), 1);
  EXPECT_EQ(from_first, 1);
  EXPECT_EQ(from_second, 0);

  second.put();
  EXPECT_EQ(reactor.run(), 2);
  EXPECT_EQ(from_first, 1);
  EXPECT_EQ(from_second, 1);
}

TEST(Reactor, ReplacedDescriptorIsServedThroughItsNewNumber) {
  // As CanSocket::reopen() does it: the new descriptor opened, then moved over the old one.
  Reactor reactor;
  auto current = std::make_unique<Pipe>();
  int calls = 0;
  reactor.watch([&] { return current->read_end.get(); },
                [&] {
                  current->drain();
                  if (++calls == 2) {
                    reactor.stop(0);
                    return;
                  }
                  auto fresh = std::make_unique<Pipe>();
                  fresh->put();
                  current = std::move(fresh);
                });
  current->put();
  EXPECT_EQ(reactor.run(), 0);
  EXPECT_EQ(calls, 2);
}

TEST(Reactor, MinusOnePausesASourceUntilItHasADescriptorAgain) {
  Reactor reactor;
  const Pipe pipe;
  int watched = pipe.read_end.get();
  int calls = 0;
  auto timer_at = kNone;
  reactor.watch([&] { return watched; },
                [&] {
                  ++calls;
                  pipe.drain();
                  if (calls == 2) {
                    reactor.stop(2);
                    return;
                  }
                  watched = -1;  // interface gone
                  pipe.put();
                  timer_at = 0ns;
                });
  stop_with_1_when_due(reactor, timer_at);
  pipe.put();
  EXPECT_EQ(reactor.run(), 1);
  EXPECT_EQ(calls, 1);  // paused: the byte put meanwhile was not served

  watched = pipe.read_end.get();
  EXPECT_EQ(reactor.run(), 2);
  EXPECT_EQ(calls, 2);
}

TEST(Reactor, TimerFiresAtOrAfterItsInstant) {
  Reactor reactor;
  const auto instant = monotonic_now() + 20ms;
  std::chrono::nanoseconds fired_at{0};
  reactor.on_timer([&] { return instant; },
                   [&] {
                     fired_at = monotonic_now();
                     reactor.stop(0);
                   });
  EXPECT_EQ(reactor.run(), 0);
  EXPECT_GE(fired_at, instant);
}

TEST(Reactor, TimerDoesNotFireBeforeItsInstant) {
  Reactor reactor;
  const Pipe pipe;
  bool fired = false;
  reactor.on_timer([&] { return monotonic_now() + 1h; }, [&] { fired = true; });
  reactor.watch([&] { return pipe.read_end.get(); },
                [&] {
                  pipe.drain();
                  reactor.stop(0);
                });
  pipe.put();
  EXPECT_EQ(reactor.run(), 0);
  EXPECT_FALSE(fired);
}

TEST(Reactor, InstantAlreadyPastFiresAtOnce) {
  Reactor reactor;
  reactor.on_timer([] { return monotonic_now() - 1s; }, [&] { reactor.stop(3); });
  EXPECT_EQ(reactor.run(), 3);
}

TEST(Reactor, AfterEachRunsAfterEveryWakeUp) {
  Reactor reactor;
  const Pipe pipe;
  std::vector<std::string> seen;
  auto timer_at = kNone;
  reactor.watch([&] { return pipe.read_end.get(); },
                [&] {
                  seen.emplace_back("readable");
                  pipe.drain();
                  timer_at = 0ns;
                });
  reactor.on_timer([&] { return timer_at; }, [&] { seen.emplace_back("timer"); });
  reactor.after_each([&] {
    seen.emplace_back("after");
    if (seen.size() == 6) reactor.stop(0);
  });
  pipe.put();
  EXPECT_EQ(reactor.run(), 0);
  EXPECT_EQ(seen,
            (std::vector<std::string>{"readable", "after", "timer", "after", "timer", "after"}));
}

volatile std::sig_atomic_t interrupted = 0;

TEST(Reactor, InterruptedWaitIsAWakeUpToo) {
  struct sigaction action {};
  action.sa_handler = [](int) { interrupted = 1; };
  struct sigaction previous {};
  ASSERT_EQ(sigaction(SIGUSR1, &action, &previous), 0);  // poll ends, never restarted
  sigset_t usr1;
  sigemptyset(&usr1);
  sigaddset(&usr1, SIGUSR1);
  ASSERT_EQ(pthread_sigmask(SIG_UNBLOCK, &usr1, nullptr), 0);

  Reactor reactor;  // nothing to watch: only the signal can wake it
  int after = 0;
  reactor.after_each([&] {
    ++after;
    if (interrupted != 0) reactor.stop(5);
  });
  std::atomic<bool> done = false;
  const pthread_t waiting = pthread_self();
  std::thread interrupter([&] {
    while (!done) {
      (void)pthread_kill(waiting, SIGUSR1);
      std::this_thread::sleep_for(1ms);
    }
  });
  const int code = reactor.run();
  done = true;
  interrupter.join();
  ASSERT_EQ(sigaction(SIGUSR1, &previous, nullptr), 0);
  EXPECT_EQ(code, 5);
  EXPECT_GE(after, 1);
}

TEST(Reactor, StopEndsTheWakeUpAtOnce) {
  Reactor reactor;
  const Pipe first;
  const Pipe second;
  int calls = 0;
  bool after = false;
  for (const Pipe* pipe : {&first, &second}) {
    reactor.watch([pipe] { return pipe->read_end.get(); },
                  [&, pipe] {
                    ++calls;
                    pipe->drain();
                    reactor.stop(40 + calls);
                  });
  }
  reactor.after_each([&] { after = true; });
  first.put();
  second.put();
  EXPECT_EQ(reactor.run(), 41);
  EXPECT_EQ(calls, 1);  // the other readable source waits for the next run()
  EXPECT_FALSE(after);
}

TEST(Reactor, SignalIsDeliveredToItsCallback) {
  Reactor reactor;
  int got = 0;
  reactor.on_signals({SIGUSR2, SIGWINCH}, [&](int signo) {
    got = signo;
    reactor.stop(signo);
  });
  ASSERT_EQ(raise(SIGUSR2), 0);  // blocked now: pending until the signalfd reads it
  EXPECT_EQ(reactor.run(), SIGUSR2);
  EXPECT_EQ(got, SIGUSR2);
}

// Registrations from a callback may grow the reactor's lists while that callback runs: the
// callback must stay intact. A moved or destroyed one shows under the sanitizers, and may show
// here in what it captured.
TEST(Reactor, ASignalCallbackThatAddsSignalsRunsOnIntact) {
  Reactor reactor;
  bool intact = false;
  // Two references: small enough for std::function to hold it in place, where a growing
  // list would move it.
  reactor.on_signals({SIGUSR1}, [&reactor, &intact](int) {
    reactor.on_signals({SIGUSR2}, [&reactor](int signo) { reactor.stop(signo); });
    reactor.on_signals({SIGWINCH}, [](int) {});
    intact = true;
    ASSERT_EQ(raise(SIGUSR2), 0);
  });
  ASSERT_EQ(raise(SIGUSR1), 0);
  EXPECT_EQ(reactor.run(), SIGUSR2);
  EXPECT_TRUE(intact);
}

TEST(Reactor, ATimerCallbackThatReplacesTheTimerRunsOnIntact) {
  Reactor reactor;
  std::string seen;
  const std::string captured(64, 't');
  auto first_at = 0ns;
  reactor.on_timer([&first_at] { return first_at; },
                   [&reactor, &seen, captured] {
                     reactor.on_timer([] { return 0ns; }, [&reactor] { reactor.stop(3); });
                     seen = captured;
                   });
  EXPECT_EQ(reactor.run(), 3);
  EXPECT_EQ(seen, captured);
}

TEST(Reactor, ANextWakeUpThatReplacesTheTimerRunsOnIntact) {
  Reactor reactor;
  std::string seen;
  const std::string captured(64, 'n');
  reactor.on_timer(
      [&reactor, &seen, captured] {
        reactor.on_timer([] { return 0ns; }, [&reactor] { reactor.stop(4); });
        seen = captured;
        return 0ns;  // due at once: the replacement's callback fires
      },
      [] {});
  EXPECT_EQ(reactor.run(), 4);
  EXPECT_EQ(seen, captured);
}

TEST(Reactor, AfterEachCallbacksAddedByOneRunInTheSameWakeUp) {
  Reactor reactor;
  int added_calls = 0;
  int wakeups = 0;
  auto timer_at = 0ns;
  reactor.on_timer([&timer_at] { return timer_at; }, [] {});
  reactor.after_each([&] { ++wakeups; });
  reactor.after_each([&reactor, &added_calls, &wakeups] {
    if (wakeups == 1) {
      for (int i = 0; i < 8; ++i) reactor.after_each([&added_calls] { ++added_calls; });
    }
    if (wakeups == 2) reactor.stop(0);
  });
  EXPECT_EQ(reactor.run(), 0);
  // In the wake-up that added them, after the others; the second stopped before them.
  EXPECT_EQ(added_calls, 8);
}

TEST(Reactor, ASourceThatKeepsGivingAClosedDescriptorIsNamedNotPolledForEver) {
  Reactor reactor;
  int stale = -1;
  {
    const Pipe pipe;
    stale = pipe.read_end.get();
  }  // closed here: the source below still gives its number
  reactor.watch([stale] { return stale; }, [] {});
  // A reactor that takes the closed descriptor for a wake-up returns here, not never.
  reactor.after_each([&reactor, wakeups = 0]() mutable {
    if (++wakeups == 3) reactor.stop(99);
  });
  try {
    (void)reactor.run();
    FAIL() << "run() returned";
  } catch (const std::logic_error& e) {
    EXPECT_NE(std::string(e.what()).find("descriptor " + std::to_string(stale)), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace abcd::util
