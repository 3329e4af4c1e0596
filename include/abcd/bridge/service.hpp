// abcd-bridge's I/O around bridge::Bridge, all of it on one util::Reactor and one thread:
// the CAN socket of abcd's frames read as soon as one arrives, the heartbeats of the loops'
// modules in rounds, the MQTT client, and the Modbus TCP server when configured.
#pragma once

#include <chrono>
#include <memory>

#include "abcd/bridge/bridge.hpp"
#include "abcd/bridge/mqtt_client.hpp"
#include "abcd/can/socket.hpp"

namespace abcd::util {
class Reactor;
}

namespace abcd::bridge {

class ModbusServer;

class Service {
 public:
  // Opens the bus and, when configured, the Modbus listener; throws what they throw.
  explicit Service(const BridgeConfig& config);
  ~Service();
  Service(const Service&) = delete;
  Service& operator=(const Service&) = delete;
  Service(Service&&) = delete;
  Service& operator=(Service&&) = delete;

  // Registers every source, the timer and the per-wake-up work, and connects.
  void start(util::Reactor& reactor);
  // The bridge offline on the broker and a clean disconnection, before the reactor stops.
  void stop();

 private:
  // A CAN socket with its interface's absence: while it is down, re-opened at each tick.
  struct Bus {
    can::CanSocket socket;
    bool down = false;
  };

  // Reads what `bus` holds into the bridge; the number of frames.
  int drain(Bus& bus);
  void on_frames();
  void on_heartbeats();
  // The work of every wake-up: keep-alive and reconnection, interfaces that came back,
  // heartbeats whose round is due, loops that went quiet.
  void tick();
  [[nodiscard]] std::chrono::nanoseconds next_wakeup() const;
  void publish_changes();
  void on_connected();
  void on_message(std::string_view topic, std::string_view payload, bool retained);
  void command(std::string_view topic, std::string_view payload);
  bool send(const can::Frame& frame);

  Bridge bridge_;
  Bus frames_;
  std::unique_ptr<Bus> heartbeats_;  // when a loop has a module
  // Heartbeats are read in rounds: after a round that found some, the socket is left alone
  // until this instant (nanoseconds::max() while it is watched).
  std::chrono::nanoseconds heartbeats_due_ = std::chrono::nanoseconds::max();
  std::chrono::nanoseconds next_tick_{0};
  MqttClient mqtt_;
  std::unique_ptr<ModbusServer> modbus_;
};

}  // namespace abcd::bridge
