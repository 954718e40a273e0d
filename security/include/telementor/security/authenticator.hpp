#pragma once
// Datagram authentication for the haptic link. Every UDP datagram between the two sites
// (haptic samples and clock-sync probes alike) is sealed as
//
//   offset  size  field
//        0     2  magic 'T','M' (0x54 0x4d)
//        2     1  version (kWireVersion)
//        3     1  sender id (the sending site's role, 1..255; receivers expect their peer's)
//        4     4  session id, big-endian
//        8     4  key id, big-endian
//       12     8  sequence number, big-endian (strictly increasing per sender)
//       20     n  payload (the link's own encoding, opaque here)
//     20+n    32  tag: keyed BLAKE2b-256 (libsodium crypto_generichash) over bytes [0, 20+n)
//
// The MAC key is derived per sender (crypto_kdf, BLAKE2b) from the 32-byte session key, so
// a datagram reflected back at its sender fails even before the sender-id check. Version 1
// used HMAC-SHA-512-256: 2.4x the CPU per forged datagram, which a flood pays per datagram.
// Receivers drop, before anything decodes the payload, datagrams that are too short,
// malformed, from an unexpected address, sender, session or key, replayed or older than the
// replay window, or whose tag does not verify; each drop is counted by reason.
// Why a keyed hash and not an AEAD, and why BLAKE2b: see docs/security.md.

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string_view>
#include <system_error>

#include "telementor/core/transport.hpp"

namespace telementor::security {

inline constexpr std::size_t kKeyBytes = 32;          ///< session key length
inline constexpr std::size_t kHeaderBytes = 20;       ///< sealed header length
inline constexpr std::size_t kTagBytes = 32;          ///< keyed BLAKE2b-256 tag length
inline constexpr std::size_t kOverheadBytes = kHeaderBytes + kTagBytes;
/// Largest payload that still fits in one datagram once sealed.
inline constexpr std::size_t kMaxPayloadBytes = core::kMaxDatagramBytes - kOverheadBytes;
/// 2: keyed BLAKE2b tags (1 was HMAC-SHA-512-256; a version-1 peer's datagrams are refused as bad_header).
inline constexpr std::uint8_t kWireVersion = 2;
inline constexpr std::array<std::byte, 2> kMagic{std::byte{0x54}, std::byte{0x4d}};  // "TM"

/// A 32-byte session key. Wiped (sodium_memzero) when destroyed.
class SessionKey {
 public:
  SessionKey() noexcept = default;
  explicit SessionKey(const std::array<std::uint8_t, kKeyBytes>& bytes) noexcept : bytes_(bytes) {}
  SessionKey(const SessionKey&) noexcept = default;
  SessionKey& operator=(const SessionKey&) noexcept = default;
  ~SessionKey();
  /// A fresh key from the OS CSPRNG (libsodium randombytes_buf). Setup only.
  [[nodiscard]] static SessionKey generate();
  [[nodiscard]] std::span<const std::uint8_t, kKeyBytes> bytes() const noexcept { return bytes_; }
  /// Constant-time comparison.
  [[nodiscard]] bool equals(const SessionKey& other) const noexcept;

