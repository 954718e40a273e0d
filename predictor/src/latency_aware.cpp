#include "telementor/predictor/latency_aware.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace telementor::predictor {

namespace {

void require(bool ok, const char* field, const char* expected, double got) {
  if (!ok)
    throw std::invalid_argument(std::string("latency-aware predictor config: ") + field + " must be " + expected +
                                ", got " + std::to_string(got));
}

constexpr std::array<Method, LatencyAwarePredictor::kMethods> kOrder{Method::none, Method::first_order, Method::kf4,
                                                                     Method::adaptive};
constexpr std::size_t kKf4 = 2;
// A mass of scored time beyond which older evidence no longer counts more (it is forgotten anyway).
constexpr double kMassCap_s = 1.0e6;

}  // namespace

void validate(const LatencyAwareConfig& c) {
  validate(c.base);
  require(std::isfinite(c.score_time_constant_s) && c.score_time_constant_s > 0.0, "score_time_constant_s",
          "finite and > 0 s", c.score_time_constant_s);
  require(std::isfinite(c.speed_split_mm_s) && c.speed_split_mm_s >= 0.0, "speed_split_mm_s", "finite and >= 0 mm/s",
          c.speed_split_mm_s);
  require(std::isfinite(c.sharpness) && c.sharpness >= 0.0 && c.sharpness <= 64.0, "sharpness", "in [0, 64]",
          c.sharpness);
  require(std::isfinite(c.weight_smoothing_s) && c.weight_smoothing_s >= 0.0, "weight_smoothing_s",
          "finite and >= 0 s", c.weight_smoothing_s);
  require(std::isfinite(c.min_context_s) && c.min_context_s >= 0.0, "min_context_s", "finite and >= 0 s",
          c.min_context_s);
}

LatencyAwarePredictor::LatencyAwarePredictor(const LatencyAwareConfig& config) : config_(config) {
  validate(config_);
  for (std::size_t m = 0; m < kMethods; ++m) {
    RemotePredictorConfig c = config_.base;
    c.method = kOrder[m];
    predictors_[m] = RemotePredictor(c);
  }
  reset();
}

void LatencyAwarePredictor::reset() noexcept {
  for (RemotePredictor& p : predictors_) p.reset();
  pending_head_ = pending_size_ = 0;
  for (auto& axis : scores_)
    for (auto& ctx : axis) ctx.fill(Score{});
  for (Vec3& w : weight_) w.setZero();
  weight_[kKf4].setOnes();  // the thesis' default until there is evidence
  current_context_.fill(0);
  last_time_s_ = 0.0;
  ready_ = false;
}

void LatencyAwarePredictor::set_horizon(double horizon_s) noexcept {
  if (!std::isfinite(horizon_s) || horizon_s <= 0.0) return;
  horizon_s_ = horizon_s;
  horizon_set_ = true;
}

std::uint8_t LatencyAwarePredictor::context_of(int axis, const MotionState& s) const noexcept {
  const double v = s.velocity_mm_s(axis);
  const bool fast = std::abs(v) > config_.speed_split_mm_s;
  const bool decelerating = s.acceleration_mm_s2(axis) * v < 0.0;
  return static_cast<std::uint8_t>((fast ? 2 : 0) + (decelerating ? 1 : 0));
}

Vec3 LatencyAwarePredictor::mse_mm2(Method m) const noexcept {
  Vec3 out;
  const auto mi = static_cast<std::size_t>(m);
  for (int i = 0; i < 3; ++i) out(i) = mi < kMethods ? effective_mse(i, current_context_[static_cast<std::size_t>(i)], mi) : 0.0;
  return out;
}

double LatencyAwarePredictor::effective_mse(int axis, std::size_t context, std::size_t method) const noexcept {
  const auto& a = scores_[static_cast<std::size_t>(axis)];
  const Score& own = a[context][method];
  return own.mass_s >= config_.min_context_s ? own.mse : a[kContexts][method].mse;
}

