#include "abcd/daemon/state_store.hpp"

#include <exception>
#include <utility>

namespace abcd::daemon {

FileStateStore::FileStateStore(std::string path)
    : FileStateStore(std::move(path), write_state_file) {}

FileStateStore::FileStateStore(std::string path, WriteFile write_file)
    : path_(std::move(path)),
      write_file_(std::move(write_file)),
      lock_(path_),
      writer_([this](const std::stop_token& stop) { write_queued(stop); }) {}

// The writer's stop is requested and it is joined by writer_'s own destructor, after the
// snapshot it may still have queued is written.
FileStateStore::~FileStateStore() = default;

StateRead FileStateStore::read() {
  if (lock_.other_holder()) {
    StateRead none;
    none.missing = true;
    return none;
  }
  return read_state_file(path_);
}

std::string FileStateStore::set_aside(std::int64_t now_unix) {
  if (lock_.other_holder()) return {};
  return daemon::set_aside(path_, now_unix);
}

void FileStateStore::submit(StateFile state) {
  if (lock_.other_holder()) return;
  {
    const std::scoped_lock lock(mutex_);
    pending_ = std::move(state);
  }
  queued_.notify_one();
}

std::vector<WriteOutcome> FileStateStore::take_outcomes() {
  std::vector<WriteOutcome> taken;
  const std::scoped_lock lock(mutex_);
  taken.swap(outcomes_);
  return taken;
}

bool FileStateStore::drain(std::chrono::milliseconds timeout) {
  std::unique_lock lock(mutex_);
  return idle_.wait_for(lock, timeout, [this] { return !pending_ && !writing_; });
}

void FileStateStore::write_queued(const std::stop_token& stop) {
  std::unique_lock lock(mutex_);
  for (;;) {
    // True with a snapshot queued even once the stop is requested: that one is written first.
    if (!queued_.wait(lock, stop, [this] { return pending_.has_value(); })) return;
    const StateFile state = std::move(*pending_);
    pending_.reset();
    writing_ = true;
    lock.unlock();
    WriteOutcome outcome = write_one(state);
    lock.lock();
    writing_ = false;
    outcomes_.push_back(std::move(outcome));
    idle_.notify_all();
  }
}

WriteOutcome FileStateStore::write_one(const StateFile& state) const {
  WriteOutcome outcome;
  outcome.written_at = state.written_at;
  try {
    write_file_(path_, serialize_state(state));
  } catch (const std::exception& e) {
    // std::system_error naming the step; anything else (memory) would end the process from
    // this thread, so it is reported the same way.
    outcome.error = e.what();
  }
  return outcome;
}

}  // namespace abcd::daemon
