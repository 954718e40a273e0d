// core::MemoryTransport, the wire of every simulated-time test and experiment: order, the
// sender's address, receive stamps, the bounded ring (would_block, counted), truncation,
// the size limit, and one producer and one consumer thread at once.
#include "telementor/core/memory_transport.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cstring>
#include <thread>
#include <vector>

namespace telementor::core {
namespace {

std::array<std::byte, 8> bytes_of(std::uint64_t v) {
  std::array<std::byte, 8> b{};
  std::memcpy(b.data(), &v, sizeof v);
  return b;
}

std::uint64_t value_of(std::span<const std::byte> b) {
  std::uint64_t v = 0;
  std::memcpy(&v, b.data(), std::min(sizeof v, b.size()));
  return v;
}

TEST(MemoryTransport, DeliversInOrderWithTheSendersAddressAndTheReceiveTime) {
  SimulatedClock clock(Nanos{1000});
  auto [a, b] = MemoryTransport::make_pair(clock, 16, {0x0a000001, 1111}, {0x0a000002, 2222});
  EXPECT_EQ(a->local(), (Endpoint{0x0a000001, 1111}));
  for (std::uint64_t i = 1; i <= 3; ++i) ASSERT_FALSE(a->send(bytes_of(i)));
  ASSERT_FALSE(b->send(bytes_of(99)));  // the other direction is its own ring
  clock.advance(Nanos{500});
  std::array<std::byte, 64> buf{};
  DatagramInfo info;
  for (std::uint64_t i = 1; i <= 3; ++i) {
    ASSERT_FALSE(b->receive(buf, info)) << i;
    EXPECT_EQ(info.size, 8u);
    EXPECT_FALSE(info.truncated);
    EXPECT_EQ(value_of({buf.data(), info.size}), i);
    EXPECT_EQ(info.from, a->local());
    EXPECT_EQ(info.rx_time, Nanos{1500});  // stamped when taken, on the clock
  }
  EXPECT_EQ(b->receive(buf, info), TransportErrc::would_block);
  ASSERT_FALSE(a->receive(buf, info));
  EXPECT_EQ(value_of({buf.data(), info.size}), 99u);
  EXPECT_EQ(info.from, b->local());
  EXPECT_EQ(a->receive(buf, info), TransportErrc::would_block);
}

TEST(MemoryTransport, AFullRingRefusesAndCountsUntilTheReceiverTakesOne) {
  SimulatedClock clock;
  auto [a, b] = MemoryTransport::make_pair(clock, 4);
  for (std::uint64_t i = 0; i < 4; ++i) ASSERT_FALSE(a->send(bytes_of(i))) << i;
  EXPECT_EQ(a->send(bytes_of(4)), TransportErrc::would_block);
  EXPECT_EQ(a->send(bytes_of(5)), TransportErrc::would_block);
  EXPECT_EQ(a->overflows(), 2u);
  std::array<std::byte, 16> buf{};
  DatagramInfo info;
  ASSERT_FALSE(b->receive(buf, info));
  EXPECT_EQ(value_of(buf), 0u);
  EXPECT_FALSE(a->send(bytes_of(6)));  // a slot is free again
  EXPECT_EQ(a->overflows(), 2u);
  std::vector<std::uint64_t> rest;
  while (!b->receive(buf, info)) rest.push_back(value_of(buf));
  EXPECT_EQ(rest, (std::vector<std::uint64_t>{1, 2, 3, 6}));
}

TEST(MemoryTransport, ShortBufferTruncatesAndOverLongPayloadIsRefused) {
  SimulatedClock clock;
  auto [a, b] = MemoryTransport::make_pair(clock);
  std::array<std::byte, 10> payload{};
  for (std::size_t i = 0; i < payload.size(); ++i) payload[i] = static_cast<std::byte>(i + 1);
  ASSERT_FALSE(a->send(payload));
  std::array<std::byte, 4> small{};
  DatagramInfo info;
  ASSERT_FALSE(b->receive(small, info));
  EXPECT_EQ(info.size, 4u);
  EXPECT_TRUE(info.truncated);
  EXPECT_EQ(small[3], std::byte{4});

  std::vector<std::byte> huge(kMaxDatagramBytes + 1);
  EXPECT_EQ(a->send(huge), TransportErrc::too_large);
  EXPECT_EQ(a->overflows(), 0u);  // a refusal, not a full ring
  std::vector<std::byte> largest(kMaxDatagramBytes, std::byte{7});
  ASSERT_FALSE(a->send(largest));
  ASSERT_FALSE(a->send({}));  // an empty datagram is still a datagram
  std::vector<std::byte> buf(kMaxDatagramBytes);
  ASSERT_FALSE(b->receive(buf, info));
  EXPECT_EQ(info.size, kMaxDatagramBytes);
  EXPECT_EQ(buf.back(), std::byte{7});
  ASSERT_FALSE(b->receive(buf, info));
  EXPECT_EQ(info.size, 0u);
  EXPECT_FALSE(info.truncated);
}

TEST(MemoryTransport, OneProducerAndOneConsumerThreadLoseAndReorderNothing) {
  SteadyClock clock;
  auto [a, b] = MemoryTransport::make_pair(clock, 64);
  constexpr std::uint64_t kCount = 200'000;
  std::thread producer([&, &a = a] {
    for (std::uint64_t i = 0; i < kCount;) {
      if (!a->send(bytes_of(i))) ++i;
      else std::this_thread::yield();  // full: the consumer catches up
    }
  });
  std::array<std::byte, 16> buf{};
  DatagramInfo info;
  std::uint64_t next = 0, out_of_order = 0;
  while (next < kCount) {
    if (b->receive(buf, info)) {
      std::this_thread::yield();
      continue;
    }
    if (value_of(buf) != next) ++out_of_order;
    next = value_of(buf) + 1;
  }
  producer.join();
  EXPECT_EQ(out_of_order, 0u);
  EXPECT_EQ(next, kCount);
  EXPECT_EQ(b->receive(buf, info), TransportErrc::would_block);
}

}  // namespace
}  // namespace telementor::core
