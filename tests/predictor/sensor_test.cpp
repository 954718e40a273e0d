#include "telementor/error.hpp"
#include "telementor/predictor/sensor.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>

namespace tp = telementor::predictor;
using tp::Vec3;

TEST(UniformNoise, DeterministicBoundedAndUniform) {
  tp::UniformNoise a(0.03, 42), b(0.03, 42), c(0.03, 43);
  double sum = 0.0, sum2 = 0.0, lo = 1.0, hi = -1.0;
  bool differs = false;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double x = a();
    EXPECT_EQ(x, b());
    differs = differs || x != c();
    sum += x;
    sum2 += x * x;
    lo = std::min(lo, x);
    hi = std::max(hi, x);
  }
  EXPECT_TRUE(differs);
  EXPECT_GE(lo, -0.03);
  EXPECT_LT(hi, 0.03);
  EXPECT_LT(lo, -0.0299);
  EXPECT_GT(hi, 0.0299);
  EXPECT_NEAR(sum / n, 0.0, 3e-4);
  EXPECT_NEAR(sum2 / n, 0.03 * 0.03 / 3.0, 0.01 * 0.03 * 0.03 / 3.0);  // Eq. 3.4: Δ²/3
  // The first draw of seed 1 is fixed by std::mt19937_64's standard output, so it never drifts.
  tp::UniformNoise one(1.0, 1);
  EXPECT_DOUBLE_EQ(one(), 2.0 * static_cast<double>(std::mt19937_64(1)() >> 11U) * 0x1.0p-53 - 1.0);
}

TEST(Quantize, NearestAndEncoderFloor) {
  EXPECT_DOUBLE_EQ(tp::quantize(0.26, 0.1), 0.30000000000000004);
  EXPECT_DOUBLE_EQ(tp::quantize(-0.26, 0.1), -0.30000000000000004);
  EXPECT_DOUBLE_EQ(tp::quantize(1.234, 0.0), 1.234);
  const Vec3 res = tp::omni_joint_resolution_rad();
  const Vec3 q(0.1, -0.2, 0.3);
  const Vec3 r = tp::encoder_reading(q, res);
  for (int i = 0; i < 3; ++i) {
    EXPECT_LE(r(i), q(i));
    EXPECT_GT(r(i), q(i) - res(i));
    const double counts = r(i) / res(i);
    EXPECT_NEAR(counts, std::round(counts), 1e-9);
  }
}

TEST(OmniKinematics, ZeroPoseIsTheOriginOfTheZeroFrame) {
  const tp::OmniKinematics k;
  EXPECT_LT(k.forward_zero_frame(Vec3::Zero()).norm(), 1e-12);
  EXPECT_LT(k.forward(k.geometry().center_joint_rad).norm(), 1e-12) << "the centre pose is the origin";
  // Link 1 straight up (θ2 = π/2), link 2 horizontal forward (θ3 = π/2): tip at (0, L1 + L2, L2 − L1) in the zero frame.
  const Vec3 p = k.forward_zero_frame(Vec3(0, std::numbers::pi / 2, std::numbers::pi / 2));
  EXPECT_NEAR(p.x(), 0.0, 1e-9);
  EXPECT_NEAR(p.y(), 133.35 + 133.35, 1e-9);
  EXPECT_NEAR(p.z(), -133.35 + 133.35, 1e-9);
}

TEST(OmniKinematics, LinksAreRigid) {
  // Whatever the angles, the elbow–tip distance is L2 (this is what Eq. 3.6 as printed breaks).
  const tp::OmniGeometry g{100.0, 150.0, Vec3::Zero()};
  const tp::OmniKinematics k(g);
  for (double t2 = -0.8; t2 < 0.8; t2 += 0.3)
    for (double t3 = -0.5; t3 < 1.6; t3 += 0.3)
      for (double t1 = -0.9; t1 < 0.9; t1 += 0.4) {
        const Vec3 tip = k.forward_zero_frame(Vec3(t1, t2, t3));
        // Shoulder at (0, L2, −L1) in the zero frame; elbow L1 along link 1.
        const Vec3 shoulder(0, g.l2_mm, -g.l1_mm);
        const Vec3 elbow = shoulder + g.l1_mm * Vec3(std::sin(t1) * std::cos(t2), std::sin(t2), std::cos(t1) * std::cos(t2));
        EXPECT_NEAR((tip - elbow).norm(), g.l2_mm, 1e-9);
        EXPECT_NEAR((elbow - shoulder).norm(), g.l1_mm, 1e-9);
      }
}

TEST(OmniKinematics, InverseUndoesForward) {
  const tp::OmniKinematics k;
  int checked = 0;
  for (double t1 = -1.0; t1 <= 1.0; t1 += 0.25)
    for (double t2 = -0.6; t2 <= 1.0; t2 += 0.2)
      for (double t3 = -0.4; t3 <= 1.4; t3 += 0.2) {
        if (t3 > t2 + std::numbers::pi / 2) continue;  // the other elbow branch, not the Omni's
        const Vec3 q(t1, t2, t3);
        const auto back = k.inverse(k.forward(q));
        ASSERT_TRUE(back.has_value()) << q.transpose();
        EXPECT_LT((*back - q).norm(), 1e-9) << q.transpose() << " -> " << back->transpose();
        EXPECT_LT((k.forward(*back) - k.forward(q)).norm(), 1e-9);
        ++checked;
      }
  EXPECT_GT(checked, 500);
}

