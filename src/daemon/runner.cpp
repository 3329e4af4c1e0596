#include "abcd/daemon/runner.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cerrno>
#include <random>
#include <system_error>

#include "abcd/config/yaml_reader.hpp"

namespace abcd::daemon {
namespace {

bool same_filters(const std::vector<can::Filter>& a, const std::vector<can::Filter>& b) {
  return std::equal(a.begin(), a.end(), b.begin(), b.end(),
                    [](const can::Filter& x, const can::Filter& y) {
                      return x.id == y.id && x.extended == y.extended;
                    });
}

}  // namespace

int log_level_for(LogLevel configured, int verbosity) {
  // LogLevel lists spdlog's levels in spdlog's order.
  static_assert(static_cast<int>(LogLevel::kTrace) == spdlog::level::trace &&
                static_cast<int>(LogLevel::kWarning) == spdlog::level::warn &&
                static_cast<int>(LogLevel::kCritical) == spdlog::level::critical);
  auto level = static_cast<spdlog::level::level_enum>(configured);
  for (int i = 0; i < verbosity && level > spdlog::level::trace; ++i) {
    level = static_cast<spdlog::level::level_enum>(static_cast<int>(level) - 1);
  }
  return static_cast<int>(level);
}

Runner::Runner(DaemonConfig config, Seams seams, int verbosity)
    : config_(std::move(config)),
      started_with_(config_),
      seams_(seams),
      verbosity_(verbosity),
      loops_(std::make_unique<LoopSet>(config_)),
      filters_(loops_->filters()) {
  // The set's storage and this one take turns (take_outgoing()): both as large, so that the
  // largest burst allocates nothing.
  sending_.reserve(loops_->outgoing().capacity());
  spdlog::set_level(
      static_cast<spdlog::level::level_enum>(log_level_for(config_.log_level, verbosity_)));
  seams_.bus.open(config_.interface, socket_options(*loops_));
  if (config_.interface_control) {
    if (auto notice = seams_.bus.control_notice()) spdlog::info("{}", *notice);
  }
  const Seconds watchdog = seams_.notifier.watchdog_interval();
  // Twice per interval, so that one late wake-up does not cost a restart.
  watchdog_period_ = watchdog < kNever ? watchdog / 2.0 : kNever;
}

can::SocketOptions Runner::socket_options(const LoopSet& loops) const {
  can::SocketOptions options;
  options.filters = loops.filters();
  options.error_frames = true;
  return options;
}

void Runner::read_state() {
  std::map<std::string, LoopState> warm;
  std::map<std::string, LoopState> counted;
  StateStore* store = seams_.state;
  if (store != nullptr && store->other_holder()) {
    spdlog::warn(
        "state file {}: in use by another abcd (pid {}); this one neither reads nor writes "
        "it (two daemons with one configuration?)",
        store->path(), *store->other_holder());
    seams_.state = nullptr;
    store = nullptr;
  }
  loops_->set_restart_seed(std::random_device{}());
  if (store == nullptr) {
    loops_->start(seams_.clock.now(), warm);
    return;
  }
  const StateRead read = store->read();
  bool rejected = false;
  if (read.missing) {
    spdlog::info("state file {}: none yet; every loop starts by learning", store->path());
  } else if (!read.state) {
    spdlog::warn("state file {}: {}; every loop starts cold", store->path(), read.problem);
    rejected = true;
  } else {
    const std::int64_t now = seams_.clock.unix_now();
    for (const auto& loop : config_.loops) {
      const auto entry = read.state->loops.find(loop.params.name);
      if (entry == read.state->loops.end()) continue;
      // The pumps' counters go on whatever became of the model: they are still the same pumps.
      counted.emplace(entry->first, entry->second);
      const std::string problem =
          entry_problem(entry->second, loop, now, config_.state.max_age_s());
      if (!problem.empty()) {
        counted.at(entry->first).counters.forget_commissioning();
        spdlog::warn("{}: stored state not used ({}): starting cold", loop.params.name, problem);
        rejected = true;
        continue;
      }
      const auto& m = entry->second.model;
      const EntryAge age = entry_age(entry->second.learned_at, now);
      spdlog::info(
          "{}: warm start from the state file: mu* = {:.3f}, delta* = {:.3f}, learned {} from "
          "{} cycle(s)",
          loop.params.name, m.mu_star, m.delta_star,
          age.seconds ? std::to_string(*age.seconds) + " s ago"
                      : "at an unknown time (" + age.unknown_because + ")",
          entry->second.learned_from_cycles);
      warm.emplace(entry->first, entry->second);
    }
  }
  if (rejected) {
    const std::string aside = store->set_aside(seams_.clock.unix_now());
    if (aside.empty()) {
      spdlog::warn("state file {}: could not be kept aside", store->path());
    } else {
      spdlog::warn("state file {}: kept aside as {}", store->path(), aside);
    }
  }
  loops_->start(seams_.clock.now(), warm, counted, seams_.clock.unix_now());
}

void Runner::start() {
  counters_written_ = seams_.clock.now();
  read_state();
  send_pending();
  seams_.notifier.ready();
  spdlog::info("running {} loop(s) on {}", config_.loops.size(), config_.interface);
}

void Runner::send_pending() {
  // The setpoints first, then the reports, which are built only then.
  loops_->take_outgoing_before_reports(sending_);
  send_taken();
  loops_->take_outgoing(sending_);
  send_taken();
  for (const LogEvent& event : loops_->take_log()) seams_.notifier.event(event);
}

void Runner::send_taken() {
  for (const can::Frame& frame : sending_) {
    const can::SendStatus status = seams_.bus.send(frame);
    if (status == can::SendStatus::kQueueFull) ++queue_full_;
    if (status == can::SendStatus::kInterfaceDown) interface_lost(seams_.clock.now());
  }
  sending_.clear();
}

void Runner::interface_lost(Seconds t) {
  if (interface_down_) return;
  interface_down_ = true;
  loops_->on_interface(t, false);
  next_interface_retry_ = t + kInterfaceRetry;
  spdlog::warn("CAN interface {} is gone or down; looking for it every {} s", config_.interface,
               kInterfaceRetry);
}

void Runner::retry_interface(Seconds t) {
  if (!interface_down_ || t < next_interface_retry_) return;
  if (!seams_.bus.reopen()) {
    next_interface_retry_ = t + kInterfaceRetry;
    return;
  }
  interface_down_ = false;
  next_interface_retry_ = kNever;
  drops_seen_ = 0;
  loops_->on_interface(t, true);
  spdlog::info("CAN interface {} is back", config_.interface);
}

void Runner::on_bus_readable() {
  for (int i = 0; i < kFramesPerWakeup; ++i) {
    const can::ReceiveResult r = seams_.bus.receive();
    if (r.status == can::ReceiveStatus::kNoFrame) break;
    if (r.status == can::ReceiveStatus::kInterfaceDown) {
      interface_lost(seams_.clock.now());
      break;
    }
    const Seconds t = seams_.clock.at(r.received.timestamp);
    if (r.received.drops != drops_seen_) {
      drops_seen_ = r.received.drops;
      loops_->on_drops(t);
    }
    if (r.received.is_error) {
      loops_->on_bus_error(t, r.received.error);
      if (r.received.error.bus_off && config_.interface_control &&
          seams_.bus.restart_controller()) {
        spdlog::warn("bus-off: controller restarted");
      }
    } else {
      loops_->on_frame(t, r.received.frame);
    }
    // The answer to a switch change goes out before the next receive: the reaction costs
    // one wake-up, one receive and one send.
    send_pending();
  }
}

void Runner::reload() {
  seams_.notifier.reloading();
  try {
    DaemonConfig fresh = seams_.config.load();
    spdlog::info("configuration re-read from {}; {} loop(s)", seams_.config.name(),
                 fresh.loops.size());
    auto next = std::make_unique<LoopSet>(fresh);
    const auto filters = next->filters();
    bool rebound_while_down = false;
    if (fresh.interface != config_.interface || !same_filters(filters, filters_)) {
      // New loops or identifiers need the kernel filter (or interface) of the new
      // configuration. A socket that cannot be bound leaves the running one in place.
      seams_.bus.open(fresh.interface, socket_options(*next));
      filters_ = filters;
      drops_seen_ = 0;
      rebound_while_down = interface_down_;
      interface_down_ = false;
      next_interface_retry_ = kNever;
      if (fresh.interface_control && fresh.interface != config_.interface) {
        if (auto notice = seams_.bus.control_notice()) spdlog::info("{}", *notice);
      }
    }
    spdlog::set_level(
        static_cast<spdlog::level::level_enum>(log_level_for(fresh.log_level, verbosity_)));
    for (const auto& key : changes_for_next_start(started_with_, fresh)) {
      spdlog::warn("{} changed: takes effect at the next start, not by a reload", key);
    }
    const Seconds t = seams_.clock.now();
    const bool was_down = interface_down_ || rebound_while_down;
    next->take_over(*loops_, t);
    loops_ = std::move(next);
    sending_.reserve(loops_->outgoing().capacity());
    config_ = std::move(fresh);
    // A loop carried over whole keeps what it knew of the bus, a new one knows nothing: each
    // learns the bus as it is now (up again after a re-bind, or still lost).
    if (was_down) loops_->on_interface(t, !interface_down_);
    send_pending();
  } catch (const config::ConfigError& e) {
    spdlog::error("configuration not reloaded, keeping the running one: {}", e.what());
  } catch (const can::CanError& e) {
    spdlog::error("configuration not reloaded, keeping the running one: {}", e.what());
  }
  seams_.notifier.ready();
}

void Runner::stop() {
  seams_.notifier.stopping();
  for (const can::Frame& frame : loops_->safe_frames()) (void)seams_.bus.send(frame);
  spdlog::info("stopping: pumps at their safe outputs");
  stopped_ = true;
  if (seams_.state == nullptr) return;
  write_state(seams_.clock.now());
  if (!seams_.state->drain(kFinalWriteTimeout)) {
    spdlog::warn("state file {}: the last write did not finish within {} ms", seams_.state->path(),
                 kFinalWriteTimeout.count());
  }
  collect_write_outcomes();
}

Seconds Runner::next_state_write() const {
  if (seams_.state == nullptr) return kNever;
  // state.* is set up at start: a reload warns that it waits for the next one.
  const StateConfig& c = started_with_.state;
  const Seconds earliest = last_state_write_ + c.min_interval;
  if (loops_->learned_changed()) return earliest;
  if (c.counters_interval <= 0.0 || !loops_->has_learned()) return kNever;
  return std::max(earliest, counters_written_ + c.counters_interval);
}

void Runner::write_state(Seconds t) {
  last_state_write_ = t;
  counters_written_ = t;
  seams_.state->submit(loops_->snapshot(t, seams_.clock.unix_now()));
}

void Runner::collect_write_outcomes() {
  if (seams_.state == nullptr) return;
  for (const WriteOutcome& outcome : seams_.state->take_outcomes()) {
    if (outcome.error.empty()) {
      if (!last_write_error_.empty())
        spdlog::info("state file {}: written again", seams_.state->path());
      last_write_error_.clear();
      continue;
    }
    if (outcome.error != last_write_error_) {
      spdlog::warn("state file {}: {}; running on without persistence, retrying every {} s",
                   seams_.state->path(), outcome.error, started_with_.state.min_interval);
    }
    last_write_error_ = outcome.error;
    loops_->mark_unsaved();  // tried again at the next interval
  }
}

void Runner::report_counters(Seconds t) {
  if (t < next_counter_report_) return;
  next_counter_report_ = t + kCounterReportPeriod;
  if (queue_full_ != queue_full_reported_) {
    spdlog::warn("CAN transmit queue full: {} frame(s) not sent in the last {} s ({} in all)",
                 queue_full_ - queue_full_reported_, kCounterReportPeriod, queue_full_);
    queue_full_reported_ = queue_full_;
  }
  const std::uint64_t rejected = loops_->rejected_frames();
  if (rejected > rejected_reported_) {
    spdlog::warn(
        "{} frame(s) rejected in the last {} s: too short, undecodable, or for no loop "
        "({} in all)",
        rejected - rejected_reported_, kCounterReportPeriod, rejected);
  }
  rejected_reported_ = rejected;
}

void Runner::after_wakeup() {
  if (stopped_) return;
  const Seconds t = seams_.clock.now();
  retry_interface(t);
  loops_->on_tick(t);
  send_pending();
  // Only handed over: the disk is the writer thread's.
  collect_write_outcomes();
  if (t >= next_state_write()) write_state(t);
  report_counters(t);
  if (t >= next_status_line_) {
    loops_->write_status_line(status_line_);
    seams_.notifier.status(status_line_);
    next_status_line_ = t + kStatusLinePeriod;
  }
  // Only an iteration that got here is healthy: the watchdog ping comes from nowhere else.
  if (t >= next_watchdog_) {
    if (watchdog_period_ < kNever) seams_.notifier.watchdog();
    next_watchdog_ = t + watchdog_period_;
  }
}

Seconds Runner::next_wakeup() const {
  return std::min({loops_->next_wakeup(), next_watchdog_, next_status_line_, next_interface_retry_,
                   next_state_write(), next_counter_report_});
}

}  // namespace abcd::daemon
