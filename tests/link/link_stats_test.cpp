// Link statistics: RFC 3550 jitter against a hand computation, histogram and window quantiles.
#include "telementor/link/link_stats.hpp"

#include <gtest/gtest.h>

#include <random>

namespace telementor::link {
namespace {

using std::chrono::microseconds;
using std::chrono::milliseconds;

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

TEST(DurationHistogram, ExactStatsAndQuantilesWithinBucketWidth) {
  DurationHistogram h;
  EXPECT_EQ(h.quantile(0.5), core::Nanos{0});
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<std::int64_t> dist(10'000'000, 90'000'000);  // 10..90 ms
  std::vector<std::int64_t> values;
  long double sum = 0;
  for (int i = 0; i < 20'000; ++i) {
    const std::int64_t v = dist(rng);
    values.push_back(v);
    sum += v;
    h.add(core::Nanos{v});
  }
  std::sort(values.begin(), values.end());
  EXPECT_EQ(h.count(), values.size());
  EXPECT_EQ(h.min(), core::Nanos{values.front()});
  EXPECT_EQ(h.max(), core::Nanos{values.back()});
  EXPECT_NEAR(static_cast<double>(h.mean().count()), static_cast<double>(sum / values.size()), 1.0);
  for (double q : {0.01, 0.5, 0.9, 0.99, 0.999}) {
    const auto exact = static_cast<double>(values[static_cast<std::size_t>(std::ceil(q * values.size())) - 1]);
    EXPECT_NEAR(static_cast<double>(h.quantile(q).count()), exact, exact / 128.0) << q;
  }
  EXPECT_EQ(h.quantile(1.0), h.max());
}

TEST(DurationHistogram, SmallAndNegativeValues) {
  DurationHistogram h;
  for (int v : {-300, -5, 0, 3, 100, 127}) h.add(core::Nanos{v});
  EXPECT_EQ(h.quantile(0.0), core::Nanos{-300});  // the exact min
  EXPECT_EQ(h.quantile(2.0 / 6.0), core::Nanos{-5});  // exact below 128 ns
  EXPECT_EQ(h.quantile(0.5), core::Nanos{0});
  EXPECT_EQ(h.quantile(4.0 / 6.0), core::Nanos{3});
  EXPECT_EQ(h.quantile(1.0), core::Nanos{127});
  EXPECT_EQ(h.mean(), core::Nanos{-13});  // -75 / 6 = -12.5, rounded to nearest (away from 0)
  h.clear();
  EXPECT_EQ(h.count(), 0U);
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
