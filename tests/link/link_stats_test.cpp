// Link statistics: RFC 3550 jitter against a hand computation, sliding-window quantiles.
#include "telementor/link/link_stats.hpp"

#include <gtest/gtest.h>


namespace telementor::link {
namespace {

using std::chrono::microseconds;
using std::chrono::milliseconds;

TEST(PlayoutStarvation, CountsTheLastSixtyFourFramesOnly) {
  PlayoutStarvation s;
  EXPECT_EQ(s.starved(), 0);
  EXPECT_DOUBLE_EQ(s.share(), 0.0);
  for (int i = 0; i < 10; ++i) s.add(true);
  EXPECT_EQ(s.starved(), 10);
  EXPECT_DOUBLE_EQ(s.share(), 10.0 / 64);  // frames not yet seen count as fine
  for (int i = 0; i < 54; ++i) s.add(false);
  EXPECT_EQ(s.starved(), 10);
  EXPECT_EQ(s.frames(), 64);
  for (int i = 0; i < 9; ++i) s.add(false);
  EXPECT_EQ(s.starved(), 1);  // the first nine have left the window
  s.add(false);
  EXPECT_EQ(s.starved(), 0);
  for (int i = 0; i < 200; ++i) s.add(i % 2 == 0);
  EXPECT_EQ(s.starved(), 32);
  s.clear();
  EXPECT_EQ(s.starved(), 0);
  EXPECT_EQ(s.frames(), 0);
}

TEST(InterarrivalJitter, MatchesHandComputation) {
  // Sent every 10 ms; transit times 20, 22, 21, 25, 25 ms (a constant clock offset of 1 s
  // between the two timestamps must cancel).
  InterarrivalJitter j;
  const core::Nanos offset = std::chrono::seconds(1);
  const int transit_ms[] = {20, 22, 21, 25, 25};
  for (int i = 0; i < 5; ++i) {
    const core::Nanos send = milliseconds(10 * i);
    j.add(send, send + milliseconds(transit_ms[i]) + offset);
  }
  // By hand: |D| = 2, 1, 4, 0 ms.
  // J1 = 0 + (2 - 0)/16 = 0.125; J2 = 0.125 + (1 - 0.125)/16 = 0.1796875;
  // J3 = 0.1796875 + (4 - 0.1796875)/16 = 0.418457031; J4 = J3 + (0 - J3)/16 = 0.392303467 (ms)
  EXPECT_NEAR(j.value_ns(), 0.392303467e6, 1.0);
  EXPECT_EQ(j.value(), core::Nanos{392303});
}

TEST(InterarrivalJitter, ConstantDelayHasNoJitter) {
  InterarrivalJitter j;
  for (int i = 0; i < 100; ++i) j.add(milliseconds(i), milliseconds(i) + milliseconds(50));
  EXPECT_EQ(j.value_ns(), 0.0);
}

TEST(SlidingWindow, ExactQuantileOfTheLastValues) {
  SlidingWindow w(100);
  for (int i = 1; i <= 1000; ++i) w.add(microseconds(i));
  EXPECT_EQ(w.size(), 100U);
  // Holds 901..1000 µs.
  EXPECT_EQ(w.quantile(0.0), microseconds(901));
  EXPECT_EQ(w.quantile(0.5), microseconds(950));
  EXPECT_EQ(w.quantile(0.99), microseconds(999));
  EXPECT_EQ(w.quantile(1.0), microseconds(1000));
  w.clear();
  EXPECT_EQ(w.quantile(0.5), core::Nanos{0});
}

}  // namespace
}  // namespace telementor::link