 private:
  std::array<std::uint8_t, kKeyBytes> bytes_{};
};

/// Outcome of seal() / open(). Everything but `ok` is a drop (open) or a refusal (seal).
enum class SecurityStatus : std::uint8_t {
  ok = 0,
  too_short,          ///< fewer bytes than header + tag
  bad_header,         ///< wrong magic or unsupported version
  unknown_address,    ///< source address/port is not the configured peer
  wrong_sender,       ///< sender id is not the peer's (e.g. our own datagram reflected)
  wrong_session,      ///< session id differs from ours
  unknown_key,        ///< key id names no key we hold
  bad_mac,            ///< tag does not verify: tampered, truncated or a different key
  replayed,           ///< sequence number already accepted (inside the window)
  too_old,            ///< sequence number below the replay window
  truncated,          ///< the transport cut the datagram (larger than its buffer)
  buffer_too_small,   ///< seal: output buffer cannot hold payload + overhead
  payload_too_large,  ///< seal: payload over kMaxPayloadBytes
  sequence_exhausted, ///< seal: the 64-bit sequence space is used up (rekey)
};
inline constexpr std::size_t kSecurityStatusCount = 14;

/// Short stable name ("bad_mac"); never allocates.
[[nodiscard]] const char* to_string(SecurityStatus s) noexcept;
[[nodiscard]] const std::error_category& security_category() noexcept;
[[nodiscard]] inline std::error_code make_error_code(SecurityStatus s) noexcept {
  return {static_cast<int>(s), security_category()};
}

/// An exact snapshot of what an Authenticator did.
struct SecurityCounters {
  std::uint64_t sealed = 0;    ///< datagrams sealed for sending
  std::uint64_t accepted = 0;  ///< datagrams that passed every check
  /// Drops (open) and refusals (seal) by reason, indexed by SecurityStatus; [ok] stays 0.
  std::array<std::uint64_t, kSecurityStatusCount> by_reason{};
  [[nodiscard]] std::uint64_t count(SecurityStatus s) const noexcept { return by_reason[static_cast<std::size_t>(s)]; }
  /// All datagrams dropped on receive (every reason an incoming datagram can have).
  [[nodiscard]] std::uint64_t dropped() const noexcept;
};

/// Anti-replay sliding window over 64-bit sequence numbers (RFC 6479 style bitmap ring).
/// Accepts any number above the highest seen; below it, only numbers at most kWindow - 1
/// behind the highest that were not seen yet. O(1) check, amortised O(1) update.
/// Real-time safe: no allocation, no locks. One thread at a time.
class ReplayWindow {
 public:
  static constexpr std::uint64_t kWindow = 1024;  ///< sequence numbers remembered, inclusive of the highest
  enum class Verdict : std::uint8_t { fresh, replayed, too_old };

  /// Would `seq` be accepted? Pure: call before verifying the tag.
  [[nodiscard]] Verdict check(std::uint64_t seq) const noexcept;
  /// Records `seq` as seen. Call only after the datagram authenticated and check() said fresh.
  void accept(std::uint64_t seq) noexcept;
  /// Highest sequence number accepted, if any.
  [[nodiscard]] std::optional<std::uint64_t> highest() const noexcept {
    return any_ ? std::optional<std::uint64_t>{top_} : std::nullopt;
  }
  /// Forgets everything (new key or session).
  void reset() noexcept;

 private:
  static constexpr std::size_t kWords = kWindow / 64 + 1;  // one spare word: exact kWindow span
  std::array<std::uint64_t, kWords> bits_{};
  std::uint64_t top_ = 0;
  bool any_ = false;
};

/// Who is talking to whom, and how.
struct AuthenticatorConfig {
  std::uint32_t session_id = 0;  ///< shared by both sites (config); other sessions are dropped
  std::uint8_t local_id = 1;     ///< our sender id (1 mentor, 2 trainee by convention), != peer_id, != 0
  std::uint8_t peer_id = 2;      ///< the sender id we accept
  std::uint32_t key_id = 1;      ///< id of the key we seal with (and accept)
  /// The only source accepted; port 0 accepts any port of that address. nullopt: any source
  /// (only for transports that have no addresses of their own, e.g. tests).
  std::optional<core::Endpoint> peer;
  /// First sequence number we send. nullopt: microseconds since the Unix epoch, so a
  /// restarted sender starts above everything it sent before (at < 1 datagram/us).
  std::optional<std::uint64_t> initial_sequence;
};

/// Seals outgoing and opens incoming datagrams with a shared session key.
/// Thread-safety: one thread may seal while another opens (as DatagramTransport); counters()
/// may be read from any thread. Real-time safety: seal() and open() never allocate, lock,
/// block or throw; cost is one HMAC-SHA-512-256 over the datagram (~1-2 us for 100 bytes).
class Authenticator {
 public:
  /// Throws std::invalid_argument on a bad config and std::runtime_error if libsodium fails
  /// to initialise. Setup only.
  Authenticator(const SessionKey& key, const AuthenticatorConfig& config);
  ~Authenticator();
  Authenticator(const Authenticator&) = delete;
  Authenticator& operator=(const Authenticator&) = delete;

