// abcd-sim as a user runs it: a real process, its exit status, its output.
#include <gtest/gtest.h>

#include <array>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "run_command.hpp"

namespace {

using abcd::testing::Outcome;

Outcome run(const std::string& arguments) {
  return abcd::testing::run_command(std::string(ABCD_SIM) + " " + arguments);
}

nlohmann::json run_json(const std::string& arguments) {
  const Outcome outcome = run(arguments + " --json");
  EXPECT_EQ(outcome.status, 0) << outcome.output;
  return nlohmann::json::parse(outcome.output);
}

const std::string kPaperTank = std::string(ABCD_SOURCE_DIR) + "/config/scenarios/paper-tank.yaml";

std::filesystem::path scratch(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() / "abcd-sim-cli-test";
  std::filesystem::create_directories(dir);
  return dir / name;
}

TEST(AbcdSim, PaperTankAdaptiveUsesAtMostSeventyPercentOfOnOffEnergy) {
  const auto report = run_json(kPaperTank);
  EXPECT_EQ(report["scenario"], "paper-tank");
  EXPECT_EQ(report["duration_s"], 3000.0);
  const auto& adaptive = report["controllers"]["adaptive"];
  EXPECT_LE(adaptive["energy_ratio_to_onoff"].get<double>(), 0.70);
  EXPECT_EQ(report["controllers"]["onoff"]["energy_ratio_to_onoff"].get<double>(), 1.0);
  // The PI benchmark, with its level sensor, does better still (the seed: 0.60).
  EXPECT_LT(report["controllers"]["pi"]["energy_ratio_to_onoff"].get<double>(),
            adaptive["energy_ratio_to_onoff"].get<double>());
}

TEST(AbcdSim, PaperTankConstantAfterAtMostFiveCyclesAndAgainAfterTheDisturbance) {
  const auto report = run_json(kPaperTank + " --controller adaptive");
  const auto& adaptive = report["controllers"]["adaptive"];
  EXPECT_LE(adaptive["cycles_to_constant"].get<int>(), 5);
  EXPECT_LT(adaptive["time_to_constant_s"].get<double>(), 800.0);
  EXPECT_EQ(adaptive["relearns"].get<int>(), 1);
  EXPECT_EQ(adaptive["output_changes_in_constant"].get<int>(), 0);
  bool constant_after_disturbance = false;
  for (const auto& event : adaptive["events"]) {
    if (event["phase"] == "constant" && event["t"].get<double>() > 800.0) {
      constant_after_disturbance = true;
    }
  }
  EXPECT_TRUE(constant_after_disturbance);
  for (const auto& error : adaptive["settle_errors"]) EXPECT_LE(error.get<double>(), 0.05 * 35.0);
  EXPECT_NEAR(adaptive["learned"]["T"].get<double>(), 54.0, 0.01);
  // Only the requested controller and the on-off reference are run.
  EXPECT_FALSE(report["controllers"].contains("pi"));
}

// Each pump's dead input as the adaptive controller ended with it, beside the plant's truth:
// p2 moves nothing at or below 2 V and is configured so; on-off holds no estimate to show.
TEST(AbcdSim, AStationsPumpsShowTheirDeadInputBesideThePlantsTruth) {
  const std::string scenario =
      std::string(ABCD_SOURCE_DIR) + "/config/scenarios/two-pump-lift-station.yaml";
  const auto report = run_json(scenario);
  const auto& adaptive = report["controllers"]["adaptive"]["station"]["pumps"];
  ASSERT_EQ(adaptive.size(), 2U);
  EXPECT_EQ(adaptive[1]["name"], "p2");
  EXPECT_EQ(adaptive[1]["dead_input_truth"].get<double>(), 2.0);
  EXPECT_NEAR(adaptive[1]["dead_input"].get<double>(), 2.0, 0.1);
  EXPECT_EQ(adaptive[0]["dead_input_truth"].get<double>(), 0.0);
  const Outcome table = run(scenario + " --controller all");
  EXPECT_EQ(table.status, 0) << table.output;
  EXPECT_NE(table.output.find("s run, dead input 2.000 (truth 2.000)"), std::string::npos)
      << table.output;
  EXPECT_EQ(table.output.find("dead input", table.output.find("onoff")), std::string::npos)
      << "on-off holds no estimate: " << table.output;
}

TEST(AbcdSim, TankWithModelMismatchReachesConstantOutputBeforeAndAfterTheDisturbance) {
  const auto report = run_json(std::string(ABCD_SOURCE_DIR) +
                               "/config/scenarios/paper-tank-sqrt.yaml --controller adaptive");
  const auto& adaptive = report["controllers"]["adaptive"];
  // The tank's pump moves nothing below 1 V, which the controller finds from the switching
  // times; T is the tank's local time constant at y*.
  EXPECT_LE(adaptive["cycles_to_constant"].get<int>(), 6);
  EXPECT_NEAR(adaptive["learned"]["dead_input"].get<double>(), 1.0, 0.05);
  EXPECT_NEAR(adaptive["learned"]["T"].get<double>(), 54.0, 1.0);
  EXPECT_LT(adaptive["energy_ratio_to_onoff"].get<double>(), 0.75);
  EXPECT_GE(adaptive["relearns"].get<int>(), 1);
  EXPECT_EQ(adaptive["output_changes_in_constant"].get<int>(), 0);
  EXPECT_TRUE(adaptive["level_rms_error_constant"].is_number());
  const auto& events = adaptive["events"];
  EXPECT_EQ(events.back()["phase"], "constant");
  EXPECT_GT(events.back()["t"].get<double>(), 800.0);
}

TEST(AbcdSim, SweepOfAThousandPlantsOfEachDutyReachesConstantAndNeverLosesControl) {
  const auto report = run_json("--sweep 1000 --seed 1");
  EXPECT_EQ(report["runs"], 2000);
  EXPECT_GE(report["reached_constant_fraction"].get<double>(), 0.99);
  EXPECT_EQ(report["lost_control"], 0);
  EXPECT_EQ(report["livelocks"], 0);
  for (const char* duty : {"fill", "empty"}) {
    const auto& r = report["duties"][duty];
    EXPECT_EQ(r["runs"], 1000) << duty;
    EXPECT_GE(r["reached_constant_fraction"].get<double>(), 0.99) << duty;
    EXPECT_EQ(r["lost_control"], 0) << duty;
    EXPECT_EQ(r["livelocks"], 0) << duty;
    EXPECT_EQ(r["blind_runs"], 0) << duty;
  }
}

TEST(AbcdSim, TraceHasOneRowPerSampleWithTheDocumentedColumns) {
  const auto trace = scratch("trace.csv");
  const Outcome outcome = run(kPaperTank + " --controller adaptive --trace " + trace.string());
  ASSERT_EQ(outcome.status, 0) << outcome.output;
  std::ifstream in(trace);
  std::string header;
  std::getline(in, header);
  EXPECT_EQ(header, "controller,t,y,u,s1,s2,phase,mu,delta,power_W,energy_J");
  int rows = 0;
  for (std::string line; std::getline(in, line);) ++rows;
  EXPECT_GT(rows, 3000);
}

TEST(AbcdSim, PlotWritesAPng) {
  const auto png = scratch("plot.png");
  std::filesystem::remove(png);
  const Outcome outcome = run(kPaperTank + " --plot " + png.string());
  ASSERT_EQ(outcome.status, 0) << outcome.output;
  std::ifstream in(png, std::ios::binary);
  std::array<char, 8> magic{};
  in.read(magic.data(), magic.size());
  EXPECT_EQ(std::string(magic.data() + 1, 3), "PNG");
  EXPECT_GT(std::filesystem::file_size(png), 10000U);
}

TEST(AbcdSim, BadScenarioExitsWithConfigStatusNamingFileLineAndKey) {
  const auto bad = scratch("bad.yaml");
  std::ofstream(bad) << "name: x\nduration: 10\nactuator: {min: 0, max: 10}\n"
                        "switches: {lower: {w: 1}, upper: {w: 2}}\n"
                        "plant: {T: 1, k: 1, y0: 0, wobble: 3}\n";
  const Outcome outcome = run(bad.string());
  EXPECT_EQ(outcome.status, 78);
  EXPECT_NE(outcome.output.find(bad.string() + ":5: plant.wobble: unknown key"), std::string::npos)
      << outcome.output;
}

TEST(AbcdSim, UsageErrorsAreReported) {
  EXPECT_EQ(run("").status, 64);
  EXPECT_EQ(run(kPaperTank + " --controller fuzzy").status, 64);
  EXPECT_EQ(run("--help").status, 0);
  EXPECT_EQ(run("--sweep 1 --class villages").status, 64);
  for (const char* draw : {"towers", "towers:", "towers:3x", "villages:3"}) {
    const Outcome outcome = run(std::string("--draw ") + draw);
    EXPECT_EQ(outcome.status, 64) << draw;
    EXPECT_NE(outcome.output.find("expected CLASS:INDEX"), std::string::npos) << outcome.output;
  }
}

// The sweep's worst draw of a class, named in its report, runs again alone with the figures
// the sweep gave it.
TEST(AbcdSim, AFieldClassDrawRunsAgainAloneWithTheFiguresTheSweepGaveIt) {
  const auto sweep = run_json("--sweep 20 --seed 3 --class towers");
  const auto& towers = sweep["classes"]["towers"];
  ASSERT_EQ(towers["runs"], 20);
  const auto worst = towers["worst"]["index"].get<int>();
  const auto draw = run_json("--draw towers:" + std::to_string(worst) + " --seed 3");
  EXPECT_EQ(draw["scenario"], "towers-" + std::to_string(worst));
  EXPECT_DOUBLE_EQ(draw["controllers"]["adaptive"]["max_excursion_band"].get<double>(),
                   towers["worst"]["max_excursion_band"].get<double>());
  EXPECT_DOUBLE_EQ(draw["controllers"]["adaptive"]["out_of_band_s"].get<double>(),
                   towers["worst"]["out_of_band_s"].get<double>());
}

}  // namespace
