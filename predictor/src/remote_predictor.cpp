#include "telementor/error.hpp"
#include "telementor/predictor/remote_predictor.hpp"

#include "telementor/predictor/band_limit.hpp"
#include "telementor/predictor/models.hpp"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace telementor::predictor {

namespace {

bool finite(const MotionState& s) noexcept {
  return s.position_mm.allFinite() && s.velocity_mm_s.allFinite() && s.acceleration_mm_s2.allFinite() &&
         s.jerk_mm_s3.allFinite();
}

void require(bool ok, const std::string& field, const std::string& expected, double got) {
  if (!ok) throw InvalidArgument("predictor config: " + field + " must be " + expected + ", got " + std::to_string(got));
}

// Moves w toward `target` (0 or 1) over dt at the rate 1/blend (blend 0: at once).
double approach(double w, bool to_adaptive, double dt_s, double blend_s) noexcept {
  if (to_adaptive) return blend_s > 0.0 ? std::min(1.0, w + dt_s / blend_s) : 1.0;
  return blend_s > 0.0 ? std::max(0.0, w - dt_s / blend_s) : 0.0;
}

}  // namespace

void validate(const RemotePredictorConfig& c) {
  const AdaptiveSwitchConfig& a = c.adaptive;
  require(std::isfinite(c.jerk_rate_per_s) && c.jerk_rate_per_s >= 0.0, "jerk_rate_per_s", "finite and >= 0 1/s",
          c.jerk_rate_per_s);
  require(std::isfinite(c.max_horizon_s) && c.max_horizon_s > 0.0, "max_horizon_s", "finite and > 0 s",
          c.max_horizon_s);
  require(std::isfinite(a.speed_threshold_mm_s) && a.speed_threshold_mm_s >= 0.0, "adaptive.speed_threshold_mm_s",
          "finite and >= 0 mm/s", a.speed_threshold_mm_s);
  require(a.gain >= 0.5 && a.gain <= 1.0, "adaptive.gain", "in [0.5, 1] (alpha of Eq. 3.50)", a.gain);
  require(std::isfinite(a.blend_in_s) && a.blend_in_s >= 0.0, "adaptive.blend_in_s", "finite and >= 0 s", a.blend_in_s);
  require(std::isfinite(a.blend_out_s) && a.blend_out_s >= 0.0, "adaptive.blend_out_s", "finite and >= 0 s",
          a.blend_out_s);
  require(a.ls_window >= 2 && a.ls_window <= static_cast<int>(RemotePredictor::kMaxLsWindow), "adaptive.ls_window",
          "in [2, " + std::to_string(RemotePredictor::kMaxLsWindow) + "] samples", a.ls_window);
  require(parse_method(to_string(c.method)).has_value(), "method", method_names(", ", " or "),
          static_cast<double>(c.method));
  require(parse_method(to_string(c.auto_initial)).has_value() && c.auto_initial != Method::auto_select, "auto_initial",
          "none, first-order, kf4 or adaptive", static_cast<double>(c.auto_initial));
  validate(c.auto_select);
}

RemotePredictor::RemotePredictor(const RemotePredictorConfig& config)
    : config_((validate(config), config)),
      selector_(config_.auto_select, static_cast<std::size_t>(config_.auto_initial)) {}

void RemotePredictor::reset() noexcept {
  history_.clear();
  last_ = MotionState{};
  last_time_s_ = 0.0;
  ready_ = false;
  weight_.setZero();
  ls_velocity_mm_s_.setZero();
  selector_.reset();
  snapshots_.clear();
  last_scored_s_ = 0.0;
  full_horizon_scored_ = false;
  band_started_ = false;
  horizon_open_ = false;
  if (!horizon_fixed_) horizon_s_ = 0.0;
}

void RemotePredictor::set_horizon(double horizon_s) noexcept {
  horizon_fixed_ = std::isfinite(horizon_s) && horizon_s > 0.0;
  horizon_s_ = horizon_fixed_ ? std::min(horizon_s, config_.max_horizon_s) : 0.0;
}

