#pragma once
// The one histogram of durations and its summary (latency, delay, timing figures everywhere:
// the servo's timing, the link's delays and playout error, the benchmarks, the VE station's
// DDS latency).
//
// Log-linear buckets: exact below 128 ns, then 128 sub-buckets per power of two, so every
// quantile is within 1/128 (0.8 %) of the value; count, mean, min and max are exact.
//
// Real-time safety: the constructor allocates the buckets (~70 KB) once; add(), clear() and
// merge() are noexcept and allocation-free. quantile() and summary() are O(buckets) (~9k):
// for reports, not per sample. Not thread-safe: one owner thread; hand copies to others.

#include <cstddef>
#include <cstdint>
#include <vector>

#include "telementor/core/clock.hpp"

namespace telementor::core {

/// A distribution of durations for reports. All zero when count is 0.
struct DurationSummary {
  std::uint64_t count = 0;
  Nanos mean{0};  ///< exact
  Nanos min{0};   ///< exact
  Nanos p50{0};   ///< nearest-rank quantiles, within 1/128 of the value
  Nanos p99{0};
  Nanos p999{0};  ///< the 99.9th percentile
  Nanos max{0};   ///< exact
};

/// Histogram of signed durations (ns). |values| ≥ 2^40 ns (~18 min) share the last bucket.
class DurationHistogram {
 public:
  /// Allocates the buckets (setup time).
  DurationHistogram();
  /// Adds one value. O(1), noexcept, no allocation.
  void add(Nanos value) noexcept;
  /// Adds every value of `other` (e.g. to pool several sources). O(buckets), no allocation.
  void merge(const DurationHistogram& other) noexcept;
  void clear() noexcept;
  [[nodiscard]] std::uint64_t count() const noexcept { return count_; }
  /// Exact mean, rounded to the nearest ns (0 when empty).
  [[nodiscard]] Nanos mean() const noexcept;
  [[nodiscard]] Nanos min() const noexcept { return count_ ? Nanos{min_} : Nanos{0}; }
  [[nodiscard]] Nanos max() const noexcept { return count_ ? Nanos{max_} : Nanos{0}; }
  /// The nearest-rank q-quantile (0 ≤ q ≤ 1): the smallest value with at least ceil(q·n)
  /// values at or below it, to within one bucket, clamped to [min, max]; q ≤ 1/n gives
  /// the exact min and q = 1 the exact max; 0 when empty.
  [[nodiscard]] Nanos quantile(double q) const noexcept;
  /// count, mean, min, p50, p99, p99.9, max.
  [[nodiscard]] DurationSummary summary() const noexcept;

 private:
  static constexpr int kSubBits = 7;
  static constexpr std::size_t kSub = std::size_t{1} << kSubBits;
  static constexpr int kMaxExponent = 40 - kSubBits;  // values up to 2^40 ns
  static constexpr std::size_t kSideBuckets = kSub + (kMaxExponent + 1) * kSub;
  static std::size_t bucket_of(std::uint64_t magnitude) noexcept;
  static std::uint64_t bucket_mid(std::size_t bucket) noexcept;

  std::vector<std::uint64_t> negative_;  // sized once in the constructor
  std::vector<std::uint64_t> positive_;
  std::uint64_t count_ = 0;
  long double sum_ = 0;
  std::int64_t min_ = 0, max_ = 0;
};

}  // namespace telementor::core
