#include "abcd/can/socket.hpp"

#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <sys/uio.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <system_error>
#include <utility>

namespace abcd::can {
namespace {

[[noreturn]] void fail(const std::string& what, int error_number) {
  throw CanError(what + ": " + std::generic_category().message(error_number), error_number);
}

bool interface_gone(int error_number) {
  return error_number == ENETDOWN || error_number == ENODEV || error_number == ENXIO;
}

void set_option(int fd, int level, int name, const void* value, socklen_t size,
                const std::string& what) {
  if (setsockopt(fd, level, name, value, size) < 0) fail(what, errno);
}

}  // namespace

CanError::CanError(const std::string& what, int error_number)
    : std::runtime_error(what), error_number_(error_number) {}

CanSocket::CanSocket(std::string interface, SocketOptions options)
    : interface_(std::move(interface)), options_(std::move(options)) {
  if (interface_.empty() || interface_.size() >= IFNAMSIZ) {
    throw CanError("CAN interface name '" + interface_ + "' is empty or too long", EINVAL);
  }
  fd_ = open_and_bind();
}

util::Fd CanSocket::open_and_bind() {
  const std::string where = "CAN interface " + interface_;
  const unsigned index = if_nametoindex(interface_.c_str());
  if (index == 0) fail(where, errno);
  // Blocking at the descriptor; receive() and send() pass MSG_DONTWAIT, receive_wait()
  // blocks with SO_RCVTIMEO.
  util::Fd socket_fd(socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW));
  if (!socket_fd.valid()) fail(where + ": socket(PF_CAN)", errno);
  const int fd = socket_fd.get();
  const int on = 1;
  if (options_.fd) {
    set_option(fd, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &on, sizeof on, where + ": CAN FD");
  }
  if (!options_.filters.empty() && options_.filters.size() <= kMaxKernelFilters) {
    std::vector<can_filter> filters;
    for (const Filter& f : options_.filters) {
      can_filter k{};
      const canid_t id_mask = f.extended ? CAN_EFF_MASK : CAN_SFF_MASK;
      k.can_id =
          (f.id & id_mask) | (f.extended ? CAN_EFF_FLAG : 0U) | (f.remote ? CAN_RTR_FLAG : 0U);
      k.can_mask = (f.mask != 0 ? f.mask & id_mask : id_mask) | CAN_EFF_FLAG | CAN_RTR_FLAG;
      filters.push_back(k);
    }
    set_option(fd, SOL_CAN_RAW, CAN_RAW_FILTER, filters.data(),
               static_cast<socklen_t>(filters.size() * sizeof(can_filter)), where + ": filters");
  }
  const can_err_mask_t errors =
      options_.error_frames ? (CAN_ERR_BUSOFF | CAN_ERR_CRTL | CAN_ERR_RESTARTED) : 0;
  set_option(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &errors, sizeof errors, where + ": error filter");
  set_option(fd, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on, where + ": timestamps");
  set_option(fd, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on, where + ": drop counter");
  if (options_.receive_buffer_bytes > 0) {
    set_option(fd, SOL_SOCKET, SO_RCVBUF, &options_.receive_buffer_bytes,
               sizeof options_.receive_buffer_bytes, where + ": receive buffer");
  }
  sockaddr_can address{};
  address.can_family = AF_CAN;
  address.can_ifindex = static_cast<int>(index);
  if (bind(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address) < 0) {
    fail(where + ": bind", errno);
  }
  receive_timeout_ = std::chrono::milliseconds(0);
  return socket_fd;
}

bool CanSocket::reopen() {
  try {
    fd_ = open_and_bind();
    // The kernel reports a socket's count only once it is non-zero: the old one must not
    // stand for the new socket's.
    drops_ = 0;
    return true;
  } catch (const CanError& e) {
    if (e.error_number() != ENODEV && e.error_number() != ENXIO) throw;
    fd_.reset();
    return false;
  }
}

ReceiveResult CanSocket::receive() {
  return receive_with(MSG_DONTWAIT);
}

ReceiveResult CanSocket::receive_wait(std::chrono::milliseconds timeout) {
  if (fd_.valid() && timeout != receive_timeout_) {
    const auto us = std::chrono::duration_cast<std::chrono::microseconds>(timeout).count();
    timeval tv{static_cast<time_t>(us / 1'000'000), static_cast<suseconds_t>(us % 1'000'000)};
    if (tv.tv_sec == 0 && tv.tv_usec == 0) tv.tv_usec = 1;  // 0 would mean "forever"
    set_option(fd_.get(), SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv,
               "CAN interface " + interface_ + ": receive timeout");
    receive_timeout_ = timeout;
  }
  return receive_with(0);
}

