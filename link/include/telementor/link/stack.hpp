#pragma once
// The haptic link's transport stack, built one way for everyone who runs the link: the hrtc,
// the simulated pair, `telementor channel`, the sweep and the benchmarks all measure the
// same layers, authentication included.
//
//   channel         HapticLink, InlineLink or a bare HapticChannel: the caller's, on top()
//   authentication  security::AuthenticatedTransport   (when given a session key)
//   emulator        netem::NetemTransport on egress     (when given a profile)
//   wire            an AsioUdpTransport the stack opens, or a transport it borrows
//                   (core::MemoryTransport in simulated time)
//
// The emulator sits on the wire, below the MAC: its corruption is caught by the MAC like the
// real thing, and its duplicates are replays to the authenticator (dropped and counted as
// `replayed` before the channel sees them), as they would be on a real network.
//
// Setup code: the constructor allocates and throws (telementor::InvalidArgument, IoError).
// The layers keep their own real-time guarantees: send() and receive() through top() never
// allocate, lock or block. Thread-safety: one sending and one receiving thread through top(),
// as DatagramTransport.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>

#include "telementor/core/clock.hpp"
#include "telementor/core/doorbell.hpp"
#include "telementor/core/role.hpp"
#include "telementor/core/transport.hpp"
#include "telementor/link/asio_udp_transport.hpp"
#include "telementor/netem/config.hpp"
#include "telementor/netem/netem.hpp"
#include "telementor/security/authenticator.hpp"

namespace telementor::link {

/// The stack's authentication (docs/security.md): the shared key and the session it seals.
struct StackAuthentication {
  security::SessionKey key;      ///< shared by both sites
  std::uint32_t session_id = 1;  ///< both sites must agree; other sessions are dropped
  std::uint32_t key_id = 1;      ///< id of `key`
  /// The only source accepted. nullopt: the owned socket's configured peer if it has one,
  /// else any source (a borrowed wire, or a socket that learns its peer).
  std::optional<core::Endpoint> peer;
  /// First sequence number sealed. nullopt: µs since the Unix epoch (AuthenticatorConfig).
  std::optional<std::uint64_t> initial_sequence;
};

/// What to build. The wire is either `udp` (the stack opens the socket) or `wire` (borrowed,
/// outlives the stack): exactly one of them.
struct LinkStackOptions {
  core::Role role = core::Role::mentor;  ///< this site: its sender id on the wire
  std::optional<AsioUdpConfig> udp;      ///< open this socket as the wire
  core::DatagramTransport* wire = nullptr;  ///< or run over this transport
  /// The egress emulator's profile; nullopt: none.
  std::optional<netem::NetemConfig> netem;
  std::uint64_t netem_seed = 1;                ///< every emulator decision follows from it
  std::size_t netem_queue_capacity = 65536;    ///< datagrams the emulator may hold at once
  std::size_t netem_log_capacity = 0;          ///< PacketRecords kept (0: no per-packet log)
  /// nullopt: not authenticated (a trusted test network only, or to measure without the MAC).
  std::optional<StackAuthentication> authentication;
};

/// Every layer's counters, for reports. A layer the stack does not have is nullopt.
struct LinkStackCounters {
  std::optional<UdpCounters> udp;                      ///< the owned socket
  std::optional<netem::Tally> netem;                   ///< the emulator
  std::optional<security::SecurityCounters> security;  ///< the authenticator
};

class LinkStack {
 public:
  /// Opens the socket (if asked) and stacks the layers. `clock` outlives the stack. Throws
  /// InvalidArgument on options that do not make a stack (no wire or two, an emulator
  /// profile netem refuses, authentication for a role without a peer), IoError when the
  /// socket cannot be opened.
  LinkStack(const LinkStackOptions& options, const core::Clock& clock);
  ~LinkStack();
  LinkStack(const LinkStack&) = delete;
  LinkStack& operator=(const LinkStack&) = delete;

  /// The transport the channel runs on: the authenticator, else the emulator, else the wire.
  [[nodiscard]] core::DatagramTransport& top() noexcept { return *top_; }
  /// The owned socket's doorbell (pass it to HapticLink); nullptr over a borrowed wire.
  [[nodiscard]] core::Doorbell* doorbell() noexcept { return udp_ ? &udp_->doorbell() : nullptr; }
  /// The owned socket, or nullptr.
  [[nodiscard]] AsioUdpTransport* udp() noexcept { return udp_.get(); }
  [[nodiscard]] const AsioUdpTransport* udp() const noexcept { return udp_.get(); }
  /// The emulator, or nullptr (its poll(), queue and log belong to the sending thread).
  [[nodiscard]] netem::NetemTransport* netem() noexcept { return netem_.get(); }
  [[nodiscard]] const netem::NetemTransport* netem() const noexcept { return netem_.get(); }
  /// The authenticator, or nullptr when the stack is not authenticated.
  [[nodiscard]] const security::Authenticator* authenticator() const noexcept { return auth_.get(); }
  [[nodiscard]] bool authenticated() const noexcept { return auth_ != nullptr; }

  /// Each layer's counters. The socket's and the authenticator's may be read from any
  /// thread; the emulator's tally only on the sending thread or once it stopped.
  [[nodiscard]] LinkStackCounters counters() const noexcept;

 private:
  std::unique_ptr<AsioUdpTransport> udp_;
  std::unique_ptr<netem::NetemTransport> netem_;
  std::unique_ptr<security::Authenticator> auth_;
  std::unique_ptr<security::AuthenticatedTransport> secure_;
  core::DatagramTransport* top_ = nullptr;
};

/// Authentication with a fresh random key, for a pair of stacks in one process (tools and
/// tests): copy it to both ends. The key comes from the OS CSPRNG.
[[nodiscard]] StackAuthentication generated_authentication(std::uint32_t session_id = 1);

}  // namespace telementor::link
