// core::DurationHistogram: exact count/mean/min/max, nearest-rank quantiles within one
// bucket (1/128 of the value), negative values, merge, and the summary every report uses.
#include "telementor/core/histogram.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

namespace telementor::core {
namespace {

using std::chrono::microseconds;

// The exact nearest-rank quantile of sorted values.
std::int64_t nearest_rank(const std::vector<std::int64_t>& sorted, double q) {
  const auto rank = std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(q * static_cast<double>(sorted.size()))));
  return sorted[rank - 1];
}

TEST(DurationHistogram, ExactStatsAndQuantilesWithinBucketWidth) {
  DurationHistogram h;
  EXPECT_EQ(h.quantile(0.5), Nanos{0});
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<std::int64_t> dist(10'000'000, 90'000'000);  // 10..90 ms
  std::vector<std::int64_t> values;
  long double sum = 0;
  for (int i = 0; i < 20'000; ++i) {
    const std::int64_t v = dist(rng);
    values.push_back(v);
    sum += v;
    h.add(Nanos{v});
  }
  std::sort(values.begin(), values.end());
  EXPECT_EQ(h.count(), values.size());
  EXPECT_EQ(h.min(), Nanos{values.front()});
  EXPECT_EQ(h.max(), Nanos{values.back()});
  EXPECT_NEAR(static_cast<double>(h.mean().count()), static_cast<double>(sum / values.size()), 1.0);
  for (double q : {0.01, 0.5, 0.9, 0.99, 0.999}) {
    const auto exact = static_cast<double>(nearest_rank(values, q));
    EXPECT_NEAR(static_cast<double>(h.quantile(q).count()), exact, exact / 128.0) << q;
  }
  EXPECT_EQ(h.quantile(1.0), h.max());
}

TEST(DurationHistogram, SmallAndNegativeValues) {
  DurationHistogram h;
  for (int v : {-300, -5, 0, 3, 100, 127}) h.add(Nanos{v});
  EXPECT_EQ(h.quantile(0.0), Nanos{-300});  // the exact min
  EXPECT_EQ(h.quantile(2.0 / 6.0), Nanos{-5});  // exact below 128 ns
  EXPECT_EQ(h.quantile(0.5), Nanos{0});
  EXPECT_EQ(h.quantile(4.0 / 6.0), Nanos{3});
  EXPECT_EQ(h.quantile(1.0), Nanos{127});
  EXPECT_EQ(h.mean(), Nanos{-13});  // -75 / 6 = -12.5, rounded to nearest (away from 0)
  h.clear();
  EXPECT_EQ(h.count(), 0U);
  EXPECT_EQ(h.min(), Nanos{0});
  EXPECT_EQ(h.max(), Nanos{0});
}

TEST(DurationHistogram, SummaryOfAKnownDistribution) {
  // 1..1000 µs: nearest-rank p50 = 500, p99 = 990, p99.9 = 999 µs.
  DurationHistogram h;
  for (int us = 1000; us >= 1; --us) h.add(microseconds(us));
  const DurationSummary s = h.summary();
  EXPECT_EQ(s.count, 1000u);
  EXPECT_EQ(s.min, microseconds(1));
  EXPECT_EQ(s.max, microseconds(1000));
  EXPECT_EQ(s.mean, Nanos{500'500});
  EXPECT_NEAR(to_us(s.p50), 500.0, 500.0 / 128);
  EXPECT_NEAR(to_us(s.p99), 990.0, 990.0 / 128);
  EXPECT_NEAR(to_us(s.p999), 999.0, 999.0 / 128);
  EXPECT_LE(s.p50, s.p99);
  EXPECT_LE(s.p99, s.p999);
  EXPECT_LE(s.p999, s.max);
  // Beyond the last bucket (2^40 ns): shares it, the max stays exact.
  h.add(std::chrono::hours(1));
  EXPECT_EQ(h.quantile(1.0), std::chrono::hours(1));
  EXPECT_EQ(DurationHistogram{}.summary().count, 0u);
  EXPECT_EQ(DurationHistogram{}.summary().p999, Nanos{0});
}

TEST(DurationHistogram, MergeEqualsAddingEverythingToOne) {
  std::mt19937_64 rng(11);
  std::normal_distribution<double> dist(2e6, 1e6);  // ~2 ms, some negative
  DurationHistogram a, b, all;
  for (int i = 0; i < 5000; ++i) {
    const Nanos v{static_cast<std::int64_t>(dist(rng))};
    (i % 3 == 0 ? a : b).add(v);
    all.add(v);
  }
  DurationHistogram pooled;
  pooled.merge(a);
  pooled.merge(b);
  pooled.merge(DurationHistogram{});  // an empty one changes nothing
  EXPECT_EQ(pooled.count(), all.count());
  EXPECT_EQ(pooled.min(), all.min());
  EXPECT_EQ(pooled.max(), all.max());
  EXPECT_EQ(pooled.mean(), all.mean());
  for (double q : {0.0, 0.1, 0.5, 0.99, 0.999, 1.0}) EXPECT_EQ(pooled.quantile(q), all.quantile(q)) << q;
}

}  // namespace
}  // namespace telementor::core
