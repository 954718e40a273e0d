#pragma once
// UD-factorized Kalman filter primitives (§3.5.3, Appendix B done properly):
//   P = U·diag(d)·Uᵀ, U unit upper triangular, d ≥ 0.
//  * ud_factorize / ud_compose: the modified Cholesky factorization and its inverse.
//  * bierman_update: Bierman's scalar observational update.
//  * thornton_predict: Thornton's temporal update by modified weighted Gram–Schmidt on
//    W = [Φ·U | G_q] with weights diag(d, d_q), where Q = G_q·diag(d_q)·G_qᵀ is the UD
//    factorization of the FULL process noise (Appendix B keeps only Q's diagonal).
//
// Units follow the state (see models.hpp). Real-time safety: all functions are noexcept,
// fixed-size, allocation-free.

#include <Eigen/Core>

namespace telementor::predictor {

/// The factors of P = U·diag(d)·Uᵀ.
template <int N>
struct UdFactors {
  Eigen::Matrix<double, N, N> U = Eigen::Matrix<double, N, N>::Identity();  ///< unit upper triangular
  Eigen::Matrix<double, N, 1> d = Eigen::Matrix<double, N, 1>::Zero();      ///< diagonal, ≥ 0
};

/// UD factorization of a symmetric positive semi-definite P (only the upper triangle is
/// read). Pivots ≤ 0 (semi-definite or round-off) are set to 0 with a zero column in U.
template <int N>
[[nodiscard]] inline UdFactors<N> ud_factorize(const Eigen::Matrix<double, N, N>& P) noexcept {
  UdFactors<N> f;
  Eigen::Matrix<double, N, N> p = P;
  for (int j = N - 1; j >= 0; --j) {
    const double dj = p(j, j);
    f.d(j) = dj > 0.0 ? dj : 0.0;
    const double inv = dj > 0.0 ? 1.0 / dj : 0.0;
    for (int i = 0; i < j; ++i) f.U(i, j) = p(i, j) * inv;
    // Remove column j's contribution from the leading block.
    for (int i = 0; i < j; ++i)
      for (int k = 0; k <= i; ++k) {
        p(k, i) -= f.U(k, j) * f.d(j) * f.U(i, j);
      }
  }
  return f;
}

/// P = U·diag(d)·Uᵀ.
template <int N>
[[nodiscard]] inline Eigen::Matrix<double, N, N> ud_compose(const UdFactors<N>& f) noexcept {
  return f.U * f.d.asDiagonal() * f.U.transpose();
}

/// Result of one scalar observational update.
struct ScalarInnovation {
  double innovation = 0.0;  ///< z − h·x⁻, measurement units
  double variance = 0.0;    ///< h·P⁻·hᵀ + r
};

namespace detail {
// Bierman's sweep given a = Uᵀhᵀ and the innovation dz.
template <int N>
inline ScalarInnovation bierman_sweep(Eigen::Matrix<double, N, 1>& x, UdFactors<N>& f,
                                      const Eigen::Matrix<double, N, 1>& a, double dz, double r) noexcept {
  Eigen::Matrix<double, N, 1> b = f.d.cwiseProduct(a);
  double alpha = r;
  double gamma = 1.0 / alpha;
  for (int j = 0; j < N; ++j) {
    const double beta = alpha;
    alpha += a(j) * b(j);
    const double lambda = -a(j) * gamma;
    gamma = 1.0 / alpha;
    f.d(j) *= beta * gamma;
    for (int i = 0; i < j; ++i) {
      const double u = f.U(i, j);
      f.U(i, j) = u + b(i) * lambda;
      b(i) += b(j) * u;
    }
  }
  x += (gamma * dz) * b;
  return {dz, alpha};
}
}  // namespace detail

/// Bierman's observational update of x and (U, d) for a scalar measurement z = h·x + e,
/// var(e) = r > 0. h is a row vector (the filters use h = [1 0 … 0]).
template <int N>
inline ScalarInnovation bierman_update(Eigen::Matrix<double, N, 1>& x, UdFactors<N>& f,
                                       const Eigen::Matrix<double, 1, N>& h, double z, double r) noexcept {
  const Eigen::Matrix<double, N, 1> a = f.U.transpose() * h.transpose();
  return detail::bierman_sweep<N>(x, f, a, z - h.dot(x), r);
}

/// bierman_update for h = [1 0 … 0] (position measured): the same arithmetic without the
/// products by h. Used by the kinematic filters.
template <int N>
inline ScalarInnovation bierman_update_first(Eigen::Matrix<double, N, 1>& x, UdFactors<N>& f, double z,
                                             double r) noexcept {
  // a = Uᵀh is U's first row.
  const Eigen::Matrix<double, N, 1> a = f.U.row(0).transpose();
  return detail::bierman_sweep<N>(x, f, a, z - x(0), r);
}

/// Thornton's temporal update: x ← Φx, P ← ΦPΦᵀ + Q with Q = G_q·diag(d_q)·G_qᵀ
/// (pass the UD factors of the full Q; G_q unit upper triangular).
template <int N>
inline void thornton_predict(Eigen::Matrix<double, N, 1>& x, UdFactors<N>& f,
                             const Eigen::Matrix<double, N, N>& phi, const Eigen::Matrix<double, N, N>& Gq,
                             const Eigen::Matrix<double, N, 1>& dq) noexcept {
  x = phi * x;
  // Rows of W are the vectors orthogonalized; row-major so each row is contiguous.
  Eigen::Matrix<double, N, 2 * N, Eigen::RowMajor> W;
  W.template leftCols<N>().noalias() = phi * f.U;
  W.template rightCols<N>() = Gq;
  Eigen::Matrix<double, 1, 2 * N> Dw;
  Dw << f.d.transpose(), dq.transpose();
  f.U.setIdentity();
  for (int k = N - 1; k >= 0; --k) {
    const Eigen::Matrix<double, 1, 2 * N> wk = W.row(k).cwiseProduct(Dw);
    const double sigma = wk.dot(W.row(k));
    f.d(k) = sigma > 0.0 ? sigma : 0.0;
    const double inv = sigma > 0.0 ? 1.0 / sigma : 0.0;
    for (int i = 0; i < k; ++i) {
      const double uik = W.row(i).dot(wk) * inv;
      f.U(i, k) = uik;
      W.row(i) -= uik * W.row(k);
    }
  }
}

/// thornton_predict for an upper-triangular Φ (every integrator-chain model): W = [ΦU | G_q]
/// is then "upper triangular in both halves" and stays so under the Gram–Schmidt sweeps, so
/// only the columns ≥ k of each half take part in step k: same result, about a third of the
/// arithmetic. Φ's lower triangle is not read.
template <int N>
inline void thornton_predict_upper(Eigen::Matrix<double, N, 1>& x, UdFactors<N>& f,
                                   const Eigen::Matrix<double, N, N>& phi, const Eigen::Matrix<double, N, N>& Gq,
                                   const Eigen::Matrix<double, N, 1>& dq) noexcept {
  for (int i = 0; i < N; ++i) {
    double s = 0.0;
    for (int j = i; j < N; ++j) s += phi(i, j) * x(j);
    x(i) = s;
  }
  double a[N][N];  // ΦU, upper triangular
  double g[N][N];  // G_q rows, upper triangular
  for (int i = 0; i < N; ++i) {
    for (int j = 0; j < N; ++j) {
      double s = 0.0;
      for (int m = i; m <= j; ++m) s += phi(i, m) * f.U(m, j);
      a[i][j] = j >= i ? s : 0.0;
      g[i][j] = j >= i ? Gq(i, j) : 0.0;
    }
  }
  const Eigen::Matrix<double, N, 1> d = f.d;
  f.U.setIdentity();
  for (int k = N - 1; k >= 0; --k) {
    double wa[N];
    double wg[N];
    double sigma = 0.0;
    for (int j = k; j < N; ++j) {
      wa[j] = a[k][j] * d(j);
      wg[j] = g[k][j] * dq(j);
      sigma += wa[j] * a[k][j] + wg[j] * g[k][j];
    }
    f.d(k) = sigma > 0.0 ? sigma : 0.0;
    const double inv = sigma > 0.0 ? 1.0 / sigma : 0.0;
    for (int i = 0; i < k; ++i) {
      double s = 0.0;
      for (int j = k; j < N; ++j) s += a[i][j] * wa[j] + g[i][j] * wg[j];
      const double uik = s * inv;
      f.U(i, k) = uik;
      for (int j = k; j < N; ++j) {
        a[i][j] -= uik * a[k][j];
        g[i][j] -= uik * g[k][j];
      }
    }
  }
}

}  // namespace telementor::predictor
