#include "telementor/rendering/freedom6s.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>

#include "telementor/core/norm_clamp.hpp"
#include "telementor/error.hpp"

namespace telementor::rendering {

namespace {
Mat3 rot_x(double a) { return Eigen::AngleAxisd(a, Vec3::UnitX()).toRotationMatrix(); }
Mat3 rot_y(double a) { return Eigen::AngleAxisd(a, Vec3::UnitY()).toRotationMatrix(); }
Mat3 rot_z(double a) { return Eigen::AngleAxisd(a, Vec3::UnitZ()).toRotationMatrix(); }
double asin_clamped(double x) noexcept { return std::asin(std::clamp(x, -1.0, 1.0)); }
bool finite(const Vec3& v) noexcept { return v.allFinite(); }
double quantize(double x, double q) noexcept { return q > 0.0 ? std::round(x / q) * q : x; }
}  // namespace

Mat3 wrist_rotation(double theta3, double theta4, double theta5) noexcept {
  return rot_y(theta3) * rot_z(theta5) * rot_x(theta4);
}

Vec3 wrist_angles(const Mat3& r) noexcept {
  const double theta5 = asin_clamped(r(1, 0));
  const double theta4 = std::atan2(-r(1, 2), r(1, 1));
  const double theta3 = std::atan2(-r(2, 0), r(0, 0));
  return {theta3, theta4, theta5};
}

Pose forward_kinematics(const Kinematics& k, const Joints& theta) noexcept {
  Pose p;
  p.position_m = Vec3(k.arm_m[1] * std::sin(theta[1]), k.arm_m[2] * std::sin(theta[2]), k.arm_m[0] * std::sin(theta[0]));
  p.rotation = wrist_rotation(theta[3], theta[4], theta[5]);
  return p;
}

Joints inverse_kinematics(const Kinematics& k, const Pose& pose) noexcept {
  Joints t;
  t[0] = asin_clamped(pose.position_m.z() / k.arm_m[0]);
  t[1] = asin_clamped(pose.position_m.x() / k.arm_m[1]);
  t[2] = asin_clamped(pose.position_m.y() / k.arm_m[2]);
  t.tail<3>() = wrist_angles(pose.rotation);
  return t;
}

Mat6 body_jacobian(const Kinematics& k, const Joints& theta, double h_m) noexcept {
  const Mat3 r = wrist_rotation(theta[3], theta[4], theta[5]);
  Mat6 j = Mat6::Zero();
  // Joints 0-2 translate the distal-stage centre (world z, x, y); in the tool frame.
  j.block<3, 1>(0, 0) = r.transpose() * (Vec3::UnitZ() * k.arm_m[0] * std::cos(theta[0]));
  j.block<3, 1>(0, 1) = r.transpose() * (Vec3::UnitX() * k.arm_m[1] * std::cos(theta[1]));
  j.block<3, 1>(0, 2) = r.transpose() * (Vec3::UnitY() * k.arm_m[2] * std::cos(theta[2]));
  const double s4 = std::sin(theta[4]), c4 = std::cos(theta[4]);
  const double s5 = std::sin(theta[5]), c5 = std::cos(theta[5]);
  const Vec3 w3(s5, c5 * c4, -c5 * s4);
  const Vec3 w4(1.0, 0.0, 0.0);
  const Vec3 w5(0.0, s4, c4);
  const Vec3 arm = Vec3::UnitX() * h_m;
  const Vec3* w[3] = {&w3, &w4, &w5};
  for (int i = 0; i < 3; ++i) {
    j.block<3, 1>(0, 3 + i) = w[i]->cross(arm);
    j.block<3, 1>(3, 3 + i) = *w[i];
  }
  return j;
}

Wrench clamp_wrench(const Wrench& w, const WrenchLimits& limits, bool* clamped, bool* non_finite) noexcept {
  Wrench out;
  bool c = false;
  bool nf = false;
  if (!finite(w.force_n) || !finite(w.torque_nm)) {
    nf = true;
  } else {
    out.force_n = core::clamp_norm(w.force_n, limits.force_n, &c);
    out.torque_nm = core::clamp_norm(w.torque_nm, limits.torque_nm, &c);
  }
  if (clamped != nullptr) *clamped = c;
  if (non_finite != nullptr) *non_finite = nf;
  return out;
}

Wrench SixDofDevice::write_wrench(const Wrench& at_control_point_tool, const Joints& extra) noexcept {
  bool clamped = false;
  bool non_finite = false;
  last_ = clamp_wrench(at_control_point_tool, limits_, &clamped, &non_finite);
  ++counters_.writes;
  if (clamped) ++counters_.clamped;
  if (non_finite) ++counters_.non_finite;
  // The extra joint torques are bounded by the same torque limit per joint.
  Joints e = extra;
  for (int i = 0; i < 6; ++i) e[i] = std::isfinite(e[i]) ? std::clamp(e[i], -limits_.torque_nm, limits_.torque_nm) : 0.0;
  do_write_wrench(last_, e);
  return last_;
}

std::string Freedom6SParams::validate() const {
  auto positive3 = [](const Vec3& v) { return v.allFinite() && (v.array() > 0.0).all(); };
  auto nonneg3 = [](const Vec3& v) { return v.allFinite() && (v.array() >= 0.0).all(); };
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!positive3(kinematics.arm_m)) return "arm_m: must be > 0 (m)";
  if (!positive3(mass_kg)) return "mass_kg: must be > 0 (kg)";
  if (!nonneg3(damping_n_s_m)) return "damping_n_s_m: must be >= 0";
  if (!nonneg3(coulomb_n)) return "coulomb_n: must be >= 0";
  if (!nonneg3(spring_n_m)) return "spring_n_m: must be >= 0";
  if (!std::isfinite(gravity_g0_nm) || gravity_g0_nm < 0.0) return "gravity_g0_nm: must be >= 0";
  if (!positive3(rot_inertia_kg_m2)) return "rot_inertia_kg_m2: must be > 0";
  if (!nonneg3(rot_damping_nm_s)) return "rot_damping_nm_s: must be >= 0";
  if (!std::isfinite(position_quantum_m) || position_quantum_m < 0.0) return "position_quantum_m: must be >= 0";
  if (!std::isfinite(angle_quantum_rad) || angle_quantum_rad < 0.0) return "angle_quantum_rad: must be >= 0";
  if (!positive(sim_step_s) || sim_step_s > 1e-3) return "sim_step_s: must be in (0, 0.001] s";
  if (!positive(limits.force_n)) return "force_limit_n: must be > 0";
  if (!positive(limits.torque_nm)) return "torque_limit_nm: must be > 0";
  return {};
}

