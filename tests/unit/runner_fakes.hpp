// Fakes of the runner's seams that record what happened on each, for tests in simulated time.
#pragma once

#include <algorithm>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "abcd/daemon/runner.hpp"

namespace abcd::daemon::testing {

// What happened on every seam, in order, so that a test can check what came before what.
struct Journal {
  std::vector<std::string> lines;
  [[nodiscard]] std::size_t index_of(const std::string& line) const {
    return static_cast<std::size_t>(std::find(lines.begin(), lines.end(), line) - lines.begin());
  }
  [[nodiscard]] std::size_t count(const std::string& line) const {
    return static_cast<std::size_t>(std::count(lines.begin(), lines.end(), line));
  }
};

class FakeClock final : public Clock {
 public:
  [[nodiscard]] Seconds now() const override { return now_; }
  // Receive timestamps in these tests are the daemon's time in nanoseconds.
  [[nodiscard]] Seconds at(std::chrono::nanoseconds realtime) const override {
    return std::chrono::duration<double>(realtime).count();
  }
  [[nodiscard]] std::int64_t unix_now() const override {
    return 1'780'000'000 + static_cast<std::int64_t>(now_);
  }
  Seconds now_ = 0.0;
};

class FakeBus final : public Bus {
 public:
  explicit FakeBus(Journal& journal, const FakeClock& clock) : journal_(journal), clock_(clock) {}

  void open(const std::string& interface, const can::SocketOptions& options) override {
    if (refuse_open) throw can::CanError("cannot bind " + interface, 19);
    ++opens;
    interface_ = interface;
    filters = options.filters;
    descriptor_ += 1;
    drops_ = 0;  // a new socket's kernel counter starts at 0
  }
  [[nodiscard]] can::ReceiveResult receive() override {
    can::ReceiveResult r;
    if (!up) {
      r.status = can::ReceiveStatus::kInterfaceDown;
      return r;
    }
    if (next_incoming_ == incoming.size()) {
      // Emptied, the storage is kept: steady traffic allocates nothing here either.
      incoming.clear();
      next_incoming_ = 0;
      return r;
    }
    r.status = can::ReceiveStatus::kReceived;
    r.received = incoming[next_incoming_++];
    r.received.drops = drops_;
    ++received;
    return r;
  }
  [[nodiscard]] can::SendStatus send(const can::Frame& frame) override {
    if (!up) return can::SendStatus::kInterfaceDown;
    if (queue_full) return can::SendStatus::kQueueFull;
    ++frames_sent;
    if (on_send) on_send(frame);
    if (!record) return can::SendStatus::kSent;
    sent.push_back({clock_.now(), frame});
    journal_.lines.push_back("send " + std::to_string(frame.id));
    return can::SendStatus::kSent;
  }
  [[nodiscard]] bool reopen() override {
    ++reopens;
    if (!up) return false;
    descriptor_ += 1;
    drops_ = 0;
    return true;
  }
  [[nodiscard]] int descriptor() const override { return descriptor_; }
  [[nodiscard]] bool restart_controller() override { return false; }
  [[nodiscard]] std::optional<std::string> control_notice() override { return std::nullopt; }

  void arrive(Seconds t, const can::Frame& frame) {
    can::Received r;
    r.frame = frame;
    r.timestamp =
        std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::duration<double>(t));
    incoming.push_back(r);
  }
  // The kernel dropped frames for the socket in use.
  void drop(std::uint32_t n) { drops_ += n; }

  struct Sent {
    Seconds t;
    can::Frame frame;
  };
  std::vector<Sent> sent;
  std::vector<can::Received> incoming;  // from next_incoming_ on: not read yet
  [[nodiscard]] bool pending() const { return next_incoming_ < incoming.size(); }
  std::vector<can::Filter> filters;
  bool up = true;
  // Off: sends are counted, not kept (for the allocation count).
  bool record = true;
  // Called with every frame sent: the other nodes on the bus.
  std::function<void(const can::Frame&)> on_send;
  std::uint64_t frames_sent = 0;
  bool queue_full = false;
  bool refuse_open = false;
  int opens = 0;
  int reopens = 0;
  int received = 0;

 private:
  Journal& journal_;
  const FakeClock& clock_;
  std::string interface_;
  int descriptor_ = 10;
  std::uint32_t drops_ = 0;
  std::size_t next_incoming_ = 0;
};

class FakeNotifier final : public Notifier {
 public:
  explicit FakeNotifier(Journal& journal) : journal_(journal) {}
  void ready() override { journal_.lines.emplace_back("READY"); }
  void reloading() override { journal_.lines.emplace_back("RELOADING"); }
  void stopping() override { journal_.lines.emplace_back("STOPPING"); }
  void status(const std::string& line) override { last_status = line; }
  void watchdog() override { ++watchdog_pings; }
  [[nodiscard]] Seconds watchdog_interval() const override { return interval; }
  void event(const LogEvent& e) override { events.push_back(e); }

  Seconds interval = 5.0;
  int watchdog_pings = 0;
  std::string last_status;
  std::vector<LogEvent> events;

 private:
  Journal& journal_;
};

class FakeConfig final : public ConfigSource {
 public:
  [[nodiscard]] DaemonConfig load() override { return parse_daemon_config(text, name_); }
  [[nodiscard]] const std::string& name() const override { return name_; }
  std::string text;

 private:
  std::string name_ = "abcd.yaml";
};

class FakeStore final : public StateStore {
 public:
  explicit FakeStore(Journal& journal) : journal_(journal) {}
  [[nodiscard]] const std::string& path() const override { return path_; }
  [[nodiscard]] std::optional<long> other_holder() const override { return holder; }
  [[nodiscard]] StateRead read() override {
    StateRead r;
    if (file) {
      r.state = file;
    } else {
      r.missing = true;
    }
    return r;
  }
  [[nodiscard]] std::string set_aside(std::int64_t /*now_unix*/) override { return path_ + ".bad"; }
  void submit(StateFile state) override {
    journal_.lines.emplace_back("submit");
    submitted.push_back(state);
    outcomes.push_back({state.written_at, failure});
    if (failure.empty()) file = std::move(state);
  }
  [[nodiscard]] std::vector<WriteOutcome> take_outcomes() override {
    return std::exchange(outcomes, {});
  }
  [[nodiscard]] bool drain(std::chrono::milliseconds /*timeout*/) override {
    journal_.lines.emplace_back("drain");
    return true;
  }

  std::optional<StateFile> file;
  std::optional<long> holder;
  std::string failure;  // what every write fails with; empty: writes succeed
  std::vector<StateFile> submitted;
  std::vector<WriteOutcome> outcomes;

 private:
  Journal& journal_;
  std::string path_ = "/var/lib/abcd/state.yaml";
};

}  // namespace abcd::daemon::testing
