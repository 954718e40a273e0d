// The IMM bank of jerk models (imm.hpp): configuration errors, rejection of bad samples, exact
// tracking of what its models contain, and its adaptation across rates and motions.
#include "telementor/error.hpp"
#include "telementor/predictor/imm.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <cstdio>
#include <initializer_list>
#include <numbers>
#include <utility>
#include <vector>

#include "telementor/predictor/estimation.hpp"
#include "telementor/predictor/sensor.hpp"
#include "telementor/predictor/trajectory.hpp"

namespace tp = telementor::predictor;
using tp::Vec3;

TEST(ImmConfig, NamesTheBadField) {
  tp::ImmConfig c;
  c.models = 1;
  EXPECT_NE(c.validate().find("models"), std::string::npos);
  EXPECT_THROW(tp::ImmJerkFilter{c}, telementor::InvalidArgument);
  c = {};
  c.sigma_high_mm_s3 = c.sigma_low_mm_s3 / 2;
  EXPECT_NE(c.validate().find("sigma_high_mm_s3"), std::string::npos);
  c = {};
  c.switch_rate_per_s = 0.0;
  EXPECT_NE(c.validate().find("switch_rate_per_s"), std::string::npos);
  c = {};
  c.resolution_mm = std::nan("");
  EXPECT_NE(c.validate().find("resolution_mm"), std::string::npos);
  EXPECT_TRUE(tp::ImmConfig{}.validate().empty());
  // The bank spans its range evenly in log σ.
  const tp::ImmConfig d;
  EXPECT_DOUBLE_EQ(d.sigma_mm_s3(0), d.sigma_low_mm_s3);
  EXPECT_NEAR(d.sigma_mm_s3(d.models - 1), d.sigma_high_mm_s3, 1e-6 * d.sigma_high_mm_s3);
}

TEST(Imm, RejectsNonFiniteSamplesAndKeepsItsState) {
  tp::ImmJerkFilter f;
  EXPECT_EQ(f.update(std::nan(""), 0.0), tp::UpdateStatus::rejected);
  EXPECT_FALSE(f.initialized());
  EXPECT_EQ(f.update(1.0, 0.0), tp::UpdateStatus::initialized);
  for (int k = 1; k < 200; ++k) EXPECT_EQ(f.update(1.0 + 0.1 * k, 0.001), tp::UpdateStatus::ok);
  const Eigen::Vector4d before = f.state();
  EXPECT_EQ(f.update(INFINITY, 0.001), tp::UpdateStatus::rejected);
  EXPECT_EQ(f.update(1.0, -0.001), tp::UpdateStatus::rejected);
  EXPECT_EQ(f.state(), before);
  double total = 0.0;
  for (int m = 0; m < f.config().models; ++m) total += f.probability(m);
  EXPECT_NEAR(total, 1.0, 1e-12);
}

TEST(Imm, TracksAConstantVelocityExactlyWithoutNoise) {
  tp::ImmConfig c;
  c.resolution_mm = 1e-4;
  tp::ImmJerkFilter3 f(c);
  for (int k = 0; k < 500; ++k) f.update(Vec3(2.0, -1.0, 0.5) + Vec3(100.0, -50.0, 0.0) * (k * 0.002), k == 0 ? 0.0 : 0.002);
  const tp::MotionState s = f.state();
  EXPECT_NEAR(s.velocity_mm_s.x(), 100.0, 1e-3);
  EXPECT_NEAR(s.velocity_mm_s.y(), -50.0, 1e-3);
  EXPECT_NEAR(s.acceleration_mm_s2.x(), 0.0, 0.1);
  // predict() extrapolates the combined state along the model.
  EXPECT_NEAR(f.predict(0.05).position_mm.x() - s.position_mm.x(), 100.0 * 0.05, 1e-3);
}

