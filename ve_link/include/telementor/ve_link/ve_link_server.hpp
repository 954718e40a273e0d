#pragma once
// The HRTC side of the HRTC <-> VE station TCP channel (Appendix C.2, item 3).
//
// How the hrtc wires it in (one VeLinkServer per hrtc process, owned by the hrtc):
//
//   telementor::ve_link::VeLinkServerConfig cfg;      // from configs/*.yaml, then cfg.validate()
//   cfg.port = 7600; cfg.role = Role::mentor;
//   telementor::ve_link::VeLinkServer ve{cfg};        // binds now; throws std::runtime_error on failure
//   ve.start();                                  // its own I/O thread from here on
//
//   // Producer side, ONE thread (the servo thread, or the hrtc thread that samples it):
//   StatusSnapshot s = ...;                      // trivially copyable, on the stack
//   ve.publish_status(s);                        // noexcept, lock-free, no allocation;
//                                                // call at any rate up to the servo rate,
//                                                // the server forwards ≤ status_rate_hz
//   // Consumer side, ONE thread (may be the same thread):
//   Command c;
//   while (ve.poll_command(c)) {                 // noexcept, lock-free, no allocation
//     CommandResult r = apply(c);                // gains are already within the limits
//     ve.reply(c.id, r);                         // noexcept, lock-free; exactly one per command,
//   }                                            // within command_timeout or the server answers
//                                                // "timeout" on the HRTC's behalf
//   ve.stop();                                   // or let the destructor do it
//
// Behaviour: the server keeps running with no VE station connected (snapshots are
// simply discarded). A VE station must prove it holds the site's secret (the session key
// or a VE token, VeLinkServerConfig::secret) in a challenge-response handshake before any
// command is read (docs/security.md, "The VE channel"). Until it has, a connection is
// only pending: at most max_pending_connections of them, each closed after
// handshake_timeout, and a pending connection never disturbs the authenticated one. A
// station that authenticates replaces the previous authenticated connection (a restarted
// VE station reconnects even if the old socket is not yet known dead). A slow VE station
// never blocks the producer: frames wait in a bounded per-connection queue; when it is
// full the oldest status frame is dropped and counted, and a station that lets
// its queue overflow with no frame written for outbound_stall_timeout, or whose replies no longer fit, is closed.
// Only loopback peers are accepted unless allowed_peers names addresses or networks
// (core/allow_list.hpp). Bad frames close the connection; the reason is in last_error()
// and the counters in stats().

#include <telementor/ve_link/frame_codec.hpp>
#include <telementor/ve_link/ve_link_types.hpp>
#include "telementor/security/authenticator.hpp"

#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace telementor::ve_link {

/// Bounds on the guiding controller's gains a VE station may set.
struct GainLimits {
  double kp_min_n_mm = 0.0;
  double kp_max_n_mm = 1.0;    ///< stiffness, N/mm
  double kd_min_n_s_mm = 0.0;
  double kd_max_n_s_mm = 0.02; ///< damping, N·s/mm
};

struct VeLinkServerConfig {
  std::string bind_address = "127.0.0.1";     ///< IPv4/IPv6 literal
  std::uint16_t port = 0;                     ///< 0 = any free port (see VeLinkServer::port())
  /// Peers allowed to connect: addresses or networks ("10.1.2.3", "10.1.0.0/16",
  /// "fd00::/8"; core::AddressAllowList). Empty = loopback only (127.0.0.0/8, ::1). Set
  /// bind_address too (e.g. "0.0.0.0").
  std::vector<std::string> allowed_peers;
  core::Role role = core::Role::unspecified;              ///< this HRTC's role; a VE station claiming another is refused
  double status_rate_hz = 100.0;              ///< max status frames per second to the VE station
  std::size_t outbound_queue_frames = 64;     ///< per-connection frames waiting for the socket
  std::size_t status_queue_capacity = 256;    ///< producer → I/O thread snapshots (power of two not needed)
  std::size_t command_queue_capacity = 32;    ///< commands waiting for poll_command / replies in flight
  std::size_t max_payload_bytes = kDefaultMaxPayloadBytes;
  /// The secret a VE station proves it holds (the site's session key, or a VE token file
  /// loaded with security::load_key_file). Required: without it anyone local could steer.
  std::optional<security::SessionKey> secret;
  std::chrono::milliseconds handshake_timeout{1000};  ///< hello to proof, else closed
  std::size_t max_pending_connections = 4;    ///< not yet authenticated; a new one closes the oldest
  /// A station whose socket has taken no frame for this long while its queue overflows
  /// (it does not read) is closed.
  std::chrono::milliseconds outbound_stall_timeout{2000};
  std::chrono::milliseconds command_timeout{500};  ///< the HRTC must reply() within this
  int socket_send_buffer_bytes = 0;           ///< SO_SNDBUF; 0 = OS default (tests make it small)
  GainLimits limits{};

