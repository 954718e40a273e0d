#include "telementor/core/histogram.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>

namespace telementor::core {

DurationHistogram::DurationHistogram() : negative_(kSideBuckets, 0), positive_(kSideBuckets, 0) {}

std::size_t DurationHistogram::bucket_of(std::uint64_t m) noexcept {
  if (m < kSub) return static_cast<std::size_t>(m);
  const int exponent = std::bit_width(m) - 1 - kSubBits;  // m >> exponent is in [kSub, 2 kSub)
  if (exponent > kMaxExponent) return kSideBuckets - 1;
  const std::uint64_t mantissa = (m >> exponent) - kSub;
  return kSub + static_cast<std::size_t>(exponent) * kSub + static_cast<std::size_t>(mantissa);
}

std::uint64_t DurationHistogram::bucket_mid(std::size_t b) noexcept {
  if (b < kSub) return b;
  const std::size_t exponent = (b - kSub) / kSub;
  const std::uint64_t mantissa = (b - kSub) % kSub + kSub;
  const std::uint64_t low = mantissa << exponent;
  return low + ((std::uint64_t{1} << exponent) >> 1);
}

void DurationHistogram::add(Nanos value) noexcept {
  const std::int64_t v = value.count();
  if (v < 0) {
    const std::uint64_t m = v == std::numeric_limits<std::int64_t>::min() ? std::uint64_t{1} << 63
                                                                          : static_cast<std::uint64_t>(-v);
    ++negative_[bucket_of(m)];
  } else {
    ++positive_[bucket_of(static_cast<std::uint64_t>(v))];
  }
  if (count_ == 0) {
    min_ = max_ = v;
  } else {
    min_ = std::min(min_, v);
    max_ = std::max(max_, v);
  }
  ++count_;
  sum_ += static_cast<long double>(v);
}

void DurationHistogram::merge(const DurationHistogram& other) noexcept {
  if (other.count_ == 0) return;
  for (std::size_t i = 0; i < kSideBuckets; ++i) {
    negative_[i] += other.negative_[i];
    positive_[i] += other.positive_[i];
  }
  min_ = count_ == 0 ? other.min_ : std::min(min_, other.min_);
  max_ = count_ == 0 ? other.max_ : std::max(max_, other.max_);
  count_ += other.count_;
  sum_ += other.sum_;
}

void DurationHistogram::clear() noexcept {
  std::fill(negative_.begin(), negative_.end(), 0);
  std::fill(positive_.begin(), positive_.end(), 0);
  count_ = 0;
  sum_ = 0;
  min_ = max_ = 0;
}

Nanos DurationHistogram::mean() const noexcept {
  if (count_ == 0) return Nanos{0};
  return Nanos{static_cast<std::int64_t>(std::llround(static_cast<double>(sum_ / static_cast<long double>(count_))))};
}

Nanos DurationHistogram::quantile(double q) const noexcept {
  if (count_ == 0) return Nanos{0};
  q = std::clamp(q, 0.0, 1.0);
  // Nearest rank: the smallest value with at least ceil(q·n) values at or below it.
  const auto rank = std::max<std::uint64_t>(1, static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(count_))));
  if (rank >= count_) return Nanos{max_};
  if (rank == 1) return Nanos{min_};
  std::uint64_t seen = 0;
  std::int64_t value = max_;
  bool found = false;
  for (std::size_t i = kSideBuckets; i-- > 0 && !found;) {
    seen += negative_[i];
    if (seen >= rank) {
      value = -static_cast<std::int64_t>(bucket_mid(i));
      found = true;
    }
  }
  for (std::size_t i = 0; i < kSideBuckets && !found; ++i) {
    seen += positive_[i];
    if (seen >= rank) {
      value = static_cast<std::int64_t>(bucket_mid(i));
      found = true;
    }
  }
  return Nanos{std::clamp(value, min_, max_)};
}

DurationSummary DurationHistogram::summary() const noexcept {
  DurationSummary s;
  s.count = count_;
  s.mean = mean();
  s.min = min();
  s.p50 = quantile(0.5);
  s.p99 = quantile(0.99);
  s.p999 = quantile(0.999);
  s.max = max();
  return s;
}

}  // namespace telementor::core
