#include <utility>  // before Asio: Boost 1.74 Asio + GCC 12 needs std::exchange declared first

#include "telementor/error.hpp"
#include "telementor/link/asio_udp_transport.hpp"
#include "telementor/core/thread_priority.hpp"

#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/uio.h>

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
  const std::size_t room = std::min(buffer.size(), core::kMaxDatagramBytes);
  for (;;) {
    sockaddr_in from{};
    iovec iov{buffer.data(), room};
    msghdr msg{};
    msg.msg_name = &from;
    msg.msg_namelen = sizeof from;
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    alignas(cmsghdr) std::array<char, CMSG_SPACE(sizeof(std::uint32_t))> control{};
    msg.msg_control = control.data();
    msg.msg_controllen = control.size();
    // MSG_TRUNC: the return value is the datagram's full length even when it was cut.
    const ssize_t r = ::recvmsg(im.fd, &msg, MSG_DONTWAIT | MSG_TRUNC);
    if (r < 0) {
      const int err = errno;
      if (err == EAGAIN || err == EWOULDBLOCK || err == EINTR) return core::TransportErrc::would_block;
      // ICMP port unreachable (ECONNREFUSED) on a connected socket and the like: counted,
      // and the caller just sees nothing to read now.
      Impl::bump(im.receive_errors);
      im.last_receive_errno.store(err, std::memory_order_relaxed);
      return core::TransportErrc::would_block;
    }
    const core::Nanos now = im.clock.now();
    // SO_RXQ_OVFL: the kernel's running count of datagrams it dropped on this socket's full
    // buffer (the caller-mode "ring"), so overflow is counted here too.
    for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
      if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SO_RXQ_OVFL) {
        std::uint32_t dropped = 0;
        std::memcpy(&dropped, CMSG_DATA(c), sizeof dropped);
        im.ring_overflow.store(dropped, std::memory_order_relaxed);
      }
    }
    const core::Endpoint sender{ntohl(from.sin_addr.s_addr), ntohs(from.sin_port)};
    std::uint64_t p = im.peer.load(std::memory_order_acquire);
    if (p == 0) {
      p = pack(sender);
      im.peer.store(p, std::memory_order_release);  // "any": the first sender is the peer
    }
    if (!im.connected && unpack(p) != sender) {
      Impl::bump(im.foreign);
      continue;
    }
    const auto n = static_cast<std::size_t>(r);
    if (n > core::kMaxDatagramBytes) Impl::bump(im.truncated);
    info.size = std::min(n, room);
    info.truncated = n > room;
    info.from = sender;
    info.rx_time = now;
    Impl::bump(im.received);
    return {};
  }
}

void AsioUdpTransport::wait_readable(core::Nanos timeout) noexcept {
  const std::uint32_t token = doorbell_.token();
  if (impl_->head.load(std::memory_order_relaxed) != impl_->tail.load(std::memory_order_acquire)) return;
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
  return c;
}

}  // namespace telementor::link
