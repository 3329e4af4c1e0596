// The soak test's eyes: every frame on the bus, read in a thread of its own, turned into
// what the invariants need. It judges the pump frames itself (range, gaps, the module's
// deadline EMCY) and keeps, per loop, what abcd's status frames and the module's switches
// (its TPDO1, or its answer to abcd's SDO read of 0x6000) said since the driver's last mark().
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "abcd/can/frame.hpp"
#include "abcd/can/signal.hpp"
#include "abcd/canopen/protocol.hpp"

namespace abcd::soak {

// The byte of 0x6000 sub 1 in `node`'s answer to an SDO read of it, if `frame` is that.
[[nodiscard]] std::optional<std::uint8_t> inputs_in_sdo_answer(canopen::NodeId node,
                                                               const can::Frame& frame);

// Seconds on the driver's monotonic clock.
[[nodiscard]] double now_s();

// A broken invariant, said at once and kept for the summary.
class Verdicts {
 public:
  void fail(const std::string& what);
  [[nodiscard]] std::vector<std::string> all() const;
  [[nodiscard]] std::size_t count() const;

 private:
  mutable std::mutex mutex_;
  std::vector<std::string> failures_;
};

struct LoopView {
  int phase = -1;                  // the last AbcdStatus.Phase, -1 before the first
  int faults = 0;                  // its fault bits
  double status_t = -1.0;          // when it came
  double last_unsettled_t = -1.0;  // the last status frame with a phase other than constant
  double settled_since_t = -1.0;   // the first constant one after it
  bool learned = false;            // a learning phase since mark()
  bool left_band = false;          // switches out of the band reported since mark()
  int fault_bits_seen = 0;         // every fault bit set since mark()
};

struct BusTotals {
  std::uint64_t frames = 0;
  std::uint64_t pump_frames = 0;
  double worst_gap_s = 0.0;  // among the gaps judged (not those of an excused outage)
};

class BusWatch {
 public:
  BusWatch(std::string interface, unsigned loops, double deadline_s, Verdicts& verdicts);
  ~BusWatch();
  BusWatch(const BusWatch&) = delete;
  BusWatch& operator=(const BusWatch&) = delete;

  // abcd cannot send for a while (stopped, interface gone, the clock stepped): no gap counts
  // from now until, after end_outage(), each loop's first pump frame; that must come within
  // `first_frame_within_s`.
  void begin_outage();
  void end_outage(double first_frame_within_s);
  // A frame the driver itself sends that looks like abcd's: the watch must not read it as
  // abcd's word.
  void expect_foreign(const can::Frame& frame);
  // Starts a fault's record: learned, left_band and fault_bits_seen count from here.
  void mark();
  [[nodiscard]] LoopView view(unsigned loop) const;
  [[nodiscard]] BusTotals totals() const;
  // Whether every loop is settled: its status says constant since at least `for_s`, in a
  // frame after `since` and not older than two status periods, and its pump frames have
  // carried one value for `for_s`.
  [[nodiscard]] bool all_settled(double for_s, double since = -1.0) const;

 private:
  enum class PumpWatch : std::uint8_t { kJudged, kOutage, kAwaitingFirst };
  struct LoopRecord {
    can::Signal pump_signal;
    can::Signal phase_signal;
    can::Signal faults_signal;
    std::uint32_t switches_id = 0;  // the module's TPDO1
    std::uint32_t emcy_id = 0;
    canopen::NodeId node = 0;
    LoopView view;
    PumpWatch pump = PumpWatch::kJudged;
    double last_pump_t = -1.0;
    double pump_value = -1.0;
    double pump_changed_t = 0.0;
    double awaiting_since_t = 0.0;
    double first_frame_within_s = 0.0;
    double judged_since_t = 0.0;
  };

  void run();
  void watch();
  void take(const can::Frame& frame, double t);
  void take_pump(unsigned loop, double value, double t);
  void take_status(unsigned loop, const can::Frame& frame, double t);
  void take_switches(unsigned loop, std::uint8_t inputs);
  void take_emcy(unsigned loop, const can::Frame& frame, double t);
  void check_silence(double t, double silent_s);
  bool is_foreign(const can::Frame& frame);

  std::string interface_;
  double deadline_s_;
  Verdicts& verdicts_;
  mutable std::mutex mutex_;
  std::vector<LoopRecord> loops_;
  std::vector<can::Frame> foreign_;
  BusTotals totals_;
  double last_busy_check_ = 0.0;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace abcd::soak
