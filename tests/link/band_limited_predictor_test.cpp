#include "telementor/link/band_limited_predictor.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "telementor/predictor/band_limit.hpp"

using namespace telementor;
using namespace telementor::link;
using Vec3 = Eigen::Vector3d;

namespace {

constexpr double kTs = 1e-3;
constexpr double kTau = 0.08;  // the playout delay being compensated

// A sinusoid's exact p, v, a, j at t (mm and derivatives), amplitude 5 mm on every axis.
predictor::MotionState sine(double f_hz, double t) {
  const double w = 2.0 * std::numbers::pi * f_hz, a = 5.0;
  predictor::MotionState s;
  s.position_mm = Vec3::Constant(a * std::sin(w * t));
  s.velocity_mm_s = Vec3::Constant(a * w * std::cos(w * t));
  s.acceleration_mm_s2 = Vec3::Constant(-a * w * w * std::sin(w * t));
  s.jerk_mm_s3 = Vec3::Constant(-a * w * w * w * std::cos(w * t));
  return s;
}

struct Result {
  double compensation_rms_mm;  // |prediction − newest state|: what the predictor adds
  double error_rms_mm;         // against the true state τ later
};

Result run(StatePredictor& p, double f_hz, double seconds = 4.0, double tau = kTau) {
  double comp2 = 0.0, err2 = 0.0;
  int n = 0;
  for (int k = 0; k * kTs < seconds; ++k) {
    const double t = k * kTs;
    p.observe(t, sine(f_hz, t));
    const predictor::MotionState out = p.predict(t + tau);
    if (t < 1.0) continue;  // filter settling
    comp2 += (out.position_mm.x() - sine(f_hz, t).position_mm.x()) * (out.position_mm.x() - sine(f_hz, t).position_mm.x());
    err2 += std::pow(out.position_mm.x() - sine(f_hz, t + tau).position_mm.x(), 2);
    ++n;
  }
  return {std::sqrt(comp2 / n), std::sqrt(err2 / n)};
}

predictor::RemotePredictorConfig kf4() {
  predictor::RemotePredictorConfig c;
  c.method = predictor::Method::kf4;
  return c;
}

TEST(BandLimitedPredictor, SlowMotionIsPredictedAlmostAsWellAsWithoutTheLimit) {
  RemoteStatePredictor raw(kf4()), inner(kf4());
  BandLimitedPredictor limited(inner, 1.5);
  const Result r_raw = run(raw, 0.3);
  const Result r_lim = run(limited, 0.3);
  // Delayed by 80 ms, a 0.3 Hz, 5 mm sine is off by 2·5·sin(π·0.3·0.08) ≈ 0.53 mm rms.
  EXPECT_LT(r_raw.error_rms_mm, 0.01);
  EXPECT_LT(r_lim.error_rms_mm, 0.15);  // most of the delay error removed
}

TEST(BandLimitedPredictor, FastMotionIsPassedDelayedNotAmplified) {
  RemoteStatePredictor raw(kf4()), inner(kf4());
  BandLimitedPredictor limited(inner, 1.5);
  // At 12 Hz (ωτ ≈ 6) the cubic Taylor step has a gain of ~33 over the 5 mm motion.
  const Result r_raw = run(raw, 12.0);
  const Result r_lim = run(limited, 12.0);
  EXPECT_GT(r_raw.compensation_rms_mm, 50.0);
  // Two first-order stages at 2.3 Hz each (−3 dB of the pair at 1.5 Hz) take ~28 out of it.
  EXPECT_LT(r_lim.compensation_rms_mm, 0.05 * r_raw.compensation_rms_mm);
  EXPECT_LT(r_lim.compensation_rms_mm, 2.0 * 5.0 / std::sqrt(2.0));
}

TEST(BandLimitedPredictor, ZeroBandwidthIsTheInnerPredictor) {
  RemoteStatePredictor a(kf4()), inner(kf4());
  BandLimitedPredictor off(inner, 0.0);
  for (int k = 0; k < 100; ++k) {
    a.observe(k * kTs, sine(2.0, k * kTs));
    off.observe(k * kTs, sine(2.0, k * kTs));
    EXPECT_EQ(a.predict(k * kTs + kTau).position_mm, off.predict(k * kTs + kTau).position_mm);
  }
}

// The band that is safe to predict shrinks with the horizon: at most `max_cycles` per
// horizon. Short horizons keep the full band; long ones pass less of a 3 Hz motion.
TEST(BandLimitedPredictor, LongHorizonsLowerTheCutoff) {
  RemoteStatePredictor inner(kf4()), inner_fixed(kf4()), inner_short(kf4()), inner_short_fixed(kf4());
  BandLimitedPredictor p(inner, 1.5, 0.25), fixed(inner_fixed, 1.5);
  EXPECT_DOUBLE_EQ(p.cutoff_hz(0.08), 1.5);
  EXPECT_DOUBLE_EQ(p.cutoff_hz(0.25), 1.0);
  EXPECT_DOUBLE_EQ(p.cutoff_hz(0.5), 0.5);
  EXPECT_DOUBLE_EQ(p.cutoff_hz(0.0), 1.5);
  EXPECT_DOUBLE_EQ(fixed.cutoff_hz(0.25), 1.5);
  const Result long_scaled = run(p, 3.0, 4.0, 0.25);
  const Result long_fixed = run(fixed, 3.0, 4.0, 0.25);
  EXPECT_LT(long_scaled.compensation_rms_mm, 0.8 * long_fixed.compensation_rms_mm);
  BandLimitedPredictor short_scaled(inner_short, 1.5, 0.25), short_fixed(inner_short_fixed, 1.5);
  EXPECT_DOUBLE_EQ(run(short_scaled, 3.0).compensation_rms_mm, run(short_fixed, 3.0).compensation_rms_mm);
}

TEST(BandLimitedPredictor, EasesInAfterReset) {
  RemoteStatePredictor inner(kf4());
  BandLimitedPredictor p(inner, 1.5);
  const predictor::MotionState s = sine(1.0, 0.2);
  p.observe(0.2, s);
  EXPECT_EQ(p.predict(0.2 + kTau).position_mm, s.position_mm);  // no compensation yet
  p.reset();
  p.observe(0.3, sine(1.0, 0.3));
  EXPECT_EQ(p.predict(0.3 + kTau).position_mm, sine(1.0, 0.3).position_mm);
}

}  // namespace

// Every link that band-limits a RemotePredictor tells its auto method the same band, so auto
// scores what the loop renders; no band, no scoring band.
TEST(BandLimitedPredictor, AutoIsToldTheBandItsPredictionsPassThrough) {
  const predictor::RemotePredictorConfig base;
  const auto banded = scored_through_band(base, 1.5, 0.25);
  EXPECT_EQ(banded.auto_select.scored_band_hz, 1.5);
  EXPECT_EQ(banded.auto_select.scored_band_cycles, 0.25);
  const auto off = scored_through_band(base, 0.0, 0.25);
  EXPECT_EQ(off.auto_select.scored_band_hz, 0.0);
  EXPECT_EQ(off.auto_select.scored_band_cycles, 0.0);
  // The same cutoff rule as the limiter's own.
  RemoteStatePredictor inner(banded);
  BandLimitedPredictor band(inner, 1.5, 0.25);
  for (double h : {0.01, 0.1, 0.2, 0.5})
    EXPECT_EQ(band.cutoff_hz(h), predictor::band_cutoff_hz(banded.auto_select.scored_band_hz,
                                                           banded.auto_select.scored_band_cycles, h));
}
