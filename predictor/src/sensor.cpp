#include "telementor/error.hpp"
#include "telementor/predictor/sensor.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

namespace telementor::predictor {

UniformNoise::UniformNoise(double half_width, std::uint64_t seed) noexcept
    : half_width_(std::abs(half_width)), engine_(seed) {}

double UniformNoise::operator()() noexcept {
  // The top 53 bits give a uniform double in [0, 1) exactly.
  const double u = static_cast<double>(engine_() >> 11U) * 0x1.0p-53;
  return half_width_ * (2.0 * u - 1.0);
}

Vec3 UniformNoise::vector() noexcept {
  const double x = (*this)();
  const double y = (*this)();
  const double z = (*this)();
  return {x, y, z};
}

double quantize(double value, double resolution) noexcept {
  if (!(resolution > 0.0)) return value;
  return resolution * std::round(value / resolution);
}

Vec3 quantize(const Vec3& value, const Vec3& resolution) noexcept {
  return {quantize(value.x(), resolution.x()), quantize(value.y(), resolution.y()),
          quantize(value.z(), resolution.z())};
}

Vec3 encoder_reading(const Vec3& joint_rad, const Vec3& resolution_rad) noexcept {
  Vec3 out;
  for (int i = 0; i < 3; ++i)
    out(i) = resolution_rad(i) > 0.0 ? resolution_rad(i) * std::floor(joint_rad(i) / resolution_rad(i)) : joint_rad(i);
  return out;
}

OmniKinematics::OmniKinematics(const OmniGeometry& geometry) : geometry_(geometry) {
  if (!std::isfinite(geometry.l1_mm) || !(geometry.l1_mm > 0.0) || !std::isfinite(geometry.l2_mm) ||
      !(geometry.l2_mm > 0.0))
    throw InvalidArgument("Omni link lengths must be finite and > 0 mm, got l1_mm=" +
                                std::to_string(geometry.l1_mm) + " l2_mm=" + std::to_string(geometry.l2_mm));
  if (!geometry.center_joint_rad.allFinite()) throw InvalidArgument("Omni centre joint angles must be finite");
  center_offset_mm_ = forward_zero_frame(geometry.center_joint_rad);
}

Vec3 OmniKinematics::forward_zero_frame(const Vec3& q) const noexcept {
  const double l1 = geometry_.l1_mm;
  const double l2 = geometry_.l2_mm;
  const double reach = l1 * std::cos(q(1)) + l2 * std::sin(q(2));
  return {std::sin(q(0)) * reach, l2 - l2 * std::cos(q(2)) + l1 * std::sin(q(1)), -l1 + std::cos(q(0)) * reach};
}

Vec3 OmniKinematics::forward(const Vec3& joint_rad) const noexcept {
  return forward_zero_frame(joint_rad) - center_offset_mm_;
}

std::optional<Vec3> OmniKinematics::inverse(const Vec3& position_mm) const noexcept {
  if (!position_mm.allFinite()) return std::nullopt;
  const double l1 = geometry_.l1_mm;
  const double l2 = geometry_.l2_mm;
  const Vec3 p = position_mm + center_offset_mm_;
  // Base rotation θ1 about the vertical; the arm then lies in the plane (reach, height).
  const double reach = std::hypot(p.x(), p.z() + l1);
  const double theta1 = reach > 0.0 ? std::atan2(p.x(), p.z() + l1) : 0.0;
  const double height = p.y() - l2;
  // Planar two-link arm with absolute angles θ2 (link 1) and φ = θ3 − π/2 (link 2):
  // (reach, height) = L1 (cos θ2, sin θ2) + L2 (cos φ, sin φ).
  const double d2 = reach * reach + height * height;
  double cos_beta = (d2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
  constexpr double kSlack = 1e-12;  // rounding at full stretch / full fold
  if (cos_beta > 1.0 + kSlack || cos_beta < -1.0 - kSlack) return std::nullopt;
  cos_beta = std::clamp(cos_beta, -1.0, 1.0);
  // β = φ − θ2 ≤ 0: the elbow bends as in the zero pose (β = −π/2 there).
  const double beta = -std::acos(cos_beta);
  const double theta2 = std::atan2(height, reach) - std::atan2(l2 * std::sin(beta), l1 + l2 * std::cos(beta));
  const double theta3 = theta2 + beta + std::numbers::pi / 2.0;
  return Vec3(theta1, theta2, theta3);
}

Eigen::Matrix3d OmniKinematics::jacobian(const Vec3& q) const noexcept {
  const double l1 = geometry_.l1_mm;
  const double l2 = geometry_.l2_mm;
  const double s1 = std::sin(q(0)), c1 = std::cos(q(0));
  const double s2 = std::sin(q(1)), c2 = std::cos(q(1));
  const double s3 = std::sin(q(2)), c3 = std::cos(q(2));
  const double reach = l1 * c2 + l2 * s3;
  Eigen::Matrix3d a;
  a << c1 * reach, -l1 * s1 * s2, l2 * s1 * c3,  //
      0.0, l1 * c2, l2 * s3,                      //
      -s1 * reach, -l1 * c1 * s2, l2 * c1 * c3;
  return a;
}

Eigen::Matrix3d OmniKinematics::position_covariance(const Vec3& joint_rad, const Vec3& resolution_rad) const noexcept {
  const Eigen::Matrix3d a = jacobian(joint_rad);
  const Vec3 joint_variance = resolution_rad.cwiseAbs2() / 3.0;  // Eq. 3.4 / 3.14
  return a * joint_variance.asDiagonal() * a.transpose();
}

Vec3 OmniKinematics::position_std_mm(const Vec3& joint_rad, const Vec3& resolution_rad) const noexcept {
  return position_covariance(joint_rad, resolution_rad).diagonal().cwiseSqrt();
}

Vec3 OmniKinematics::measured_position(const Vec3& joint_rad, const Vec3& resolution_rad) const noexcept {
  return forward(encoder_reading(joint_rad, resolution_rad));
}

}  // namespace telementor::predictor
