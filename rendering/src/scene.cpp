#include "telementor/rendering/scene.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace telementor::rendering {

std::string StickOnBall::validate() const {
  if (!std::isfinite(stylus_length_m) || stylus_length_m <= 0.0) return "stylus_length_m: must be > 0 (m)";
  if (!std::isfinite(capsule_radius_m) || capsule_radius_m < 0.0) return "capsule_radius_m: must be >= 0 (m)";
  if (!ball_centre_m.allFinite()) return "ball_centre_m: must be finite";
  if (!std::isfinite(ball_radius_m) || ball_radius_m <= 0.0) return "ball_radius_m: must be > 0 (m)";
  return {};
}

std::string StiffnessLimits::validate() const {
  for (double v : {linear_n_m, pitch_nm_rad, roll_nm_rad, yaw_nm_rad})
    if (!std::isfinite(v) || v <= 0.0) return "stiffness limits must all be > 0";
  return {};
}

Contact collide(const StickOnBall& s, const Pose& pose) noexcept {
  Contact c;
  const Vec3 axis = pose.axis();
  const double along = std::clamp((s.ball_centre_m - pose.position_m).dot(axis), 0.0, s.stylus_length_m);
  const Vec3 q = pose.position_m + along * axis;  // closest point of the stick's axis
  const Vec3 d = q - s.ball_centre_m;
  const double dist = d.norm();
  const double depth = s.ball_radius_m + s.capsule_radius_m - dist;
  c.along_m = along;
  if (dist > 0.0) c.normal = d / dist;
  c.point_m = q - s.capsule_radius_m * c.normal;
  c.depth_m = std::max(0.0, depth);
  c.touching = depth > 0.0;
  c.penetration_m = c.depth_m * c.normal;
  return c;
}

double k_max(const StiffnessLimits& limits, const Vec3& r, const Vec3& n) noexcept {
  const Vec3 moment = r.cross(n);
  double k = limits.linear_n_m;
  const double stiffness[3] = {limits.roll_nm_rad, limits.yaw_nm_rad, limits.pitch_nm_rad};
  for (int i = 0; i < 3; ++i) {
    const double lever = std::abs(moment[i]);
    if (lever > 1e-9) k = std::min(k, stiffness[i] / (lever * lever));
  }
  return k;
}

CaseWrenches case_wrenches(const Vec3& f, const Vec3& r_cp, const Vec3& r_ch, const Vec3& q) noexcept {
  const Vec3 r_hp = r_cp - r_ch;
  CaseWrenches w;
  w.at_active_end = {f, r_cp.cross(f)};
  w.ideal_at_holding = {f, r_hp.cross(f)};
  // The motors render F_c at C; the device's own q = m·a + b·v at C is what the hand must
  // also carry: F'_h = F_c - q at C, moved to H (τ_H = τ_C - r_CH × (f - q)).
  w.felt_at_holding = {f - q, r_cp.cross(f) - r_ch.cross(f - q)};
  return w;
}

double variable_stiffness(double x, double x_h, double k_min, double k_max_n_m) noexcept {
  if (x > x_h || x_h <= 0.0) return k_min;
  const double u = (x - x_h) / x_h;
  return k_min + (k_max_n_m - k_min) * u * u;
}

}  // namespace telementor::rendering
