// abcd-bridge: abcd's state to MQTT (with Home Assistant discovery) and MQTT commands to the
// bus, in a process of its own so that the control daemon stays off the network
// (docs/bridge.md). The decisions are in abcd::bridge::Bridge; this is the I/O around it.
#include <modbus/modbus.h>
#include <mosquitto.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>
#include <array>
#include <chrono>
#include <condition_variable>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <variant>
#include <vector>

#include "abcd/bridge/bridge.hpp"
#include "abcd/can/socket.hpp"
#include "abcd/canopen/protocol.hpp"
#include "abcd/config/yaml_reader.hpp"
#include "abcd/daemon/frames.hpp"
#include "abcd/util/clock.hpp"
#include "abcd/util/exit_codes.hpp"
#include "abcd/util/reactor.hpp"

namespace {

using abcd::Seconds;
using abcd::bridge::Bridge;
using abcd::bridge::MqttMessage;

Seconds now_s() {
  return std::chrono::duration<double>(abcd::util::monotonic_now()).count();
}

abcd::can::SocketOptions status_frames(const abcd::bridge::BridgeConfig& config) {
  abcd::can::SocketOptions options;
  options.error_frames = false;
  // The frames of a round (0.25 s) wait in the socket: room for thousands.
  options.receive_buffer_bytes = 1 << 20;
  for (unsigned i = 0; i < config.loops.size(); ++i) {
    options.filters.push_back({abcd::daemon::frames::status_phase(i).id, true});
    options.filters.push_back({abcd::daemon::frames::alarms(i).id, true});
    options.filters.push_back({abcd::daemon::frames::counters_page(i).id, true});
    if (const auto node = config.loops[i].node_id) {
      options.filters.push_back({abcd::canopen::heartbeat_id(*node), false});
    }
  }
  return options;
}

// libmosquitto's network loop (connect, reconnect with back-off, keep-alive) runs in a thread
// of its own; the bus and the timer are this thread's. One mutex (mutex_) serialises the two
// over the bridge's state and the CAN socket. The network thread is the bridge's, not
// mosquitto_loop_start's: libmosquitto's loop gives up for good after a TLS error (a broker
// certificate that does not verify, a broker restarted with another one), and the bridge
// must go on trying.
class MqttBridge {
 public:
  MqttBridge(Bridge bridge, abcd::can::CanSocket socket)
      : bridge_(std::move(bridge)), socket_(std::move(socket)) {
    const auto& m = bridge_.config().mqtt;
    client_ = mosquitto_new(m.client_id.c_str(), true, this);
    if (client_ == nullptr) throw std::runtime_error("mosquitto_new failed");
    mosquitto_connect_callback_set(client_, &MqttBridge::on_connect);
    mosquitto_disconnect_callback_set(client_, &MqttBridge::on_disconnect);
    mosquitto_message_callback_set(client_, &MqttBridge::on_message);
    mosquitto_log_callback_set(client_, &MqttBridge::on_log);
    mosquitto_reconnect_delay_set(client_, 1, static_cast<unsigned>(kLongestRetry.count()), true);
    const std::string will_topic = bridge_.bridge_availability_topic();
    const std::string_view offline = Bridge::offline();
    check(mosquitto_will_set(client_, will_topic.c_str(), static_cast<int>(offline.size()),
                             offline.data(), 1, true),
          "setting the last will");
    if (!m.username.empty()) {
      check(mosquitto_username_pw_set(client_, m.username.c_str(),
                                      m.password.empty() ? nullptr : m.password.c_str()),
            "setting the user name");
    }
    if (!m.ca_file.empty()) {
      check(mosquitto_tls_set(client_, m.ca_file.c_str(), nullptr, nullptr, nullptr, nullptr),
            "setting up TLS with " + m.ca_file);
    }
  }
  ~MqttBridge() {
    {
      // With the flag, under the lock the network thread reconnects under: no reconnection
      // can follow this disconnection.
      const std::lock_guard lock(retry_mutex_);
      stopping_ = true;
      mosquitto_disconnect(client_);
    }
    retry_.notify_all();
    if (network_.joinable()) network_.join();
    mosquitto_destroy(client_);
  }
  MqttBridge(const MqttBridge&) = delete;
  MqttBridge& operator=(const MqttBridge&) = delete;
  MqttBridge(MqttBridge&&) = delete;
  MqttBridge& operator=(MqttBridge&&) = delete;

