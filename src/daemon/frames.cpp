#include "abcd/daemon/frames.hpp"

#include <array>
#include <cmath>

namespace abcd::daemon {
namespace {

// AbcdStatus.Phase's value table (docs/abcd.dbc), indexed by value.
constexpr std::array<std::string_view, kStatusPhaseCount> kPhaseNames = {
    "initializing", "mean-iteration", "identify-first", "identify-second",
    "settling",     "constant",       "correcting",     "reidentifying",
    "off",          "manual",         "fail-safe",      "alarm"};

can::Signal field(const char* name, std::uint32_t base, unsigned index, unsigned start,
                  unsigned length, double factor) {
  can::Signal s;
  s.name = name;
  s.id = base + index;
  s.extended = true;
  s.start_bit = start;
  s.length = length;
  s.factor = factor;
  s.min = 0.0;
  s.max = factor * (std::ldexp(1.0, static_cast<int>(length)) - 1.0);
  return s;
}

}  // namespace

std::string_view to_string(StatusPhase phase) {
  const auto i = static_cast<std::size_t>(static_cast<std::uint8_t>(phase));
  return i < kPhaseNames.size() ? kPhaseNames[i] : "unknown";
}

std::optional<StatusPhase> status_phase_from_raw(double raw) {
  if (!(raw >= 0.0 && raw < static_cast<double>(kPhaseNames.size())) || raw != std::floor(raw)) {
    return std::nullopt;
  }
  return static_cast<StatusPhase>(static_cast<std::uint8_t>(raw));
}

namespace frames {

can::Signal status_phase(unsigned i) {
  return field("Phase", kStatusBase, i, 0, 4, 1);
}
can::Signal status_cycle(unsigned i) {
  return field("Cycle", kStatusBase, i, 4, 4, 1);
}
can::Signal status_faults(unsigned i) {
  return field("Faults", kStatusBase, i, 8, 8, 1);
}
can::Signal status_mu(unsigned i) {
  return field("Mu", kStatusBase, i, 16, 16, 0.001);
}
can::Signal status_delta(unsigned i) {
  return field("Delta", kStatusBase, i, 32, 16, 0.001);
}
can::Signal status_output(unsigned i) {
  return field("Output", kStatusBase, i, 48, 16, 0.001);
}
can::Signal command(unsigned i) {
  return field("Command", kCommandBase, i, 0, 8, 1);
}
can::Signal manual_speed(unsigned i) {
  return field("ManualSpeed", kCommandBase, i, 8, 16, 0.001);
}
can::Signal alarms(unsigned i) {
  return field("Alarms", kAlarmBase, i, 0, 8, 1);
}
std::uint8_t counters_page_at(std::size_t n) {
  const auto k = static_cast<std::uint8_t>(n % kCounterPages);
  return k < 3 ? k : static_cast<std::uint8_t>(page::kPhaseBase + k - 3);
}
can::Signal counters_page(unsigned i) {
  return field("Page", kCountersBase, i, 0, 8, 1);
}
can::Signal counters_seconds(unsigned i) {
  return field("Seconds", kCountersBase, i, 8, 32, 1);
}
can::Signal counters_value(unsigned i, std::uint8_t page) {
  switch (page) {
    case page::kPump:
      return field("Starts", kCountersBase, i, 40, 24, 1);
    case page::kEnergy:
      return field("TimeConstant", kCountersBase, i, 40, 24, 0.01);
    case page::kLearning:
      return field("StartsRefused", kCountersBase, i, 40, 24, 1);
    default:
      return field("Unused", kCountersBase, i, 40, 24, 1);
  }
}

}  // namespace frames
}  // namespace abcd::daemon
