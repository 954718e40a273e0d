#include "telementor/rendering/study.hpp"

#include <algorithm>
#include <cmath>
#include <random>

#include "telementor/error.hpp"

namespace telementor::rendering {

namespace {

double slope(const std::vector<double>& t, const std::vector<double>& x) {
  const auto n = static_cast<double>(t.size());
  double st = 0, sx = 0, stt = 0, stx = 0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    st += t[i];
    sx += x[i];
    stt += t[i] * t[i];
    stx += t[i] * x[i];
  }
  const double den = n * stt - st * st;
  return den > 0 ? (n * stx - st * sx) / den : 0.0;
}

double log_normal_95(std::mt19937_64& rng, double lo, double hi) {
  const double mu = 0.5 * (std::log(lo) + std::log(hi));
  const double sigma = (std::log(hi) - std::log(lo)) / (2.0 * 1.959964);
  return std::exp(std::normal_distribution<double>(mu, sigma)(rng));
}

double uniform(std::mt19937_64& rng, double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); }

}  // namespace

std::mt19937_64 draw_stream(std::uint64_t seed, std::uint64_t a, std::uint64_t b, std::uint64_t c) {
  std::seed_seq seq{static_cast<std::uint32_t>(seed), static_cast<std::uint32_t>(seed >> 32), static_cast<std::uint32_t>(a),
                    static_cast<std::uint32_t>(b), static_cast<std::uint32_t>(c)};
  return std::mt19937_64(seq);
}

SimulatedUser draw_user(std::mt19937_64& rng, const Population& pop) noexcept {
  SimulatedUser u;
  u.hand = {uniform(rng, pop.stiffness_lo_n_m, pop.stiffness_hi_n_m), uniform(rng, pop.damping_lo_n_s_m, pop.damping_hi_n_s_m),
            uniform(rng, pop.rot_stiffness_lo_nm_rad, pop.rot_stiffness_hi_nm_rad),
            uniform(rng, pop.rot_damping_lo_nm_s_rad, pop.rot_damping_hi_nm_s_rad)};
  u.holding_m = uniform(rng, pop.holding_lo_m, pop.holding_hi_m);
  return u;
}

TapSpec draw_tap(std::mt19937_64& rng, const Population& pop, TapCase tap_case, const SimulatedUser& user) noexcept {
  TapSpec s;
  s.tap_case = tap_case;
  s.holding_m = user.holding_m;
  s.hand = user.hand;
  s.velocity_m_s = log_normal_95(rng, pop.velocity_lo_m_s, pop.velocity_hi_m_s);
  s.acceleration_m_s2 = log_normal_95(rng, pop.acceleration_lo_m_s2, pop.acceleration_hi_m_s2);
  s.collision_m = tap_case == TapCase::one ? user.holding_m + uniform(rng, pop.case1_offset_lo_m, pop.case1_offset_hi_m)
                                           : uniform(rng, pop.case2_margin_m, user.holding_m - pop.case2_margin_m);
  return s;
}

double measured_holding_m(const StudyConfig& c, double holding_m) noexcept {
  return c.holding_quantum_m > 0 ? std::round(holding_m / c.holding_quantum_m) * c.holding_quantum_m : holding_m;
}