  void start() {
    const auto& m = bridge_.config().mqtt;
    spdlog::info("connecting to the MQTT broker {}:{}{}", m.host, m.port,
                 m.ca_file.empty() ? "" : " (TLS)");
    // Asynchronous: a broker that is not there yet is retried by the network thread.
    const int rc = mosquitto_connect_async(client_, m.host.c_str(), m.port, m.keepalive_s);
    if (rc != MOSQ_ERR_SUCCESS) {
      spdlog::warn("MQTT broker {}:{}: {}; retrying", m.host, m.port, mosquitto_strerror(rc));
    }
    check(mosquitto_threaded_set(client_, true), "making the MQTT client thread-safe");
    network_ = std::thread([this] { network(); });
  }

  // What the bus brought since the last round, then what changed to MQTT. The bus is read in
  // rounds, not at each frame: a module's heartbeat alone is 10 frames a second, and each
  // wake-up would cost more than the frame.
  void on_round() {
    const std::lock_guard lock(mutex_);
    if (interface_down_ && socket_.reopen()) {
      interface_down_ = false;
      spdlog::info("{} is back", socket_.interface());
    }
    const Seconds t = now_s();
    for (int frame = 0; !interface_down_ && frame < kMostFramesPerRound; ++frame) {
      const auto result = socket_.receive();
      if (result.status != abcd::can::ReceiveStatus::kReceived) {
        if (result.status == abcd::can::ReceiveStatus::kInterfaceDown) interface_down_ = true;
        break;
      }
      if (!result.received.is_error) bridge_.on_frame(t, result.received.frame);
    }
    publish_changes();
  }

  // Runs `what` on the bridge and the bus with the network thread kept out.
  template <typename F>
  auto with_bridge(F&& what) {
    const std::lock_guard lock(mutex_);
    return what(bridge_, socket_);
  }

  void stop() {
    const std::lock_guard lock(mutex_);
    const std::string topic = bridge_.bridge_availability_topic();
    const std::string_view offline = Bridge::offline();
    mosquitto_publish(client_, nullptr, topic.c_str(), static_cast<int>(offline.size()),
                      offline.data(), 1, true);
  }

 private:
  // libmosquitto's loop, reconnecting by itself after a lost connection, and started again
  // here after the errors it gives up on, with the same back-off.
  void network() {
    const auto& m = bridge_.config().mqtt;
    for (;;) {
      const int rc = mosquitto_loop_forever(client_, 1000, 1);
      std::unique_lock lock(retry_mutex_);
      if (stopping_) return;
      const std::chrono::seconds delay = retry_delay_;
      spdlog::warn("MQTT broker {}:{}: {}; retrying in {} s", m.host, m.port,
                   mosquitto_strerror(rc), delay.count());
      if (retry_.wait_for(lock, delay, [this] { return stopping_; })) return;
      retry_delay_ = std::min(2 * delay, kLongestRetry);
      (void)mosquitto_reconnect_async(client_);
    }
  }

  static void check(int rc, const std::string& what) {
    if (rc != MOSQ_ERR_SUCCESS) throw std::runtime_error(what + ": " + mosquitto_strerror(rc));
  }

  void publish(const MqttMessage& m) {
    // Not connected: nothing is queued (libmosquitto would keep every QoS 1 message of the
    // outage); the bridge keeps the latest and sends all of it on the next connection.
    if (!connected_) return;
    const int rc =
        mosquitto_publish(client_, nullptr, m.topic.c_str(), static_cast<int>(m.payload.size()),
                          m.payload.data(), 1, m.retain);
    if (rc != MOSQ_ERR_SUCCESS && rc != MOSQ_ERR_NO_CONN) {
      spdlog::warn("publishing {}: {}", m.topic, mosquitto_strerror(rc));
    }
  }

  void publish_changes() {
    for (const auto& message : bridge_.take_changes(now_s())) publish(message);
  }

  static void on_connect(mosquitto* /*client*/, void* self, int rc) {
    static_cast<MqttBridge*>(self)->connected(rc);
  }
  static void on_disconnect(mosquitto* /*client*/, void* self, int rc) {
    auto* bridge = static_cast<MqttBridge*>(self);
    {
      const std::lock_guard lock(bridge->mutex_);
      bridge->connected_ = false;
    }
    if (rc != 0) {
      const auto& m = bridge->bridge_.config().mqtt;
      spdlog::warn("MQTT broker {}:{} lost ({}); reconnecting", m.host, m.port,
                   mosquitto_strerror(rc));
    }
  }
  // libmosquitto's own errors say what no return code does: a TLS certificate that does not
  // verify, a host that does not resolve.
  static void on_log(mosquitto* /*client*/, void* /*self*/, int level, const char* text) {
    if ((level & (MOSQ_LOG_ERR | MOSQ_LOG_WARNING)) != 0 && text != nullptr) {
      spdlog::warn("MQTT: {}", text);
    }
  }
  static void on_message(mosquitto* /*client*/, void* self, const mosquitto_message* message) {
    static_cast<MqttBridge*>(self)->command(message);
  }

