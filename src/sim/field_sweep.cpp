#include "abcd/sim/field_sweep.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <string>
#include <utility>

#include "abcd/sim/simulator.hpp"
#include "abcd/sim/sweep.hpp"

namespace abcd::sim {
namespace {

constexpr Seconds kHour = 3600.0;
constexpr Seconds kDay = 24.0 * kHour;
// The daily classes end with a night held for this long, so that "ends at constant output"
// asks for a learning that had the time, not for one the last change cut short.
constexpr Seconds kQuietEnd = 12.0 * kHour;
// The band centre of the first-order draws (sweep.cpp's), for a disturbance of z.
constexpr double kFirstOrderCentre = 1000.0;

int integer(std::mt19937_64& random, int lo, int hi) {
  return std::uniform_int_distribution<int>(lo, hi)(random);
}

// A daily pattern as multipliers of a base value from an hour of the day on.
using DailyPattern = std::vector<std::pair<double, double>>;

// Two peaks, morning and evening, over a low night: the shape of a town's water demand and
// of the sewage that comes back from it.
DailyPattern two_peaks(std::mt19937_64& random, double night_lo, double night_hi, double morning_lo,
                       double morning_hi) {
  const double night = uniform(random, night_lo, night_hi);
  const double morning_at = uniform(random, 5.0, 8.0);
  const double evening_at = uniform(random, 16.0, 19.5);
  return {{0.0, night},
          {morning_at, uniform(random, morning_lo, morning_hi)},
          {morning_at + 3.0, 1.0},
          {12.0, uniform(random, 1.0, 1.2)},
          {14.0, uniform(random, 0.8, 1.0)},
          {evening_at, uniform(random, 1.2, 0.9 * morning_hi)},
          {evening_at + 3.0, 0.8},
          {23.0, night}};
}

double peak_of(const DailyPattern& pattern) {
  double peak = 0.0;
  for (const auto& [hour, factor] : pattern) peak = std::max(peak, factor);
  return peak;
}

// The pattern's steps of `parameter` from `from` on, for `days` days.
void schedule_days(Scenario& s, const DailyPattern& pattern, const std::string& parameter,
                   double base, Seconds from, int days) {
  for (int day = 0; day < days; ++day) {
    for (const auto& [hour, factor] : pattern) {
      const Seconds t = from + day * kDay + hour * kHour;
      if (t <= 0.0 || t >= s.duration - kQuietEnd) continue;
      ScheduledChange change;
      change.t = t;
      change.parameters.emplace_back(parameter, base * factor);
      s.events.push_back(std::move(change));
    }
  }
}

void place_band(Scenario& s, double low, double high, std::mt19937_64& random) {
  const double band = high - low;
  s.lower.hysteresis = uniform(random, 0.0, 0.05) * band;
  s.upper.hysteresis = uniform(random, 0.0, 0.05) * band;
  s.lower.setpoint = low + s.lower.hysteresis;
  s.upper.setpoint = high - s.upper.hysteresis;
}

// A water tower: filled by a pump against a static head (a dead input), drained through the
// town by Torricelli's law, y' = q(u) − c·√y, with the demand c following the day. A band of
// a metre, a local time constant 2·√y/c of 1.2 to 5.7 hours.
Scenario tower(std::mt19937_64& random) {
  Scenario s;
  s.actuator = {0.0, 10.0};
  const double band = 1000.0;
  const double centre = uniform(random, 2000.0, 15000.0);
  const Seconds T = uniform(random, 1.2, 5.7) * kHour;
  const double c = 2.0 * std::sqrt(centre) / T;
  const DailyPattern pattern = two_peaks(random, 0.3, 0.6, 1.3, 1.8);
  const int days = integer(random, 2, 4);
  s.duration = days * kDay + kQuietEnd;
  s.plant.model = PlantModel::kTank;
  s.plant.tank.outlet_level = 0.0;
  s.plant.tank.outflow_coefficient = c * pattern.front().second;
  s.plant.tank.max_inflow =
      c * peak_of(pattern) * std::sqrt(centre + 0.5 * band) * uniform(random, 1.3, 2.5);
  s.plant.tank.dead_input = uniform(random, 0.0, 3.0);
  s.plant.tank.max_input = s.actuator.max;
  s.plant.initial_level = centre + uniform(random, -0.5, 0.5) * band;
  place_band(s, centre - 0.5 * band, centre + 0.5 * band, random);
  schedule_days(s, pattern, "outflow_coefficient", c, 0.0, days);
  return s;
}

// A lift-station pit: sewage flows in by the day's pattern, the pump moves nothing below
// 1.5 to 2.5 V, and for the first six hours nothing changes at all.
Scenario pit(std::mt19937_64& random) {
  Scenario s;
  s.actuator = {0.0, 10.0};
  s.plant.duty = Duty::kEmpty;
  s.plant.model = PlantModel::kTank;
  const double band = uniform(random, 200.0, 1000.0);
  const double low = uniform(random, 300.0, 1000.0);
  const double inflow = band / uniform(random, 600.0, 3600.0);
  const DailyPattern pattern = two_peaks(random, 0.2, 0.5, 1.5, 2.2);
  const Seconds quiet = 6.0 * kHour;
  const int days = integer(random, 1, 2);
  s.duration = quiet + days * kDay + kQuietEnd;
  s.plant.sump.inflow = inflow;
  s.plant.sump.max_outflow = inflow * peak_of(pattern) * uniform(random, 1.3, 3.0);
  s.plant.sump.dead_input = uniform(random, 1.5, 2.5);
  s.plant.sump.max_input = s.actuator.max;
  s.plant.sump.floor_level = 0.0;
  s.plant.initial_level = low + uniform(random, 0.2, 0.8) * band;
  place_band(s, low, low + band, random);
  // The pattern's day begins at its own midnight; the quiet stretch runs at the base inflow.
  DailyPattern shifted;
  for (const auto& [hour, factor] : pattern) shifted.emplace_back(hour, factor);
  schedule_days(s, shifted, "inflow", inflow, quiet, days);
  return s;
}

// The first-order draws of sweep.cpp stretched to a time constant of 30 minutes to 6 hours:
// in a first-order plant every time scales with T, so the draw's schedule does too.
Scenario slow(std::mt19937_64& random, std::size_t index) {
  Scenario s = random_scenario(random, index);
  const Seconds T = log_uniform(random, 0.5 * kHour, 6.0 * kHour);
  const double stretch = T / s.plant.time_constant;
  s.plant.time_constant = T;
  s.duration *= stretch;
  for (auto& change : s.events) change.t *= stretch;
  return s;
}

Scenario dead_band(std::mt19937_64& random, std::size_t index) {
  for (;;) {
    Scenario s = random_scenario(random, index);
    if (s.plant.dead_input > 0.0) return s;
  }
}

// The first-order draws with three to six more disturbances after the first, Poisson in time
// at a mean of 3 to 20 on-off cycles: a change often comes while the last is being learnt.
Scenario steps(std::mt19937_64& random, std::size_t index) {
  Scenario s = random_scenario(random, index);
  const double k0 = s.plant.gain;
  const double dead = s.plant.dead_input;
  const double span = s.band_high() - s.band_low();
  const RunResult onoff = run(s, ControllerKind::kOnOff);
  const Seconds cycle = 2.0 * onoff.longest_half_cycle;
  double k = k0;
  double z = s.plant.offset - k0 * dead;
  Seconds t = s.events.empty() ? s.duration / 3.0 : s.events.front().t;
  for (const auto& change : s.events) {
    for (const auto& [name, value] : change.parameters) {
      if (name == "k") k = value;
      if (name == "z") z = value - k * dead;
    }
  }
  std::exponential_distribution<double> gap(1.0 / (uniform(random, 3.0, 20.0) * cycle));
  const int more = integer(random, 3, 6);
  for (int i = 0; i < more; ++i) {
    t += gap(random);
    const double k_next = integer(random, 0, 1) == 0 ? k : k * log_uniform(random, 0.8, 1.25);
    const double z_next = z + uniform(random, -1.0, 1.0) * span;
    if (!controllable((kFirstOrderCentre - z_next) / k_next, span / (2.0 * k_next), s.actuator,
                      dead)) {
      continue;
    }
    k = k_next;
    z = z_next;
    ScheduledChange change;
    change.t = t;
    change.parameters.emplace_back("k", k);
    change.parameters.emplace_back("z", z + k * dead);
    s.events.push_back(std::move(change));
  }
  s.duration = t + 40.0 * cycle;
  return s;
}

// The inflow the scenario's events have set at t.
double inflow_at(const Scenario& s, Seconds t) {
  double inflow = s.plant.sump.inflow;
  for (const auto& change : s.events) {
    if (change.t > t) break;
    for (const auto& [name, value] : change.parameters) {
      if (name == "inflow") inflow = value;
    }
  }
  return inflow;
}

// A lift station: a pit of the pits class with two or three pumps of one type, 0 to 20 %
// apart in capacity and each with its own dead input, the duty alternating every 2 to 6 run
// hours. Once in its day a storm of 0.5 to 2 hours brings more than the strongest pump moves
// but less than the two weakest together; in half the draws one pump trips for 1 to 4 hours.
Scenario station(std::mt19937_64& random, Seconds& storm_from, Seconds& storm_to) {
  Scenario s = pit(random);
  StationSpec spec;
  const int pumps = integer(random, 2, 3);
  // In half the draws the integrator configured each pump's dead input (min_effective).
  const bool configured = integer(random, 0, 1) == 1;
  for (int i = 0; i < pumps; ++i) {
    plant::StationPump pump;
    pump.name = "p" + std::to_string(i + 1);
    pump.capacity = i == 0 ? 1.0 : uniform(random, 0.8, 1.0);
    pump.dead_input = i == 0 ? s.plant.sump.dead_input : uniform(random, 0.0, 2.5);
    spec.pumps.push_back(pump);
    spec.params.pumps.push_back({pump.name, configured ? pump.dead_input : 0.0});
  }
  s.plant.sump.dead_input = 0.0;
  // Every pump alone holds the day's peak with the pits' margin: only the storm needs two.
  double weakest = 1.0;
  for (const auto& pump : spec.pumps) weakest = std::min(weakest, pump.capacity);
  s.plant.sump.max_outflow /= weakest;
  spec.params.alternation = control::Alternation::kRunHours;
  spec.params.alternate_every = uniform(random, 2.0, 6.0);
  spec.params.assist_delay = 90.0;
  std::vector<double> capacities;
  for (const auto& pump : spec.pumps)
    capacities.push_back(pump.capacity * s.plant.sump.max_outflow);
  std::sort(capacities.begin(), capacities.end());
  const double strongest = capacities.back();
  const double two_weakest = capacities[0] + capacities[1];
  const double storm =
      uniform(random, 1.1 * strongest, std::max(1.1 * strongest, 0.9 * two_weakest));
  const Seconds quiet = 6.0 * kHour;
  storm_from = quiet + uniform(random, 2.0, 20.0) * kHour;
  storm_to = storm_from + uniform(random, 0.5, 2.0) * kHour;
  const double after = inflow_at(s, storm_to);
  std::erase_if(s.events,
                [&](const ScheduledChange& c) { return c.t >= storm_from && c.t <= storm_to; });
  ScheduledChange start;
  start.t = storm_from;
  start.parameters.emplace_back("inflow", storm);
  ScheduledChange end;
  end.t = storm_to;
  end.parameters.emplace_back("inflow", after);
  s.events.push_back(std::move(start));
  s.events.push_back(std::move(end));
  if (integer(random, 0, 1) == 1) {
    const std::string& pump =
        spec.pumps[static_cast<std::size_t>(integer(random, 0, pumps - 1))].name;
    ScheduledChange trip;
    trip.t = uniform(random, quiet, s.duration - kQuietEnd - 4.0 * kHour);
    trip.pump_fault = pump;
    ScheduledChange repaired;
    repaired.t = trip.t + uniform(random, 1.0, 4.0) * kHour;
    repaired.pump_repaired = pump;
    s.events.push_back(std::move(trip));
    s.events.push_back(std::move(repaired));
  }
  s.station = std::move(spec);
  return s;
}

// From the first change of the plant back to constant output; none (not counted) when the
// constant phase held through it until the next change: nothing to recover from.
Seconds recovery_after_first_change(const Scenario& s, const RunResult& run) {
  if (s.events.empty()) return kNever;
  const Seconds change = s.events.front().t;
  const Seconds next_change = s.events.size() > 1 ? s.events[1].t : kNever;
  std::string phase_at_change;
  Seconds next_phase_change = kNever;
  for (const auto& event : run.events) {
    if (event.t > change) {
      next_phase_change = event.t;
      break;
    }
    phase_at_change = event.phase;
  }
  if (phase_at_change == "constant" && next_phase_change >= next_change) return kNever;
  for (const Seconds entry : run.constant_entries) {
    if (entry >= change) return entry - change;
  }
  return kNever;
}

}  // namespace

namespace {

struct Draw {
  Scenario scenario;
  Seconds storm_from = kNever;
  Seconds storm_to = kNever;
};

Draw field_draw(FieldClass field_class, std::mt19937_64& random, std::size_t index) {
  Draw draw;
  Scenario& s = draw.scenario;
  switch (field_class) {
    case FieldClass::kTowers:
      s = tower(random);
      break;
    case FieldClass::kPits:
      s = pit(random);
      break;
    case FieldClass::kSlow:
      s = slow(random, index);
      break;
    case FieldClass::kDeadBands:
      s = dead_band(random, index);
      break;
    case FieldClass::kSteps:
      s = steps(random, index);
      break;
    case FieldClass::kStations:
      s = station(random, draw.storm_from, draw.storm_to);
      break;
  }
  s.name = std::string(enum_name(field_class)) + "-" + std::to_string(index);
  s.power.max_input = s.actuator.max;
  std::stable_sort(s.events.begin(), s.events.end(),
                   [](const ScheduledChange& a, const ScheduledChange& b) { return a.t < b.t; });
  return draw;
}

}  // namespace

Scenario field_scenario(FieldClass field_class, std::mt19937_64& random, std::size_t index) {
  return field_draw(field_class, random, index).scenario;
}

Scenario field_scenario_of(FieldClass field_class, std::uint64_t seed, std::size_t index) {
  std::mt19937_64 random(seed);
  for (std::size_t i = 0; i < index; ++i) static_cast<void>(field_scenario(field_class, random, i));
  return field_scenario(field_class, random, index);
}

bool FieldCase::out_of_band_met() const {
  return out_of_band <= onoff_out_of_band + std::max(60.0, 0.02 * duration);
}

bool FieldCase::excursion_met() const {
  return max_excursion_band <= std::max(0.25, onoff_max_excursion_band + 0.1);
}

bool FieldCase::met() const {
  return out_of_band_met() && excursion_met() && ended_constant_in_band && spurious_exits == 0 &&
         energy_ratio <= 1.0 && relearns_after_pump_change == 0 && assists_outside_storm == 0;
}

FieldSummary run_field_sweep(FieldClass field_class, std::size_t count, std::uint64_t seed) {
  std::mt19937_64 random(seed);
  FieldSummary summary;
  summary.field_class = field_class;
  summary.seed = seed;
  for (std::size_t i = 0; i < count; ++i) {
    const Draw draw = field_draw(field_class, random, i);
    const Scenario& s = draw.scenario;
    const RunResult adaptive = run(s, ControllerKind::kAdaptive);
    const RunResult onoff = run(s, ControllerKind::kOnOff);
    FieldCase c;
    c.index = i;
    c.duration = s.duration;
    c.out_of_band = adaptive.out_of_band;
    c.onoff_out_of_band = onoff.out_of_band;
    c.max_excursion_band = adaptive.max_excursion_band;
    c.onoff_max_excursion_band = onoff.max_excursion_band;
    c.energy_ratio = adaptive.energy_J / onoff.energy_J;
    c.ended_constant_in_band = adaptive.ended_constant && adaptive.ended_in_band;
    c.spurious_exits = adaptive.spurious_exits;
    c.envelope_interventions = adaptive.envelope_interventions;
    c.time_to_constant = adaptive.time_to_constant.value_or(kNever);
    c.recovery = recovery_after_first_change(s, adaptive);
    c.flows = adaptive.flows;
    for (const auto& d : adaptive.diagnoses) c.diagnoses.push_back(d.condition);
    if (adaptive.station) {
      const StationResult& station = *adaptive.station;
      c.relearns_after_pump_change = station.relearns_after_pump_change;
      c.alternations = station.alternations;
      c.failovers = station.failovers;
      c.pumps = s.station ? s.station->pumps.size() : 1;
      for (const Seconds at : station.assist_starts) {
        c.assists_outside_storm += at >= draw.storm_from && at <= draw.storm_to ? 0U : 1U;
      }
    }
    Scenario without = s;
    without.controller.envelope = false;
    const RunResult seed_timeouts = run(without, ControllerKind::kAdaptive);
    c.without_envelope_out_of_band = seed_timeouts.out_of_band;
    c.without_envelope_excursion_band = seed_timeouts.max_excursion_band;
    summary.cases.push_back(c);
  }
  return summary;
}

namespace {

// How many draws missed each figure.
struct Misses {
  std::size_t out_of_band = 0;
  std::size_t excursion = 0;
  std::size_t ended = 0;
  std::size_t spurious = 0;
  std::size_t energy = 0;
  std::size_t pump_change_relearns = 0;
  std::size_t assists_outside_storm = 0;

