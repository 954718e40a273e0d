// The real UDP transport on 127.0.0.1: delivery, peer learning, filtering, timestamps, wake-ups.
#include "telementor/error.hpp"
#include "telementor/link/asio_udp_transport.hpp"

#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <thread>
#include <vector>

namespace telementor::link {
namespace {

using std::chrono::milliseconds;

constexpr std::uint32_t kLoopback = 0x7f000001;
using Receive = AsioUdpConfig::Receive;

// Every case runs with both receive paths: the I/O thread's ring and the caller's own reads.
class AsioUdp : public testing::TestWithParam<Receive> {
 protected:
  AsioUdpConfig config(core::Endpoint local, std::optional<core::Endpoint> peer, std::size_t slots = 1024) const {
    AsioUdpConfig c{local, peer, slots};
    c.receive = GetParam();
    return c;
  }
};

// Waits (bounded) for one datagram.
bool receive_one(AsioUdpTransport& t, std::span<std::byte> buf, core::DatagramInfo& info) {
  for (int i = 0; i < 200; ++i) {
    if (!t.receive(buf, info)) return true;
    t.wait_readable(milliseconds(10));
  }
  return false;
}

// A datagram of any size to b from a throwaway socket (AsioUdpTransport::send refuses
// oversized ones). b must not have learnt its peer yet: the throwaway becomes it.
void send_raw(const AsioUdpTransport& b, const std::vector<std::byte>& bytes) {
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  ASSERT_GE(fd, 0);
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(b.local_endpoint().port);
  to.sin_addr.s_addr = htonl(b.local_endpoint().address);
  ASSERT_EQ(::sendto(fd, bytes.data(), bytes.size(), 0, reinterpret_cast<const sockaddr*>(&to), sizeof to),
            static_cast<ssize_t>(bytes.size()));
  ::close(fd);
}

TEST_P(AsioUdp, FixedAndLearnedPeersExchangeDatagrams) {
  core::SteadyClock clock;
  AsioUdpTransport b(config({kLoopback, 0}, std::nullopt), clock);  // "any"
  AsioUdpTransport a(config({kLoopback, 0}, b.local_endpoint()), clock);
  EXPECT_NE(a.local_endpoint().port, 0);
  EXPECT_FALSE(b.peer());
  // b does not know its peer yet: it cannot send.
  const std::array<std::byte, 3> hello{std::byte{1}, std::byte{2}, std::byte{3}};
  EXPECT_EQ(b.send(hello), make_error_code(core::TransportErrc::would_block));

  const core::Nanos before = clock.now();
  ASSERT_FALSE(a.send(hello));
  std::array<std::byte, core::kMaxDatagramBytes> buf{};
  core::DatagramInfo info;
  ASSERT_TRUE(receive_one(b, buf, info));
  EXPECT_EQ(info.size, 3U);
  EXPECT_EQ(buf[2], std::byte{3});
  EXPECT_EQ(info.from, a.local_endpoint());
  EXPECT_GE(info.rx_time, before);
  EXPECT_LE(info.rx_time, clock.now());
  ASSERT_TRUE(b.peer());
  EXPECT_EQ(*b.peer(), a.local_endpoint());

  // Now b answers.
  ASSERT_FALSE(b.send(std::span(hello).first(2)));
  ASSERT_TRUE(receive_one(a, buf, info));
  EXPECT_EQ(info.size, 2U);
  EXPECT_EQ(a.counters().sent, 1U);
  EXPECT_EQ(a.counters().received, 1U);
  EXPECT_EQ(b.counters().received, 1U);
  EXPECT_EQ(b.counters().send_would_block, 1U);
}

TEST_P(AsioUdp, DropsForeignSendersOnceThePeerIsLearned) {
  core::SteadyClock clock;
  AsioUdpTransport b(config({kLoopback, 0}, std::nullopt), clock);
  AsioUdpTransport a(config({kLoopback, 0}, b.local_endpoint()), clock);
  AsioUdpTransport stranger(config({kLoopback, 0}, b.local_endpoint()), clock);
  const std::array<std::byte, 1> x{std::byte{7}};
  ASSERT_FALSE(a.send(x));
  std::array<std::byte, core::kMaxDatagramBytes> buf{};
  core::DatagramInfo info;
  ASSERT_TRUE(receive_one(b, buf, info));
  ASSERT_FALSE(stranger.send(x));
  ASSERT_FALSE(a.send(x));
  ASSERT_TRUE(receive_one(b, buf, info));
  EXPECT_EQ(info.from, a.local_endpoint());
  EXPECT_EQ(b.counters().foreign, 1U);
  EXPECT_EQ(b.counters().received, 2U);
}

TEST_P(AsioUdp, RefusesOversizedAndCountsBurstsInOrder) {
  core::SteadyClock clock;
  AsioUdpTransport b(config({kLoopback, 0}, std::nullopt, 2048), clock);
  AsioUdpTransport a(config({kLoopback, 0}, b.local_endpoint()), clock);
  std::vector<std::byte> big(core::kMaxDatagramBytes + 1);
  EXPECT_EQ(a.send(big), make_error_code(core::TransportErrc::too_large));
  for (int i = 0; i < 500; ++i) {
    const std::array<std::byte, 2> d{static_cast<std::byte>(i & 0xff), static_cast<std::byte>(i >> 8)};
    ASSERT_FALSE(a.send(d));
  }
  std::array<std::byte, core::kMaxDatagramBytes> buf{};
  core::DatagramInfo info;
  for (int i = 0; i < 500; ++i) {
    ASSERT_TRUE(receive_one(b, buf, info)) << i;
    EXPECT_EQ(static_cast<int>(buf[0]) | (static_cast<int>(buf[1]) << 8), i);
  }
  EXPECT_EQ(b.counters().ring_overflow, 0U);
  if (GetParam() == Receive::caller) {
    // The burst waited in the socket: drained kReceiveBatch at a time, not one syscall each.
    EXPECT_LE(b.counters().receive_batches, 500 / kReceiveBatch + 10);
    EXPECT_EQ(b.counters().kernel_stamped, 500U);
    EXPECT_EQ(b.counters().received, 500U);
  }
}

// A datagram read 50 ms after it arrived keeps its arrival time (SO_TIMESTAMPNS), as a
// backlog read after a stall must: its delay is the network's, not the reader's.
TEST(AsioUdpCaller, ABacklogKeepsItsKernelArrivalTimes) {
  core::SteadyClock clock;
  AsioUdpConfig cb{{kLoopback, 0}, std::nullopt};
  cb.receive = Receive::caller;
  AsioUdpTransport b(cb, clock);
  AsioUdpTransport a(AsioUdpConfig{{kLoopback, 0}, b.local_endpoint()}, clock);
  std::array<std::byte, core::kMaxDatagramBytes> buf{};
  core::DatagramInfo info;
  // Linux switches receive stamping on from a work queue when the first socket on the host
  // asks for it (net_enable_timestamp), and a datagram that arrives before that work has run
  // is stamped when it is read: run after the transport's other tests, 5 of 40 runs had all
  // three stamps at the read (0 of 40 with this wait).
  // So wait (bounded) until a datagram left 5 ms in the socket comes out stamped ≥ 4 ms old.
  bool stamping = false;
  for (int attempt = 0; attempt < 200 && !stamping; ++attempt) {
    ASSERT_FALSE(a.send(std::array<std::byte, 1>{std::byte{0xff}}));
    std::this_thread::sleep_for(milliseconds(5));
    ASSERT_TRUE(receive_one(b, buf, info));
    stamping = clock.now() - info.rx_time >= milliseconds(4);
  }
  ASSERT_TRUE(stamping) << "the kernel never stamped a datagram on arrival";
  const std::uint64_t stamped_before = b.counters().kernel_stamped;
  const core::Nanos before = clock.now();
  for (int i = 0; i < 3; ++i) {
    const std::array<std::byte, 1> d{static_cast<std::byte>(i)};
    ASSERT_FALSE(a.send(d));
  }
  const core::Nanos sent = clock.now();
  std::this_thread::sleep_for(milliseconds(50));
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(receive_one(b, buf, info)) << i;
    EXPECT_EQ(static_cast<int>(buf[0]), i);
    const core::Nanos read = clock.now();
    EXPECT_GE(info.rx_time, before) << i;  // not before it was sent
    // Stamped on arrival (loopback: within the send calls), not at the read 50 ms later. The
    // bound allows the sender being descheduled 25 ms between its sends and the clock read.
    EXPECT_LE(info.rx_time, sent + milliseconds(25)) << i;
    EXPECT_GE(read - info.rx_time, milliseconds(25)) << i;
  }
  EXPECT_EQ(b.counters().kernel_stamped - stamped_before, 3U);
  EXPECT_EQ(b.counters().stamp_fallbacks, 0U);

