// Proves the servo tick allocates nothing: global operator new/delete are replaced in
// this test binary and counted while a window is open (Drake's LimitMalloc idea).
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "support/fake_link.hpp"
#include "support/allocation_counter.hpp"
#include "telementor/hrtc/hand.hpp"
#include "telementor/hrtc/servo.hpp"

using telementor::test::LimitMalloc;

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
  core::SimulatedClock clock;
  ServoTiming timing;  // a quarter MB: built before the window
  constexpr core::Nanos kPeriod = std::chrono::milliseconds(1);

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
      const core::Nanos wake = clock.now();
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
