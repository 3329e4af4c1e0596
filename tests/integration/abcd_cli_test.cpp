// abcd's one-shot commands as an operator runs them: --check-config, --show-state, --forget.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "../files.hpp"
#include "abcd/daemon/state_file.hpp"
#include "run_command.hpp"

namespace abcd::daemon {
namespace {

namespace fs = std::filesystem;
using abcd::testing::Outcome;

class AbcdCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = abcd::testing::fresh_test_directory("abcd-cli-test");
    config_ = (dir_ / "abcd.yaml").string();
    std::ofstream(config_) << "interface: can0\nstate: {file: " << state_path()
                           << "}\nloops:\n  - {name: tank, node_id: 1}\n"
                              "  - {name: sump, node_id: 2}\n";
  }
  void TearDown() override { fs::remove_all(dir_); }

  [[nodiscard]] std::string state_path() const { return (dir_ / "state.yaml").string(); }
  [[nodiscard]] Outcome abcd(const std::string& arguments) const {
    return abcd::testing::run_command(std::string(ABCD_DAEMON) + " -c " + config_ + " " +
                                      arguments);
  }
  // Both loops learned, as a daemon would have written it.
  void write_learned_state() const {
    const DaemonConfig config = load_daemon_config(config_);
    StateFile state;
    state.written_at = 1'800'000'000;
    for (const auto& loop : config.loops) {
      LoopState e;
      e.fingerprint = plant_fingerprint(loop);
      e.model.mu_star = loop.params.name == "tank" ? 7.472 : 5.25;
      e.model.delta_star = 2.163;
      e.model.time_constant = 54.0;
      e.learned_from_cycles = 3;
      e.learned_at = state.written_at - 60;
      e.phase = "constant";
      state.loops.emplace(loop.params.name, e);
    }
    write_state_file(state_path(), serialize_state(state));
  }
  [[nodiscard]] std::string state_text() const { return abcd::testing::slurp(state_path()); }

  fs::path dir_;
  std::string config_;
};

TEST_F(AbcdCli, CheckConfigPrintsTheEffectiveConfigurationOrNamesLineAndKey) {
  const Outcome good = abcd("--check-config");
  EXPECT_EQ(good.status, 0) << good.output;
  EXPECT_NE(good.output.find("is valid"), std::string::npos) << good.output;
  EXPECT_NE(good.output.find("safe_output"), std::string::npos) << good.output;  // a default

  const auto bad = (dir_ / "bad.yaml").string();
  std::ofstream(bad) << "interface: can0\nloops:\n  - {name: tank, node_id: 1, wobble: 3}\n";
  const Outcome refused = abcd("--check-config " + bad);
  EXPECT_EQ(refused.status, 78);
  EXPECT_NE(refused.output.find(bad + ":3"), std::string::npos) << refused.output;
  EXPECT_NE(refused.output.find("wobble"), std::string::npos) << refused.output;
}

TEST_F(AbcdCli, ShowStateDescribesEveryLoopOrSaysWhyTheFileIsUnusable) {
  write_learned_state();
  const Outcome shown = abcd("--show-state");
  EXPECT_EQ(shown.status, 0) << shown.output;
  EXPECT_NE(shown.output.find("loop tank"), std::string::npos) << shown.output;
  EXPECT_NE(shown.output.find("loop sump"), std::string::npos) << shown.output;
  EXPECT_NE(shown.output.find("7.472"), std::string::npos) << shown.output;

  std::ofstream(state_path()) << "garbage";
  const Outcome garbage = abcd("--show-state");
  EXPECT_EQ(garbage.status, 65);
  EXPECT_NE(garbage.output.find("state file " + state_path()), std::string::npos) << garbage.output;
}

TEST_F(AbcdCli, ForgetRemovesOneLoopsEntryAndKeepsTheOther) {
  write_learned_state();
  const Outcome forgot = abcd("--forget tank");
  EXPECT_EQ(forgot.status, 0) << forgot.output;
  EXPECT_NE(forgot.output.find("1 entry removed"), std::string::npos) << forgot.output;
  const auto read = read_state_file(state_path());
  ASSERT_TRUE(read.state) << read.problem;
  EXPECT_EQ(read.state->loops.count("tank"), 0U);
  EXPECT_EQ(read.state->loops.count("sump"), 1U);

  const Outcome unknown = abcd("--forget pond");
  EXPECT_EQ(unknown.status, 65);
  EXPECT_NE(unknown.output.find("no entry for loop 'pond'"), std::string::npos) << unknown.output;
}

// A running daemon holds the state file's lock; its next write would undo the forgetting.
TEST_F(AbcdCli, ForgetUnderARunningDaemonIsRefusedAndNamesIt) {
  write_learned_state();
  const std::string before = state_text();
  const StateLock daemon_holds(state_path());
  ASSERT_TRUE(daemon_holds.held());
  const Outcome refused = abcd("--forget tank");
  EXPECT_EQ(refused.status, 75);
  EXPECT_NE(refused.output.find("in use by a running abcd (pid " + std::to_string(getpid())),
            std::string::npos)
      << refused.output;
  EXPECT_NE(refused.output.find("relearn command"), std::string::npos) << refused.output;
  EXPECT_EQ(state_text(), before);
}

}  // namespace
}  // namespace abcd::daemon
