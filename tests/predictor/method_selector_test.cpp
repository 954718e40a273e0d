#include "telementor/error.hpp"
#include "telementor/predictor/method_selector.hpp"

#include <gtest/gtest.h>

#include <Eigen/LU>
#include <cmath>
#include <stdexcept>

#include "telementor/predictor/sensor.hpp"

namespace tp = telementor::predictor;
using tp::MethodSelector;
using tp::Vec3;

namespace {

constexpr double kSpan_s = 0.001;
constexpr double kHorizon_s = 0.05;

// Every candidate's prediction from the basis methods' errors on axis x (y and z exact), the
// received position at the origin: candidate c errs by Σ_b mix[c][b] · error_b.
MethodSelector::Predictions predictions(const std::array<double, tp::kBasisMethods>& error_mm) {
  MethodSelector::Predictions p;
  for (std::size_t c = 0; c < tp::kCandidates; ++c) {
    double e = 0.0;
    for (std::size_t b = 0; b < tp::kBasisMethods; ++b) e += tp::kCandidateMix[c][b] * error_mm[b];
    p[c] = Vec3(e, 0.0, 0.0);
  }
  return p;
}

void feed(MethodSelector& s, const std::array<double, tp::kBasisMethods>& error_mm, int samples,
          double horizon_s = kHorizon_s) {
  for (int k = 0; k < samples; ++k) {
    s.score(predictions(error_mm), Vec3::Zero(), kSpan_s, horizon_s, true);
    s.update(kSpan_s);
  }
}

// The output's error on axis x for basis errors e: Σ_b w_b · e_b.
double mixed_error(const MethodSelector& s, const std::array<double, tp::kBasisMethods>& error_mm) {
  double out = 0.0;
  for (std::size_t b = 0; b < tp::kBasisMethods; ++b) out += s.basis_weights()[b].x() * error_mm[b];
  return out;
}

// The gate tests' settings: no cross-fade, so a weight is where the gate puts it at once, and
// the unseen-motion gate at 3 × the largest correction scored.
tp::AutoSelectConfig gate_config() {
  tp::AutoSelectConfig config;
  config.crossfade_s = 0.0;
  config.unseen_motion_ratio = 3.0;
  return config;
}

// The hold tests share a slow start: the hold erred least (none 0, first-order 1, kf4 and
// adaptive 2 mm on x), so the corrections scored are 1 mm of first-order over the hold, and the
// newest state's 2.5 mm stays within 3 × that. Then a speed beyond anything scored: the newest
// state asks first-order for 4 mm, and kf4 for kf4_mm on top.
void slow_start_on_the_hold(MethodSelector& s, int samples) {
  s.set_corrections({Vec3(2.5, 0.0, 0.0), Vec3::Zero()});
  feed(s, {0.0, 1.0, 2.0, 2.0}, samples);
}
void unseen_speed(MethodSelector& s, double kf4_mm = 0.0) {
  s.set_corrections({Vec3(-4.0, 0.0, 0.0), Vec3(kf4_mm, 0.0, 0.0)});
  s.update(kSpan_s);
}

}  // namespace

TEST(MethodSelector, ValidatesEveryField) {
  const auto bad = [](auto edit) {
    tp::AutoSelectConfig c;
    edit(c);
    EXPECT_THROW(MethodSelector{c}, telementor::InvalidArgument);
  };
  bad([](tp::AutoSelectConfig& c) { c.forgetting_s = -1.0; });
  bad([](tp::AutoSelectConfig& c) { c.ridge = -1e-3; });
  bad([](tp::AutoSelectConfig& c) { c.adaptive_ridge = 0.5; });
  bad([](tp::AutoSelectConfig& c) { c.horizon_change_keep = 0.0; });
  bad([](tp::AutoSelectConfig& c) { c.horizon_change_keep = 1.5; });
  bad([](tp::AutoSelectConfig& c) { c.crossfade_s = NAN; });
  bad([](tp::AutoSelectConfig& c) { c.settle_s = -0.1; });
  bad([](tp::AutoSelectConfig& c) { c.unseen_motion_ratio = -1.0; });
  bad([](tp::AutoSelectConfig& c) { c.unseen_motion_ratio = INFINITY; });
  bad([](tp::AutoSelectConfig& c) { c.hold_gate_kf4_ratio = -1.0; });
  bad([](tp::AutoSelectConfig& c) { c.hold_gate_kf4_ratio = NAN; });
  bad([](tp::AutoSelectConfig& c) { c.mixture_shrink_horizons = -1.0; });
  bad([](tp::AutoSelectConfig& c) { c.mixture_shrink_horizons = INFINITY; });
  EXPECT_NO_THROW(MethodSelector{tp::AutoSelectConfig{}});
}

