#include <telementor/ve_link/frame_codec.hpp>

#include <google/protobuf/message_lite.h>

#include <limits>

namespace telementor::ve_link {
namespace {
constexpr std::uint8_t kMagic0 = 'T';
constexpr std::uint8_t kMagic1 = 'M';
}  // namespace

std::string_view to_string(FrameType t) noexcept {
  switch (t) {
    case FrameType::hello: return "hello";
    case FrameType::hello_ack: return "hello_ack";
    case FrameType::status: return "status";
    case FrameType::command: return "command";
    case FrameType::command_reply: return "command_reply";
    case FrameType::challenge: return "challenge";
    case FrameType::auth: return "auth";
  }
  return "unknown";
}

bool is_known_frame_type(std::uint8_t t) noexcept {
  return t >= static_cast<std::uint8_t>(FrameType::hello) && t <= static_cast<std::uint8_t>(FrameType::auth);
}

bool append_frame(FrameType type, const google::protobuf::MessageLite& message, std::vector<std::uint8_t>& out,
                  std::size_t max_payload_bytes) {
  const std::size_t size = message.ByteSizeLong();
  if (size > max_payload_bytes || size > std::numeric_limits<std::uint32_t>::max()) return false;
  const std::size_t start = out.size();
  out.resize(start + kFrameHeaderBytes + size);
  std::uint8_t* p = out.data() + start;
  p[0] = kMagic0;
  p[1] = kMagic1;
  p[2] = static_cast<std::uint8_t>(type);
  p[3] = 0;
  const auto n = static_cast<std::uint32_t>(size);
  p[4] = static_cast<std::uint8_t>(n >> 24);
  p[5] = static_cast<std::uint8_t>(n >> 16);
  p[6] = static_cast<std::uint8_t>(n >> 8);
  p[7] = static_cast<std::uint8_t>(n);
  if (!message.SerializeToArray(p + kFrameHeaderBytes, static_cast<int>(size))) {
    out.resize(start);
    return false;
  }
  return true;
}

bool parse_frame(const Frame& frame, google::protobuf::MessageLite& message, std::string& reason) {
  if (message.ParseFromArray(frame.payload.data(), static_cast<int>(frame.payload.size()))) return true;
  reason = std::string(to_string(frame.type)) + " frame: payload of " + std::to_string(frame.payload.size()) +
           " bytes is not a valid " + message.GetTypeName();
  return false;
}

FrameDecoder::FrameDecoder(std::size_t max_payload_bytes) : max_payload_bytes_(max_payload_bytes) {}

void FrameDecoder::feed(std::span<const std::uint8_t> bytes) {
  if (failed_ || bytes.empty()) return;
  // Compact lazily so a long-lived connection does not grow the buffer forever.
  if (read_pos_ > 0 && (read_pos_ == buffer_.size() || read_pos_ > 64 * 1024)) {
    buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(read_pos_));
    read_pos_ = 0;
  }
  buffer_.insert(buffer_.end(), bytes.begin(), bytes.end());
}

FrameDecoder::Result FrameDecoder::fail(std::string reason) {
  failed_ = true;
  error_ = std::move(reason);
  buffer_.clear();
  read_pos_ = 0;
  return Result::error;
}

FrameDecoder::Result FrameDecoder::next(Frame& out) {
  if (failed_) return Result::error;
  const std::size_t avail = buffer_.size() - read_pos_;
  const std::uint8_t* p = buffer_.data() + read_pos_;
  // Check what has arrived of the header byte by byte, so garbage is refused as soon
  // as it is seen rather than after waiting for a full header that never comes.
  if (avail >= 1 && p[0] != kMagic0) return fail("bad frame magic at byte 0 of frame " + std::to_string(frames_ + 1) + " (not a telementor VE link peer?)");
  if (avail >= 2 && p[1] != kMagic1) return fail("bad frame magic at byte 1 of frame " + std::to_string(frames_ + 1) + " (not a telementor VE link peer?)");
  if (avail >= 3 && !is_known_frame_type(p[2]))
    return fail("unknown frame type " + std::to_string(p[2]) + " in frame " + std::to_string(frames_ + 1));
  if (avail >= 4 && p[3] != 0) return fail("reserved header byte is " + std::to_string(p[3]) + ", expected 0");
  if (avail < kFrameHeaderBytes) return Result::need_more;
  const std::uint32_t n = (std::uint32_t{p[4]} << 24) | (std::uint32_t{p[5]} << 16) | (std::uint32_t{p[6]} << 8) |
                          std::uint32_t{p[7]};
  if (n > max_payload_bytes_)
    return fail(std::string(to_string(static_cast<FrameType>(p[2]))) + " frame of " + std::to_string(n) +
                " bytes exceeds the limit of " + std::to_string(max_payload_bytes_) + " bytes");
  if (avail < kFrameHeaderBytes + n) return Result::need_more;
  out.type = static_cast<FrameType>(p[2]);
  out.payload = std::span<const std::uint8_t>(p + kFrameHeaderBytes, n);
  read_pos_ += kFrameHeaderBytes + n;
  ++frames_;
  return Result::frame;
}

bool FrameDecoder::finish() {
  if (failed_) return false;
  if (buffered() == 0) return true;
  fail("connection closed inside a frame (" + std::to_string(buffered()) + " bytes of an incomplete frame)");
  return false;
}

}  // namespace telementor::ve_link
