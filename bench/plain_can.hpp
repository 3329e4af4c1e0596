// The benchmarks' baseline side: a raw CAN socket set up with nothing but system calls, as
// a minimal plain-C program would, to compare abcd's layers against.
#pragma once

#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <sys/socket.h>
#include <sys/time.h>

#include <cstdlib>

namespace abcd::bench {

// Ends a benchmark that cannot go on. Other threads may still run, but none of them touches
// the static state that exit() tears down.
[[noreturn]] inline void give_up(int code) {
  std::exit(code);  // NOLINT(concurrency-mt-unsafe): see above
}

// A blocking socket on `interface` that receives only `accept` (11-bit), with a 100 ms
// receive timeout so that a loop around read() can notice when to stop. Exits on failure.
inline int plain_socket(const char* interface, canid_t accept) {
  const int fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
  if (fd < 0) give_up(2);
  can_filter filter{accept, CAN_SFF_MASK};
  setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, &filter, sizeof filter);
  timeval timeout{0, 100000};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof timeout);
  sockaddr_can address{};
  address.can_family = AF_CAN;
  address.can_ifindex = static_cast<int>(if_nametoindex(interface));
  if (bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof address) < 0) give_up(2);
  return fd;
}

}  // namespace abcd::bench
