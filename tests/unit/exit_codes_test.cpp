#include "abcd/programs/exit_codes.hpp"

#include <gtest/gtest.h>

#include <cerrno>
#include <stdexcept>
#include <string>

#include "abcd/can/socket.hpp"
#include "abcd/config/yaml_reader.hpp"

namespace abcd::programs {
namespace {

// The code exit_code_of gives for what `body` throws, and what it printed.
template <class Body>
std::pair<int, std::string> exit_of(Body body) {
  ::testing::internal::CaptureStderr();
  const int code = exit_code_of("prog", body);
  return {code, ::testing::internal::GetCapturedStderr()};
}

TEST(ExitCodes, AreTheSysexitsValuesTheManPagesName) {
  EXPECT_EQ(kExitUsage, 64);
  EXPECT_EQ(kExitData, 65);
  EXPECT_EQ(kExitUnavailable, 69);
  EXPECT_EQ(kExitSoftware, 70);
  EXPECT_EQ(kExitTempFail, 75);
  EXPECT_EQ(kExitConfig, 78);
}

TEST(ExitCodes, BodyThatReturnsGivesItsCodeAndPrintsNothing) {
  EXPECT_EQ(exit_of([] { return 3; }), std::make_pair(3, std::string()));
}

TEST(ExitCodes, ConfigurationErrorIsExConfig) {
  const config::ConfigError error("abcd.yaml", 7, "plant.T", "-5 is out of range");
  const auto [code, text] = exit_of([&]() -> int { throw error; });
  EXPECT_EQ(code, kExitConfig);
  EXPECT_EQ(text, std::string("prog: ") + error.what() + "\n");
}

TEST(ExitCodes, CanErrorIsExUnavailable) {
  const auto [code, text] =
      exit_of([]() -> int { throw can::CanError("CAN interface can9: No such device", ENODEV); });
  EXPECT_EQ(code, kExitUnavailable);
  EXPECT_EQ(text, "prog: CAN interface can9: No such device\n");
}

TEST(ExitCodes, AnythingElseIsExSoftware) {
  const auto [code, text] = exit_of([]() -> int { throw std::logic_error("bug"); });
  EXPECT_EQ(code, kExitSoftware);
  EXPECT_EQ(text, "prog: bug\n");
  EXPECT_EQ(exit_of([]() -> int { throw 1; }).first, kExitSoftware);
}

}  // namespace
}  // namespace abcd::programs
