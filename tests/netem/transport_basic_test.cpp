#include <gtest/gtest.h>

#include <array>

#include "telementor/hrtc/memory_transport.hpp"
#include "telementor/netem/netem.hpp"

namespace tn = telementor::netem;
using namespace std::chrono_literals;
using telementor::Nanos;

TEST(NetemTransport, DelaysAndDropsInSimulatedTime) {
  telementor::SimulatedClock clock;
  auto [a, b] = telementor::MemoryTransport::make_pair(clock, 4096);
  tn::NetemTransport netem(*a, tn::NetemConfig::parse("delay 10ms loss 10%"), 42, clock, 1024, 2000);
  std::array<std::byte, 64> buf{};
  std::uint64_t received = 0;
  for (int i = 0; i < 1000; ++i) {
    buf[0] = static_cast<std::byte>(i);
    ASSERT_FALSE(netem.send(buf));
    clock.advance(1ms);
    netem.poll();
    telementor::DatagramInfo info;
    while (!b->receive(buf, info)) ++received;
  }
  clock.advance(20ms);
  netem.poll();
  telementor::DatagramInfo info;
  while (!b->receive(buf, info)) ++received;
  const auto& t = netem.tally();
  EXPECT_EQ(t.submitted, 1000u);
  EXPECT_EQ(t.delivered, received);
  EXPECT_EQ(t.submitted, t.delivered + t.dropped);
  EXPECT_NEAR(static_cast<double>(t.dropped) / 1000.0, 0.10, 0.03);
  for (const auto& r : netem.log()) {
    if (r.fate == tn::Fate::delivered) {
      EXPECT_EQ(r.release_time - r.submit_time, Nanos{10ms});
    }
  }
}
