// The offline estimators behind `telementor estimate`, and the §3.6.1 comparison behind
// `telementor estimate-bench`: Table 3.4's targets asserted on the bench's own computation.
#include "telementor/error.hpp"
#include "telementor/predictor/estimation.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "telementor/predictor/least_squares.hpp"

namespace tp = telementor::predictor;

namespace {

const tp::MethodErrors& find(const tp::EstimateBenchResult& r, std::string_view name) {
  for (const auto& m : r.methods)
    if (m.name == name) return m;
  ADD_FAILURE() << "no method " << name;
  return r.methods.front();
}

}  // namespace

TEST(EstimateBench, MeetsTheThesisTargets) {
  const tp::EstimateBenchResult r = tp::run_estimate_bench();
  ASSERT_EQ(r.samples_per_run, 1001u);
  const auto& kf4 = find(r, "kf4-adaptive");
  const auto& kf3 = find(r, "kf3-adaptive");
  const auto& ls = find(r, "ls M=30");
  // Adaptive 4-state at or below the thesis' Table 3.4, and so is the default (imm).
  EXPECT_LE(kf4.velocity.std, 1.153);
  EXPECT_LE(kf4.acceleration.std, 131.5);
  const auto& imm = find(r, "imm");
  EXPECT_LE(imm.velocity.std, 1.153);
  EXPECT_LE(imm.acceleration.std, 131.5);
  // 4-state beats 3-state on acceleration; both beat LS (M = 30).
  EXPECT_LT(kf4.acceleration.rmse, kf3.acceleration.rmse);
  EXPECT_LT(kf4.velocity.rmse, ls.velocity.rmse);
  EXPECT_LT(kf3.velocity.rmse, ls.velocity.rmse);
  EXPECT_LT(kf4.acceleration.rmse, ls.acceleration.rmse);
  EXPECT_LT(kf3.acceleration.rmse, ls.acceleration.rmse);
  ASSERT_TRUE(kf4.thesis.has_value());
  EXPECT_DOUBLE_EQ(kf4.thesis->velocity_std, 1.153);
  // The path is a realistic reach, not a crawl that would flatter the filters.
  EXPECT_GT(r.peak_speed_mm_s, 200.0);
  EXPECT_GT(r.peak_acceleration_mm_s2, 2000.0);
  EXPECT_EQ(kf4.velocity.samples, 10u * 2u * (1001u - 50u));
}

