// Proves the servo tick allocates nothing: global operator new/delete are replaced in
// this test binary and counted while a window is open (Drake's LimitMalloc idea).
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "fake_link.hpp"
#include "telementor/hrtc/hand.hpp"
#include "telementor/hrtc/servo.hpp"

namespace {
std::atomic<bool> g_counting{false};
std::atomic<std::uint64_t> g_allocations{0};
std::atomic<std::uint64_t> g_frees{0};

void* counted_alloc(std::size_t n) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void counted_free(void* p) noexcept {
  if (p != nullptr && g_counting.load(std::memory_order_relaxed)) g_frees.fetch_add(1, std::memory_order_relaxed);
  std::free(p);
}

// RAII window: counts allocations made while it is alive.
class LimitMalloc {
 public:
  LimitMalloc() {
    g_allocations = 0;
    g_frees = 0;
    g_counting = true;
  }
  ~LimitMalloc() { g_counting = false; }
  [[nodiscard]] std::uint64_t allocations() const { return g_allocations.load(); }
  [[nodiscard]] std::uint64_t frees() const { return g_frees.load(); }
};
}  // namespace

void* operator new(std::size_t n) { return counted_alloc(n); }
void* operator new[](std::size_t n) { return counted_alloc(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  try { return counted_alloc(n); } catch (...) { return nullptr; }
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  try { return counted_alloc(n); } catch (...) { return nullptr; }
}
void operator delete(void* p) noexcept { counted_free(p); }
void operator delete[](void* p) noexcept { counted_free(p); }
void operator delete(void* p, std::size_t) noexcept { counted_free(p); }
void operator delete[](void* p, std::size_t) noexcept { counted_free(p); }

using namespace telementor;
using namespace telementor::hrtc;

namespace {

TEST(ServoAlloc, TenThousandTicksAllocateNothing) {
  auto script = std::make_shared<StrokePath>(letters_script("HI"));
  fakes::SimSite mentor(script, {0.5, 0.004, 15.0});
  fakes::SimSite trainee(std::make_shared<RestPath>(), {0.02, 0.001, 15.0});
  fakes::connect(mentor.wire, trainee.wire);
  mentor.wire.jitter = trainee.wire.jitter = std::chrono::milliseconds(5);
  mentor.wire.loss = trainee.wire.loss = 0.02;
  SimulatedClock clock;
  ServoTiming timing;  // a quarter MB: built before the window
  constexpr Nanos kPeriod = std::chrono::milliseconds(1);

  // Warm up outside the window (first-tick paths, lazy statics in libraries).
  for (int i = 0; i < 10; ++i) {
    clock.advance(kPeriod);
    mentor.loop.tick(clock.now());
    trainee.loop.tick(clock.now());
  }
  std::uint64_t allocations = 0;
  {
    LimitMalloc guard;
    for (int i = 0; i < 10000; ++i) {
      clock.advance(kPeriod);
      const Nanos wake = clock.now();
      mentor.loop.tick(wake);
      trainee.loop.tick(wake);
      std::uint64_t missed = 0;
      timing.record(wake, wake, clock.now(), kPeriod);
      (void)next_deadline(wake, clock.now(), kPeriod, missed);
    }
    allocations = guard.allocations() + guard.frees();
  }
  EXPECT_EQ(allocations, 0u);
  EXPECT_EQ(mentor.loop.ticks(), 10010u);
  // The loop did real work in the window: the trainee was pulled along.
  EXPECT_GT(trainee.device.true_position_mm().norm(), 0.0);
  EXPECT_GT(trainee.device.counters().max_sent_n, 0.0);

  // The counter itself works (so a zero above means something).
  {
    LimitMalloc guard;
    auto* p = new int(3);
    delete p;
    EXPECT_EQ(guard.allocations(), 1u);
  }
}

}  // namespace
