// abcd-sim: the offline closed-loop simulator (docs/simulator.md).
#include <CLI/CLI.hpp>
#include <charconv>
#include <fstream>
#include <iostream>

#include "abcd/programs/exit_codes.hpp"
#include "abcd/sim/field_sweep.hpp"
#include "abcd/sim/plot.hpp"
#include "abcd/sim/report.hpp"
#include "abcd/sim/simulator.hpp"
#include "abcd/sim/sweep.hpp"

namespace {

using abcd::programs::kExitUsage;

// The names of an option's choices, and "all".
template <typename Names>
std::vector<std::string> choices_and_all(const Names& names) {
  std::vector<std::string> choices;
  choices.reserve(names.size() + 1);
  for (const auto& entry : names) choices.emplace_back(entry.name);
  choices.emplace_back("all");
  return choices;
}

std::vector<std::string> controller_choices() {
  return choices_and_all(abcd::sim::kControllerKindNames);
}

std::vector<std::string> field_class_choices() {
  return choices_and_all(abcd::sim::kFieldClassNames);
}

// The field classes asked for, each as its JSON summary; a line each on `table` if given.
// With `diagnoses`, each class's diagnosis summary goes there under the class's name.
nlohmann::json field_sweeps(const std::vector<std::string>& names, std::size_t count,
                            std::uint64_t seed, std::ostream* table,
                            nlohmann::json* diagnoses = nullptr) {
  nlohmann::json out = nlohmann::json::object();
  for (const auto& entry : abcd::sim::kFieldClassNames) {
    const std::string name(entry.name);
    if (std::find(names.begin(), names.end(), name) == names.end() &&
        std::find(names.begin(), names.end(), "all") == names.end()) {
      continue;
    }
    const auto summary = abcd::sim::run_field_sweep(entry.value, count, seed);
    if (diagnoses != nullptr) (*diagnoses)[name] = abcd::sim::diagnosis_summary(summary);
    auto r = abcd::sim::to_json(summary);
    if (table != nullptr) {
      *table << name << ": " << r["runs"] << " runs, " << r["met"] << " met every figure; missed "
             << r["missed"].dump() << "; recovery/first learning "
             << r["recovery_over_first_learning"].dump() << "; worst " << r["worst"].dump();
      if (r.contains("by_pumps")) *table << "; by pumps " << r["by_pumps"].dump();
      *table << '\n';
    }
    out[name] = std::move(r);
  }
  return out;
}

// CLASS:INDEX of --sweep's field classes, drawn again from --seed; nullopt (and a message on
// stderr) for anything else.
std::optional<abcd::sim::Scenario> draw_of(const std::string& draw, std::uint64_t seed) {
  const auto colon = draw.find(':');
  const auto field_class = abcd::enum_from_name<abcd::sim::FieldClass>(draw.substr(0, colon));
  std::size_t index = 0;
  const char* digits = colon == std::string::npos ? nullptr : draw.c_str() + colon + 1;
  const char* end = draw.c_str() + draw.size();
  const bool numbered = digits != nullptr && digits != end &&
                        std::from_chars(digits, end, index) == std::from_chars_result{end, {}};
  if (!field_class || !numbered) {
    std::cerr << "abcd-sim: --draw " << draw << ": expected CLASS:INDEX, CLASS one of "
              << CLI::detail::join(abcd::sim::kFieldClassNames,
                                   [](const auto& e) { return e.name; })
              << " and INDEX a number\n";
    return std::nullopt;
  }
  return abcd::sim::field_scenario_of(*field_class, seed, index);
}

// --sweep: the duties' and the field classes' summaries, as a table or one JSON object. With
// `diagnoses`, the runs whose float diagnosis named anything too (each a false report).
void print_sweep(std::size_t sweep, std::uint64_t seed, const std::vector<std::string>& classes,
                 bool json, bool diagnoses) {
  const auto sweeps = abcd::sim::run_sweeps(sweep, seed);
  auto report = abcd::sim::to_json(sweeps);
  nlohmann::json named = nlohmann::json::object();
  for (const auto& summary : sweeps) {
    named[std::string(abcd::enum_name(summary.duty))] = abcd::sim::diagnosis_summary(summary);
  }
  report["classes"] =
      field_sweeps(classes, sweep, seed, json ? nullptr : &std::cout, diagnoses ? &named : nullptr);
  // Only when asked, so that the sweep's report stays what it was.
  if (diagnoses) report["diagnoses"] = named;
  if (json) {
    std::cout << report.dump(2) << '\n';
    return;
  }
  for (const auto& [duty, r] : report["duties"].items()) {
    std::cout << duty << ": " << r["runs"] << " runs, " << r["reached_constant_within_10_cycles"]
              << " at constant output within 10 cycles, cycles to constant (median, max) "
              << r["cycles_to_constant"]["median"] << ", " << r["cycles_to_constant"]["max"]
              << ", lost control " << r["lost_control"] << ", livelocks " << r["livelocks"]
              << ", blind " << r["blind_s"] << " s" << '\n';
  }
  if (!diagnoses) return;
  for (const auto& [group, d] : named.items()) {
    std::cout << "diagnosis, " << group << ": " << d["runs"] << " runs, " << d["runs_named"]
              << " named a float or valve condition " << d["named"].dump() << '\n';
  }
}

int simulate(const abcd::sim::Scenario& scenario, const std::string& which, bool json,
             const std::string& trace_path, const std::string& plot_path) {
  using abcd::sim::ControllerKind;
  abcd::sim::RunOptions options;
  options.trace = !trace_path.empty() || !plot_path.empty();
  options.trace_interval = std::max(0.1, scenario.duration / 5000.0);

  const auto chosen = abcd::enum_from_name<ControllerKind>(which);  // empty: all
  std::vector<ControllerKind> kinds;
  if (!chosen || chosen == ControllerKind::kAdaptive) kinds.push_back(ControllerKind::kAdaptive);
  kinds.push_back(ControllerKind::kOnOff);  // always: the energy ratios refer to it
  if (!chosen || chosen == ControllerKind::kPi) kinds.push_back(ControllerKind::kPi);

  abcd::sim::Comparison comparison{&scenario, {}};
  for (const auto kind : kinds) comparison.runs.push_back(abcd::sim::run(scenario, kind, options));
  if (!trace_path.empty()) {
    std::ofstream out(trace_path);
    abcd::sim::write_trace_csv(out, comparison);
    if (!out) throw std::runtime_error("cannot write trace file " + trace_path);
  }
  if (!plot_path.empty()) abcd::sim::plot_comparison(comparison, plot_path);
  if (json) {
    std::cout << abcd::sim::to_json(comparison).dump(2) << '\n';
  } else {
    abcd::sim::print_table(std::cout, comparison);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "abcd-sim: closed-loop simulation of the adaptive two-switch controller against "
      "on-off and PI control"};
  app.set_version_flag("--version", "abcd-sim " ABCD_VERSION);
  std::string scenario;
  std::string controller = "all";
  bool json = false;
  std::string trace;
  std::string plot;
  std::size_t sweep = 0;
  std::uint64_t seed = 1;
  std::vector<std::string> classes;
  std::string draw;
  app.add_option("scenario", scenario, "scenario YAML file")->check(CLI::ExistingFile);
  app.add_option("--controller", controller, "which controller to run")
      ->check(CLI::IsMember(controller_choices()));
  app.add_flag("--json", json, "print one JSON object instead of a table");
  app.add_option("--trace", trace, "write y, u, s1, s2, phase, mu, delta over time as CSV");
  app.add_option("--plot", plot, "draw the seed's figures 4 and 5 into a PNG (needs gnuplot)");
  app.add_option("--sweep", sweep,
                 "run N random first-order plants of each duty with disturbances");
  app.add_option("--seed", seed, "random seed of --sweep");
  bool diagnoses = false;
  app.add_flag("--diagnoses", diagnoses,
               "with --sweep: also count the runs whose float diagnosis named a condition "
               "(none has a fault: each is a false report)");
  app.add_option("--class", classes,
                 "with --sweep: also these field classes (towers, pits, slow, dead-bands, steps)")
      ->check(CLI::IsMember(field_class_choices()));
  app.add_option("--draw", draw,
                 "run one draw of a field class, CLASS:INDEX (with --seed), as a scenario");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : kExitUsage;
  }
  try {
    if (sweep > 0) {
      print_sweep(sweep, seed, classes, json, diagnoses);
      return 0;
    }
    if (!draw.empty()) {
      const auto drawn = draw_of(draw, seed);
      return drawn ? simulate(*drawn, controller, json, trace, plot) : kExitUsage;
    }
    if (scenario.empty()) {
      std::cerr << "abcd-sim: a scenario file or --sweep N is required (see --help)\n";
      return kExitUsage;
    }
    return simulate(abcd::sim::load_scenario(scenario), controller, json, trace, plot);
  } catch (...) {
    return abcd::programs::report_exception("abcd-sim");
  }
}
