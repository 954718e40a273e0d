// core::Doorbell: a ring after token() is never lost, wait() times out when nobody rings,
// a ring from another thread ends a long wait, and a watched descriptor wakes it too.
#include "telementor/core/doorbell.hpp"

#include <gtest/gtest.h>

#include <sys/eventfd.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <thread>

namespace telementor::core {
namespace {

using std::chrono::milliseconds;
using std::chrono::seconds;
using Steady = std::chrono::steady_clock;

template <class F>
Steady::duration timed(F&& f) {
  const auto t0 = Steady::now();
  f();
  return Steady::now() - t0;
}

TEST(Doorbell, ARingAfterTheTokenMakesWaitReturnAtOnce) {
  Doorbell bell;
  const std::uint32_t token = bell.token();
  EXPECT_FALSE(bell.pending(token));
  bell.ring();
  EXPECT_TRUE(bell.pending(token));
  // Were the ring lost, this would sleep the full 10 s.
  EXPECT_LT(timed([&] { bell.wait(token, seconds(10)); }), seconds(5));
  EXPECT_FALSE(bell.pending(bell.token()));
}

TEST(Doorbell, WaitSleepsItsTimeoutWhenNobodyRings) {
  Doorbell bell;
  const std::uint32_t token = bell.token();
  EXPECT_GE(timed([&] { bell.wait(token, milliseconds(30)); }), milliseconds(30));
  EXPECT_FALSE(bell.pending(token));
  // A timeout of 0 or less does not sleep (and a stale token does not either).
  EXPECT_LT(timed([&] { bell.wait(token, Nanos{0}); }), seconds(5));
  EXPECT_LT(timed([&] { bell.wait(token, Nanos{-1}); }), seconds(5));
}

TEST(Doorbell, ARingFromAnotherThreadEndsALongWait) {
  Doorbell bell;
  std::atomic<bool> waiting{false};
  std::thread ringer([&] {
    while (!waiting.load()) std::this_thread::yield();
    std::this_thread::sleep_for(milliseconds(20));
    bell.ring();
  });
  const std::uint32_t token = bell.token();
  waiting.store(true);
  EXPECT_LT(timed([&] { bell.wait(token, seconds(20)); }), seconds(10));
  ringer.join();
  EXPECT_TRUE(bell.pending(token));
}

// The consumer pattern of the channel thread, 20 000 times over: take a token, look for
// work, sleep if there is none. A ring lost between the look and the sleep would cost a
// whole timeout; none may.
TEST(Doorbell, NoWakeUpIsLostInAProducerConsumerHandshake) {
  Doorbell bell;
  std::atomic<std::uint64_t> produced{0};
  constexpr std::uint64_t kRounds = 20'000;
  std::atomic<std::uint64_t> consumed{0};
  std::thread producer([&] {
    for (std::uint64_t i = 1; i <= kRounds; ++i) {
      while (consumed.load() + 1 < i) std::this_thread::yield();  // one item in flight at most
      produced.store(i);
      bell.ring();
    }
  });
  std::uint64_t timeouts = 0;
  while (consumed.load() < kRounds) {
    const std::uint32_t token = bell.token();
    if (produced.load() > consumed.load()) {
      consumed.fetch_add(1);
      continue;
    }
    const auto slept = timed([&] { bell.wait(token, seconds(2)); });
    if (slept >= seconds(2)) ++timeouts;
  }
  producer.join();
  EXPECT_EQ(timeouts, 0u);
}

TEST(Doorbell, AWatchedDescriptorWakesTheWaiterAndRingsStillDo) {
  Doorbell bell;
  const int fd = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  ASSERT_GE(fd, 0);
  bell.watch(fd);
  std::uint32_t token = bell.token();
  EXPECT_FALSE(bell.pending(token));
  EXPECT_GE(timed([&] { bell.wait(token, milliseconds(20)); }), milliseconds(20));  // nothing readable
  const std::uint64_t one = 1;
  ASSERT_EQ(::write(fd, &one, sizeof one), static_cast<ssize_t>(sizeof one));
  EXPECT_TRUE(bell.pending(token));  // readable, though nobody rang
  EXPECT_LT(timed([&] { bell.wait(token, seconds(10)); }), seconds(5));
  std::uint64_t drained = 0;
  ASSERT_EQ(::read(fd, &drained, sizeof drained), static_cast<ssize_t>(sizeof drained));
  EXPECT_FALSE(bell.pending(token));
  // While watching, a ring wakes through the bell's own eventfd instead of the futex.
  token = bell.token();
  std::thread ringer([&] {
    std::this_thread::sleep_for(milliseconds(20));
    bell.ring();
  });
  EXPECT_LT(timed([&] { bell.wait(token, seconds(20)); }), seconds(10));
  ringer.join();
  ::close(fd);
}

}  // namespace
}  // namespace telementor::core