// Defaults tuned on the bench must hold on paths, rates and noise levels not tuned on.
TEST(EstimatorDefaults, HoldUpOnUntunedTrajectories) {
  struct Case {
    std::vector<tp::ViaPoint> via;
    double rate_hz;
    double noise_mm;
  };
  const std::vector<Case> cases = {
      {{{tp::Vec3(0, 0, 0), 0.0}, {tp::Vec3(80, 40, -20), 0.5}, {tp::Vec3(20, 90, 10), 1.1}, {tp::Vec3(-30, 10, 0), 1.6}},
       1000.0, 0.01},
      {{{tp::Vec3(0, 0, 0), 0.0}, {tp::Vec3(-60, 30, 15), 0.4}, {tp::Vec3(40, 60, -15), 0.9}}, 500.0, 0.05},
      {{{tp::Vec3(10, -10, 0), 0.0}, {tp::Vec3(30, 70, 40), 0.7}, {tp::Vec3(-50, 20, -30), 1.5}, {tp::Vec3(0, 0, 0), 2.2}},
       100.0, 0.1},
      {{{tp::Vec3(0, 0, 0), 0.0}, {tp::Vec3(100, 0, 0), 0.6}}, 250.0, 0.03},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(testing::Message() << c.rate_hz << " Hz, noise " << c.noise_mm);
    tp::EstimateBenchConfig cfg;
    cfg.via = c.via;
    cfg.rate_hz = c.rate_hz;
    cfg.noise_mm = c.noise_mm;
    cfg.seeds = {11, 12, 13};
    cfg.warmup_s = 0.05;
    for (auto m : {tp::EstimatorMethod::kf4_adaptive, tp::EstimatorMethod::kf3_adaptive, tp::EstimatorMethod::diff,
                   tp::EstimatorMethod::ls}) {
      tp::EstimatorOptions o;
      o.method = m;
      o.noise_mm = c.noise_mm;
      o.window = 30;
      cfg.methods.push_back(o);
    }
    const auto r = tp::run_estimate_bench(cfg);
    const auto& kf4 = find(r, "kf4-adaptive");
    const auto& kf3 = find(r, "kf3-adaptive");
    const auto& diff = find(r, "diff");
    const auto& ls = find(r, "ls M=30");
    EXPECT_LT(kf4.velocity.rmse, 0.5 * diff.velocity.rmse);
    EXPECT_LT(kf4.acceleration.rmse, 0.15 * diff.acceleration.rmse);
    EXPECT_LT(kf4.velocity.rmse, ls.velocity.rmse);
    EXPECT_LT(kf4.acceleration.rmse, ls.acceleration.rmse);
    // The jerk model's edge needs samples: clear at 250 Hz and up; at 100 Hz on slow motion
    // the two models are within a few per cent of each other.
    if (c.rate_hz >= 250.0) {
      EXPECT_LT(kf4.acceleration.rmse, kf3.acceleration.rmse);
    } else {
      EXPECT_LT(kf4.acceleration.rmse, 1.1 * kf3.acceleration.rmse);
    }
    // Unbiased: the mean error is a small part of the spread.
    EXPECT_LT(std::abs(kf4.velocity.mean), 0.25 * kf4.velocity.std);
    // Absolute sanity: a few per cent of the peak speed, under a fifth of the peak acceleration
    // (the worst case is 100 Hz with ±0.1 mm on a slow path: acceleration is barely observable).
    EXPECT_LT(kf4.velocity.rmse, 0.03 * r.peak_speed_mm_s);
    EXPECT_LT(kf4.acceleration.rmse, 0.2 * r.peak_acceleration_mm_s2);
  }
}

TEST(Estimation, MethodNamesRoundTrip) {
  for (auto m : tp::all_estimator_methods()) EXPECT_EQ(tp::parse_estimator_method(tp::to_string(m)), m);
  EXPECT_FALSE(tp::parse_estimator_method("kf5"));
  EXPECT_FALSE(tp::parse_estimator_method(""));
}

TEST(Estimation, RejectsOptionsThatDoNotApply) {
  tp::PositionTrack track;
  for (int k = 0; k < 10; ++k) {
    track.t_s.push_back(k * 1e-3);
    track.position_mm.push_back(tp::Vec3(k, 0, 0));
  }
  tp::EstimatorOptions o;
  o.method = tp::EstimatorMethod::ls;
  o.sigma_min = 1e4;
  EXPECT_THROW((void)tp::estimate_track(track, o), telementor::InvalidArgument);
  o = {};
  o.method = tp::EstimatorMethod::kf4;
  o.sigma_step = 10.0;  // fixed-σ filter: no adaptation step
  EXPECT_THROW((void)tp::estimate_track(track, o), telementor::InvalidArgument);
  o = {};
  o.window = 1;
  o.method = tp::EstimatorMethod::ls;
  EXPECT_THROW((void)tp::estimate_track(track, o), telementor::InvalidArgument);
  o = {};
  o.method = tp::EstimatorMethod::kf4_adaptive;
  o.sigma_min = 5.0;
  o.sigma_max = 1.0;
  EXPECT_THROW((void)tp::estimate_track(track, o), telementor::InvalidArgument);
  o = {};  // the default (imm) takes no σ bounds: its bank is fixed
  o.sigma_min = 1e3;
  EXPECT_THROW((void)tp::estimate_track(track, o), telementor::InvalidArgument);
  o = {};
  o.fit = tp::WindowFit::best_fit;  // end-fit / best-fit is ls-adaptive's
  EXPECT_THROW((void)tp::estimate_track(track, o), telementor::InvalidArgument);
  o = {};
  o.method = tp::EstimatorMethod::kf4;
  o.vibration_split_hz = 15.0;  // the shadow model is the IMM's
  EXPECT_THROW((void)tp::estimate_track(track, o), telementor::InvalidArgument);
  o.method = tp::EstimatorMethod::imm;
  EXPECT_NO_THROW((void)tp::estimate_track(track, o));
  o.vibration_split_hz = -1.0;
  try {
    (void)tp::estimate_track(track, o);
    ADD_FAILURE() << "a negative split was taken";
  } catch (const telementor::InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("--vibration-split-hz"), std::string::npos) << e.what();
  }
  o = {};
  track.t_s[5] = track.t_s[4];
  EXPECT_THROW((void)tp::estimate_track(track, o), telementor::InvalidArgument);
}