TEST(MethodSelector, MinVarianceMixesErrorsOfOppositeSignToBeatEveryMethod) {
  // first-order lags (+e) where kf4 overshoots (−e/2, varying): no single method is exact, the
  // mixture 1/3 first-order + 2/3 kf4 is. softmin can only weigh them by their own errors.
  tp::UniformNoise noise(1.0, 11);
  tp::AutoSelectConfig config;
  config.crossfade_s = 0.0;
  config.mixture_shrink_horizons = 0.0;  // the mixture itself
  MethodSelector mv(config);
  config.combination = tp::Combination::softmin;
  MethodSelector softmin(config);
  double mv_sq = 0.0, softmin_sq = 0.0, kf4_sq = 0.0;
  for (int k = 0; k < 4000; ++k) {
    const double e = 1.0 + noise.vector().x();
    const std::array<double, tp::kBasisMethods> err{3.0, e, -0.5 * e, -0.5 * e};
    if (k >= 2000) {  // scored as the predictions they were: made before this error was known
      mv_sq += std::pow(mixed_error(mv, err), 2);
      softmin_sq += std::pow(mixed_error(softmin, err), 2);
      kf4_sq += std::pow(err[2], 2);
    }
    for (MethodSelector* s : {&mv, &softmin}) {
      s->score(predictions(err), Vec3::Zero(), kSpan_s, kHorizon_s, true);
      s->update(kSpan_s);
    }
  }
  EXPECT_NEAR(mv.basis_weights()[1].x(), 1.0 / 3.0, 1e-3);
  EXPECT_NEAR(mv.basis_weights()[2].x() + mv.basis_weights()[3].x(), 2.0 / 3.0, 1e-3);
  EXPECT_LT(mv_sq, 1e-4 * kf4_sq);
  EXPECT_LT(mv_sq, 1e-3 * softmin_sq);
  // y and z were exact for every candidate: any mixture will do, but it stays on the simplex.
  for (int i = 0; i < 3; ++i) {
    double total = 0.0;
    for (std::size_t b = 0; b < tp::kBasisMethods; ++b) {
      EXPECT_GE(mv.basis_weights()[b](i), 0.0);
      total += mv.basis_weights()[b](i);
    }
    EXPECT_NEAR(total, 1.0, 1e-12) << "axis " << i;
  }
}

