#pragma once
// Discrete-time kinematic models of Chapter 3 for one Cartesian axis:
//  * the 4-state jerk model of Eq. 3.36, state [p, v, a, j], dj/dt = -α j + w;
//  * the 3-state Singer model of Eq. 3.22, state [p, v, a], da/dt = -α a + w.
// Both are an integrator chain whose top derivative is a first-order Markov process with
// E[x(t)x(t+τ)] = σ² e^{-α|τ|}, i.e. white-noise spectral density q = 2ασ².
//
// Units: position mm, time s, so v mm/s, a mm/s², j mm/s³, σ_j mm/s³, q mm²/s⁵ (jerk
// model) or mm²/s³ (acceleration model).
//
// Numerics: the exact forms are written with E_k(x) = Σ_m (-x)^m / (m+k)!, x = αT, which is
// what (e^{-x} − Σ_{i<k} (-x)^i/i!)/(-x)^k equals without the catastrophic cancellation of
// the textbook closed forms at small αT. Φ uses E_k directly; Q = q·∫₀ᵀ Φ(s)GGᵀΦ(s)ᵀ ds is,
// for αT ≤ 0.25 (every servo step), its Taylor series in αT with precomputed coefficients,
// and past that integrated in the dimensionless time u = s/T with composite 8-point
// Gauss–Legendre panels no wider than 1/x (error far below double rounding for the
// degree-6-polynomial-times-exponential integrand); the tests check both against Van Loan's
// matrix exponential and each other.
//
// Real-time safety: every function here is noexcept, allocation-free, fixed-size.

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>

#include "telementor/predictor/motion_state.hpp"

