// A full or failing socket never blocks nor crashes the servo: it counts and drops. Both
// ways a sample reaches the socket: the channel inline on the servo thread (InlineLink, the
// servo thread's own send) and the channel thread behind the servo's queue (HapticLink).
// Not timed: a servo that blocked would hang the test (ctest's timeout), one that crashed
// would end it; the assertions are on counts.
#include <gtest/gtest.h>

#include <atomic>
#include <memory>

#include "support/allocation_counter.hpp"
#include "telementor/hrtc/hand.hpp"
#include "telementor/hrtc/servo.hpp"
#include "telementor/link/haptic_link.hpp"
#include "telementor/link/inline_link.hpp"

using telementor::test::LimitMalloc;
using telementor::test::t_allocations;

using namespace telementor;
using namespace telementor::hrtc;

namespace {

// A socket whose send buffer is always full (would_block) or that fails (io_error); nothing
// ever arrives. Counts the sends tried, from whichever one thread sends.
class StuckSocket final : public core::DatagramTransport {
 public:
  explicit StuckSocket(core::TransportErrc fail) : fail_(fail) {}
  std::error_code send(std::span<const std::byte>) noexcept override {
    tried.fetch_add(1, std::memory_order_relaxed);
    return fail_;
  }
  std::error_code receive(std::span<std::byte>, core::DatagramInfo&) noexcept override {
    return core::TransportErrc::would_block;
  }
  std::atomic<std::uint64_t> tried{0};

 private:
  core::TransportErrc fail_;
};

// A writing hand on a simulated stylus, servo-ticked against `link`.
struct Site {
  explicit Site(link::RemoteLink& link)
      : hand(std::make_shared<StrokePath>(letters_script("HI")), {0.5, 0.004, 15.0}),
        device({}, nullptr, &hand),
        loop(device, estimator, link, controller) {}
  Hand hand;
  SimulatedDevice device;
  FiniteDifferenceEstimator estimator;
  Controller controller;
  ServoLoop loop;
};

link::HapticLinkConfig link_config(link::SendThread from = link::SendThread::channel) {
  link::HapticLinkConfig c;
  c.send_from = from;
  c.channel.role = core::Role::mentor;
  c.queue_capacity = 64;  // small: the servo also overruns the channel thread's queue
  return c;
}

class FullSocket : public ::testing::TestWithParam<core::TransportErrc> {};

// The servo thread sends itself (the channel inline): every tick completes, allocation-free,
// the refused sends are counted, the peer never comes up and no force is commanded.
TEST_P(FullSocket, ServoThreadSendingItselfCountsAndDrops) {
  StuckSocket socket(GetParam());
  link::InlineLink link(socket, link_config());
  Site site(link);
  core::SimulatedClock clock;
  constexpr core::Nanos kPeriod = std::chrono::milliseconds(1);
  run_simulated(site.loop, clock, kPeriod, 100);  // first-tick paths outside the window
  std::uint64_t allocations = 0;
  ServoTiming timing;
  {
    LimitMalloc guard;
    run_simulated(site.loop, clock, kPeriod, 5000, &timing);
    allocations = guard.allocations() + guard.frees();
  }
  EXPECT_EQ(allocations, 0u);
  EXPECT_EQ(site.loop.ticks(), 5100u);
  EXPECT_EQ(timing.overruns(), 0u);  // simulated time: the failing sends cost no tick its deadline
  const link::ChannelCounters& c = link.channel().counters();
  EXPECT_GT(socket.tried.load(), 0u);
  EXPECT_EQ(c.send_failures, socket.tried.load()) << "every refused datagram is counted";
  EXPECT_EQ(c.datagrams_sent, 0u);
  EXPECT_NE(site.loop.last().remote.status, core::LinkState::up);
  EXPECT_EQ(site.device.counters().max_sent_n, 0.0);
  EXPECT_EQ(site.loop.faults().bad_position + site.loop.faults().bad_estimate, 0u);
}

// Behind the channel thread: the servo's pushes never wait on the socket; what its queue
// cannot take is counted as dropped pushes, the channel thread counts the refused sends, and
// the servo thread allocates nothing.
TEST_P(FullSocket, ServoPushingToTheChannelThreadNeverWaitsOnTheSocket) {
  StuckSocket socket(GetParam());
  core::SteadyClock clock;
  link::HapticLink link(socket, clock, link_config());
  Site site(link);
  ASSERT_EQ(link.start(), "");
  core::Nanos now = clock.now();
  for (int i = 0; i < 100; ++i) site.loop.tick(now += std::chrono::milliseconds(1));
  // Back-to-back ticks, far faster than 1 kHz: the queue overflows as well.
  const std::uint64_t before = t_allocations;
  for (int i = 0; i < 20000; ++i) site.loop.tick(now += std::chrono::milliseconds(1));
  EXPECT_EQ(t_allocations - before, 0u) << "servo-thread allocations while the socket was stuck";
  link.stop();
  EXPECT_EQ(site.loop.ticks(), 20100u);
  const link::ChannelStatus s = link.status();
  EXPECT_GT(socket.tried.load(), 0u);
  EXPECT_EQ(s.counters.send_failures, socket.tried.load());
  EXPECT_EQ(s.counters.datagrams_sent, 0u);
  // Every push was either taken by the channel (and its send refused: a send failure, as are
  // the hellos'), dropped and counted, or still queued when the channel stopped (a queue's worth).
  EXPECT_GE(s.counters.send_failures + link.dropped_pushes() + link_config().queue_capacity, 20100u);
  EXPECT_EQ(site.device.counters().max_sent_n, 0.0);
}

// The servo thread sending itself after each tick (SendThread::servo), in real threads: every
// refused sample and channel datagram is counted; nothing waits and nothing is allocated.
TEST_P(FullSocket, ServoThreadSendingAfterItsTickCountsAndDrops) {
  StuckSocket socket(GetParam());
  core::SteadyClock clock;
  link::HapticLink link(socket, clock, link_config(link::SendThread::servo));
  Site site(link);
  ASSERT_EQ(link.start(), "");
  core::Nanos now = clock.now();
  for (int i = 0; i < 100; ++i) {
    site.loop.tick(now += std::chrono::milliseconds(1));
    site.loop.after_tick();
  }
  const std::uint64_t before = t_allocations;
  for (int i = 0; i < 20000; ++i) {
    site.loop.tick(now += std::chrono::milliseconds(1));
    site.loop.after_tick();
  }
  EXPECT_EQ(t_allocations - before, 0u) << "servo-thread allocations while the socket was stuck";
  link.stop();
  EXPECT_EQ(site.loop.ticks(), 20100u);
  const link::ChannelStatus s = link.status();
  EXPECT_EQ(s.counters.samples_sent, 0u);
  EXPECT_EQ(s.counters.datagrams_sent, 0u);
  // Each tick's sample was tried once on the servo thread (the outbox's datagrams too).
  EXPECT_GE(socket.tried.load(), 20100u);
  EXPECT_GE(s.counters.send_failures, 20100u);
  EXPECT_EQ(link.dropped_pushes(), 0u);
  EXPECT_EQ(site.device.counters().max_sent_n, 0.0);
}

INSTANTIATE_TEST_SUITE_P(StuckSockets, FullSocket,
                         ::testing::Values(core::TransportErrc::would_block, core::TransportErrc::io_error),
                         [](const auto& info) {
                           return info.param == core::TransportErrc::would_block ? std::string("full") : std::string("failing");
                         });

}  // namespace