TEST(MethodSelector, MinVarianceFindsTheSameMixtureAsTryingEverySupport) {
  // Random correlated errors: the selector's warm-started KKT search must land on the least
  // error over the simplex, which brute force finds by solving on all 15 supports.
  tp::UniformNoise noise(1.0, 23);
  tp::AutoSelectConfig config;
  config.crossfade_s = 0.0;
  config.high_order_after_horizons = 0.0;
  config.forgetting_s = 0.2;  // the mixture moves: the support changes along the way
  config.mixture_shrink_horizons = 0.0;  // the solver's optimum itself
  MethodSelector s(config);
  Eigen::Matrix4d sum = Eigen::Matrix4d::Zero();
  double weight = 0.0;
  const double lambda = -std::expm1(-kSpan_s / config.forgetting_s);
  int support_changes = 0;
  Eigen::Vector4d previous = Eigen::Vector4d::Zero();
  for (int k = 0; k < 3000; ++k) {
    // A shared lag each method carries by a drifting factor (of either sign), plus a little
    // of its own: methods enter and leave the mixture as the factors cross.
    const double phase = 2.0 * M_PI * k / 1000.0;
    const Eigen::Vector4d beta(1.0 + 0.5 * std::sin(phase), 0.5 + std::cos(phase), -0.4 + std::sin(2.0 * phase),
                               0.2 + std::cos(3.0 * phase));
    const Vec3 n1 = noise.vector(), n2 = noise.vector();
    const double lag = n1.x();
    const std::array<double, tp::kBasisMethods> err{beta(0) * lag + 0.1 * n1.y(), beta(1) * lag + 0.1 * n1.z(),
                                                  beta(2) * lag + 0.1 * n2.x(), beta(3) * lag + 0.1 * n2.y()};
    s.score(predictions(err), Vec3::Zero(), kSpan_s, kHorizon_s, true);
    s.update(kSpan_s);
    const Eigen::Vector4d e(err[0], err[1], err[2], err[3]);
    sum += lambda * (e * e.transpose() - sum);
    weight += lambda * (1.0 - weight);
    if (k % 50 != 49) continue;
    const Eigen::Matrix4d c = sum / weight;
    const double ridge = config.ridge * c.diagonal().minCoeff() + 1e-12 * c.diagonal().maxCoeff() + 1e-300;
    Eigen::Matrix4d cr = c + ridge * Eigen::Matrix4d::Identity();
    cr(3, 3) += (config.adaptive_ridge - 1.0) * ridge;
    double best = INFINITY;
    for (unsigned support = 1; support < 16; ++support) {
      Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
      Eigen::Vector4d one = Eigen::Vector4d::Zero();
      for (int a = 0; a < 4; ++a)
        if (support & (1u << a)) {
          one(a) = 1.0;
          for (int b = 0; b < 4; ++b)
            if (support & (1u << b)) m(a, b) = cr(a, b);
        }
      const Eigen::Vector4d x = m.inverse() * one;
      const Eigen::Vector4d w = x / x.sum();
      if ((w.array() >= -1e-12).all()) best = std::min(best, w.dot(cr * w));
    }
    Eigen::Vector4d got;
    for (std::size_t b = 0; b < tp::kBasisMethods; ++b) got(static_cast<int>(b)) = s.basis_weights()[b].x();
    EXPECT_NEAR(got.sum(), 1.0, 1e-12);
    EXPECT_GE(got.minCoeff(), 0.0);
    EXPECT_LE(got.dot(cr * got), best * (1.0 + 1e-9)) << "k " << k;
    if (((got.array() > 1e-9) != (previous.array() > 1e-9)).any()) ++support_changes;
    previous = got;
  }
  EXPECT_GE(support_changes, 3) << support_changes;  // the warm start was put to the test
}

TEST(MethodSelector, MinVarianceKeepsToOneMethodWhenItIsBestEverywhere) {
  // Errors of one sign, first-order the smallest: no convex mixture beats it.
  tp::AutoSelectConfig config;
  config.crossfade_s = 0.0;
  MethodSelector s(config);
  feed(s, {2.0, 0.5, 1.0, 1.5}, 3000);
  EXPECT_EQ(s.choice()[0], 1);
  EXPECT_NEAR(s.basis_weights()[1].x(), 1.0, 1e-6);
}