void LatencyAwarePredictor::score(double t_s, const MotionState& state, double dt_s) noexcept {
  // Half a sample interval either side counts as "the sample for that target".
  const double tol = 0.5 * std::max(dt_s, 1e-6);
  const double lambda = std::min(1.0, dt_s / config_.score_time_constant_s);
  while (pending_size_ > 0) {
    const Pending& p = pending_[pending_head_];
    if (p.target_s > t_s + tol) break;
    if (p.target_s >= t_s - tol) {
      for (int i = 0; i < 3; ++i) {
        const auto iu = static_cast<std::size_t>(i);
        for (const std::size_t ctx : {static_cast<std::size_t>(p.context[iu]), kContexts}) {
          for (std::size_t m = 0; m < kMethods; ++m) {
            const double e = p.predicted[m](i) - state.position_mm(i);
            Score& s = scores_[iu][ctx][m];
            // The first score of a context starts its average; later ones blend in.
            s.mse = s.mass_s > 0.0 ? s.mse + lambda * (e * e - s.mse) : e * e;
            s.mass_s = std::min(kMassCap_s, s.mass_s + dt_s);
          }
        }
      }
    }
    pending_head_ = (pending_head_ + 1) % kMaxPending;
    --pending_size_;
  }
}

void LatencyAwarePredictor::update_weights(double dt_s) noexcept {
  const double beta = config_.weight_smoothing_s > 0.0 ? dt_s / (dt_s + config_.weight_smoothing_s) : 1.0;
  for (int i = 0; i < 3; ++i) {
    const auto iu = static_cast<std::size_t>(i);
    const std::size_t ctx = current_context_[iu];
    if (scores_[iu][kContexts][kKf4].mass_s < config_.min_context_s) continue;  // keep the prior
    std::array<double, kMethods> mse{};
    double best = INFINITY;
    for (std::size_t m = 0; m < kMethods; ++m) {
      mse[m] = effective_mse(i, ctx, m) + 1e-9;
      if (m == 0 && !config_.include_none) continue;
      best = std::min(best, mse[m]);
    }
    std::array<double, kMethods> raw{};
    double sum = 0.0;
    for (std::size_t m = 0; m < kMethods; ++m) {
      if (m == 0 && !config_.include_none) continue;
      raw[m] = std::pow(best / mse[m], config_.sharpness);
      sum += raw[m];
    }
    for (std::size_t m = 0; m < kMethods; ++m) {
      const double target = raw[m] / sum;
      weight_[m](i) += beta * (target - weight_[m](i));
    }
  }
}

bool LatencyAwarePredictor::observe(double t_s, const MotionState& state) noexcept {
  if (!std::isfinite(t_s) || (ready_ && !(t_s > last_time_s_))) return false;
  bool accepted = true;
  for (RemotePredictor& p : predictors_) accepted = p.observe(t_s, state) && accepted;
  if (!accepted) {  // non-finite: none of them took it (they share the checks)
    return false;
  }
  const double dt_s = ready_ ? t_s - last_time_s_ : 0.0;
  if (ready_) score(t_s, state, dt_s);
  last_time_s_ = t_s;
  ready_ = true;
  for (int i = 0; i < 3; ++i) current_context_[static_cast<std::size_t>(i)] = context_of(i, state);
  if (dt_s > 0.0) update_weights(dt_s);

  const double tau = horizon_set_ ? horizon_s_ : requested_horizon_s_;
  if (tau > 0.0 && pending_size_ < kMaxPending) {
    Pending& p = pending_[(pending_head_ + pending_size_) % kMaxPending];
    p.target_s = t_s + tau;
    for (std::size_t m = 0; m < kMethods; ++m) p.predicted[m] = predictors_[m].predict(t_s + tau).position_mm;
    p.context = current_context_;
    ++pending_size_;
  }
  return true;
}

MotionState LatencyAwarePredictor::predict(double t_s) const noexcept {
  if (!ready_) return MotionState{};
  if (std::isfinite(t_s) && t_s > last_time_s_) requested_horizon_s_ = t_s - last_time_s_;
  MotionState out;
  out.position_mm.setZero();
  for (std::size_t m = 0; m < kMethods; ++m) {
    const Vec3& w = weight_[m];
    if (!(w.array() > 0.0).any()) continue;
    const MotionState s = predictors_[m].predict(t_s);
    out.position_mm += w.cwiseProduct(s.position_mm);
    out.velocity_mm_s += w.cwiseProduct(s.velocity_mm_s);
    out.acceleration_mm_s2 += w.cwiseProduct(s.acceleration_mm_s2);
    out.jerk_mm_s3 += w.cwiseProduct(s.jerk_mm_s3);
  }
  return out;
}

}  // namespace telementor::predictor