void RemotePredictor::set_method(Method m) noexcept {
  if (!parse_method(to_string(m))) return;
  // auto's output weights are kept current only while it is the method (the scores always).
  if (m == Method::auto_select && config_.method != m) selector_.settle();
  config_.method = m;
}

Method RemotePredictor::method() const noexcept { return config_.method; }

bool RemotePredictor::ready() const noexcept { return ready_; }

double RemotePredictor::last_time_s() const noexcept { return last_time_s_; }

bool RemotePredictor::adaptive_active() const noexcept { return (weight_.array() > 0.0).any(); }

bool RemotePredictor::observe(double t_s, const MotionState& state) noexcept {
  if (!std::isfinite(t_s) || !finite(state)) return false;
  if (ready_ && !(t_s > last_time_s_)) return false;
  const double dt_s = ready_ ? t_s - last_time_s_ : 0.0;
  last_ = state;
  last_time_s_ = t_s;
  if (!ready_) first_time_s_ = t_s;
  ready_ = true;
  history_.push({t_s, state.position_mm});
  ls_velocity_mm_s_ = ls_velocity(history_, static_cast<std::size_t>(config_.adaptive.ls_window));
  update_switch(dt_s);
  score_and_store(t_s, dt_s);
  horizon_open_ = true;
  return true;
}