// On a calm path the bank leans on its calm models, on a fast one on its agile ones: the
// σ_j it behaves like follows the motion, whatever the rate.
TEST(Imm, EffectiveSigmaFollowsTheMotion) {
  auto run = [](double scale_mm, double duration_s, double rate_hz) {
    const tp::MinimumJerkTrajectory path(std::vector<tp::ViaPoint>{
        {Vec3(0, 0, 0), 0.0}, {Vec3(1, 0.5, -0.3) * scale_mm, duration_s / 2}, {Vec3(0.2, 1, 0) * scale_mm, duration_s}});
    tp::ImmConfig c;
    c.resolution_mm = 0.02;
    tp::ImmJerkFilter3 f(c);
    tp::UniformNoise noise(0.02, 5);
    double log_sigma = 0.0;
    int n = 0;
    for (int k = 0; k * (1.0 / rate_hz) <= duration_s; ++k) {
      f.update(path.evaluate(k / rate_hz).position_mm + noise.vector(), k == 0 ? 0.0 : 1.0 / rate_hz);
      if (k / rate_hz > 0.2) {
        log_sigma += std::log(f.effective_sigma_mm_s3(0));
        ++n;
      }
    }
    return std::exp(log_sigma / n);
  };
  for (double rate : {100.0, 1000.0}) {
    const double calm = run(20.0, 3.0, rate);   // ~15 mm/s
    const double fast = run(300.0, 0.6, rate);  // ~1.2 m/s
    EXPECT_GT(fast, 5.0 * calm) << rate << " Hz";
  }
}

// The three axes run side by side on SIMD lanes: each must give exactly what a single-axis bank
// gives on that axis alone, at fixed and irregular steps (the lanes share only dt and Φ).
TEST(Imm, EachLaneIsTheSingleAxisBank) {
  tp::ImmConfig c;
  c.resolution_mm = 0.02;
  tp::ImmJerkFilter3 three(c);
  std::array<tp::ImmJerkFilter, 3> single{tp::ImmJerkFilter(c), tp::ImmJerkFilter(c), tp::ImmJerkFilter(c)};
  tp::UniformNoise noise(0.02, 11);
  double t = 0.0;
  for (int k = 0; k < 3000; ++k) {
    const double dt = k == 0 ? 0.0 : (k % 7 == 0 ? 0.0017 : 0.001);
    t += dt;
    // Different motion per axis: a slow drift, a fast reach, a decaying 40 Hz vibration.
    const Vec3 z = Vec3(5.0 * t, 200.0 * std::tanh(4.0 * (t - 1.0)), 0.5 * std::exp(-2.0 * t) * std::sin(80.0 * std::numbers::pi * t)) +
                   noise.vector();
    ASSERT_EQ(three.update(z, dt), single[0].update(z.x(), dt));
    for (int i = 1; i < 3; ++i) single[static_cast<std::size_t>(i)].update(z(i), dt);
  }
  const tp::MotionState s = three.state();
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector4d& x = single[static_cast<std::size_t>(i)].state();
    EXPECT_NEAR(s.position_mm(i), x(0), 1e-9 * (1.0 + std::abs(x(0)))) << i;
    EXPECT_NEAR(s.velocity_mm_s(i), x(1), 1e-9 * (1.0 + std::abs(x(1)))) << i;
    EXPECT_NEAR(s.acceleration_mm_s2(i), x(2), 1e-9 * (1.0 + std::abs(x(2)))) << i;
    EXPECT_NEAR(s.jerk_mm_s3(i), x(3), 1e-9 * (1.0 + std::abs(x(3)))) << i;
    for (int m = 0; m < c.models; ++m)
      EXPECT_NEAR(three.probability(i, m), single[static_cast<std::size_t>(i)].probability(m), 1e-9) << i << " " << m;
  }
  // The three axes moved differently, so their banks lean on different models.
  EXPECT_GT(three.effective_sigma_mm_s3(1), 3.0 * three.effective_sigma_mm_s3(0));
}

