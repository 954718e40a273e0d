#pragma once
// Velocity from position samples by finite differences and least-squares line fits
// (§3.3.4, Appendix A):
//   - first-order difference (y_k − y_{k−1}) / T;
//   - least-squares slope over a window of M samples, Eq. A.9 for a uniform interval T, and the
//     general fit for arbitrary sample times (received packets arrive irregularly);
//   - Janabi-Sharifi's adaptive window (Eq. 3.27–3.28): the largest window, between a minimum
//     and a maximum, over which a straight line explains every sample to within the noise bound d.
//
// Free functions work on spans (offline tools). The streaming classes keep their history in
// fixed-capacity std::array rings: push() and the estimates are noexcept and never allocate, so
// they are safe in the 1 kHz servo tick. Positions in mm, times in s, velocities in mm/s.

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <span>

#include "telementor/predictor/motion_state.hpp"

namespace telementor::predictor {

/// (y_k − y_{k−1}) / dt_s. dt_s must be > 0 (the caller's invariant; not checked).
[[nodiscard]] constexpr double first_order_difference(double y_k, double y_k_minus_1, double dt_s) noexcept {
  return (y_k - y_k_minus_1) / dt_s;
}

/// Eq. A.9: least-squares slope of the M = newest_first.size() samples y_k, y_{k−1}, …, y_{k−M+1}
/// taken every T_s seconds. 0 if M < 2.
[[nodiscard]] double ls_velocity_uniform(std::span<const double> newest_first, double T_s) noexcept;

/// General least-squares slope of (t_s[i], y[i]) (any order, any spacing; sizes must match).
/// 0 if fewer than 2 samples or all times are equal.
[[nodiscard]] double ls_velocity(std::span<const double> t_s, std::span<const double> y) noexcept;

namespace detail {
/// Eq. A.9 over m samples, y(i) the i-th newest (double or Vec3): Σ 12((m−1)/2 − i)·y_i / (T m(m−1)(m+1)).
template <class Value, class Sample>
[[nodiscard]] Value eq_a9_slope(std::size_t m, double T_s, const Sample& y) noexcept {
  Value sum = y(0) * 0.0;
  if (m < 2) return sum;
  const double md = static_cast<double>(m);
  for (std::size_t i = 0; i < m; ++i) sum += ((md - 1.0) / 2.0 - static_cast<double>(i)) * y(i);
  return sum * (12.0 / (T_s * md * (md - 1.0) * (md + 1.0)));
}

/// General least-squares slope of m samples (time(i), y(i)); times are taken relative to time(0)
/// and centred, which keeps the sums well conditioned for large absolute times. 0 if degenerate.
template <class Value, class Time, class Sample>
[[nodiscard]] Value centred_ls_slope(std::size_t m, const Time& time, const Sample& y) noexcept {
  Value zero = y(0) * 0.0;
  if (m < 2) return zero;
  const double t0 = time(0);
  double mean_t = 0.0;
  Value mean_y = zero;
  for (std::size_t i = 0; i < m; ++i) {
    mean_t += time(i) - t0;
    mean_y += y(i);
  }
  mean_t /= static_cast<double>(m);
  mean_y = mean_y / static_cast<double>(m);
  double stt = 0.0;
  Value sty = zero;
  for (std::size_t i = 0; i < m; ++i) {
    const double dt = time(i) - t0 - mean_t;
    stt += dt * dt;
    sty += dt * (y(i) - mean_y);
  }
  return stt > 0.0 ? Value(sty / stt) : zero;
}
}  // namespace detail

/// Fixed-capacity ring of the newest N values; index 0 is the newest. noexcept, no allocation.
template <class T, std::size_t N>
class RingBuffer {
  static_assert(N > 0);

 public:
  void push(const T& value) noexcept {
    head_ = (head_ + 1) % N;
    data_[head_] = value;
    if (size_ < N) ++size_;
  }
  void clear() noexcept { size_ = 0; }
  [[nodiscard]] std::size_t size() const noexcept { return size_; }
  [[nodiscard]] bool empty() const noexcept { return size_ == 0; }
  static constexpr std::size_t capacity() noexcept { return N; }
  /// i-th newest (0 = newest); i < size() is the caller's invariant.
  [[nodiscard]] const T& operator[](std::size_t i) const noexcept { return data_[(head_ + N - i) % N]; }