std::string Population::validate(double stylus_length_m) const {
  auto range = [](double lo, double hi) { return std::isfinite(lo) && std::isfinite(hi) && lo > 0.0 && hi >= lo; };
  if (users < 1 || users > 100000) return "users: must be in [1, 100000]";
  if (!range(stiffness_lo_n_m, stiffness_hi_n_m)) return "hand stiffness range: need 0 < lo <= hi";
  if (!range(damping_lo_n_s_m, damping_hi_n_s_m)) return "hand damping range: need 0 < lo <= hi";
  if (!range(rot_stiffness_lo_nm_rad, rot_stiffness_hi_nm_rad)) return "hand rotational stiffness range: need 0 < lo <= hi";
  if (!range(rot_damping_lo_nm_s_rad, rot_damping_hi_nm_s_rad)) return "hand rotational damping range: need 0 < lo <= hi";
  if (!range(holding_lo_m, holding_hi_m)) return "holding point range: need 0 < lo <= hi";
  if (holding_hi_m + case1_offset_hi_m > stylus_length_m)
    return "holding point: holding_hi_m + case1_offset_hi_m must be on the stylus (<= stylus_length_m = " +
           std::to_string(stylus_length_m) + " m)";
  if (!range(velocity_lo_m_s, velocity_hi_m_s) || velocity_hi_m_s == velocity_lo_m_s) return "velocity range: need 0 < lo < hi";
  if (!range(acceleration_lo_m_s2, acceleration_hi_m_s2) || acceleration_hi_m_s2 == acceleration_lo_m_s2)
    return "acceleration range: need 0 < lo < hi";
  if (!range(case1_offset_lo_m, case1_offset_hi_m)) return "case1 offset range: need 0 < lo <= hi";
  if (!(case2_margin_m > 0) || 2 * case2_margin_m >= holding_lo_m) return "case2_margin_m: need 0 < 2 margin < holding_lo_m";
  if (taps_per_case < 1 || taps_per_case > 1000) return "taps_per_case: must be in [1, 1000]";
  if (!(jnd_force > 0) || !(jnd_torque > 0)) return "jnd: must be > 0";
  if (!(jnd_spread >= 0)) return "jnd_spread: must be >= 0";
  if (!(slight_jnd > 0) || !(clear_jnd > slight_jnd)) return "bands: need 0 < slight_jnd < clear_jnd";
  return {};
}

void StudyConfig::validate() const {
  if (const std::string e = device.validate(); !e.empty()) throw InvalidArgument("device." + e);
  if (const std::string e = renderer.validate(); !e.empty()) throw InvalidArgument(e);
  if (const std::string e = population.validate(renderer.scene.stylus_length_m); !e.empty()) throw InvalidArgument("population." + e);
  if (stiffness_n_m.empty()) throw InvalidArgument("study.stiffness_n_mm: needs at least one level");
  for (double k : stiffness_n_m)
    if (!std::isfinite(k) || k <= 0.0 || k > renderer.limits.linear_n_m)
      throw InvalidArgument("study.stiffness_n_mm: " + std::to_string(k / 1000.0) + " N/mm must be > 0 and at most k_max " +
                            std::to_string(renderer.limits.linear_n_m / 1000.0) + " N/mm");
  if (methods.empty()) throw InvalidArgument("study.methods: needs at least one method");
  if (!(servo_rate_hz >= 100.0 && servo_rate_hz <= 10000.0)) throw InvalidArgument("study.servo_rate_hz: must be in [100, 10000]");
  if (!(window_s * servo_rate_hz >= 3.0) || window_s > 0.1) throw InvalidArgument("study.window_s: needs >= 3 servo ticks and <= 0.1 s");
  if (!(holding_quantum_m >= 0.0)) throw InvalidArgument("study.holding_quantum_m: must be >= 0");
}

