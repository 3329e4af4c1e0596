// The event-driven simulator against a 1 ms fixed-step (RK4) integration of the same closed
// loop, in the same run: first that both see the same switch instants, then the ratio of
// their run times.
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <string>

#include "abcd/sim/scenario.hpp"
#include "abcd/sim/simulator.hpp"

namespace {

using abcd::sim::ControllerKind;

const abcd::sim::Scenario& paper_tank() {
  static const abcd::sim::Scenario scenario =
      abcd::sim::load_scenario(std::string(ABCD_SOURCE_DIR) + "/config/scenarios/paper-tank.yaml");
  return scenario;
}

void BM_EventDriven(benchmark::State& state) {
  for ([[maybe_unused]] auto _ : state) {
    benchmark::DoNotOptimize(abcd::sim::run(paper_tank(), ControllerKind::kAdaptive));
  }
}
BENCHMARK(BM_EventDriven)->Unit(benchmark::kMicrosecond);

void BM_FixedStep1ms(benchmark::State& state) {
  for ([[maybe_unused]] auto _ : state) {
    benchmark::DoNotOptimize(
        abcd::sim::run_fixed_step(paper_tank(), ControllerKind::kAdaptive, 1e-3));
  }
}
BENCHMARK(BM_FixedStep1ms)->Unit(benchmark::kMicrosecond);

// Collects each benchmark's real time per iteration to print the ratio at the end.
class RatioReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const auto& run : runs) times_[run.benchmark_name()] = run.GetAdjustedRealTime();
    ConsoleReporter::ReportRuns(runs);
  }
  [[nodiscard]] double time(const std::string& name) const {
    const auto it = times_.find(name);
    return it == times_.end() ? std::nan("") : it->second;
  }

 private:
  std::map<std::string, double> times_;
};

// 0 when both simulators see the same sequence of switch states with levels within
// 1e-3·H of each other.
int compare_switch_instants() {
  const auto& s = paper_tank();
  abcd::sim::RunOptions options;
  options.record_switch_events = true;
  const auto exact = abcd::sim::run(s, ControllerKind::kAdaptive, options).switch_events;
  const auto fixed = abcd::sim::run_fixed_step(s, ControllerKind::kAdaptive, 1e-3);
  const double band = s.band_high() - s.band_low();
  if (exact.size() != fixed.size()) {
    std::printf("switch events differ: %zu exact, %zu fixed-step\n", exact.size(), fixed.size());
    return 1;
  }
  double worst_level = 0.0;
  double worst_time = 0.0;
  for (std::size_t i = 0; i < exact.size(); ++i) {
    if (exact[i].state != fixed[i].state) {
      std::printf("switch event %zu differs in state\n", i);
      return 1;
    }
    worst_level = std::max(worst_level, std::abs(exact[i].level - fixed[i].level));
    worst_time = std::max(worst_time, std::abs(exact[i].t - fixed[i].t));
  }
  std::printf(
      "switch events: %zu, largest level difference %.3g (%.3g of H, limit 1e-3), "
      "largest time difference %.3g s\n",
      exact.size(), worst_level, worst_level / band, worst_time);
  return worst_level <= 1e-3 * band ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  const int mismatch = compare_switch_instants();
  benchmark::Initialize(&argc, argv);
  RatioReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  const double ratio = reporter.time("BM_FixedStep1ms") / reporter.time("BM_EventDriven");
  std::printf("fixed-step 1 ms / event-driven run time: %.0f x\n", ratio);
  benchmark::Shutdown();
  return mismatch;
}