TEST(MethodSelector, AdaptiveThatHasErredAsKf4LeavesTheWeightToKf4) {
  // While the speed switch is off, adaptive's errors are kf4's: the weight must not be split
  // (the first fast deceleration would then cost half of a correction nothing vouched for).
  tp::AutoSelectConfig config;
  config.crossfade_s = 0.0;
  config.high_order_after_horizons = 0.0;
  config.adaptive_ridge = 10.0;  // not 1: an even split must fail
  MethodSelector s(config);
  tp::UniformNoise noise(1.0, 5);
  for (int k = 0; k < 3000; ++k) {
    const Vec3 n = noise.vector();
    s.score(predictions({3.0 + n.x(), 1.0 + n.y(), 0.2 * n.z(), 0.2 * n.z()}), Vec3::Zero(), kSpan_s, kHorizon_s, true);
    s.update(kSpan_s);
  }
  // Identical errors: w ∝ C⁻¹·1 with C = e·eᵀ + the ridges, so w_adaptive / w_kf4 = 1 / adaptive_ridge.
  EXPECT_GT(s.basis_weights()[2].x() + s.basis_weights()[3].x(), 0.99);
  EXPECT_NEAR(s.basis_weights()[3].x() / s.basis_weights()[2].x(), 1.0 / config.adaptive_ridge, 0.01);
  // Once adaptive errs less than kf4, its own errors carry it.
  for (int k = 0; k < 3000; ++k) {
    const Vec3 n = noise.vector();
    s.score(predictions({3.0 + n.x(), 1.0 + n.y(), 0.5 + 0.2 * n.z(), 0.1 * n.z()}), Vec3::Zero(), kSpan_s, kHorizon_s,
            true);
    s.update(kSpan_s);
  }
  EXPECT_GT(s.basis_weights()[3].x(), 0.9);
}

TEST(MethodSelector, AMixtureOnLittleEvidenceIsShrunkTowardsTheBestSingleMethod) {
  // first-order lags by e where kf4 overshoots by e / 2 (e = 1 ± 1 mm): the mixture 1/3 : 2/3
  // errs by nothing. After 2 horizons of evidence (n = 2) k = 2 leaves half the weight to kf4,
  // the better alone; after 6 s (the forgetting time, n = 120) 2 / 122 of it; k = 0 none.
  for (const double k : {2.0, 0.0}) {
    tp::AutoSelectConfig config;
    config.crossfade_s = 0.0;
    config.mixture_shrink_horizons = k;
    MethodSelector s(config, 1);
    tp::UniformNoise noise(1.0, 11);
    const auto run = [&](int samples) {
      for (int n = 0; n < samples; ++n) {
        const double e = 1.0 + noise.vector().x();
        feed(s, {3.0, e, -0.5 * e, -0.5 * e}, 1);
      }
    };
    run(100);
    EXPECT_NEAR(s.basis_weights()[1].x(), (1.0 - k / (k + 2.0)) / 3.0, 1e-3) << k;
    run(5900);
    EXPECT_NEAR(s.basis_weights()[1].x(), (1.0 - k / (k + 120.0)) / 3.0, 1e-3) << k;
    EXPECT_NEAR(s.basis_weights()[1].x() + s.basis_weights()[2].x() + s.basis_weights()[3].x(), 1.0, 1e-6);
  }
}

TEST(MethodSelector, LowOrderOnlyUntilEnoughFullHorizonEvidence) {
  // kf4 exact from the start: it may carry weight only after high_order_after_horizons · τ of
  // full-horizon evidence.
  tp::AutoSelectConfig config;
  config.crossfade_s = 0.0;
  config.high_order_after_horizons = 3.0;
  MethodSelector s(config, 1);
  const std::array<double, tp::kBasisMethods> err{2.0, 1.0, 0.0, 0.0};
  const int before = static_cast<int>(config.high_order_after_horizons * kHorizon_s / kSpan_s) - 2;
  feed(s, err, before);
  EXPECT_EQ(s.basis_weights()[2].x() + s.basis_weights()[3].x(), 0.0);
  feed(s, err, 10);
  EXPECT_NEAR(s.basis_weights()[2].x() + s.basis_weights()[3].x(), 1.0, 1e-6);
}

