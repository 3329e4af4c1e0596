#include "abcd/sim/sweep.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "abcd/sim/simulator.hpp"

namespace abcd::sim {
namespace {

constexpr double kCentre = 1000.0;
constexpr std::uint64_t kCycleLimit = 10;

Seconds onoff_cycle(Seconds T, double k, double z, double low, double high,
                    const ActuatorRange& range, double dead_input) {
  const double top = k * range.max + z;
  const double bottom = k * std::max(range.min, dead_input) + z;
  return T * (std::log((top - low) / (top - high)) + std::log((high - bottom) / (low - bottom)));
}

// The emptying plant whose level is the filling one's mirrored about the band centre: the
// same switching points, the same disturbance, seen from the other side of the pump.
Scenario as_emptying(Scenario s) {
  const auto mirror = [](double level) { return 2.0 * kCentre - level; };
  s.plant.duty = Duty::kEmpty;
  const plant::SwitchPoint lower = s.lower;
  s.lower = {mirror(s.upper.setpoint), s.upper.hysteresis};
  s.upper = {mirror(lower.setpoint), lower.hysteresis};
  s.plant.offset = mirror(s.plant.offset);
  s.plant.initial_level = mirror(s.plant.initial_level);
  for (auto& change : s.events) {
    for (auto& [name, value] : change.parameters) {
      if (name == "z") value = mirror(value);
    }
  }
  return s;
}

}  // namespace

double uniform(std::mt19937_64& random, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(random);
}

double log_uniform(std::mt19937_64& random, double lo, double hi) {
  return std::exp(uniform(random, std::log(lo), std::log(hi)));
}

bool controllable(double mu_star, double delta_star, const ActuatorRange& range,
                  double dead_input) {
  return delta_star <=
         0.8 * std::min(mu_star - std::max(range.min, dead_input), range.max - mu_star);
}

Scenario random_scenario(std::mt19937_64& random, std::size_t index, Duty duty) {
  Scenario s;
  s.name = "sweep-" + std::string(enum_name(duty)) + "-" + std::to_string(index);
  s.actuator = {0.0, 10.0};
  const Seconds T = log_uniform(random, 5.0, 500.0);
  const double k = log_uniform(random, 0.5, 50.0);
  const double mu_star = uniform(random, 1.5, 8.5);
  // A third of the pumps move nothing below a dead input that nobody configured.
  const bool dead_band = std::uniform_int_distribution<int>(0, 2)(random) == 0;
  const double dead_input = dead_band ? uniform(random, 0.2, 0.6) * mu_star : 0.0;
  const double delta_star =
      uniform(random, 0.1, 0.7) * std::min(mu_star - dead_input, s.actuator.max - mu_star);
  const double span = 2.0 * k * delta_star;
  const double z = kCentre - k * mu_star;
  const double low = kCentre - 0.5 * span;
  const double high = kCentre + 0.5 * span;
  s.lower.hysteresis = uniform(random, 0.0, 0.1) * span;
  s.upper.hysteresis = uniform(random, 0.0, 0.1) * span;
  s.lower.setpoint = low + s.lower.hysteresis;
  s.upper.setpoint = high - s.upper.hysteresis;
  s.plant.model = PlantModel::kFirstOrder;
  s.plant.time_constant = T;
  s.plant.gain = k;
  // z is the level the linear part would give at u = 0; the plant's own offset is the level
  // with the pump stopped, k·d higher.
  s.plant.dead_input = dead_input;
  s.plant.offset = z + k * dead_input;
  s.plant.initial_level = uniform(random, low - span, high + span);

  // A disturbance that on-off control still rejects.
  double k_after = k;
  double z_after = z;
  for (int attempt = 0; attempt < 100; ++attempt) {
    const int kind = std::uniform_int_distribution<int>(0, 2)(random);
    k_after = kind == 0 ? k : k * log_uniform(random, 0.7, 1.4);
    z_after = kind == 1 ? z : z + uniform(random, -1.5, 1.5) * span;
    if (controllable((kCentre - z_after) / k_after, span / (2.0 * k_after), s.actuator,
                     dead_input)) {
      break;
    }
    k_after = k;
    z_after = z;
  }
  const Seconds before = onoff_cycle(T, k, z, low, high, s.actuator, dead_input);
  const Seconds after = onoff_cycle(T, k_after, z_after, low, high, s.actuator, dead_input);
  ScheduledChange change;
  change.t = uniform(random, 25.0, 35.0) * before;
  if (k_after != k) change.parameters.emplace_back("k", k_after);
  if (z_after != z || (k_after != k && dead_band)) {
    change.parameters.emplace_back("z", z_after + k_after * dead_input);
  }
  if (!change.parameters.empty()) s.events.push_back(change);
  s.duration = change.t + 40.0 * std::max(before, after);
  s.power.max_input = s.actuator.max;
  return duty == Duty::kEmpty ? as_emptying(std::move(s)) : s;
}

SweepSummary run_sweep(std::size_t count, std::uint64_t seed, Duty duty) {
  std::mt19937_64 random(seed);
  SweepSummary summary;
  summary.duty = duty;
  for (std::size_t i = 0; i < count; ++i) {
    const Scenario scenario = random_scenario(random, i, duty);
    const RunResult adaptive = run(scenario, ControllerKind::kAdaptive);
    const RunResult onoff = run(scenario, ControllerKind::kOnOff);
    SweepCase c;
    c.index = i;
    const Seconds disturbance = scenario.events.empty() ? kNever : scenario.events.front().t;
    c.reached_constant = adaptive.cycles_to_constant &&
                         *adaptive.cycles_to_constant <= kCycleLimit &&
                         *adaptive.time_to_constant < disturbance;
    c.cycles_to_constant = adaptive.cycles_to_constant.value_or(0);
    c.time_to_constant = adaptive.time_to_constant.value_or(0.0);
    c.longest_out_of_band = adaptive.longest_out_of_band;
    c.onoff_longest_half_cycle = onoff.longest_half_cycle;
    c.lost_control = adaptive.longest_out_of_band > 2.0 * onoff.longest_half_cycle;
    c.livelock = !adaptive.ended_constant;
    c.energy_ratio = adaptive.energy_J / onoff.energy_J;
    c.blind = adaptive.blind_constant;
    c.flows = adaptive.flows;
    for (const auto& d : adaptive.diagnoses) c.diagnoses.push_back(d.condition);
    ++summary.runs;
    summary.reached_constant += c.reached_constant ? 1 : 0;
    summary.lost_control += c.lost_control ? 1 : 0;
    summary.livelocks += c.livelock ? 1 : 0;
    summary.blind_runs += c.blind > 0.0 ? 1 : 0;
    summary.cases.push_back(c);
  }
  return summary;
}

nlohmann::json to_json(const SweepSummary& summary) {
  std::vector<double> cycles;
  std::vector<double> times;
  std::vector<double> ratios;
  nlohmann::json failures = nlohmann::json::array();
  FlowErrors flows;
  for (const auto& c : summary.cases) {
    flows.add(c.flows);
    if (c.reached_constant) {
      cycles.push_back(static_cast<double>(c.cycles_to_constant));
      times.push_back(c.time_to_constant);
    }
    ratios.push_back(c.energy_ratio);
    if (!c.reached_constant || c.lost_control || c.livelock || c.blind > 0.0) {
      failures.push_back({{"index", c.index},
                          {"reached_constant", c.reached_constant},
                          {"cycles_to_constant", c.cycles_to_constant},
                          {"lost_control", c.lost_control},
                          {"livelock", c.livelock},
                          {"blind_s", c.blind},
                          {"longest_out_of_band_s", c.longest_out_of_band},
                          {"onoff_longest_half_cycle_s", c.onoff_longest_half_cycle}});
    }
  }
  const auto median = [](std::vector<double> v) {
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  const auto maximum = [](const std::vector<double>& v) {
    return v.empty() ? 0.0 : *std::max_element(v.begin(), v.end());
  };
  nlohmann::json out;
  out["duty"] = enum_name(summary.duty);
  out["runs"] = summary.runs;
  out["reached_constant_within_10_cycles"] = summary.reached_constant;
  out["reached_constant_fraction"] =
      summary.runs > 0
          ? static_cast<double>(summary.reached_constant) / static_cast<double>(summary.runs)
          : 0.0;
  out["cycles_to_constant"] = {{"median", median(cycles)}, {"max", maximum(cycles)}};
  out["time_to_constant_s"] = {{"median", median(times)}, {"max", maximum(times)}};
  out["energy_ratio_to_onoff_median"] = median(ratios);
  out["lost_control"] = summary.lost_control;
  out["livelocks"] = summary.livelocks;
  out["blind_runs"] = summary.blind_runs;
  double blind = 0.0;
  for (const auto& c : summary.cases) blind += c.blind;
  out["blind_s"] = blind;
  out["flows"] = flows.to_json();
  out["failures"] = std::move(failures);
  return out;
}

nlohmann::json diagnosis_summary(const std::vector<std::vector<std::string>>& per_run) {
  std::size_t named_runs = 0;
  nlohmann::json named = nlohmann::json::object();
  for (const auto& names : per_run) {
    named_runs += names.empty() ? 0U : 1U;
    for (const auto& name : names) named[name] = named.value(name, 0) + 1;
  }
  return {{"runs", per_run.size()}, {"runs_named", named_runs}, {"named", std::move(named)}};
}

nlohmann::json diagnosis_summary(const SweepSummary& summary) {
  std::vector<std::vector<std::string>> per_run;
  per_run.reserve(summary.cases.size());
  for (const auto& c : summary.cases) per_run.push_back(c.diagnoses);
  return diagnosis_summary(per_run);
}

std::vector<SweepSummary> run_sweeps(std::size_t count, std::uint64_t seed) {
  return {run_sweep(count, seed, Duty::kFill), run_sweep(count, seed, Duty::kEmpty)};
}

nlohmann::json to_json(const std::vector<SweepSummary>& summaries) {
  nlohmann::json out;
  std::size_t runs = 0;
  std::size_t reached = 0;
  std::size_t lost = 0;
  std::size_t livelocks = 0;
  std::size_t blind_runs = 0;
  nlohmann::json duties = nlohmann::json::object();
  for (const auto& summary : summaries) {
    runs += summary.runs;
    reached += summary.reached_constant;
    lost += summary.lost_control;
    livelocks += summary.livelocks;
    blind_runs += summary.blind_runs;
    duties[std::string(enum_name(summary.duty))] = to_json(summary);
  }
  out["runs"] = runs;
  out["reached_constant_within_10_cycles"] = reached;
  out["reached_constant_fraction"] =
      runs > 0 ? static_cast<double>(reached) / static_cast<double>(runs) : 0.0;
  out["lost_control"] = lost;
  out["livelocks"] = livelocks;
  out["blind_runs"] = blind_runs;
  out["duties"] = std::move(duties);
  return out;
}

}  // namespace abcd::sim
