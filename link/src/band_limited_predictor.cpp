#include "telementor/link/band_limited_predictor.hpp"

#include <algorithm>

#include "telementor/predictor/band_limit.hpp"

namespace telementor::link {

namespace {
predictor::MotionState minus(const predictor::MotionState& a, const predictor::MotionState& b) noexcept {
  predictor::MotionState d;
  d.position_mm = a.position_mm - b.position_mm;
  d.velocity_mm_s = a.velocity_mm_s - b.velocity_mm_s;
  d.acceleration_mm_s2 = a.acceleration_mm_s2 - b.acceleration_mm_s2;
  d.jerk_mm_s3 = a.jerk_mm_s3 - b.jerk_mm_s3;
  return d;
}
void blend(predictor::MotionState& y, const predictor::MotionState& x, double w) noexcept {
  y.position_mm += w * (x.position_mm - y.position_mm);
  y.velocity_mm_s += w * (x.velocity_mm_s - y.velocity_mm_s);
  y.acceleration_mm_s2 += w * (x.acceleration_mm_s2 - y.acceleration_mm_s2);
  y.jerk_mm_s3 += w * (x.jerk_mm_s3 - y.jerk_mm_s3);
}
}  // namespace

void BandLimitedPredictor::reset() noexcept {
  inner_.reset();
  have_last_ = false;
  have_filter_ = false;
}

void BandLimitedPredictor::observe(double t_s, const predictor::MotionState& state) noexcept {
  inner_.observe(t_s, state);
  last_ = state;
  last_t_s_ = t_s;
  have_last_ = true;
}

double BandLimitedPredictor::cutoff_hz(double horizon_s) const noexcept {
  return predictor::band_cutoff_hz(bandwidth_hz_, max_cycles_, horizon_s);
}

predictor::MotionState BandLimitedPredictor::predict(double t_s) const noexcept {
  // Past kMaxHorizonS the extrapolation is guesswork (the thesis evaluates 10–100 ms): a
  // stalled link or a ballooned T_d^max gets partial compensation, not a wild one.
  if (have_last_) t_s = std::min(t_s, last_t_s_ + kMaxHorizonS);
  const predictor::MotionState full = inner_.predict(t_s);
  if (!(bandwidth_hz_ > 0.0) || !have_last_) return full;
  const predictor::MotionState increment = minus(full, last_);
  if (!have_filter_) {
    // Start from no compensation: a fresh predictor's first increments are its least
    // trustworthy, and the filter then eases the compensation in.
    stage1_ = stage2_ = predictor::MotionState{};
    have_filter_ = true;
    last_predict_t_s_ = t_s;
  } else if (t_s > last_predict_t_s_) {
    const double dt = t_s - last_predict_t_s_;
    last_predict_t_s_ = t_s;
    const double w = predictor::band_stage_weight(cutoff_hz(t_s - last_t_s_), dt);
    blend(stage1_, increment, w);
    blend(stage2_, stage1_, w);
  }
  // The compensation never claims more displacement than the newest speed could make over
  // the horizon (×1.5, + 0.5 mm): when the remote stops, the filtered increment must not go
  // on carrying it, which is what sends a nearly free, passively held stylus flying.
  const double cap_mm = predictor::band_cap_mm(last_.velocity_mm_s.norm(), t_s - last_t_s_);
  const double dp = stage2_.position_mm.norm();
  const double scale = dp > cap_mm ? cap_mm / dp : 1.0;
  predictor::MotionState out = last_;
  out.position_mm += scale * stage2_.position_mm;
  out.velocity_mm_s += scale * stage2_.velocity_mm_s;
  out.acceleration_mm_s2 += stage2_.acceleration_mm_s2;
  out.jerk_mm_s3 += stage2_.jerk_mm_s3;
  return out;
}

}  // namespace telementor::link