  void connected(int rc) {
    const auto& m = bridge_.config().mqtt;
    if (rc != 0) {
      spdlog::error("MQTT broker {}:{} refused the connection: {}; retrying", m.host, m.port,
                    mosquitto_connack_string(rc));
      return;
    }
    spdlog::info("connected to the MQTT broker {}:{}", m.host, m.port);
    {
      const std::lock_guard lock(retry_mutex_);
      retry_delay_ = std::chrono::seconds(1);
    }
    const std::lock_guard lock(mutex_);
    connected_ = true;
    // Before the new list goes out: the broker answers with the retained one of the last run.
    const std::string list = bridge_.discovery_list_topic();
    mosquitto_subscribe(client_, nullptr, list.c_str(), 1);
    if (m.commands) {
      const std::string filter = bridge_.command_filter();
      mosquitto_subscribe(client_, nullptr, filter.c_str(), 1);
    }
    for (const auto& message : bridge_.everything(now_s())) publish(message);
  }

  void command(const mosquitto_message* message) {
    const std::lock_guard lock(mutex_);
    const std::string_view topic = message->topic != nullptr ? message->topic : "";
    const std::string_view payload(static_cast<const char*>(message->payload),
                                   static_cast<std::size_t>(std::max(message->payloadlen, 0)));
    if (topic == bridge_.discovery_list_topic()) {
      // Retained: the last run's list. Not retained: this run's own, echoed back.
      if (!message->retain) return;
      for (const auto& stale : bridge_.retire_stale_discovery(payload)) {
        spdlog::info("Home Assistant entity {} is no longer configured: removed", stale.topic);
        publish(stale);
      }
      return;
    }
    // A retained command would run again at every connection: commands are events.
    if (message->retain) {
      spdlog::warn("MQTT command on {} ignored: it is retained (publish commands without -r)",
                   topic);
      return;
    }
    auto result = bridge_.command(topic, payload);
    if (const auto* refused = std::get_if<std::string>(&result)) {
      spdlog::warn("MQTT command on {} ignored: {}", topic, *refused);
      return;
    }
    const auto status = socket_.send(std::get<abcd::can::Frame>(result));
    if (status == abcd::can::SendStatus::kSent) {
      spdlog::info("MQTT command on {}: sent", topic);
    } else {
      spdlog::warn("MQTT command on {}: not sent, {}", topic,
                   status == abcd::can::SendStatus::kQueueFull ? "the bus queue is full"
                                                               : "the interface is down");
    }
  }

  // A round's frames: 255 loops' status, alarm, counters and 10 Hz heartbeats for 0.25 s are
  // under 1 500; the socket's buffer keeps the rest for the next round.
  static constexpr int kMostFramesPerRound = 4096;

  std::mutex mutex_;
  std::thread network_;
  // The network thread's restarts: the next one's delay, doubled each time up to the longest,
  // and the stop that ends them. Never held together with mutex_.
  static constexpr std::chrono::seconds kLongestRetry{30};
  std::mutex retry_mutex_;
  std::condition_variable retry_;
  std::chrono::seconds retry_delay_{1};
  bool stopping_ = false;
  Bridge bridge_;
  abcd::can::CanSocket socket_;
  mosquitto* client_ = nullptr;
  bool interface_down_ = false;
  bool connected_ = false;
};

// Modbus TCP for SCADA, on the reactor's thread: libmodbus parses and answers each request
// from a register mapping refreshed from the bridge just before; a write to a loop's command
// register becomes an AbcdCommand frame. A few clients at a time; a malformed request or a
// closed connection drops that client only.
class ModbusServer {
 public:
  ModbusServer(const abcd::bridge::ModbusSettings& settings, MqttBridge& mqtt,
               std::size_t registers)
      : mqtt_(mqtt) {
    context_ = modbus_new_tcp(settings.address.c_str(), settings.port);
    if (context_ == nullptr) throw std::runtime_error("modbus_new_tcp failed");
    mapping_ = modbus_mapping_new(0, 0, static_cast<int>(registers), static_cast<int>(registers));
    if (mapping_ == nullptr) throw std::runtime_error("modbus_mapping_new failed");
    // A client that sends a request byte by byte, or not at all, holds this thread (and the
    // bus) for no more than these.
    modbus_set_indication_timeout(context_, 0, 200000);
    modbus_set_byte_timeout(context_, 0, 100000);
    listener_ = modbus_tcp_listen(context_, static_cast<int>(clients_.size()));
    if (listener_ < 0) {
      throw std::runtime_error("Modbus TCP on " + settings.address + ":" +
                               std::to_string(settings.port) + ": " + modbus_strerror(errno));
    }
    spdlog::info("Modbus TCP on {}:{}{}", settings.address, settings.port,
                 settings.commands ? ", commands allowed" : "");
  }
  ~ModbusServer() {
    for (int& fd : clients_) {
      if (fd >= 0) close(fd);
    }
    close_dropped();  // those of the wake-up that stopped the reactor
    if (listener_ >= 0) close(listener_);
    modbus_mapping_free(mapping_);
    modbus_free(context_);
  }
  ModbusServer(const ModbusServer&) = delete;
  ModbusServer& operator=(const ModbusServer&) = delete;
  ModbusServer(ModbusServer&&) = delete;
  ModbusServer& operator=(ModbusServer&&) = delete;

