#include <utility>  // before Asio: Boost 1.74 Asio + GCC 12 needs std::exchange declared first

#include "telementor/error.hpp"
#include "telementor/link/asio_udp_transport.hpp"
#include "telementor/core/thread_priority.hpp"

#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/uio.h>
#include <time.h>

#include <algorithm>
#include <array>
#include <boost/asio.hpp>
#include <cerrno>
#include <cstring>
#include <system_error>
#include <thread>
#include <vector>

namespace telementor::link {

namespace asio = boost::asio;
using asio::ip::udp;

namespace {
udp::endpoint to_asio(const core::Endpoint& e) { return {asio::ip::address_v4(e.address), e.port}; }
core::Endpoint from_asio(const udp::endpoint& e) {
  return {e.address().is_v4() ? e.address().to_v4().to_uint() : 0U, e.port()};
}
constexpr std::uint64_t kPeerKnown = std::uint64_t{1} << 63;
std::uint64_t pack(const core::Endpoint& e) {
  return kPeerKnown | (static_cast<std::uint64_t>(e.address) << 16) | e.port;
}
core::Endpoint unpack(std::uint64_t v) {
  return {static_cast<std::uint32_t>((v >> 16) & 0xffffffffULL), static_cast<std::uint16_t>(v & 0xffffU)};
}
}  // namespace

struct AsioUdpTransport::Impl {
  struct Slot {
    // One byte more than any datagram we accept, so an oversized one shows as truncated.
    std::array<std::byte, core::kMaxDatagramBytes + 1> data;
    std::size_t size = 0;
    core::Endpoint from;
    core::Nanos time{0};
  };

  Impl(const AsioUdpConfig& config, const core::Clock& clock_, core::Doorbell& bell)
      : clock(clock_), doorbell(bell), socket(io), slots(std::max<std::size_t>(config.rx_slots, 1) + 1) {}

  const core::Clock& clock;
  core::Doorbell& doorbell;
  bool caller_receives = false;
  asio::io_context io;
  udp::socket socket;
  int fd = -1;
  bool connected = false;
  std::vector<Slot> slots;
  Slot scratch;  // receives (and drops) datagrams while the ring is full
  std::atomic<std::size_t> head{0}, tail{0};
  udp::endpoint sender;
  std::atomic<std::uint64_t> peer{0};
  std::thread thread;

  // Counters: written by one thread each (send side / I/O thread), read by anyone.
  std::atomic<std::uint64_t> sent{0}, send_would_block{0}, send_errors{0};
  std::atomic<int> last_send_errno{0};
  std::atomic<std::uint64_t> received{0}, ring_overflow{0}, truncated{0}, foreign{0}, receive_errors{0};
  std::atomic<int> last_receive_errno{0};

  static void bump(std::atomic<std::uint64_t>& c) { c.store(c.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed); }
  static void add(std::atomic<std::uint64_t>& c, std::uint64_t n) {
    c.store(c.load(std::memory_order_relaxed) + n, std::memory_order_relaxed);
  }

  // Receive::caller: what one recvmmsg read, handed out by receive() in arrival order.
  // Preallocated (about 100 KB), so receiving never allocates.
  struct Batch {
    static constexpr std::size_t kControl = CMSG_SPACE(sizeof(std::uint32_t)) + CMSG_SPACE(sizeof(timespec));
    std::array<std::array<std::byte, core::kMaxDatagramBytes>, kReceiveBatch> data{};
    std::array<mmsghdr, kReceiveBatch> msgs{};
    std::array<iovec, kReceiveBatch> iov{};
    std::array<sockaddr_in, kReceiveBatch> names{};
    std::array<std::array<char, kControl>, kReceiveBatch> control{};
    std::array<core::Endpoint, kReceiveBatch> from{};
    std::array<core::Nanos, kReceiveBatch> time{};
    std::array<std::size_t, kReceiveBatch> kept{};  // indices of the datagrams from the peer
    std::size_t count = 0, next = 0;                // kept[next..count) not yet handed out
  };
  Batch batch;
  bool kernel_timestamps = false;
  // The wall clock minus ours, ns, at the previous read (or when stamping was switched on).
  // The kernel stamps on the wall clock, which a VM's time agent may step (this host: +0.5 ms
  // every 100 ms). A step between a datagram's arrival and its read leaves its age ambiguous by
  // the step, so each stamp is converted with both offsets and the later result is kept: never
  // before the true arrival, late by at most the step.
  std::int64_t wall_minus_clock_ns = 0;