  // Without kernel stamps: the read time.
  AsioUdpConfig cc = cb;
  cc.kernel_timestamps = false;
  AsioUdpTransport c(cc, clock);
  AsioUdpTransport d(AsioUdpConfig{{kLoopback, 0}, c.local_endpoint()}, clock);
  ASSERT_FALSE(d.send(std::array<std::byte, 1>{std::byte{7}}));
  std::this_thread::sleep_for(milliseconds(50));
  const core::Nanos before_read = clock.now();
  ASSERT_TRUE(receive_one(c, buf, info));
  EXPECT_GE(info.rx_time, before_read);
  EXPECT_EQ(c.counters().kernel_stamped, 0U);
}

TEST_P(AsioUdp, WaitReadableReturnsOnArrivalOrTimeout) {
  core::SteadyClock clock;
  AsioUdpTransport b(config({kLoopback, 0}, std::nullopt), clock);
  AsioUdpTransport a(config({kLoopback, 0}, b.local_endpoint()), clock);
  const core::Nanos t0 = clock.now();
  b.wait_readable(milliseconds(20));
  EXPECT_GE(clock.now() - t0, milliseconds(19));  // nothing came: slept the whole timeout
  std::thread sender([&] {
    std::this_thread::sleep_for(milliseconds(5));
    const std::array<std::byte, 1> x{std::byte{1}};
    (void)a.send(x);
  });
  const core::Nanos t1 = clock.now();
  b.wait_readable(std::chrono::seconds(5));
  EXPECT_LT(clock.now() - t1, std::chrono::seconds(4));  // woken by the datagram
  sender.join();
  std::array<std::byte, 8> buf{};
  core::DatagramInfo info;
  EXPECT_FALSE(b.receive(buf, info));
}

TEST_P(AsioUdp, BindFailureNamesTheAddress) {
  core::SteadyClock clock;
  AsioUdpTransport a(config({kLoopback, 0}, std::nullopt), clock);
  try {
    AsioUdpTransport clash(config(a.local_endpoint(), std::nullopt), clock);
    FAIL() << "bound the same port twice";
  } catch (const telementor::IoError& e) {
    EXPECT_TRUE(e.code());
    EXPECT_NE(std::string(e.what()).find(a.local_endpoint().to_string()), std::string::npos) << e.what();
  }
}

TEST_P(AsioUdp, OversizedDatagramsArriveFlaggedTruncated) {
  core::SteadyClock clock;
  AsioUdpTransport b(config({kLoopback, 0}, std::nullopt), clock);
  const std::vector<std::byte> big(core::kMaxDatagramBytes + 100, std::byte{9});
  send_raw(b, big);
  std::array<std::byte, core::kMaxDatagramBytes> buf{};
  core::DatagramInfo info;
  ASSERT_TRUE(receive_one(b, buf, info));
  EXPECT_TRUE(info.truncated);
  EXPECT_EQ(info.size, core::kMaxDatagramBytes);
  EXPECT_EQ(b.counters().truncated, 1U);
}

TEST_P(AsioUdp, DoorbellWakesAWaiterOnArrivalAndOnRing) {
  core::SteadyClock clock;
  AsioUdpTransport b(config({kLoopback, 0}, std::nullopt), clock);
  AsioUdpTransport a(config({kLoopback, 0}, b.local_endpoint()), clock);
  core::Doorbell& bell = b.doorbell();
  for (int round = 0; round < 2; ++round) {
    const std::uint32_t token = bell.token();
    EXPECT_FALSE(bell.pending(token));
    std::thread other([&] {
      std::this_thread::sleep_for(milliseconds(5));
      if (round == 0) {
        const std::array<std::byte, 1> x{std::byte{1}};
        (void)a.send(x);
      } else {
        bell.ring();  // e.g. a servo push
      }
    });
    const core::Nanos t0 = clock.now();
    bell.wait(token, std::chrono::seconds(5));
    EXPECT_LT(clock.now() - t0, std::chrono::seconds(4)) << "round " << round;
    other.join();
    EXPECT_TRUE(bell.pending(token));
    std::array<std::byte, 8> buf{};
    core::DatagramInfo info;
    if (round == 0) {
      ASSERT_TRUE(receive_one(b, buf, info));
    }
    EXPECT_EQ(b.receive(buf, info), make_error_code(core::TransportErrc::would_block));
  }
}

INSTANTIATE_TEST_SUITE_P(BothReceivePaths, AsioUdp, testing::Values(Receive::io_thread, Receive::caller),
                         [](const testing::TestParamInfo<Receive>& i) {
                           return i.param == Receive::io_thread ? std::string("IoThread") : std::string("Caller");
                         });

}  // namespace
}  // namespace telementor::link
