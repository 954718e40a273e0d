#include "telementor/error.hpp"
#include "telementor/predictor/trajectory.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace telementor::predictor {

namespace {

using Row6 = Eigen::Matrix<double, 1, 6>;

// d^order/du^order of [1, u, u², u³, u⁴, u⁵] at u.
Row6 monomial_derivative(int order, double u) noexcept {
  Row6 row = Row6::Zero();
  for (int k = order; k < 6; ++k) {
    double falling = 1.0;  // k!/(k-order)!
    for (int m = 0; m < order; ++m) falling *= static_cast<double>(k - m);
    row(k) = falling * std::pow(u, k - order);
  }
  return row;
}

void check_strictly_increasing(std::span<const double> t, const char* what) {
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (!std::isfinite(t[i]))
      throw InvalidArgument(std::string(what) + " " + std::to_string(i) + ": time is not finite");
    if (i > 0 && !(t[i] > t[i - 1]))
      throw InvalidArgument(std::string(what) + " " + std::to_string(i) + ": time " + std::to_string(t[i]) +
                                  " s is not after the previous " + std::to_string(t[i - 1]) + " s");
  }
}

}  // namespace

MinimumJerkTrajectory::MinimumJerkTrajectory(std::span<const ViaPoint> via) : via_(via.begin(), via.end()) {
  if (via_.size() < 2)
    throw InvalidArgument("minimum-jerk trajectory needs at least 2 via points, got " +
                                std::to_string(via_.size()));
  std::vector<double> times;
  for (std::size_t i = 0; i < via_.size(); ++i) {
    if (!via_[i].position_mm.allFinite())
      throw InvalidArgument("via point " + std::to_string(i) + ": position is not finite");
    times.push_back(via_[i].t_s);
  }
  check_strictly_increasing(times, "via point");

  const int segments = static_cast<int>(via_.size()) - 1;
  const int n = 6 * segments;
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(n, n);
  Eigen::MatrixXd b = Eigen::MatrixXd::Zero(n, 3);
  int row = 0;
  auto h = [&](int i) { return via_[static_cast<std::size_t>(i) + 1].t_s - via_[static_cast<std::size_t>(i)].t_s; };

  for (int i = 0; i < segments; ++i) {  // each segment joins its two via points
    a.block<1, 6>(row, 6 * i) = monomial_derivative(0, 0.0);
    b.row(row++) = via_[static_cast<std::size_t>(i)].position_mm.transpose();
    a.block<1, 6>(row, 6 * i) = monomial_derivative(0, 1.0);
    b.row(row++) = via_[static_cast<std::size_t>(i) + 1].position_mm.transpose();
  }
  for (int order = 1; order <= 2; ++order) {  // at rest at both ends
    a.block<1, 6>(row++, 0) = monomial_derivative(order, 0.0);
    a.block<1, 6>(row++, 6 * (segments - 1)) = monomial_derivative(order, 1.0);
  }
  for (int j = 1; j < segments; ++j) {  // C⁴ at interior via points, in units of the shorter segment
    const double h_left = h(j - 1);
    const double h_right = h(j);
    const double h_ref = std::min(h_left, h_right);
    for (int order = 1; order <= 4; ++order) {
      a.block<1, 6>(row, 6 * (j - 1)) = monomial_derivative(order, 1.0) * std::pow(h_ref / h_left, order);
      a.block<1, 6>(row, 6 * j) = -monomial_derivative(order, 0.0) * std::pow(h_ref / h_right, order);
      ++row;
    }
  }
  const Eigen::MatrixXd x = a.fullPivLu().solve(b);
  coefficients_.resize(static_cast<std::size_t>(segments));
  for (int i = 0; i < segments; ++i) coefficients_[static_cast<std::size_t>(i)] = x.middleRows<6>(6 * i);
}

int MinimumJerkTrajectory::segment_at(double t_s) const noexcept {
  if (t_s < via_.front().t_s) return -1;
  if (t_s >= via_.back().t_s) return static_cast<int>(coefficients_.size());
  const auto it = std::upper_bound(via_.begin(), via_.end(), t_s,
                                   [](double t, const ViaPoint& v) { return t < v.t_s; });
  return static_cast<int>(it - via_.begin()) - 1;
}

