#include "telementor/error.hpp"
#include "telementor/link/link_stats.hpp"

#include <bit>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace telementor::link {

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

void DurationHistogram::add(core::Nanos value) noexcept {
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

void DurationHistogram::clear() noexcept {
  std::fill(negative_.begin(), negative_.end(), 0);
  std::fill(positive_.begin(), positive_.end(), 0);
  count_ = 0;
  sum_ = 0;
  min_ = max_ = 0;
}

core::Nanos DurationHistogram::mean() const noexcept {
  if (count_ == 0) return core::Nanos{0};
  return core::Nanos{static_cast<std::int64_t>(std::llround(static_cast<double>(sum_ / static_cast<long double>(count_))))};
}

core::Nanos DurationHistogram::quantile(double q) const noexcept {
  if (count_ == 0) return core::Nanos{0};
  q = std::clamp(q, 0.0, 1.0);
  // Nearest rank: the smallest value with at least ceil(q·n) values at or below it.
  const auto rank = std::max<std::uint64_t>(1, static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(count_))));
  if (rank >= count_) return core::Nanos{max_};
  if (rank == 1) return core::Nanos{min_};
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
  return core::Nanos{std::clamp(value, min_, max_)};
}

SlidingWindow::SlidingWindow(std::size_t capacity) : values_(capacity, 0), scratch_(capacity, 0) {
  if (capacity == 0) throw InvalidArgument("SlidingWindow capacity must be > 0");
}

void SlidingWindow::add(core::Nanos value) noexcept {
  values_[next_] = value.count();
  next_ = (next_ + 1) % values_.size();
  size_ = std::min(size_ + 1, values_.size());
}

void SlidingWindow::clear() noexcept { next_ = size_ = 0; }

core::Nanos SlidingWindow::quantile(double q) const noexcept {
  if (size_ == 0) return core::Nanos{0};
  q = std::clamp(q, 0.0, 1.0);
  // The window's live values are the first size_ entries until it wraps, then all of them.
  std::copy_n(values_.begin(), size_, scratch_.begin());
  const auto rank = std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(q * static_cast<double>(size_))));
  auto nth = scratch_.begin() + static_cast<std::ptrdiff_t>(rank - 1);
  std::nth_element(scratch_.begin(), nth, scratch_.begin() + static_cast<std::ptrdiff_t>(size_));
  return core::Nanos{*nth};
}

void InterarrivalJitter::add(core::Nanos send_time, core::Nanos arrival_time) noexcept {
  const std::int64_t transit = (arrival_time - send_time).count();
  if (have_previous_) {
    const double d = std::abs(static_cast<double>(transit - previous_transit_));
    jitter_ns_ += (d - jitter_ns_) / 16.0;
  }
  previous_transit_ = transit;
  have_previous_ = true;
}

DurationSummary summarize(const DurationHistogram& h) noexcept {
  DurationSummary s;
  s.count = h.count();
  s.mean = h.mean();
  s.p50 = h.quantile(0.5);
  s.p99 = h.quantile(0.99);
  s.max = h.max();
  s.min = h.min();
  return s;
}

}  // namespace telementor::link
