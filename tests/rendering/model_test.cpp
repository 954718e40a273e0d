// The Freedom6S model and the stick-on-ball formulas against the thesis' equations.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "telementor/rendering/freedom6s.hpp"
#include "telementor/rendering/scene.hpp"

namespace telementor::rendering {
namespace {

Joints random_joints(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-0.6, 0.6);
  Joints t;
  for (int i = 0; i < 6; ++i) t[i] = u(rng);
  return t;
}

TEST(Jacobian, WristColumnsAreThoseOfEq43ForAnyH) {
  std::mt19937 rng(7);
  const Kinematics k;
  for (int trial = 0; trial < 20; ++trial) {
    const Joints t = random_joints(rng);
    const double h = 0.01 * trial;
    const Mat6 j = body_jacobian(k, t, h);
    const double s4 = std::sin(t[4]), c4 = std::cos(t[4]), s5 = std::sin(t[5]), c5 = std::cos(t[5]);
    Mat6 thesis;  // columns 3..5 of Eq. 4.3 (rows v; ω)
    thesis.setZero();
    thesis.col(3) << 0, -h * c5 * s4, -h * c5 * c4, s5, c5 * c4, -c5 * s4;  // see body_jacobian's doc on row 6
    thesis.col(4) << 0, 0, 0, 1, 0, 0;
    thesis.col(5) << 0, h * c4, -h * s4, 0, s4, c4;
    EXPECT_LT((j.rightCols<3>() - thesis.rightCols<3>()).norm(), 1e-12) << "trial " << trial;
    // Eq. 4.4: at h = 0 the wrist moves no point of the control point.
    const Mat6 j0 = body_jacobian(k, t, 0.0);
    EXPECT_LT((j0.block<3, 3>(0, 3).norm()), 1e-15);
    EXPECT_LT((j0.block<3, 3>(3, 0).norm()), 1e-15);
  }
}

TEST(Jacobian, MapsJointRatesToTheBodyTwistOfTheControlPoint) {
  // Finite differences of the forward kinematics: V^b = [Rᵀ ṗ_h ; (Rᵀ Ṙ)^∨], p_h = p + R h x̂.
  std::mt19937 rng(11);
  const Kinematics k;
  for (int trial = 0; trial < 10; ++trial) {
    const Joints t = random_joints(rng);
    const double h = 0.05;
    const Mat6 j = body_jacobian(k, t, h);
    const double e = 1e-6;
    for (int i = 0; i < 6; ++i) {
      Joints tp = t, tm = t;
      tp[i] += e;
      tm[i] -= e;
      const Pose a = forward_kinematics(k, tm), b = forward_kinematics(k, tp);
      const Vec3 pa = a.position_m + a.rotation * Vec3(h, 0, 0), pb = b.position_m + b.rotation * Vec3(h, 0, 0);
      const Pose mid = forward_kinematics(k, t);
      const Vec3 v = mid.rotation.transpose() * (pb - pa) / (2 * e);
      const Mat3 w = mid.rotation.transpose() * (b.rotation - a.rotation) / (2 * e);
      const Vec3 omega(w(2, 1), w(0, 2), w(1, 0));
      EXPECT_LT((j.block<3, 1>(0, i) - v).norm(), 1e-6) << "joint " << i;
      EXPECT_LT((j.block<3, 1>(3, i) - omega).norm(), 1e-6) << "joint " << i;
    }
  }
}

TEST(Kinematics, InverseUndoesForward) {
  std::mt19937 rng(3);
  const Kinematics k;
  for (int trial = 0; trial < 20; ++trial) {
    const Joints t = random_joints(rng);
    EXPECT_LT((inverse_kinematics(k, forward_kinematics(k, t)) - t).norm(), 1e-9);
  }
}

TEST(KMax, Eq46WorkedExampleIs400NPerMAt10cm) {
  const StiffnessLimits limits;  // 1000 N/m, 4.0 / 0.2 / 2.5 N·m/rad
  // A collision point 0.1 m out on the stylus (tool x), the force across it in the pitch plane.
  EXPECT_NEAR(k_max(limits, Vec3(0.1, 0, 0), Vec3::UnitY()), 400.0, 1e-9);
  // Near the distal-stage centre the linear limit rules.
  EXPECT_NEAR(k_max(limits, Vec3(0.05, 0, 0), Vec3::UnitY()), 1000.0, 1e-9);
  // Eq. 4.5: K_θ = l² k, so at l = 0.2 m: 4.0 / 0.04.
  EXPECT_NEAR(k_max(limits, Vec3(0.2, 0, 0), Vec3::UnitY()), 100.0, 1e-9);
  // A force across the stylus sideways acts through the yaw axis (2.5 N·m/rad).
  EXPECT_NEAR(k_max(limits, Vec3(0.1, 0, 0), Vec3::UnitZ()), 250.0, 1e-9);
}

TEST(CaseWrenches, Eq49CaseIAndEq412CaseIIOnAStaticConfiguration) {
  // Stylus along x from the active end C; contact force up (y); q = m·a + b·v at C.
  const Vec3 x = Vec3::UnitX();
  const Vec3 f(0.0, 1.2, 0.0);
  const Vec3 q(0.0, -0.2575 * 1.0 - 0.255 * 0.2, 0.0);  // §4.3.2's example numbers, along -y
  {  // Case I: C --- H --- P: l = |CP| = 0.10, h = |HP| = 0.04.
    const double l = 0.10, h = 0.04;
    const CaseWrenches w = case_wrenches(f, l * x, (l - h) * x, q);
    EXPECT_LT((w.at_active_end.torque_nm - (l * x).cross(f)).norm(), 1e-15);   // Eq. 4.7
    EXPECT_LT((w.ideal_at_holding.torque_nm - (h * x).cross(f)).norm(), 1e-15); // Eq. 4.8
    EXPECT_LT((w.felt_at_holding.force_n - (f - q)).norm(), 1e-15);              // Eq. 4.9
    EXPECT_LT((w.felt_at_holding.torque_nm - ((h * x).cross(f) + ((l - h) * x).cross(q))).norm(), 1e-15);
    // Force and torque deviate in opposite directions (§4.3.1).
    EXPECT_GT((w.felt_at_holding.force_n - w.ideal_at_holding.force_n).dot(f), 0.0);
    EXPECT_LT((w.felt_at_holding.torque_nm - w.ideal_at_holding.torque_nm).dot(w.ideal_at_holding.torque_nm), 0.0);
  }
  {  // Case II: C --- P --- H: l = |CP| = 0.03, h = |PH| = 0.04.
    const double l = 0.03, h = 0.04;
    const CaseWrenches w = case_wrenches(f, l * x, (l + h) * x, q);
    EXPECT_LT((w.ideal_at_holding.torque_nm - (-h * x).cross(f)).norm(), 1e-15);  // Eq. 4.11
    EXPECT_LT((w.felt_at_holding.force_n - (f - q)).norm(), 1e-15);                // Eq. 4.12
    EXPECT_LT((w.felt_at_holding.torque_nm - ((-h * x).cross(f) + ((l + h) * x).cross(q))).norm(), 1e-15);
    // Both deviate the same way: with f·q < 0 the user gets more force... and the same sign on both.
    const double df = (w.felt_at_holding.force_n - w.ideal_at_holding.force_n).dot(f);
    const double dt = (w.felt_at_holding.torque_nm - w.ideal_at_holding.torque_nm).dot(w.ideal_at_holding.torque_nm);
    EXPECT_GT(df * dt, 0.0);
  }
  {  // At rest (q = 0) the holding point feels exactly F_h in both cases.
    const CaseWrenches w = case_wrenches(f, 0.1 * x, 0.06 * x, Vec3::Zero());
    EXPECT_LT((w.felt_at_holding.stacked() - w.ideal_at_holding.stacked()).norm(), 1e-15);
  }
}

TEST(Collision, DeepestPointOfTheCapsuleOnTheBall) {
  StickOnBall s;
  s.ball_centre_m = Vec3(0.06, -0.0330, 0.0);
  s.ball_radius_m = 0.03;
  s.capsule_radius_m = 0.004;
  const Contact c = collide(s, Pose{});
  ASSERT_TRUE(c.touching);
  EXPECT_NEAR(c.depth_m, 0.001, 1e-12);
  EXPECT_NEAR(c.along_m, 0.06, 1e-12);
  EXPECT_LT((c.normal - Vec3::UnitY()).norm(), 1e-12);
  EXPECT_LT((c.point_m - Vec3(0.06, -0.004, 0)).norm(), 1e-12);
  s.ball_centre_m.y() = -0.0345;
  EXPECT_FALSE(collide(s, Pose{}).touching);
  // Beyond the free end the end cap touches.
  s.ball_centre_m = Vec3(0.13 + 0.033, 0.0, 0.0);
  EXPECT_NEAR(collide(s, Pose{}).depth_m, 0.001, 1e-12);
  EXPECT_NEAR(collide(s, Pose{}).along_m, 0.13, 1e-12);
}

TEST(VariableStiffness, Eq424RunsFromKmaxAtTheActiveEndToKminAtTheHoldingPoint) {
  EXPECT_DOUBLE_EQ(variable_stiffness(0.0, 0.06, 200, 400), 400);
  EXPECT_DOUBLE_EQ(variable_stiffness(0.03, 0.06, 200, 400), 250);
  EXPECT_DOUBLE_EQ(variable_stiffness(0.06, 0.06, 200, 400), 200);
  EXPECT_DOUBLE_EQ(variable_stiffness(0.09, 0.06, 200, 400), 200);
  EXPECT_EQ(tap_case(0.09, 0.06), TapCase::one);
  EXPECT_EQ(tap_case(0.03, 0.06), TapCase::two);
}

TEST(SimulatedFreedom6S, EffectiveMassDampingGravityAndTheOneClamp) {
  Freedom6SParams p;
  p.coulomb_n.setZero();
  p.spring_n_m.setZero();
  SimulatedFreedom6S dev(p);
  dev.begin_frame(core::Nanos{0});
  // 0.5 N up at the control point: a = F/m_y at first (v = 0).
  dev.write_wrench({Vec3(0, 0.5, 0), Vec3::Zero()}, Joints::Zero());
  dev.begin_frame(std::chrono::milliseconds(1));
  EXPECT_NEAR(dev.true_twist().linear_m_s.y() / 1e-3, 0.5 / 0.1825, 0.5 / 0.1825 * 0.01);
  EXPECT_NEAR(dev.true_twist().linear_m_s.x(), 0.0, 1e-12);
  // The clamp: 10 N goes out as the 2.5 N limit, NaN as nothing.
  const Wrench sent = dev.write_wrench({Vec3(10, 0, 0), Vec3(0, 0, 1.0)}, Joints::Zero());
  EXPECT_NEAR(sent.force_n.norm(), 2.5, 1e-12);
  EXPECT_NEAR(sent.torque_nm.norm(), 0.25, 1e-12);
  EXPECT_EQ(dev.counters().clamped, 1u);
  // Never a hair over the limit, whatever the direction and size (rounding of the scale).
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0), e(0.0, 6.0);
  for (int i = 0; i < 100000; ++i) {
    const Vec3 f = Vec3(u(rng), u(rng), u(rng)) * std::pow(10.0, e(rng)), t = Vec3(u(rng), u(rng), u(rng)) * std::pow(10.0, e(rng));
    const Wrench w = clamp_wrench({f, t}, WrenchLimits{});
    ASSERT_LE(w.force_n.norm(), WrenchLimits{}.force_n) << i;
    ASSERT_LE(w.torque_nm.norm(), WrenchLimits{}.torque_nm) << i;
  }
  const Wrench nan = dev.write_wrench({Vec3(std::nan(""), 0, 0), Vec3::Zero()}, Joints::Zero());
  EXPECT_EQ(nan.force_n.norm(), 0.0);
  EXPECT_EQ(dev.counters().non_finite, 1u);
  // Joint 0's gravity: held at θ0 by G0 sin θ0 through the extra joint torque, it stays.
  Joints theta = Joints::Zero();
  theta[0] = 0.3;
  dev.reset(forward_kinematics(p.kinematics, theta), Twist{}, core::Nanos{0});
  Joints hold = Joints::Zero();
  hold[0] = 0.1 * std::sin(0.3);  // within the 0.25 N·m per-joint bound
  p.gravity_g0_nm = 0.1;
  SimulatedFreedom6S light(p, forward_kinematics(p.kinematics, theta));
  light.begin_frame(core::Nanos{0});
  light.write_wrench({}, hold);
  for (int i = 1; i <= 100; ++i) light.begin_frame(std::chrono::milliseconds(i));
  EXPECT_NEAR(light.true_pose().position_m.z(), 0.2 * std::sin(0.3), 1e-9);
  light.write_wrench({}, Joints::Zero());  // gravity unopposed: it falls back towards 0
  for (int i = 101; i <= 200; ++i) light.begin_frame(std::chrono::milliseconds(i));
  EXPECT_LT(light.true_pose().position_m.z(), 0.2 * std::sin(0.3) - 1e-4);
}

}  // namespace
}  // namespace telementor::rendering
