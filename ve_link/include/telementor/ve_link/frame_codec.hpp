#pragma once
// Framing of the HRTC <-> VE station TCP channel: one Protobuf message per frame.
//
//   offset 0  'T' 'M'   magic (catches a peer that speaks something else)
//          2  u8        frame type (FrameType; one type per message)
//          3  u8        reserved, 0
//          4  u32 BE    payload length in bytes (≤ the decoder's limit)
//          8  payload   the serialized message (telementor.proto.Ve*)
//
// The decoder is incremental (feed whatever recv() returned) and refuses bad input
// with a reason instead of guessing: once it has failed it stays failed, and the
// connection is meant to be closed. Not real-time code (allocates); used on the
// channel's I/O thread.

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace google::protobuf {
class MessageLite;
}

namespace telementor::ve_link {

/// Version carried in VeHello / VeHelloAck; a mismatch is refused at the handshake.
/// 2: the challenge-response handshake (VeChallenge, VeAuth; docs/security.md).
inline constexpr std::uint32_t kProtocolVersion = 2;
inline constexpr std::size_t kFrameHeaderBytes = 8;
/// Default payload limit: a status frame is ~400 bytes, so 64 KiB is generous.
inline constexpr std::size_t kDefaultMaxPayloadBytes = 64 * 1024;

/// One frame type per message of proto/ve.proto.
enum class FrameType : std::uint8_t {
  hello = 1,          ///< VeHello, VE → HRTC, first frame
  hello_ack = 2,      ///< VeHelloAck, HRTC → VE
  status = 3,         ///< VeStatus, HRTC → VE
  command = 4,        ///< VeCommand, VE → HRTC
  command_reply = 5,  ///< VeCommandReply, HRTC → VE
  challenge = 6,      ///< VeChallenge, HRTC → VE, answer to hello
  auth = 7,           ///< VeAuth, VE → HRTC, answer to challenge
};
[[nodiscard]] std::string_view to_string(FrameType t) noexcept;
[[nodiscard]] bool is_known_frame_type(std::uint8_t t) noexcept;

/// Appends one frame holding `message` to `out`. Returns false (out unchanged) if the
/// message cannot be serialized or exceeds max_payload_bytes.
bool append_frame(FrameType type, const google::protobuf::MessageLite& message, std::vector<std::uint8_t>& out,
                  std::size_t max_payload_bytes = kDefaultMaxPayloadBytes);

/// A decoded frame; payload points into the decoder's buffer and is valid until the
/// next feed() or next() call.
struct Frame {
  FrameType type = FrameType::hello;
  std::span<const std::uint8_t> payload;
};

/// Parses a frame's payload into `message`; on failure fills `reason`
/// ("status frame: payload of 17 bytes is not a valid telementor.proto.VeStatus").
bool parse_frame(const Frame& frame, google::protobuf::MessageLite& message, std::string& reason);

/// Incremental frame decoder.
class FrameDecoder {
 public:
  enum class Result : std::uint8_t { frame, need_more, error };

  explicit FrameDecoder(std::size_t max_payload_bytes = kDefaultMaxPayloadBytes);

  /// Appends received bytes (ignored once failed).
  void feed(std::span<const std::uint8_t> bytes);
  /// Extracts the next complete frame into `out`; need_more if none is complete yet;
  /// error (sticky) on bad magic, non-zero reserved byte, unknown type or oversize.
  Result next(Frame& out);
  /// Call when the peer closed the stream: false (and an error) if a frame was cut short.
  bool finish();

  [[nodiscard]] bool failed() const noexcept { return failed_; }
  /// Why it failed, e.g. "frame of 70000 bytes exceeds the limit of 65536 bytes".
  [[nodiscard]] const std::string& error() const noexcept { return error_; }
  /// Bytes buffered but not yet returned as frames.
  [[nodiscard]] std::size_t buffered() const noexcept { return buffer_.size() - read_pos_; }
  /// Frames returned so far.
  [[nodiscard]] std::uint64_t frames() const noexcept { return frames_; }

 private:
  Result fail(std::string reason);

  std::size_t max_payload_bytes_;
  std::vector<std::uint8_t> buffer_;
  std::size_t read_pos_ = 0;
  bool failed_ = false;
  std::string error_;
  std::uint64_t frames_ = 0;
};

}  // namespace telementor::ve_link
