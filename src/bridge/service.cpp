#include "abcd/bridge/service.hpp"

#include <spdlog/spdlog.h>
#include <algorithm>
#include <variant>

#include "abcd/bridge/modbus_server.hpp"
#include "abcd/canopen/protocol.hpp"
#include "abcd/daemon/frames.hpp"
#include "abcd/protocol/identifiers.hpp"
#include "abcd/util/clock.hpp"
#include "abcd/util/reactor.hpp"

namespace abcd::bridge {
namespace {

using namespace std::chrono_literals;

// The longest a wake-up waits for keep-alive, loops gone quiet and interfaces that came back
// when nothing else wakes the bridge.
constexpr std::chrono::nanoseconds kTick = 1s;
// The frames one wake-up takes at most; the socket's buffer keeps the rest for the next.
constexpr int kMostFramesPerWakeUp = 4096;

Seconds seconds_of(std::chrono::nanoseconds t) {
  return std::chrono::duration<double>(t).count();
}

can::SocketOptions options(std::vector<can::Filter> filters) {
  can::SocketOptions options;
  options.error_frames = false;
  options.filters = std::move(filters);
  // Room for the frames of a wake-up that comes late.
  options.receive_buffer_bytes = 1 << 20;
  return options;
}

can::SocketOptions abcd_frames(const BridgeConfig& config) {
  std::vector<can::Filter> filters;
  for (unsigned i = 0; i < config.loops.size(); ++i) {
    filters.push_back({daemon::frames::status_phase(i).id, true});
    filters.push_back({daemon::frames::alarms(i).id, true});
    filters.push_back({daemon::frames::counters_page(i).id, true});
    filters.push_back({daemon::frames::flows(i, protocol::flows::kPage).id, true});
  }
  return options(std::move(filters));
}

// The modules' heartbeats and TPDO1s, read at every wake-up but waking nothing. Empty when no
// loop has a module: a socket without filters would receive every frame.
std::vector<can::Filter> heartbeat_filters(const BridgeConfig& config) {
  std::vector<can::Filter> filters;
  for (const auto& loop : config.loops) {
    if (!loop.node_id) continue;
    filters.push_back({canopen::heartbeat_id(*loop.node_id), false});
    filters.push_back({protocol::kTpdo1Base + *loop.node_id, false});  // the floats
  }
  return filters;
}

}  // namespace

Service::Service(const BridgeConfig& config)
    : bridge_(config),
      frames_{can::CanSocket(config.interface, abcd_frames(config))},
      mqtt_(config.mqtt,
            {bridge_.bridge_availability_topic(), std::string(Bridge::offline()), true},
            {[this] { on_connected(); },
             [this](std::string_view topic, std::string_view payload, bool retained) {
               on_message(topic, payload, retained);
             }}) {
  if (auto filters = heartbeat_filters(config); !filters.empty()) {
    heartbeats_ =
        std::make_unique<Bus>(Bus{can::CanSocket(config.interface, options(std::move(filters)))});
  }
  if (config.modbus.enabled) {
    modbus_ = std::make_unique<ModbusServer>(config.modbus, bridge_,
                                             [this](const can::Frame& f) { return send(f); });
  }
}

Service::~Service() = default;

void Service::start(util::Reactor& reactor) {
  // A re-opened socket has a new descriptor: the reactor asks for it before every wait.
  // Read by tick(), which follows every wake-up, this one's in the same.
  reactor.watch([this] { return frames_.down ? -1 : frames_.socket.fd(); }, [] {});
  mqtt_.watch(reactor);
  if (modbus_) modbus_->watch(reactor);
  reactor.on_timer([this] { return next_wakeup(); }, [] {});
  reactor.after_each([this] { tick(); });
  mqtt_.start();
  tick();
  spdlog::info("bridging {} loop(s) on {}", bridge_.config().loops.size(),
               bridge_.config().interface);
}

void Service::stop() {
  mqtt_.publish_last_and_disconnect(
      {bridge_.bridge_availability_topic(), std::string(Bridge::offline()), true}, 500ms);
}

int Service::drain(Bus& bus, Seconds t) {
  int frames = 0;
  while (!bus.down && frames < kMostFramesPerWakeUp) {
    const auto result = bus.socket.receive();
    if (result.status != can::ReceiveStatus::kReceived) {
      bus.down = result.status == can::ReceiveStatus::kInterfaceDown;
      break;
    }
    ++frames;
    if (!result.received.is_error) bridge_.on_frame(t, result.received.frame);
  }
  return frames;
}

void Service::tick() {
  // One clock reading for the whole wake-up: the bridge is idle but for these, and under a
  // hypervisor without a fast clock each reading is a system call.
  const auto now = util::monotonic_now();
  const Seconds t = seconds_of(now);
  drain(frames_, t);
  // Not watched: a module's heartbeat alone is 10 frames a second, and a wake-up costs more
  // than a frame. What came since the last wake-up is read with it.
  if (heartbeats_) drain(*heartbeats_, t);
  publish_changes(t);
  mqtt_.on_tick(now);
  for (Bus* bus : {&frames_, heartbeats_.get()}) {
    if (bus == nullptr || !bus->down || !bus->socket.reopen()) continue;
    bus->down = false;
    spdlog::info("{} is back", bus->socket.interface());
  }
  // Moved on only when half of it has passed: the timer is re-armed (a system call) at most
  // twice a tick, not at every frame.
  if (next_tick_ - now < kTick / 2) next_tick_ = now + kTick;
}

std::chrono::nanoseconds Service::next_wakeup() const {
  return std::min(next_tick_, mqtt_.next_attempt());
}

void Service::publish_changes(Seconds t) {
  for (const auto& message : bridge_.take_changes(t)) {
    mqtt_.publish(message);
  }
}

void Service::on_connected() {
  // Before the new list goes out: the broker answers with the retained one of the last run.
  mqtt_.subscribe(bridge_.discovery_list_topic());
  if (bridge_.config().mqtt.commands) mqtt_.subscribe(bridge_.command_filter());
  for (const auto& message : bridge_.everything(seconds_of(util::monotonic_now()))) {
    mqtt_.publish(message);
  }
}

void Service::on_message(std::string_view topic, std::string_view payload, bool retained) {
  if (topic == bridge_.discovery_list_topic()) {
    // Retained: the last run's list. Not retained: this run's own, echoed back.
    if (!retained) return;
    for (const auto& stale : bridge_.retire_stale_discovery(payload)) {
      spdlog::info("Home Assistant entity {} is no longer configured: removed", stale.topic);
      mqtt_.publish(stale);
    }
    return;
  }
  // A retained command would run again at every connection: commands are events.
  if (retained) {
    spdlog::warn("MQTT command on {} ignored: it is retained (publish commands without -r)", topic);
    return;
  }
  command(topic, payload);
}

void Service::command(std::string_view topic, std::string_view payload) {
  auto result = bridge_.command(topic, payload);
  if (const auto* refused = std::get_if<std::string>(&result)) {
    spdlog::warn("MQTT command on {} ignored: {}", topic, *refused);
    return;
  }
  const auto status = frames_.socket.send(std::get<can::Frame>(result));
  if (status == can::SendStatus::kSent) {
    spdlog::info("MQTT command on {}: sent", topic);
  } else {
    spdlog::warn(
        "MQTT command on {}: not sent, {}", topic,
        status == can::SendStatus::kQueueFull ? "the bus queue is full" : "the interface is down");
  }
}

bool Service::send(const can::Frame& frame) {
  return frames_.socket.send(frame) == can::SendStatus::kSent;
}

}  // namespace abcd::bridge
