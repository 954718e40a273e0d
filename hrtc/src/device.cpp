#include "telementor/error.hpp"
#include "telementor/hrtc/device.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "telementor/core/norm_clamp.hpp"

namespace telementor::hrtc {

Vec3 clamp_force(const Vec3& force_n, double limit_n) noexcept { return core::clamp_norm(force_n, limit_n); }

HapticDevice::HapticDevice(double force_limit_n) noexcept
    : force_limit_n_(std::isfinite(force_limit_n) && force_limit_n > 0.0 ? force_limit_n : 0.0) {}

Vec3 HapticDevice::write_force(const Vec3& force_n) noexcept {
  ++counters_.writes;
  if (!force_n.allFinite()) {
    ++counters_.non_finite;
  } else {
    const double n = force_n.norm();
    if (std::isfinite(n)) {
      counters_.max_commanded_n = std::max(counters_.max_commanded_n, n);
      if (n > force_limit_n_) ++counters_.clamped;
    } else {
      ++counters_.clamped;
    }
  }
  last_force_n_ = clamp_force(force_n, force_limit_n_);
  counters_.max_sent_n = std::max(counters_.max_sent_n, last_force_n_.norm());
  do_write_force(last_force_n_);
  return last_force_n_;
}

Vec3 GridSensor::measure(const Vec3& p) const noexcept {
  Vec3 out = p;
  for (int i = 0; i < 3; ++i) {
    if (step_mm_[i] > 0.0) out[i] = std::round(p[i] / step_mm_[i]) * step_mm_[i];
  }
  return out;
}

OmniSensor::OmniSensor(const predictor::OmniGeometry& geometry, Vec3 resolution_rad)
    : kinematics_(geometry), resolution_rad_(resolution_rad) {}

Vec3 OmniSensor::measure(const Vec3& p) const noexcept {
  const std::optional<Vec3> joints = kinematics_.inverse(p);
  if (!joints) {
    ++unreachable_;
    return p;
  }
  return kinematics_.measured_position(*joints, resolution_rad_);
}

double OmniSensor::resolution_mm() const noexcept {
  // std of a uniform ±Δ error is Δ/√3 (Eq. 3.4).
  return kinematics_.position_std_mm(kinematics_.geometry().center_joint_rad, resolution_rad_).maxCoeff() *
         std::sqrt(3.0);
}

SimulatedDevice::SimulatedDevice(const SimulatedDeviceConfig& config, const PositionSensor* sensor,
                                 ExternalForce* hand)
    : HapticDevice(config.force_limit_n),
      config_(config),
      sensor_(sensor != nullptr ? sensor : &ideal_),
      hand_(hand),
      position_mm_(config.workspace.clamp(config.start_mm)) {
  if (!(config.mass_kg.array() > 0.0).all()) throw InvalidArgument("simulated device: mass must be > 0 kg");
  if (!(config.damping_kg_s.array() >= 0.0).all())
    throw InvalidArgument("simulated device: damping must be >= 0 kg/s");
  if (!(config.force_limit_n > 0.0)) throw InvalidArgument("simulated device: force limit must be > 0 N");
}

void SimulatedDevice::set_sensor(const PositionSensor* sensor) noexcept { sensor_ = sensor != nullptr ? sensor : &ideal_; }

Vec3 SimulatedDevice::do_read_position() noexcept { return sensor_->measure(position_mm_); }

void SimulatedDevice::advance_to(core::Nanos t) noexcept {
  if (!started_) {
    started_ = true;
    time_ = t;
    return;
  }
  if (t <= time_) return;
  // The hand is a stiff spring: re-evaluate it at least every 0.5 ms so a slow caller
  // (or a missed deadline) does not make the explicit hand force unstable.
  constexpr double kMaxStepS = 0.5e-3;
  double remaining_s = core::to_seconds(t - time_);
  double sim_t_s = core::to_seconds(time_);
  while (remaining_s > 0.0) {
    const double dt = std::min(remaining_s, kMaxStepS);
    hand_force_n_ = hand_ != nullptr ? hand_->force_n(sim_t_s, position_mm_, velocity_mm_s_) : Vec3::Zero();
    if (!hand_force_n_.allFinite()) hand_force_n_.setZero();
    const Vec3 f = motor_force_n_ + hand_force_n_;
    for (int i = 0; i < 3; ++i) {
      // Exact solution of m·v' = F − b·v for constant F over dt, in SI units.
      const double m = config_.mass_kg[i];
      const double b = config_.damping_kg_s[i];
      const double v0 = velocity_mm_s_[i] * 1e-3;
      double v1 = 0.0;
      double dx = 0.0;
      if (b > 1e-12) {
        const double k = b / m;
        const double e = std::exp(-k * dt);
        const double v_inf = f[i] / b;
        v1 = v_inf + (v0 - v_inf) * e;
        dx = v_inf * dt + (v0 - v_inf) * (1.0 - e) / k;
      } else {
        v1 = v0 + f[i] / m * dt;
        dx = v0 * dt + 0.5 * f[i] / m * dt * dt;
      }
      position_mm_[i] += dx * 1e3;
      velocity_mm_s_[i] = v1 * 1e3;
      // Hard stop: an inelastic wall.
      if (position_mm_[i] < config_.workspace.min_mm[i]) {
        position_mm_[i] = config_.workspace.min_mm[i];
        velocity_mm_s_[i] = std::max(0.0, velocity_mm_s_[i]);
      } else if (position_mm_[i] > config_.workspace.max_mm[i]) {
        position_mm_[i] = config_.workspace.max_mm[i];
        velocity_mm_s_[i] = std::min(0.0, velocity_mm_s_[i]);
      }
    }
    remaining_s -= dt;
    sim_t_s += dt;
  }
  time_ = t;
}

ReplayDevice::ReplayDevice(predictor::PositionTrack track, double force_limit_n, bool loop, std::string name)
    : HapticDevice(force_limit_n), track_(std::move(track)), loop_(loop), name_(std::move(name)) {
  if (track_.size() == 0) throw InvalidArgument("replay device: the recording has no samples");
  if (track_.position_mm.size() != track_.t_s.size())
    throw InvalidArgument("replay device: times and positions differ in number");
  workspace_.min_mm = workspace_.max_mm = track_.position_mm.front();
  for (std::size_t i = 0; i < track_.size(); ++i) {
    if (!std::isfinite(track_.t_s[i]) || !track_.position_mm[i].allFinite())
      throw InvalidArgument("replay device: sample " + std::to_string(i) + " is not finite");
    if (i > 0 && !(track_.t_s[i] > track_.t_s[i - 1]))
      throw InvalidArgument("replay device: time does not increase at sample " + std::to_string(i));
    workspace_.min_mm = workspace_.min_mm.cwiseMin(track_.position_mm[i]);
    workspace_.max_mm = workspace_.max_mm.cwiseMax(track_.position_mm[i]);
  }
  current_mm_ = track_.position_mm.front();
}

double ReplayDevice::duration_s() const noexcept { return track_.t_s.back() - track_.t_s.front(); }

Vec3 ReplayDevice::position_at(double t_s) const noexcept {
  const std::vector<double>& t = track_.t_s;
  if (t_s <= t.front()) return track_.position_mm.front();
  if (t_s >= t.back()) return track_.position_mm.back();
  // Monotone playback moves the cursor forward a step; anything else searches.
  if (cursor_ + 1 >= t.size() || t[cursor_] > t_s) cursor_ = 0;
  if (t[cursor_ + 1] < t_s) {
    if (cursor_ + 2 < t.size() && t[cursor_ + 2] >= t_s) {
      ++cursor_;
    } else {
      cursor_ = static_cast<std::size_t>(std::upper_bound(t.begin(), t.end(), t_s) - t.begin()) - 1;
    }
  }
  const double w = (t_s - t[cursor_]) / (t[cursor_ + 1] - t[cursor_]);
  return track_.position_mm[cursor_] + w * (track_.position_mm[cursor_ + 1] - track_.position_mm[cursor_]);
}

void ReplayDevice::do_begin_frame(core::Nanos now) noexcept {
  if (!started_) {
    started_ = true;
    start_ = now;
  }
  double t = core::to_seconds(now - start_);
  const double d = duration_s();
  if (loop_ && d > 0.0) t = std::fmod(t, d);
  current_mm_ = position_at(track_.t_s.front() + t);
}

}  // namespace telementor::hrtc