  /// Also accepts (never sends with) `key` under `key_id`: the key being rotated out.
  /// At most kMaxKeys keys in all; throws std::invalid_argument beyond that or on a
  /// duplicate id. Setup only (not while open() runs).
  void accept_key(std::uint32_t key_id, const SessionKey& key);
  static constexpr std::size_t kMaxKeys = 2;

  /// Seals `payload` into `out` (header + payload + tag); sets `written` to the datagram size.
  /// On failure nothing is sent and `written` is 0.
  SecurityStatus seal(std::span<const std::byte> payload, std::span<std::byte> out,
                      std::size_t& written) noexcept;

  /// Verifies `datagram` received from `from`. On ok, `payload` views the payload inside
  /// `datagram` (no copy) and the sequence number is recorded; otherwise `payload` is empty
  /// and the drop is counted. Nothing about the payload is read before it authenticates.
  SecurityStatus open(std::span<const std::byte> datagram, const core::Endpoint& from,
                      std::span<const std::byte>& payload) noexcept;

  /// Counts a datagram the transport dropped before open() could see it (e.g. truncated).
  void count_drop(SecurityStatus reason) noexcept;

  /// Exact counts so far (relaxed atomics: consistent per field).
  [[nodiscard]] SecurityCounters counters() const noexcept;
  /// The next sequence number seal() will use.
  [[nodiscard]] std::uint64_t next_sequence() const noexcept { return next_seq_; }
  [[nodiscard]] const AuthenticatorConfig& config() const noexcept { return config_; }

 private:
  struct KeySlot {
    bool used = false;
    std::uint32_t key_id = 0;
    std::array<std::uint8_t, kKeyBytes> send_key{};  // our direction (unused for accept-only keys)
    std::array<std::uint8_t, kKeyBytes> recv_key{};  // the peer's direction
    ReplayWindow window;
  };
  KeySlot* find_slot(std::uint32_t key_id) noexcept;
  void bump(SecurityStatus s) noexcept;

  AuthenticatorConfig config_;
  std::array<KeySlot, kMaxKeys> slots_{};
  std::uint64_t next_seq_ = 0;
  std::atomic<std::uint64_t> sealed_{0};
  std::atomic<std::uint64_t> accepted_{0};
  std::array<std::atomic<std::uint64_t>, kSecurityStatusCount> drops_{};
};

/// Decorates a transport: seal on send, verify on receive; failures dropped and counted in
/// the Authenticator. Put it directly above the socket and BELOW nothing that emulates the
/// wire: netem goes underneath (socket <- netem <- AuthenticatedTransport <- channel) so that
/// emulated corruption is caught by the MAC like real corruption would be.
/// Thread-safety and real-time safety as DatagramTransport: send() and receive() each use
/// their own fixed buffer; no allocation, no locks. receive() discards at most
/// kMaxDropsPerReceive bad datagrams per call, so a flood cannot pin the caller.
class AuthenticatedTransport final : public core::DatagramTransport {
 public:
  static constexpr int kMaxDropsPerReceive = 64;
  /// Neither argument is owned; both must outlive this object.
  AuthenticatedTransport(core::DatagramTransport& inner, Authenticator& auth) noexcept : inner_(inner), auth_(auth) {}

  /// Seals and forwards. too_large when payload > kMaxPayloadBytes; closed if the sequence
  /// space is used up; otherwise whatever the inner transport says.
  std::error_code send(std::span<const std::byte> payload) noexcept override;
  /// Returns the next authentic datagram's payload; would_block when none (bad ones dropped).
  std::error_code receive(std::span<std::byte> buffer, core::DatagramInfo& info) noexcept override;
  [[nodiscard]] core::Nanos next_event_time() const noexcept override { return inner_.next_event_time(); }
  void wait_readable(core::Nanos timeout) noexcept override { inner_.wait_readable(timeout); }

  [[nodiscard]] const Authenticator& authenticator() const noexcept { return auth_; }

 private:
  core::DatagramTransport& inner_;
  Authenticator& auth_;
  std::array<std::byte, core::kMaxDatagramBytes> tx_buf_{};
  std::array<std::byte, core::kMaxDatagramBytes + 1> rx_buf_{};  // +1: detect over-long datagrams
};

}  // namespace telementor::security

template <>
struct std::is_error_code_enum<telementor::security::SecurityStatus> : std::true_type {};
