#include "abcd/sim/plot.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <system_error>
#include <vector>

namespace abcd::sim {
namespace {

std::filesystem::path make_temporary_directory() {
  std::string pattern = (std::filesystem::temp_directory_path() / "abcd-plot-XXXXXX").string();
  std::vector<char> buffer(pattern.begin(), pattern.end());
  buffer.push_back('\0');
  if (mkdtemp(buffer.data()) == nullptr) {
    throw std::runtime_error(std::string("cannot create a temporary directory: ") +
                             std::generic_category().message(errno));
  }
  return {buffer.data()};
}

int run_gnuplot(const std::filesystem::path& script) {
  const pid_t child = fork();
  if (child < 0)
    throw std::runtime_error(std::string("fork: ") + std::generic_category().message(errno));
  if (child == 0) {
    execlp("gnuplot", "gnuplot", script.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  int status = 0;
  while (waitpid(child, &status, 0) < 0) {
    if (errno != EINTR)
      throw std::runtime_error(std::string("waitpid: ") + std::generic_category().message(errno));
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128;
}

// Appended, not `"'" + path.string()`: GCC 12 at -O3 reports a false -Wrestrict inside
// libstdc++ for a literal prepended to a temporary string (GCC PR 105329).
std::string quoted(const std::filesystem::path& path) {
  std::string text = "'";
  text += path.string();
  text += '\'';
  return text;
}

// One run's trace as CSV, in the column order the plot script reads.
std::filesystem::path write_trace(const std::filesystem::path& dir, const RunResult& run) {
  if (run.trace.empty()) throw std::runtime_error("plot needs traced runs");
  auto file = dir / (run.controller + ".csv");
  std::ofstream out(file);
  for (const auto& p : run.trace) {
    out << p.t << ',' << p.level << ',' << p.output << ',' << (p.lower ? 1 : 0) << ','
        << (p.upper ? 1 : 0) << ',' << (p.phase == "constant" ? 1 : 0) << ',' << p.mu << ','
        << p.delta << ',' << p.power_W << ',' << p.energy_J / 3.6e6 << '\n';
  }
  if (!out) throw std::runtime_error("cannot write " + file.string());
  return file;
}

// The seed's figure 4 from the adaptive run: level, switch states, output with μ and δ.
void plot_adaptive_run(std::ostream& gp, const Scenario& s, const std::filesystem::path& trace) {
  const auto data = quoted(trace);
  gp << "set title 'Fig. 4: level y(t) and switching points (grey: constant output phase)'\n"
     << "set ylabel 'level'\n"
     << "plot " << data << " using 1:($6 > 0 ? " << s.upper.on_level() + s.upper.hysteresis
     << " : 1/0) with filledcurves y1=" << s.lower.off_level() - s.lower.hysteresis
     << " lc rgb '#dddddd' title 'constant', " << data << " using 1:2 with lines lw 2 title 'y', "
     << s.lower.on_level() << " dt 2 lc 'blue' title 'w1+h1', " << s.lower.off_level()
     << " dt 2 lc 'blue' title 'w1-h1', " << s.upper.on_level() << " dt 2 lc 'red' title "
     << "'w2+h2', " << s.upper.off_level() << " dt 2 lc 'red' title 'w2-h2'\n"
     << "set title 'switch states'\nset ylabel 's'\nset yrange [-0.2:2.4]\n"
     << "plot " << data << " using 1:4 with steps lw 2 title 's1', " << data
     << " using 1:($5 + 1.1) with steps lw 2 title 's2 (+1.1)'\nunset yrange\n"
     << "set title 'output u(t), mu and delta'\nset ylabel 'u'\nset xlabel 't / s'\n"
     << "plot " << data << " using 1:3 with steps lw 2 title 'u', " << data
     << " using 1:7 with steps title 'mu', " << data << " using 1:8 with steps title 'delta'\n"
     << "unset xlabel\n";
}

using Traces = std::vector<std::pair<std::string, std::filesystem::path>>;

// The seed's figure 5 over every run: power demand and accumulated energy.
void plot_energy(std::ostream& gp, const Traces& traces) {
  gp << "set title 'Fig. 5: power demand'\nset ylabel 'P / W'\nplot ";
  for (std::size_t i = 0; i < traces.size(); ++i) {
    gp << (i > 0 ? ", " : "") << quoted(traces[i].second) << " using 1:9 with steps title '"
       << traces[i].first << "'";
  }
  gp << "\nset title 'accumulated energy'\nset ylabel 'E / kWh'\nset xlabel 't / s'\nplot ";
  for (std::size_t i = 0; i < traces.size(); ++i) {
    gp << (i > 0 ? ", " : "") << quoted(traces[i].second) << " using 1:10 with lines lw 2 title '"
       << traces[i].first << "'";
  }
  gp << "\nunset multiplot\n";
}

}  // namespace

void plot_comparison(const Comparison& comparison, const std::string& png_path) {
  const auto dir = make_temporary_directory();
  Traces traces;
  for (const auto& run : comparison.runs)
    traces.emplace_back(run.controller, write_trace(dir, run));
  const Scenario& s = *comparison.scenario;
  const auto script = dir / "plot.gp";
  std::ofstream gp(script);
  gp << "set terminal pngcairo size 1600,1000 font ',10'\n"
     << "set output " << quoted(png_path) << "\n"
     << "set datafile separator ','\n"
     << "set multiplot layout 3,2 columnsfirst title '" << s.name << "'\n"
     << "set grid\nset key outside right top\nset xrange [0:" << s.duration << "]\n";
  const auto adaptive = std::find_if(traces.begin(), traces.end(),
                                     [](const auto& f) { return f.first == "adaptive"; });
  if (adaptive != traces.end()) plot_adaptive_run(gp, s, adaptive->second);
  plot_energy(gp, traces);
  gp.close();
  if (!gp) throw std::runtime_error("cannot write " + script.string());
  const int status = run_gnuplot(script);
  std::error_code ignored;
  std::filesystem::remove_all(dir, ignored);
  if (status == 127)
    throw std::runtime_error("gnuplot is not installed (apt-get install gnuplot-nox)");
  if (status != 0) throw std::runtime_error("gnuplot failed with status " + std::to_string(status));
}

}  // namespace abcd::sim
