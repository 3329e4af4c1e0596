// Modbus TCP for SCADA on the reactor: libmodbus parses and answers each request from a
// register mapping refreshed from the bridge just before; a write to a loop's command
// register becomes an AbcdCommand frame. A few clients at a time; a malformed request or a
// closed connection drops that client only.
#pragma once

#include <modbus/modbus.h>

#include <array>
#include <cstdint>
#include <functional>
#include <vector>

#include "abcd/bridge/bridge.hpp"
#include "abcd/bridge/modbus_request.hpp"
#include "abcd/can/frame.hpp"

namespace abcd::util {
class Reactor;
}

namespace abcd::bridge {

class ModbusServer {
 public:
  // Sends a command frame; false when the bus refused it.
  using SendFrame = std::function<bool(const can::Frame&)>;

  // Listens at once; throws std::runtime_error naming the address it could not bind.
  ModbusServer(const ModbusSettings& settings, Bridge& bridge, SendFrame send);
  ~ModbusServer();
  ModbusServer(const ModbusServer&) = delete;
  ModbusServer& operator=(const ModbusServer&) = delete;
  ModbusServer(ModbusServer&&) = delete;
  ModbusServer& operator=(ModbusServer&&) = delete;

  void watch(util::Reactor& reactor);

 private:
  using Request = std::array<std::uint8_t, MODBUS_TCP_MAX_ADU_LENGTH>;

  void close_dropped();
  void accept();
  void serve(std::size_t client);
  // Whether the request's writes were refused (and answered with an exception).
  bool refused(const Request& request, const std::vector<modbus::RegisterWrite>& writes);
  void carry_out(const std::vector<modbus::RegisterWrite>& writes);

  Bridge& bridge_;
  SendFrame send_;
  modbus_t* context_ = nullptr;
  modbus_mapping_t* mapping_ = nullptr;
  int listener_ = -1;
  std::array<int, 4> clients_{-1, -1, -1, -1};
  std::vector<int> dropped_;
};

}  // namespace abcd::bridge
