#include "telementor/error.hpp"
#include "telementor/hrtc/controller.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "telementor/hrtc/estimator.hpp"

namespace telementor::hrtc {

GainSchedule::GainSchedule(std::vector<GainPoint> rows) : rows_(std::move(rows)) {
  if (rows_.empty()) throw InvalidArgument("gain schedule: needs at least one row");
  for (std::size_t i = 0; i < rows_.size(); ++i) {
    const GainPoint& r = rows_[i];
    const std::string where = "gain schedule row " + std::to_string(i) + ": ";
    if (!std::isfinite(r.delay_ms) || r.delay_ms < 0.0) throw InvalidArgument(where + "delay_ms must be >= 0");
    if (!(r.gains.kp_n_mm >= 0.0) || !std::isfinite(r.gains.kp_n_mm))
      throw InvalidArgument(where + "kp_n_mm must be finite and >= 0");
    if (!(r.gains.kd_n_s_mm >= 0.0) || !std::isfinite(r.gains.kd_n_s_mm))
      throw InvalidArgument(where + "kd_n_s_mm must be finite and >= 0");
    if (i > 0 && !(r.delay_ms > rows_[i - 1].delay_ms))
      throw InvalidArgument(where + "delay_ms must increase from row to row");
  }
}

GainSchedule::GainSchedule()
    : GainSchedule({{0.0, {0.2, 0.0032}},
                    {20.0, {0.16, 0.0026}},
                    {40.0, {0.12, 0.0019}},
                    {60.0, {0.085, 0.0014}},
                    {80.0, {0.065, 0.001}},
                    {100.0, {0.05, 0.0008}},
                    {150.0, {0.03, 0.0005}},
                    {200.0, {0.015, 0.00024}}}) {}

Gains GainSchedule::at(double delay_ms) const noexcept {
  if (!(delay_ms > rows_.front().delay_ms)) return rows_.front().gains;  // also NaN
  if (delay_ms >= rows_.back().delay_ms) return rows_.back().gains;
  const auto it = std::upper_bound(rows_.begin(), rows_.end(), delay_ms,
                                   [](double d, const GainPoint& r) { return d < r.delay_ms; });
  const GainPoint& b = *it;
  const GainPoint& a = *(it - 1);
  const double w = (delay_ms - a.delay_ms) / (b.delay_ms - a.delay_ms);
  return {a.gains.kp_n_mm + w * (b.gains.kp_n_mm - a.gains.kp_n_mm),
          a.gains.kd_n_s_mm + w * (b.gains.kd_n_s_mm - a.gains.kd_n_s_mm)};
}

namespace {
double smoothstep(double x) noexcept { return x * x * (3.0 - 2.0 * x); }
}  // namespace

Vec3 guiding_force(const Gains& g, const MotionState& local, const MotionState& remote) noexcept {
  return g.kp_n_mm * (remote.position_mm - local.position_mm) +
         g.kd_n_s_mm * (remote.velocity_mm_s - local.velocity_mm_s);
}

Controller::Controller(ControllerConfig config) : config_(std::move(config)) {
  if (!(config_.ramp_up_s >= 0.0) || !(config_.ramp_down_s >= 0.0) || !(config_.delay_filter_s >= 0.0) ||
      !(config_.stall_gap_s >= 0.0) || !std::isfinite(config_.stall_gap_s))
    throw InvalidArgument("controller: ramp, filter and stall-gap times must be finite and >= 0 s");
  if (!(config_.peer_starving_ease_s >= 0.0) || !std::isfinite(config_.peer_starving_ease_s) ||
      !(config_.peer_starving_recover_s >= 0.0) || !std::isfinite(config_.peer_starving_recover_s))
    throw InvalidArgument("controller: peer_starving_ease_s and peer_starving_recover_s must be finite and >= 0 s");
  if (!(config_.peer_starving_gain >= 0.0 && config_.peer_starving_gain <= 1.0))
    throw InvalidArgument("controller: peer_starving_gain must be in [0, 1]");
}

void Controller::reset() noexcept {
  ramp_ = 0.0;
  envelope_ = 0.0;
  state_ = EnvelopeState::off;
  have_delay_ = false;
  have_time_ = false;
  peer_ramp_ = 1.0;
  peer_ease_ = 1.0;
  stop_requested_.store(false, std::memory_order_release);
  stopped_.store(false, std::memory_order_release);
}

Vec3 Controller::compute(core::Nanos now, const MotionState& local, const link::RemoteView& remote) noexcept {
  const double dt_s = have_time_ ? std::max(0.0, core::to_seconds(now - last_)) : 0.0;
  last_ = now;
  have_time_ = true;

  // Delay → gains, through a low-pass so one late packet does not jolt the gains. The
  // delay the loop sees is the playout delay T_d^max (constant by construction), not the
  // network's one-way delay under it; the latter only when the link does not say.
  const core::Nanos loop_delay = remote.playout_delay > core::Nanos{0} ? remote.playout_delay : remote.one_way_delay;
  const double measured_ms = core::to_seconds(loop_delay) * 1e3;
  if (remote.status == core::LinkState::up && std::isfinite(measured_ms) && measured_ms > 0.0) {
    if (!have_delay_ || config_.delay_filter_s <= 0.0) {
      delay_ms_ = measured_ms;
      have_delay_ = true;
    } else {
      const double w = 1.0 - std::exp(-dt_s / config_.delay_filter_s);
      delay_ms_ += w * (measured_ms - delay_ms_);
    }
  }
  if (gain_override_.update()) override_now_ = gain_override_.front();
  gains_ = override_now_.active ? override_now_.gains : config_.schedule.at(delay_ms_);

  const bool stopping = stop_requested_.load(std::memory_order_acquire);
  const bool paused = !guiding_.load(std::memory_order_acquire);
  auto step = [dt_s](double ramp_s) { return ramp_s > 0.0 ? dt_s / ramp_s : 1.0; };
  if (config_.stall_gap_s > 0.0 && dt_s > config_.stall_gap_s) {
    // We did not run for dt_s: whatever we were pulling towards is that stale, and a ramp
    // computed over the gap would jump. Zero now; the ramp starts again from zero.
    stalls_.fetch_add(1, std::memory_order_relaxed);
    ramp_ = 0.0;
    state_ = stopping ? EnvelopeState::stopped : EnvelopeState::off;
  } else if (remote.status != core::LinkState::up) {
    // Link down (or not yet up): nothing to track; zero now, not after a ramp.
    ramp_ = 0.0;
    state_ = stopping ? EnvelopeState::stopped : EnvelopeState::off;
  } else if (stopping || paused || !remote.fresh) {
    ramp_ = std::max(0.0, ramp_ - step(config_.ramp_down_s));
    state_ = ramp_ > 0.0 ? EnvelopeState::ramping_down : (stopping ? EnvelopeState::stopped : EnvelopeState::off);
  } else {
    ramp_ = std::min(1.0, ramp_ + step(config_.ramp_up_s));
    state_ = ramp_ < 1.0 ? EnvelopeState::ramping_up : EnvelopeState::on;
  }
  if (stopping && ramp_ <= 0.0) stopped_.store(true, std::memory_order_release);
  envelope_ = smoothstep(ramp_);  // no force-rate step at either end

  // The peer's word on its own playout (only while up: down already zeroes the force).
  if (remote.status == core::LinkState::up && remote.peer_starving) {
    peer_starving_ticks_.fetch_add(1, std::memory_order_relaxed);
    peer_ramp_ = std::max(0.0, peer_ramp_ - step(config_.peer_starving_ease_s));
  } else {
    peer_ramp_ = std::min(1.0, peer_ramp_ + step(config_.peer_starving_recover_s));
  }
  peer_ease_ = config_.peer_starving_gain + (1.0 - config_.peer_starving_gain) * smoothstep(peer_ramp_);
  const double scale = envelope_ * peer_ease_;
  if (scale <= 0.0) return Vec3::Zero();
  return scale * guiding_force(gains_, local, remote.state);
}

predictor::MotionState FiniteDifferenceEstimator::update(const Vec3& position_mm, double dt_s) noexcept {
  if (!have_ || !(dt_s > 0.0)) {
    state_ = {};
    state_.position_mm = position_mm;
    have_ = true;
    return state_;
  }
  const double w = smoothing_s_ > 0.0 ? 1.0 - std::exp(-dt_s / smoothing_s_) : 1.0;
  const Vec3 v = (position_mm - state_.position_mm) / dt_s;
  const Vec3 v_new = state_.velocity_mm_s + w * (v - state_.velocity_mm_s);
  const Vec3 a = (v_new - state_.velocity_mm_s) / dt_s;
  const Vec3 a_new = state_.acceleration_mm_s2 + w * (a - state_.acceleration_mm_s2);
  const Vec3 j = (a_new - state_.acceleration_mm_s2) / dt_s;
  state_.jerk_mm_s3 += w * (j - state_.jerk_mm_s3);
  state_.acceleration_mm_s2 = a_new;
  state_.velocity_mm_s = v_new;
  state_.position_mm = position_mm;
  return state_;
}

}  // namespace telementor::hrtc
