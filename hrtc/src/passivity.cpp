#include "telementor/hrtc/passivity.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <string>

#include "telementor/error.hpp"

namespace telementor::hrtc {

const char* to_string(PassivityMode m) noexcept {
  switch (m) {
    case PassivityMode::off: return "off";
    case PassivityMode::tdpa: return "tdpa";
  }
  return "?";
}

void PassivityConfig::validate() const {
  if (!std::isfinite(damping_cap_n_s_mm) || !(damping_cap_n_s_mm > 0.0))
    throw InvalidArgument("passivity: damping_cap_n_s_mm must be finite and > 0, got " +
                          std::to_string(damping_cap_n_s_mm));
  if (window <= core::Nanos{0} || window > std::chrono::seconds(60))
    throw InvalidArgument("passivity: window must be > 0 s and <= 60 s");
  if (period <= core::Nanos{0}) throw InvalidArgument("passivity: period must be > 0");
  if (window < period) throw InvalidArgument("passivity: window must be at least one servo period");
  if (window_delay < core::Nanos{0} || window_delay > std::chrono::seconds(60))
    throw InvalidArgument("passivity: window_delay must be >= 0 s and <= 60 s");
  if (release < core::Nanos{0} || release > std::chrono::seconds(1))
    throw InvalidArgument("passivity: release must be >= 0 s and <= 1 s");
}

namespace {
std::uint64_t draw_epoch() {
  std::random_device rd;
  std::uint64_t e = 0;
  while (e == 0) e = (static_cast<std::uint64_t>(rd()) << 32) ^ rd();
  return e;
}
}  // namespace

PassivityController::PassivityController(PassivityConfig config, std::uint64_t epoch)
    : config_(config), epoch_(epoch != 0 ? epoch : draw_epoch()), mode_(config.mode) {
  config_.validate();
}

double PassivityController::tick_s(double dt_s) const noexcept {
  // A tick holds its force for one period: a clock step (or a stall) must not be booked as
  // seconds of power.
  return std::min(dt_s, 4.0 * core::to_seconds(config_.period));
}

double PassivityController::window_s(core::Nanos playout_delay) const noexcept {
  const double full = core::to_seconds(config_.window);
  if (config_.window_delay <= core::Nanos{0} || playout_delay <= config_.window_delay) return full;
  // Never below one servo period: the reserve must outlive the tick that books it.
  return std::max(full * core::to_seconds(config_.window_delay) / core::to_seconds(playout_delay),
                  core::to_seconds(config_.period));
}

Vec3 PassivityController::apply(double dt_in_s, const Vec3& velocity_mm_s, const Vec3& force_n,
                                const link::RemoteView& remote) noexcept {
  const double dt_s = tick_s(dt_in_s);
  damping_n_.setZero();
  if (dt_s > 0.0) {
    // The reserve forgets (only ever loses input: still a lower bound of the true one)...
    const double keep = std::exp(-dt_s / window_s(remote.playout_delay));
    for (int i = 0; i < 3; ++i)
      if (w_[i] > 0.0) w_[i] *= keep;
  }
  // ... and gains the remote input that arrived since the last tick (the remote books only
  // grow; a stale view adds nothing).
  const Vec3 arrived = (remote.remote_energy_in_mj - books_.remote_in_mj).cwiseMax(0.0);
  books_.remote_in_mj += arrived;
  books_.remote_samples = remote.remote_energy_samples;
  w_ += arrived;
  if (mode() == PassivityMode::off || !(dt_s > 0.0) || !velocity_mm_s.allFinite() || !force_n.allFinite())
    return force_n;
  if (remote.remote_energy_samples == 0) {
    // A peer that sends no books at all (a build without passivity, or a link that cannot
    // carry them): nothing to observe with. Withholding every output would switch the
    // guidance off without a word; the loop runs as with passivity off, counted and reported.
    if (remote.status == core::LinkState::up) ++books_.unguarded_ticks;
    return force_n;
  }
  Vec3 f = force_n;
  bool active = false, capped = false;
  const double rise = config_.release > core::Nanos{0} ? dt_s / core::to_seconds(config_.release) : 1.0;
  for (int i = 0; i < 3; ++i) {
    const double v = velocity_mm_s[i];
    const double out = dt_s * std::max(0.0, f[i] * v);  // mJ this tick would put out
    const double need = out - w_[i];                    // what the reserve cannot cover
    // First withhold output: scale the force towards zero (always renderable: less force),
    // at once as far as needed, back up only at the release rate.
    const double required = need > 0.0 && out > 0.0 ? 1.0 - std::min(need, out) / out : 1.0;
    scale_[i] = std::min(required, std::min(1.0, scale_[i] + rise));
    f[i] *= scale_[i];
    if (scale_[i] < 1.0) active = true;
    // A debt left (a reserve below zero): brake, −α v with α at most the cap.
    const double debt = dt_s * std::max(0.0, f[i] * v) - w_[i];
    if (debt > 0.0 && v * v > 0.0) {
      active = true;
      double alpha = debt / (dt_s * v * v);
      if (alpha > config_.damping_cap_n_s_mm) {
        alpha = config_.damping_cap_n_s_mm;
        capped = true;
      }
      f[i] -= alpha * v;
    }
    damping_n_[i] = f[i] - force_n[i];
  }
  if (active) ++books_.active_ticks;
  if (capped) ++books_.capped_ticks;
  return f;
}

void PassivityController::book(double dt_in_s, const Vec3& velocity_mm_s, const Vec3& sent_n) noexcept {
  const double dt_s = tick_s(dt_in_s);
  ++books_.ticks;
  if (dt_s > 0.0 && velocity_mm_s.allFinite() && sent_n.allFinite()) {
    const Vec3 p = sent_n.cwiseProduct(velocity_mm_s);
    const Vec3 out = dt_s * p.cwiseMax(0.0);
    books_.out_mj += out;
    books_.in_mj += dt_s * (-p).cwiseMax(0.0);
    // What the controller took away: output withheld plus braking, (F − F')·v.
    books_.dissipated_mj += dt_s * (-damping_n_.cwiseProduct(velocity_mm_s)).cwiseMax(0.0);
    // No observer without the peer's books (an older peer): no debt either.
    if (books_.remote_samples > 0) w_ -= out;
  }
  books_.observer_mj = w_;
  books_.observer_min_mj = std::min(books_.observer_min_mj, w_.minCoeff());
}

void OscillationConfig::validate() const {
  if (!std::isfinite(min_hz) || !(min_hz > 0.0)) throw InvalidArgument("oscillation: min_hz must be > 0");
  if (!std::isfinite(threshold_n) || !(threshold_n > 0.0))
    throw InvalidArgument("oscillation: threshold_n must be > 0");
  if (block <= core::Nanos{0}) throw InvalidArgument("oscillation: block must be > 0");
  if (sustained_blocks < 1) throw InvalidArgument("oscillation: sustained_blocks must be >= 1");
}

OscillationDetector::OscillationDetector(OscillationConfig config)
    : config_(config), tau_s_(1.0 / (2.0 * std::numbers::pi * config.min_hz)) {
  config_.validate();
}

void OscillationDetector::add(double dt_s, const Vec3& force_n) noexcept {
  if (!force_n.allFinite()) return;
  if (!have_ || !(dt_s > 0.0)) {
    x1_ = force_n;
    y1_.setZero();
    y2_.setZero();
    have_ = true;
    return;
  }
  // Two first-order high-pass stages (−12 dB/octave below min_hz), dt explicit.
  const double a = tau_s_ / (tau_s_ + dt_s);
  const Vec3 y1 = a * (y1_ + force_n - x1_);
  const Vec3 y2 = a * (y2_ + y1 - y1_);
  x1_ = force_n;
  y1_ = y1;
  y2_ = y2;
  total_sq_ += force_n.squaredNorm() * dt_s;
  total_s_ += dt_s;
  summary_.force_rms_n = std::sqrt(total_sq_ / total_s_);
  block_sq_ += y2.cwiseAbs2() * dt_s;
  block_s_ += dt_s;
  // Zero crossings with hysteresis at a fraction of the threshold: noise far below the
  // threshold does not count, an oscillation at the threshold (amplitude √2·threshold) does.
  const double h = 0.3 * config_.threshold_n;
  for (int i = 0; i < 3; ++i) {
    const int s = y2[i] > h ? 1 : (y2[i] < -h ? -1 : 0);
    if (s != 0 && s != sign_[i]) {
      if (sign_[i] != 0) ++crossings_[i];
      sign_[i] = s;
    }
  }
  if (block_s_ < core::to_seconds(config_.block)) return;
  const double rms = std::sqrt(block_sq_.sum() / block_s_);
  int axis = 0;
  block_sq_.maxCoeff(&axis);
  const double hz = crossings_[axis] / (2.0 * block_s_);
  ++summary_.blocks;
  if (rms > summary_.band_rms_n) {
    summary_.band_rms_n = rms;
    summary_.dominant_hz = hz;
  }
  // Over only on the axes whose force also swings at min_hz or faster: the two-stage
  // high-pass lets a quarter of a 1.5 Hz stroke through, and sharp, fast strokes (the letters
  // "MWZV") put more than the threshold there with no oscillation at all. A loop's own mode
  // (5–9 Hz measured) crosses zero at its own rate, the hand's strokes at theirs; per axis, so
  // a stroke on one axis neither hides nor makes a mode on another.
  double fast_sq = 0.0;
  for (int i = 0; i < 3; ++i)
    if (crossings_[i] / (2.0 * block_s_) >= config_.min_hz) fast_sq += block_sq_[i];
  if (std::sqrt(fast_sq / block_s_) > config_.threshold_n) {
    ++summary_.blocks_over;
    summary_.longest_run = std::max(summary_.longest_run, ++run_);
  } else {
    run_ = 0;
  }
  summary_.detected = summary_.longest_run >= static_cast<std::uint64_t>(config_.sustained_blocks);
  block_sq_.setZero();
  block_s_ = 0.0;
  crossings_.setZero();
}

}  // namespace telementor::hrtc
