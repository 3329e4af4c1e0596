#include "abcd/util/posix.hpp"

#include <unistd.h>

#include <system_error>

namespace abcd::util {

void throw_system_error(const char* what, int error) {
  throw std::system_error(error, std::generic_category(), what);
}

Fd::Fd(int fd, const char* what) : fd_(fd) {
  if (fd_ < 0) throw_system_error(what);
}

Fd::~Fd() {
  reset();
}

Fd& Fd::operator=(Fd&& other) noexcept {
  if (this != &other) reset(other.release());
  return *this;
}

int Fd::release() noexcept {
  const int fd = fd_;
  fd_ = -1;
  return fd;
}

void Fd::reset(int fd) noexcept {
  const int old = fd_;
  fd_ = fd < 0 ? -1 : fd;
  if (old >= 0 && old != fd_) (void)close(old);  // nothing useful to do about a failing close
}

}  // namespace abcd::util
