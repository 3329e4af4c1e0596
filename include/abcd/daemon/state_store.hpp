// Where the daemon keeps its StateFile. One fsync on an SD card or eMMC can take seconds while
// the I/O module's RPDO deadline is 500 ms, so the control thread only hands a snapshot over;
// a writer thread of the store's own does the disk I/O (docs/daemon.md, "State file").
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <optional>
#include <stop_token>
#include <string>
#include <thread>
#include <vector>

#include "abcd/daemon/state_file.hpp"

namespace abcd::daemon {

struct WriteOutcome {
  std::int64_t written_at = 0;  // the snapshot's StateFile::written_at
  std::string error;            // empty: written; else what failed (the system_error text)
};

class StateStore {
 public:
  virtual ~StateStore() = default;

  [[nodiscard]] virtual const std::string& path() const = 0;
  // Another process holds the file's lock (its pid, 0 if unreadable): this store then
  // neither reads nor writes (read() says missing, submit() drops the snapshot).
  [[nodiscard]] virtual std::optional<long> other_holder() const = 0;
  [[nodiscard]] virtual StateRead read() = 0;
  // Renames the file aside for diagnosis (set_aside()); the new name, or empty.
  [[nodiscard]] virtual std::string set_aside(std::int64_t now_unix) = 0;
  // Hands a snapshot to be written and returns at once, never waiting for the disk. A
  // snapshot whose write has not begun yet is replaced by a newer one.
  virtual void submit(StateFile state) = 0;
  // What the writes that ended since the last call gave, oldest first.
  [[nodiscard]] virtual std::vector<WriteOutcome> take_outcomes() = 0;
  // Waits until every submitted snapshot is written (or failed), at most `timeout`;
  // false when the time ran out.
  [[nodiscard]] virtual bool drain(std::chrono::milliseconds timeout) = 0;
};

// The state file on disk with its one-writer lock (StateLock) and a writer thread.
// Destruction finishes the write in progress and the one queued, then joins.
class FileStateStore final : public StateStore {
 public:
  // How a serialized snapshot reaches the disk: write_state_file(), or a test's stand-in.
  using WriteFile = std::function<void(const std::string& path, const std::string& text)>;

  explicit FileStateStore(std::string path);
  FileStateStore(std::string path, WriteFile write_file);
  ~FileStateStore() override;
  FileStateStore(const FileStateStore&) = delete;
  FileStateStore& operator=(const FileStateStore&) = delete;

  [[nodiscard]] const std::string& path() const override { return path_; }
  [[nodiscard]] std::optional<long> other_holder() const override { return lock_.other_holder(); }
  [[nodiscard]] StateRead read() override;
  [[nodiscard]] std::string set_aside(std::int64_t now_unix) override;
  void submit(StateFile state) override;
  [[nodiscard]] std::vector<WriteOutcome> take_outcomes() override;
  [[nodiscard]] bool drain(std::chrono::milliseconds timeout) override;

 private:
  void write_queued(const std::stop_token& stop);
  [[nodiscard]] WriteOutcome write_one(const StateFile& state) const;

  std::string path_;
  WriteFile write_file_;
  StateLock lock_;

  std::mutex mutex_;
  std::condition_variable_any queued_;  // a snapshot waits, or the store is ending
  std::condition_variable idle_;        // nothing queued and nothing being written
  std::optional<StateFile> pending_;
  bool writing_ = false;
  std::vector<WriteOutcome> outcomes_;

  // Last: started after, and joined before, everything it uses.
  std::jthread writer_;
};

}  // namespace abcd::daemon
