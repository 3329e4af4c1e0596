#include "bus_watch.hpp"

#include <algorithm>
#include <cstdio>

#include "abcd/can/layout.hpp"
#include "abcd/can/signal.hpp"
#include "abcd/can/socket.hpp"
#include "abcd/canopen/configuration.hpp"
#include "abcd/canopen/protocol.hpp"
#include "abcd/daemon/frames.hpp"
#include "abcd/util/clock.hpp"

namespace abcd::soak {
namespace {

using daemon::StatusPhase;

bool is_learning(int phase) {
  switch (static_cast<StatusPhase>(phase)) {
    case StatusPhase::kInitializing:
    case StatusPhase::kMeanIteration:
    case StatusPhase::kIdentifyFirst:
    case StatusPhase::kIdentifySecond:
    case StatusPhase::kSettling:
    case StatusPhase::kReidentifying:
      return true;
    default:
      return false;
  }
}

const auto kStart = util::monotonic_now();

double seconds_since_start(std::chrono::nanoseconds monotonic) {
  return std::chrono::duration<double>(monotonic - kStart).count();
}

}  // namespace

std::optional<std::uint8_t> inputs_in_sdo_answer(canopen::NodeId node, const can::Frame& frame) {
  if (frame.id != canopen::sdo_response_id(node) || frame.extended || frame.length != 8) {
    return std::nullopt;
  }
  // An expedited upload's answer (scs 2, e set), as abcd's client takes it: the byte is the
  // first of the data whether or not the server gave the size.
  const std::uint8_t command = frame.data[0];
  if (canopen::sdo::specifier(command) != canopen::sdo::kServerInitiateUpload ||
      (command & 0x02U) == 0) {
    return std::nullopt;
  }
  const auto index = static_cast<std::uint16_t>(frame.data[1] | (frame.data[2] << 8U));
  if (index != canopen::object::kDigitalInputs8 || frame.data[3] != 1) return std::nullopt;
  return frame.data[4];
}

double now_s() {
  return seconds_since_start(util::monotonic_now());
}

void Verdicts::fail(const std::string& what) {
  (void)std::printf("soak: VIOLATION at %.1f s: %s\n", now_s(), what.c_str());
  (void)std::fflush(stdout);
  const std::scoped_lock lock(mutex_);
  failures_.push_back(what);
}

std::vector<std::string> Verdicts::all() const {
  const std::scoped_lock lock(mutex_);
  return failures_;
}

std::size_t Verdicts::count() const {
  const std::scoped_lock lock(mutex_);
  return failures_.size();
}

BusWatch::BusWatch(std::string interface, unsigned loops, double deadline_s, Verdicts& verdicts)
    : interface_(std::move(interface)), deadline_s_(deadline_s), verdicts_(verdicts) {
  for (unsigned loop = 0; loop < loops; ++loop) {
    const auto node = static_cast<canopen::NodeId>(loop + 1);
    LoopRecord& r = loops_.emplace_back();
    r.pump_signal = can::layout::pump_setpoint(node);
    r.phase_signal = daemon::frames::status_phase(loop);
    r.faults_signal = daemon::frames::status_faults(loop);
    r.switches_id = canopen::kTpdo1Base + node;
    r.emcy_id = canopen::emcy_id(node);
    r.node = node;
  }
  thread_ = std::thread([this] { run(); });
}

BusWatch::~BusWatch() {
  stop_ = true;
  thread_.join();
}

void BusWatch::begin_outage() {
  const std::scoped_lock lock(mutex_);
  for (LoopRecord& loop : loops_) loop.pump = PumpWatch::kOutage;
}

void BusWatch::end_outage(double first_frame_within_s) {
  const std::scoped_lock lock(mutex_);
  for (LoopRecord& loop : loops_) {
    loop.pump = PumpWatch::kAwaitingFirst;
    loop.awaiting_since_t = now_s();
    loop.first_frame_within_s = first_frame_within_s;
  }
}

void BusWatch::expect_foreign(const can::Frame& frame) {
  const std::scoped_lock lock(mutex_);
  foreign_.push_back(frame);
}

void BusWatch::mark() {
  const std::scoped_lock lock(mutex_);
  for (LoopRecord& loop : loops_) {
    loop.view.learned = false;
    loop.view.left_band = false;
    loop.view.fault_bits_seen = loop.view.faults;
  }
}

LoopView BusWatch::view(unsigned loop) const {
  const std::scoped_lock lock(mutex_);
  return loops_.at(loop).view;
}

BusTotals BusWatch::totals() const {
  const std::scoped_lock lock(mutex_);
  return totals_;
}

bool BusWatch::all_settled(double for_s, double since) const {
  constexpr double kStatusFreshS = 2.5;  // two status periods and some
  const std::scoped_lock lock(mutex_);
  const double now = now_s();
  return std::all_of(loops_.begin(), loops_.end(), [&](const LoopRecord& loop) {
    const LoopView& v = loop.view;
    return v.phase == static_cast<int>(StatusPhase::kConstant) && v.settled_since_t >= 0 &&
           now - v.settled_since_t >= for_s && v.status_t > since &&
           now - v.status_t < kStatusFreshS && loop.pump_value >= 0 &&
           now - loop.pump_changed_t >= for_s;
  });
}

void BusWatch::run() {
  try {
    watch();
  } catch (const std::exception& e) {
    verdicts_.fail(std::string("the bus watch stopped: ") + e.what());
  }
}

void BusWatch::watch() {
  std::optional<can::CanSocket> socket;
  while (!stop_) {
    if (!socket) {
      try {
        can::SocketOptions options;
        options.receive_buffer_bytes = 1 << 20;
        socket.emplace(interface_, options);
      } catch (const can::CanError&) {
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
        check_silence(now_s(), 2 * deadline_s_);
        continue;
      }
    }
    const auto r = socket->receive_wait(std::chrono::milliseconds(50));
    if (r.status == can::ReceiveStatus::kInterfaceDown) {
      if (!socket->reopen()) socket.reset();
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    } else if (r.status == can::ReceiveStatus::kReceived && !r.received.is_error) {
      // The kernel's stamp is CLOCK_REALTIME, which the driver steps: converted as abcd
      // converts it, a stamp from before a step taken as now.
      take(r.received.frame,
           seconds_since_start(util::realtime_to_monotonic(r.received.timestamp)));
    }
    // Silence is judged when the queue is empty (the watch is not behind), or else rarely
    // and with a wide margin.
    const double now = now_s();
    if (r.status == can::ReceiveStatus::kNoFrame) {
      check_silence(now, 2 * deadline_s_);
    } else if (now - last_busy_check_ > 1.0) {
      check_silence(now, 3.0);
      last_busy_check_ = now;
    }
  }
}

bool BusWatch::is_foreign(const can::Frame& frame) {
  const auto same = [&](const can::Frame& f) {
    return f.id == frame.id && f.extended == frame.extended && f.length == frame.length &&
           std::equal(f.data.begin(), f.data.begin() + f.length, frame.data.begin());
  };
  const auto it = std::find_if(foreign_.begin(), foreign_.end(), same);
  if (it == foreign_.end()) return false;
  foreign_.erase(it);
  return true;
}

void BusWatch::take(const can::Frame& frame, double t) {
  const std::scoped_lock lock(mutex_);
  ++totals_.frames;
  if (is_foreign(frame)) return;
  for (unsigned loop = 0; loop < loops_.size(); ++loop) {
    const LoopRecord& r = loops_[loop];
    if (r.pump_signal.matches(frame)) {
      if (const auto value = can::decode(r.pump_signal, frame.payload())) {
        take_pump(loop, *value, t);
      }
    } else if (r.phase_signal.matches(frame)) {
      take_status(loop, frame, t);
    } else if (frame.id == r.switches_id && !frame.extended && frame.length >= 1) {
      take_switches(loop, frame.data[0]);
    } else if (const auto inputs = inputs_in_sdo_answer(r.node, frame)) {
      // How abcd reads the switches whenever it configures a node: the module's TPDO of a
      // change during an outage is lost, and its next one may come only once abcd has acted
      // on this read.
      take_switches(loop, *inputs);
    } else if (frame.id == r.emcy_id && !frame.extended && frame.length == 8) {
      take_emcy(loop, frame, t);
    }
  }
}

void BusWatch::take_pump(unsigned loop, double value, double t) {
  LoopRecord& r = loops_[loop];
  ++totals_.pump_frames;
  // The actuator range of both loops' configuration (0-10 V).
  if (value < 0.0 || value > 10.0) {
    verdicts_.fail("loop " + std::to_string(loop) +
                   ": pump frame out of range: " + std::to_string(value));
  }
  if (r.pump == PumpWatch::kJudged && r.last_pump_t >= 0) {
    const double gap = t - r.last_pump_t;
    totals_.worst_gap_s = std::max(totals_.worst_gap_s, gap);
    if (gap > deadline_s_) {
      verdicts_.fail("loop " + std::to_string(loop) + ": " + std::to_string(gap) +
                     " s between two pump frames (the module's RPDO deadline is " +
                     std::to_string(deadline_s_) + " s)");
    }
  }
  if (value != r.pump_value) {
    r.pump_value = value;
    r.pump_changed_t = t;
  }
  if (r.pump == PumpWatch::kAwaitingFirst) {
    r.pump = PumpWatch::kJudged;
    r.judged_since_t = t;
  }
  r.last_pump_t = t;
}

void BusWatch::take_status(unsigned loop, const can::Frame& frame, double t) {
  LoopRecord& r = loops_[loop];
  LoopView& v = r.view;
  v.phase = static_cast<int>(*can::decode(r.phase_signal, frame.payload()));
  v.faults = static_cast<int>(*can::decode(r.faults_signal, frame.payload()));
  v.status_t = t;
  v.fault_bits_seen |= v.faults;
  if (is_learning(v.phase)) v.learned = true;
  if (v.phase != static_cast<int>(StatusPhase::kConstant)) {
    v.last_unsettled_t = t;
    v.settled_since_t = -1.0;
  } else if (v.settled_since_t < 0) {
    v.settled_since_t = t;
  }
}

void BusWatch::take_switches(unsigned loop, std::uint8_t inputs) {
  // In the band: the lower float wet, the upper dry (bit 0 and bit 1 of the inputs). Only
  // before a relearn: learning itself drives the level onto the switches.
  LoopView& v = loops_[loop].view;
  if ((inputs & 0x03U) != 0x01U && !v.learned) v.left_band = true;
}

void BusWatch::take_emcy(unsigned loop, const can::Frame& frame, double t) {
  const LoopRecord& r = loops_[loop];
  const auto code = static_cast<std::uint16_t>(frame.data[0] | (frame.data[1] << 8U));
  // The module's own word that abcd's frames came late, or that abcd's heartbeat did (its
  // consumer time is the deadline's by default): it counts once the outage before is a
  // deadline behind.
  const bool late = code == canopen::emcy::kRpdoTimeout || code == canopen::emcy::kHeartbeatLoss;
  if (late && r.pump == PumpWatch::kJudged && t - r.judged_since_t > 2 * deadline_s_) {
    verdicts_.fail("node " + std::to_string(loop + 1) + ": EMCY " +
                   (code == canopen::emcy::kRpdoTimeout
                        ? "0x8250, the module's RPDO deadline elapsed"
                        : "0x8130, the module lost abcd's heartbeat") +
                   " while abcd ran");
  }
}

void BusWatch::check_silence(double t, double silent_s) {
  const std::scoped_lock lock(mutex_);
  for (unsigned loop = 0; loop < loops_.size(); ++loop) {
    LoopRecord& r = loops_[loop];
    if (r.pump == PumpWatch::kAwaitingFirst && t - r.awaiting_since_t > r.first_frame_within_s) {
      verdicts_.fail("loop " + std::to_string(loop) + ": no pump frame " +
                     std::to_string(r.first_frame_within_s) + " s after an outage ended");
      r.pump = PumpWatch::kOutage;  // said once
    } else if (r.pump == PumpWatch::kJudged && r.last_pump_t >= 0 && t - r.last_pump_t > silent_s) {
      verdicts_.fail("loop " + std::to_string(loop) + ": no pump frame for " +
                     std::to_string(t - r.last_pump_t) + " s");
      r.last_pump_t = t;  // said once per silence
    }
  }
}

}  // namespace abcd::soak