TEST(MethodSelector, ACorrectionBeyondAnythingScoredIsLeftToTheLowOrderCandidates) {
  // kf4 exact over evidence where it corrected first-order by 1 mm (first-order erred by 1).
  // Without gate_trusts_skill: an exact kf4 would have vouched for any size (the next test).
  tp::AutoSelectConfig config = gate_config();
  config.high_order_after_horizons = 0.0;
  config.gate_trusts_skill = false;
  MethodSelector s(config, 1);
  const std::array<double, tp::kBasisMethods> err{2.0, 1.0, 0.0, 0.0};
  const auto high_order = [&] { return s.basis_weights()[2].x() + s.basis_weights()[3].x(); };
  s.set_corrections({Vec3::Zero(), Vec3(2.5, 0.0, 0.0)});  // within 3 × 1 mm
  feed(s, err, 200);
  EXPECT_NEAR(high_order(), 1.0, 1e-6);
  const double resting_y = s.basis_weights()[2].y() + s.basis_weights()[3].y();
  // The newest state asks kf4 for 4 mm, more than 3 × anything scored: the low-order
  // candidates take it (first-order, the better of them here); the resting axes are not touched.
  s.set_corrections({Vec3::Zero(), Vec3(-4.0, 0.0, 0.0)});
  s.update(kSpan_s);
  EXPECT_EQ(high_order(), 0.0);
  EXPECT_NEAR(s.basis_weights()[1].x(), 1.0, 1e-6);
  EXPECT_EQ(s.basis_weights()[2].y() + s.basis_weights()[3].y(), resting_y);
  // Once a correction of 4 / 3 mm or more has been scored, kf4 may carry it again.
  feed(s, {2.0, 1.5, 0.0, 0.0}, 1);
  EXPECT_NEAR(high_order(), 1.0, 1e-6);
  // The gate off (0): the correction does not matter.
  config.unseen_motion_ratio = 0.0;
  MethodSelector off(config, 1);
  off.set_corrections({Vec3::Zero(), Vec3(1e4, 0.0, 0.0)});
  feed(off, err, 200);
  EXPECT_NEAR(off.basis_weights()[2].x() + off.basis_weights()[3].x(), 1.0, 1e-6);
}

TEST(MethodSelector, KF4sGateAllowsAsMuchMoreAsKf4WasBetterThanFirstOrder) {
  // kf4 erred 0.25 mm where first-order erred 1 (s = 4) and corrected it by 0.75 mm: with
  // gate_trusts_skill a correction up to 3 × 4 × 0.75 = 9 mm is seen (8 mm keeps kf4, 10 mm
  // does not); without it the gate stays at 3 × 0.75 = 2.25 mm and 8 mm already shuts kf4.
  for (const bool trust : {true, false}) {
    for (const double newest_mm : {8.0, 10.0}) {
      tp::AutoSelectConfig config = gate_config();
      config.gate_trusts_skill = trust;
      MethodSelector s(config, 1);
      s.set_corrections({Vec3(1.0, 0.0, 0.0), Vec3(1.0, 0.0, 0.0)});
      feed(s, {2.0, 1.0, 0.25, 0.25}, 200);
      ASSERT_GT(s.basis_weights()[2].x() + s.basis_weights()[3].x(), 0.99);
      s.set_corrections({Vec3(1.0, 0.0, 0.0), Vec3(newest_mm, 0.0, 0.0)});
      s.update(kSpan_s);
      const bool kept = trust && newest_mm <= 9.0;
      EXPECT_NEAR(s.basis_weights()[2].x() + s.basis_weights()[3].x(), kept ? 1.0 : 0.0, 1e-6)
          << "trust " << trust << ", " << newest_mm << " mm";
    }
  }
}

