// libmosquitto on the reactor, no thread of its own: its socket's readability drives
// mosquitto_loop_read, its queued output the wait for writability, and the periodic tick
// mosquitto_loop_misc (keep-alive) and the reconnection with back-off. The bridge's own
// reconnection, not libmosquitto's: its loop gives up for good after a TLS error (a broker
// certificate that does not verify, a broker restarted with another one), and the bridge
// must go on trying.
#pragma once

#include <chrono>
#include <functional>
#include <string>
#include <string_view>

#include "abcd/bridge/bridge.hpp"
#include "abcd/bridge/retry_delay.hpp"

struct mosquitto;
struct mosquitto_message;

namespace abcd::util {
class Reactor;
}

namespace abcd::bridge {

class MqttClient {
 public:
  struct Callbacks {
    // The broker accepted the connection: subscribe, then publish everything.
    std::function<void()> connected;
    std::function<void(std::string_view topic, std::string_view payload, bool retained)> message;
  };
  // Throws std::runtime_error naming the setting libmosquitto refused. `will` is published by
  // the broker when the connection ends without a disconnection.
  MqttClient(const MqttSettings& settings, const MqttMessage& will, Callbacks callbacks);
  ~MqttClient();
  MqttClient(const MqttClient&) = delete;
  MqttClient& operator=(const MqttClient&) = delete;
  MqttClient(MqttClient&&) = delete;
  MqttClient& operator=(MqttClient&&) = delete;

  // The socket, whatever its number after a reconnection, watched for reading, and for
  // writing while libmosquitto has output queued.
  void watch(util::Reactor& reactor);
  // Asynchronous: a broker that is not there yet is retried with the back-off.
  void start();
  // Keep-alive (at most once a second: libmosquitto counts it in seconds), and the next
  // attempt once it is due; called at every wake-up.
  void on_tick(std::chrono::nanoseconds now);
  // When on_tick() has something to do at the latest (the next attempt);
  // nanoseconds::max() when nothing but the keep-alive.
  [[nodiscard]] std::chrono::nanoseconds next_attempt() const { return retry_at_; }

  [[nodiscard]] bool connected() const { return connected_; }
  // Not connected: nothing is queued (libmosquitto would keep every QoS 1 message of the
  // outage); the bridge keeps the latest and sends all of it on the next connection.
  void publish(const MqttMessage& message);
  void subscribe(const std::string& filter);
  // The last message and a clean disconnection, written out before the return (within
  // `limit`), so that the broker does not publish the will of a bridge stopped on purpose.
  void publish_last_and_disconnect(const MqttMessage& last, std::chrono::milliseconds limit);

 private:
  static void on_connect(mosquitto* client, void* self, int rc);
  static void on_disconnect(mosquitto* client, void* self, int rc);
  static void on_message(mosquitto* client, void* self, const mosquitto_message* message);
  static void on_log(mosquitto* client, void* self, int level, const char* text);

  void connected(int rc);
  void on_readable();
  void on_writable();
  // After a call into libmosquitto that returned rc: a connection or an attempt that has
  // ended (no socket left) is tried again after the back-off.
  void check_connection(int rc);
  void attempt_failed(int rc);

  const MqttSettings settings_;
  Callbacks callbacks_;
  mosquitto* client_ = nullptr;
  RetryDelay retry_delay_;
  std::chrono::nanoseconds retry_at_ = std::chrono::nanoseconds::max();  // max: none due
  std::chrono::nanoseconds next_keepalive_check_{0};
  bool connected_ = false;
  bool stopping_ = false;
};

}  // namespace abcd::bridge
