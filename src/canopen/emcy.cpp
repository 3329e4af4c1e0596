#include "abcd/canopen/emcy.hpp"

#include <algorithm>

#include "text.hpp"

namespace abcd::canopen {
namespace {

constexpr std::uint8_t kEmcyLength = 8;

// An identifier of the EMCY range with a valid node-ID (0x080 itself is SYNC).
std::optional<NodeId> emcy_node(const can::Frame& frame) {
  if (frame.extended || frame.id <= kEmcyBase || frame.id > kEmcyBase + protocol::kLastNodeId)
    return std::nullopt;
  return static_cast<NodeId>(frame.id - kEmcyBase);
}

}  // namespace

std::string Emcy::describe() const {
  std::string out = "EMCY ";
  out += text::hex(error_code, 4);
  out += ' ';
  out += emcy::describe(error_code);
  out += ", error register ";
  out += text::hex(error_register, 2);
  out += ", manufacturer ";
  out += text::bytes(manufacturer);
  return out;
}

std::optional<Emcy> decode_emcy(const can::Frame& frame) {
  const std::optional<NodeId> node = emcy_node(frame);
  if (!node || frame.remote || frame.length < kEmcyLength) return std::nullopt;
  Emcy emcy;
  emcy.node = *node;
  emcy.error_code = static_cast<std::uint16_t>(frame.data[0] | (frame.data[1] << 8U));
  emcy.error_register = frame.data[2];
  std::copy(frame.data.begin() + 3, frame.data.begin() + 8, emcy.manufacturer.begin());
  return emcy;
}

std::string emcy_problem(const can::Frame& frame) {
  const std::optional<NodeId> node = emcy_node(frame);
  if (!node) return {};
  const std::string who = "EMCY of node " + std::to_string(*node);
  if (frame.remote) return who + " is a remote frame";
  if (frame.length < kEmcyLength) {
    return who + " has " + std::to_string(frame.length) + " bytes, not 8";
  }
  return {};
}

}  // namespace abcd::canopen
