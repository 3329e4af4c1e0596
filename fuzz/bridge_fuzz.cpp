// libFuzzer target: what abcd-bridge takes from outside, on arbitrary bytes. MQTT commands
// (topic and payload), Modbus holding-register writes and CAN frames reach the bridge's
// logic; the only outcomes are a refusal with a reason or an AbcdCommand frame for one of
// the configured loops with a code of 0-4 and a manual output within the loop's max_output.
// A crash, an exception or any other frame is a finding.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string_view>
#include <variant>

#include "abcd/bridge/bridge.hpp"
#include "abcd/can/signal.hpp"
#include "abcd/daemon/frames.hpp"

namespace {

abcd::bridge::Bridge make_bridge() {
  return abcd::bridge::Bridge(abcd::bridge::parse_bridge_config(
      "loops: [{name: tank, node_id: 1}, {name: sump, max_output: 8}]\nmqtt: {commands: true}\n"
      "modbus: {commands: true}\n",
      "fuzz.yaml"));
}

void check(const abcd::can::Frame& frame) {
  namespace frames = abcd::daemon::frames;
  for (unsigned loop = 0; loop < 2; ++loop) {
    if (frame.id != frames::command(loop).id) continue;
    const auto code = abcd::can::decode(frames::command(loop), frame.payload());
    const auto speed = abcd::can::decode(frames::manual_speed(loop), frame.payload());
    if (frame.extended && code && *code <= 4.0 && speed && *speed <= (loop == 0 ? 10.0 : 8.0)) {
      return;
    }
  }
  std::fprintf(stderr, "a command frame out of bounds: id %x\n", static_cast<unsigned>(frame.id));
  std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static abcd::bridge::Bridge bridge = make_bridge();
  if (size < 1) return 0;
  const std::string_view bytes(reinterpret_cast<const char*>(data) + 1, size - 1);
  switch (data[0] % 3) {
    case 0: {  // an MQTT message: topic up to the first newline, then the payload
      const auto split = bytes.find('\n');
      const std::string_view topic = bytes.substr(0, split);
      const std::string_view payload =
          split == std::string_view::npos ? std::string_view{} : bytes.substr(split + 1);
      auto result = bridge.command(topic, payload);
      if (const auto* frame = std::get_if<abcd::can::Frame>(&result)) check(*frame);
      break;
    }
    case 1: {  // Modbus writes: address and value pairs
      for (std::size_t i = 0; i + 4 <= bytes.size(); i += 4) {
        const auto address = static_cast<std::uint16_t>(
            (static_cast<unsigned char>(bytes[i]) << 8) | static_cast<unsigned char>(bytes[i + 1]));
        const auto value =
            static_cast<std::uint16_t>((static_cast<unsigned char>(bytes[i + 2]) << 8) |
                                       static_cast<unsigned char>(bytes[i + 3]));
        auto result = bridge.holding_write(address, value);
        if (const auto* frame = std::get_if<abcd::can::Frame>(&result)) check(*frame);
      }
      break;
    }
    default: {  // a CAN frame: identifier, length, data
      if (bytes.size() < 5) return 0;
      abcd::can::Frame frame;
      frame.id = (static_cast<std::uint32_t>(static_cast<unsigned char>(bytes[0])) << 24 |
                  static_cast<std::uint32_t>(static_cast<unsigned char>(bytes[1])) << 16 |
                  static_cast<std::uint32_t>(static_cast<unsigned char>(bytes[2])) << 8 |
                  static_cast<unsigned char>(bytes[3])) &
                 0x1FFFFFFFU;
      // The top bit: a standard frame (a heartbeat of the tank's node 1 among them).
      frame.extended = (frame.id & 0x10000000U) == 0;
      if (!frame.extended) frame.id &= 0x7FFU;
      frame.length = static_cast<std::uint8_t>(static_cast<unsigned char>(bytes[4]) % 9);
      for (std::size_t i = 0; i < frame.length && 5 + i < bytes.size(); ++i) {
        frame.data[i] = static_cast<std::uint8_t>(bytes[5 + i]);
      }
      (void)bridge.on_frame(1.0, frame);
      (void)bridge.take_changes(1.0);
      (void)bridge.input_registers(1.0, bridge.register_count());
      for (std::size_t loop = 0; loop < 2; ++loop) (void)bridge.state_message(loop);
      (void)bridge.retire_stale_discovery(bytes);
      break;
    }
  }
  return 0;
}
