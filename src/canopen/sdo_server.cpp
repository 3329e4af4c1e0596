#include "abcd/canopen/sdo_server.hpp"

#include <algorithm>

namespace abcd::canopen {

namespace {

constexpr std::size_t kSdoLength = 8;
constexpr std::size_t kExpeditedMax = 4;
constexpr std::size_t kSegmentMax = 7;
// Bits of byte 0 (CiA 301, 7.2.4.3).
constexpr std::uint8_t kSizeIndicated = 0x01;
constexpr std::uint8_t kExpedited = 0x02;
constexpr std::uint8_t kLastSegment = 0x01;
constexpr std::uint8_t kToggle = 0x10;

std::uint16_t index_of(const can::Frame& f) {
  return static_cast<std::uint16_t>(f.data[1] | (f.data[2] << 8U));
}

std::uint32_t u32_at(const can::Frame& f, std::size_t at) {
  return static_cast<std::uint32_t>(f.data[at]) |
         (static_cast<std::uint32_t>(f.data[at + 1]) << 8U) |
         (static_cast<std::uint32_t>(f.data[at + 2]) << 16U) |
         (static_cast<std::uint32_t>(f.data[at + 3]) << 24U);
}

void put_u32(can::Frame& f, std::size_t at, std::uint32_t v) {
  for (std::size_t i = 0; i < 4; ++i) f.data[at + i] = static_cast<std::uint8_t>(v >> (8 * i));
}

std::uint8_t with_specifier(std::uint8_t specifier, std::uint8_t bits) {
  return static_cast<std::uint8_t>((specifier << 5U) | bits);
}

}  // namespace

can::Frame SdoServer::response(std::uint8_t byte0) const {
  can::Frame f;
  f.id = sdo_response_id(node_);
  f.length = kSdoLength;
  f.data[0] = byte0;
  return f;
}

can::Frame SdoServer::abort(std::uint16_t index, std::uint8_t subindex, sdo::Abort code) {
  reset();
  can::Frame f = response(with_specifier(sdo::kAbort, 0));
  f.data[1] = static_cast<std::uint8_t>(index & 0xFFU);
  f.data[2] = static_cast<std::uint8_t>(index >> 8U);
  f.data[3] = subindex;
  put_u32(f, 4, static_cast<std::uint32_t>(code));
  return f;
}

void SdoServer::reset() {
  state_ = State::kIdle;
  deadline_ = kNever;
  buffer_.clear();
  offset_ = 0;
  toggle_ = 0;
  indicated_size_.reset();
}

std::optional<can::Frame> SdoServer::on_request(Seconds t, const can::Frame& request) {
  if (request.length != kSdoLength || request.remote || request.extended || request.fd) {
    ++ignored_;
    return std::nullopt;
  }
  const std::uint8_t byte0 = request.data[0];
  std::optional<can::Frame> answer;
  switch (sdo::specifier(byte0)) {
    case sdo::kClientInitiateDownload:
      answer = initiate_download(request);
      break;
    case sdo::kClientInitiateUpload:
      answer = initiate_upload(request);
      break;
    case sdo::kClientDownloadSegment:
      answer = state_ == State::kDownloading
                   ? download_segment(request)
                   : abort(index_, subindex_, sdo::Abort::kUnknownCommand);
      break;
    case sdo::kClientUploadSegment:
      answer = state_ == State::kUploading ? upload_segment(request)
                                           : abort(index_, subindex_, sdo::Abort::kUnknownCommand);
      break;
    case sdo::kAbort:
      reset();  // the client gave up: no answer
      break;
    default:  // block transfers (ccs 5 and 6) and ccs 7
      answer = abort(index_of(request), request.data[3], sdo::Abort::kUnknownCommand);
      break;
  }
  deadline_ = state_ == State::kIdle ? kNever : t + timeout_;
  return answer;
}

std::optional<can::Frame> SdoServer::on_timer(Seconds t) {
  if (state_ == State::kIdle || t < deadline_) return std::nullopt;
  return abort(index_, subindex_, sdo::Abort::kTimeout);
}

can::Frame SdoServer::initiate_download(const can::Frame& request) {
  // A new initiate replaces a transfer in progress: its client has given up on it.
  reset();
  const std::uint8_t byte0 = request.data[0];
  const std::uint16_t index = index_of(request);
  const std::uint8_t subindex = request.data[3];
  const bool size_indicated = (byte0 & kSizeIndicated) != 0;
  if ((byte0 & kExpedited) != 0) {
    std::size_t size = kExpeditedMax;
    if (size_indicated) {
      size = kExpeditedMax - ((byte0 >> 2U) & 0x03U);
    } else if (const Entry* e = dictionary_->find(index, subindex);
               e != nullptr && size_of(e->type) != 0 && size_of(e->type) < kExpeditedMax) {
      size = size_of(e->type);  // no size given: the object's own
    }
    if (auto refused = dictionary_->write(index, subindex, {&request.data[4], size})) {
      return abort(index, subindex, *refused);
    }
  } else {
    const std::size_t size = size_indicated ? u32_at(request, 4) : 0;
    if (auto refused = dictionary_->check_download(index, subindex, size)) {
      return abort(index, subindex, *refused);
    }
    state_ = State::kDownloading;
    index_ = index;
    subindex_ = subindex;
    if (size_indicated) indicated_size_ = size;
  }
  can::Frame f = response(with_specifier(sdo::kServerInitiateDownload, 0));
  std::copy_n(&request.data[1], 3, &f.data[1]);
  return f;
}

can::Frame SdoServer::download_segment(const can::Frame& request) {
  const std::uint8_t byte0 = request.data[0];
  const std::uint8_t toggle = byte0 & kToggle;
  if (toggle != toggle_) return abort(index_, subindex_, sdo::Abort::kToggleBit);
  const std::size_t count = kSegmentMax - ((byte0 >> 1U) & 0x07U);
  buffer_.insert(buffer_.end(), &request.data[1], &request.data[1 + count]);
  const bool last = (byte0 & kLastSegment) != 0;
  if (indicated_size_ &&
      (buffer_.size() > *indicated_size_ || (last && buffer_.size() != *indicated_size_))) {
    return abort(index_, subindex_, sdo::Abort::kLengthMismatch);
  }
  if (last) {
    const std::vector<std::uint8_t> data = std::move(buffer_);
    const std::uint16_t index = index_;
    const std::uint8_t subindex = subindex_;
    reset();
    if (auto refused = dictionary_->write(index, subindex, data)) {
      return abort(index, subindex, *refused);
    }
  } else {
    toggle_ ^= kToggle;
  }
  return response(with_specifier(sdo::kServerDownloadSegment, toggle));
}

can::Frame SdoServer::initiate_upload(const can::Frame& request) {
  reset();
  const std::uint16_t index = index_of(request);
  const std::uint8_t subindex = request.data[3];
  std::vector<std::uint8_t> data;
  if (auto refused = dictionary_->read(index, subindex, data)) {
    return abort(index, subindex, *refused);
  }
  can::Frame f;
  if (!data.empty() && data.size() <= kExpeditedMax) {
    const auto unused = static_cast<std::uint8_t>((kExpeditedMax - data.size()) << 2U);
    f = response(with_specifier(sdo::kServerInitiateUpload,
                                static_cast<std::uint8_t>(unused | kExpedited | kSizeIndicated)));
    std::copy(data.begin(), data.end(), &f.data[4]);
  } else {
    f = response(with_specifier(sdo::kServerInitiateUpload, kSizeIndicated));
    put_u32(f, 4, static_cast<std::uint32_t>(data.size()));
    state_ = State::kUploading;
    index_ = index;
    subindex_ = subindex;
    buffer_ = std::move(data);
  }
  std::copy_n(&request.data[1], 3, &f.data[1]);
  return f;
}

can::Frame SdoServer::upload_segment(const can::Frame& request) {
  const std::uint8_t toggle = request.data[0] & kToggle;
  if (toggle != toggle_) return abort(index_, subindex_, sdo::Abort::kToggleBit);
  const std::size_t count = std::min(kSegmentMax, buffer_.size() - offset_);
  const bool last = offset_ + count == buffer_.size();
  const auto unused = static_cast<std::uint8_t>((kSegmentMax - count) << 1U);
  can::Frame f = response(
      with_specifier(sdo::kServerUploadSegment,
                     static_cast<std::uint8_t>(toggle | unused | (last ? kLastSegment : 0U))));
  std::copy_n(buffer_.begin() + static_cast<std::ptrdiff_t>(offset_), count, &f.data[1]);
  offset_ += count;
  toggle_ ^= kToggle;
  if (last) reset();
  return f;
}

}  // namespace abcd::canopen
