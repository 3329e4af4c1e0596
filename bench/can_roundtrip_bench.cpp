// Round trip of a frame on one vcan interface: a requester sends, an echo thread answers,
// the requester waits for the answer. Once with a minimal plain-C read()/write() pair on
// blocking raw sockets (the baseline), once with abcd's CanSocket used as an event loop uses
// it (poll, then one non-blocking receive; kernel timestamps and drop counter on),
// interleaved in blocks within the same run.
//
//   can_roundtrip_bench INTERFACE [ROUND_TRIPS]
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

#include "abcd/can/socket.hpp"
#include "plain_can.hpp"

namespace {

using Clock = std::chrono::steady_clock;
constexpr canid_t kRequest = 0x100;
constexpr canid_t kAnswer = 0x101;

using abcd::bench::give_up;
using abcd::bench::plain_socket;

void plain_echo(const char* interface, std::atomic<bool>& stop) {
  const int fd = plain_socket(interface, kRequest);
  can_frame frame{};
  while (!stop) {
    if (read(fd, &frame, sizeof frame) != sizeof frame) continue;
    frame.can_id = kAnswer;
    (void)write(fd, &frame, sizeof frame);
  }
  close(fd);
}

std::vector<double> plain_round_trips(const char* interface, int count) {
  const int fd = plain_socket(interface, kAnswer);
  std::vector<double> times;
  can_frame frame{};
  frame.can_id = kRequest;
  frame.len = 8;
  for (int i = 0; i < count; ++i) {
    const auto start = Clock::now();
    if (write(fd, &frame, sizeof frame) != sizeof frame) give_up(3);
    can_frame answer{};
    if (read(fd, &answer, sizeof answer) != sizeof answer) give_up(3);
    times.push_back(std::chrono::duration<double, std::micro>(Clock::now() - start).count());
  }
  close(fd);
  return times;
}

// The CAN layer as a requester: send, then a blocking receive (the same two system calls as
// the plain-C requester), or poll and a non-blocking receive (what an event loop does).
std::vector<double> layer_round_trips(const char* interface, int count, bool event_loop) {
  abcd::can::SocketOptions options;
  options.filters = {{kAnswer, false}};
  abcd::can::CanSocket socket(interface, options);
  abcd::can::Frame frame;
  frame.id = kRequest;
  frame.length = 8;
  std::vector<double> times;
  for (int i = 0; i < count; ++i) {
    const auto start = Clock::now();
    if (socket.send(frame) != abcd::can::SendStatus::kSent) give_up(3);
    for (;;) {
      if (event_loop) {
        pollfd p{socket.fd(), POLLIN, 0};
        (void)poll(&p, 1, 1000);
        if (socket.receive().status == abcd::can::ReceiveStatus::kReceived) break;
      } else if (socket.receive_wait(std::chrono::milliseconds(1000)).status ==
                 abcd::can::ReceiveStatus::kReceived) {
        break;
      }
    }
    times.push_back(std::chrono::duration<double, std::micro>(Clock::now() - start).count());
  }
  return times;
}

double percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1))];
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    (void)std::fprintf(stderr, "usage: %s INTERFACE [ROUND_TRIPS]\n", argv[0]);
    return 64;
  }
  const char* interface = argv[1];
  const int total = argc > 2 ? std::atoi(argv[2]) : 20000;
  constexpr int kBlocks = 10;
  std::vector<double> plain;
  std::vector<double> layer;
  std::vector<double> loop;
  // One plain-C echo answers all three requesters, which take turns in blocks.
  std::atomic<bool> stop{false};
  std::thread echo(plain_echo, interface, std::ref(stop));
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  const auto append = [](std::vector<double>& to, const std::vector<double>& from) {
    to.insert(to.end(), from.begin(), from.end());
  };
  for (int block = 0; block < kBlocks; ++block) {
    append(plain, plain_round_trips(interface, total / kBlocks));
    append(layer, layer_round_trips(interface, total / kBlocks, false));
    append(loop, layer_round_trips(interface, total / kBlocks, true));
  }
  stop = true;
  echo.join();
  const auto report = [](const char* name, const std::vector<double>& v) {
    std::printf("%-34s p50 %7.1f us, p99 %7.1f us\n", name, percentile(v, 0.5),
                percentile(v, 0.99));
  };
  std::printf("round trips: %zu each, on %s, against a plain-C read/write echo\n", plain.size(),
              interface);
  report("plain C write + read:", plain);
  report("CAN layer send + receive_wait:", layer);
  report("CAN layer send + poll + receive:", loop);
  std::printf("ratio CAN layer / plain C:         p50 %.3f, p99 %.3f (target: at most 1.20)\n",
              percentile(layer, 0.5) / percentile(plain, 0.5),
              percentile(layer, 0.99) / percentile(plain, 0.99));
  std::printf("ratio event-loop pattern / plain C: p50 %.3f, p99 %.3f (one more system call)\n",
              percentile(loop, 0.5) / percentile(plain, 0.5),
              percentile(loop, 0.99) / percentile(plain, 0.99));
  return 0;
}
