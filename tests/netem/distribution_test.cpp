// netem's delay distributions on their own (distribution.hpp), against theory rather than
// through the emulator: the tables are the quantile functions they claim to be, tabledist()
// rounds as the kernel's integer arithmetic must, and seeded draws through it have the
// moments and quantiles of the model.
#include "telementor/netem/distribution.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

namespace tn = telementor::netem;

namespace {

constexpr double kScale = static_cast<double>(tn::kDistScale);

// Standard normal CDF and its inverse (bisection: exact enough, and obviously right).
double normal_cdf(double z) { return 0.5 * std::erfc(-z / std::sqrt(2.0)); }
double normal_quantile(double p) {
  double lo = -10.0, hi = 10.0;
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    (normal_cdf(mid) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

// Pareto(alpha = 3, x_m = 1) quantile, shifted by its mean 1.5 and scaled by 4/3 (iproute2's
// pareto.c), clamped as a 16-bit table entry.
double pareto_entry(double p) { return std::min(((std::pow(1.0 - p, -1.0 / 3.0)) - 1.5) * 4.0 / 3.0, 32767.0 / kScale); }

struct Sample {
  std::vector<double> values;  // sorted
  double mean = 0.0, sd = 0.0;
  [[nodiscard]] double quantile(double p) const {
    return values[std::min(values.size() - 1, static_cast<std::size_t>(p * static_cast<double>(values.size())))];
  }
};

// n delays through tabledist() with uniform 32-bit draws from a seeded generator.
Sample draw(std::int64_t mu, std::int64_t sigma, std::span<const std::int16_t> table, std::size_t n, std::uint64_t seed) {
  std::mt19937 rng(static_cast<std::mt19937::result_type>(seed));
  Sample s;
  s.values.reserve(n);
  double sum = 0.0, sum2 = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const auto v = static_cast<double>(tn::tabledist(mu, sigma, static_cast<std::uint32_t>(rng()), table));
    s.values.push_back(v);
    sum += v;
    sum2 += v * v;
  }
  std::sort(s.values.begin(), s.values.end());
  s.mean = sum / static_cast<double>(n);
  s.sd = std::sqrt(std::max(0.0, sum2 / static_cast<double>(n) - s.mean * s.mean));
  return s;
}

TEST(Distribution, NormalTableIsTheNormalQuantileFunction) {
  // Entry j is the standard normal quantile at (4j + 0.5) / 16384 (iproute2 normal.c),
  // to within the generator's 5e-5 sweep step and the table's 1/8192 rounding, clamped to
  // the 16-bit range (±4 sigma) in the far tails.
  const auto t = tn::distribution_table(tn::Distribution::normal);
  ASSERT_EQ(t.size(), tn::kDistTableSize);
  double worst = 0.0;
  for (std::size_t j = 0; j < t.size(); ++j) {
    const double want = std::clamp(normal_quantile((4.0 * static_cast<double>(j) + 0.5) / 16384.0), -32768.0 / kScale,
                                   32767.0 / kScale);
    worst = std::max(worst, std::abs(t[j] / kScale - want));
  }
  EXPECT_LT(worst, 5e-5 + 1.0 / kScale);
}

TEST(Distribution, ParetoTableIsTheShiftedParetoQuantileFunction) {
  const auto t = tn::distribution_table(tn::Distribution::pareto);
  ASSERT_EQ(t.size(), tn::kDistTableSize);
  for (std::size_t j = 0; j < t.size(); ++j) {
    const double want = pareto_entry(static_cast<double>(j) / 4096.0);
    EXPECT_NEAR(t[j] / kScale, want, 0.5 / kScale + 1e-12) << "entry " << j;
  }
  EXPECT_EQ(t.back(), 32767);  // the clamp: x = 4.5 at most
}

TEST(Distribution, ParetoNormalTableIsTheQuantileWiseBlend) {
  // One uniform feeds both (iproute2 paretonormal.c): entry j = (normal_j + 3 pareto_j) / 4
  // of the same quantile, the normal one before its 16-bit clamp.
  const auto p = tn::distribution_table(tn::Distribution::pareto);
  const auto pn = tn::distribution_table(tn::Distribution::paretonormal);
  ASSERT_EQ(pn.size(), tn::kDistTableSize);
  for (std::size_t j = 0; j < pn.size(); ++j) {
    const double normal = std::rint(normal_quantile((4.0 * static_cast<double>(j) + 0.5) / 16384.0) * kScale);
    EXPECT_NEAR(pn[j], (normal + 3.0 * p[j]) / 4.0, 1.5) << "entry " << j;
  }
  // Between its parents, not a mixture of them.
  const auto pm = tn::distribution_moments(tn::Distribution::paretonormal);
  EXPECT_GT(pm.stddev, tn::distribution_moments(tn::Distribution::pareto).stddev);
  EXPECT_LT(pm.stddev, tn::distribution_moments(tn::Distribution::normal).stddev);
}

TEST(Distribution, TabledistRoundsTheProductToTheNearestNanosecond) {
  // The kernel splits sigma to keep the product in range; the result must still be
  // mu + round(sigma · t / 8192), halves away from zero.
  const auto t = tn::distribution_table(tn::Distribution::normal);
  std::mt19937_64 rng(3);
  std::uniform_int_distribution<std::int64_t> sigma_of(1, 2'000'000'000);
  for (int i = 0; i < 20'000; ++i) {
    const std::int64_t mu = 50'000'000, sigma = sigma_of(rng);
    const auto rnd = static_cast<std::uint32_t>(rng());
    const std::int64_t entry = t[rnd % t.size()];
    const long double exact = static_cast<long double>(sigma) * static_cast<long double>(entry) / kScale;
    const auto want = mu + static_cast<std::int64_t>(std::llround(exact));
    ASSERT_EQ(tn::tabledist(mu, sigma, rnd, t), want) << "sigma " << sigma << " entry " << entry;
  }
  EXPECT_EQ(tn::tabledist(123, 0, 0xdeadbeef, t), 123);  // no jitter: the delay itself
}

TEST(Distribution, UniformIsEveryValueOfItsIntervalOnce) {
  // No table: (rnd mod 2 sigma) + mu - sigma, so 2 sigma consecutive draws cover [mu - sigma,
  // mu + sigma) exactly once.
  std::vector<int> hits(10, 0);
  for (std::uint32_t rnd = 0; rnd < 10; ++rnd) ++hits[static_cast<std::size_t>(tn::tabledist(100, 5, rnd, {}) - 95)];
  EXPECT_EQ(hits, std::vector<int>(10, 1));
  const Sample s = draw(100'000'000, 20'000'000, {}, 400'000, 1);
  EXPECT_GE(s.values.front(), 80'000'000.0);
  EXPECT_LT(s.values.back(), 120'000'000.0);
  EXPECT_NEAR(s.mean, 100e6, 0.005 * 20e6);
  EXPECT_NEAR(s.sd, 20e6 / std::sqrt(3.0), 0.005 * 20e6);
  for (double p : {0.1, 0.25, 0.5, 0.75, 0.9}) EXPECT_NEAR(s.quantile(p), 80e6 + p * 40e6, 0.005 * 40e6) << p;
}

TEST(Distribution, NormalDrawsHaveTheNormalMomentsAndQuantiles) {
  const Sample s = draw(100'000'000, 20'000'000, tn::distribution_table(tn::Distribution::normal), 400'000, 2);
  EXPECT_NEAR(s.mean, 100e6, 0.01 * 20e6);
  EXPECT_NEAR(s.sd, 20e6, 0.01 * 20e6);
  for (double p : {0.01, 0.1, 0.5, 0.9, 0.99}) {
    EXPECT_NEAR(s.quantile(p), 100e6 + 20e6 * normal_quantile(p), 0.02 * 20e6) << p;
  }
  // Nothing beyond the table's ±4 sigma.
  EXPECT_GE(s.values.front(), 100e6 - 4.0 * 20e6 - 1);
  EXPECT_LE(s.values.back(), 100e6 + 4.0 * 20e6 + 1);
}

TEST(Distribution, ParetoDrawsHaveTheTruncatedParetoMomentsAndQuantiles) {
  // X ~ Pareto(3, 1) truncated at c = 4.5 (the clamp): E[min(X,c)] = 1.5 - 1/(2c²),
  // E[min(X,c)²] = 3 - 2/c; the table holds (X - 1.5)·4/3.
  const double c = 4.5;
  const double m1 = 1.5 - 1.0 / (2 * c * c), m2 = 3.0 - 2.0 / c;
  const double mean = (m1 - 1.5) * 4.0 / 3.0, sd = std::sqrt(m2 - m1 * m1) * 4.0 / 3.0;
  const Sample s = draw(100'000'000, 20'000'000, tn::distribution_table(tn::Distribution::pareto), 400'000, 3);
  EXPECT_NEAR(s.mean, 100e6 + 20e6 * mean, 0.01 * 20e6);
  EXPECT_NEAR(s.sd, 20e6 * sd, 0.02 * 20e6);
  for (double p : {0.1, 0.5, 0.9, 0.99}) EXPECT_NEAR(s.quantile(p), 100e6 + 20e6 * pareto_entry(p), 0.02 * 20e6) << p;
  // Heavy right tail, short left one: the delay never drops below mu - sigma·(1.5 - 1)·4/3.
  EXPECT_GE(s.values.front(), 100e6 - 20e6 * (2.0 / 3.0) - 1);
}

TEST(Distribution, MomentsReportedMatchTheDraws) {
  // distribution_moments() (used to calibrate and document profiles) agrees with draws.
  for (auto d : {tn::Distribution::uniform, tn::Distribution::normal, tn::Distribution::pareto,
                 tn::Distribution::paretonormal}) {
    const tn::DistributionMoments m = tn::distribution_moments(d);
    const Sample s = draw(0, 1'000'000, tn::distribution_table(d), 200'000, 4 + static_cast<std::uint64_t>(d));
    EXPECT_NEAR(s.mean / 1e6, m.mean, 0.01) << static_cast<int>(d);
    EXPECT_NEAR(s.sd / 1e6, m.stddev, 0.01) << static_cast<int>(d);
  }
}

}  // namespace
