// A SocketCAN raw socket (RAII), the one place abcd talks to the kernel's CAN stack.
//
// Non-blocking throughout: "no frame yet" and "transmit queue full" are ordinary results,
// not exceptions. An interface that goes down, disappears or is re-created is reported as
// kInterfaceDown, and reopen() binds again by name (a re-created interface has a new index).
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "abcd/can/frame.hpp"
#include "abcd/util/posix.hpp"

namespace abcd::can {

class CanError : public std::runtime_error {
 public:
  CanError(const std::string& what, int error_number);
  [[nodiscard]] int error_number() const { return error_number_; }

 private:
  int error_number_;
};

// Exact-identifier receive filter.
struct Filter {
  std::uint32_t id = 0;
  bool extended = false;
  std::uint32_t mask = 0;  // the identifier's bits compared; 0: all of them
  bool remote = false;     // remote requests of the identifier instead of its data frames
};

// CAN_RAW_FILTER_MAX of linux/can/raw.h (not in every version of the header).
inline constexpr std::size_t kMaxKernelFilters = 512;

struct SocketOptions {
  bool fd = false;  // accept and send CAN FD frames
  // Only these identifiers reach user space; empty: all. More than the kernel takes in one
  // CAN_RAW_FILTER (kMaxKernelFilters): all as well, and the caller sorts.
  std::vector<Filter> filters;
  bool error_frames = true;      // bus-off, controller (error-passive/warning), restarted
  int receive_buffer_bytes = 0;  // SO_RCVBUF; 0 keeps the kernel's default
};

// The controller problems an error frame reports (linux/can/error.h, decoded).
struct BusError {
  bool bus_off = false;
  bool error_passive = false;
  bool error_warning = false;
  bool restarted = false;
  std::uint32_t raw_class = 0;  // the CAN_ERR_* class bits
};

struct Received {
  bool is_error = false;
  Frame frame;                            // for data frames
  BusError error;                         // for error frames
  std::chrono::nanoseconds timestamp{0};  // kernel receive time, CLOCK_REALTIME
  std::uint32_t drops = 0;  // the kernel's cumulative count of frames dropped for this socket
};

enum class ReceiveStatus : std::uint8_t { kReceived, kNoFrame, kInterfaceDown };
enum class SendStatus : std::uint8_t { kSent, kQueueFull, kInterfaceDown };

struct ReceiveResult {
  ReceiveStatus status = ReceiveStatus::kNoFrame;
  Received received;
};

class CanSocket {
 public:
  // Throws CanError naming the interface when it does not exist or cannot be bound.
  CanSocket(std::string interface, SocketOptions options);
  ~CanSocket() = default;
  CanSocket(const CanSocket&) = delete;
  CanSocket& operator=(const CanSocket&) = delete;
  CanSocket(CanSocket&& other) noexcept = default;
  CanSocket& operator=(CanSocket&& other) noexcept = default;

  [[nodiscard]] ReceiveResult receive();
  // Blocks up to `timeout` for one frame (kNoFrame when none came): for tools and tests that
  // wait on one socket; event loops poll fd() and call receive().
  [[nodiscard]] ReceiveResult receive_wait(std::chrono::milliseconds timeout);
  [[nodiscard]] SendStatus send(const Frame& frame);
  // Binds again by name; false while the interface does not exist (no descriptor then).
  // The new descriptor is opened before the old one is closed, so its number differs.
  [[nodiscard]] bool reopen();

  // -1 while reopen() found no interface.
  [[nodiscard]] int fd() const { return fd_.get(); }
  [[nodiscard]] const std::string& interface() const { return interface_; }
  [[nodiscard]] std::uint32_t drops() const { return drops_; }

 private:
  [[nodiscard]] util::Fd open_and_bind();
  [[nodiscard]] ReceiveResult receive_with(int flags);

  std::string interface_;
  SocketOptions options_;
  util::Fd fd_;
  std::uint32_t drops_ = 0;
  std::chrono::milliseconds receive_timeout_{0};  // the SO_RCVTIMEO now set
};

}  // namespace abcd::can
