// The default SDO server of a CANopen device (CiA 301, 7.2.4): expedited and segmented
// download and upload over an object dictionary, one transfer at a time, with aborts in
// both directions and a timeout when the client goes silent mid-transfer. Fed request
// frames (0x600 + node) and times; answers with frames on 0x580 + node.
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include "abcd/can/frame.hpp"
#include "abcd/canopen/object_dictionary.hpp"
#include "abcd/canopen/protocol.hpp"
#include "abcd/core/types.hpp"

namespace abcd::canopen {

class SdoServer {
 public:
  static constexpr Seconds kDefaultTimeout = 1.0;

  SdoServer(NodeId node, ObjectDictionary& dictionary, Seconds timeout = kDefaultTimeout)
      : node_(node), dictionary_(&dictionary), timeout_(timeout) {}

  // A frame on 0x600 + node; the answer, if any, is returned. Frames that are not 8 bytes
  // are ignored, as CiA 301 has the server do.
  std::optional<can::Frame> on_request(Seconds t, const can::Frame& request);
  // The abort of a transfer whose client went silent, when its time has come.
  std::optional<can::Frame> on_timer(Seconds t);
  [[nodiscard]] Seconds next_wakeup() const { return deadline_; }
  // Forgets a transfer in progress without a word (NMT stop or reset).
  void reset();

  [[nodiscard]] bool in_transfer() const { return state_ != State::kIdle; }
  [[nodiscard]] std::uint64_t ignored_requests() const { return ignored_; }

 private:
  enum class State : std::uint8_t { kIdle, kDownloading, kUploading };

  can::Frame initiate_download(const can::Frame& request);
  can::Frame download_segment(const can::Frame& request);
  can::Frame initiate_upload(const can::Frame& request);
  can::Frame upload_segment(const can::Frame& request);
  can::Frame abort(std::uint16_t index, std::uint8_t subindex, sdo::Abort code);
  [[nodiscard]] can::Frame response(std::uint8_t byte0) const;

  NodeId node_;
  ObjectDictionary* dictionary_;
  Seconds timeout_;
  State state_ = State::kIdle;
  Seconds deadline_ = kNever;
  std::uint16_t index_ = 0;
  std::uint8_t subindex_ = 0;
  std::uint8_t toggle_ = 0;
  std::optional<std::size_t> indicated_size_;
  std::vector<std::uint8_t> buffer_;
  std::size_t offset_ = 0;
  std::uint64_t ignored_ = 0;
};

}  // namespace abcd::canopen
