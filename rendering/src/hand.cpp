#include "telementor/rendering/hand.hpp"

#include <Eigen/Geometry>

namespace telementor::rendering {

TapPlan plan_tap(double velocity_m_s, double acceleration_m_s2) noexcept {
  TapPlan p;
  p.acceleration_m_s2 = acceleration_m_s2;
  p.lead_s = 0.05;
  p.start_velocity_m_s = velocity_m_s - acceleration_m_s2 * p.lead_s;
  if (p.start_velocity_m_s < 0.5 * velocity_m_s) {
    p.lead_s = 0.5 * velocity_m_s / acceleration_m_s2;
    p.start_velocity_m_s = 0.5 * velocity_m_s;
  }
  p.descent_m = p.start_velocity_m_s * p.lead_s + 0.5 * acceleration_m_s2 * p.lead_s * p.lead_s;
  return p;
}

Vec3 ball_under_tap(const StickOnBall& scene, const TapPlan& plan, double collision_m) noexcept {
  return {collision_m, -plan.descent_m - scene.ball_radius_m - scene.capsule_radius_m, 0.0};
}

Wrench PinchHand::wrench_at_control_point(double t_abs, const Pose& pose, const Twist& tw) noexcept {
  const double t = t_abs - t0_;
  const Vec3 r_ch = pose.rotation * Vec3(holding_m_, 0.0, 0.0);
  const Vec3 v_h = tw.linear_m_s + tw.angular_rad_s.cross(r_ch);
  const double s = v0_ * t + 0.5 * a_ * t * t;  // planned descent of the holding point
  const double v = v0_ + a_ * t;
  // The force the device asks for along y on the planned path (Newton at C), and its rate.
  const double f = -(dev_.mass_kg.y() * a_ + dev_.damping_n_s_m.y() * v + dev_.coulomb_n.y() + dev_.spring_n_m.y() * s);
  const double fdot = -(dev_.damping_n_s_m.y() * a_ + dev_.spring_n_m.y() * v);
  // Grasp deflection Δ with kΔ + bΔ' = f for a linear f.
  const double k = imp_.stiffness_n_m, b = imp_.damping_n_s_m;
  const double delta = f / k - b * fdot / (k * k);
  const Vec3 target(holding_m_, -s + delta, 0.0);
  const Vec3 target_v(0.0, -v + fdot / k, 0.0);
  const Vec3 f_g = k * (target - (pose.position_m + r_ch)) + b * (target_v - v_h);
  // The grasp's torque cancels the moment of f about C on the plan (no rotation).
  const double theta_target = -holding_m_ * f / imp_.rot_stiffness_nm_rad;
  const Mat3 r_target = Eigen::AngleAxisd(theta_target, Vec3::UnitZ()).toRotationMatrix();
  const Eigen::AngleAxisd err(r_target * pose.rotation.transpose());
  const Vec3 tau_g = imp_.rot_stiffness_nm_rad * err.angle() * err.axis() - imp_.rot_damping_nm_s_rad * tw.angular_rad_s;
  last_ = {f_g, tau_g};
  return {f_g, r_ch.cross(f_g) + tau_g};
}

}  // namespace telementor::rendering
