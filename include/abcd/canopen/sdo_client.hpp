// A CiA 301 SDO client for one node's default SDO channel (requests on 0x600+n, answers on
// 0x580+n): expedited and segmented download and upload, one transfer at a time, the others
// queued in order. Like every CANopen piece of abcd it owns no socket and no clock: it is
// handed the frames from the node and the time, and answers with the frames to send, its
// next wake-up and the results of finished transfers.
#pragma once

#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <vector>

#include "abcd/can/frame.hpp"
#include "abcd/canopen/protocol.hpp"
#include "abcd/core/types.hpp"

namespace abcd::canopen {

enum class SdoDirection : std::uint8_t { kDownload, kUpload };

enum class SdoStatus : std::uint8_t {
  kOk,
  kAbortedByServer,  // the node sent an SDO abort
  kAbortedByClient,  // a timeout or a protocol error: this client sent the abort
};

struct SdoResult {
  SdoDirection direction = SdoDirection::kUpload;
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  SdoStatus status = SdoStatus::kOk;
  std::uint32_t abort_code = 0;    // 0 when ok
  std::vector<std::uint8_t> data;  // what an upload read
  Seconds finished_at = 0.0;

  [[nodiscard]] bool ok() const { return status == SdoStatus::kOk; }
  [[nodiscard]] bool timed_out() const {
    return status == SdoStatus::kAbortedByClient &&
           abort_code == static_cast<std::uint32_t>(sdo::Abort::kTimeout);
  }
  // "download 0x1017 sub 0 to node 5: refused by the node: 0x06010002 attempt to write a
  // read only object"
  [[nodiscard]] std::string describe(NodeId node) const;
};

class SdoClient {
 public:
  struct Options {
    // How long the client waits for each answer of the server before it aborts with
    // 0x05040000; every answer of a segmented transfer starts the wait again.
    Seconds timeout = 0.5;
    // An upload longer than this is aborted with 0x05040005 (out of memory).
    std::size_t max_upload = 4096;
  };

  explicit SdoClient(NodeId node) : SdoClient(node, Options{}) {}
  SdoClient(NodeId node, Options options);

  // Queue a transfer; it starts at once when none is running. `data` must not be empty
  // (std::invalid_argument).
  void download(Seconds t, std::uint16_t index, std::uint8_t subindex,
                std::vector<std::uint8_t> data);
  void upload(Seconds t, std::uint16_t index, std::uint8_t subindex);

  // Takes the frames of the node's SDO server (0x580+n) and ignores every other frame;
  // true when the frame was this client's.
  bool on_frame(Seconds t, const can::Frame& frame);
  void on_tick(Seconds t);
  [[nodiscard]] Seconds next_wakeup() const { return deadline_; }

  [[nodiscard]] std::vector<can::Frame> take_outgoing();
  [[nodiscard]] std::vector<SdoResult> take_results();

  // No transfer running and none queued.
  [[nodiscard]] bool idle() const { return !active_ && queue_.empty(); }
  // Forgets the running and the queued transfers without a frame or a result: for a node
  // that rebooted, whose server has forgotten them too.
  void clear();

  [[nodiscard]] NodeId node() const { return node_; }
  [[nodiscard]] const Options& options() const { return options_; }

 private:
  struct Transfer {
    SdoDirection direction = SdoDirection::kUpload;
    std::uint16_t index = 0;
    std::uint8_t subindex = 0;
    std::vector<std::uint8_t> data;   // what to write, or what was read so far
    std::size_t offset = 0;           // download: bytes sent in segments so far
    std::optional<std::size_t> size;  // upload: the size the server indicated
    bool segmented = false;
    bool toggle = false;  // the toggle bit of the next segment
    bool last_segment_sent = false;
  };

  void start_next(Seconds t);
  void send_initiate(Seconds t);
  void send_download_segment(Seconds t);
  void send_upload_segment_request(Seconds t);
  void on_download_answer(Seconds t, const can::Frame& frame);
  void on_upload_answer(Seconds t, const can::Frame& frame);
  void on_upload_initiate(Seconds t, const can::Frame& frame);
  void on_upload_segment(Seconds t, const can::Frame& frame);
  // Sends an abort with `code` and ends the transfer with it.
  void abort(Seconds t, sdo::Abort code);
  void finish(Seconds t, SdoStatus status, std::uint32_t abort_code);
  void send(Seconds t, const std::array<std::uint8_t, 8>& bytes);
  [[nodiscard]] bool addresses_transfer(const can::Frame& frame) const;

  NodeId node_;
  Options options_;
  std::deque<Transfer> queue_;
  std::optional<Transfer> active_;
  Seconds deadline_ = kNever;
  std::vector<can::Frame> outgoing_;
  std::vector<SdoResult> results_;
};

// The 8-byte frame of an SDO abort from the client, as CiA 301 lays it out.
[[nodiscard]] can::Frame sdo_abort_frame(NodeId node, std::uint16_t index, std::uint8_t subindex,
                                         std::uint32_t abort_code);

}  // namespace abcd::canopen