Vec3 MinimumJerkTrajectory::derivative(double t_s, int order) const noexcept {
  if (order < 0 || order > 5) return Vec3::Zero();
  const int i = segment_at(t_s);
  if (i < 0 || i >= static_cast<int>(coefficients_.size())) {
    if (order > 0) return Vec3::Zero();
    return i < 0 ? via_.front().position_mm : via_.back().position_mm;
  }
  const auto seg = static_cast<std::size_t>(i);
  const double h = via_[seg + 1].t_s - via_[seg].t_s;
  const double u = (t_s - via_[seg].t_s) / h;
  return (monomial_derivative(order, u) * coefficients_[seg]).transpose() / std::pow(h, order);
}

MotionState MinimumJerkTrajectory::evaluate(double t_s) const noexcept {
  MotionState s;
  s.position_mm = derivative(t_s, 0);
  s.velocity_mm_s = derivative(t_s, 1);
  s.acceleration_mm_s2 = derivative(t_s, 2);
  s.jerk_mm_s3 = derivative(t_s, 3);
  return s;
}

PositionTrack resample(const PositionTrack& track, double rate_hz, Interpolation method) {
  if (track.t_s.size() != track.position_mm.size())
    throw InvalidArgument("resample: " + std::to_string(track.t_s.size()) + " times for " +
                                std::to_string(track.position_mm.size()) + " positions");
  if (track.size() < 2) throw InvalidArgument("resample: needs at least 2 samples, got " + std::to_string(track.size()));
  if (!std::isfinite(rate_hz) || rate_hz <= 0.0)
    throw InvalidArgument("resample: rate must be a finite number > 0 Hz, got " + std::to_string(rate_hz));
  check_strictly_increasing(track.t_s, "resample: sample");

  const std::size_t n = track.size();
  // Natural cubic spline: second derivatives m at the knots from the tridiagonal system
  // h[i-1] m[i-1] + 2(h[i-1]+h[i]) m[i] + h[i] m[i+1] = 6(slope[i] - slope[i-1]), m[0] = m[n-1] = 0.
  std::vector<Vec3> m(n, Vec3::Zero());
  if (method == Interpolation::cubic && n > 2) {
    std::vector<double> c_prime(n, 0.0);
    std::vector<Vec3> d_prime(n, Vec3::Zero());
    for (std::size_t i = 1; i + 1 < n; ++i) {
      const double h0 = track.t_s[i] - track.t_s[i - 1];
      const double h1 = track.t_s[i + 1] - track.t_s[i];
      const Vec3 rhs = 6.0 * ((track.position_mm[i + 1] - track.position_mm[i]) / h1 -
                              (track.position_mm[i] - track.position_mm[i - 1]) / h0);
      const double denom = 2.0 * (h0 + h1) - h0 * c_prime[i - 1];
      c_prime[i] = h1 / denom;
      d_prime[i] = (rhs - h0 * d_prime[i - 1]) / denom;
    }
    for (std::size_t i = n - 2; i >= 1; --i) m[i] = d_prime[i] - c_prime[i] * m[i + 1];
  }

  PositionTrack out;
  const double t0 = track.t_s.front();
  const double span = track.t_s.back() - t0;
  // The tolerance keeps the last sample when the span is a whole number of periods.
  const auto count = static_cast<std::size_t>(std::floor(span * rate_hz * (1.0 + 1e-12) + 1e-9)) + 1;
  out.t_s.reserve(count);
  out.position_mm.reserve(count);
  std::size_t seg = 0;
  for (std::size_t k = 0; k < count; ++k) {
    const double t = std::min(t0 + static_cast<double>(k) / rate_hz, track.t_s.back());
    while (seg + 2 < n && t >= track.t_s[seg + 1]) ++seg;
    const double h = track.t_s[seg + 1] - track.t_s[seg];
    const double a = (track.t_s[seg + 1] - t) / h;  // weight of the left knot
    const double b = 1.0 - a;
    Vec3 p = a * track.position_mm[seg] + b * track.position_mm[seg + 1];
    if (method == Interpolation::cubic)
      p += ((a * a * a - a) * m[seg] + (b * b * b - b) * m[seg + 1]) * (h * h / 6.0);
    out.t_s.push_back(t);
    out.position_mm.push_back(p);
  }
  return out;
}

}  // namespace telementor::predictor