  void add(const FieldCase& c) {
    pump_change_relearns += c.relearns_after_pump_change == 0 ? 0U : 1U;
    assists_outside_storm += c.assists_outside_storm == 0 ? 0U : 1U;
    out_of_band += c.out_of_band_met() ? 0U : 1U;
    excursion += c.excursion_met() ? 0U : 1U;
    ended += c.ended_constant_in_band ? 0U : 1U;
    spurious += c.spurious_exits == 0 ? 0U : 1U;
    energy += c.energy_ratio <= 1.0 ? 0U : 1U;
  }
};

nlohmann::json failure(const FieldCase& c) {
  return {{"index", c.index},
          {"out_of_band_s", c.out_of_band},
          {"onoff_out_of_band_s", c.onoff_out_of_band},
          {"max_excursion_band", c.max_excursion_band},
          {"ended_constant_in_band", c.ended_constant_in_band},
          {"spurious_exits", c.spurious_exits},
          {"energy_ratio", c.energy_ratio},
          {"relearns_after_pump_change", c.relearns_after_pump_change},
          {"assists_outside_storm", c.assists_outside_storm}};
}

nlohmann::json to_json(const Misses& m) {
  return {{"out_of_band", m.out_of_band},
          {"excursion", m.excursion},
          {"ended_constant_in_band", m.ended},
          {"spurious_exits", m.spurious},
          {"energy", m.energy},
          {"relearn_after_pump_change", m.pump_change_relearns},
          {"assist_outside_storm", m.assists_outside_storm}};
}

// A class with stations: each station size's runs, draws that met every figure, and misses.
nlohmann::json by_pumps(const FieldSummary& summary) {
  struct Size {
    std::size_t runs = 0;
    std::size_t met = 0;
    Misses missed;
  };
  std::map<std::size_t, Size> sizes;
  for (const auto& c : summary.cases) {
    if (c.pumps < 2) continue;
    Size& size = sizes[c.pumps];
    ++size.runs;
    size.met += c.met() ? 1U : 0U;
    size.missed.add(c);
  }
  nlohmann::json out = nlohmann::json::object();
  for (const auto& [pumps, size] : sizes) {
    out[std::to_string(pumps)] = {
        {"runs", size.runs}, {"met", size.met}, {"missed", to_json(size.missed)}};
  }
  return out;
}

double badness(const FieldCase& c) {
  return c.max_excursion_band + (c.out_of_band - c.onoff_out_of_band) / c.duration;
}

}  // namespace

nlohmann::json diagnosis_summary(const FieldSummary& summary) {
  std::vector<std::vector<std::string>> per_run;
  per_run.reserve(summary.cases.size());
  for (const auto& c : summary.cases) per_run.push_back(c.diagnoses);
  return diagnosis_summary(per_run);
}

FieldCase FieldCase::without_envelope() const {
  FieldCase without = *this;
  without.out_of_band = without_envelope_out_of_band;
  without.max_excursion_band = without_envelope_excursion_band;
  return without;
}

nlohmann::json to_json(const FieldSummary& summary) {
  std::size_t met = 0;
  Misses missed;
  Misses missed_without;
  std::vector<double> recovery_ratios;
  const FieldCase* slowest_recovery = nullptr;
  const FieldCase* worst = nullptr;
  nlohmann::json failures = nlohmann::json::array();
  FlowErrors flows;
  for (const auto& c : summary.cases) {
    flows.add(c.flows);
    met += c.met() ? 1U : 0U;
    missed.add(c);
    missed_without.add(c.without_envelope());
    if (std::isfinite(c.recovery) && std::isfinite(c.time_to_constant)) {
      recovery_ratios.push_back(c.recovery / c.time_to_constant);
      if (slowest_recovery == nullptr ||
          c.recovery / c.time_to_constant >
              slowest_recovery->recovery / slowest_recovery->time_to_constant) {
        slowest_recovery = &c;
      }
    }
    if (worst == nullptr || badness(c) > badness(*worst)) worst = &c;
    if (!c.met() && failures.size() < 40) failures.push_back(failure(c));
  }
  std::sort(recovery_ratios.begin(), recovery_ratios.end());
  nlohmann::json out;
  out["class"] = enum_name(summary.field_class);
  out["seed"] = summary.seed;
  out["runs"] = summary.cases.size();
  out["met"] = met;
  out["met_fraction"] = summary.cases.empty()
                            ? 0.0
                            : static_cast<double>(met) / static_cast<double>(summary.cases.size());
  out["missed"] = to_json(missed);
  if (auto sizes = by_pumps(summary); !sizes.empty()) out["by_pumps"] = std::move(sizes);
  out["missed_without_envelope"] = {{"out_of_band", missed_without.out_of_band},
                                    {"excursion", missed_without.excursion}};
  out["recovery_over_first_learning"] =
      recovery_ratios.empty()
          ? nlohmann::json(nullptr)
          : nlohmann::json({{"median", recovery_ratios[recovery_ratios.size() / 2]},
                            {"max", recovery_ratios.back()},
                            {"max_index", slowest_recovery->index}});
  if (worst != nullptr) {
    out["worst"] = {{"index", worst->index},
                    {"max_excursion_band", worst->max_excursion_band},
                    {"out_of_band_s", worst->out_of_band},
                    {"onoff_out_of_band_s", worst->onoff_out_of_band}};
  }
  out["flows"] = flows.to_json();
  out["failures"] = std::move(failures);
  return out;
}

}  // namespace abcd::sim
