// libFuzzer target: the daemon's configuration parser on arbitrary text. Every input is
// either a valid configuration or a ConfigError; anything else (a crash, another
// exception) is a finding. So is a valid configuration whose effective form (to_yaml, what
// --check-config prints and a reload compares) parses to a different one.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "abcd/config/yaml_reader.hpp"
#include "abcd/daemon/config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  abcd::daemon::DaemonConfig config;
  try {
    config = abcd::daemon::parse_daemon_config(text, "fuzz.yaml");
  } catch (const abcd::config::ConfigError&) {
    return 0;
  }
  const std::string effective = abcd::daemon::to_yaml(config);
  // A ConfigError here escapes and is a finding too: the effective form must be valid.
  if (abcd::daemon::parse_daemon_config(effective, "fuzz.yaml") != config) {
    std::fprintf(stderr, "to_yaml does not round-trip; it printed:\n%s", effective.c_str());
    std::abort();
  }
  return 0;
}
