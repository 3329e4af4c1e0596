#include "abcd/daemon/frames.hpp"

#include <algorithm>
#include <cmath>

#include "abcd/can/layout.hpp"

namespace abcd::daemon {

std::string_view to_string(StatusPhase phase) {
  const auto i = static_cast<std::size_t>(static_cast<std::uint8_t>(phase));
  return i < protocol::kStatusPhaseNames.size() ? protocol::kStatusPhaseNames[i].name : "unknown";
}

std::optional<StatusPhase> status_phase_from_raw(double raw) {
  if (!(raw >= 0.0 && raw < static_cast<double>(kStatusPhaseCount)) || raw != std::floor(raw)) {
    return std::nullopt;
  }
  return static_cast<StatusPhase>(static_cast<std::uint8_t>(raw));
}

namespace frames {
namespace {

can::Signal status(const protocol::Field& field, unsigned i) {
  return can::layout::signal(protocol::kAbcdStatus, field, i);
}
can::Signal counters(const protocol::Field& field, unsigned i) {
  return can::layout::signal(protocol::kAbcdCounters, field, i);
}

}  // namespace

can::Signal status_phase(unsigned i) {
  return status(protocol::status::kPhase, i);
}
can::Signal status_cycle(unsigned i) {
  return status(protocol::status::kCycle, i);
}
can::Signal status_faults(unsigned i) {
  return status(protocol::status::kFaults, i);
}
can::Signal status_mu(unsigned i) {
  return status(protocol::status::kMu, i);
}
can::Signal status_delta(unsigned i) {
  return status(protocol::status::kDelta, i);
}
can::Signal status_output(unsigned i) {
  return status(protocol::status::kOutput, i);
}
can::Signal command(unsigned i) {
  return can::layout::signal(protocol::kAbcdCommand, protocol::command::kCommand, i);
}
can::Signal manual_speed(unsigned i) {
  return can::layout::signal(protocol::kAbcdCommand, protocol::command::kManualSpeed, i);
}
can::Signal alarms(unsigned i) {
  return can::layout::signal(protocol::kAbcdAlarm, protocol::alarm_frame::kAlarms, i);
}
can::Signal diagnosis(unsigned i) {
  return can::layout::signal(protocol::kAbcdAlarm, protocol::alarm_frame::kDiagnosis, i);
}
can::Signal drive(unsigned i) {
  return can::layout::signal(protocol::kAbcdAlarm, protocol::alarm_frame::kDrive, i);
}
std::uint8_t counters_page_at(std::size_t n, std::size_t station_pumps) {
  const std::size_t pumps = std::min(station_pumps, protocol::kStationPumpPages);
  const std::size_t k = n % (kCounterPages + 2 * pumps);
  if (k < 3) return static_cast<std::uint8_t>(k);
  if (k < kCounterPages) return static_cast<std::uint8_t>(page::kPhaseBase + k - 3);
  if (k < kCounterPages + pumps) {
    return static_cast<std::uint8_t>(page::kStationPumpEnergyBase + k - kCounterPages);
  }
  return static_cast<std::uint8_t>(page::kStationPumpBase + k - kCounterPages - pumps);
}
can::Signal counters_pump_bit(unsigned i, const protocol::Field& field) {
  return counters(field, i);
}
can::Signal counters_page(unsigned i) {
  return counters(protocol::counters::kPage, i);
}
can::Signal counters_seconds(unsigned i) {
  return counters(protocol::counters::kSeconds, i);
}
can::Signal counters_value(unsigned i, std::uint8_t page) {
  switch (page) {
    case page::kPump:
      return counters(protocol::counters::kStarts, i);
    case page::kEnergy:
      return counters(protocol::counters::kTimeConstant, i);
    case page::kLearning:
      return counters(protocol::counters::kStartsRefused, i);
    default:
      if (page >= page::kStationPumpBase &&
          page < page::kStationPumpBase + protocol::kStationPumpPages) {
        return counters(protocol::counters::kPumpStarts, i);
      }
      return counters(protocol::counters::kUnused, i);
  }
}

can::Signal flows(unsigned index, const protocol::Field& field) {
  return can::layout::signal(protocol::kAbcdFlows, field, index);
}

std::pair<protocol::Field, protocol::Field> flow_page_fields(std::uint8_t page) {
  namespace f = protocol::flows;
  switch (page) {
    case flow_page::kCapacity:
      return {f::kPumpCapacity, f::kCapacityShare};
    case flow_page::kVolume:
      return {f::kPumpedVolume, f::kSpecificEnergy};
    case flow_page::kLimit:
      return {f::kTimeToLimit, f::kBeyondSwitch};
    default:
      return {f::kExternalFlow, f::kPumpFlow};
  }
}

}  // namespace frames
}  // namespace abcd::daemon
