#include "abcd/bridge/mqtt_client.hpp"

#include <mosquitto.h>
#include <poll.h>

#include <spdlog/spdlog.h>
#include <algorithm>
#include <stdexcept>

#include "abcd/util/clock.hpp"
#include "abcd/util/reactor.hpp"

namespace abcd::bridge {
namespace {

void check(int rc, const std::string& what) {
  if (rc != MOSQ_ERR_SUCCESS) throw std::runtime_error(what + ": " + mosquitto_strerror(rc));
}

}  // namespace

MqttClient::MqttClient(const MqttSettings& settings, const MqttMessage& will, Callbacks callbacks)
    : settings_(settings), callbacks_(std::move(callbacks)) {
  client_ = mosquitto_new(settings_.client_id.c_str(), true, this);
  if (client_ == nullptr) throw std::runtime_error("mosquitto_new failed");
  mosquitto_connect_callback_set(client_, &MqttClient::on_connect);
  mosquitto_disconnect_callback_set(client_, &MqttClient::on_disconnect);
  mosquitto_message_callback_set(client_, &MqttClient::on_message);
  mosquitto_log_callback_set(client_, &MqttClient::on_log);
  check(mosquitto_will_set(client_, will.topic.c_str(), static_cast<int>(will.payload.size()),
                           will.payload.data(), 1, will.retain),
        "setting the last will");
  if (!settings_.username.empty()) {
    check(mosquitto_username_pw_set(
              client_, settings_.username.c_str(),
              settings_.password.empty() ? nullptr : settings_.password.c_str()),
          "setting the user name");
  }
  if (!settings_.ca_file.empty()) {
    check(mosquitto_tls_set(client_, settings_.ca_file.c_str(), nullptr, nullptr, nullptr, nullptr),
          "setting up TLS with " + settings_.ca_file);
  }
}

MqttClient::~MqttClient() {
  stopping_ = true;
  mosquitto_destroy(client_);
}

void MqttClient::watch(util::Reactor& reactor) {
  reactor.watch([this] { return mosquitto_socket(client_); }, [this] { on_readable(); });
  reactor.watch_writable(
      [this] { return mosquitto_want_write(client_) ? mosquitto_socket(client_) : -1; },
      [this] { on_writable(); });
}

void MqttClient::start() {
  spdlog::info("connecting to the MQTT broker {}:{}{}", settings_.host, settings_.port,
               settings_.ca_file.empty() ? "" : " (TLS)");
  const int rc = mosquitto_connect_async(client_, settings_.host.c_str(), settings_.port,
                                         settings_.keepalive_s);
  if (rc != MOSQ_ERR_SUCCESS) attempt_failed(rc);
}

void MqttClient::on_tick(std::chrono::nanoseconds now) {
  if (mosquitto_socket(client_) >= 0) {
    if (now < next_keepalive_check_) return;
    next_keepalive_check_ = now + std::chrono::seconds(1);
    check_connection(mosquitto_loop_misc(client_));
    return;
  }
  if (now < retry_at_) return;
  retry_at_ = std::chrono::nanoseconds::max();
  const int rc = mosquitto_reconnect_async(client_);
  if (rc != MOSQ_ERR_SUCCESS) attempt_failed(rc);
}

void MqttClient::on_readable() {
  check_connection(mosquitto_loop_read(client_, 1));
}

void MqttClient::on_writable() {
  // mosquitto_loop, not mosquitto_loop_write: libmosquitto 2.0 carries a TLS handshake that
  // waits for writability on only in mosquitto_loop; given no wait, it polls the socket
  // once and does what is ready.
  check_connection(mosquitto_loop(client_, 0, 1));
}

void MqttClient::check_connection(int rc) {
  if (stopping_ || mosquitto_socket(client_) >= 0 || retry_at_ != std::chrono::nanoseconds::max()) {
    return;
  }
  connected_ = false;
  attempt_failed(rc == MOSQ_ERR_SUCCESS ? MOSQ_ERR_CONN_LOST : rc);
}

void MqttClient::attempt_failed(int rc) {
  if (stopping_) return;
  const std::chrono::seconds delay = retry_delay_.after_failure();
  spdlog::warn("MQTT broker {}:{}: {}; retrying in {} s", settings_.host, settings_.port,
               mosquitto_strerror(rc), delay.count());
  retry_at_ = util::monotonic_now() + delay;
}

void MqttClient::publish(const MqttMessage& message) {
  if (!connected_) return;
  const int rc = mosquitto_publish(client_, nullptr, message.topic.c_str(),
                                   static_cast<int>(message.payload.size()), message.payload.data(),
                                   1, message.retain);
  if (rc != MOSQ_ERR_SUCCESS && rc != MOSQ_ERR_NO_CONN) {
    spdlog::warn("publishing {}: {}", message.topic, mosquitto_strerror(rc));
  }
}

void MqttClient::subscribe(const std::string& filter) {
  mosquitto_subscribe(client_, nullptr, filter.c_str(), 1);
}

void MqttClient::publish_last_and_disconnect(const MqttMessage& last,
                                             std::chrono::milliseconds limit) {
  mosquitto_publish(client_, nullptr, last.topic.c_str(), static_cast<int>(last.payload.size()),
                    last.payload.data(), 1, last.retain);
  stopping_ = true;
  mosquitto_disconnect(client_);
  const auto until = util::monotonic_now() + limit;
  // What a full socket buffer kept back, while there is a socket to write it to.
  while (mosquitto_socket(client_) >= 0 && mosquitto_want_write(client_) &&
         util::monotonic_now() < until) {
    pollfd writable{mosquitto_socket(client_), POLLOUT, 0};
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(until - util::monotonic_now());
    if (poll(&writable, 1, static_cast<int>(std::max<long>(left.count(), 0))) <= 0) break;
    if (mosquitto_loop_write(client_, 1) != MOSQ_ERR_SUCCESS) break;
  }
}

void MqttClient::on_connect(mosquitto* /*client*/, void* self, int rc) {
  static_cast<MqttClient*>(self)->connected(rc);
}

void MqttClient::on_disconnect(mosquitto* /*client*/, void* self, int rc) {
  auto* client = static_cast<MqttClient*>(self);
  client->connected_ = false;
  if (rc != 0 && !client->stopping_) {
    spdlog::warn("MQTT broker {}:{} lost ({}); reconnecting", client->settings_.host,
                 client->settings_.port, mosquitto_strerror(rc));
  }
}

// libmosquitto's own errors say what no return code does: a TLS certificate that does not
// verify, a host that does not resolve.
void MqttClient::on_log(mosquitto* /*client*/, void* /*self*/, int level, const char* text) {
  if ((level & (MOSQ_LOG_ERR | MOSQ_LOG_WARNING)) != 0 && text != nullptr) {
    spdlog::warn("MQTT: {}", text);
  }
}

void MqttClient::on_message(mosquitto* /*client*/, void* self, const mosquitto_message* message) {
  auto* client = static_cast<MqttClient*>(self);
  const std::string_view topic = message->topic != nullptr ? message->topic : "";
  const std::string_view payload(static_cast<const char*>(message->payload),
                                 static_cast<std::size_t>(std::max(message->payloadlen, 0)));
  client->callbacks_.message(topic, payload, message->retain);
}

void MqttClient::connected(int rc) {
  if (rc != 0) {
    spdlog::error("MQTT broker {}:{} refused the connection: {}; retrying", settings_.host,
                  settings_.port, mosquitto_connack_string(rc));
    return;
  }
  spdlog::info("connected to the MQTT broker {}:{}", settings_.host, settings_.port);
  retry_delay_.on_connected();
  connected_ = true;
  callbacks_.connected();
}

}  // namespace abcd::bridge