  void watch(abcd::util::Reactor& reactor) {
    reactor.watch([this] { return listener_; }, [this] { accept(); });
    // Closed only after the wake-up: a connection accepted in the same one must not get the
    // number of the one just dropped while that is still being served.
    reactor.after_each([this] { close_dropped(); });
    for (std::size_t i = 0; i < clients_.size(); ++i) {
      reactor.watch([this, i] { return clients_[i]; }, [this, i] { serve(i); });
    }
  }

 private:
  void close_dropped() {
    for (const int fd : dropped_) close(fd);
    dropped_.clear();
  }

  void accept() {
    int listening = listener_;
    const int fd = modbus_tcp_accept(context_, &listening);  // the new connection
    if (fd < 0) return;
    // A client that stops reading must not block the reply.
    const timeval send_timeout{0, 200000};
    setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &send_timeout, sizeof send_timeout);
    for (int& slot : clients_) {
      if (slot < 0) {
        slot = fd;
        return;
      }
    }
    spdlog::warn("Modbus TCP: {} clients already, one more refused", clients_.size());
    close(fd);
  }

  void serve(std::size_t i) {
    std::array<std::uint8_t, MODBUS_TCP_MAX_ADU_LENGTH> request{};
    modbus_set_socket(context_, clients_[i]);
    const int length = modbus_receive(context_, request.data());
    if (length <= 0) {  // closed, or a request libmodbus could not parse: drop the client
      dropped_.push_back(clients_[i]);
      clients_[i] = -1;
      return;
    }
    // Functions 22 and 23 write holding registers too, and a write here is a command: only the
    // two forms writes() knows are let through.
    const int function = request.at(static_cast<std::size_t>(modbus_get_header_length(context_)));
    if (function == MODBUS_FC_MASK_WRITE_REGISTER ||
        function == MODBUS_FC_WRITE_AND_READ_REGISTERS) {
      spdlog::warn("Modbus function {} refused: holding registers are written with 6 or 16",
                   function);
      modbus_reply_exception(context_, request.data(), MODBUS_EXCEPTION_ILLEGAL_FUNCTION);
      return;
    }
    const auto requested = writes(request, length);
    std::optional<abcd::bridge::RefusedWrite> refusal;
    std::uint16_t refused_address = 0;
    std::uint16_t refused_value = 0;
    const auto values = mqtt_.with_bridge([&](Bridge& bridge, abcd::can::CanSocket& /*bus*/) {
      for (const auto& [address, value] : requested) {
        refusal = bridge.refuses_write(address, value);
        refused_address = address;
        refused_value = value;
        if (refusal) break;
      }
      return bridge.input_registers(now_s(),
                                    static_cast<std::size_t>(mapping_->nb_input_registers));
    });
    // Outside the lock: the reply is network I/O, and the MQTT thread must not wait for it.
    if (refusal) {
      // All or nothing: a request with one refused register writes none of them.
      spdlog::warn("Modbus write of {} to register {} refused: {}", refused_value, refused_address,
                   refusal->reason);
      modbus_reply_exception(context_, request.data(), static_cast<unsigned>(refusal->code));
      return;
    }
    std::copy(values.begin(), values.end(), mapping_->tab_input_registers);
    if (modbus_reply(context_, request.data(), length, mapping_) < 0) return;
    if (requested.empty()) return;
    mqtt_.with_bridge([&](Bridge& bridge, abcd::can::CanSocket& socket) {
      // The manual outputs first: a request that writes both means the command at that output.
      for (const bool commands : {false, true}) {
        for (const auto& [address, value] : requested) {
          const bool command =
              abcd::bridge::registers::offset_in_loop(address) == abcd::bridge::registers::kCommand;
          if (command == commands) write(bridge, socket, address, value);
        }
      }
    });
  }

