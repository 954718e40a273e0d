#include "telementor/error.hpp"
#include "telementor/predictor/trajectory.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace tp = telementor::predictor;
using tp::Vec3;

namespace {

std::vector<tp::ViaPoint> turns() {
  return {{Vec3(0, 0, 0), 0.0},     {Vec3(120, 40, -10), 0.35}, {Vec3(60, 150, 30), 0.6},
          {Vec3(-50, 80, 0), 1.0},  {Vec3(10, -20, 15), 1.25}};
}

// Expects |a - b| ≤ tol·(1 + |b|) per component.
void expect_near_rel(const Vec3& a, const Vec3& b, double tol, const char* what) {
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(a(k), b(k), tol * (1.0 + std::abs(b(k)))) << what << " axis " << k;
}

}  // namespace

TEST(MinimumJerk, SingleSegmentIsThe10_15_6Polynomial) {
  const Vec3 p0(10, -5, 3), pf(110, 45, -27);
  const std::vector<tp::ViaPoint> via{{p0, 0.2}, {pf, 1.0}};
  const tp::MinimumJerkTrajectory traj(via);
  const double d = 0.8;
  for (double t = 0.2; t <= 1.0; t += 0.01) {
    const double u = (t - 0.2) / d;
    const Vec3 dp = pf - p0;
    const tp::MotionState s = traj.evaluate(t);
    expect_near_rel(s.position_mm, p0 + dp * (10 * std::pow(u, 3) - 15 * std::pow(u, 4) + 6 * std::pow(u, 5)), 1e-12, "p");
    expect_near_rel(s.velocity_mm_s, dp * (30 * u * u - 60 * std::pow(u, 3) + 30 * std::pow(u, 4)) / d, 1e-11, "v");
    expect_near_rel(s.acceleration_mm_s2, dp * (60 * u - 180 * u * u + 120 * std::pow(u, 3)) / (d * d), 1e-10, "a");
    expect_near_rel(s.jerk_mm_s3, dp * (60 - 360 * u + 360 * u * u) / (d * d * d), 1e-10, "j");
  }
}

TEST(MinimumJerk, PassesThroughViaPointsAndRestsAtTheEnds) {
  const auto via = turns();
  const tp::MinimumJerkTrajectory traj(via);
  for (const auto& v : via) expect_near_rel(traj.evaluate(v.t_s).position_mm, v.position_mm, 1e-10, "via");
  for (const double t : {0.0, 1.25}) {
    const auto s = traj.evaluate(t);
    EXPECT_LT(s.velocity_mm_s.norm(), 1e-9);
    EXPECT_LT(s.acceleration_mm_s2.norm(), 1e-7);
  }
  // Outside the time span the hand holds still at the end points.
  EXPECT_EQ(traj.evaluate(-1.0).position_mm, via.front().position_mm);
  EXPECT_EQ(traj.evaluate(5.0).position_mm, via.back().position_mm);
  EXPECT_EQ(traj.evaluate(5.0).velocity_mm_s, Vec3::Zero());
  // Interior via points are passed moving (it is not stop-and-go).
  EXPECT_GT(traj.evaluate(0.6).velocity_mm_s.norm(), 50.0);
}

TEST(MinimumJerk, DerivativesZeroToFourAreContinuousAtInteriorViaPoints) {
  const auto via = turns();
  const tp::MinimumJerkTrajectory traj(via);
  const double eps = 1e-9;
  for (std::size_t i = 1; i + 1 < via.size(); ++i) {
    const double t = via[i].t_s;
    double fifth_jump = 0.0;
    for (int order = 0; order <= 5; ++order) {
      // Evaluated on both sides: the left side via the polynomial of the segment that ends at t.
      const Vec3 left = traj.derivative(t - eps, order);
      const Vec3 right = traj.derivative(t + eps, order);
      const Vec3 next = traj.derivative(t + eps, order + 1).cwiseAbs();
      const double scale = 1.0 + right.norm();
      if (order <= 4) {
        // Slack for one eps of the next derivative's change plus rounding.
        EXPECT_LT((left - right).norm(), 4 * eps * next.norm() + 1e-9 * scale) << "via " << i << " order " << order;
      } else {
        fifth_jump = (left - right).norm() / scale;
      }
    }
    // The optimum is C4, not C5: the snap's derivative jumps (otherwise the test would be vacuous).
    EXPECT_GT(fifth_jump, 1e-3) << "via " << i;
  }
}

TEST(MinimumJerk, NumericalDerivativesMatchTheAnalyticOnes) {
  const tp::MinimumJerkTrajectory traj(turns());
  const double h = 1e-5;
  for (double t = 0.05; t < 1.2; t += 0.0731) {
    for (int order = 0; order < 4; ++order) {
      const Vec3 numeric = (traj.derivative(t + h, order) - traj.derivative(t - h, order)) / (2 * h);
      expect_near_rel(numeric, traj.derivative(t, order + 1), 1e-5, "finite difference");
    }
  }
}