// The 256-bit path (on a CPU with AVX) must be the SSE2 path, bit for bit: same operations in
// the same order, only wider registers. Skipped where the CPU has no AVX (nothing to compare).
TEST(Imm, TheAvxPathIsBitwiseTheGenericPath) {
  if (!tp::detail::imm_avx_available()) GTEST_SKIP() << "this CPU has no AVX";
  tp::ImmConfig c;
  c.resolution_mm = 0.05;
  tp::detail::set_imm_avx_allowed(false);
  tp::ImmJerkFilter3 generic(c);
  tp::detail::set_imm_avx_allowed(true);
  tp::ImmJerkFilter3 avx(c);
  // The shadow (on by default) runs inside the AVX step: z's decaying 60 Hz vibration must
  // move the acceleration away from the bank's alone, or its path was not exercised.
  tp::ImmConfig bank_only = c;
  bank_only.vibration_split_hz = 0.0;
  tp::ImmJerkFilter3 bank(bank_only);
  double shadow_moved_mm_s2 = 0.0;
  tp::UniformNoise noise(0.05, 5);
  double t = 0.0;
  for (int k = 0; k < 4000; ++k) {
    const double dt = k == 0 ? 0.0 : (k % 5 == 0 ? 0.0023 : (k % 11 == 0 ? 0.0 : 0.001));
    t += dt;
    const Vec3 z = Vec3(30.0 * std::sin(2.0 * t), 300.0 * std::tanh(5.0 * (t - 2.0)),
                        0.8 * std::exp(-3.0 * t) * std::sin(120.0 * std::numbers::pi * t)) +
                   noise.vector();
    ASSERT_EQ(avx.update(z, dt), generic.update(z, dt));
    bank.update(z, dt);
    const tp::MotionState a = avx.state(), g = generic.state();
    shadow_moved_mm_s2 = std::max(shadow_moved_mm_s2, std::abs(a.acceleration_mm_s2.z() - bank.state().acceleration_mm_s2.z()));
    for (int i = 0; i < 3; ++i) {
      ASSERT_EQ(a.position_mm(i), g.position_mm(i)) << k << " " << i;
      ASSERT_EQ(a.velocity_mm_s(i), g.velocity_mm_s(i)) << k << " " << i;
      ASSERT_EQ(a.acceleration_mm_s2(i), g.acceleration_mm_s2(i)) << k << " " << i;
      ASSERT_EQ(a.jerk_mm_s3(i), g.jerk_mm_s3(i)) << k << " " << i;
      for (int m = 0; m < c.models; ++m) ASSERT_EQ(avx.probability(i, m), generic.probability(i, m)) << k;
    }
  }
  EXPECT_GT(shadow_moved_mm_s2, 100.0);
}

namespace {

// A slow 100 mm reach (peak 190 mm/s) along x, sampled at rate_hz with uniform ±noise_mm, and
// vibrations of vibration_mm at vibration_hz decaying over decay_s from each onset. The
// acceleration and velocity RMSE after 0.1 s, against the truth (vibration included).
struct ShadowCase {
  double rate_hz = 1000.0;
  double noise_mm = 0.03;
  double vibration_mm = 0.5;
  double vibration_hz = 40.0;
  double decay_s = 0.05;
  std::vector<double> onsets_s{0.6, 1.3};
};
struct ShadowCaseErrors {
  double a_rmse = 0.0, v_rmse = 0.0;
};
ShadowCaseErrors run_shadow_case(const tp::ImmConfig& config, const ShadowCase& sc) {
  tp::ImmJerkFilter3 f(config);
  tp::UniformNoise noise(sc.noise_mm, 3);
  double sa = 0.0, sv = 0.0;
  int n = 0;
  const int samples = static_cast<int>(2.0 * sc.rate_hz);
  for (int k = 0; k <= samples; ++k) {
    const double t = k / sc.rate_hz;
    const double w = 2.0 * std::numbers::pi * 0.5;
    double x = 50.0 * (1.0 - std::cos(w * t)), v = 50.0 * w * std::sin(w * t), a = 50.0 * w * w * std::cos(w * t);
    for (const double t0 : sc.onsets_s) {
      if (t < t0) continue;
      const double u = t - t0, om = 2.0 * std::numbers::pi * sc.vibration_hz, e = std::exp(-u / sc.decay_s),
                   d = -1.0 / sc.decay_s, A = sc.vibration_mm;
      x += A * e * std::sin(om * u);
      v += A * e * (d * std::sin(om * u) + om * std::cos(om * u));
      a += A * e * ((d * d - om * om) * std::sin(om * u) + 2.0 * d * om * std::cos(om * u));
    }
    f.update(Vec3(x, 0.0, 0.0) + noise.vector(), k == 0 ? 0.0 : 1.0 / sc.rate_hz);
    if (t < 0.1) continue;
    sa += std::pow(f.state().acceleration_mm_s2.x() - a, 2);
    sv += std::pow(f.state().velocity_mm_s.x() - v, 2);
    ++n;
  }
  return {std::sqrt(sa / n), std::sqrt(sv / n)};
}

tp::ImmConfig shadow_config(double split_hz, double resolution_mm = 0.03) {
  tp::ImmConfig c;
  c.resolution_mm = resolution_mm;
  c.vibration_split_hz = split_hz;
  return c;
}

}  // namespace