void RemotePredictor::score_and_store(double t_s, double dt_s) noexcept {
  const double tau = horizon_s_;
  if (tau > 0.0 && !snapshots_.empty()) {
    // Index i is the i-th newest, so the times fall with i: the first index whose time is below
    // a bound, by binary search (size() when none is).
    const auto first_before = [this](double bound_s) noexcept {
      std::size_t lo = 0, hi = snapshots_.size();
      while (lo < hi) {
        const std::size_t mid = (lo + hi) / 2;
        if (snapshots_[mid].t_s < bound_s) hi = mid; else lo = mid + 1;
      }
      return lo;
    };
    // The newest stored state at least τ old (t ≤ t_s − τ + 1e-9, i.e. below the next double up):
    // its candidates' predictions for t_s are the ones they made (or would have made) τ ago.
    const std::size_t lo = first_before(std::nextafter(t_s - tau + 1e-9, INFINITY));
    // The sender's estimates may still be settling (its filter started with the link, or
    // restarted): their errors would stay in the averages for a forgetting time, so no state
    // from the first settle_s is scored from.
    const double settled_s = first_time_s_ + config_.auto_select.settle_s;
    const Snapshot* from = nullptr;
    if (lo < snapshots_.size() && snapshots_[lo].t_s >= settled_s) {
      // Not much older than τ (a gap in the samples): a score for a much longer horizon misleads.
      if (t_s - snapshots_[lo].t_s <= tau + std::max(0.25 * tau, 0.002)) from = &snapshots_[lo];
      full_horizon_scored_ = full_horizon_scored_ || from != nullptr;
    }
    if (from == nullptr && !full_horizon_scored_) {
      // Link start: no settled state τ old yet; the oldest settled one stands in over its
      // shorter horizon. (Only a settled state counts as the full horizon's: a τ-old state from
      // the settling time would end the stand-ins before a single score.)
      const std::size_t unsettled = first_before(settled_s);
      if (unsettled > 0 && t_s - snapshots_[unsettled - 1].t_s >= 0.2 * tau) from = &snapshots_[unsettled - 1];
    }
    if (from != nullptr) {
      const double h = t_s - from->t_s;
      std::array<MotionState, kBasisMethods> b;
      basis(*from, h, 0xfu, b);
      const double span = last_scored_s_ > 0.0 && t_s > last_scored_s_ ? t_s - last_scored_s_ : dt_s;
      std::array<Vec3, kBasisMethods> position;
      for (std::size_t m = 0; m < kBasisMethods; ++m) position[m] = b[m].position_mm;
      const AutoSelectConfig& as = config_.auto_select;
      // The corrections before the band, as the gate's. A stand-in's are over h < τ: first-order
      // − hold = v·h grows like h, kf4 − first-order = a·h²/2 + j·h³/6 at least like h², the
      // switch's (the LS velocity's h-term less kf4's) at least like h, so τ/h and (τ/h)² bring
      // them to the gate's horizon without overstating them (it errs shut).
      const double stretch = h < tau ? tau / h : 1.0;
      const Corrections raw_corrections{(position[1] - position[0]) * stretch,
                                        (position[2] - position[1]) * (stretch * stretch),
                                        (position[3] - position[2]) * stretch};
      if (as.scored_band_hz > 0.0) {
        // What the loop renders for this instant: the newest state then plus the increment
        // through the band limit, stepped in the order the playout would have stepped it
        // (each scored instant was a playout target about τ earlier).
        const double w = band_stage_weight(band_cutoff_hz(as.scored_band_hz, as.scored_band_cycles, h), span);
        const double cap = band_cap_mm(from->state.velocity_mm_s.norm(), h);
        for (std::size_t m = 0; m < kBasisMethods; ++m) {
          const Vec3 increment = position[m] - from->state.position_mm;
          if (!band_started_) {
            band1_[m].setZero();  // as the live band limiter, from no compensation
            band2_[m].setZero();
          } else {
            band1_[m] += w * (increment - band1_[m]);
            band2_[m] += w * (band1_[m] - band2_[m]);
          }
          const double dp = band2_[m].norm();
          position[m] = from->state.position_mm + (dp > cap ? cap / dp : 1.0) * band2_[m];
        }
        band_started_ = true;
      }
      MethodSelector::Predictions p;
      for (std::size_t c = 0; c < kCandidates; ++c) {
        p[c].setZero();
        for (std::size_t m = 0; m < kBasisMethods; ++m)
          if (kCandidateMix[c][m] != 0.0) p[c] += kCandidateMix[c][m] * position[m];
      }
      selector_.score(p, last_.position_mm, span, tau, full_horizon_scored_, &raw_corrections);
      last_scored_s_ = t_s;
    }
  }
  if (config_.method == Method::auto_select) {
    if (config_.auto_select.unseen_motion_ratio > 0.0) {
      std::array<MotionState, kBasisMethods> b;
      basis(current(), tau, (1u << 1) | (1u << 2) | (1u << 3), b);  // first-order, kf4, adaptive
      selector_.set_corrections({b[1].position_mm - last_.position_mm, b[2].position_mm - b[1].position_mm,
                                 b[3].position_mm - b[2].position_mm});
    }
    selector_.update(dt_s);
  }
  // Spread the stored states over at least one horizon.
  const double spacing = tau > 0.0 ? tau / static_cast<double>(kScoreHistory - 8) : 0.0;
  if (snapshots_.empty() || t_s - snapshots_[0].t_s >= spacing) snapshots_.push(current());
}

void RemotePredictor::update_switch(double dt_s) noexcept {
  const AdaptiveSwitchConfig& a = config_.adaptive;
  const Vec3& v = last_.velocity_mm_s;
  const Vec3& acc = last_.acceleration_mm_s2;
  if (a.per_axis) {
    for (int i = 0; i < 3; ++i) {
      const bool enter = std::abs(v(i)) > a.speed_threshold_mm_s && acc(i) * v(i) < 0.0;
      weight_(i) = approach(weight_(i), enter, dt_s, enter ? a.blend_in_s : a.blend_out_s);
    }
  } else {
    const bool enter = v.norm() > a.speed_threshold_mm_s && acc.dot(v) < 0.0;
    weight_.setConstant(approach(weight_(0), enter, dt_s, enter ? a.blend_in_s : a.blend_out_s));
  }
}

