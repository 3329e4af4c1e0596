#include "abcd/sim/report.hpp"

#include <algorithm>
#include <array>
#include <cstdio>
#include <string>

namespace abcd::sim {
namespace {

// printf-style formatting into a string (libstdc++ 12 has no std::format).
template <typename... Args>
std::string formatted(const char* format, Args... args) {
  std::array<char, 256> buffer{};
  const int length = std::snprintf(buffer.data(), buffer.size(), format, args...);
  if (length < 0) return {};
  return {buffer.data(), std::min(static_cast<std::size_t>(length), buffer.size() - 1)};
}

nlohmann::json optional_number(const std::optional<double>& value) {
  return value ? nlohmann::json(*value) : nlohmann::json(nullptr);
}

// The estimates next to the truth, in the plant's level units per second.
void print_flows(std::ostream& out, const FlowAccuracy& flows) {
  out << formatted("%-10s %s flow %.4f/s (truth %.4f/s, error mean %.1f %%, max %.1f %%)\n", "",
                   "external", flows.external_flow_estimate, flows.external_flow_truth,
                   100.0 * flows.external_flow_mean_error, 100.0 * flows.external_flow_max_error)
      << formatted(
             "%-10s pump flow error mean %.1f %%, max %.1f %%; capacity %.4f/s (truth %.4f/s)\n",
             "", 100.0 * flows.pump_flow_mean_error, 100.0 * flows.pump_flow_max_error,
             flows.pump_capacity_estimate, flows.pump_capacity_truth);
  const auto volume_error = flows.pumped_volume_error();
  out << formatted("%-10s pumped %.2f bands (truth %.2f, error %+.1f %%)\n", "",
                   flows.pumped_volume_estimate, flows.pumped_volume_truth,
                   volume_error ? 100.0 * *volume_error : 0.0);
}

void print_station(std::ostream& out, const StationResult& station) {
  out << formatted(
      "%-10s station: %llu alternations, %llu failovers, %llu assists (%.0f s), %llu exercises, "
      "%llu first duties, %llu relearns after a change of pump\n",
      "", static_cast<unsigned long long>(station.alternations),
      static_cast<unsigned long long>(station.failovers),
      static_cast<unsigned long long>(station.assists), station.assist_time,
      static_cast<unsigned long long>(station.exercises),
      static_cast<unsigned long long>(station.first_duties),
      static_cast<unsigned long long>(station.relearns_after_pump_change));
  for (const PumpRun& pump : station.pumps) {
    const std::string dead =
        station.learns_pumps
            ? formatted(", dead input %.3f (%struth %.3f)", pump.dead_input,
                        pump.dead_input_assumed ? "assumed; " : "", pump.dead_input_truth)
            : std::string();
    out << formatted("%-10s   %s: %llu starts, %.0f s run%s%s\n", "", pump.name.c_str(),
                     static_cast<unsigned long long>(pump.starts), pump.run_time, dead.c_str(),
                     pump.faulted ? ", faulted" : "");
  }
}

}  // namespace

nlohmann::json to_json(const StationResult& station) {
  nlohmann::json pumps = nlohmann::json::array();
  for (const PumpRun& pump : station.pumps) {
    pumps.push_back({{"name", pump.name},
                     {"starts", pump.starts},
                     {"run_s", pump.run_time},
                     {"dead_input", pump.dead_input},
                     {"dead_input_assumed", pump.dead_input_assumed},
                     {"dead_input_truth", pump.dead_input_truth},
                     {"faulted", pump.faulted}});
  }
  nlohmann::json duty = nlohmann::json::array();
  for (const auto& change : station.duty_changes) {
    duty.push_back({{"t", change.t}, {"pump", change.pump}});
  }
  return {{"pumps", std::move(pumps)},
          {"duty_changes", std::move(duty)},
          {"alternations", station.alternations},
          {"failovers", station.failovers},
          {"assists", station.assists},
          {"exercises", station.exercises},
          {"assist_s", station.assist_time},
          {"assist_starts_s", station.assist_starts},
          {"first_duties", station.first_duties},
          {"relearns_after_pump_change", station.relearns_after_pump_change}};
}

nlohmann::json limit_episodes(const FlowAccuracy& flows) {
  nlohmann::json out = nlohmann::json::array();
  for (const LimitEpisode& e : flows.limit_episodes) {
    out.push_back({{"forecast_made_s", e.forecast_made},
                   {"forecast_arrival_s", e.forecast_arrival},
                   {"reached_s", optional_number(e.reached_at)},
                   {"relative_error", optional_number(e.relative_error())}});
  }
  return out;
}

nlohmann::json to_json(const FlowAccuracy& flows) {
  return {{"compared_s", flows.compared_time},
          {"unseen_change_s", flows.unseen_change_time},
          {"external_flow_mean_error", flows.external_flow_mean_error},
          {"external_flow_max_error", flows.external_flow_max_error},
          {"pump_flow_mean_error", flows.pump_flow_mean_error},
          {"pump_flow_max_error", flows.pump_flow_max_error},
          {"pumped_volume_bands", flows.pumped_volume_estimate},
          {"pumped_volume_truth_bands", flows.pumped_volume_truth},
          {"pumped_volume_error", optional_number(flows.pumped_volume_error())},
          {"capacity_changed_at_s", optional_number(flows.capacity_changed_at)},
          {"capacity_warning_at_s", optional_number(flows.capacity_warning_at)},
          {"capacity_warning_cycles", flows.capacity_warning_cycles
                                          ? nlohmann::json(*flows.capacity_warning_cycles)
                                          : nlohmann::json(nullptr)},
          {"false_capacity_warning", flows.false_capacity_warning()},
          {"limit_episodes", limit_episodes(flows)},
          {"limits_reached_unforecast", flows.limits_reached_unforecast}};
}

const RunResult* Comparison::find(const std::string& controller) const {
  for (const auto& run : runs) {
    if (run.controller == controller) return &run;
  }
  return nullptr;
}

nlohmann::json to_json(const Comparison& comparison) {
  nlohmann::json out;
  out["scenario"] = comparison.scenario->name;
  out["duration_s"] = comparison.scenario->duration;
  const RunResult* onoff = comparison.find("onoff");
  nlohmann::json controllers = nlohmann::json::object();
  for (const auto& run : comparison.runs) {
    nlohmann::json c;
    c["energy_J"] = run.energy_J;
    c["energy_ratio_to_onoff"] = onoff != nullptr && onoff->energy_J > 0.0
                                     ? nlohmann::json(run.energy_J / onoff->energy_J)
                                     : nlohmann::json(nullptr);
    c["output_changes"] = run.output_changes;
    c["output_changes_in_constant"] = run.output_changes_in_constant;
    c["pump_starts"] = run.pump_starts;
    c["time_to_constant_s"] = optional_number(run.time_to_constant);
    c["cycles_to_constant"] =
        run.cycles_to_constant ? nlohmann::json(*run.cycles_to_constant) : nlohmann::json(nullptr);
    c["constant_output_fraction"] = run.constant_output_fraction();
    c["level_rms_error_constant"] = optional_number(run.level_rms_error_constant());
    c["out_of_band_s"] = run.out_of_band;
    c["longest_out_of_band_s"] = run.longest_out_of_band;
    c["max_excursion_band"] = run.max_excursion_band;
    c["envelope_interventions"] = run.envelope_interventions;
    c["spurious_exits"] = run.spurious_exits;
    c["spurious_exit_times_s"] = run.spurious_exit_times;
    c["ended_in_band"] = run.ended_in_band;
    c["longest_half_cycle_s"] = run.longest_half_cycle;
    c["blind_constant_s"] = run.blind_constant;
    c["alarm_s"] = run.alarm_time;
    c["relearns"] = run.relearns;
    c["resets"] = run.resets;
    c["settle_errors"] = run.settle_errors;
    if (run.learned) {
      c["learned"] = {
          {"mu", run.learned->mu_star},
          {"delta", run.learned->delta_star},
          {"T", run.learned->integrating() ? nlohmann::json(nullptr)
                                           : nlohmann::json(run.learned->time_constant)},
          {"dead_input", run.learned->dead_input}};
    } else {
      c["learned"] = nullptr;
    }
    if (run.flows) c["flows"] = to_json(*run.flows);
    if (run.station) c["station"] = to_json(*run.station);
    // Only where something was named, so that a clean run's object is what it always was.
    if (!run.diagnoses.empty()) {
      nlohmann::json diagnoses = nlohmann::json::array();
      for (const auto& d : run.diagnoses) {
        diagnoses.push_back({{"t", d.t}, {"condition", d.condition}, {"cause", d.cause}});
      }
      c["diagnoses"] = std::move(diagnoses);
    }
    nlohmann::json events = nlohmann::json::array();
    for (const auto& e : run.events) {
      events.push_back({{"t", e.t}, {"phase", e.phase}, {"mu", e.mu}, {"delta", e.delta}});
    }
    c["events"] = std::move(events);
    controllers[run.controller] = std::move(c);
  }
  out["controllers"] = std::move(controllers);
  return out;
}

void print_table(std::ostream& out, const Comparison& comparison) {
  const RunResult* onoff = comparison.find("onoff");
  out << "scenario: " << comparison.scenario->name << " (" << comparison.scenario->duration
      << " s)\n"
      << formatted("%-10s %12s %8s %9s %8s %12s %10s %10s %9s %8s\n", "controller", "energy_kWh",
                   "ratio", "changes", "starts", "constant_s", "const_%", "outband_s", "excursion",
                   "blind_s");
  for (const auto& run : comparison.runs) {
    const double ratio = onoff != nullptr ? run.energy_J / onoff->energy_J : 0.0;
    const std::string constant =
        run.time_to_constant ? std::to_string(static_cast<long>(*run.time_to_constant)) : "-";
    out << formatted("%-10s %12.4f %8.3f %9llu %8llu %12s %10.1f %10.1f %9.3f %8.1f\n",
                     run.controller.c_str(), run.energy_J / 3.6e6, ratio,
                     static_cast<unsigned long long>(run.output_changes),
                     static_cast<unsigned long long>(run.pump_starts), constant.c_str(),
                     100.0 * run.constant_output_fraction(), run.out_of_band,
                     run.max_excursion_band, run.blind_constant);
    if (run.learned) {
      out << formatted("%-10s learned mu* = %.3f, delta* = %.3f, T = %.1f s", "",
                       run.learned->mu_star, run.learned->delta_star, run.learned->time_constant);
      if (run.learned->dead_input > 0.0) {
        out << formatted(", dead input = %.3f", run.learned->dead_input);
      }
      out << '\n';
    }
    if (run.flows && run.flows->compared_time > 0.0) print_flows(out, *run.flows);
    if (run.station) print_station(out, *run.station);
    if (run.alarm_time > 0.0) {
      out << formatted("%-10s an alarm float held the output for %.1f s\n", "", run.alarm_time);
    }
    for (const auto& d : run.diagnoses) {
      out << formatted("%-10s diagnosis at %.1f s: %s: ", "", d.t, d.condition.c_str()) << d.cause
          << '\n';
    }
  }
}

void write_trace_csv(std::ostream& out, const Comparison& comparison) {
  out << "controller,t,y,u,s1,s2,phase,mu,delta,power_W,energy_J\n";
  for (const auto& run : comparison.runs) {
    for (const auto& p : run.trace) {
      out << run.controller << ',' << p.t << ',' << p.level << ',' << p.output << ','
          << (p.lower ? 1 : 0) << ',' << (p.upper ? 1 : 0) << ',' << p.phase << ',' << p.mu << ','
          << p.delta << ',' << p.power_W << ',' << p.energy_J << '\n';
    }
  }
}

}  // namespace abcd::sim
