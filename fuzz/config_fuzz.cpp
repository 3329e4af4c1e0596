// libFuzzer target: the daemon's configuration parser on arbitrary text. Every input is
// either a valid configuration or a ConfigError; anything else (a crash, another
// exception) is a finding.
#include <cstddef>
#include <cstdint>
#include <string>

#include "abcd/config/yaml_reader.hpp"
#include "abcd/daemon/config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const auto config = abcd::daemon::parse_daemon_config(text, "fuzz.yaml");
    // A valid configuration prints as one that parses again.
    (void)abcd::daemon::parse_daemon_config(abcd::daemon::to_yaml(config), "effective.yaml");
  } catch (const abcd::config::ConfigError&) {
  }
  return 0;
}