namespace telementor::predictor {

// State indices: StateIndex (kPosition, kVelocity, kAcceleration, kJerk) of motion_state.hpp;
// the 3-state model uses the first three.

template <int N>
using StateVector = Eigen::Matrix<double, N, 1>;
template <int N>
using StateMatrix = Eigen::Matrix<double, N, N>;

namespace detail {

/// t[k] = T^k, k < K (integer powers without std::pow).
template <int K>
inline std::array<double, K> powers(double T) noexcept {
  std::array<double, K> t{};
  t[0] = 1.0;
  for (int k = 1; k < K; ++k) t[k] = t[k - 1] * T;
  return t;
}

inline constexpr double kFactorial[] = {1.0, 1.0, 2.0, 6.0, 24.0, 120.0, 720.0, 5040.0, 40320.0};

/// e[k] = E_k(x) for k = 0..K, x ≥ 0. Backward recurrence from a series for x ≤ 1 (no
/// cancellation), forward recurrence from e^{-x} for x > 1 (loses < 1 digit).
template <int K>
inline std::array<double, K + 1> markov_e(double x) noexcept {
  std::array<double, K + 1> e{};
  if (x <= 1.0) {
    // Σ_{m≥0} (-x)^m/(m+K)!: 22 terms leave < 1e-21 relative for x ≤ 1.
    double term = 1.0 / kFactorial[K];
    double sum = term;
    for (int m = 1; m < 22; ++m) {
      term *= -x / static_cast<double>(m + K);
      sum += term;
      // Terms shrink monotonically (ratio x/(m+K) < 1): stop once they no longer count.
      if (std::abs(term) < 1e-17 * std::abs(sum)) break;
    }
    e[K] = sum;
    for (int k = K; k > 0; --k) e[k - 1] = 1.0 / kFactorial[k - 1] - x * e[k];
  } else {
    e[0] = std::exp(-x);
    for (int k = 1; k <= K; ++k) e[k] = (1.0 / kFactorial[k - 1] - e[k - 1]) / x;
  }
  return e;
}

/// c_a(u) = u^a E_a(xu), a = 0..N-1: column N-1 of the dimensionless Φ(u).
template <int N>
inline std::array<double, N> markov_column(double x, double u) noexcept {
  const auto e = markov_e<N - 1>(x * u);
  std::array<double, N> c{};
  double power = 1.0;
  for (int a = 0; a < N; ++a) {
    c[a] = power * e[a];
    power *= u;
  }
  return c;
}

// 8-point Gauss–Legendre on [-1, 1].
inline constexpr double kGlNode[8] = {-0.9602898564975363, -0.7966664774136267, -0.5255324099163290,
                                      -0.1834346424956498, 0.1834346424956498,  0.5255324099163290,
                                      0.7966664774136267,  0.9602898564975363};
inline constexpr double kGlWeight[8] = {0.1012285362903763, 0.2223810344533745, 0.3137066458778873,
                                        0.3626837833783620, 0.3626837833783620, 0.3137066458778873,
                                        0.2223810344533745, 0.1012285362903763};

/// Taylor coefficients of Q̃ about x = 0: Q̃_ab(x) = Σ_k (−x)^k s[k][a][b] with
/// s[k][a][b] = Σ_{n=0..k} 1 / ((a+n)! (b+k−n)! (a+b+k+1)), from c_a(u) = Σ_n (−xu)^n u^a/(a+n)!
/// integrated term by term. All terms are positive, so the alternating sum has no cancellation
/// for x < 1.
inline constexpr int kNoiseSeriesTerms = 16;
/// The series is used up to this x = αT: there its 16th term is below 1e-16 of the sum.
inline constexpr double kNoiseSeriesMaxX = 0.25;

template <int N>
struct NoiseSeries {
  std::array<std::array<std::array<double, N>, N>, kNoiseSeriesTerms> s{};
  constexpr NoiseSeries() {
    double fact[N + kNoiseSeriesTerms] = {};
    fact[0] = 1.0;
    for (int i = 1; i < N + kNoiseSeriesTerms; ++i) fact[i] = fact[i - 1] * i;
    for (int k = 0; k < kNoiseSeriesTerms; ++k)
      for (int a = 0; a < N; ++a)
        for (int b = 0; b < N; ++b) {
          double sum = 0.0;
          for (int n = 0; n <= k; ++n) sum += 1.0 / (fact[a + n] * fact[b + k - n] * (a + b + k + 1));
          s[k][a][b] = sum;
        }
  }
};
template <int N>
inline constexpr NoiseSeries<N> kNoiseSeries{};

/// Q̃(x) = ∫₀¹ c(u)c(u)ᵀ du in the "a = N-1-i" ordering (entry [a][b]), by its series;
/// 0 ≤ x ≤ kNoiseSeriesMaxX. Terms beyond x^k < 1e-17 do not change the sum (every s[k] ≤ s[0]).
template <int N>
inline std::array<std::array<double, N>, N> markov_unit_noise_series(double x) noexcept {
  std::array<std::array<double, N>, N> acc{};
  int terms = 1;
  for (double xk = x; terms < kNoiseSeriesTerms && xk > 1e-17; xk *= x) ++terms;
  const auto& s = kNoiseSeries<N>.s;
  for (int a = 0; a < N; ++a)
    for (int b = a; b < N; ++b) {
      double v = 0.0;
      for (int k = terms - 1; k >= 0; --k) v = s[k][a][b] - x * v;
      acc[a][b] = acc[b][a] = v;
    }
  return acc;
}

/// The same by composite Gauss–Legendre quadrature; any x ≥ 0.
template <int N>
inline std::array<std::array<double, N>, N> markov_unit_noise_quadrature(double x) noexcept {
  std::array<std::array<double, N>, N> acc{};
  auto panel = [&](double lo, double hi) noexcept {
    const double half = 0.5 * (hi - lo);
    const double mid = 0.5 * (hi + lo);
    for (int g = 0; g < 8; ++g) {
      const auto c = markov_column<N>(x, mid + half * kGlNode[g]);
      const double w = half * kGlWeight[g];
      for (int a = 0; a < N; ++a)
        for (int b = a; b < N; ++b) acc[a][b] += w * c[a] * c[b];
    }
  };
  if (x <= 1.0) {
    panel(0.0, 1.0);
  } else {
    // Panels of width 1/x while e^{-xu} matters; beyond u = 40/x the integrand is a
    // polynomial of degree ≤ 2(N-1) to double precision, which one panel integrates exactly.
    const double width = 1.0 / x;
    const double end = std::min(1.0, 40.0 / x);
    double lo = 0.0;
    while (lo < end) {
      const double hi = std::min(end, lo + width);
      panel(lo, hi);
      lo = hi;
    }
    if (end < 1.0) panel(end, 1.0);
  }
  for (int a = 0; a < N; ++a)
    for (int b = 0; b < a; ++b) acc[a][b] = acc[b][a];
  return acc;
}

/// Q̃(x): the series for the servo's steps (αT ~ 1e-3, where the sender recomputes Q at every
/// tick from the measured interval and the series is a few multiply-adds), the quadrature past.
template <int N>
inline std::array<std::array<double, N>, N> markov_unit_noise(double x) noexcept {
  return x <= kNoiseSeriesMaxX ? markov_unit_noise_series<N>(x) : markov_unit_noise_quadrature<N>(x);
}

}  // namespace detail

/// Exact transition matrix Φ(T, α) of an N-state integrator chain whose top state decays at
/// α (1/s, ≥ 0; α = 0 gives the pure chain). T in s, any T ≥ 0.
template <int N>
[[nodiscard]] inline StateMatrix<N> markov_transition(double T_s, double alpha_per_s) noexcept {
  static_assert(N >= 2 && N <= 5);
  StateMatrix<N> phi = StateMatrix<N>::Zero();
  const auto e = detail::markov_e<N - 1>(alpha_per_s * T_s);
  const auto t = detail::powers<N>(T_s);
  for (int i = 0; i < N; ++i) {
    for (int j = i; j < N - 1; ++j) phi(i, j) = t[j - i] / detail::kFactorial[j - i];
    phi(i, N - 1) = t[N - 1 - i] * e[N - 1 - i];
  }
  return phi;
}

/// Exact process-noise covariance per unit spectral density q (multiply by q = 2ασ²).
template <int N>
[[nodiscard]] inline StateMatrix<N> markov_process_noise_unit(double T_s, double alpha_per_s) noexcept {
  const auto qt = detail::markov_unit_noise<N>(alpha_per_s * T_s);
  const auto t = detail::powers<2 * N>(T_s);
  StateMatrix<N> q;
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j) {
      const int a = N - 1 - i;
      const int b = N - 1 - j;
      q(i, j) = t[a + b + 1] * qt[a][b];
    }
  return q;
}

