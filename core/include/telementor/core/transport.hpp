#pragma once
// The datagram seam. The real Asio UDP socket, the in-memory pair used in simulated
// time and the network emulator (netem/, a decorator) all implement this interface,
// so the haptic channel never knows which one it talks through.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <system_error>

#include "telementor/core/clock.hpp"

namespace telementor::core {

/// An IPv4 UDP endpoint (address in host byte order).
struct Endpoint {
  std::uint32_t address = 0;  ///< IPv4, host byte order (127.0.0.1 == 0x7f000001)
  std::uint16_t port = 0;
  friend constexpr bool operator==(const Endpoint&, const Endpoint&) = default;
  /// "a.b.c.d:port"
  [[nodiscard]] std::string to_string() const;
  /// Parses "a.b.c.d:port" or "a.b.c.d" (port 0); throws std::invalid_argument with the text.
  static Endpoint parse(const std::string& text);
};

/// Largest datagram any transport accepts or delivers, bytes. Haptic samples are far smaller.
inline constexpr std::size_t kMaxDatagramBytes = 1472;  // 1500 MTU - IPv4 - UDP headers

/// What receive() reports about one datagram.
struct DatagramInfo {
  std::size_t size = 0;   ///< bytes copied into the caller's buffer
  Endpoint from;          ///< sender
  Nanos rx_time{0};       ///< receive time on the transport's Clock, ns
  bool truncated = false; ///< the datagram was larger than the buffer (and was cut)
};

/// Status values on the hot path: no exceptions from send()/receive().
enum class TransportErrc {
  ok = 0,
  would_block,   ///< nothing to receive now / send queue full
  too_large,     ///< payload over kMaxDatagramBytes
  closed,        ///< transport shut down
  io_error,      ///< the OS said no (errno in the message where known)
};
[[nodiscard]] const std::error_category& transport_category() noexcept;
[[nodiscard]] inline std::error_code make_error_code(TransportErrc e) noexcept {
  return {static_cast<int>(e), transport_category()};
}

/// A connected, message-oriented, unreliable transport to one peer.
/// Thread-safety: one sending thread and one receiving thread may use it at once
/// (they may be the same thread). Real-time safety: send() and receive() never
/// allocate and never block; implementations document any other cost.
class DatagramTransport {
 public:
  virtual ~DatagramTransport() = default;

  /// Sends one datagram to the peer. Returns {} or a TransportErrc; never throws.
  virtual std::error_code send(std::span<const std::byte> payload) noexcept = 0;

  /// Takes one received datagram if any: copies at most buffer.size() bytes and fills info.
  /// Returns {} on success, TransportErrc::would_block when nothing is waiting.
  virtual std::error_code receive(std::span<std::byte> buffer, DatagramInfo& info) noexcept = 0;

  /// The earliest time at which receive() may have something new when nothing is
  /// waiting now (e.g. an emulator's next release time); Nanos::max() when unknown.
  /// Lets a simulated-time driver jump straight to the next event.
  [[nodiscard]] virtual Nanos next_event_time() const noexcept { return Nanos::max(); }

  /// Blocks the calling thread until receive() may succeed or `timeout` passes (setup and
  /// I/O threads only, never the servo thread). Default: returns at once.
  virtual void wait_readable(Nanos timeout) noexcept { (void)timeout; }
};

}  // namespace telementor::core

template <>
struct std::is_error_code_enum<telementor::core::TransportErrc> : std::true_type {};