SimulatedFreedom6S::SimulatedFreedom6S(const Freedom6SParams& params, const Pose& start)
    : SixDofDevice(params.limits), p_(params) {
  if (const std::string e = params.validate(); !e.empty()) throw InvalidArgument("simulated Freedom6S: " + e);
  reset(start, Twist{}, core::Nanos{0});
}

void SimulatedFreedom6S::reset(const Pose& pose, const Twist& twist, core::Nanos now) noexcept {
  pose_ = pose;
  twist_ = twist;
  t_s_ = std::chrono::duration<double>(now).count();
  started_ = true;
  tau_.setZero();
  motor_world_ = Wrench{};
  latch();
  previous_measured_ = measured_;
  measured_twist_ = twist;
}

void SimulatedFreedom6S::step(double dt) noexcept {
  const Vec3& v = twist_.linear_m_s;
  const Vec3& w = twist_.angular_rad_s;
  Wrench load;
  if (load_ != nullptr) load = load_->wrench_at_control_point(t_s_, pose_, twist_);
  const double theta0 = asin_clamped(pose_.position_m.z() / p_.kinematics.arm_m[0]);
  // Joint 0's gravity (Eq. 4.14: holding it takes +G0 sin θ0, so gravity pulls -G0 sin θ0),
  // as a force at the distal-stage centre along world z.
  const double gravity_z = -p_.gravity_g0_nm * std::sin(theta0) / (p_.kinematics.arm_m[0] * std::cos(theta0));
  Vec3 f = motor_world_.force_n + load.force_n - p_.damping_n_s_m.cwiseProduct(v) -
           p_.spring_n_m.cwiseProduct(pose_.position_m);
  for (int i = 0; i < 3; ++i) f[i] -= p_.coulomb_n[i] * std::tanh(v[i] / 1e-3);
  f.z() += gravity_z;
  const Mat3& r = pose_.rotation;
  const Vec3 w_tool = r.transpose() * w;
  const Vec3 tau_tool =
      r.transpose() * (motor_world_.torque_nm + load.torque_nm) - p_.rot_damping_nm_s.cwiseProduct(w_tool);
  const Vec3 wdot_tool = tau_tool.cwiseQuotient(p_.rot_inertia_kg_m2);
  twist_.linear_m_s += f.cwiseQuotient(p_.mass_kg) * dt;
  pose_.position_m += twist_.linear_m_s * dt;
  twist_.angular_rad_s += r * wdot_tool * dt;
  const Vec3 dphi = twist_.angular_rad_s * dt;
  const double angle = dphi.norm();
  if (angle > 0.0) {
    Eigen::Quaterniond q(Eigen::AngleAxisd(angle, dphi / angle) * Eigen::Quaterniond(r));
    q.normalize();
    pose_.rotation = q.toRotationMatrix();
  }
  t_s_ += dt;
}

