#include "telementor/netem/distribution.hpp"

#include <array>
#include <cmath>
#include <limits>

namespace telementor::netem {

namespace {

using Table = std::array<std::int16_t, kDistTableSize>;

std::int16_t clamp16(double v) {
  if (v < std::numeric_limits<std::int16_t>::min()) return std::numeric_limits<std::int16_t>::min();
  if (v > std::numeric_limits<std::int16_t>::max()) return std::numeric_limits<std::int16_t>::max();
  return static_cast<std::int16_t>(v);
}

// iproute2 normal.c: sweep x and remember, for every 1/16384 step of the CDF, the last x
// that rounds to it; then keep every 4th step. Kept as a sweep (not an inverse CDF) so the
// table is the one tc loads, including its half-step offset.
std::array<double, 16385> normal_quantiles() {
  std::array<double, 16385> q{};
  constexpr int kSteps = 16384;
  for (double x = -10.0; x < 10.05; x += .00005) {
    const double cdf = .5 + .5 * std::erf(x / std::sqrt(2.0));
    const auto i = static_cast<long>(std::rint(kSteps * cdf));
    q[static_cast<std::size_t>(i)] = x;
  }
  return q;
}

int pareto_value(int j) {
  // iproute2 pareto.c / paretonormal.c paretovalue(): alpha = 3, shifted to mean 0 and scaled by 4/3.
  const double u = static_cast<double>(65536 - 16 * j) / 65536.0;
  double v = 1.0 / std::pow(u, 1.0 / 3.0);
  v -= 1.5;
  v *= (4.0 / 3.0) * static_cast<double>(kDistScale);
  if (v > 32767) v = 32767;
  return static_cast<int>(std::rint(v));
}

Table make_normal() {
  const auto q = normal_quantiles();
  Table t{};
  for (std::size_t j = 0; j < kDistTableSize; ++j) t[j] = clamp16(std::rint(q[4 * j] * kDistScale));
  return t;
}

Table make_pareto() {
  Table t{};
  for (std::size_t j = 0; j < kDistTableSize; ++j) t[j] = clamp16(pareto_value(static_cast<int>(j)));
  return t;
}

Table make_paretonormal() {
  const auto q = normal_quantiles();
  Table t{};
  for (std::size_t j = 0; j < kDistTableSize; ++j) {
    const int normal = static_cast<int>(std::rint(q[4 * j] * kDistScale));
    const int pareto = pareto_value(static_cast<int>(j));
    t[j] = clamp16((normal + 3 * pareto) / 4);  // integer division, as paretonormal.c
  }
  return t;
}

}  // namespace

std::span<const std::int16_t> distribution_table(Distribution d) {
  switch (d) {
    case Distribution::uniform:
    case Distribution::file: return {};
    case Distribution::normal: {
      static const Table t = make_normal();
      return t;
    }
    case Distribution::pareto: {
      static const Table t = make_pareto();
      return t;
    }
    case Distribution::paretonormal: {
      static const Table t = make_paretonormal();
      return t;
    }
  }
  return {};
}

std::int64_t tabledist(std::int64_t mu, std::int64_t sigma, std::uint32_t rnd,
                       std::span<const std::int16_t> table) noexcept {
  if (sigma == 0) return mu;
  if (table.empty()) return static_cast<std::int64_t>(rnd % (2 * static_cast<std::uint64_t>(sigma))) + mu - sigma;
  const std::int64_t t = table[rnd % table.size()];
  // Split sigma so the product stays in range, rounding half away from zero (kernel code).
  std::int64_t x = (sigma % kDistScale) * t;
  if (x >= 0) x += kDistScale / 2;
  else x -= kDistScale / 2;
  return x / kDistScale + (sigma / kDistScale) * t + mu;
}

std::span<const std::int16_t> distribution_table(const NetemConfig& config) {
  if (config.distribution == Distribution::file && config.distribution_file) return config.distribution_file->table;
  return distribution_table(config.distribution);
}

DistributionMoments distribution_moments(Distribution d) { return distribution_moments(distribution_table(d)); }

DistributionMoments distribution_moments(std::span<const std::int16_t> table) {
  if (table.empty()) return {0.0, 1.0 / std::sqrt(3.0)};
  double sum = 0.0, sum2 = 0.0;
  for (std::int16_t v : table) {
    const double x = static_cast<double>(v) / kDistScale;
    sum += x;
    sum2 += x * x;
  }
  const double n = static_cast<double>(table.size());
  const double mean = sum / n;
  return {mean, std::sqrt(std::max(0.0, sum2 / n - mean * mean))};
}

}  // namespace telementor::netem
