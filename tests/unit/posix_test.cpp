#include "abcd/util/posix.hpp"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <pthread.h>
#include <unistd.h>

#include <array>
#include <csignal>
#include <string>
#include <system_error>
#include <utility>

namespace abcd::util {
namespace {

bool is_open(int fd) {
  return fcntl(fd, F_GETFD) != -1;
}

int open_null() {
  return open("/dev/null", O_RDONLY | O_CLOEXEC);
}

TEST(Fd, DefaultHoldsNone) {
  const Fd none;
  EXPECT_FALSE(none.valid());
  EXPECT_EQ(none.get(), -1);
}

TEST(Fd, FailedCallThrowsNamingIt) {
  try {
    const Fd fd(open("/nonexistent/abcd", O_RDONLY), "open");
    FAIL() << "no exception";
  } catch (const std::system_error& e) {
    EXPECT_EQ(e.code().value(), ENOENT);
    EXPECT_NE(std::string(e.what()).find("open"), std::string::npos);
  }
}

TEST(Fd, MoveHandsTheDescriptorOver) {
  Fd a(open_null(), "open");
  const int number = a.get();
  Fd b(std::move(a));
  // NOLINTNEXTLINE(bugprone-use-after-move,clang-analyzer-cplusplus.Move): the point
  EXPECT_FALSE(a.valid());
  EXPECT_EQ(b.get(), number);
  EXPECT_TRUE(is_open(number));
}

TEST(Fd, MoveAssignmentClosesTheOldOne) {
  Fd a(open_null(), "open");
  Fd b(open_null(), "open");
  const int old = a.get();
  const int kept = b.get();
  a = std::move(b);
  EXPECT_EQ(a.get(), kept);
  EXPECT_FALSE(is_open(old));
  EXPECT_TRUE(is_open(kept));
}

TEST(Fd, ReleaseGivesUpWithoutClosing) {
  Fd a(open_null(), "open");
  const int number = a.release();
  EXPECT_FALSE(a.valid());
  EXPECT_TRUE(is_open(number));
  (void)close(number);
}

TEST(Fd, ResetClosesAndTakesTheNewOne) {
  Fd a(open_null(), "open");
  const int old = a.get();
  const int fresh = open_null();
  a.reset(fresh);
  EXPECT_EQ(a.get(), fresh);
  EXPECT_FALSE(is_open(old));
  a.reset();
  EXPECT_FALSE(a.valid());
  EXPECT_FALSE(is_open(fresh));
}

TEST(Fd, DestructorCloses) {
  int number = -1;
  {
    const Fd a(open_null(), "open");
    number = a.get();
  }
  EXPECT_FALSE(is_open(number));
}

TEST(BlockSignals, BlocksThemOnTopOfThoseBlockedAndGivesTheirSet) {
  sigset_t before;
  ASSERT_EQ(pthread_sigmask(SIG_BLOCK, nullptr, &before), 0);
  sigset_t usr2;
  sigemptyset(&usr2);
  sigaddset(&usr2, SIGUSR2);
  ASSERT_EQ(pthread_sigmask(SIG_BLOCK, &usr2, nullptr), 0);

  const std::array signals{SIGWINCH, SIGURG};
  const sigset_t set = block_signals(signals);
  sigset_t now;
  ASSERT_EQ(pthread_sigmask(SIG_BLOCK, nullptr, &now), 0);
  ASSERT_EQ(pthread_sigmask(SIG_SETMASK, &before, nullptr), 0);
  EXPECT_EQ(sigismember(&now, SIGWINCH), 1);
  EXPECT_EQ(sigismember(&now, SIGURG), 1);
  EXPECT_EQ(sigismember(&now, SIGUSR2), 1) << "a signal blocked before was unblocked";
  EXPECT_EQ(sigismember(&set, SIGWINCH), 1);
  EXPECT_EQ(sigismember(&set, SIGURG), 1);
  EXPECT_EQ(sigismember(&set, SIGUSR2), 0) << "the set holds only the signals given";
}

}  // namespace
}  // namespace abcd::util
