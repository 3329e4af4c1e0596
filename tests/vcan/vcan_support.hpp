// Shared by the vcan suites: the interfaces tests/vm/abcd-vm brought up, and small helpers.
#pragma once

#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "../files.hpp"
#include "../spawn.hpp"
#include "abcd/can/socket.hpp"

namespace abcd::testing {

// The scenarios of config/scenarios/ that the suites run abcd-plant on.
inline const std::string kFastTank = ABCD_SOURCE_DIR "/config/scenarios/fast-tank.yaml";
inline const std::string kSteadyTank = ABCD_SOURCE_DIR "/config/scenarios/fast-tank-steady.yaml";

// The vcan interfaces, from ABCD_VCAN_INTERFACES. Without them the test fails, unless the
// person running it asked to skip with ABCD_SKIP_VCAN=1.
class VcanTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const char* names = std::getenv("ABCD_VCAN_INTERFACES");
    if (names != nullptr) {
      std::istringstream in(names);
      for (std::string name; in >> name;) interfaces_.push_back(name);
    }
    if (interfaces_.size() < 2) {
      const char* skip = std::getenv("ABCD_SKIP_VCAN");
      if (skip != nullptr && std::string(skip) == "1") GTEST_SKIP() << "skipped: ABCD_SKIP_VCAN=1";
      FAIL() << "no vcan interfaces: run through tests/vm/abcd-vm (ctest -L vcan does), or set "
                "ABCD_SKIP_VCAN=1 to skip on purpose";
    }
  }
  [[nodiscard]] const std::string& bus(std::size_t i = 0) const { return interfaces_.at(i); }

  std::vector<std::string> interfaces_;
};

// A vcan test with a directory of its own, empty at the start, under the system's temp dir.
class VcanDirTest : public VcanTest {
 protected:
  void SetUp() override {
    VcanTest::SetUp();
    if (IsSkipped() || HasFailure()) return;
    const auto* test = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = std::filesystem::temp_directory_path() /
           ("abcd-vcan-" + std::string(test->test_suite_name()) + "-" + test->name());
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  // Writes `text` to `name` in the directory; its path.
  std::string write(const std::string& name, const std::string& text) {
    const auto path = dir_ / name;
    std::ofstream(path) << text;
    return path.string();
  }
  [[nodiscard]] std::string path(const std::string& name) const { return (dir_ / name).string(); }

  std::filesystem::path dir_;
};

// Runs a shell command and expects it to succeed.
inline void shell(const std::string& command) {
  const int status = std::system(command.c_str());
  ASSERT_EQ(status, 0) << command;
}

// Waits up to `timeout` for the next received frame or error (skips kNoFrame).
inline can::ReceiveResult receive_within(can::CanSocket& socket,
                                         std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    auto result = socket.receive();
    if (result.status != can::ReceiveStatus::kNoFrame) return result;
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) return result;
    pollfd p{socket.fd(), POLLIN, 0};
    (void)poll(&p, 1, static_cast<int>(left.count()));
  }
}

// Discards what the socket has queued: the frames of a daemon already stopped.
inline void drain(can::CanSocket& socket) {
  while (socket.receive().status == can::ReceiveStatus::kReceived) {
  }
}

// A child process, killed with SIGINT and reaped on destruction.
class Child {
 public:
  Child(std::vector<std::string> args, const std::string& stdout_path = {}) {
    std::vector<Stream> streams;
    if (!stdout_path.empty()) streams.push_back(file_stream(STDOUT_FILENO, stdout_path));
    pid_ = spawn(std::move(args), streams);
  }
  ~Child() { (void)stop(); }
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;
  [[nodiscard]] bool running() const { return pid_ > 0; }
  [[nodiscard]] pid_t pid() const { return pid_; }
  // Waits for the child to exit by itself; its exit status.
  int wait() {
    int status = 0;
    if (pid_ <= 0 || waitpid(pid_, &status, 0) != pid_) return -1;
    pid_ = -1;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  // Sends `signal` and reaps the child: its exit status (-1 when it did not exit normally).
  int stop(int signal = SIGINT) {
    if (pid_ <= 0) return -1;
    kill(pid_, signal);
    return wait();
  }

 private:
  pid_t pid_ = -1;
};

}  // namespace abcd::testing