/// The αT → 0 transition matrix (Eq. 3.37 for N = 4, Eq. 3.25 for N = 3).
template <int N>
[[nodiscard]] inline StateMatrix<N> markov_transition_limit(double T_s) noexcept {
  StateMatrix<N> phi = StateMatrix<N>::Zero();
  const auto t = detail::powers<N>(T_s);
  for (int i = 0; i < N; ++i)
    for (int j = i; j < N; ++j) phi(i, j) = t[j - i] / detail::kFactorial[j - i];
  return phi;
}

/// The αT → 0 process noise for spectral density q (Eq. 3.38 / 3.25 with 2ασ² → q).
template <int N>
[[nodiscard]] inline StateMatrix<N> markov_process_noise_limit(double T_s, double q) noexcept {
  StateMatrix<N> out;
  const auto t = detail::powers<2 * N>(T_s);
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j) {
      const int a = N - 1 - i;
      const int b = N - 1 - j;
      out(i, j) = q * t[a + b + 1] /
                  (detail::kFactorial[a] * detail::kFactorial[b] * static_cast<double>(a + b + 1));
    }
  return out;
}

/// Spectral density of the driving white noise, q = 2ασ² (units of σ² per second).
[[nodiscard]] inline constexpr double spectral_density(double alpha_per_s, double sigma) noexcept {
  return 2.0 * alpha_per_s * sigma * sigma;
}

// --- 4-state jerk model, Eq. 3.36 -------------------------------------------------------

/// Φ(T, α) of Eq. 3.36, exact. T_s ≥ 0 in s, α ≥ 0 in 1/s.
[[nodiscard]] inline Eigen::Matrix4d jerk_transition(double T_s, double alpha_per_s) noexcept {
  return markov_transition<4>(T_s, alpha_per_s);
}
/// Q(T, α, σ_j) of Eq. 3.36, exact; σ_j in mm/s³ (stationary jerk std), Q in mm², mm²/s, ...
[[nodiscard]] inline Eigen::Matrix4d jerk_process_noise(double T_s, double alpha_per_s, double sigma_j) noexcept {
  return spectral_density(alpha_per_s, sigma_j) * markov_process_noise_unit<4>(T_s, alpha_per_s);
}
/// Eq. 3.37.
[[nodiscard]] inline Eigen::Matrix4d jerk_transition_limit(double T_s) noexcept {
  return markov_transition_limit<4>(T_s);
}
/// Eq. 3.38 with 2ασ_j² written as the spectral density q (mm²/s⁵).
[[nodiscard]] inline Eigen::Matrix4d jerk_process_noise_limit(double T_s, double q) noexcept {
  return markov_process_noise_limit<4>(T_s, q);
}

// --- 3-state Singer model, Eq. 3.22 ------------------------------------------------------

/// Φ(T, α) of Eq. 3.22, exact.
[[nodiscard]] inline Eigen::Matrix3d accel_transition(double T_s, double alpha_per_s) noexcept {
  return markov_transition<3>(T_s, alpha_per_s);
}
/// Singer's Q(T, α, σ_a), exact; σ_a in mm/s².
[[nodiscard]] inline Eigen::Matrix3d accel_process_noise(double T_s, double alpha_per_s, double sigma_a) noexcept {
  return spectral_density(alpha_per_s, sigma_a) * markov_process_noise_unit<3>(T_s, alpha_per_s);
}
/// Triple-integrator Φ of Eq. 3.25 (with the thesis' typo Φ₀₀ = 0 fixed to 1).
[[nodiscard]] inline Eigen::Matrix3d accel_transition_limit(double T_s) noexcept {
  return markov_transition_limit<3>(T_s);
}
/// Triple-integrator Q of Eq. 3.23/3.25 for spectral density q (mm²/s³).
[[nodiscard]] inline Eigen::Matrix3d accel_process_noise_limit(double T_s, double q) noexcept {
  return markov_process_noise_limit<3>(T_s, q);
}

}  // namespace telementor::predictor