TEST(MethodSelector, ASwitchChangeBeyondAnythingScoredIsLeftToKf4) {
  // adaptive exact over evidence where its switch changed kf4's prediction by 1 mm (kf4 erred
  // by 1): the weight is on adaptive. Then the newest state's switch asks for 4 mm, more than
  // 3 × anything scored: adaptive is out and kf4, the better of the rest, takes it. Once such a
  // change has been scored adaptive is back; with the gate off the change does not matter.
  tp::AutoSelectConfig config = gate_config();
  MethodSelector s(config, 2);
  const std::array<double, tp::kBasisMethods> err{2.0, 1.5, 1.0, 0.0};
  // First-order's and kf4's own corrections (0.5 mm each, scored) stay within the gate.
  s.set_corrections({Vec3(1.0, 0.0, 0.0), Vec3(1.0, 0.0, 0.0), Vec3(2.5, 0.0, 0.0)});
  feed(s, err, 200);
  EXPECT_GT(s.basis_weights()[3].x(), 0.99);
  const double resting_y = s.basis_weights()[3].y();
  s.set_corrections({Vec3(1.0, 0.0, 0.0), Vec3(1.0, 0.0, 0.0), Vec3(-4.0, 0.0, 0.0)});
  s.update(kSpan_s);
  EXPECT_EQ(s.basis_weights()[3].x(), 0.0);
  EXPECT_NEAR(s.basis_weights()[2].x(), 1.0, 1e-6);
  EXPECT_EQ(s.basis_weights()[3].y(), resting_y);
  feed(s, {2.0, 1.5, 1.5, 0.0}, 1);  // a 1.5 mm change scored: 4 ≤ 3 × 1.5
  EXPECT_GT(s.basis_weights()[3].x(), 0.99);
  config.unseen_motion_ratio = 0.0;
  MethodSelector off(config, 2);
  off.set_corrections({Vec3::Zero(), Vec3::Zero(), Vec3(1e4, 0.0, 0.0)});
  feed(off, err, 200);
  EXPECT_GT(off.basis_weights()[3].x(), 0.99);
}

TEST(MethodSelector, ASpeedBeyondAnythingScoredIsNotLeftToTheHold) {
  // The hold erred least over evidence where first-order corrected it by 1 mm (a slow start):
  // the weight is on none. Then the newest state asks first-order for 4 mm, more than 3 × any
  // correction scored: the candidates with the hold in them are out and first-order, the better
  // of the rest here, takes it. Resting axes are not touched; scored, such a speed lets the
  // hold back in; with the gate off the speed does not matter.
  tp::AutoSelectConfig config = gate_config();
  MethodSelector s(config, 1);
  slow_start_on_the_hold(s, 200);
  EXPECT_NEAR(s.basis_weights()[0].x(), 1.0, 1e-6);
  const double resting_y = s.basis_weights()[0].y();
  unseen_speed(s);
  EXPECT_EQ(s.basis_weights()[0].x(), 0.0);
  EXPECT_NEAR(s.basis_weights()[1].x(), 1.0, 1e-6);
  EXPECT_EQ(s.basis_weights()[0].y(), resting_y);
  feed(s, {0.0, 1.5, 3.0, 3.0}, 1);  // first-order corrected the hold by 1.5 mm: 4 ≤ 3 × 1.5
  EXPECT_NEAR(s.basis_weights()[0].x(), 1.0, 1e-6);
  config.unseen_motion_ratio = 0.0;
  MethodSelector off(config, 1);
  off.set_corrections({Vec3(1e4, 0.0, 0.0), Vec3::Zero()});
  feed(off, {0.0, 1.0, 2.0, 2.0}, 200);
  EXPECT_NEAR(off.basis_weights()[0].x(), 1.0, 1e-6);
}

