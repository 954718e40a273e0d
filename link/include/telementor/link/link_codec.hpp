#pragma once
// The haptic channel's wire codec and validator (proto/haptic.proto).
//
// Wire format of one datagram: the protobuf-encoded telementor.proto.Envelope followed by
// a 4-byte CRC-32 (little endian) of those bytes. UDP's own checksum catches real wire
// errors, but the in-process emulator corrupts payloads after it, and a corrupted datagram
// must be rejected (and counted) rather than parsed into plausible nonsense.
//
// Real-time safety: after construction, encode() and decode() never allocate, lock or
// throw (protobuf messages are reused; decoding parses into an Arena whose only block is
// owned by the codec and recycled per datagram). One Encoder / Decoder per thread.

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string_view>

#include "telementor/core/role.hpp"
#include "telementor/core/clock.hpp"
#include "telementor/link/port_energy.hpp"
#include "telementor/predictor/remote_predictor.hpp"

namespace telementor::link {

using predictor::MotionState;
using predictor::Vec3;

/// The protocol version this build speaks (Envelope.protocol_version).
inline constexpr std::uint32_t kProtocolVersion = 1;
/// Largest datagram the codec produces or accepts, bytes (protobuf + CRC trailer).
inline constexpr std::size_t kMaxWireBytes = 512;
/// Bytes of the CRC trailer.
inline constexpr std::size_t kCrcBytes = 4;

/// CRC-32 (IEEE 802.3, as zlib) of the protobuf bytes: the datagram's 4-byte trailer.
[[nodiscard]] std::uint32_t wire_crc32(std::span<const std::byte> bytes) noexcept;


/// Bits of SampleMessage::flags (haptic.proto SampleFlag).
namespace sample_flags {
inline constexpr std::uint32_t kForceActive = 1;
inline constexpr std::uint32_t kDeviceFault = 2;
inline constexpr std::uint32_t kTimingOverrun = 4;
inline constexpr std::uint32_t kAdaptiveActive = 8;
/// The sender's playout of our samples is starving (HapticChannelConfig::starving_share).
inline constexpr std::uint32_t kPlayoutStarving = 16;
}  // namespace sample_flags

/// One device state (HapticSample). Times on the sender's clock.
struct SampleMessage {
  std::uint64_t sequence = 0;  ///< 1, 2, 3, ... per session
  core::Nanos send_time{0};          ///< sender's monotonic clock when the state was sampled
  MotionState state;           ///< p (mm), v (mm/s), a (mm/s²), j (mm/s³), device frame
  Vec3 force_n = Vec3::Zero(); ///< guiding force applied by the sender, N
  std::uint32_t flags = 0;     ///< sample_flags bits
  PortEnergy energy{};         ///< the sender's input-energy books (epoch 0: none sent)
  /// Of the sender's recent playout frames, the share starved, per mille (0..1000; an
  /// older sender sends none: 0). Goes with sample_flags::kPlayoutStarving.
  std::uint32_t starved_permille = 0;
};
struct SyncRequestMessage {
  std::uint32_t exchange_id = 0;
  core::Nanos t1_origin{0};  ///< requester's clock
};
struct SyncReplyMessage {
  std::uint32_t exchange_id = 0;
  core::Nanos t1_origin{0};    ///< requester's clock (echoed)
  core::Nanos t2_receive{0};   ///< responder's clock
  core::Nanos t3_transmit{0};  ///< responder's clock
};
struct HelloMessage {
  bool ack = false;
  core::Nanos sample_period{0};
  core::Nanos send_time{0};  ///< sender's clock
};
struct ByeMessage {
  std::uint64_t last_sequence = 0;
  std::uint32_t reason = 0;
};
/// A peer's summary of its receive side (StatusReport); durations rounded to µs on the wire.
struct StatusMessage {
  std::uint64_t sent = 0, received = 0, lost = 0, late = 0, duplicate = 0, reordered = 0, malformed = 0,
                rejected = 0;
  core::Nanos delay_p50{0}, delay_p99{0}, jitter{0}, max_delay_budget{0}, rtt{0};
  core::Nanos clock_offset{0};
  std::uint32_t link_state = 0;
};

enum class MessageKind : std::uint8_t { none = 0, sample, sync_request, sync_reply, hello, bye, status };
[[nodiscard]] std::string_view to_string(MessageKind k) noexcept;

/// A decoded or to-be-encoded datagram: the header plus the body selected by `kind`
/// (the other bodies are unspecified). Plain data, fixed size, no heap.
struct Message {
  std::uint32_t version = kProtocolVersion;
  std::uint64_t session_id = 0;
  core::Role sender = core::Role::unspecified;
  MessageKind kind = MessageKind::none;
  SampleMessage sample;
  SyncRequestMessage sync_request;
  SyncReplyMessage sync_reply;
  HelloMessage hello;
  ByeMessage bye;
  StatusMessage status;
};

/// Why a datagram was refused. Every reason is counted; a refused datagram is never passed on.
enum class RejectReason : std::uint8_t {
  accepted = 0,
  empty,                 ///< zero bytes
  truncated,             ///< cut by the transport, or a required part of the body is missing
  oversized,             ///< larger than kMaxWireBytes
  bad_checksum,          ///< CRC trailer does not match (corruption)
  malformed,             ///< not a parsable Envelope
  unknown_version,       ///< protocol_version != kProtocolVersion
  wrong_session,         ///< session_id differs from ours
  wrong_role,            ///< not sent by the peer's role
  no_body,               ///< the oneof is empty (or a body this build does not know)
  bad_sequence,          ///< sample sequence 0
  non_finite,            ///< NaN or Inf in any number
  position_out_of_range, ///< |p| on some axis beyond the workspace bound
  speed_out_of_range,    ///< |v| beyond the speed bound
  acceleration_out_of_range,
  jerk_out_of_range,
  force_out_of_range,
  energy_out_of_range,   ///< a passivity energy book negative
  starved_out_of_range,  ///< playout_starved_permille above 1000
  kCount
};
inline constexpr std::size_t kRejectReasonCount = static_cast<std::size_t>(RejectReason::kCount);
[[nodiscard]] std::string_view to_string(RejectReason r) noexcept;

/// Plausibility bounds for received samples (configurable; defaults suit desktop haptic devices).
struct ValidationLimits {
  double max_abs_position_mm = 1000.0;          ///< per axis, device frame
  double max_speed_mm_s = 10'000.0;             ///< Euclidean norm
  double max_acceleration_mm_s2 = 1.0e6;        ///< Euclidean norm
  double max_jerk_mm_s3 = 1.0e9;                ///< Euclidean norm
  double max_force_n = 100.0;                   ///< Euclidean norm
  /// Throws std::invalid_argument naming the field when a bound is not finite and > 0.
  void validate() const;
};

/// Who we accept datagrams from.
struct PeerExpectation {
  std::uint64_t session_id = 0;
  core::Role peer_role = core::Role::unspecified;  ///< unspecified: any role but our own is not checked
};

/// Counts of refused datagrams by reason (index = RejectReason). Plain, single-threaded.
struct RejectCounters {
  std::array<std::uint64_t, kRejectReasonCount> by_reason{};
  void count(RejectReason r) noexcept { ++by_reason[static_cast<std::size_t>(r)]; }
  [[nodiscard]] std::uint64_t operator[](RejectReason r) const noexcept {
    return by_reason[static_cast<std::size_t>(r)];
  }
  /// Datagrams that could not be read at all (empty, truncated, oversized, checksum, parse).
  [[nodiscard]] std::uint64_t malformed() const noexcept;
  /// Datagrams read but refused (version, session, role, body, values).
  [[nodiscard]] std::uint64_t rejected() const noexcept;
};

/// Checks a decoded message against the expectation and limits (no I/O, noexcept).
[[nodiscard]] RejectReason validate(const Message& m, const PeerExpectation& peer,
                                    const ValidationLimits& limits) noexcept;

/// Encodes Messages into caller buffers. Not thread-safe; allocation-free after construction.
class Encoder {
 public:
  Encoder();
  ~Encoder();
  Encoder(const Encoder&) = delete;
  Encoder& operator=(const Encoder&) = delete;
  /// Writes m into out (protobuf + CRC). Returns the byte count, 0 if out is too small or
  /// m.kind is none. noexcept, no allocation.
  [[nodiscard]] std::size_t encode(const Message& m, std::span<std::byte> out) noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Decodes and validates datagrams. Not thread-safe; allocation-free after construction.
class Decoder {
 public:
  explicit Decoder(PeerExpectation peer = {}, ValidationLimits limits = {});
  ~Decoder();
  Decoder(const Decoder&) = delete;
  Decoder& operator=(const Decoder&) = delete;

  /// Parses and validates one datagram into out. `transport_truncated` is DatagramInfo::truncated.
  /// Returns accepted, or the reason (also counted in counters()). noexcept, no allocation.
  [[nodiscard]] RejectReason decode(std::span<const std::byte> datagram, Message& out,
                                    bool transport_truncated = false) noexcept;

  [[nodiscard]] const RejectCounters& counters() const noexcept { return counters_; }
  [[nodiscard]] const PeerExpectation& peer() const noexcept { return peer_; }
  void set_peer(const PeerExpectation& peer) noexcept { peer_ = peer; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  PeerExpectation peer_;
  ValidationLimits limits_;
  RejectCounters counters_;
};

}  // namespace telementor::link
