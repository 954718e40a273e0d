#include "telementor/rendering/live_session.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "telementor/error.hpp"

namespace telementor::rendering {

namespace {

using namespace std::chrono_literals;

std::string mm(double m) {
  char b[32];
  std::snprintf(b, sizeof b, "%.1f mm", m * 1e3);
  return b;
}

std::string n_mm(double k_n_m) {
  char b[32];
  std::snprintf(b, sizeof b, "%.3g N/mm", k_n_m / 1e3);
  return b;
}

const LiveConfig& checked(const LiveConfig& c) {
  c.validate();
  return c;
}

SimulatedUser user_of(const LiveConfig& c, std::mt19937_64& rng) {
  SimulatedUser u = draw_user(rng, c.study.population);
  if (c.holding_m != 0.0) u.holding_m = c.holding_m;
  return u;
}

double seconds(core::Nanos t) noexcept { return core::to_seconds(t); }

}  // namespace

void LiveConfig::validate() const {
  study.validate();
  const double k_lin = study.renderer.limits.linear_n_m;
  if (!std::isfinite(stiffness_n_m) || stiffness_n_m <= 0.0 || stiffness_n_m > k_lin)
    throw InvalidArgument("stiffness_n_m: " + n_mm(stiffness_n_m) + " must be > 0 and at most k_max at the distal-stage centre (" +
                          n_mm(k_lin) + ")");
  const double length = study.renderer.scene.stylus_length_m;
  const Population& p = study.population;
  if (holding_m != 0.0) {
    if (!std::isfinite(holding_m) || holding_m <= 0.0 || holding_m >= length)
      throw InvalidArgument("holding_m: " + mm(holding_m) + " is off the stylus (0 to " + mm(length) + ")");
    if (holding_m + p.case1_offset_hi_m > length)
      throw InvalidArgument("holding_m: " + mm(holding_m) + " leaves no room for the Case I taps (up to " + mm(p.case1_offset_hi_m) +
                            " beyond it on a " + mm(length) + " stylus)");
    if (holding_m <= 2.0 * p.case2_margin_m)
      throw InvalidArgument("holding_m: " + mm(holding_m) + " leaves no room for the Case II taps (" + mm(p.case2_margin_m) +
                            " from either end of [0, holding point])");
  }
  if (tap_period < 150ms) throw InvalidArgument("tap_period: must be at least 150 ms (50 ms of approach, the press, a pause)");
  if (press <= 0ns || press > 50ms) throw InvalidArgument("press: must be in (0, 50 ms] (the hand's plan holds 50 ms after contact)");
  for (std::size_t i = 0; i < switches.size(); ++i)
    if (switches[i].at < 0ns || (i > 0 && switches[i].at < switches[i - 1].at))
      throw InvalidArgument("switches: times must be >= 0 and ascending");
}

LiveSession::LiveSession(const LiveConfig& config)
    : config_(checked(config)),
      rng_(draw_stream(config.study.seed, 0xC0FFEE, 0, 3)),
      device_(config.study.device),
      renderer_(config.study.renderer),
      hand_(HandImpedance{}, 0.0, config_.study.device, 0.0, 0.0) {
  user_ = user_of(config_, rng_);
  hand_.set_impedance(user_.hand);
  hand_.replan(user_.holding_m, 0.0, 0.0, 0.0);
  measured_holding_m_ = measured_holding_m(config_.study, user_.holding_m);
  renderer_.set_method(config_.method);
  if (!renderer_.set_stiffness(config_.stiffness_n_m)) throw InvalidArgument("stiffness_n_m: refused by the renderer");
  device_.set_load(&hand_);
  next_tap_at_ = config_.tap_period / 2;
}

void LiveSession::set_method(Method m) noexcept {
  if (m != renderer_.method()) ++counters_.method_changes;
  renderer_.set_method(m);
}

void LiveSession::start_tap(core::Nanos now) noexcept {
  ++counters_.taps;
  const TapCase c = counters_.taps % 2 == 1 ? TapCase::one : TapCase::two;
  tap_ = draw_tap(rng_, config_.study.population, c, user_);
  plan_ = plan_tap(tap_.velocity_m_s, tap_.acceleration_m_s2);
  renderer_.set_ball_centre(ball_under_tap(config_.study.renderer.scene, plan_, tap_.collision_m));
  Twist start;
  start.linear_m_s = Vec3(0.0, -plan_.start_velocity_m_s, 0.0);
  device_.reset(Pose{}, start, now);
  hand_.replan(user_.holding_m, plan_.start_velocity_m_s, plan_.acceleration_m_s2, seconds(now));
  renderer_.reset();
  phase_ = Phase::tap;
  tap_started_ = now;
  touched_ = false;
  next_tap_at_ += config_.tap_period;
}

void LiveSession::lift(core::Nanos now) noexcept {
  device_.reset(Pose{}, Twist{}, now);
  hand_.replan(user_.holding_m, 0.0, 0.0, seconds(now));
  renderer_.reset();
  phase_ = Phase::hold;
}

LiveSample LiveSession::tick(core::Nanos now) noexcept {
  while (next_switch_ < config_.switches.size() && config_.switches[next_switch_].at <= now)
    set_method(config_.switches[next_switch_++].method);
  if (phase_ == Phase::tap) {
    const core::Nanos give_up = core::from_seconds(plan_.lead_s) + 50ms + config_.press;
    if (touched_ ? now - contact_at_ >= config_.press : now - tap_started_ > give_up) {
      if (!touched_) ++counters_.taps_without_contact;
      lift(now);
    }
  }
  if (phase_ == Phase::hold && now >= next_tap_at_) start_tap(now);

  const double dt = ticked_ && now > last_now_ ? seconds(now - last_now_) : 1.0 / config_.study.servo_rate_hz;
  last_now_ = now;
  ticked_ = true;
  device_.begin_frame(now);
  const TickOutput o = renderer_.tick(read_input(device_, measured_holding_m_, dt));
  const std::uint64_t clamps_before = device_.counters().clamped;
  const Wrench sent = device_.write_wrench(o.wrench_tool, o.extra_joint_torque_nm);
  device_.end_frame();

  LiveSample s;
  s.t = now;
  s.tick = counters_.ticks++;
  s.tap = static_cast<std::uint32_t>(counters_.taps);
  s.method = renderer_.method();
  s.tap_case = phase_ == Phase::tap ? static_cast<std::uint8_t>(tap_.tap_case) : 0;
  s.contact = o.contact.touching;
  s.k_clamped = o.k_clamped;
  s.wrench_clamped = device_.counters().clamped != clamps_before;
  s.hp_force_n = -hand_.grasp().force_n;
  s.hp_torque_nm = -hand_.grasp().torque_nm;
  s.depth_m = o.contact.touching ? o.contact.depth_m : 0.0;
  s.k_commanded_n_m = o.k_commanded_n_m;
  s.k_max_n_m = o.k_max_n_m;
  s.sent_force_n = sent.force_n;
  s.sent_torque_nm = sent.torque_nm;

  if (s.contact) {
    ++counters_.contact_ticks;
    if (phase_ == Phase::tap && !touched_) {
      touched_ = true;
      contact_at_ = now;
      ++counters_.taps_by_method[static_cast<std::size_t>(s.method)][s.tap_case == 1 ? 0 : 1];
    }
  }
  counters_.k_clamps += s.k_clamped ? 1 : 0;
  counters_.wrench_clamps += s.wrench_clamped ? 1 : 0;
  counters_.peak_hp_force_n = std::max(counters_.peak_hp_force_n, s.hp_force_n.norm());
  counters_.peak_hp_torque_nm = std::max(counters_.peak_hp_torque_nm, s.hp_torque_nm.norm());
  counters_.peak_sent_force_n = std::max(counters_.peak_sent_force_n, s.sent_force_n.norm());
  counters_.peak_sent_torque_nm = std::max(counters_.peak_sent_torque_nm, s.sent_torque_nm.norm());
  return s;
}

}  // namespace telementor::rendering
