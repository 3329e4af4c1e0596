// abcd-bridge against a real mosquitto broker, with abcd and abcd-plant on a real vcan bus,
// and mosquitto's own clients as the other end: the state follows the daemon, discovery is
// published, a command changes the mode on the bus (and a bad one is ignored, a flood of
// them leaves the bridge's memory flat; with commands off none reaches the bus), a
// restarted broker gets everything again, a killed bridge leaves its last will, and entities
// a new configuration dropped are removed from Home Assistant.
#include <netinet/in.h>
#include <sys/socket.h>

#include <chrono>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "abcd/bridge/bridge.hpp"
#include "abcd/can/signal.hpp"
#include "abcd/daemon/frames.hpp"
#include "bus_record.hpp"
#include "vcan_support.hpp"

// Under ASan freed memory sits in quarantine, so resident memory grows whatever the code does:
// the memory bound is not judged there. GCC says ASan with __SANITIZE_ADDRESS__, clang with
// __has_feature.
#if defined(__SANITIZE_ADDRESS__)
#define ABCD_TEST_UNDER_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define ABCD_TEST_UNDER_ASAN 1
#endif
#endif

namespace abcd {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;
using testing::Child;

class BridgeOnVcan : public testing::VcanDirTest {
 protected:
  // A port of this test run's own, so that a broker the machine runs is not disturbed.
  [[nodiscard]] static int port() { return 20000 + static_cast<int>(getpid() % 20000); }

  // `user root`: started as root in the guest, mosquitto would otherwise run as its own user,
  // which cannot write its log into the test's directory.
  std::string broker_config(const std::string& extra = "") {
    return write("mosquitto.conf", "listener " + std::to_string(port()) +
                                       " 127.0.0.1\npersistence false\nuser root\nlog_dest file " +
                                       path("mosquitto.log") + "\n" + extra);
  }

  // Waits until the broker accepts connections: up to 30 s, for a first start in a busy
  // guest that still reads mosquitto and its libraries from the host.
  [[nodiscard]] static bool broker_up() {
    for (int i = 0; i < 600; ++i) {
      const int fd = socket(AF_INET, SOCK_STREAM, 0);
      sockaddr_in address{};
      address.sin_family = AF_INET;
      address.sin_port = htons(static_cast<std::uint16_t>(port()));
      address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
      const bool connected =
          connect(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address) == 0;
      close(fd);
      if (connected) return true;
      std::this_thread::sleep_for(50ms);
    }
    return false;
  }

  [[nodiscard]] std::unique_ptr<Child> subscriber(const std::string& file,
                                                  const std::string& topic = "abcd/#") const {
    return std::make_unique<Child>(
        std::vector<std::string>{"mosquitto_sub", "-h", "127.0.0.1", "-p", std::to_string(port()),
                                 "-t", topic, "-t", "homeassistant/#", "-F", "%U %t %p"},
        path(file));
  }

  [[nodiscard]] std::string bridge_config(bool commands, const std::string& credentials = "") {
    return write("bridge.yaml",
                 "interface: " + bus() +
                     "\nloops: [{name: tank, node_id: 1}]\nmqtt: {port: " + std::to_string(port()) +
                     ", host: 127.0.0.1, commands: " + (commands ? "true" : "false") + credentials +
                     "}\n");
  }

  void publish(const std::string& topic, const std::string& payload) const {
    Child pub({"mosquitto_pub", "-h", "127.0.0.1", "-p", std::to_string(port()), "-t", topic, "-m",
               payload});
    EXPECT_EQ(pub.wait(), 0) << topic;
  }

  struct Received {
    double t = 0.0;  // CLOCK_REALTIME, seconds
    std::string topic;
    std::string payload;
  };
  [[nodiscard]] std::vector<Received> received(const std::string& file) const {
    std::vector<Received> out;
    std::ifstream in(path(file));
    for (std::string line; std::getline(in, line);) {
      const auto first = line.find(' ');
      const auto second = line.find(' ', first + 1);
      if (first == std::string::npos || second == std::string::npos) continue;
      out.push_back({std::stod(line.substr(0, first)), line.substr(first + 1, second - first - 1),
                     line.substr(second + 1)});
    }
    return out;
  }
  [[nodiscard]] std::optional<Received> first(
      const std::string& file, const std::string& topic,
      const std::function<bool(const std::string&)>& what = [](const std::string&) {
        return true;
      }) const {
    for (const auto& r : received(file)) {
      if (r.topic == topic && what(r.payload)) return r;
    }
    return std::nullopt;
  }
  [[nodiscard]] static bool phase_is(const std::string& payload, const std::string& phase) {
    const json state = json::parse(payload, nullptr, false);
    return state.is_object() && state.value("phase", "") == phase;
  }
};

double realtime_s(std::chrono::nanoseconds t) {
  return std::chrono::duration<double>(t).count();
}

// The first AbcdStatus of loop 0 in `phase` within `limit`: its kernel receive time.
std::optional<double> wait_for_phase(can::CanSocket& socket, daemon::StatusPhase phase,
                                     std::chrono::seconds limit) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < end) {
    const auto r = socket.receive_wait(100ms);
    if (r.status != can::ReceiveStatus::kReceived || r.received.is_error) continue;
    const auto& frame = r.received.frame;
    if (!daemon::frames::status_phase(0).matches(frame)) continue;
    if (can::decode(daemon::frames::status_phase(0), frame.payload()) ==
        static_cast<double>(phase)) {
      return realtime_s(r.received.timestamp);
    }
  }
  return std::nullopt;
}

