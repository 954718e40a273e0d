#pragma once
// A plain covariance-form Kalman filter (Eq. 3.40–3.43) with the Joseph-form covariance
// update: the textbook reference the UD filters are checked against, and the "covariance
// form" side of the benchmarks. Units follow the state (see models.hpp).
//
// Real-time safety: all members noexcept, fixed-size, allocation-free.

#include <Eigen/Core>

#include "telementor/predictor/ud.hpp"

namespace telementor::predictor {

/// Covariance-form filter for an N-state linear model with scalar measurements.
template <int N>
class CovarianceKalmanFilter {
 public:
  using Vector = Eigen::Matrix<double, N, 1>;
  using Matrix = Eigen::Matrix<double, N, N>;
  using Row = Eigen::Matrix<double, 1, N>;

  CovarianceKalmanFilter() noexcept = default;
  CovarianceKalmanFilter(const Vector& x0, const Matrix& P0) noexcept : x_(x0), P_(P0) {}

  /// x ← Φx, P ← ΦPΦᵀ + Q.
  void predict(const Matrix& phi, const Matrix& Q) noexcept {
    x_ = phi * x_;
    P_ = phi * P_ * phi.transpose() + Q;
    P_ = 0.5 * (P_ + P_.transpose()).eval();
  }

  /// Scalar measurement z = h·x + e, var(e) = r; Joseph form (I−Kh)P(I−Kh)ᵀ + rKKᵀ.
  ScalarInnovation update(double z, double r, const Row& h) noexcept {
    const Vector ph = P_ * h.transpose();
    const double s = h.dot(ph) + r;
    const Vector k = ph / s;
    const double dz = z - h.dot(x_);
    x_ += k * dz;
    const Matrix a = Matrix::Identity() - k * h;
    P_ = a * P_ * a.transpose() + r * k * k.transpose();
    return {dz, s};
  }

  [[nodiscard]] const Vector& state() const noexcept { return x_; }
  [[nodiscard]] const Matrix& covariance() const noexcept { return P_; }

 private:
  Vector x_ = Vector::Zero();
  Matrix P_ = Matrix::Identity();
};

}  // namespace telementor::predictor
