#pragma once
// The real UDP socket behind the DatagramTransport seam (Boost.Asio).
//
// Threads and Asio's thread-safety rules: an Asio socket object must not be used from two
// threads at once. Here only the transport's own I/O thread touches the asio::ip::udp::socket
// (async_receive_from, close). send() runs on the caller's thread and uses the socket's
// native descriptor directly with ::sendto(..., MSG_DONTWAIT): a kernel call that is safe
// alongside the I/O thread's receive, and never blocks (a full socket buffer returns
// would_block). The descriptor is read once at construction and stays valid until the
// destructor has joined the I/O thread.
//
// Receive path, one of two (AsioUdpConfig::receive):
//  io_thread  the I/O thread receives straight into the next free slot of a fixed ring
//             (preallocated at construction, single producer / single consumer, lock-free),
//             stamps it with the transport's Clock, publishes it and rings doorbell().
//             receive() copies the oldest slot out. A full ring drops the datagram (counted).
//  caller     no I/O thread: receive() itself reads the socket and doorbell() watches the
//             descriptor, so a consumer sleeping in doorbell().wait() is woken by the kernel
//             the moment a datagram lands: one thread hand-off fewer on the way in (see
//             tools/bench/link_bench). The kernel's socket buffer is the ring; the consumer
//             must poll or wait on doorbell(). The socket is drained in batches: one
//             non-blocking recvmmsg takes up to kReceiveBatch datagrams into a preallocated
//             batch, and receive() hands them out one by one (a flood costs one syscall per
//             batch, not per datagram). With kernel_timestamps each datagram carries the
//             kernel's arrival stamp (SO_TIMESTAMPNS), mapped onto the transport's Clock by
//             its age, so a backlog read late (a stall, a burst behind a flood) keeps its
//             true arrival times.
//
// Peer: a fixed endpoint, or "any": the first datagram's source becomes the peer and
// datagrams from anyone else are then dropped (counted). send() before a peer is known
// returns would_block.

#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>

#include "telementor/core/doorbell.hpp"
#include "telementor/core/transport.hpp"

namespace telementor::link {

struct AsioUdpConfig {
  core::Endpoint local{0x7f000001, 0};   ///< bind address; port 0 = pick a free one
  std::optional<core::Endpoint> peer;    ///< nullopt = "any": learn it from the first datagram
  std::size_t rx_slots = 1024;     ///< receive ring capacity, datagrams
  int socket_buffer_bytes = 1 << 20;  ///< SO_RCVBUF / SO_SNDBUF request
  int realtime_priority = 0;       ///< SCHED_FIFO priority of the I/O thread (0 = normal), best effort
  /// Who reads the socket (see the file comment). rx_slots and realtime_priority apply to io_thread only.
  enum class Receive : std::uint8_t { io_thread, caller };
  Receive receive = Receive::io_thread;
  /// Receive::caller: stamp datagrams with the kernel's arrival time (SO_TIMESTAMPNS) instead
  /// of the time they were read. A stamp the wall clock makes implausible (older than
  /// kMaxStampAge, or in the future: the wall clock was stepped) falls back to the read time.
  /// Linux switches stamping on from a work queue when the host's first stamping socket opens,
  /// so datagrams that arrive in the first moments after that come stamped at their read
  /// (indistinguishable here, and counted as stamped): a link's first datagrams, not its backlogs.
  bool kernel_timestamps = true;
};

/// Datagrams one recvmmsg takes at most (Receive::caller).
inline constexpr std::size_t kReceiveBatch = 64;
/// A kernel stamp older than this is not believed (a wall-clock step between stamp and read).
inline constexpr core::Nanos kMaxStampAge{std::chrono::seconds(30)};

/// Counters of the socket's life, monotonically increasing; readable from any thread.
struct UdpCounters {
  std::uint64_t sent = 0;            ///< datagrams the kernel accepted
  std::uint64_t send_would_block = 0;///< socket buffer full (EAGAIN) or no peer yet
  std::uint64_t send_errors = 0;     ///< other errno from sendto
  int last_send_errno = 0;
  std::uint64_t received = 0;        ///< datagrams put into the ring
  std::uint64_t ring_overflow = 0;   ///< dropped: ring full (Receive::caller: the kernel's socket buffer full)
  std::uint64_t truncated = 0;       ///< larger than a slot (delivered cut, flagged)
  std::uint64_t foreign = 0;         ///< dropped: not from the peer
  std::uint64_t receive_errors = 0;  ///< OS errors on receive
  int last_receive_errno = 0;
  std::uint64_t receive_batches = 0; ///< Receive::caller: recvmmsg calls that returned datagrams
  std::uint64_t kernel_stamped = 0;  ///< datagrams stamped with the kernel's arrival time
  std::uint64_t stamp_fallbacks = 0; ///< kernel stamps not believed (read time used instead)
};

class AsioUdpTransport final : public core::DatagramTransport {
 public:
  /// Opens, binds and starts the I/O thread. Throws std::system_error naming the address.
  AsioUdpTransport(const AsioUdpConfig& config, const core::Clock& clock);
  /// Stops the I/O thread and closes the socket.
  ~AsioUdpTransport() override;
  AsioUdpTransport(const AsioUdpTransport&) = delete;
  AsioUdpTransport& operator=(const AsioUdpTransport&) = delete;

  /// Non-blocking sendto from the calling thread (one sending thread). noexcept, no allocation.
  std::error_code send(std::span<const std::byte> payload) noexcept override;
  /// Takes the oldest received datagram (one receiving thread). noexcept, no allocation;
  /// in Receive::caller mode one recvmmsg syscall per kReceiveBatch datagrams (and one that
  /// finds the socket empty).
  std::error_code receive(std::span<std::byte> buffer, core::DatagramInfo& info) noexcept override;
  /// Sleeps until a datagram is waiting, doorbell() rings, or timeout passes.
  void wait_readable(core::Nanos timeout) noexcept override;

  /// Rung by the I/O thread on every datagram (Receive::caller: watches the socket instead);
  /// others may ring it to wake a waiter too.
  [[nodiscard]] core::Doorbell& doorbell() noexcept { return doorbell_; }
  /// The bound address (with the actual port).
  [[nodiscard]] core::Endpoint local_endpoint() const noexcept { return local_; }
  /// The peer, once known.
  [[nodiscard]] std::optional<core::Endpoint> peer() const noexcept;
  /// Why the requested real-time priority was refused ("" if granted or not asked).
  [[nodiscard]] const std::string& priority_note() const noexcept { return priority_note_; }
  /// A consistent-enough copy of the counters (each field read atomically).
  [[nodiscard]] UdpCounters counters() const noexcept;

 private:
  struct Impl;
  std::error_code receive_direct(std::span<std::byte> buffer, core::DatagramInfo& info) noexcept;
  std::unique_ptr<Impl> impl_;
  core::Endpoint local_;
  core::Doorbell doorbell_;
  std::string priority_note_;
};

}  // namespace telementor::link