TEST_F(BridgeOnVcan, StateFollowsTheDaemonCommandsReachTheBusAndTheBrokerCanComeAndGo) {
  const std::string broker_conf = broker_config("allow_anonymous true\n");
  auto broker = std::make_unique<Child>(std::vector<std::string>{"mosquitto", "-c", broker_conf},
                                        path("broker.log"));
  ASSERT_TRUE(broker_up()) << "mosquitto did not start on port " << port();
  const std::string& scenario = testing::kFastTank;
  const auto daemon_conf =
      write("abcd.yaml", "interface: " + bus() + "\nloops:\n  - {name: tank, node_id: 1}\n");
  can::CanSocket socket(bus(), testing::loop_frames());
  auto sub = subscriber("sub.txt");
  Child plant({ABCD_PLANT, scenario, "-i", bus()}, "/dev/null");
  Child abcd({ABCD_DAEMON, "-c", daemon_conf}, path("abcd.log"));
  auto bridge = std::make_unique<Child>(
      std::vector<std::string>{ABCD_BRIDGE, "-c", bridge_config(true)}, path("bridge.log"));
  ASSERT_TRUE(plant.running() && abcd.running() && bridge->running());

  // The state follows the daemon: the first constant phase on the bus, then in MQTT.
  const auto on_bus = wait_for_phase(socket, daemon::StatusPhase::kConstant, 60s);
  ASSERT_TRUE(on_bus.has_value()) << "abcd never reached the constant phase";
  std::this_thread::sleep_for(3s);
  const auto in_mqtt = first("sub.txt", "abcd/tank/state",
                             [](const std::string& p) { return phase_is(p, "constant"); });
  ASSERT_TRUE(in_mqtt.has_value()) << "no constant phase in abcd/tank/state";
  const double lag = in_mqtt->t - *on_bus;
  std::cout << "[ figure ] MQTT state " << lag * 1e3 << " ms after the AbcdStatus frame\n";
  EXPECT_LT(lag, 2.5);
  EXPECT_GT(lag, -0.05);
  const auto online = first("sub.txt", "abcd/bridge/availability");
  ASSERT_TRUE(online.has_value());
  EXPECT_EQ(online->payload, "online");
  // The CiA 401 module's NMT state, from its heartbeat: abcd has started it.
  const auto node = first("sub.txt", "abcd/tank/state", [](const std::string& p) {
    const json state = json::parse(p, nullptr, false);
    return state.is_object() && state.value("node", "") == "operational";
  });
  EXPECT_TRUE(node.has_value()) << "the node's operational state never reached abcd/tank/state";
  // The flows topic, from AbcdFlows, checked with mosquitto's own client: a model stands
  // behind it at constant output, in band volumes (no geometry in this configuration). The
  // rates page of the round in which the model came may predate it: the next round has them,
  // up to two rounds of kFlowPages pages at 1 Hz after the model.
  const auto estimated = [](const std::string& p) {
    const json f = json::parse(p, nullptr, false);
    return f.is_object() && f.value("estimated", "") == "ON" && f.contains("band_volumes") &&
           f["band_volumes"]["external_flow"].is_number();
  };
  std::optional<Received> flows = first("sub.txt", "abcd/tank/flows", estimated);
  for (int i = 0; i < 20 && !flows; ++i) {
    std::this_thread::sleep_for(500ms);
    flows = first("sub.txt", "abcd/tank/flows", estimated);
  }
  ASSERT_TRUE(flows.has_value()) << "no estimated flows in abcd/tank/flows";
  const json flows_now = json::parse(flows->payload);
  EXPECT_TRUE(flows_now["external_flow"].is_null()) << flows->payload;
  EXPECT_GT(flows_now["band_volumes"]["external_flow"].get<double>(), 0.0) << flows->payload;

  // Discovery: every entity, with what Home Assistant reads.
  int entities = 0;
  for (const auto& r : received("sub.txt")) {
    if (r.topic.rfind("homeassistant/", 0) != 0) continue;
    const json c = json::parse(r.payload, nullptr, false);
    ASSERT_TRUE(c.is_object()) << r.topic;
    EXPECT_TRUE(c.contains("unique_id") && c.contains("device") && c.contains("availability"))
        << r.topic;
    ++entities;
  }
  // Sensors (7 of the state, the node's among them, 5 of the counters, 8 of the flows),
  // binary sensors (the 15 fault and alarm bits, the 5 diagnosis bits, the 2 control floats,
  // the 3 flow flags), select, number, 2 buttons.
  EXPECT_EQ(entities, 7 + 5 + 8 + 15 + 5 + 2 + 3 + 4);

  // A command over MQTT changes the mode on the bus; a bad one is ignored.
  publish("abcd/tank/mode/set", "off");
  EXPECT_TRUE(wait_for_phase(socket, daemon::StatusPhase::kOff, 5s).has_value())
      << "the off command did not reach abcd";
  publish("abcd/tank/mode/set", "turbo");
  publish("abcd/tank/manual_output/set", std::string(200, '9'));
  publish("abcd/tank/mode/set", "auto");
  EXPECT_TRUE(wait_for_phase(socket, daemon::StatusPhase::kReidentifying, 10s).has_value() ||
              wait_for_phase(socket, daemon::StatusPhase::kConstant, 10s).has_value())
      << "the auto command did not reach abcd";

  // The broker restarts with nothing retained (no persistence): the bridge republishes.
  sub.reset();
  broker->stop(SIGTERM);
  broker = std::make_unique<Child>(std::vector<std::string>{"mosquitto", "-c", broker_conf},
                                   path("broker2.log"));
  ASSERT_TRUE(broker_up());
  std::this_thread::sleep_for(12s);  // the bridge's back-off is at most 8 s by now
  auto sub2 = subscriber("sub2.txt");
  std::this_thread::sleep_for(2s);
  EXPECT_TRUE(first("sub2.txt", "abcd/tank/state").has_value()) << "state not republished";
  // The run counters too, from the daemon's AbcdCounters pages: by now the pump has run.
  const auto counters = first("sub2.txt", "abcd/tank/counters");
  ASSERT_TRUE(counters.has_value()) << "counters not republished";
  const json counted = json::parse(counters->payload, nullptr, false);
  ASSERT_TRUE(counted.is_object()) << counters->payload;
  EXPECT_GE(counted["pump_starts"].get<double>(), 1.0) << counters->payload;
  EXPECT_GT(counted["pump_run_h"].get<double>(), 0.0) << counters->payload;
  EXPECT_GT(counted["time_in_phase_h"]["constant"].get<double>(), 0.0) << counters->payload;
  const auto again = first("sub2.txt", "abcd/bridge/availability");
  ASSERT_TRUE(again.has_value());
  EXPECT_EQ(again->payload, "online");

  // Killed, the bridge leaves its last will; abcd goes on sending its frames.
  bridge->stop(SIGKILL);
  std::this_thread::sleep_for(2s);
  const auto all = received("sub2.txt");
  ASSERT_FALSE(all.empty());
  std::string last_availability;
  for (const auto& r : all) {
    if (r.topic == "abcd/bridge/availability") last_availability = r.payload;
  }
  EXPECT_EQ(last_availability, "offline");
  EXPECT_TRUE(wait_for_phase(socket, daemon::StatusPhase::kConstant, 20s).has_value() ||
              wait_for_phase(socket, daemon::StatusPhase::kReidentifying, 5s).has_value())
      << "abcd stopped controlling when the bridge died";

  const std::string log = testing::slurp(path("bridge.log"));
  EXPECT_NE(log.find("ignored: mode 'turbo'"), std::string::npos) << log;
  EXPECT_NE(log.find("ignored: payload of 200 bytes"), std::string::npos) << log;
  EXPECT_NE(log.find("reconnecting"), std::string::npos) << log;
}