TEST(OmniKinematics, InverseRejectsUnreachableAndNonFinitePoints) {
  const tp::OmniKinematics k;
  EXPECT_FALSE(k.inverse(Vec3(0, 0, 1000)).has_value());
  EXPECT_FALSE(k.inverse(Vec3(0, NAN, 0)).has_value());
  // Exactly at full stretch (rounding must not reject it).
  const Vec3 straight(0.3, 0.2, 0.2 + std::numbers::pi / 2);
  EXPECT_TRUE(k.inverse(k.forward(straight)).has_value());
}

TEST(OmniKinematics, JacobianMatchesFiniteDifferences) {
  const tp::OmniKinematics k;
  const double h = 1e-6;
  for (const Vec3& q : {Vec3(0, 0, 0), Vec3(0, 0.35, 0.35), Vec3(0.4, -0.3, 0.9), Vec3(-0.7, 0.6, 1.3)}) {
    const Eigen::Matrix3d a = k.jacobian(q);
    for (int j = 0; j < 3; ++j) {
      const Vec3 e = Vec3::Unit(j) * h;
      const Vec3 numeric = (k.forward(q + e) - k.forward(q - e)) / (2 * h);
      EXPECT_LT((a.col(j) - numeric).norm(), 1e-6) << "joint " << j << " at " << q.transpose();
    }
  }
}

TEST(OmniKinematics, Eq3_13AtTheCentreAgreesWithMonteCarlo) {
  const tp::OmniKinematics k;
  const Vec3 centre = k.geometry().center_joint_rad;
  const Vec3 res = tp::omni_joint_resolution_rad();
  const Vec3 predicted = k.position_std_mm(centre);
  // Computed from Eq. 3.13 at the default centre (0, 0.35, 0.35) rad; Table 3.2 gives
  // x 0.0376, y 0.0314, z 0.0341 mm: the same order, y (joints 2 and 3 only) matches.
  EXPECT_NEAR(predicted.x(), 0.04059, 5e-5);
  EXPECT_NEAR(predicted.y(), 0.03141, 5e-5);
  EXPECT_NEAR(predicted.z(), 0.03138, 5e-5);
  // Monte-Carlo of Eq. 3.7: joint errors uniform in ±Δ_i, pushed through the exact kinematics.
  tp::UniformNoise q1(res(0), 1), q2(res(1), 2), q3(res(2), 3);
  const int n = 100000;
  Vec3 sum = Vec3::Zero();
  Eigen::Matrix3d sum2 = Eigen::Matrix3d::Zero();
  for (int i = 0; i < n; ++i) {
    const Vec3 e = k.forward(centre + Vec3(q1(), q2(), q3()));
    sum += e;
    sum2 += e * e.transpose();
  }
  const Vec3 mean = sum / n;
  const Eigen::Matrix3d cov = sum2 / n - mean * mean.transpose();
  const Eigen::Matrix3d linear = k.position_covariance(centre);
  std::printf("position std at the centre, mm: Eq. 3.13 x %.5f y %.5f z %.5f; Monte-Carlo x %.5f y %.5f z %.5f\n",
              predicted.x(), predicted.y(), predicted.z(), std::sqrt(cov(0, 0)), std::sqrt(cov(1, 1)),
              std::sqrt(cov(2, 2)));
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(std::sqrt(cov(i, i)), predicted(i), 0.01 * predicted(i)) << "axis " << i;
  // Off-diagonal terms too (the thesis finds them near zero over the workspace; at θ1 = 0, x is
  // uncorrelated with y and z, while y and z share joints 2 and 3).
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) EXPECT_NEAR(cov(i, j), linear(i, j), 0.02 * predicted(i) * predicted(j));
}

TEST(OmniKinematics, MeasuredPositionIsWithinTheResolutionOfTheTruth) {
  const tp::OmniKinematics k;
  const Vec3 q(0.2, 0.1, 0.5);
  const Vec3 m = k.measured_position(q);
  const Vec3 bound = (k.jacobian(q).cwiseAbs() * tp::omni_joint_resolution_rad()) * 1.01;
  const Vec3 err = (m - k.forward(q)).cwiseAbs();
  for (int i = 0; i < 3; ++i) EXPECT_LE(err(i), bound(i));
  EXPECT_GT(err.norm(), 0.0);
}

TEST(OmniKinematics, RejectsBadGeometry) {
  EXPECT_THROW(tp::OmniKinematics(tp::OmniGeometry{0.0, 133.35, Vec3::Zero()}), telementor::InvalidArgument);
  EXPECT_THROW(tp::OmniKinematics(tp::OmniGeometry{133.35, NAN, Vec3::Zero()}), telementor::InvalidArgument);
}
