// The daemon benchmark's baseline: the smallest program that does abcd's job on the bus, in
// plain system calls. It reads its plant's switch frames and answers each switch reached with
// a setpoint that sends the level back the other way, as an on-off controller would; no
// timing, no learning, no cyclic frames. A process of its own, started like abcd, so that it
// pays what abcd pays for being one.
//
//   abcd_plain_controller INTERFACE NODE_ID [SCHED_FIFO_PRIORITY]
#include <linux/can.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstdlib>

#include "abcd/can/layout.hpp"
#include "plain_can.hpp"

namespace {

using abcd::protocol::kRpdo2Base;  // the pump setpoint, as abcd sends it
using abcd::protocol::kTpdo1Base;  // the switches, as abcd's CiA 401 modules send them
constexpr std::uint8_t kBothWet = 0x03;
constexpr std::uint8_t kBothDry = 0x00;

// Answers the switch frames on `fd` until a receive fails: returns that failure's exit code.
int answer_switches(int fd, canid_t node) {
  can_frame in{};
  can_frame out{};
  out.can_id = kRpdo2Base + node;
  out.len = 8;
  std::uint8_t answered = 0xFF;  // the switch state last answered
  for (;;) {
    const ssize_t n = read(fd, &in, sizeof in);
    if (n < 0 && (errno == EAGAIN || errno == EINTR)) continue;  // the receive timeout
    if (n < 0) {
      std::perror("read");
      return 1;
    }
    if (n != sizeof in || in.len < 1) continue;
    // In the band (or a switch state that cannot be), or a repetition: nothing to answer.
    const std::uint8_t state = in.data[0] & 0x03U;
    const bool at_a_switch = state == kBothWet || state == kBothDry;
    if (!at_a_switch) answered = 0xFF;
    if (!at_a_switch || state == answered) continue;
    answered = state;
    const unsigned raw = state == kBothWet ? 200 : 800;  // in the setpoint's 0.001 units
    out.data[0] = static_cast<std::uint8_t>(raw & 0xFFU);
    out.data[1] = static_cast<std::uint8_t>(raw >> 8U);
    (void)write(fd, &out, sizeof out);
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    (void)std::fprintf(stderr, "usage: %s INTERFACE NODE_ID [SCHED_FIFO_PRIORITY]\n", argv[0]);
    return 64;
  }
  // Not left running when the benchmark ends early (the parent may be gone already).
  const pid_t parent = getppid();
  (void)prctl(PR_SET_PDEATHSIG, SIGKILL);
  if (getppid() != parent) return 0;
  const unsigned long node = std::strtoul(argv[2], nullptr, 10);
  if (node < 1 || node > 127) {
    (void)std::fprintf(stderr, "node-ID %s is not 1 to 127\n", argv[2]);
    return 64;
  }
  const int priority = argc > 3 ? std::atoi(argv[3]) : 0;
  // As abcd does: a refused priority or lock is said and the program goes on without it.
  if (priority > 0) {
    sched_param param{};
    param.sched_priority = priority;
    if (sched_setscheduler(0, SCHED_FIFO, &param) != 0) std::perror("SCHED_FIFO");
    if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) std::perror("mlockall");
  }
  const auto id = static_cast<canid_t>(node);
  return answer_switches(abcd::bench::plain_socket(argv[1], kTpdo1Base + id), id);
}