// The shadow model (ImmConfig::vibration_split_hz): on a slow reach with decaying 40 Hz contact
// vibrations the output's acceleration leaves the vibration the bank chases late, so it errs
// less against the truth (vibration included); on the same reach without vibration it changes
// the acceleration little. Position is the bank's either way, and so is the velocity when it
// is not to lean on the shadow (shadow_velocity_share = 0).
TEST(Imm, TheShadowKeepsTheMotionsAccelerationThroughAVibration) {
  // The errors without the shadow and with it.
  const auto compare = [](const char* name, const ShadowCase& sc) {
    const auto off = run_shadow_case(shadow_config(0.0), sc), on = run_shadow_case(shadow_config(15.0), sc);
    std::printf("%s: a RMSE %.1f -> %.1f mm/s^2, v RMSE %.3f -> %.3f mm/s with the shadow\n", name, off.a_rmse,
                on.a_rmse, off.v_rmse, on.v_rmse);
    return std::pair{off, on};
  };
  const ShadowCase vibrating;
  const auto [vib_off, vib_on] = compare("vibrating", vibrating);
  EXPECT_LT(vib_on.a_rmse, 0.8 * vib_off.a_rmse);
  EXPECT_LT(vib_on.v_rmse, 1.05 * vib_off.v_rmse);
  tp::ImmConfig bank_velocity = shadow_config(15.0);
  bank_velocity.shadow_velocity_share = 0.0;
  EXPECT_EQ(run_shadow_case(bank_velocity, vibrating).v_rmse, vib_off.v_rmse);
  ShadowCase smooth;
  smooth.onsets_s.clear();
  const auto [smooth_off, smooth_on] = compare("smooth", smooth);
  EXPECT_LT(smooth_on.a_rmse, 1.1 * smooth_off.a_rmse);
  EXPECT_LT(smooth_on.v_rmse, 1.1 * smooth_off.v_rmse);
}

// At a low sampling rate (160 Hz, a 48 Hz vibration: 3.3 samples a period) a vibration turns
// the bank agile within a sample or two, before the detector has seen an oscillation, and keeps
// it agile while it lasts; a shadow whose σ_j rose as fast as it falls (shadow_rise_s =
// shadow_follow_s, the first design) climbed with it through a train of vibrations decaying
// over 0.1 s (the family's longest) and then chased them too. The slow rise keeps it calm.
// With the matched one-pole split the fast rise erred 20153 and the slow one 12380 mm/s²; the
// Tustin split sees the vibration sooner, so the fast rise does less harm (10691 against 8777),
// and on the generated family the slow rise still matters: shadow_rise_s = 0.05 s puts 25 of
// seeds 1–6's 288 members over the acceleration bound, 0.4 s puts 1.
TEST(Imm, TheShadowStaysCalmThroughAVibrationsOnsetAtALowRate) {
  ShadowCase train;
  train.rate_hz = 160.0;
  train.vibration_hz = 48.0;
  train.decay_s = 0.1;
  train.onsets_s = {0.6, 0.9, 1.2};
  const double bank = run_shadow_case(shadow_config(0.0), train).a_rmse;
  const double slow_rise = run_shadow_case(shadow_config(15.0), train).a_rmse;
  tp::ImmConfig fast = shadow_config(15.0);
  fast.shadow_rise_s = fast.shadow_follow_s;
  const double fast_rise = run_shadow_case(fast, train).a_rmse;
  std::printf("160 Hz, 48 Hz vibration: a RMSE bank %.1f, rise as fast as the fall %.1f, slow rise %.1f mm/s^2\n",
              bank, fast_rise, slow_rise);
  EXPECT_LT(slow_rise, 0.9 * fast_rise);
  EXPECT_LT(slow_rise, 0.5 * bank);
}