TEST(MethodSelector, AnUnseenSpeedKeepsTheHoldWhileTheAccelerationDwarfsTheVelocity) {
  // As above, the hold best over a slow start and then an unseen speed (first-order asks for
  // 4 mm). But kf4 corrects first-order by 24 mm, 6 × that: the velocity will not last the
  // horizon, first-order is no safer than the hold, and the two split the weight by the
  // physics, first-order's share 3 / 6. Just under 3 × (11.9 mm) the hold is shut as before,
  // and with the ratio 0 (the gate always applies) too.
  for (const double kf4_mm : {24.0, 11.9}) {
    for (const double kf4_ratio : {3.0, 0.0}) {
      tp::AutoSelectConfig config = gate_config();
      config.hold_gate_kf4_ratio = kf4_ratio;
      MethodSelector s(config, 1);
      slow_start_on_the_hold(s, 200);
      ASSERT_NEAR(s.basis_weights()[0].x(), 1.0, 1e-6);
      unseen_speed(s, kf4_mm);
      const bool kept = kf4_ratio > 0.0 && kf4_mm >= 12.0;
      EXPECT_NEAR(s.basis_weights()[0].x(), kept ? 0.5 : 0.0, 1e-6) << kf4_mm << " mm, ratio " << kf4_ratio;
      EXPECT_NEAR(s.basis_weights()[1].x(), kept ? 0.5 : 1.0, 1e-6) << kf4_mm << " mm, ratio " << kf4_ratio;
    }
  }
}

TEST(MethodSelector, ACandidateTheGateShutsLeavesWithoutTheCrossFade) {
  // The hold is best over a slow start; then a speed beyond anything scored shuts it. With a
  // 1 s cross-fade it would keep most of its weight for the first samples of the stroke; with
  // gate_skips_crossfade its share is gone at the next update, and what replaces it still
  // fades in (first-order takes the rest at once only because it is the one left with weight).
  // Without the option the old fade is kept: a change the evidence made, not the gate, fades.
  for (const bool skip : {true, false}) {
    tp::AutoSelectConfig config;
    config.crossfade_s = 1.0;
    config.unseen_motion_ratio = 3.0;
    config.gate_skips_crossfade = skip;
    MethodSelector s(config, 1);
    slow_start_on_the_hold(s, 20000);  // 20 s: the fade has long reached the hold
    ASSERT_GT(s.basis_weights()[0].x(), 0.99);
    unseen_speed(s);
    double total = 0.0;
    for (std::size_t b = 0; b < tp::kBasisMethods; ++b) total += s.basis_weights()[b].x();
    EXPECT_NEAR(total, 1.0, 1e-12);
    if (skip) {
      EXPECT_EQ(s.basis_weights()[0].x(), 0.0);
    } else {
      EXPECT_GT(s.basis_weights()[0].x(), 0.98);  // one step of a 1 s fade
    }
  }
}

TEST(MethodSelector, AChangeOfHorizonDiscountsTheOldEvidence) {
  // 20 s at τ = 20 ms with kf4 best, then τ = 100 ms where first-order is: with the discount
  // the choice follows within a fraction of the forgetting time, without it takes longer.
  const auto samples_to_switch = [](double keep) {
    tp::AutoSelectConfig config;
    config.horizon_change_keep = keep;
    MethodSelector s(config);
    feed(s, {3.0, 1.2, 1.0, 1.0}, 20000, 0.02);
    EXPECT_EQ(s.choice()[0], 2);
    for (int k = 1; k <= 20000; ++k) {
      feed(s, {3.0, 1.0, 1.2, 1.2}, 1, 0.1);
      if (s.choice()[0] == 1) return k;
    }
    return 1 << 30;
  };
  const int discounted = samples_to_switch(0.1);
  const int kept = samples_to_switch(1.0);
  EXPECT_LT(discounted, 1000);  // under 1 s of sender time (forgetting: 6 s)
  EXPECT_GT(kept, 2 * discounted);
}

TEST(MethodSelector, ResetForgetsTheEvidence) {
  MethodSelector s;
  feed(s, {2.0, 1.0, 0.5, 0.5}, 500);
  EXPECT_GT(s.scored(), 0u);
  s.reset();
  EXPECT_EQ(s.scored(), 0u);
  EXPECT_EQ(s.mse_mm2(2).x(), 0.0);
  EXPECT_EQ(s.basis_weights()[2].x(), 1.0);  // the initial method (kf4 by default)
}