  /// The wall clock minus ours, now, ns.
  std::int64_t wall_offset_now(core::Nanos now) const noexcept {
    timespec wall{};
    (void)::clock_gettime(CLOCK_REALTIME, &wall);
    return static_cast<std::int64_t>(wall.tv_sec) * 1'000'000'000 + wall.tv_nsec - now.count();
  }
  std::atomic<std::uint64_t> receive_batches{0}, kernel_stamped{0}, stamp_fallbacks{0};

  // Reads what the socket holds, up to kReceiveBatch, with one non-blocking recvmmsg. False
  // when nothing from the peer was read (empty socket, an error, only foreign senders).
  bool refill() noexcept {
    Batch& b = batch;
    b.count = b.next = 0;
    for (;;) {
      for (std::size_t i = 0; i < kReceiveBatch; ++i) {
        b.iov[i] = {b.data[i].data(), b.data[i].size()};
        msghdr& m = b.msgs[i].msg_hdr;
        m.msg_name = &b.names[i];
        m.msg_namelen = sizeof(sockaddr_in);
        m.msg_iov = &b.iov[i];
        m.msg_iovlen = 1;
        m.msg_control = b.control[i].data();
        m.msg_controllen = b.control[i].size();
        m.msg_flags = 0;
        b.msgs[i].msg_len = 0;
      }
      // MSG_TRUNC: msg_len is each datagram's full length even when it was cut.
      const int r = ::recvmmsg(fd, b.msgs.data(), static_cast<unsigned>(kReceiveBatch), MSG_DONTWAIT | MSG_TRUNC, nullptr);
      if (r <= 0) {
        const int err = errno;
        if (r < 0 && err != EAGAIN && err != EWOULDBLOCK && err != EINTR) {
          // ICMP port unreachable (ECONNREFUSED) on a connected socket and the like: counted,
          // and the caller just sees nothing to read now.
          bump(receive_errors);
          last_receive_errno.store(err, std::memory_order_relaxed);
        }
        return false;
      }
      bump(receive_batches);
      // One read time and one wall-clock reading for the batch: a datagram's time on our
      // clock is its stamp less the wall clock's offset from ours (as at this read, or at the
      // previous one if the wall clock stepped in between: the later of the two), and its age
      // on the kernel's clock must be plausible.
      const core::Nanos now = clock.now();
      const std::int64_t offset_ns = wall_offset_now(now);
      const std::int64_t wall_ns = now.count() + offset_ns;
      const std::int64_t previous_offset_ns = wall_minus_clock_ns;
      wall_minus_clock_ns = offset_ns;
      std::uint64_t stamped = 0, fallbacks = 0, from_peer = 0, truncated_n = 0, foreign_n = 0;
      for (std::size_t i = 0; i < static_cast<std::size_t>(r); ++i) {
        const msghdr& m = b.msgs[i].msg_hdr;
        core::Nanos t = now;
        for (const cmsghdr* c = CMSG_FIRSTHDR(&m); c != nullptr; c = CMSG_NXTHDR(const_cast<msghdr*>(&m), const_cast<cmsghdr*>(c))) {
          if (c->cmsg_level != SOL_SOCKET) continue;
          if (c->cmsg_type == SO_RXQ_OVFL) {
            // The kernel's running count of datagrams it dropped on this socket's full buffer
            // (the caller-mode "ring"), so overflow is counted here too.
            std::uint32_t dropped = 0;
            std::memcpy(&dropped, CMSG_DATA(c), sizeof dropped);
            ring_overflow.store(dropped, std::memory_order_relaxed);
          } else if (c->cmsg_type == SCM_TIMESTAMPNS) {
            timespec ts{};
            std::memcpy(&ts, CMSG_DATA(c), sizeof ts);
            const std::int64_t stamp_ns = static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
            const std::int64_t age = wall_ns - stamp_ns;
            if (age >= 0 && age <= kMaxStampAge.count()) {
              const std::int64_t later = std::max(stamp_ns - offset_ns, stamp_ns - previous_offset_ns);
              t = core::Nanos{std::min(later, now.count())};
              ++stamped;
            } else {
              ++fallbacks;
            }
          }
        }
        const sockaddr_in& a = b.names[i];
        const core::Endpoint sender{ntohl(a.sin_addr.s_addr), ntohs(a.sin_port)};
        std::uint64_t p = peer.load(std::memory_order_acquire);
        if (p == 0) {
          p = pack(sender);
          peer.store(p, std::memory_order_release);  // "any": the first sender is the peer
        }
        if (!connected && unpack(p) != sender) {
          ++foreign_n;
          continue;
        }
        if (b.msgs[i].msg_len > core::kMaxDatagramBytes || (m.msg_flags & MSG_TRUNC) != 0) {
          ++truncated_n;
          b.msgs[i].msg_len = std::max<unsigned>(b.msgs[i].msg_len, core::kMaxDatagramBytes + 1);
        }
        b.from[i] = sender;
        b.time[i] = t;
        b.kept[b.count++] = i;
        ++from_peer;
      }
      add(received, from_peer);
      add(truncated, truncated_n);
      add(foreign, foreign_n);
      if (kernel_timestamps) {
        add(kernel_stamped, stamped);
        add(stamp_fallbacks, fallbacks);
      }
      if (b.count > 0) return true;
      // Only foreign senders in this batch: try the next (bounded by what the socket holds).
    }
  }

