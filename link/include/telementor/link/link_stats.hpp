#pragma once
// Link statistics that are exact, cheap and heap-free per sample: a log-linear histogram
// (quantiles within 0.8 % of the value), a sliding window with exact quantiles, and the
// RFC 3550 interarrival jitter.
//
// Real-time safety: every member except constructors is noexcept and allocation-free.
// Not thread-safe: one owner thread; publish copies (snapshots) to others.

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "telementor/core/clock.hpp"

namespace telementor::link {

/// Histogram of signed durations (ns) in log-linear buckets: exact below 128 ns, then 128
/// sub-buckets per power of two (relative bucket width ≤ 1/128). |values| ≥ 2^40 ns (~18 min)
/// share the last bucket. Mean, min and max are exact.
class DurationHistogram {
 public:
  DurationHistogram();
  /// Adds one value. O(1), noexcept, no allocation.
  void add(core::Nanos value) noexcept;
  void clear() noexcept;
  [[nodiscard]] std::uint64_t count() const noexcept { return count_; }
  /// Exact mean (0 when empty).
  [[nodiscard]] core::Nanos mean() const noexcept;
  [[nodiscard]] core::Nanos min() const noexcept { return count_ ? core::Nanos{min_} : core::Nanos{0}; }
  [[nodiscard]] core::Nanos max() const noexcept { return count_ ? core::Nanos{max_} : core::Nanos{0}; }
  /// The q-quantile (0 ≤ q ≤ 1) to within one bucket, clamped to [min, max]; 0 when empty.
  /// O(buckets) (~9k): for reports, not per sample.
  [[nodiscard]] core::Nanos quantile(double q) const noexcept;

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

/// The last `capacity` durations, with exact quantiles (nth_element on an owned scratch copy).
class SlidingWindow {
 public:
  explicit SlidingWindow(std::size_t capacity);
  void add(core::Nanos value) noexcept;
  void clear() noexcept;
  [[nodiscard]] std::size_t size() const noexcept { return size_; }
  [[nodiscard]] std::size_t capacity() const noexcept { return values_.size(); }
  /// The q-quantile of the window (nearest rank); 0 when empty. O(size), no allocation.
  [[nodiscard]] core::Nanos quantile(double q) const noexcept;

 private:
  std::vector<std::int64_t> values_;
  mutable std::vector<std::int64_t> scratch_;
  std::size_t next_ = 0, size_ = 0;
};

/// RFC 3550 §6.4.1 interarrival jitter: J += (|D(i-1,i)| - J) / 16, where D is the change
/// in transit time (arrival - send) between consecutive packets in arrival order. Send and
/// arrival times may be on different clocks: a constant offset cancels.
class InterarrivalJitter {
 public:
  /// Feeds one packet (sender's timestamp, local arrival time).
  void add(core::Nanos send_time, core::Nanos arrival_time) noexcept;
  void clear() noexcept { *this = InterarrivalJitter{}; }
  /// Current estimate, ns (fractional).
  [[nodiscard]] double value_ns() const noexcept { return jitter_ns_; }
  [[nodiscard]] core::Nanos value() const noexcept { return core::Nanos{static_cast<std::int64_t>(jitter_ns_ + 0.5)}; }

 private:
  bool have_previous_ = false;
  std::int64_t previous_transit_ = 0;
  double jitter_ns_ = 0.0;
};

/// Summary of a duration distribution for reports.
struct DurationSummary {
  std::uint64_t count = 0;
  core::Nanos mean{0}, p50{0}, p99{0}, max{0}, min{0};
};
[[nodiscard]] DurationSummary summarize(const DurationHistogram& h) noexcept;

}  // namespace telementor::link