TapResult simulate_tap(const StudyConfig& c, Method m, double stiffness, const TapSpec& tap, TapTrace* trace, double trace_after_s) {
  TapResult out;
  const double dt = 1.0 / c.servo_rate_hz;
  const TapPlan plan = plan_tap(tap.velocity_m_s, tap.acceleration_m_s2);
  const double t_pre = plan.lead_s, v0 = plan.start_velocity_m_s;
  RendererConfig rc = c.renderer;
  rc.scene.ball_centre_m = ball_under_tap(rc.scene, plan, tap.collision_m);
  Renderer renderer(rc);
  renderer.set_method(m);
  if (!renderer.set_stiffness(stiffness)) throw InvalidArgument("stiffness " + std::to_string(stiffness) + " N/m refused");
  SimulatedFreedom6S dev(c.device);
  PinchHand hand(tap.hand, tap.holding_m, c.device, v0, tap.acceleration_m_s2);
  dev.set_load(&hand);
  Twist start;
  start.linear_m_s = Vec3(0.0, -v0, 0.0);
  dev.reset(Pose{}, start, core::Nanos{0});
  const double measured_holding = measured_holding_m(c, tap.holding_m);

  const double end_s = t_pre + 0.05 + std::max(c.window_s, trace_after_s);
  const auto ticks = static_cast<long>(std::ceil(end_s / dt));
  long contact_tick = -1;
  Vec3 n = Vec3::UnitY(), u = Vec3::UnitZ();
  double lever = 0.0;
  std::vector<double> wt, wf, wtau;
  std::vector<double> pre_t, pre_c;
  std::vector<Vec3> pre_f, pre_tau;  // raw, projected once the contact's normal is known
  for (long k = 0; k <= ticks; ++k) {
    const double t = static_cast<double>(k) * dt;
    dev.begin_frame(std::chrono::duration_cast<core::Nanos>(std::chrono::duration<double>(t)));
    const TickOutput o = renderer.tick(read_input(dev, measured_holding, dt));
    if (contact_tick < 0 && o.contact.touching) {
      contact_tick = k;
      n = o.contact.normal;
      const Pose& p = dev.true_pose();
      const Vec3 r_cp = o.contact.point_m - p.position_m;
      const Vec3 r_hp = o.contact.point_m - (p.position_m + tap.holding_m * p.axis());
      lever = r_hp.norm();
      const Vec3 axis = r_hp.cross(n);
      u = axis.norm() > 0 ? Vec3(axis.normalized()) : Vec3::UnitZ();
      out.incoming_m_s = -(dev.true_twist().linear_m_s + dev.true_twist().angular_rad_s.cross(r_cp)).dot(n);
      out.contact = true;
    }
    // The felt wrench: what the stylus exerts on the fingers, minus the grasp's.
    const double felt_f = -hand.grasp().force_n.dot(n);
    const double felt_tau = -hand.grasp().torque_nm.dot(u);
    const double rel = contact_tick >= 0 ? static_cast<double>(k - contact_tick) * dt : -1.0;
    if (contact_tick >= 0 && rel <= c.window_s + 1e-9) {
      wt.push_back(rel);
      wf.push_back(felt_f);
      wtau.push_back(felt_tau);
    }
    if (trace != nullptr) {
      pre_t.push_back(t);
      pre_f.push_back(-hand.grasp().force_n);
      pre_tau.push_back(-hand.grasp().torque_nm);
      pre_c.push_back(o.contact.touching ? o.k_commanded_n_m * o.contact.depth_m : 0.0);
    }
    dev.write_wrench(o.wrench_tool, o.extra_joint_torque_nm);
    dev.end_frame();
    if (contact_tick >= 0 && rel >= std::max(c.window_s, trace != nullptr ? trace_after_s : 0.0)) break;
  }
  out.k_clamps = renderer.counters().k_clamps;
  out.wrench_clamps = dev.counters().clamped;
  if (!out.contact) return out;
  out.force_rate_n_s = slope(wt, wf);
  out.torque_rate_nm_s = slope(wt, wtau);
  const double v = std::max(out.incoming_m_s, 1e-6);
  out.force_hardness_n_m = out.force_rate_n_s / v;
  out.torque_hardness_n_m = lever > 0 ? out.torque_rate_nm_s / (v * lever) : 0.0;
  if (trace != nullptr) {
    const double t_c = static_cast<double>(contact_tick) * dt;
    trace->t_s.clear();
    trace->force_n.clear();
    trace->torque_nm.clear();
    trace->contact_force_n.clear();
    for (std::size_t i = 0; i < pre_t.size(); ++i) {
      if (pre_t[i] < t_c - 0.03) continue;
      trace->t_s.push_back(pre_t[i] - t_c);
      trace->force_n.push_back(pre_f[i].dot(n));
      trace->torque_nm.push_back(pre_tau[i].dot(u));
      trace->contact_force_n.push_back(pre_c[i]);
    }
  }
  return out;
}

char letter(Rating r) noexcept { return static_cast<char>('A' + static_cast<int>(r)); }

int score(Rating r) noexcept {
  switch (r) {
    case Rating::A:
    case Rating::E: return 1;
    case Rating::B:
    case Rating::D: return 2;
    case Rating::C: return 3;
  }
  return 0;
}

