#pragma once
// The clock seam: everything that needs "now" takes a Clock&, so tests can run in
// simulated time and the emulator, the jitter buffer and clock sync stay deterministic.

#include <atomic>
#include <chrono>
#include <cstdint>

namespace telementor::core {

/// Nanoseconds on some monotonic time line; which one is the Clock's business.
using Nanos = std::chrono::nanoseconds;

/// A monotonic clock. Real-time safe: now() never allocates, locks or blocks.
class Clock {
 public:
  virtual ~Clock() = default;
  /// Current time on this clock's monotonic time line, ns.
  [[nodiscard]] virtual Nanos now() const noexcept = 0;
};

/// CLOCK_MONOTONIC (std::chrono::steady_clock on Linux), optionally shifted by a
/// constant offset so two processes on one host can pretend to have unrelated clocks.
class SteadyClock final : public Clock {
 public:
  explicit SteadyClock(Nanos offset = Nanos{0}) noexcept : offset_ns_(offset.count()) {}
  [[nodiscard]] Nanos now() const noexcept override {
    return std::chrono::duration_cast<Nanos>(std::chrono::steady_clock::now().time_since_epoch()) +
           Nanos{offset_ns_.load(std::memory_order_relaxed)};
  }
  /// Steps the clock (fault injection: "the peer's clock stepped by 1 s").
  void step(Nanos by) noexcept { offset_ns_.fetch_add(by.count(), std::memory_order_relaxed); }

 private:
  std::atomic<std::int64_t> offset_ns_;
};

/// Simulated time: only moves when told to. Thread-safe (atomic), real-time safe.
class SimulatedClock final : public Clock {
 public:
  explicit SimulatedClock(Nanos start = Nanos{0}) noexcept : now_ns_(start.count()) {}
  [[nodiscard]] Nanos now() const noexcept override { return Nanos{now_ns_.load(std::memory_order_acquire)}; }
  /// Moves time forward by dt (dt >= 0).
  void advance(Nanos dt) noexcept { now_ns_.fetch_add(dt.count(), std::memory_order_acq_rel); }
  /// Sets the time; callers keep it monotonic.
  void set(Nanos t) noexcept { now_ns_.store(t.count(), std::memory_order_release); }

 private:
  std::atomic<std::int64_t> now_ns_;
};

/// A view of another clock shifted by a constant offset (a remote site's clock in tests).
class OffsetClock final : public Clock {
 public:
  OffsetClock(const Clock& base, Nanos offset) noexcept : base_(base), offset_(offset) {}
  [[nodiscard]] Nanos now() const noexcept override { return base_.now() + offset_; }

 private:
  const Clock& base_;
  Nanos offset_;
};

/// Seconds as double from a duration (for filters, which take dt in s).
[[nodiscard]] constexpr double to_seconds(Nanos d) noexcept { return static_cast<double>(d.count()) * 1e-9; }
/// Milliseconds and microseconds as double (for reports).
[[nodiscard]] constexpr double to_ms(Nanos d) noexcept { return static_cast<double>(d.count()) * 1e-6; }
[[nodiscard]] constexpr double to_us(Nanos d) noexcept { return static_cast<double>(d.count()) * 1e-3; }
/// Duration from seconds (rounded to the nearest ns).
[[nodiscard]] constexpr Nanos from_seconds(double s) noexcept {
  return Nanos{static_cast<std::int64_t>(s * 1e9 + (s >= 0 ? 0.5 : -0.5))};
}

}  // namespace telementor::core