 private:
  std::array<T, N> data_{};
  std::size_t head_ = N - 1;
  std::size_t size_ = 0;
};

/// One timestamped 3-D position.
struct TimedPosition {
  double t_s = 0.0;
  Vec3 position_mm = Vec3::Zero();
};

/// Least-squares velocity of the newest `window` of the given timestamped samples (general form,
/// any spacing), per axis. Used where samples arrive irregularly (received packets).
/// Returns zero with fewer than 2 samples. noexcept, no allocation.
template <std::size_t N>
[[nodiscard]] Vec3 ls_velocity(const RingBuffer<TimedPosition, N>& history, std::size_t window) noexcept {
  const std::size_t m = window < history.size() ? window : history.size();
  if (m < 2) return Vec3::Zero();
  return detail::centred_ls_slope<Vec3>(
      m, [&history](std::size_t i) { return history[i].t_s; },
      [&history](std::size_t i) { return history[i].position_mm; });
}

/// Streaming least-squares velocity for samples at a fixed interval T (Eq. A.9), per axis,
/// over the newest min(window, samples seen) samples.
template <std::size_t Capacity>
class UniformLsVelocity {
  static_assert(Capacity >= 2);

 public:
  /// window is clamped to [2, Capacity]; T_s > 0 is the caller's invariant.
  UniformLsVelocity(double T_s, std::size_t window) noexcept
      : T_s_(T_s), window_(window < 2 ? 2 : (window > Capacity ? Capacity : window)) {}

  void push(const Vec3& position_mm) noexcept { history_.push(position_mm); }
  void reset() noexcept { history_.clear(); }
  [[nodiscard]] std::size_t window() const noexcept { return window_; }

  /// Eq. A.9 over the newest min(window, seen) samples; zero before two samples.
  [[nodiscard]] Vec3 velocity_mm_s() const noexcept {
    if (history_.empty()) return Vec3::Zero();
    const std::size_t m = window_ < history_.size() ? window_ : history_.size();
    return detail::eq_a9_slope<Vec3>(m, T_s_, [this](std::size_t i) { return history_[i]; });
  }

 private:
  double T_s_;
  std::size_t window_;
  RingBuffer<Vec3, Capacity> history_;
};

/// Streaming least-squares velocity for timestamped, irregular samples, per axis.
template <std::size_t Capacity>
class LsVelocity {
  static_assert(Capacity >= 2);

 public:
  /// window is clamped to [2, Capacity].
  explicit LsVelocity(std::size_t window) noexcept
      : window_(window < 2 ? 2 : (window > Capacity ? Capacity : window)) {}

  /// Samples must come in increasing t_s; an older or equal one is ignored (returns false).
  bool push(double t_s, const Vec3& position_mm) noexcept {
    if (!history_.empty() && !(t_s > history_[0].t_s)) return false;
    history_.push({t_s, position_mm});
    return true;
  }
  void reset() noexcept { history_.clear(); }
  [[nodiscard]] std::size_t window() const noexcept { return window_; }
  [[nodiscard]] const RingBuffer<TimedPosition, Capacity>& history() const noexcept { return history_; }

  [[nodiscard]] Vec3 velocity_mm_s() const noexcept { return ls_velocity(history_, window_); }