void RemotePredictor::basis(const Snapshot& from, double tau, unsigned mask,
                            std::array<MotionState, kBasisMethods>& out) const noexcept {
  constexpr unsigned kNone = 1u << 0, kFirst = 1u << 1, kKf4 = 1u << 2, kAdaptive = 1u << 3;
  const MotionState& s = from.state;
  if (mask & kNone) out[0] = s;
  if (mask & kFirst) {
    out[1] = MotionState{};
    out[1].position_mm = s.position_mm + tau * s.velocity_mm_s;
    out[1].velocity_mm_s = s.velocity_mm_s;
  }
  if (!(mask & (kKf4 | kAdaptive))) return;
  MotionState kf;
  const Eigen::Matrix4d phi = jerk_transition(tau, config_.jerk_rate_per_s);
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector4d x(s.position_mm(i), s.velocity_mm_s(i), s.acceleration_mm_s2(i),
                            s.jerk_mm_s3(i));
    const Eigen::Vector4d y = phi * x;
    kf.position_mm(i) = y(kPosition);
    kf.velocity_mm_s(i) = y(kVelocity);
    kf.acceleration_mm_s2(i) = y(kAcceleration);
    kf.jerk_mm_s3(i) = y(kJerk);
  }
  if (mask & kKf4) out[2] = kf;
  if (!(mask & kAdaptive)) return;
  // Eq. 3.50 over the horizon τ, blended per axis with the weight of the switch.
  const double alpha = config_.adaptive.gain;
  const Vec3& w = from.weight;
  const Vec3 keep = Vec3::Ones() - w;
  MotionState& a = out[3];
  a.position_mm = keep.cwiseProduct(kf.position_mm) + w.cwiseProduct(s.position_mm + alpha * tau * from.ls_velocity_mm_s);
  a.velocity_mm_s = keep.cwiseProduct(kf.velocity_mm_s) + w.cwiseProduct(alpha * from.ls_velocity_mm_s);
  a.acceleration_mm_s2 = keep.cwiseProduct(kf.acceleration_mm_s2);
  a.jerk_mm_s3 = keep.cwiseProduct(kf.jerk_mm_s3);
}

MotionState RemotePredictor::predict(double t_s) const noexcept {
  if (ready_ && horizon_open_) {
    horizon_open_ = false;
    if (!horizon_fixed_ && std::isfinite(t_s) && t_s > last_time_s_)
      horizon_s_ = std::min(t_s - last_time_s_, config_.max_horizon_s);
  }
  return predict_as(config_.method, t_s);
}

MotionState RemotePredictor::predict_as(Method m, double t_s) const noexcept {
  if (!ready_) return MotionState{};
  const double tau = std::clamp(std::isfinite(t_s) ? t_s - last_time_s_ : 0.0, 0.0, config_.max_horizon_s);
  std::array<MotionState, kBasisMethods> b;
  if (m != Method::auto_select) {
    const auto index = static_cast<std::size_t>(m);
    if (index >= kBasisMethods) return last_;
    basis(current(), tau, 1u << index, b);
    return b[index];
  }
  const auto& w = selector_.basis_weights();
  unsigned mask = 0;
  for (std::size_t k = 0; k < kBasisMethods; ++k)
    if ((w[k].array() != 0.0).any()) mask |= 1u << k;
  basis(current(), tau, mask, b);
  MotionState out;
  for (std::size_t k = 0; k < kBasisMethods; ++k) {
    if (!(mask & (1u << k))) continue;
    out.position_mm += w[k].cwiseProduct(b[k].position_mm);
    out.velocity_mm_s += w[k].cwiseProduct(b[k].velocity_mm_s);
    out.acceleration_mm_s2 += w[k].cwiseProduct(b[k].acceleration_mm_s2);
    out.jerk_mm_s3 += w[k].cwiseProduct(b[k].jerk_mm_s3);
  }
  return out;
}

}  // namespace telementor::predictor
