#include "telementor/rendering/renderer.hpp"

#include <cmath>

#include "telementor/error.hpp"

namespace telementor::rendering {

std::string_view to_string(Method m) noexcept {
  switch (m) {
    case Method::none: return "none";
    case Method::direct: return "direct";
    case Method::fixed_origin: return "fixed-origin";
    case Method::variable_stiffness: return "variable-stiffness";
  }
  return "?";
}

std::optional<Method> parse_method(std::string_view name) noexcept {
  for (Method m : kMethods)
    if (to_string(m) == name) return m;
  return std::nullopt;
}

std::string method_list() { return "none, direct, fixed-origin or variable-stiffness"; }

TickInput read_input(SixDofDevice& device, double holding_along_m, double dt_s) noexcept {
  TickInput in;
  in.pose = device.read_pose();
  in.joints = device.read_joints();
  in.twist = device.read_twist();
  in.holding_along_m = holding_along_m;
  in.dt_s = dt_s;
  return in;
}

std::string Compensation::validate() const {
  if (!mass_kg.allFinite() || (mass_kg.array() < 0.0).any()) return "compensation.mass_kg: must be >= 0";
  if (!damping_n_s_m.allFinite() || (damping_n_s_m.array() < 0.0).any()) return "compensation.damping_n_s_m: must be >= 0";
  if (!std::isfinite(gravity_nm) || gravity_nm < 0.0) return "compensation.gravity_nm: must be >= 0";
  if (!std::isfinite(ratio_low) || ratio_low < 1.0) return "compensation.ratio_low: must be >= 1";
  if (!std::isfinite(ratio_high) || ratio_high < 1.0) return "compensation.ratio_high: must be >= 1";
  if (!std::isfinite(ratio_switch_n_m) || ratio_switch_n_m <= 0.0) return "compensation.ratio_switch_n_m: must be > 0";
  if (const std::string e = filter.validate(); !e.empty()) return "compensation.filter: " + e;
  return {};
}

std::string RendererConfig::validate() const {
  if (std::string e = scene.validate(); !e.empty()) return "scene." + e;
  if (std::string e = limits.validate(); !e.empty()) return "device." + e;
  return compensation.validate();
}

namespace {
const RendererConfig& checked(const RendererConfig& c) {
  if (const std::string e = c.validate(); !e.empty()) throw InvalidArgument("renderer: " + e);
  return c;
}
}  // namespace

Renderer::Renderer(const RendererConfig& config) : config_(checked(config)), filter_(config.compensation.filter) {}

bool Renderer::set_stiffness(double k) noexcept {
  if (!std::isfinite(k) || k <= 0.0 || k > config_.limits.linear_n_m) return false;
  k_ = k;
  return true;
}

void Renderer::reset() noexcept { filter_.reset(); }

TickOutput Renderer::tick(const TickInput& in) noexcept {
  TickOutput out;
  ++counters_.ticks;
  filter_.update(in.pose.position_m * 1000.0, in.dt_s);
  if (filter_.initialized()) {
    const predictor::MotionState s = filter_.state();
    out.velocity_m_s = s.velocity_mm_s / 1000.0;
    out.acceleration_m_s2 = s.acceleration_mm_s2 / 1000.0;
  }
  const Compensation& comp = config_.compensation;
  if (method_ == Method::direct) out.extra_joint_torque_nm[0] = comp.gravity_nm * std::sin(in.joints[0]);

  out.contact = collide(config_.scene, in.pose);
  const Contact& c = out.contact;
  out.tap_case = tap_case(c.along_m, in.holding_along_m);
  if (!c.touching) return out;
  ++counters_.contact_ticks;

  const Mat3& r = in.pose.rotation;
  const Vec3 r_cp = c.point_m - in.pose.position_m;
  double k = k_;
  if (method_ == Method::variable_stiffness) {
    const double ratio = k_ <= comp.ratio_switch_n_m ? comp.ratio_low : comp.ratio_high;
    k = variable_stiffness(c.along_m, in.holding_along_m, k_ / ratio, k_);
  }
  out.k_max_n_m = k_max(config_.limits, r.transpose() * r_cp, r.transpose() * c.normal);
  if (k > out.k_max_n_m) {
    k = out.k_max_n_m;
    out.k_clamped = true;
    ++counters_.k_clamps;
  }
  out.k_commanded_n_m = k;
  const Vec3 f = k * c.penetration_m;  // Eq. 4.1
  Wrench w{f, r_cp.cross(f)};          // about the control point (h = 0), world
  if (method_ == Method::fixed_origin && out.tap_case == TapCase::two) {
    const Vec3 r_hp = c.point_m - (in.pose.position_m + in.holding_along_m * in.pose.axis());
    w.torque_nm = r_hp.cross(f);  // Eq. 4.23: F_h written at the control point
  }
  if (method_ == Method::direct) {
    const Vec3 v_point = out.velocity_m_s + in.twist.angular_rad_s.cross(r_cp);
    if (v_point.dot(c.normal) < 0.0) {  // the depth is increasing
      w.force_n += comp.mass_kg.cwiseProduct(out.acceleration_m_s2) + comp.damping_n_s_m.cwiseProduct(out.velocity_m_s);
      out.compensating = true;
    }
  }
  out.wrench_tool = {r.transpose() * w.force_n, r.transpose() * w.torque_nm};
  return out;
}

}  // namespace telementor::rendering
