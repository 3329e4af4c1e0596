#include "abcd/canopen/sdo_client.hpp"

#include <algorithm>
#include <stdexcept>
#include <utility>

#include "text.hpp"

namespace abcd::canopen {
namespace {

// Byte 0 of the SDO frames (CiA 301, 7.2.4.3): the specifier in bits 7..5, then
constexpr std::uint8_t kToggle = 0x10;     // t, in segments and their answers
constexpr std::uint8_t kExpedited = 0x02;  // e, in an initiate
constexpr std::uint8_t kSizeSet = 0x01;    // s, in an initiate
constexpr std::uint8_t kLast = 0x01;       // c, in a segment: no more segments
constexpr std::size_t kSegmentBytes = 7;
constexpr std::size_t kExpeditedBytes = 4;

constexpr std::uint8_t command(std::uint8_t specifier) {
  return static_cast<std::uint8_t>(specifier << 5U);
}

std::uint32_t le32(const can::Frame& frame, std::size_t at) {
  return static_cast<std::uint32_t>(frame.data[at]) |
         (static_cast<std::uint32_t>(frame.data[at + 1]) << 8U) |
         (static_cast<std::uint32_t>(frame.data[at + 2]) << 16U) |
         (static_cast<std::uint32_t>(frame.data[at + 3]) << 24U);
}

void put_le32(std::array<std::uint8_t, 8>& bytes, std::size_t at, std::uint32_t value) {
  for (std::size_t i = 0; i < 4; ++i) {
    bytes[at + i] = static_cast<std::uint8_t>(value >> (8U * i));
  }
}

std::array<std::uint8_t, 8> addressed(std::uint8_t byte0, std::uint16_t index,
                                      std::uint8_t subindex) {
  return {byte0,
          static_cast<std::uint8_t>(index & 0xFFU),
          static_cast<std::uint8_t>(index >> 8U),
          subindex,
          0,
          0,
          0,
          0};
}

}  // namespace

std::string SdoResult::describe(NodeId node) const {
  std::string out = direction == SdoDirection::kDownload ? "download " : "upload ";
  out += text::object(index, subindex);
  out += direction == SdoDirection::kDownload ? " to node " : " from node ";
  out += std::to_string(node);
  switch (status) {
    case SdoStatus::kOk:
      out += direction == SdoDirection::kDownload
                 ? ": done"
                 : ": " + std::to_string(data.size()) + " bytes (" + text::bytes(data) + ")";
      return out;
    case SdoStatus::kAbortedByServer:
      out += ": refused by the node: ";
      break;
    case SdoStatus::kAbortedByClient:
      out += ": aborted by abcd: ";
      break;
  }
  out += text::hex(abort_code, 8);
  out += ' ';
  out += sdo::describe(abort_code);
  return out;
}

can::Frame sdo_abort_frame(NodeId node, std::uint16_t index, std::uint8_t subindex,
                           std::uint32_t abort_code) {
  std::array<std::uint8_t, 8> bytes = addressed(command(sdo::kAbort), index, subindex);
  put_le32(bytes, 4, abort_code);
  can::Frame frame;
  frame.id = sdo_request_id(node);
  frame.length = 8;
  std::copy(bytes.begin(), bytes.end(), frame.data.begin());
  return frame;
}

SdoClient::SdoClient(NodeId node, Options options) : node_(node), options_(options) {
  if (node < protocol::kFirstNodeId || node > protocol::kLastNodeId)
    throw std::invalid_argument("CANopen node-ID out of 1..127");
}

void SdoClient::download(Seconds t, std::uint16_t index, std::uint8_t subindex,
                         std::vector<std::uint8_t> data) {
  if (data.empty()) throw std::invalid_argument("an SDO download needs at least one byte");
  Transfer transfer;
  transfer.direction = SdoDirection::kDownload;
  transfer.index = index;
  transfer.subindex = subindex;
  transfer.data = std::move(data);
  queue_.push_back(std::move(transfer));
  if (!active_) start_next(t);
}

void SdoClient::upload(Seconds t, std::uint16_t index, std::uint8_t subindex) {
  Transfer transfer;
  transfer.direction = SdoDirection::kUpload;
  transfer.index = index;
  transfer.subindex = subindex;
  queue_.push_back(std::move(transfer));
  if (!active_) start_next(t);
}

void SdoClient::clear() {
  queue_.clear();
  active_.reset();
  deadline_ = kNever;
}

std::vector<can::Frame> SdoClient::take_outgoing() {
  return std::exchange(outgoing_, {});
}
std::vector<SdoResult> SdoClient::take_results() {
  return std::exchange(results_, {});
}

void SdoClient::start_next(Seconds t) {
  active_.reset();
  deadline_ = kNever;
  if (queue_.empty()) return;
  active_ = std::move(queue_.front());
  queue_.pop_front();
  send_initiate(t);
}

void SdoClient::send_initiate(Seconds t) {
  Transfer& transfer = *active_;
  if (transfer.direction == SdoDirection::kUpload) {
    send(t, addressed(command(sdo::kClientInitiateUpload), transfer.index, transfer.subindex));
    return;
  }
  const std::size_t size = transfer.data.size();
  if (size <= kExpeditedBytes) {
    // n: the bytes of 4..7 that carry no data.
    const auto unused = static_cast<std::uint8_t>((kExpeditedBytes - size) << 2U);
    std::array<std::uint8_t, 8> bytes =
        addressed(command(sdo::kClientInitiateDownload) | unused | kExpedited | kSizeSet,
                  transfer.index, transfer.subindex);
    std::copy(transfer.data.begin(), transfer.data.end(), bytes.begin() + 4);
    send(t, bytes);
    return;
  }
  transfer.segmented = true;
  std::array<std::uint8_t, 8> bytes = addressed(command(sdo::kClientInitiateDownload) | kSizeSet,
                                                transfer.index, transfer.subindex);
  put_le32(bytes, 4, static_cast<std::uint32_t>(size));
  send(t, bytes);
}

void SdoClient::send_download_segment(Seconds t) {
  Transfer& transfer = *active_;
  const std::size_t count = std::min(kSegmentBytes, transfer.data.size() - transfer.offset);
  const bool last = transfer.offset + count == transfer.data.size();
  std::array<std::uint8_t, 8> bytes{};
  bytes[0] = static_cast<std::uint8_t>(command(sdo::kClientDownloadSegment) |
                                       (transfer.toggle ? kToggle : 0U) |
                                       ((kSegmentBytes - count) << 1U) | (last ? kLast : 0U));
  const auto from = transfer.data.begin() + static_cast<std::ptrdiff_t>(transfer.offset);
  std::copy(from, from + static_cast<std::ptrdiff_t>(count), bytes.begin() + 1);
  transfer.offset += count;
  transfer.last_segment_sent = last;
  send(t, bytes);
}

void SdoClient::send_upload_segment_request(Seconds t) {
  std::array<std::uint8_t, 8> bytes{};
  bytes[0] = command(sdo::kClientUploadSegment) | (active_->toggle ? kToggle : 0U);
  send(t, bytes);
}

void SdoClient::send(Seconds t, const std::array<std::uint8_t, 8>& bytes) {
  can::Frame frame;
  frame.id = sdo_request_id(node_);
  frame.length = 8;
  std::copy(bytes.begin(), bytes.end(), frame.data.begin());
  outgoing_.push_back(frame);
  deadline_ = t + options_.timeout;
}

bool SdoClient::on_frame(Seconds t, const can::Frame& frame) {
  if (frame.id != sdo_response_id(node_) || frame.extended || frame.fd || frame.remote) {
    return false;
  }
  // CiA 301 SDO frames are 8 bytes; a shorter one is not an answer (CANopenNode does the
  // same), and an answer when nothing runs is a late one for a transfer already ended.
  if (frame.length != 8 || !active_) return true;
  const std::uint8_t specifier = sdo::specifier(frame.data[0]);
  // An answer that names another object is a late one, for a transfer this client gave up
  // (a node that rebooted mid-boot answers both the request before and the one after its
  // boot-up message): it says nothing about the transfer running now.
  const bool names_object = specifier == sdo::kAbort || specifier == sdo::kServerInitiateDownload ||
                            specifier == sdo::kServerInitiateUpload;
  if (names_object && !addresses_transfer(frame)) return true;
  if (specifier == sdo::kAbort) {
    finish(t, SdoStatus::kAbortedByServer, le32(frame, 4));
    return true;
  }
  if (active_->direction == SdoDirection::kDownload) {
    on_download_answer(t, frame);
  } else {
    on_upload_answer(t, frame);
  }
  return true;
}

bool SdoClient::addresses_transfer(const can::Frame& frame) const {
  const auto index = static_cast<std::uint16_t>(frame.data[1] | (frame.data[2] << 8U));
  return index == active_->index && frame.data[3] == active_->subindex;
}

void SdoClient::on_download_answer(Seconds t, const can::Frame& frame) {
  Transfer& transfer = *active_;
  const std::uint8_t specifier = sdo::specifier(frame.data[0]);
  const bool initiated = transfer.offset > 0 || transfer.last_segment_sent;
  if (!initiated) {
    if (specifier != sdo::kServerInitiateDownload) return abort(t, sdo::Abort::kUnknownCommand);
    if (!addresses_transfer(frame)) return abort(t, sdo::Abort::kIncompatible);
    if (!transfer.segmented) return finish(t, SdoStatus::kOk, 0);
    return send_download_segment(t);
  }
  if (specifier != sdo::kServerDownloadSegment) return abort(t, sdo::Abort::kUnknownCommand);
  if (((frame.data[0] & kToggle) != 0) != transfer.toggle) {
    return abort(t, sdo::Abort::kToggleBit);
  }
  if (transfer.last_segment_sent) return finish(t, SdoStatus::kOk, 0);
  transfer.toggle = !transfer.toggle;
  send_download_segment(t);
}

void SdoClient::on_upload_answer(Seconds t, const can::Frame& frame) {
  if (active_->segmented) {
    on_upload_segment(t, frame);
  } else {
    on_upload_initiate(t, frame);
  }
}

void SdoClient::on_upload_initiate(Seconds t, const can::Frame& frame) {
  Transfer& transfer = *active_;
  const std::uint8_t byte0 = frame.data[0];
  if (sdo::specifier(byte0) != sdo::kServerInitiateUpload) {
    return abort(t, sdo::Abort::kUnknownCommand);
  }
  if (!addresses_transfer(frame)) return abort(t, sdo::Abort::kIncompatible);
  const bool size_set = (byte0 & kSizeSet) != 0;
  if ((byte0 & kExpedited) != 0) {
    // Without s the server leaves the size open: CiA 301 lets the client take all four.
    const std::size_t size = size_set ? kExpeditedBytes - ((byte0 >> 2U) & 0x03U) : 4;
    transfer.data.assign(frame.data.begin() + 4,
                         frame.data.begin() + 4 + static_cast<std::ptrdiff_t>(size));
    return finish(t, SdoStatus::kOk, 0);
  }
  if (size_set) {
    transfer.size = le32(frame, 4);
    if (*transfer.size > options_.max_upload) return abort(t, sdo::Abort::kOutOfMemory);
    transfer.data.reserve(*transfer.size);
  }
  transfer.segmented = true;
  send_upload_segment_request(t);
}

void SdoClient::on_upload_segment(Seconds t, const can::Frame& frame) {
  Transfer& transfer = *active_;
  const std::uint8_t byte0 = frame.data[0];
  if (sdo::specifier(byte0) != sdo::kServerUploadSegment) {
    return abort(t, sdo::Abort::kUnknownCommand);
  }
  if (((byte0 & kToggle) != 0) != transfer.toggle) return abort(t, sdo::Abort::kToggleBit);
  const std::size_t count = kSegmentBytes - ((byte0 >> 1U) & 0x07U);
  const std::size_t limit = transfer.size.value_or(options_.max_upload);
  if (transfer.data.size() + count > limit) {
    return abort(t, transfer.size ? sdo::Abort::kTooLong : sdo::Abort::kOutOfMemory);
  }
  transfer.data.insert(transfer.data.end(), frame.data.begin() + 1,
                       frame.data.begin() + 1 + static_cast<std::ptrdiff_t>(count));
  if ((byte0 & kLast) == 0) {
    transfer.toggle = !transfer.toggle;
    return send_upload_segment_request(t);
  }
  if (transfer.size && transfer.data.size() < *transfer.size) {
    return abort(t, sdo::Abort::kTooShort);
  }
  finish(t, SdoStatus::kOk, 0);
}

void SdoClient::on_tick(Seconds t) {
  if (active_ && t >= deadline_) abort(t, sdo::Abort::kTimeout);
}

void SdoClient::abort(Seconds t, sdo::Abort code) {
  const auto value = static_cast<std::uint32_t>(code);
  outgoing_.push_back(sdo_abort_frame(node_, active_->index, active_->subindex, value));
  finish(t, SdoStatus::kAbortedByClient, value);
}

void SdoClient::finish(Seconds t, SdoStatus status, std::uint32_t abort_code) {
  SdoResult result;
  result.direction = active_->direction;
  result.index = active_->index;
  result.subindex = active_->subindex;
  result.status = status;
  result.abort_code = abort_code;
  result.finished_at = t;
  if (status == SdoStatus::kOk && active_->direction == SdoDirection::kUpload) {
    result.data = std::move(active_->data);
  }
  results_.push_back(std::move(result));
  start_next(t);
}

}  // namespace abcd::canopen