  // The holding registers a request (function 6 or 16) writes, with their values, even a value
  // a register already has: writing the same command twice sends it twice. Only a request that
  // libmodbus carries out: a count, byte count or range it refuses writes nothing.
  [[nodiscard]] std::vector<std::pair<std::uint16_t, std::uint16_t>> writes(
      const std::array<std::uint8_t, MODBUS_TCP_MAX_ADU_LENGTH>& request, int length) const {
    std::vector<std::pair<std::uint16_t, std::uint16_t>> out;
    const int offset = modbus_get_header_length(context_);
    const auto at = [&](int i) {
      const int index = offset + i;
      return index < length ? static_cast<int>(request.at(static_cast<std::size_t>(index))) : 0;
    };
    const auto word = [&](int i) { return static_cast<std::uint16_t>((at(i) << 8) | at(i + 1)); };
    if (length < offset + 5) return out;
    const int function = at(0);
    const int start = word(1);
    if (function == MODBUS_FC_WRITE_SINGLE_REGISTER) {
      if (start < mapping_->nb_registers) out.emplace_back(start, word(3));
      return out;
    }
    if (function != MODBUS_FC_WRITE_MULTIPLE_REGISTERS || length < offset + 6) return out;
    const int count = word(3);
    const bool carried_out = count >= 1 && count <= MODBUS_MAX_WRITE_REGISTERS &&
                             at(5) == 2 * count && start + count <= mapping_->nb_registers &&
                             length >= offset + 6 + 2 * count;
    if (!carried_out) return out;
    for (int k = 0; k < count; ++k) {
      out.emplace_back(static_cast<std::uint16_t>(start + k), word(6 + 2 * k));
    }
    return out;
  }

  static void write(Bridge& bridge, abcd::can::CanSocket& socket, std::uint16_t address,
                    std::uint16_t value) {
    // Refusals were answered before the reply: what is left is a frame or a manual output.
    auto result = bridge.holding_write(address, value);
    if (const auto* frame = std::get_if<abcd::can::Frame>(&result)) {
      const bool sent = socket.send(*frame) == abcd::can::SendStatus::kSent;
      spdlog::info("Modbus command {} to register {}: {}", value, address,
                   sent ? "sent" : "not sent, the bus refused it");
    }
  }

  MqttBridge& mqtt_;
  modbus_t* context_ = nullptr;
  modbus_mapping_t* mapping_ = nullptr;
  int listener_ = -1;
  std::array<int, 4> clients_{-1, -1, -1, -1};
  std::vector<int> dropped_;
};

// The state follows the bus within a round (docs/bridge.md).
constexpr auto kRound = std::chrono::milliseconds(250);

int run(const abcd::bridge::BridgeConfig& config) {
  abcd::can::CanSocket socket(config.interface, status_frames(config));
  MqttBridge mqtt(Bridge(config), std::move(socket));
  abcd::util::Reactor reactor;
  reactor.on_signals({SIGINT, SIGTERM}, [&](int signo) {
    spdlog::info("stopping on signal {}", signo);
    mqtt.stop();
    reactor.stop(0);
  });
  auto next = abcd::util::monotonic_now();
  reactor.on_timer([&] { return next; },
                   [&] {
                     next = abcd::util::monotonic_now() + kRound;
                     mqtt.on_round();
                   });
  std::unique_ptr<ModbusServer> modbus;
  if (config.modbus.enabled) {
    modbus = std::make_unique<ModbusServer>(
        config.modbus, mqtt, mqtt.with_bridge([](Bridge& b, auto&) { return b.register_count(); }));
    modbus->watch(reactor);
  }
  mqtt.start();
  spdlog::info("bridging {} loop(s) on {}", config.loops.size(), config.interface);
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
    return app.exit(e) == 0 ? 0 : abcd::util::kExitUsage;
  }
  if (verbose) spdlog::set_level(spdlog::level::debug);
  // The journal (or a file) sees each line when it happens, not when a buffer fills.
  spdlog::flush_on(spdlog::level::debug);
  mosquitto_lib_init();
  const int code = abcd::util::exit_code_of("abcd-bridge", [&] {
    const auto config = abcd::bridge::load_bridge_config(path);
    if (!check_only) return run(config);
    std::cout << path << ": ok, " << config.loops.size() << " loop(s)\n";
    return 0;
  });
  mosquitto_lib_cleanup();
  return code;
}