 private:
  std::size_t window_;
  RingBuffer<TimedPosition, Capacity> history_;
};

/// Which line a FOAW window is tested against and reports (Janabi-Sharifi, Hayward & Chen 2000).
enum class WindowFit : std::uint8_t {
  end_fit,   ///< the line through the window's two end samples (Eq. 3.27); its slope is the estimate
  best_fit,  ///< the least-squares slope of the window (Eq. 3.28), anchored at the newest sample
};

/// Parameters of the first-order adaptive window (FOAW, Eq. 3.27–3.28).
struct AdaptiveWindowConfig {
  double T_s = 0.001;  ///< sampling interval, s (> 0)
  /// d of Eq. 3.27, mm: the peak-to-peak bound of the position error (FOAW's ‖e‖∞ for noise in
  /// [0, d)), so a sensor with uniform ±Δ error has d = 2Δ. A window is kept while every sample
  /// in it lies within d of the tested line.
  double noise_bound_mm = 0.06;
  /// Windows shorter than this are taken without the test. FOAW has none (2: a first-order
  /// difference is always acceptable); a larger minimum trades the method's response for
  /// smoothness (the thesis' variant used 5).
  std::size_t min_window = 2;
  std::size_t max_window = 30;  ///< FOAW's n: caps the delay of the estimate (≤ the class capacity)
  WindowFit fit = WindowFit::end_fit;
};

/// Janabi-Sharifi's first-order adaptive window velocity estimator, per axis, at a fixed interval.
/// Each push, per axis, grows the window one sample at a time from a first difference; the
/// first window with a sample farther than d from its line stops the growth, and the estimate is
/// the slope of the last window that passed (end-fit or best-fit), as the published FOAW does.
template <std::size_t Capacity>
class AdaptiveWindowVelocity {
  static_assert(Capacity >= 2);

 public:
  /// Windows are clamped to 2 ≤ min_window ≤ max_window ≤ Capacity.
  explicit AdaptiveWindowVelocity(const AdaptiveWindowConfig& config) noexcept : config_(config) {
    auto clamp = [](std::size_t w) { return w < 2 ? std::size_t{2} : (w > Capacity ? Capacity : w); };
    config_.max_window = clamp(config_.max_window);
    config_.min_window = clamp(config_.min_window);
    if (config_.min_window > config_.max_window) config_.min_window = config_.max_window;
  }

  void reset() noexcept {
    history_.clear();
    velocity_.setZero();
    window_ = {0, 0, 0};
  }

  /// Adds the newest position and updates the estimate. O(max_window²) per axis worst case.
  void push(const Vec3& position_mm) noexcept {
    history_.push(position_mm);
    const std::size_t n = history_.size() < config_.max_window ? history_.size() : config_.max_window;
    for (int axis = 0; axis < 3; ++axis) {
      const auto a = static_cast<std::size_t>(axis);
      window_[a] = n < 2 ? n : 2;
      velocity_(axis) = n < 2 ? 0.0 : (history_[0](axis) - history_[1](axis)) / config_.T_s;
      // Σ y_j and Σ j·y_j over the window, newest first, grown with it (best-fit's slope).
      double sum = n < 2 ? 0.0 : history_[0](axis) + history_[1](axis);
      double weighted = n < 2 ? 0.0 : history_[1](axis);
      for (std::size_t m = 3; m <= n; ++m) {
        const double y_old = history_[m - 1](axis);
        sum += y_old;
        weighted += static_cast<double>(m - 1) * y_old;
        const double i = static_cast<double>(m - 1);
        const double b = config_.fit == WindowFit::end_fit
                             ? (history_[0](axis) - y_old) / (i * config_.T_s)
                             : (i * sum - 2.0 * weighted) / (config_.T_s * i * (i + 1.0) * (i + 2.0) / 6.0);
        if (m > config_.min_window && !fits(axis, m, b)) break;
        window_[a] = m;
        velocity_(axis) = b;
      }
    }
  }

  [[nodiscard]] Vec3 velocity_mm_s() const noexcept { return velocity_; }
  /// The window M chosen per axis at the last push (0 before any sample).
  [[nodiscard]] const std::array<std::size_t, 3>& window() const noexcept { return window_; }
  [[nodiscard]] const AdaptiveWindowConfig& config() const noexcept { return config_; }

 private:
  // Eq. 3.27: every inner sample of the newest m lies within d of y_k − b·j·T.
  [[nodiscard]] bool fits(int axis, std::size_t m, double b_mm_s) const noexcept {
    const double y_k = history_[0](axis);
    for (std::size_t j = 1; j + 1 < m; ++j) {
      const double predicted = y_k - b_mm_s * static_cast<double>(j) * config_.T_s;
      if (std::abs(history_[j](axis) - predicted) > config_.noise_bound_mm) return false;
    }
    return true;
  }

  AdaptiveWindowConfig config_;
  RingBuffer<Vec3, Capacity> history_;
  Vec3 velocity_ = Vec3::Zero();
  std::array<std::size_t, 3> window_{0, 0, 0};
};

}  // namespace telementor::predictor
