#include "plan.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

namespace abcd::soak {

std::string_view to_string(Fault fault) {
  static constexpr std::array<std::string_view, kFaultCount> kNames{
      "module-reboot",  "nmt-reset",
      "emcy-burst",     "bus-off",
      "interface-down", "interface-recreate",
      "kill",           "clean-restart",
      "reload-changed", "reload-invalid",
      "state-dir-full", "state-dir-read-only",
      "state-corrupt",  "garbage",
      "clock-jump",     "second-controller",
      "pump-trip",      "plant-disturbance"};
  return kNames.at(static_cast<std::size_t>(fault));
}

Plan make_plan(std::uint64_t seed, const PlanShape& shape) {
  Plan plan;
  plan.seed = seed;
  // std::mt19937_64's sequence is fixed by the standard; the distributions below are not, so
  // they are written out here and a seed means the same schedule with every library.
  std::mt19937_64 random(seed);
  const auto uniform = [&] { return static_cast<double>(random() >> 11U) * 0x1.0p-53; };
  const auto exponential = [&](double mean) { return -mean * std::log1p(-uniform()); };
  const auto below = [&](std::uint64_t n) { return static_cast<unsigned>(random() % n); };

  std::vector<Fault> round;
  for (std::size_t i = 0; i < kFaultCount; ++i) {
    if (static_cast<Fault>(i) != Fault::kPlantDisturbance) round.push_back(static_cast<Fault>(i));
  }
  // A fault and its judging take a few seconds at least: more steps than can ever run.
  const auto steps = static_cast<std::size_t>(shape.duration_s / 2.0) + round.size();
  while (plan.steps.size() < steps) {
    for (std::size_t i = round.size(); i > 1; --i) std::swap(round[i - 1], round[below(i)]);
    for (const Fault fault : round) {
      // The last loop is the station: a pump trip is its.
      const unsigned loop = below(shape.loops);
      plan.steps.push_back({fault, fault == Fault::kPumpTrip ? shape.loops - 1 : loop,
                            exponential(shape.mean_pause_s), static_cast<std::uint32_t>(random())});
    }
  }
  unsigned loop = 0;
  for (double t = shape.first_disturbance_s + exponential(shape.mean_disturbance_s / 2);
       t < shape.duration_s; t += exponential(shape.mean_disturbance_s)) {
    plan.disturbances.push_back({t, loop});
    loop = (loop + 1) % shape.loops;
  }
  return plan;
}

std::string describe(const Plan& plan) {
  std::string text = "seed " + std::to_string(plan.seed) + "\n";
  std::array<char, 160> line{};
  for (const Disturbance& d : plan.disturbances) {
    (void)std::snprintf(line.data(), line.size(), "  at %8.1f s  plant-disturbance  loop %u\n",
                        d.at_s, d.loop);
    text += line.data();
  }
  for (std::size_t i = 0; i < plan.steps.size(); ++i) {
    const Step& s = plan.steps[i];
    (void)std::snprintf(line.data(), line.size(),
                        "  step %4zu  after %5.1f s  %-19s loop %u  #%08x\n", i, s.pause_s,
                        std::string(to_string(s.fault)).c_str(), s.loop, s.variant);
    text += line.data();
  }
  return text;
}

}  // namespace abcd::soak