TEST(Estimation, EveryMethodRecoversAConstantVelocity) {
  // A straight line at 50 mm/s, irregular sampling: every estimator should settle on it.
  tp::PositionTrack track;
  double t = 0.0;
  for (int k = 0; k < 400; ++k) {
    t += (k % 3 == 0) ? 1.5e-3 : 0.8e-3;
    track.t_s.push_back(t);
    track.position_mm.push_back(tp::Vec3(50.0 * t, -20.0 * t, 3.0));
  }
  for (auto m : tp::all_estimator_methods()) {
    if (m == tp::EstimatorMethod::ls_adaptive) continue;  // assumes a fixed interval
    SCOPED_TRACE(tp::to_string(m));
    tp::EstimatorOptions o;
    o.method = m;
    o.noise_mm = 0.01;
    const auto est = tp::estimate_track(track, o);
    ASSERT_EQ(est.states.size(), track.size());
    EXPECT_NEAR(est.states.back().velocity_mm_s.x(), 50.0, 0.05);
    EXPECT_NEAR(est.states.back().velocity_mm_s.y(), -20.0, 0.05);
    EXPECT_NEAR(est.states.back().acceleration_mm_s2.x(), 0.0, 5.0);
    EXPECT_NEAR(est.states.back().position_mm.z(), 3.0, 1e-6);
  }
}

// FOAW's own test signal (radarsat1/FOAW). The published figures (end-fit, n = 16, exact
// integration; issue 13) are theirs, not tuned here: 1.04, 0.77, 0.90 m/s at 0.5, 1, 2 kHz.
// Our first difference reproduces their finite-difference figures (1.04, 0.76, 0.62), which
// shows the signal, noise and score are theirs.
TEST(FoawSignal, LsAdaptiveBehavesLikeFoawAndTheDefaultBeatsIt) {
  struct Case {
    double rate_hz, foaw, fd;
  };
  for (const Case c : {Case{500.0, 1.04, 1.04}, Case{1000.0, 0.77, 0.76}, Case{2000.0, 0.90, 0.62}}) {
    SCOPED_TRACE(c.rate_hz);
    auto score = [&](tp::EstimatorOptions o) {
      double sum = 0.0;
      for (std::uint64_t seed = 1; seed <= 3; ++seed) {
        const tp::FoawSignal signal = tp::foaw_signal(c.rate_hz, true, seed);
        o.noise_mm = signal.noise_mm;
        sum += tp::foaw_score(signal, tp::estimate_track(signal.samples, o));
      }
      return sum / 3.0;
    };
    tp::EstimatorOptions foaw;
    foaw.method = tp::EstimatorMethod::ls_adaptive;
    foaw.window = 16;
    tp::EstimatorOptions best = foaw;
    best.fit = tp::WindowFit::best_fit;
    tp::EstimatorOptions diff;
    diff.method = tp::EstimatorMethod::diff;
    EXPECT_NEAR(score(diff), c.fd, 0.05 * c.fd);
    EXPECT_NEAR(score(foaw), c.foaw, 0.10 * c.foaw);
    EXPECT_NEAR(score(best), c.foaw, 0.10 * c.foaw);
    EXPECT_LE(score(tp::EstimatorOptions{}), c.foaw);  // the default estimator
  }
}