// The vibration detector's split (ImmStepModel::split_*) is the analog one-pole at
// vibration_split_hz at every rate: 1/√2 at the cutoff, and a vibration at 0.3× the sampling
// rate (the family's highest) attenuated at least as much as the analog filter would. The
// matched one-pole it replaced passed 0.50 of a 31.5 Hz vibration at 105 Hz where the analog
// filter passes 0.43, so the detector read half of it as motion.
TEST(Imm, TheVibrationSplitKeepsItsCutoffAtEveryRate) {
  const tp::ImmConfig config;  // 15 Hz
  const double fc = config.vibration_split_hz;
  for (const double rate_hz : {100.0, 105.0, 160.0, 500.0, 1000.0, 4000.0}) {
    SCOPED_TRACE(rate_hz);
    tp::ImmStepModel step;
    step.prepare(1.0 / rate_hz, config);
    ASSERT_FALSE(step.split_passes_all);
    // H(z) = g (1 + z⁻¹) / (1 + f z⁻¹) on the unit circle.
    const auto gain = [&](double hz) {
      const double w = 2.0 * std::numbers::pi * hz / rate_hz;
      const std::complex<double> zi = std::polar(1.0, -w);
      return std::abs(step.split_gain * (1.0 + zi) / (1.0 + step.split_feedback * zi));
    };
    EXPECT_NEAR(gain(0.0), 1.0, 1e-12);
    EXPECT_NEAR(gain(fc), std::numbers::sqrt2 / 2.0, 1e-9);
    const double vibration_hz = 0.3 * rate_hz;
    EXPECT_LE(gain(vibration_hz), 1.0 / std::hypot(1.0, vibration_hz / fc) + 1e-12);
    EXPECT_LT(gain(0.5 * rate_hz), 1e-9);  // the zero at Nyquist
  }
  // Sampled at 30 Hz, 15 Hz is Nyquist: nothing can be told apart, everything is motion.
  tp::ImmStepModel coarse;
  coarse.prepare(1.0 / 30.0, config);
  EXPECT_TRUE(coarse.split_passes_all);
  EXPECT_EQ(coarse.split_gain, 1.0);
  EXPECT_EQ(coarse.split_feedback, 0.0);
}

// The velocity leans on the shadow (shadow_velocity_share) only as far as the shadow still
// explains the samples. Through contact vibrations that stand out of the noise the bank's
// velocity chases them late as its acceleration does, and leaning on the shadow errs less. On
// FOAW's test signal the bank tracks the 80 Hz component, the shadow's residuals grow and the
// velocity stays the bank's: without that gate (share · w alone) the signal's score went
// 0.43 → 2.15 at 1 kHz.
TEST(Imm, TheVelocityLeansOnTheShadowOnlyWhileTheShadowExplainsTheSamples) {
  tp::ImmConfig share = shadow_config(15.0), bank_velocity = share;
  bank_velocity.shadow_velocity_share = 0.0;
  ShadowCase vibrating;
  vibrating.rate_hz = 500.0;
  vibrating.vibration_hz = 60.0;
  vibrating.decay_s = 0.1;
  vibrating.onsets_s = {0.4, 0.8, 1.2, 1.6};
  const double vib_bank = run_shadow_case(bank_velocity, vibrating).v_rmse;
  const double vib_share = run_shadow_case(share, vibrating).v_rmse;

  const auto foaw = [](const tp::ImmConfig& config) {
    const tp::FoawSignal signal = tp::foaw_signal(1000.0, true, 1);
    tp::ImmConfig c = config;
    c.resolution_mm = signal.noise_mm;
    tp::ImmJerkFilter3 f(c);
    tp::EstimatedTrack track;
    for (std::size_t k = 0; k < signal.samples.size(); ++k) {
      f.update(signal.samples.position_mm[k], k == 0 ? 0.0 : signal.samples.t_s[k] - signal.samples.t_s[k - 1]);
      track.t_s.push_back(signal.samples.t_s[k]);
      track.states.push_back(f.state());
    }
    return tp::foaw_score(signal, track);
  };
  const double foaw_bank = foaw(bank_velocity), foaw_share = foaw(share);
  std::printf("velocity, the bank's -> leaning on the shadow: vibrating RMSE %.2f -> %.2f mm/s, FOAW's signal "
              "%.3f -> %.3f\n", vib_bank, vib_share, foaw_bank, foaw_share);
  EXPECT_LT(vib_share, 0.9 * vib_bank);
  EXPECT_LE(foaw_share, foaw_bank);
}

// A position with one bad coordinate is not a position: no axis takes it.
TEST(Imm, ANonFiniteCoordinateRejectsTheWholeSample) {
  tp::ImmJerkFilter3 f;
  for (int k = 0; k < 100; ++k) f.update(Vec3(0.1 * k, -0.2 * k, 0.05 * k), k == 0 ? 0.0 : 0.001);
  const tp::MotionState before = f.state();
  EXPECT_EQ(f.update(Vec3(10.0, std::nan(""), 3.0), 0.001), tp::UpdateStatus::rejected);
  EXPECT_EQ(f.state().position_mm, before.position_mm);
  EXPECT_EQ(f.state().velocity_mm_s, before.velocity_mm_s);
}
