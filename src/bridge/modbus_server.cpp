#include "abcd/bridge/modbus_server.hpp"

#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <spdlog/spdlog.h>
#include <algorithm>
#include <cerrno>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>

#include "abcd/util/clock.hpp"
#include "abcd/util/reactor.hpp"

namespace abcd::bridge {
namespace {

Seconds now_s() {
  return std::chrono::duration<double>(util::monotonic_now()).count();
}

}  // namespace

ModbusServer::ModbusServer(const ModbusSettings& settings, Bridge& bridge, SendFrame send)
    : bridge_(bridge), send_(std::move(send)) {
  context_ = modbus_new_tcp(settings.address.c_str(), settings.port);
  if (context_ == nullptr) throw std::runtime_error("modbus_new_tcp failed");
  const auto registers = static_cast<int>(bridge_.register_count());
  mapping_ = modbus_mapping_new(0, 0, registers, registers);
  if (mapping_ == nullptr) throw std::runtime_error("modbus_mapping_new failed");
  // A client that sends a request byte by byte, or not at all, holds the reactor (the bus
  // and the broker) for no more than these.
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

ModbusServer::~ModbusServer() {
  for (const int fd : clients_) {
    if (fd >= 0) close(fd);
  }
  close_dropped();  // those of the wake-up that stopped the reactor
  if (listener_ >= 0) close(listener_);
  modbus_mapping_free(mapping_);
  modbus_free(context_);
}

void ModbusServer::watch(util::Reactor& reactor) {
  reactor.watch([this] { return listener_; }, [this] { accept(); });
  // Closed only after the wake-up: a connection accepted in the same one must not get the
  // number of the one just dropped while that is still being served.
  reactor.after_each([this] { close_dropped(); });
  for (std::size_t i = 0; i < clients_.size(); ++i) {
    reactor.watch([this, i] { return clients_.at(i); }, [this, i] { serve(i); });
  }
}

void ModbusServer::close_dropped() {
  for (const int fd : dropped_) close(fd);
  dropped_.clear();
}

void ModbusServer::accept() {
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

void ModbusServer::serve(std::size_t client) {
  Request request{};
  modbus_set_socket(context_, clients_.at(client));
  const int length = modbus_receive(context_, request.data());
  if (length <= 0) {  // closed, or a request libmodbus could not parse: drop the client
    dropped_.push_back(clients_.at(client));
    clients_.at(client) = -1;
    return;
  }
  const auto writes = modbus::writes_of(std::span(request.data(), static_cast<std::size_t>(length)),
                                        modbus_get_header_length(context_), mapping_->nb_registers);
  if (refused(request, writes)) return;
  const auto values =
      bridge_.input_registers(now_s(), static_cast<std::size_t>(mapping_->nb_input_registers));
  std::copy(values.begin(), values.end(), mapping_->tab_input_registers);
  if (modbus_reply(context_, request.data(), length, mapping_) < 0) return;
  carry_out(writes);
}

bool ModbusServer::refused(const Request& request,
                           const std::vector<modbus::RegisterWrite>& writes) {
  // Functions 22 and 23 write holding registers too, and a write here is a command: only the
  // two forms writes_of() knows are let through.
  const int function = request.at(static_cast<std::size_t>(modbus_get_header_length(context_)));
  if (function == modbus::kMaskWriteRegister || function == modbus::kWriteAndReadRegisters) {
    spdlog::warn("Modbus function {} refused: holding registers are written with 6 or 16",
                 function);
    modbus_reply_exception(context_, request.data(), MODBUS_EXCEPTION_ILLEGAL_FUNCTION);
    return true;
  }
  // All or nothing: a request with one refused register writes none of them.
  for (const auto& [address, value] : writes) {
    const auto refusal = bridge_.refuses_write(address, value);
    if (!refusal) continue;
    spdlog::warn("Modbus write of {} to register {} refused: {}", value, address, refusal->reason);
    modbus_reply_exception(context_, request.data(), static_cast<unsigned>(refusal->code));
    return true;
  }
  return false;
}

void ModbusServer::carry_out(const std::vector<modbus::RegisterWrite>& writes) {
  // The manual outputs first: a request that writes both means the command at that output.
  for (const bool commands : {false, true}) {
    for (const auto& [address, value] : writes) {
      const bool command = registers::offset_in_loop(address) == registers::kCommand;
      if (command != commands) continue;
      // Refusals were answered before the reply: what is left is a frame or a manual output.
      auto result = bridge_.holding_write(address, value);
      if (const auto* frame = std::get_if<can::Frame>(&result)) {
        spdlog::info("Modbus command {} to register {}: {}", value, address,
                     send_(*frame) ? "sent" : "not sent, the bus refused it");
      }
    }
  }
}

}  // namespace abcd::bridge
