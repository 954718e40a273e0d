#pragma once
// The VE station side of the HRTC <-> VE station TCP channel. Connects to the HRTC,
// retrying until it is up and reconnecting whenever it goes away; delivers status
// reports and command replies on its own I/O thread. It proves it holds the site's
// secret (challenge-response, docs/security.md "The VE channel") and checks the HRTC's
// proof in return, so a local process squatting the port cannot pose as the HRTC either.
// Not real-time code.

#include <telementor/proto/ve.pb.h>
#include <telementor/ve_link/frame_codec.hpp>
#include <telementor/ve_link/ve_link_types.hpp>
#include "telementor/security/authenticator.hpp"

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>

namespace telementor::ve_link {

struct VeLinkClientConfig {
  std::string host = "127.0.0.1";  ///< the HRTC (IP literal or name)
  std::uint16_t port = 0;
  std::string station_name = "ve_station";
  core::Role role = core::Role::unspecified;   ///< claimed in VeHello; the HRTC refuses a mismatch
  /// The site's session key or VE token (security::load_key_file); required.
  std::optional<security::SessionKey> secret;
  std::chrono::milliseconds retry_interval{200};
  std::chrono::milliseconds handshake_timeout{2000};
  /// No frame from the HRTC for this long while connected = dead link, reconnect
  /// (raised to three status periods when the HRTC announces a slower status rate).
  std::chrono::milliseconds silence_timeout{2000};
  std::chrono::milliseconds command_timeout{2000};  ///< no reply by then = local timeout reply
  std::size_t max_payload_bytes = kDefaultMaxPayloadBytes;

  /// Throws std::invalid_argument naming the field.
  void validate() const;
};

struct VeLinkClientStats {
  std::uint64_t connect_attempts = 0;
  std::uint64_t connections = 0;       ///< successful handshakes
  std::uint64_t disconnects = 0;
  std::uint64_t status_received = 0;
  std::uint64_t protocol_errors = 0;
  std::uint64_t auth_failed = 0;       ///< refused proofs, either way (wrong key, or not the HRTC)
  std::uint64_t commands_sent = 0;
  std::uint64_t replies_received = 0;
};

class VeLinkClient {
 public:
  using StatusHandler = std::function<void(const proto::VeStatus&)>;
  /// up = handshake done (ack holds the HRTC's limits) or connection lost (ack empty).
  using ConnectionHandler = std::function<void(bool up, const proto::VeHelloAck& ack, const std::string& detail)>;
  using ReplyHandler = std::function<void(const proto::VeCommandReply&)>;

  /// Handlers run on the client's I/O thread; keep them short.
  VeLinkClient(VeLinkClientConfig config, StatusHandler on_status, ConnectionHandler on_connection = {});
  ~VeLinkClient();
  VeLinkClient(const VeLinkClient&) = delete;
  VeLinkClient& operator=(const VeLinkClient&) = delete;

  void start();
  /// Stops and joins; pending commands get no reply. Idempotent.
  void stop() noexcept;

  /// Sends a command (its command_id is assigned here and returned). Thread-safe.
  /// on_reply gets exactly one reply: the HRTC's, or a local VE_RESULT_TIMEOUT when
  /// not connected, the connection drops, or command_timeout passes.
  std::uint32_t send(proto::VeCommand command, ReplyHandler on_reply);

  [[nodiscard]] bool connected() const noexcept;
  [[nodiscard]] VeLinkClientStats stats() const noexcept;
  [[nodiscard]] std::string last_error() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace telementor::ve_link
