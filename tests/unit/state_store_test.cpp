#include "abcd/daemon/state_store.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "../files.hpp"

namespace abcd::daemon {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

StateFile snapshot(std::int64_t written_at) {
  StateFile s;
  s.written_at = written_at;
  LoopState e;
  e.fingerprint = "0123456789abcdef";
  e.model.mu_star = 7.5;
  e.model.delta_star = 2.0;
  e.model.time_constant = 54.0;
  e.learned_at = written_at - 60;
  e.phase = "constant";
  s.loops.emplace("tank", e);
  return s;
}

// A disk whose writes wait until the test opens the gate: a slow fsync, deterministically.
class GatedDisk {
 public:
  FileStateStore::WriteFile write_file() {
    return [this](const std::string& path, const std::string& text) {
      std::unique_lock lock(mutex_);
      ++begun_;
      changed_.notify_all();
      changed_.wait(lock, [this] { return open_; });
      write_state_file(path, text);
    };
  }
  void open() {
    const std::scoped_lock lock(mutex_);
    open_ = true;
    changed_.notify_all();
  }
  // Waits until `count` writes have begun; false after 10 s (a hung writer, not a timing).
  [[nodiscard]] bool wait_begun(int count) {
    std::unique_lock lock(mutex_);
    return changed_.wait_for(lock, 10s, [&] { return begun_ >= count; });
  }
  [[nodiscard]] int begun() {
    const std::scoped_lock lock(mutex_);
    return begun_;
  }

 private:
  std::mutex mutex_;
  std::condition_variable changed_;
  bool open_ = false;
  int begun_ = 0;
};

class StateStoreTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = abcd::testing::fresh_test_directory("abcd-store-test"); }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  [[nodiscard]] std::string path() const { return (dir_ / "state.yaml").string(); }

  fs::path dir_;
};

std::vector<std::int64_t> written(const std::vector<WriteOutcome>& outcomes) {
  std::vector<std::int64_t> instants;
  for (const auto& o : outcomes) {
    EXPECT_EQ(o.error, "") << "at " << o.written_at;
    instants.push_back(o.written_at);
  }
  return instants;
}

TEST_F(StateStoreTest, ASubmittedSnapshotLandsAndParsesBack) {
  FileStateStore store(path());
  EXPECT_EQ(store.path(), path());
  EXPECT_FALSE(store.other_holder());
  EXPECT_TRUE(store.read().missing);
  store.submit(snapshot(1000));
  ASSERT_TRUE(store.drain(10s));
  EXPECT_EQ(written(store.take_outcomes()), std::vector<std::int64_t>{1000});
  EXPECT_TRUE(store.take_outcomes().empty());  // each outcome is handed out once
  const StateRead read = store.read();
  ASSERT_TRUE(read.state) << read.problem;
  EXPECT_EQ(read.state->written_at, 1000);
  EXPECT_EQ(read.state->loops.at("tank").model.mu_star, 7.5);
}

TEST_F(StateStoreTest, AFailedWriteIsAnOutcomeWithTheReasonAndTheNextSubmitTriesAgain) {
  const fs::path missing = dir_ / "missing";
  FileStateStore store((missing / "state.yaml").string());
  store.submit(snapshot(1000));
  ASSERT_TRUE(store.drain(10s));
  const auto failed = store.take_outcomes();
  ASSERT_EQ(failed.size(), 1U);
  EXPECT_EQ(failed[0].written_at, 1000);
  EXPECT_NE(failed[0].error.find("state file: open temporary file"), std::string::npos)
      << failed[0].error;
  EXPECT_NE(failed[0].error.find("No such file or directory"), std::string::npos)
      << failed[0].error;

  fs::create_directory(missing);
  store.submit(snapshot(1060));
  ASSERT_TRUE(store.drain(10s));
  EXPECT_EQ(written(store.take_outcomes()), std::vector<std::int64_t>{1060});
  EXPECT_EQ(read_state_file((missing / "state.yaml").string()).state->written_at, 1060);
}

TEST_F(StateStoreTest, SubmitReturnsWhileAWriteIsBlockedAndANewerSnapshotReplacesAQueuedOne) {
  GatedDisk disk;
  FileStateStore store(path(), disk.write_file());
  store.submit(snapshot(1000));
  ASSERT_TRUE(disk.wait_begun(1));
  // The disk holds the first write: the next submits return all the same, and queue.
  store.submit(snapshot(1001));
  store.submit(snapshot(1002));
  EXPECT_EQ(disk.begun(), 1);
  EXPECT_TRUE(store.take_outcomes().empty());
  EXPECT_FALSE(store.drain(20ms));  // the gate is shut: it cannot have finished
  disk.open();
  ASSERT_TRUE(store.drain(10s));
  EXPECT_EQ(written(store.take_outcomes()), (std::vector<std::int64_t>{1000, 1002}));
  EXPECT_EQ(disk.begun(), 2);
  EXPECT_EQ(store.read().state->written_at, 1002);
}

TEST_F(StateStoreTest, DrainWaitsForTheLastSnapshot) {
  GatedDisk disk;
  FileStateStore store(path(), disk.write_file());
  store.submit(snapshot(1000));
  ASSERT_TRUE(disk.wait_begun(1));
  store.submit(snapshot(1001));
  std::jthread opener([&] {
    // Opened from another thread, as a rule while drain() waits: it sees both writes through.
    std::this_thread::sleep_for(50ms);
    disk.open();
  });
  ASSERT_TRUE(store.drain(10s));
  EXPECT_EQ(store.read().state->written_at, 1001);
  EXPECT_EQ(written(store.take_outcomes()), (std::vector<std::int64_t>{1000, 1001}));
}

TEST_F(StateStoreTest, DestructionFinishesTheQueuedWriteFirst) {
  {
    GatedDisk disk;
    FileStateStore store(path(), disk.write_file());
    store.submit(snapshot(1000));
    ASSERT_TRUE(disk.wait_begun(1));
    store.submit(snapshot(1001));
    disk.open();
  }
  EXPECT_EQ(read_state_file(path()).state->written_at, 1001);
}

TEST_F(StateStoreTest, ASecondStoreOnTheSameFileNeitherReadsNorWrites) {
  FileStateStore first(path());
  first.submit(snapshot(1000));
  ASSERT_TRUE(first.drain(10s));

  FileStateStore second(path());
  ASSERT_TRUE(second.other_holder().has_value());
  EXPECT_EQ(*second.other_holder(), static_cast<long>(getpid()));
  EXPECT_TRUE(second.read().missing);
  EXPECT_EQ(second.set_aside(2000), "");
  second.submit(snapshot(2000));
  ASSERT_TRUE(second.drain(10s));
  EXPECT_TRUE(second.take_outcomes().empty());
  EXPECT_EQ(read_state_file(path()).state->written_at, 1000);
  EXPECT_TRUE(fs::exists(path()));
}

TEST_F(StateStoreTest, SetAsideRenamesTheFileForDiagnosis) {
  FileStateStore store(path());
  store.submit(snapshot(1000));
  ASSERT_TRUE(store.drain(10s));
  const std::string aside = store.set_aside(1'800'000'000);
  EXPECT_EQ(aside, path() + ".bad-20270115T080000Z");
  EXPECT_TRUE(fs::exists(aside));
  EXPECT_TRUE(store.read().missing);
}

}  // namespace
}  // namespace abcd::daemon