std::array<std::array<int, 5>, 4> thesis_table_4_4() {
  return {{{0, 0, 3, 9, 48}, {0, 2, 30, 24, 4}, {0, 2, 20, 19, 19}, {0, 0, 28, 25, 7}}};
}

StudyResult run_study(const StudyConfig& c) {
  c.validate();
  const Population& pop = c.population;
  StudyResult result;
  result.counts.assign(c.methods.size(), {0, 0, 0, 0, 0});
  result.mean_score.assign(c.methods.size(), std::vector<double>(c.stiffness_n_m.size(), 0.0));
  for (int user = 0; user < pop.users; ++user) {
    std::mt19937_64 urng = draw_stream(c.seed, static_cast<std::uint64_t>(user), 0xFFFF, 1);
    const SimulatedUser who = draw_user(urng, pop);
    const double holding = who.holding_m;
    std::normal_distribution<double> spread(0.0, pop.jnd_spread);
    const double jnd_f = pop.jnd_force * std::exp(spread(urng));
    const double jnd_t = pop.jnd_torque * std::exp(spread(urng));
    for (std::size_t li = 0; li < c.stiffness_n_m.size(); ++li) {
      const double level = c.stiffness_n_m[li];
      // The same taps for every method (common random numbers): the methods differ, the user does not.
      std::mt19937_64 trng = draw_stream(c.seed, static_cast<std::uint64_t>(user), li, 2);
      std::vector<TapSpec> taps;
      for (int cs = 0; cs < 2; ++cs)
        for (int i = 0; i < pop.taps_per_case; ++i) taps.push_back(draw_tap(trng, pop, cs == 0 ? TapCase::one : TapCase::two, who));
      for (std::size_t mi = 0; mi < c.methods.size(); ++mi) {
        Trial tr;
        tr.user = user + 1;
        tr.stiffness_n_m = level;
        tr.method = c.methods[mi];
        tr.holding_m = holding;
        std::array<double, 2> log_f{0, 0}, log_t{0, 0}, vin{0, 0};
        for (const TapSpec& s : taps) {
          const TapResult r = simulate_tap(c, tr.method, level, s);
          if (!r.contact) throw RunError("hardness study: a simulated tap never reached the ball (user " + std::to_string(user + 1) + ")");
          const int ci = s.tap_case == TapCase::one ? 0 : 1;
          // A cue that runs the wrong way (or not at all) reads as almost no hardness.
          const double floor = 1e-3 * level;
          log_f[ci] += std::log(std::max(r.force_hardness_n_m, floor));
          log_t[ci] += std::log(std::max(r.torque_hardness_n_m, floor));
          vin[ci] += r.incoming_m_s;
          tr.k_clamps += r.k_clamps;
        }
        for (int ci = 0; ci < 2; ++ci) {
          tr.force_hardness_n_m[ci] = std::exp(log_f[ci] / pop.taps_per_case);
          tr.torque_hardness_n_m[ci] = std::exp(log_t[ci] / pop.taps_per_case);
          tr.incoming_m_s[ci] = vin[ci] / pop.taps_per_case;
        }
        tr.z_force = std::log(tr.force_hardness_n_m[1] / tr.force_hardness_n_m[0]) / std::log1p(jnd_f);
        tr.z_torque = std::log(tr.torque_hardness_n_m[1] / tr.torque_hardness_n_m[0]) / std::log1p(jnd_t);
        tr.z = 0.5 * (tr.z_force + tr.z_torque);
        const double a = std::abs(tr.z);
        tr.rating = a < pop.slight_jnd ? Rating::C
                    : a < pop.clear_jnd ? (tr.z > 0 ? Rating::B : Rating::D)
                                        : (tr.z > 0 ? Rating::A : Rating::E);
        ++result.counts[mi][static_cast<std::size_t>(tr.rating)];
        result.mean_score[mi][li] += score(tr.rating);
        result.trials.push_back(tr);
      }
    }
  }
  for (auto& row : result.mean_score)
    for (double& v : row) v /= pop.users;
  return result;
}

}  // namespace telementor::rendering
