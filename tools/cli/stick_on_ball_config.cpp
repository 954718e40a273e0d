#include "stick_on_ball_config.hpp"

#include <cmath>

#include "telementor/core/duration.hpp"
#include "telementor/error.hpp"

namespace telementor::cli {

namespace {

namespace r = telementor::rendering;
using hrtc::YamlMap;

/// [lo, hi] with min ≤ lo ≤ hi ≤ max, scaled by `scale` into SI.
void range(YamlMap& m, const char* key, double& lo, double& hi, double min, double max, const char* unit, double scale = 1.0) {
  YAML::Node n = m.find(key);
  if (!n) return;
  if (!n.IsSequence() || n.size() != 2) m.fail(n, std::string("expected [lo, hi] in ") + unit + ", got " + YamlMap::describe(n), key);
  const double a = m.to_number(n[0], m.dotted(key), unit), b = m.to_number(n[1], m.dotted(key), unit);
  if (!(a >= min && b <= max && a <= b))
    m.fail(n, "expected " + std::to_string(min) + " <= lo <= hi <= " + std::to_string(max) + " " + unit, key);
  lo = a * scale;
  hi = b * scale;
}

void vec3_scaled(YamlMap& m, const char* key, r::Vec3& out, double lo, double hi, const char* unit, double scale) {
  Eigen::Vector3d v = out / scale;
  m.vec3(key, v, lo, hi, unit);
  out = v * scale;
}

void duration_s(YamlMap& m, const char* key, double& out_s, double min_s, double max_s) {
  YAML::Node n = m.find(key);
  if (!n) return;
  std::string why;
  const auto d = n.IsScalar() ? core::parse_duration(n.Scalar(), {}, &why) : std::nullopt;
  if (!d) m.fail(n, "expected a duration (" + std::string(core::duration_forms()) + ")" + (why.empty() ? "" : ": " + why), key);
  const double s = std::chrono::duration<double>(*d).count();
  if (s < min_s || s > max_s) m.fail(n, "must be in [" + std::to_string(min_s) + ", " + std::to_string(max_s) + "] s", key);
  out_s = s;
}

void seed(YamlMap& m, const char* key, std::uint64_t& out) { m.unsigned64(key, out); }

void read_scene(YamlMap& top, r::StudyConfig& c) {
  YamlMap m = top.map("scene");
  r::StickOnBall& s = c.renderer.scene;
  double length_mm = s.stylus_length_m * 1e3, radius_mm = s.capsule_radius_m * 1e3, ball_mm = s.ball_radius_m * 1e3;
  m.positive("stylus_length_mm", length_mm, 1000.0, "mm");
  m.number("capsule_radius_mm", radius_mm, 0.0, 50.0, "mm");
  m.positive("ball_radius_mm", ball_mm, 1000.0, "mm");
  m.done();
  s.stylus_length_m = length_mm * 1e-3;
  s.capsule_radius_m = radius_mm * 1e-3;
  s.ball_radius_m = ball_mm * 1e-3;
}

void read_device(YamlMap& top, r::StudyConfig& c) {
  YamlMap m = top.map("device");
  r::Freedom6SParams& d = c.device;
  vec3_scaled(m, "arm_mm", d.kinematics.arm_m, 1.0, 2000.0, "mm", 1e-3);
  m.vec3("mass_kg", d.mass_kg, 1e-4, 100.0, "kg");
  m.vec3("damping_n_s_m", d.damping_n_s_m, 0.0, 1e3, "N·s/m");
  m.vec3("coulomb_n", d.coulomb_n, 0.0, 100.0, "N");
  vec3_scaled(m, "spring_n_mm", d.spring_n_m, 0.0, 100.0, "N/mm", 1e3);
  m.number("gravity_g0_nm", d.gravity_g0_nm, 0.0, 100.0, "N·m");
  m.vec3("rot_inertia_kg_m2", d.rot_inertia_kg_m2, 1e-9, 1.0, "kg·m²");
  m.vec3("rot_damping_nm_s_rad", d.rot_damping_nm_s, 0.0, 10.0, "N·m·s/rad");
  double pq_mm = d.position_quantum_m * 1e3;
  m.number("position_quantum_mm", pq_mm, 0.0, 1.0, "mm");
  d.position_quantum_m = pq_mm * 1e-3;
  m.number("angle_quantum_rad", d.angle_quantum_rad, 0.0, 0.1, "rad");
  m.positive("force_limit_n", d.limits.force_n, 100.0, "N");
  m.positive("torque_limit_nm", d.limits.torque_nm, 10.0, "N·m");
  double lin = c.renderer.limits.linear_n_m / 1e3;
  m.positive("linear_stiffness_n_mm", lin, 100.0, "N/mm");
  c.renderer.limits.linear_n_m = lin * 1e3;
  YamlMap a = m.map("angular_stiffness_nm_rad");
  a.positive("pitch", c.renderer.limits.pitch_nm_rad, 1e3, "N·m/rad");
  a.positive("roll", c.renderer.limits.roll_nm_rad, 1e3, "N·m/rad");
  a.positive("yaw", c.renderer.limits.yaw_nm_rad, 1e3, "N·m/rad");
  a.done();
  m.done();
}

void read_compensation(YamlMap& top, r::StudyConfig& c) {
  YamlMap m = top.map("compensation");
  r::Compensation& k = c.renderer.compensation;
  m.vec3("mass_kg", k.mass_kg, 0.0, 100.0, "kg");
  m.vec3("damping_n_s_m", k.damping_n_s_m, 0.0, 1e3, "N·s/m");
  m.number("gravity_nm", k.gravity_nm, 0.0, 10.0, "N·m");
  m.number("ratio_low", k.ratio_low, 1.0, 100.0);
  m.number("ratio_high", k.ratio_high, 1.0, 100.0);
  double sw = k.ratio_switch_n_m / 1e3;
  m.positive("ratio_switch_n_mm", sw, 100.0, "N/mm");
  k.ratio_switch_n_m = sw * 1e3;
  YamlMap f = m.map("filter");
  f.positive("resolution_mm", k.filter.resolution_mm, 10.0, "mm");
  f.positive("sigma_min_mm_s3", k.filter.sigma_min, 1e9, "mm/s³");
  f.positive("sigma_max_mm_s3", k.filter.sigma_max, 1e9, "mm/s³");
  f.number("sigma_step_mm_s3", k.filter.sigma_step, 0.0, 1e9, "mm/s³");
  f.done();
  if (k.filter.sigma_max < k.filter.sigma_min) f.fail(f.find("sigma_max_mm_s3"), "must be >= sigma_min_mm_s3", "sigma_max_mm_s3");
  m.done();
}

void read_users(YamlMap& top, r::StudyConfig& c) {
  YamlMap m = top.map("users");
  r::Population& p = c.population;
  m.integer("count", p.users, 1, 100000);
  range(m, "stiffness_n_mm", p.stiffness_lo_n_m, p.stiffness_hi_n_m, 1e-3, 100.0, "N/mm", 1e3);
  range(m, "damping_n_s_m", p.damping_lo_n_s_m, p.damping_hi_n_s_m, 1e-3, 1e3, "N·s/m");
  range(m, "rot_stiffness_nm_rad", p.rot_stiffness_lo_nm_rad, p.rot_stiffness_hi_nm_rad, 1e-4, 100.0, "N·m/rad");
  range(m, "rot_damping_nm_s_rad", p.rot_damping_lo_nm_s_rad, p.rot_damping_hi_nm_s_rad, 1e-5, 10.0, "N·m·s/rad");
  range(m, "holding_mm", p.holding_lo_m, p.holding_hi_m, 1.0, 2000.0, "mm", 1e-3);
  range(m, "velocity_m_s", p.velocity_lo_m_s, p.velocity_hi_m_s, 1e-3, 10.0, "m/s");
  range(m, "acceleration_m_s2", p.acceleration_lo_m_s2, p.acceleration_hi_m_s2, 1e-3, 1000.0, "m/s²");
  range(m, "case1_offset_mm", p.case1_offset_lo_m, p.case1_offset_hi_m, 0.1, 1000.0, "mm", 1e-3);
  double margin_mm = p.case2_margin_m * 1e3;
  m.positive("case2_margin_mm", margin_mm, 1000.0, "mm");
  p.case2_margin_m = margin_mm * 1e-3;
  m.integer("taps_per_case", p.taps_per_case, 1, 1000);
  m.positive("jnd_force", p.jnd_force, 10.0);
  m.positive("jnd_torque", p.jnd_torque, 10.0);
  m.number("jnd_spread", p.jnd_spread, 0.0, 5.0);
  m.positive("slight_jnd", p.slight_jnd, 100.0);
  m.positive("clear_jnd", p.clear_jnd, 100.0);
  // The holding point must leave room on the stylus for the Case I collision points.
  if (p.holding_hi_m + p.case1_offset_hi_m > c.renderer.scene.stylus_length_m + 1e-12)
    m.fail(m.find("holding_mm"),
           "the holding point plus the Case I offset (" + std::to_string((p.holding_hi_m + p.case1_offset_hi_m) * 1e3) +
               " mm) is off the stylus (scene.stylus_length_mm = " + std::to_string(c.renderer.scene.stylus_length_m * 1e3) + ")",
           "holding_mm");
  if (2 * p.case2_margin_m >= p.holding_lo_m)
    m.fail(m.find("case2_margin_mm"), "twice the margin must be below the lowest holding point", "case2_margin_mm");
  if (p.clear_jnd <= p.slight_jnd) m.fail(m.find("clear_jnd"), "must exceed slight_jnd", "clear_jnd");
  m.done();
}

void read_study(YamlMap& top, r::StudyConfig& c) {
  YamlMap m = top.map("study");
  if (YAML::Node n = m.find("stiffness_n_mm")) {
    if (!n.IsSequence() || n.size() == 0) m.fail(n, "expected a list of stiffness levels in N/mm", "stiffness_n_mm");
    c.stiffness_n_m.clear();
    for (const YAML::Node& e : n) {
      const double k = m.to_number(e, m.dotted("stiffness_n_mm"), "N/mm");
      if (!(k > 0.0)) m.fail(e, "a stiffness must be > 0 N/mm, got " + YamlMap::describe(e), "stiffness_n_mm");
      if (k * 1e3 > c.renderer.limits.linear_n_m)
        m.fail(e, YamlMap::describe(e) + " N/mm is above k_max at the distal-stage centre (device.linear_stiffness_n_mm = " +
                      std::to_string(c.renderer.limits.linear_n_m / 1e3) + ")",
               "stiffness_n_mm");
      c.stiffness_n_m.push_back(k * 1e3);
    }
  }
  if (YAML::Node n = m.find("methods")) {
    if (!n.IsSequence() || n.size() == 0) m.fail(n, "expected a list of methods (" + r::method_list() + ")", "methods");
    c.methods.clear();
    for (const YAML::Node& e : n) {
      const auto method = e.IsScalar() ? r::parse_method(e.Scalar()) : std::nullopt;
      if (!method) m.fail(e, "unknown method " + YamlMap::describe(e) + " (expected " + r::method_list() + ")", "methods");
      c.methods.push_back(*method);
    }
  }
  m.number("servo_rate_hz", c.servo_rate_hz, 100.0, 10000.0, "Hz");
  duration_s(m, "window", c.window_s, 1e-3, 0.1);
  double hq_mm = c.holding_quantum_m * 1e3;
  m.number("holding_quantum_mm", hq_mm, 0.0, 10.0, "mm");
  c.holding_quantum_m = hq_mm * 1e-3;
  seed(m, "seed", c.seed);
  m.done();
}

void read_joint(YamlMap& top, const char* key, r::JointParams& j) {
  YamlMap m = top.map(key);
  m.positive("inertia_kg_m2", j.inertia_kg_m2, 10.0, "kg·m²");
  m.number("damping_nm_s_rad", j.damping_nm_s, 0.0, 10.0, "N·m·s/rad");
  m.number("stiffness_nm_rad", j.stiffness_nm_rad, 0.0, 100.0, "N·m/rad");
  m.number("coulomb_nm", j.coulomb_nm, 0.0, 10.0, "N·m");
  m.done();
}

void read_identify(YamlMap& top, IdentifyConfig& c) {
  YamlMap m = top.map("identify");
  read_joint(m, "joint1", c.joint1);
  read_joint(m, "joint2", c.joint2);
  duration_s(m, "excitation", c.joint.duration_s, 1.0, 600.0);
  duration_s(m, "settle", c.settle_s, 0.0, 600.0);
  if (c.settle_s >= c.joint.duration_s) m.fail(m.find("settle"), "must be shorter than identify.excitation", "settle");
  m.positive("sample_rate_hz", c.joint.sample_rate_hz, 1e5, "Hz");
  m.positive("encoder_quantum_rad", c.joint.encoder_quantum_rad, 0.1, "rad");
  m.number("torque_noise_nm", c.joint.torque_noise_nm, 0.0, 1.0, "N·m");
  double arm_mm = c.arm_m * 1e3;
  m.positive("arm_mm", arm_mm, 2000.0, "mm");
  c.arm_m = arm_mm * 1e-3;
  YamlMap g = m.map("gravity");
  g.number("g0_nm", c.gravity.g0_nm, 0.0, 100.0, "N·m");
  g.positive("inertia_kg_m2", c.gravity.inertia_kg_m2, 10.0, "kg·m²");
  g.number("coulomb_nm", c.gravity.coulomb_nm, 0.0, 10.0, "N·m");
  g.positive("range_rad", c.gravity.range_rad, 1.5, "rad");
  g.positive("step_rad", c.gravity.step_rad, 1.0, "rad");
  g.done();
  seed(m, "seed", c.seed);
  m.done();
}

}  // namespace

StickOnBallConfig load_stick_on_ball(const std::filesystem::path& path, const std::vector<hrtc::ConfigOverride>& overrides) {
  StickOnBallConfig c;
  c.source = path.empty() ? std::string("(defaults)") : path.string();
  YAML::Node root = path.empty() ? YAML::Node(YAML::NodeType::Map) : hrtc::parse_yaml(hrtc::read_text_file(path), c.source);
  if (!root || root.IsNull()) root = YAML::Node(YAML::NodeType::Map);
  if (!root.IsMap()) throw ConfigError(c.source, 1, 1, "", "expected a mapping (key: value lines) at the top");
  hrtc::apply_config_overrides(root, overrides);
  try {
    YamlMap top(root, "", c.source);
    top.string("description", c.source);  // free text, ignored
    c.source = path.empty() ? std::string("(defaults)") : path.string();
    read_scene(top, c.study);
    read_device(top, c.study);
    read_compensation(top, c.study);
    read_users(top, c.study);
    read_study(top, c.study);
    read_identify(top, c.identify);
    top.done();
  } catch (const ConfigError& e) {
    hrtc::rethrow_for_overrides(e, overrides);
  }
  try {
    c.study.validate();
  } catch (const InvalidArgument& e) {
    throw ConfigError(c.source, 0, 0, "", e.what());
  }
  return c;
}

}  // namespace telementor::cli