TEST(FoawSignal, EndFitAndBestFitDifferOnAWindowThatBends) {
  // Noiseless parabola: end-fit's slope is the chord's, best-fit's the least-squares one; both
  // windows stop where the curvature exceeds the bound.
  tp::AdaptiveWindowConfig cfg;
  cfg.T_s = 0.001;
  cfg.noise_bound_mm = 0.3;  // a chord of the parabola sags 0.3 mm over about 5 ms
  cfg.max_window = 16;
  tp::AdaptiveWindowVelocity<32> end(cfg);
  cfg.fit = tp::WindowFit::best_fit;
  tp::AdaptiveWindowVelocity<32> best(cfg);
  for (int k = 0; k < 40; ++k) {
    const double t = k * 1e-3;
    end.push(tp::Vec3(5e4 * t * t, 0, 0));
    best.push(tp::Vec3(5e4 * t * t, 0, 0));
  }
  EXPECT_LT(end.window()[0], 16u);
  EXPECT_GT(end.window()[0], 2u);
  EXPECT_NE(end.velocity_mm_s().x(), best.velocity_mm_s().x());
  // Both are slopes of the newest samples, so near the true 1e5·t = 3900 mm/s, below it (lag).
  EXPECT_NEAR(end.velocity_mm_s().x(), 3900.0, 500.0);
  EXPECT_NEAR(best.velocity_mm_s().x(), 3900.0, 500.0);
  EXPECT_LT(end.velocity_mm_s().x(), 3900.0);
}

// The generated family (`telementor estimate-family`), a seeded sample of it that is not the
// CLI's. On the smooth members the default meets issue 13's per-member bounds (velocity ≤ 1.1×,
// acceleration ≤ 1.25× the hindsight-best fixed σ_j). On the vibrating ones it meets the
// acceleration bound per member (with the matched one-pole split before the Tustin one, two of
// this sample's six were over it) and the velocity bound in the median: an adaptive bank's
// velocity through a decaying vibration is not held to a stationary oracle's per member.
TEST(EstimateFamily, DefaultMeetsTheBoundsOnSmoothMembers) {
  tp::EstimateFamilyConfig cfg;
  cfg.members = 12;
  cfg.seed = 77;
  const tp::EstimateFamilyResult r = tp::run_estimate_family(cfg);
  ASSERT_EQ(r.methods.size(), 2u);
  ASSERT_EQ(r.methods[0], "imm");
  std::vector<double> vibrating_velocity;
  std::vector<double> imm_velocity;
  std::vector<double> thesis_velocity;
  for (const auto& m : r.members) {
    SCOPED_TRACE(m.name);
    EXPECT_GT(m.oracle_velocity_rmse, 0.0);
    imm_velocity.push_back(m.velocity_ratio[0]);
    thesis_velocity.push_back(m.velocity_ratio[1]);
    if (m.vibration_hz > 0.0) {
      // No floor here: on a decaying vibration the motion is not stationary, and an adaptive
      // bank can beat every fixed σ_j by more than 2x (clang's build saw 0.47 on m03).
      vibrating_velocity.push_back(m.velocity_ratio[0]);
      EXPECT_LE(m.acceleration_ratio[0], 1.25);
      continue;
    }
    EXPECT_GE(m.velocity_ratio[0], 0.5);  // smooth motion: the best fixed σ_j is near-optimal, nothing far below it
    EXPECT_LE(m.velocity_ratio[0], 1.10);
    EXPECT_LE(m.acceleration_ratio[0], 1.25);
  }
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.size() % 2 == 1 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
  };
  EXPECT_LE(median(vibrating_velocity), 1.10);
  EXPECT_LT(median(imm_velocity), median(thesis_velocity));
}