  void start_receive() {
    const std::size_t t = tail.load(std::memory_order_relaxed);
    const bool full = (t + 1) % slots.size() == head.load(std::memory_order_acquire);
    Slot* target = full ? &scratch : &slots[t];
    socket.async_receive_from(asio::buffer(target->data), sender,
                              [this, full, target](const boost::system::error_code& ec, std::size_t n) {
                                on_receive(ec, n, full, *target);
                              });
  }

  void on_receive(const boost::system::error_code& ec, std::size_t n, bool full, Slot& slot) {
    if (ec == asio::error::operation_aborted) return;
    if (ec) {
      bump(receive_errors);
      last_receive_errno.store(ec.value(), std::memory_order_relaxed);
      start_receive();
      return;
    }
    const core::Nanos now = clock.now();
    const core::Endpoint from = from_asio(sender);
    std::uint64_t p = peer.load(std::memory_order_acquire);
    if (p == 0) {
      peer.store(pack(from), std::memory_order_release);  // "any": the first sender is the peer
      p = pack(from);
    }
    if (!connected && unpack(p) != from) {
      bump(foreign);
    } else if (full) {
      bump(ring_overflow);
    } else {
      if (n > core::kMaxDatagramBytes) bump(truncated);
      slot.size = n;
      slot.from = from;
      slot.time = now;
      tail.store((tail.load(std::memory_order_relaxed) + 1) % slots.size(), std::memory_order_release);
      bump(received);
      doorbell.ring();
    }
    start_receive();
  }
};

AsioUdpTransport::AsioUdpTransport(const AsioUdpConfig& config, const core::Clock& clock)
    : impl_(std::make_unique<Impl>(config, clock, doorbell_)) {
  Impl& im = *impl_;
  const auto fail = [&](const boost::system::error_code& ec, const std::string& what) {
    throw IoError("UDP " + what, ec);
  };
  boost::system::error_code ec;
  im.socket.open(udp::v4(), ec);
  if (ec) fail(ec, "socket open");
  im.socket.set_option(asio::socket_base::receive_buffer_size(config.socket_buffer_bytes), ec);
  im.socket.set_option(asio::socket_base::send_buffer_size(config.socket_buffer_bytes), ec);
  im.socket.bind(to_asio(config.local), ec);
  if (ec) fail(ec, "bind to " + config.local.to_string());
  if (config.peer) {
    // A fixed peer: connect, so the kernel filters other senders and reports ICMP errors.
    im.socket.connect(to_asio(*config.peer), ec);
    if (ec) fail(ec, "connect to " + config.peer->to_string());
    im.connected = true;
    im.peer.store(pack(*config.peer), std::memory_order_release);
  }
  im.socket.non_blocking(true, ec);
  if (ec) fail(ec, "set non-blocking");
  im.fd = im.socket.native_handle();
  local_ = from_asio(im.socket.local_endpoint(ec));
  if (ec) fail(ec, "local_endpoint");
  if (config.receive == AsioUdpConfig::Receive::caller) {
    im.caller_receives = true;
    // The kernel buffer is the ring now: as root, let it exceed net.core.rmem_max (best effort).
    (void)::setsockopt(im.fd, SOL_SOCKET, SO_RCVBUFFORCE, &config.socket_buffer_bytes, sizeof(int));
    const int on = 1;
    (void)::setsockopt(im.fd, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on);
    if (config.kernel_timestamps) {
      im.kernel_timestamps = ::setsockopt(im.fd, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on) == 0;
      im.wall_minus_clock_ns = im.wall_offset_now(im.clock.now());
    }
    doorbell_.watch(im.fd);
    return;
  }
  im.start_receive();
  im.thread = std::thread([&im] { im.io.run(); });
  priority_note_ = core::set_realtime_priority(im.thread, config.realtime_priority);
}

AsioUdpTransport::~AsioUdpTransport() {
  impl_->io.stop();  // harmless when the I/O thread never started
  if (impl_->thread.joinable()) impl_->thread.join();
  boost::system::error_code ignored;
  impl_->socket.close(ignored);  // the I/O thread is gone: this thread may touch the socket now
}

std::optional<core::Endpoint> AsioUdpTransport::peer() const noexcept {
  const std::uint64_t p = impl_->peer.load(std::memory_order_acquire);
  if (p == 0) return std::nullopt;
  return unpack(p);
}

std::error_code AsioUdpTransport::send(std::span<const std::byte> payload) noexcept {
  Impl& im = *impl_;
  if (payload.size() > core::kMaxDatagramBytes) return core::TransportErrc::too_large;
  ssize_t r = -1;
  if (im.connected) {
    r = ::send(im.fd, payload.data(), payload.size(), MSG_DONTWAIT | MSG_NOSIGNAL);
  } else {
    const std::uint64_t p = im.peer.load(std::memory_order_acquire);
    if (p == 0) {
      Impl::bump(im.send_would_block);
      return core::TransportErrc::would_block;
    }
    const core::Endpoint peer = unpack(p);
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_port = htons(peer.port);
    to.sin_addr.s_addr = htonl(peer.address);
    r = ::sendto(im.fd, payload.data(), payload.size(), MSG_DONTWAIT | MSG_NOSIGNAL,
                 reinterpret_cast<const sockaddr*>(&to), sizeof to);
  }
  if (r >= 0) {
    Impl::bump(im.sent);
    return {};
  }
  const int err = errno;
  if (err == EAGAIN || err == EWOULDBLOCK || err == ENOBUFS) {
    Impl::bump(im.send_would_block);
    return core::TransportErrc::would_block;
  }
  Impl::bump(im.send_errors);
  im.last_send_errno.store(err, std::memory_order_relaxed);
  return core::TransportErrc::io_error;
}

std::error_code AsioUdpTransport::receive(std::span<std::byte> buffer, core::DatagramInfo& info) noexcept {
  Impl& im = *impl_;
  if (im.caller_receives) return receive_direct(buffer, info);
  const std::size_t h = im.head.load(std::memory_order_relaxed);
  if (h == im.tail.load(std::memory_order_acquire)) return core::TransportErrc::would_block;
  const Impl::Slot& s = im.slots[h];
  const std::size_t n = std::min({buffer.size(), s.size, core::kMaxDatagramBytes});
  if (n > 0) std::memcpy(buffer.data(), s.data.data(), n);
  info.size = n;
  info.truncated = n < s.size;
  info.from = s.from;
  info.rx_time = s.time;
  im.head.store((h + 1) % im.slots.size(), std::memory_order_release);
  return {};
}

std::error_code AsioUdpTransport::receive_direct(std::span<std::byte> buffer, core::DatagramInfo& info) noexcept {
  Impl& im = *impl_;
  Impl::Batch& b = im.batch;
  if (b.next == b.count && !im.refill()) return core::TransportErrc::would_block;
  const std::size_t i = b.kept[b.next++];
  const std::size_t full = b.msgs[i].msg_len;  // the datagram's length (MSG_TRUNC), even if cut
  const std::size_t got = std::min(full, core::kMaxDatagramBytes);
  const std::size_t n = std::min(got, buffer.size());
  if (n > 0) std::memcpy(buffer.data(), b.data[i].data(), n);
  info.size = n;
  info.truncated = n < full;
  info.from = b.from[i];
  info.rx_time = b.time[i];
  return {};
}

void AsioUdpTransport::wait_readable(core::Nanos timeout) noexcept {
  const std::uint32_t token = doorbell_.token();
  if (impl_->head.load(std::memory_order_relaxed) != impl_->tail.load(std::memory_order_acquire)) return;
  if (impl_->batch.next != impl_->batch.count) return;  // read, not yet handed out (Receive::caller)
  doorbell_.wait(token, timeout);
}

UdpCounters AsioUdpTransport::counters() const noexcept {
  const Impl& im = *impl_;
  UdpCounters c;
  c.sent = im.sent.load(std::memory_order_relaxed);
  c.send_would_block = im.send_would_block.load(std::memory_order_relaxed);
  c.send_errors = im.send_errors.load(std::memory_order_relaxed);
  c.last_send_errno = im.last_send_errno.load(std::memory_order_relaxed);
  c.received = im.received.load(std::memory_order_relaxed);
  c.ring_overflow = im.ring_overflow.load(std::memory_order_relaxed);
  c.truncated = im.truncated.load(std::memory_order_relaxed);
  c.foreign = im.foreign.load(std::memory_order_relaxed);
  c.receive_errors = im.receive_errors.load(std::memory_order_relaxed);
  c.last_receive_errno = im.last_receive_errno.load(std::memory_order_relaxed);
  c.receive_batches = im.receive_batches.load(std::memory_order_relaxed);
  c.kernel_stamped = im.kernel_stamped.load(std::memory_order_relaxed);
  c.stamp_fallbacks = im.stamp_fallbacks.load(std::memory_order_relaxed);
  return c;
}

}  // namespace telementor::link