TEST(MinimumJerk, HasLowerJerkCostThanAPerturbedAdmissiblePath) {
  // Perturbing the solution by a smooth bump that keeps every constraint must raise ∫|j|².
  const auto via = turns();
  const tp::MinimumJerkTrajectory traj(via);
  auto cost = [&](double eps) {
    double c = 0.0;
    const double dt = 1e-4;
    for (double t = 0.0; t < 1.25; t += dt) {
      // The bump eps·(s(1-s))⁴ on the first segment (s = t/0.35) vanishes with its first 3
      // derivatives at t = 0 and 0.35, so the perturbed path still rests at the start and
      // passes every via point: an admissible competitor.
      double j_extra = 0.0;
      if (t < 0.35) {
        const double s = t / 0.35;
        auto f = [&](double x) { return eps * std::pow(x * (1 - x), 4); };
        const double d = 1e-3;
        j_extra = (f(s + 2 * d) - 2 * f(s + d) + 2 * f(s - d) - f(s - 2 * d)) / (2 * d * d * d) / std::pow(0.35, 3);
      }
      const double jx = traj.derivative(t, 3).x() + j_extra;
      c += jx * jx * dt;
    }
    return c;
  };
  const double best = cost(0.0);
  EXPECT_GT(cost(5.0), best);
  EXPECT_GT(cost(-5.0), best);
}

TEST(MinimumJerk, RejectsBadViaPoints) {
  EXPECT_THROW(tp::MinimumJerkTrajectory(std::vector<tp::ViaPoint>{{Vec3::Zero(), 0.0}}), telementor::InvalidArgument);
  const std::vector<tp::ViaPoint> repeated{{Vec3::Zero(), 0.0}, {Vec3::Ones(), 0.5}, {Vec3::Zero(), 0.5}};
  try {
    (void)tp::MinimumJerkTrajectory(repeated);
    FAIL();
  } catch (const telementor::InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("via point 2"), std::string::npos) << e.what();
  }
  const std::vector<tp::ViaPoint> nan{{Vec3::Zero(), 0.0}, {Vec3(0, std::nan(""), 0), 0.5}};
  EXPECT_THROW((void)tp::MinimumJerkTrajectory(nan), telementor::InvalidArgument);
}

TEST(Resample, LinearIsExactOnLinesAndHitsTheRate) {
  tp::PositionTrack in;
  for (const double t : {0.0, 0.013, 0.02, 0.041, 0.05}) {
    in.t_s.push_back(t);
    in.position_mm.emplace_back(1 + 100 * t, -3 * t, 7.0);
  }
  for (const auto method : {tp::Interpolation::linear, tp::Interpolation::cubic}) {
    const auto out = tp::resample(in, 1000.0, method);
    ASSERT_EQ(out.size(), 51U);
    for (std::size_t k = 0; k < out.size(); ++k) {
      EXPECT_NEAR(out.t_s[k], 0.001 * static_cast<double>(k), 1e-15);
      expect_near_rel(out.position_mm[k], Vec3(1 + 100 * out.t_s[k], -3 * out.t_s[k], 7.0), 1e-12, "line");
    }
  }
}

TEST(Resample, CubicTracksASmoothCurveBetterThanLinear) {
  // A 115 Hz-like irregular recording of a minimum-jerk path, resampled to 1 kHz.
  const tp::MinimumJerkTrajectory traj(turns());
  tp::PositionTrack in;
  for (double t = 0.0; t <= 1.25; t += (static_cast<int>(t * 1000) % 3 == 0 ? 0.0087 : 0.0079)) {
    in.t_s.push_back(t);
    in.position_mm.push_back(traj.evaluate(t).position_mm);
  }
  double err_linear = 0.0, err_cubic = 0.0;
  const auto lin = tp::resample(in, 1000.0, tp::Interpolation::linear);
  const auto cub = tp::resample(in, 1000.0, tp::Interpolation::cubic);
  ASSERT_EQ(lin.size(), cub.size());
  for (std::size_t k = 0; k < lin.size(); ++k) {
    const Vec3 truth = traj.evaluate(lin.t_s[k]).position_mm;
    err_linear = std::max(err_linear, (lin.position_mm[k] - truth).norm());
    err_cubic = std::max(err_cubic, (cub.position_mm[k] - truth).norm());
  }
  EXPECT_LT(err_cubic, 0.2 * err_linear) << "linear " << err_linear << " cubic " << err_cubic;
  EXPECT_LT(err_cubic, 0.05);  // mm
  // Both pass through the recorded samples that fall on the output grid.
  EXPECT_NEAR((cub.position_mm.front() - in.position_mm.front()).norm(), 0.0, 1e-12);
}

TEST(Resample, RejectsBadInput) {
  tp::PositionTrack in;
  in.t_s = {0.0, 0.1};
  in.position_mm = {Vec3::Zero(), Vec3::Ones()};
  EXPECT_THROW((void)tp::resample(in, 0.0, tp::Interpolation::linear), telementor::InvalidArgument);
  EXPECT_THROW((void)tp::resample(in, std::nan(""), tp::Interpolation::linear), telementor::InvalidArgument);
  in.t_s = {0.0, 0.0};
  EXPECT_THROW((void)tp::resample(in, 100.0, tp::Interpolation::cubic), telementor::InvalidArgument);
  in.t_s = {0.0};
  in.position_mm = {Vec3::Zero()};
  EXPECT_THROW((void)tp::resample(in, 100.0, tp::Interpolation::cubic), telementor::InvalidArgument);
}