  /// Throws std::invalid_argument naming the field and what was expected.
  void validate() const;
};

/// Counters since construction; all reads are relaxed atomics (lock-free, any thread).
struct VeLinkServerStats {
  std::uint64_t connections_accepted = 0;
  std::uint64_t connections_refused = 0;   ///< peer address not allowed
  std::uint64_t connections_replaced = 0;  ///< an older connection closed for a new one
  std::uint64_t handshakes_failed = 0;     ///< version/role mismatch, timeout, bad proof or bad first frame
  std::uint64_t auth_failed = 0;           ///< of which: a proof that did not verify
  std::uint64_t pending_evicted = 0;       ///< pending connections closed for a newer one
  std::uint64_t slow_clients_closed = 0;   ///< closed for not reading (drop limit, or replies overflowing)
  std::uint64_t protocol_errors = 0;       ///< bad frames after the handshake (connection closed)
  std::uint64_t status_published = 0;      ///< publish_status() calls that were queued
  std::uint64_t status_feed_overflow = 0;  ///< publish_status() calls refused: I/O thread behind
  std::uint64_t status_sent = 0;           ///< status frames written to a VE station
  std::uint64_t status_dropped = 0;        ///< status frames dropped: slow VE station (oldest first)
  std::uint64_t commands_received = 0;
  std::uint64_t commands_rejected = 0;     ///< answered by the server (invalid, limits, busy)
  std::uint64_t commands_forwarded = 0;    ///< handed to poll_command()
  std::uint64_t commands_timed_out = 0;    ///< the HRTC did not reply() in time
  std::uint64_t replies_sent = 0;
  bool client_connected = false;           ///< handshake done with a VE station
};

class VeLinkServer {
 public:
  /// Validates the config and binds the listening socket (throws std::invalid_argument
  /// or std::runtime_error). Setup only.
  explicit VeLinkServer(VeLinkServerConfig config);
  ~VeLinkServer();
  VeLinkServer(const VeLinkServer&) = delete;
  VeLinkServer& operator=(const VeLinkServer&) = delete;

  /// Starts the I/O thread. Call once.
  void start();
  /// Stops and joins the I/O thread; idempotent. Pending commands are forgotten.
  void stop() noexcept;

  /// The bound TCP port (the real one when config.port was 0).
  [[nodiscard]] std::uint16_t port() const noexcept;

  /// Hands a status snapshot to the I/O thread. Single producer. Real-time safe:
  /// noexcept, lock-free, allocation-free, never blocks. Returns false (and counts
  /// status_feed_overflow) if the I/O thread is so far behind that its queue is full.
  bool publish_status(const StatusSnapshot& snapshot) noexcept;

  /// Takes the next validated command, if any. Single consumer. Real-time safe.
  bool poll_command(Command& out) noexcept;

  /// Answers command `id` (from poll_command). Single producer (the poll_command
  /// thread). Real-time safe. Returns false if the reply queue is full (then the
  /// VE station gets "timeout").
  bool reply(std::uint32_t id, CommandResult result) noexcept;

  /// Counters; lock-free, any thread.
  [[nodiscard]] VeLinkServerStats stats() const noexcept;
  /// The last connection-level error, e.g. "frame of 70000 bytes exceeds ..." (not RT: copies a string).
  [[nodiscard]] std::string last_error() const;

  [[nodiscard]] const VeLinkServerConfig& config() const noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace telementor::ve_link