// mbpoll's registers from its output lines "[address]: value".
std::map<int, long> polled(const std::string& text) {
  std::map<int, long> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] != '[') continue;
    const auto close = line.find("]:");
    if (close == std::string::npos) continue;
    out[std::stoi(line.substr(1, close - 1))] = std::stol(line.substr(close + 2));
  }
  return out;
}

TEST_F(BridgeOnVcan, ModbusRegistersFollowTheDaemonAWriteSendsACommandAndGarbageIsSurvived) {
  const int modbus_port = port() + 1;
  const std::string& scenario = testing::kFastTank;
  const auto daemon_conf =
      write("abcd.yaml", "interface: " + bus() + "\nloops:\n  - {name: tank, node_id: 1}\n");
  // No broker: the bridge keeps trying it, and Modbus works all the same.
  const auto bridge_conf =
      write("bridge.yaml",
            "interface: " + bus() +
                "\nloops: [{name: tank, node_id: 1}]\nmqtt: {port: " + std::to_string(port()) +
                "}\nmodbus: {port: " + std::to_string(modbus_port) + ", commands: true}\n");
  can::CanSocket socket(bus(), testing::loop_frames());
  Child plant({ABCD_PLANT, scenario, "-i", bus()}, "/dev/null");
  Child abcd({ABCD_DAEMON, "-c", daemon_conf}, path("abcd.log"));
  Child bridge({ABCD_BRIDGE, "-c", bridge_conf}, path("bridge.log"));
  ASSERT_TRUE(wait_for_phase(socket, daemon::StatusPhase::kConstant, 60s).has_value());
  std::this_thread::sleep_for(1s);
  const auto poll = [&](const std::string& out, std::vector<std::string> args) {
    std::vector<std::string> all{"mbpoll", "-m", "tcp", "-p", std::to_string(modbus_port),
                                 "-a",     "1",  "-0",  "-1"};
    all.insert(all.end(), args.begin(), args.end());
    all.emplace_back("127.0.0.1");
    Child mbpoll(all, path(out));
    EXPECT_EQ(mbpoll.wait(), 0) << testing::slurp(path(out));
    return polled(testing::slurp(path(out)));
  };
  const auto first = poll("poll1.txt", {"-t", "3", "-r", "0", "-c", "48"});
  ASSERT_EQ(first.size(), 48U) << testing::slurp(path("poll1.txt"));
  EXPECT_EQ(first.at(1), 1);   // one loop
  EXPECT_EQ(first.at(16), 1);  // available
  EXPECT_EQ(first.at(17), static_cast<long>(daemon::StatusPhase::kConstant));
  EXPECT_NEAR(static_cast<double>(first.at(23)), static_cast<double>(first.at(21)), 1.0);
  EXPECT_GT(first.at(21), 4000);  // mu* of fast-tank before its step: 5.0 V
  EXPECT_EQ(first.at(32), 5);     // the node: operational
  EXPECT_EQ(first.at(33), 1);     // at constant output, in the band: lower wet, upper dry
  // The flows of a learned model (AbcdFlows): estimated, in band volumes without geometry, a
  // demand the pump meets; no time to spill or to run dry inside the band.
  namespace flag = protocol::flow_flag;
  EXPECT_EQ(first.at(35) & (flag::kEstimated | flag::kBandVolumes),
            flag::kEstimated | flag::kBandVolumes);
  EXPECT_GT(first.at(36), 0);  // the demand, band volumes per hour · 10
  EXPECT_LT(first.at(36), 65535);
  EXPECT_EQ(first.at(43), 65535);  // time to spill
  EXPECT_EQ(first.at(44), 65535);  // time to run dry
  std::this_thread::sleep_for(2s);
  const auto second = poll("poll2.txt", {"-t", "3", "-r", "0", "-c", "1"});
  EXPECT_GE(second.at(0), first.at(0) + 1) << "the watchdog register does not count";

  // Bytes that are no valid request: libmodbus answers or drops that client, and the server
  // goes on serving the others (the write and the poll below).
  {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_port = htons(static_cast<std::uint16_t>(modbus_port));
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ASSERT_EQ(connect(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address), 0);
    using namespace std::string_literals;
    const std::string garbage = "\x00\x01\x00\x00\xff\xff"s + "GARBAGE-not-modbus\x00\x00"s;
    EXPECT_GT(::write(fd, garbage.data(), garbage.size()), 0);
    std::this_thread::sleep_for(300ms);
    close(fd);
  }
  EXPECT_TRUE(bridge.running());

  // A write of 1 (off) to the loop's command register reaches abcd.
  Child write_off({"mbpoll", "-m", "tcp", "-p", std::to_string(modbus_port), "-a", "1", "-0", "-1",
                   "-t", "4", "-r", "16", "127.0.0.1", "1"},
                  path("write.txt"));
  EXPECT_EQ(write_off.wait(), 0) << testing::slurp(path("write.txt"));
  EXPECT_TRUE(wait_for_phase(socket, daemon::StatusPhase::kOff, 5s).has_value())
      << "the Modbus off command did not reach abcd";
  // The bridge reads the bus every 0.25 s: the mode register follows within a few rounds.
  std::map<int, long> after;
  for (int i = 0; i < 20 && after[24] != 1; ++i) {
    std::this_thread::sleep_for(250ms);
    after = poll("poll3.txt", {"-t", "3", "-r", "16", "-c", "9"});
  }
  EXPECT_EQ(after[24], 1);  // mode: off
  EXPECT_NE(testing::slurp(path("bridge.log")).find("Modbus command 1 to register 16: sent"),
            std::string::npos);

  // A command code out of range: Modbus exception 03 (illegal data value), nothing sent.
  // mbpoll says the exception on its standard error.
  Child write_bad({"sh", "-c",
                   "exec mbpoll -m tcp -p " + std::to_string(modbus_port) +
                       " -a 1 -0 -1 -t 4 -r 16 127.0.0.1 9 2>&1"},
                  path("write_bad.txt"));
  EXPECT_NE(write_bad.wait(), 0) << testing::slurp(path("write_bad.txt"));
  const std::string said = testing::slurp(path("write_bad.txt"));
  EXPECT_NE(said.find("Illegal data value"), std::string::npos) << said;
  EXPECT_NE(testing::slurp(path("bridge.log")).find("Modbus write of 9 to register 16 refused"),
            std::string::npos);
}

