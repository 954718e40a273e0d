#pragma once
// Link statistics that are exact, cheap and heap-free per sample: a sliding window with
// exact quantiles and the RFC 3550 interarrival jitter (the histogram of durations is
// core::DurationHistogram, telementor/core/histogram.hpp).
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

/// Whether the last kFrames playout frames were starved (concealed: no sample in time, or
/// released late: the thread that plays them out fell behind), as a share. What a flood or
/// a starved channel thread does to one site, measured where it shows: at its playout.
/// Per frame O(1) (a 64-bit shift register and a popcount).
class PlayoutStarvation {
 public:
  static constexpr int kFrames = 64;
  /// One released frame; `starved`: concealed, or released later than the allowed slack.
  void add(bool starved) noexcept {
    bits_ = (bits_ << 1) | (starved ? 1U : 0U);
    if (frames_ < kFrames) ++frames_;
  }
  /// Forgets the window (a new playout: what came before says nothing of it).
  void clear() noexcept { bits_ = 0, frames_ = 0; }
  /// Starved frames among the last min(frames, kFrames).
  [[nodiscard]] int starved() const noexcept;
  /// starved() over kFrames, 0..1 (a short window counts the frames not yet seen as fine:
  /// a fresh playout is not called starving on its first concealed frame).
  [[nodiscard]] double share() const noexcept { return static_cast<double>(starved()) / kFrames; }
  [[nodiscard]] int frames() const noexcept { return frames_; }

 private:
  std::uint64_t bits_ = 0;
  int frames_ = 0;
};

}  // namespace telementor::link
