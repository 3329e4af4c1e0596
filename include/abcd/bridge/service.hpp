// abcd-bridge's I/O around bridge::Bridge, all of it on one util::Reactor and one thread:
// the CAN socket of abcd's frames read as soon as one arrives, the heartbeats of the loops'
// modules with whatever else wakes it (at least once a second), the MQTT client, and the
// Modbus TCP server when configured.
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

  // Reads what `bus` holds into the bridge, as received at t; the number of frames.
  int drain(Bus& bus, Seconds t);
  // The work of every wake-up: the frames that came, and what they changed to MQTT in the
  // same wake-up; loops that went quiet, keep-alive and reconnection, interfaces that came
  // back.
  void tick();
  [[nodiscard]] std::chrono::nanoseconds next_wakeup() const;
  void publish_changes(Seconds t);
  void on_connected();
  void on_message(std::string_view topic, std::string_view payload, bool retained);
  void command(std::string_view topic, std::string_view payload);
  bool send(const can::Frame& frame);

  Bridge bridge_;
  Bus frames_;
  // When a loop has a module: its heartbeats, read at every wake-up, not waking the bridge.
  std::unique_ptr<Bus> heartbeats_;
  std::chrono::nanoseconds next_tick_{0};
  MqttClient mqtt_;
  std::unique_ptr<ModbusServer> modbus_;
};

}  // namespace abcd::bridge
