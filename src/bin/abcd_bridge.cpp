// abcd-bridge: abcd's state to MQTT (with Home Assistant discovery) and MQTT commands to the
// bus, in a process of its own so that the control daemon stays off the network
// (docs/bridge.md). The decisions are in abcd::bridge::Bridge, the I/O in
// abcd::bridge::Service; this is the command line around them.
#include <mosquitto.h>

#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>
#include <csignal>
#include <iostream>
#include <string>

#include "abcd/bridge/bridge.hpp"
#include "abcd/bridge/service.hpp"
#include "abcd/programs/exit_codes.hpp"
#include "abcd/util/reactor.hpp"

namespace {

int run(const abcd::bridge::BridgeConfig& config) {
  abcd::bridge::Service service(config);
  abcd::util::Reactor reactor;
  reactor.on_signals({SIGINT, SIGTERM}, [&](int signo) {
    spdlog::info("stopping on signal {}", signo);
    service.stop();
    reactor.stop(0);
  });
  service.start(reactor);
  return reactor.run();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"abcd-bridge: abcd's state and commands over MQTT, with Home Assistant discovery"};
  std::string path = "/etc/abcd/abcd-bridge.yaml";
  bool check_only = false;
  bool verbose = false;
  app.set_version_flag("--version", "abcd-bridge " ABCD_VERSION);
  app.add_option("-c,--config", path, "configuration file")->capture_default_str();
  app.add_flag("--check-config", check_only, "check the configuration and exit");
  app.add_flag("-v,--verbose", verbose, "log at debug level");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : abcd::programs::kExitUsage;
  }
  if (verbose) spdlog::set_level(spdlog::level::debug);
  // The journal (or a file) sees each line when it happens, not when a buffer fills.
  spdlog::flush_on(spdlog::level::debug);
  mosquitto_lib_init();
  const int code = abcd::programs::exit_code_of("abcd-bridge", [&] {
    const auto config = abcd::bridge::load_bridge_config(path);
    if (!check_only) return run(config);
    std::cout << path << ": ok, " << config.loops.size() << " loop(s)\n";
    return 0;
  });
  mosquitto_lib_cleanup();
  return code;
}