// Kilobytes of resident memory of process `pid` (VmRSS), 0 when it cannot be read.
long resident_kb(pid_t pid) {
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(status, line);) {
    if (line.rfind("VmRSS:", 0) == 0) return std::stol(line.substr(6));
  }
  return 0;
}

std::size_t count_of(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (auto at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

// Whether `file` comes to hold `what` `n` times, waiting as long as it keeps growing (up to
// 5 min), or 30 s without a new one.
bool keeps_growing_to(const std::string& file, const std::string& what, std::size_t n) {
  std::size_t seen = 0;
  auto last_progress = std::chrono::steady_clock::now();
  const auto end = last_progress + 300s;
  while (std::chrono::steady_clock::now() < end &&
         std::chrono::steady_clock::now() - last_progress < 30s) {
    const std::size_t count = count_of(testing::slurp(file), what);
    if (count >= n) return true;
    if (count > seen) {
      seen = count;
      last_progress = std::chrono::steady_clock::now();
    }
    std::this_thread::sleep_for(100ms);
  }
  return false;
}

// A two-pump pit whose duty pump trips: the pumps' duty and fault reach the broker (read
// with mosquitto's client) and their Modbus blocks (read with mbpoll), and Home Assistant
// has each pump's entities.
TEST_F(BridgeOnVcan, AStationsPumpsReachTheBrokerAndModbusWithTheirDutyAndFault) {
  const std::string broker_conf = broker_config("allow_anonymous true\n");
  Child broker({"mosquitto", "-c", broker_conf}, path("broker.log"));
  ASSERT_TRUE(broker_up()) << "mosquitto did not start on port " << port();
  const int modbus_port = port() + 1;
  const auto scenario =
      write("pit.yaml",
            "name: two-pump pit\nduration: 600\nduty: empty\nactuator: {min: 0, max: 10}\n"
            "switches: {lower: {w: 217.5, h: 2.5}, upper: {w: 247.5, h: 2.5}}\n"
            "plant: {model: first-order, T: 2.7, k: 8.09, z: 265, y0: 240}\n"
            "station: {pumps: [{name: P1}, {name: P2, capacity: 0.8}]}\n"
            "events: [{t: 15, pump_fault: P1}]\n");
  const auto daemon_conf = write(
      "abcd.yaml", "interface: " + bus() +
                       "\nstate: {enabled: false}\nloops:\n  - name: pit\n    node_id: 1\n"
                       "    duty: empty\n    station:\n      alternation: none\n      pumps:\n"
                       "        - {name: P1, fault: {bit: 4}}\n        - {name: P2, fault: {bit: "
                       "5}}\n");
  const auto bridge_conf = write(
      "bridge.yaml",
      "interface: " + bus() + "\nloops: [{name: pit, node_id: 1, pumps: [P1, P2]}]\nmqtt: {port: " +
          std::to_string(port()) +
          ", host: 127.0.0.1}\nmodbus: {port: " + std::to_string(modbus_port) + "}\n");
  auto sub = subscriber("sub.txt");
  Child plant({ABCD_PLANT, scenario, "-i", bus()}, "/dev/null");
  Child abcd({ABCD_DAEMON, "-c", daemon_conf}, path("abcd.log"));
  Child bridge({ABCD_BRIDGE, "-c", bridge_conf}, path("bridge.log"));
  // The trip at 15 s, P2's first start after it, then a whole round of AbcdCounters pages
  // (19 at 1 Hz) after that.
  const auto tripped = [](const std::string& p) {
    const json c = json::parse(p, nullptr, false);
    return c.is_object() && c.contains("pumps") && c["pumps"].size() == 2 &&
           c["pumps"][0].value("faulted", false) && c["pumps"][1].value("duty", false) &&
           c["pumps"][1].value("starts", 0.0) >= 1.0;
  };
  std::optional<Received> counters;
  for (int i = 0; i < 60 && !counters; ++i) {
    std::this_thread::sleep_for(1s);
    counters = first("sub.txt", "abcd/pit/counters", tripped);
  }
  ASSERT_TRUE(counters.has_value()) << "no counters with P1 faulted and P2 on duty, started\n"
                                    << testing::slurp(path("abcd.log"));
  const json pumps = json::parse(counters->payload)["pumps"];
  EXPECT_FALSE(pumps[0].value("duty", true)) << pumps.dump();
  EXPECT_GE(pumps[0]["starts"].get<double>(), 1.0) << pumps.dump();
  EXPECT_GE(pumps[1]["starts"].get<double>(), 1.0) << pumps.dump();
  // Each pump's own energy estimate: P1 ran before its trip (its page may come a round later
  // than the first counters after the trip).
  const auto energy_of_both = [](const std::string& p) {
    const json c = json::parse(p, nullptr, false);
    return c.is_object() && c.contains("pumps") && c["pumps"].size() == 2 &&
           c["pumps"][0]["full_speed_equivalent_h"].is_number() &&
           c["pumps"][0]["full_speed_equivalent_h"].get<double>() > 0.0 &&
           c["pumps"][1]["full_speed_equivalent_h"].is_number();
  };
  std::optional<Received> energy;
  for (int i = 0; i < 45 && !energy; ++i) {
    energy = first("sub.txt", "abcd/pit/counters", energy_of_both);
    if (!energy) std::this_thread::sleep_for(1s);
  }
  EXPECT_TRUE(energy.has_value()) << "no counters with both pumps' energy estimates";
  for (const char* entity :
       {"sensor/abcd_pit/pump_P1_run_h", "sensor/abcd_pit/pump_P2_starts",
        "binary_sensor/abcd_pit/pump_P1_faulted", "binary_sensor/abcd_pit/pump_P2_duty"}) {
    const std::string topic = std::string("homeassistant/") + entity + "/config";
    const auto config = first("sub.txt", topic);
    ASSERT_TRUE(config.has_value()) << "no " << topic;
    EXPECT_EQ(json::parse(config->payload).value("state_topic", ""), "abcd/pit/counters");
  }

  const std::string out = path("pumps.txt");
  Child mbpoll(
      {"mbpoll", "-m", "tcp", "-p", std::to_string(modbus_port), "-a", "1", "-0", "-1", "-t", "3",
       "-r", std::to_string(abcd::bridge::registers::station_base(0)), "-c", "16", "127.0.0.1"},
      out);
  ASSERT_EQ(mbpoll.wait(), 0) << testing::slurp(out);
  const auto r = polled(testing::slurp(out));
  const int p1 = abcd::bridge::registers::station_base(0);
  const int p2 = p1 + abcd::bridge::registers::kPerPump;
  ASSERT_EQ(r.size(), 16U) << testing::slurp(out);
  EXPECT_EQ(r.at(p1), 4) << "P1: faulted, not on duty";
  EXPECT_EQ(r.at(p2), 1) << "P2: on duty";
  EXPECT_GE(r.at(p1 + 4), 1) << "P1's starts";
  EXPECT_GE(r.at(p2 + 4), 1) << "P2's starts";
  EXPECT_EQ(r.at(p1 + 3), 0);
  EXPECT_EQ(r.at(p1 + abcd::bridge::registers::kPumpFullSpeedHoursOfPump), 0) << "under an hour";
  EXPECT_EQ(abcd.stop(SIGTERM), 0);
  EXPECT_EQ(bridge.stop(SIGTERM), 0);
}

TEST_F(BridgeOnVcan, GarbageLeavesMemoryFlatCommandsOffReachNothingAndDroppedEntitiesGo) {
  // Every message must reach the bridge: a bridge slowed down (a sanitized build, a busy
  // guest) would otherwise lose all but 1 000 queued ones to the broker's default limit.
  const std::string broker_conf = broker_config("allow_anonymous true\nmax_queued_messages 0\n");
  Child broker({"mosquitto", "-c", broker_conf}, path("broker.log"));
  ASSERT_TRUE(broker_up()) << "mosquitto did not start on port " << port();
  const std::string& scenario = testing::kFastTank;
  const auto daemon_conf =
      write("abcd.yaml", "interface: " + bus() + "\nloops:\n  - {name: tank, node_id: 1}\n");
  can::CanSocket socket(bus(), testing::loop_frames());
  // Not the command topics: mosquitto_sub in a busy guest falls behind 20 000 messages.
  auto sub = subscriber("sub.txt", "abcd/bridge/#");
  Child plant({ABCD_PLANT, scenario, "-i", bus()}, "/dev/null");
  Child abcd({ABCD_DAEMON, "-c", daemon_conf}, path("abcd.log"));
  auto bridge = std::make_unique<Child>(
      std::vector<std::string>{ABCD_BRIDGE, "-c", bridge_config(true)}, path("bridge.log"));
  ASSERT_TRUE(wait_for_phase(socket, daemon::StatusPhase::kConstant, 60s).has_value());

  // What is no command, on command topics: modes that are none, numbers that are not, binary
  // bytes, payloads over the limit, loops and commands that do not exist. One line, one message.
  std::string lines;
  for (int i = 0; i < 250; ++i) {
    lines += "turbo-" + std::to_string(i) + "\n";
    lines += std::string(static_cast<std::size_t>(40 + i % 200), 'x') + "\n";
    std::string binary;
    for (int b = 0; b < 24; ++b) binary += static_cast<char>(1 + (i * 7 + b * 13) % 250);
    for (char& c : binary) c = c == '\n' ? 'n' : c;
    lines += binary + "\n";
    lines += "9e999\n-1\nnan\n12abc\n0x10\nauto \nMANUAL\n";
  }
  const std::string garbage = write("garbage.txt", lines);  // 2500 lines
  const auto flood = [&](const std::string& log_name) {
    for (const char* topic : {"abcd/tank/mode/set", "abcd/tank/manual_output/set",
                              "abcd/nosuch/mode/set", "abcd/tank/nosuch/set"}) {
      Child pub({"sh", "-c",
                 "mosquitto_pub -h 127.0.0.1 -p " + std::to_string(port()) + " -t " + topic +
                     " -q 1 -l < " + garbage},
                path(log_name));
      EXPECT_EQ(pub.wait(), 0) << testing::slurp(path(log_name));
    }
  };
  const auto refusals_reach = [&](std::size_t n) {
    return keeps_growing_to(path("bridge.log"), " ignored: ", n);
  };
  // A first round warms the allocator; the memory after it is the baseline for 10 000 more.
  flood("pub1.txt");
  ASSERT_TRUE(refusals_reach(10000)) << "the bridge did not refuse every message";
  const long before_kb = resident_kb(bridge->pid());
  flood("pub2.txt");
  ASSERT_TRUE(refusals_reach(20000)) << "the bridge did not refuse every message";
  const long after_kb = resident_kb(bridge->pid());
  ASSERT_GT(before_kb, 0);
  std::cout << "[ figure ] bridge RSS " << before_kb << " kB, after 10000 invalid commands "
            << after_kb << " kB\n";
#if !defined(ABCD_TEST_UNDER_ASAN)
  EXPECT_LE(after_kb - before_kb, 256) << "the bridge's memory grew over 10000 invalid commands";
#endif
  EXPECT_TRUE(wait_for_phase(socket, daemon::StatusPhase::kConstant, 5s).has_value())
      << "the garbage disturbed abcd";

  // The bridge restarted with commands off: its command entities are removed from Home
  // Assistant, and a command over MQTT reaches nothing.
  EXPECT_EQ(bridge->stop(SIGTERM), 0);
  bridge = std::make_unique<Child>(
      std::vector<std::string>{ABCD_BRIDGE, "-c", bridge_config(false)}, path("bridge2.log"));
  const auto removed_all = [&] {
    for (const char* removed : {"homeassistant/select/abcd_tank/mode/config",
                                "homeassistant/number/abcd_tank/manual_output/config",
                                "homeassistant/button/abcd_tank/relearn/config",
                                "homeassistant/button/abcd_tank/clear_fault/config"}) {
      if (!first("sub.txt", removed, [](const std::string& p) { return p.empty(); })) {
        return false;
      }
    }
    return true;
  };
  for (int i = 0; i < 100 && !removed_all(); ++i) std::this_thread::sleep_for(100ms);
  for (const char* removed : {"homeassistant/select/abcd_tank/mode/config",
                              "homeassistant/number/abcd_tank/manual_output/config",
                              "homeassistant/button/abcd_tank/relearn/config",
                              "homeassistant/button/abcd_tank/clear_fault/config"}) {
    EXPECT_TRUE(
        first("sub.txt", removed, [](const std::string& p) { return p.empty(); }).has_value())
        << removed << " was not removed";
  }
  EXPECT_FALSE(first("sub.txt", "homeassistant/sensor/abcd_tank/phase/config",
                     [](const std::string& p) { return p.empty(); })
                   .has_value())
      << "an entity still configured was removed";
  can::SocketOptions only_commands;
  only_commands.error_frames = false;
  only_commands.filters.push_back({daemon::frames::command(0).id, true});
  can::CanSocket commands(bus(), only_commands);
  publish("abcd/tank/mode/set", "off");
  const auto end = std::chrono::steady_clock::now() + 3s;
  while (std::chrono::steady_clock::now() < end) {
    const auto r = commands.receive_wait(100ms);
    EXPECT_NE(r.status, can::ReceiveStatus::kReceived)
        << "an AbcdCommand reached the bus with commands off";
  }
  EXPECT_FALSE(wait_for_phase(socket, daemon::StatusPhase::kOff, 2s).has_value());
  EXPECT_TRUE(bridge->running());
}

// A certificate authority and a broker certificate for 127.0.0.1 signed by it, made with
// openssl in `dir` under `name`: name-ca.pem, name-server.pem, name-server.key.
bool make_certificates(const std::string& dir, const std::string& name) {
  const std::string at = dir + "/" + name;
  const std::string script = "set -e; cd " + dir +
                             "; openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 "
                             "-nodes -days 2 -subj /CN=" +
                             name + "-ca -keyout " + at + "-ca.key -out " + at +
                             "-ca.pem 2>/dev/null; openssl req -newkey ec -pkeyopt "
                             "ec_paramgen_curve:prime256v1 -nodes -subj /CN=127.0.0.1 -keyout " +
                             at + "-server.key -out " + at +
                             "-server.csr 2>/dev/null; printf 'subjectAltName=IP:127.0.0.1' > " +
                             at + ".ext; openssl x509 -req -in " + at + "-server.csr -CA " + at +
                             "-ca.pem -CAkey " + at + "-ca.key -CAcreateserial -days 2 -extfile " +
                             at + ".ext -out " + at + "-server.pem 2>/dev/null";
  Child make({"sh", "-c", script});
  return make.wait() == 0;
}

TEST_F(BridgeOnVcan, TlsWithTheBrokersCaConnectsAndAnotherCaIsRefusedClearly) {
  ASSERT_TRUE(make_certificates(dir_.string(), "right"));
  ASSERT_TRUE(make_certificates(dir_.string(), "other"));
  Child broker(
      {"mosquitto", "-c",
       broker_config("allow_anonymous true\ncafile " + path("right-ca.pem") + "\ncertfile " +
                     path("right-server.pem") + "\nkeyfile " + path("right-server.key") + "\n")},
      path("broker.log"));
  ASSERT_TRUE(broker_up());
  Child sub({"mosquitto_sub", "-h", "127.0.0.1", "-p", std::to_string(port()), "--cafile",
             path("right-ca.pem"), "-t", "abcd/#", "-F", "%U %t %p"},
            path("sub.txt"));
  Child bridge({ABCD_BRIDGE, "-c", bridge_config(false, ", ca_file: " + path("right-ca.pem"))},
               path("bridge.log"));
  std::this_thread::sleep_for(4s);
  const auto online = first("sub.txt", "abcd/bridge/availability");
  ASSERT_TRUE(online.has_value()) << testing::slurp(path("bridge.log"));
  EXPECT_EQ(online->payload, "online");
  EXPECT_NE(testing::slurp(path("bridge.log")).find("connected to the MQTT broker"),
            std::string::npos);

  // A CA that did not sign the broker's certificate: said, retried, never connected.
  Child other(
      {ABCD_BRIDGE, "-c",
       write("other.yaml",
             "interface: " + bus() +
                 "\nloops: [{name: tank}]\nmqtt: {port: " + std::to_string(port()) +
                 ", host: 127.0.0.1, client_id: other, ca_file: " + path("other-ca.pem") + "}\n")},
      path("other.log"));
  std::this_thread::sleep_for(6s);
  EXPECT_TRUE(other.running());
  const std::string log = testing::slurp(path("other.log"));
  EXPECT_EQ(log.find("connected to the MQTT broker"), std::string::npos) << log;
  const auto said = log.find("certificate verify failed");
  EXPECT_NE(said, std::string::npos) << log;
  EXPECT_NE(log.find("certificate verify failed", said + 1), std::string::npos)
      << "no second attempt: " << log;
}

TEST_F(BridgeOnVcan, AWrongPasswordIsSaidClearlyAndRetried) {
  const auto passwords = path("passwords");
  Child make({"mosquitto_passwd", "-b", "-c", passwords, "abcd", "right"});
  ASSERT_EQ(make.wait(), 0);
  Child broker({"mosquitto", "-c",
                broker_config("allow_anonymous false\npassword_file " + passwords + "\n")},
               path("broker.log"));
  ASSERT_TRUE(broker_up());
  Child bridge({ABCD_BRIDGE, "-c", bridge_config(false, ", username: abcd, password: wrong")},
               path("bridge.log"));
  std::this_thread::sleep_for(6s);
  EXPECT_TRUE(bridge.running());
  const std::string log = testing::slurp(path("bridge.log"));
  const auto said = log.find("refused the connection");
  ASSERT_NE(said, std::string::npos) << log;
  EXPECT_NE(log.find("not authori", said), std::string::npos) << log;
  EXPECT_NE(log.find("refused the connection", said + 1), std::string::npos)
      << "no second attempt: " << log;
}

}  // namespace
}  // namespace abcd