ReceiveResult CanSocket::receive_with(int flags) {
  ReceiveResult result;
  if (!fd_.valid()) {
    result.status = ReceiveStatus::kInterfaceDown;
    return result;
  }
  canfd_frame raw{};
  iovec io{&raw, sizeof raw};
  alignas(cmsghdr) char control[CMSG_SPACE(sizeof(timespec)) + CMSG_SPACE(sizeof(std::uint32_t))];
  msghdr message{};
  message.msg_iov = &io;
  message.msg_iovlen = 1;
  message.msg_control = control;
  message.msg_controllen = sizeof control;
  const ssize_t n = recvmsg(fd_.get(), &message, flags);
  if (n < 0) {
    const int error_number = errno;
    if (error_number == EAGAIN || error_number == EWOULDBLOCK || error_number == EINTR) {
      return result;
    }
    if (interface_gone(error_number)) {
      result.status = ReceiveStatus::kInterfaceDown;
      return result;
    }
    fail("CAN interface " + interface_ + ": receive", error_number);
  }
  if (n != static_cast<ssize_t>(CAN_MTU) && n != static_cast<ssize_t>(CANFD_MTU)) {
    return result;  // not a frame the kernel would deliver on CAN_RAW: ignore it
  }
  Received& r = result.received;
  for (cmsghdr* c = CMSG_FIRSTHDR(&message); c != nullptr; c = CMSG_NXTHDR(&message, c)) {
    if (c->cmsg_level != SOL_SOCKET) continue;
    if (c->cmsg_type == SCM_TIMESTAMPNS) {
      timespec ts{};
      std::memcpy(&ts, CMSG_DATA(c), sizeof ts);
      r.timestamp = std::chrono::seconds(ts.tv_sec) + std::chrono::nanoseconds(ts.tv_nsec);
    } else if (c->cmsg_type == SO_RXQ_OVFL) {
      std::memcpy(&drops_, CMSG_DATA(c), sizeof drops_);
    }
  }
  r.drops = drops_;
  const canid_t id = raw.can_id;
  if ((id & CAN_ERR_FLAG) != 0) {
    r.is_error = true;
    r.error.raw_class = id & CAN_ERR_MASK;
    r.error.bus_off = (id & CAN_ERR_BUSOFF) != 0;
    r.error.restarted = (id & CAN_ERR_RESTARTED) != 0;
    if ((id & CAN_ERR_CRTL) != 0) {
      const std::uint8_t status = raw.data[1];
      r.error.error_passive = (status & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)) != 0;
      r.error.error_warning = (status & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING)) != 0;
    }
  } else {
    Frame& f = r.frame;
    f.extended = (id & CAN_EFF_FLAG) != 0;
    f.remote = (id & CAN_RTR_FLAG) != 0;
    f.id = f.extended ? id & CAN_EFF_MASK : id & CAN_SFF_MASK;
    f.fd = n == static_cast<ssize_t>(CANFD_MTU);
    f.length = std::min<std::uint8_t>(raw.len, f.fd ? CANFD_MAX_DLEN : CAN_MAX_DLEN);
    std::copy_n(raw.data, f.length, f.data.begin());
  }
  result.status = ReceiveStatus::kReceived;
  return result;
}

SendStatus CanSocket::send(const Frame& frame) {
  if (!fd_.valid()) return SendStatus::kInterfaceDown;
  if (frame.fd && !options_.fd) {
    throw CanError("CAN interface " + interface_ + ": CAN FD frame on a classic socket", EINVAL);
  }
  const std::size_t max_length = frame.fd ? CANFD_MAX_DLEN : CAN_MAX_DLEN;
  if (frame.length > max_length) {
    throw CanError("CAN interface " + interface_ + ": frame length " +
                       std::to_string(frame.length) + " exceeds " + std::to_string(max_length),
                   EINVAL);
  }
  canfd_frame raw{};
  raw.can_id = frame.extended ? (frame.id & CAN_EFF_MASK) | CAN_EFF_FLAG : frame.id & CAN_SFF_MASK;
  if (frame.remote) raw.can_id |= CAN_RTR_FLAG;
  raw.len = frame.length;
  std::copy_n(frame.data.begin(), frame.length, raw.data);
  const std::size_t size = frame.fd ? CANFD_MTU : CAN_MTU;
  const ssize_t n = ::send(fd_.get(), &raw, size, MSG_DONTWAIT);
  if (n == static_cast<ssize_t>(size)) return SendStatus::kSent;
  const int error_number = n < 0 ? errno : EIO;
  if (error_number == ENOBUFS || error_number == EAGAIN || error_number == EINTR) {
    return SendStatus::kQueueFull;
  }
  if (interface_gone(error_number)) return SendStatus::kInterfaceDown;
  fail("CAN interface " + interface_ + ": send", error_number);
}

}  // namespace abcd::can