void SimulatedFreedom6S::do_begin_frame(core::Nanos now) noexcept {
  const double t = std::chrono::duration<double>(now).count();
  const double dt_frame = t - t_s_;
  if (dt_frame > 0.0) {
    const int n = std::max(1, static_cast<int>(std::ceil(dt_frame / p_.sim_step_s - 1e-9)));
    const double h = dt_frame / n;
    for (int i = 0; i < n; ++i) step(h);
    frame_dt_s_ = dt_frame;
  }
  t_s_ = t;
  previous_measured_ = measured_;
  latch();
  measured_twist_.linear_m_s = (measured_.position_m - previous_measured_.position_m) / frame_dt_s_;
  const Eigen::AngleAxisd d(measured_.rotation * previous_measured_.rotation.transpose());
  measured_twist_.angular_rad_s = d.axis() * d.angle() / frame_dt_s_;
}

void SimulatedFreedom6S::latch() noexcept {
  for (int i = 0; i < 3; ++i) measured_.position_m[i] = quantize(pose_.position_m[i], p_.position_quantum_m);
  const Vec3 a = wrist_angles(pose_.rotation);
  measured_.rotation = wrist_rotation(quantize(a[0], p_.angle_quantum_rad), quantize(a[1], p_.angle_quantum_rad),
                                      quantize(a[2], p_.angle_quantum_rad));
}

Joints SimulatedFreedom6S::do_read_joints() noexcept { return inverse_kinematics(p_.kinematics, measured_); }

void SimulatedFreedom6S::do_write_wrench(const Wrench& clamped, const Joints& extra) noexcept {
  // Eq. 4.2 with the encoders' θ (what a driver has), then the motors' torques act through
  // the true configuration.
  const Mat6 j_measured = body_jacobian(p_.kinematics, do_read_joints(), 0.0);
  tau_ = j_measured.transpose() * clamped.stacked() + extra;
  const Mat6 j_true = body_jacobian(p_.kinematics, inverse_kinematics(p_.kinematics, pose_), 0.0);
  const Vec6 body = j_true.transpose().partialPivLu().solve(tau_);
  motor_world_.force_n = pose_.rotation * body.head<3>();
  motor_world_.torque_nm = pose_.rotation * body.tail<3>();
}

}  // namespace telementor::rendering
