// The per-tick renderer: k_max bound, the three compensations, bad stiffness.
#include <gtest/gtest.h>

#include <cmath>

#include "telementor/rendering/renderer.hpp"

namespace telementor::rendering {
namespace {

RendererConfig scene_below(double along_m) {
  RendererConfig c;
  c.scene.ball_radius_m = 0.03;
  c.scene.capsule_radius_m = 0.004;
  c.scene.ball_centre_m = Vec3(along_m, -0.034 + 0.002, 0.0);  // 2 mm deep at home
  return c;
}

TickInput at_home(double holding_m) {
  TickInput in;
  in.holding_along_m = holding_m;
  return in;
}

TEST(Renderer, StiffnessIsBoundedByKmaxAtTheCollisionPointAndTheClampIsCounted) {
  Renderer r(scene_below(0.1));
  ASSERT_TRUE(r.set_stiffness(600.0));
  const TickOutput out = r.tick(at_home(0.06));
  ASSERT_TRUE(out.contact.touching);
  EXPECT_NEAR(out.k_max_n_m, 4.0 / (0.1 * 0.1), 1e-6);
  EXPECT_TRUE(out.k_clamped);
  EXPECT_NEAR(out.k_commanded_n_m, 400.0, 1e-6);
  EXPECT_NEAR(out.wrench_tool.force_n.y(), 400.0 * 0.002, 1e-9);
  EXPECT_NEAR(out.wrench_tool.torque_nm.z(), 0.1 * 400.0 * 0.002, 1e-9);  // r_CP × f about C
  EXPECT_EQ(r.counters().k_clamps, 1u);
  Renderer soft(scene_below(0.1));
  ASSERT_TRUE(soft.set_stiffness(300.0));
  EXPECT_FALSE(soft.tick(at_home(0.06)).k_clamped);
}

TEST(Renderer, RefusesAStiffnessThatIsNotPositiveOrAboveTheDeviceLimit) {
  Renderer r(scene_below(0.05));
  EXPECT_FALSE(r.set_stiffness(0.0));
  EXPECT_FALSE(r.set_stiffness(-1.0));
  EXPECT_FALSE(r.set_stiffness(std::nan("")));
  EXPECT_FALSE(r.set_stiffness(1000.5));
  EXPECT_TRUE(r.set_stiffness(500.0));
  EXPECT_DOUBLE_EQ(r.stiffness(), 500.0);
}

TEST(Renderer, FixedOriginWritesTheHoldingPointWrenchInCaseIIOnly) {
  for (double along : {0.03, 0.09}) {
    Renderer r(scene_below(along));
    ASSERT_TRUE(r.set_stiffness(200.0));
    r.set_method(Method::fixed_origin);
    const TickOutput out = r.tick(at_home(0.06));
    const double f = 200.0 * 0.002;
    if (along < 0.06) {
      EXPECT_EQ(out.tap_case, TapCase::two);
      EXPECT_NEAR(out.wrench_tool.torque_nm.z(), (along - 0.06) * f, 1e-12);  // r_HP × f, Eq. 4.23
    } else {
      EXPECT_EQ(out.tap_case, TapCase::one);
      EXPECT_NEAR(out.wrench_tool.torque_nm.z(), along * f, 1e-12);  // unchanged in Case I
    }
  }
}

TEST(Renderer, VariableStiffnessFollowsEq424WithTheThesisRatios) {
  for (const auto& [level, ratio] : {std::pair{200.0, 2.0}, std::pair{500.0, 2.25}}) {
    Renderer r(scene_below(0.03));
    ASSERT_TRUE(r.set_stiffness(level));
    r.set_method(Method::variable_stiffness);
    const TickOutput two = r.tick(at_home(0.06));
    EXPECT_NEAR(two.k_commanded_n_m, variable_stiffness(0.03, 0.06, level / ratio, level), 1e-9);
    Renderer r1(scene_below(0.09));
    ASSERT_TRUE(r1.set_stiffness(level));
    r1.set_method(Method::variable_stiffness);
    EXPECT_NEAR(r1.tick(at_home(0.06)).k_commanded_n_m, level / ratio, 1e-9);
  }
}

TEST(Renderer, DirectAddsMassTimesAccelerationPlusDampingTimesVelocityFromTheFilterWhileTheDepthGrows) {
  // The stylus descends onto the ball with a = -2 m/s² from v = -0.1 m/s, sampled through a
  // 2 µm encoder at 1 kHz: the filter's a and v, not the truth, enter Eq. 4.22.
  RendererConfig c = scene_below(0.05);
  c.scene.ball_centre_m.y() = -0.034 - 0.0205;  // touched after ~100 ms
  Renderer r(c);
  ASSERT_TRUE(r.set_stiffness(300.0));
  r.set_method(Method::direct);
  TickOutput last;
  bool compensated = false;
  for (int i = 0; i < 140; ++i) {
    const double t = i * 1e-3;
    const double y = -0.1 * t - 0.5 * 2.0 * t * t;
    TickInput in = at_home(0.08);
    in.pose.position_m.y() = std::round(y / 2e-6) * 2e-6;
    last = r.tick(in);
    if (last.compensating) {
      compensated = true;
      const double v = -0.1 - 2.0 * t, a = -2.0;
      EXPECT_NEAR(last.velocity_m_s.y(), v, 0.02 * std::abs(v) + 2e-3) << t;
      EXPECT_NEAR(last.acceleration_m_s2.y(), a, 0.25 * std::abs(a)) << t;
      const double rendered = 300.0 * last.contact.depth_m;
      EXPECT_NEAR(last.wrench_tool.force_n.y(),
                  rendered + 0.1825 * last.acceleration_m_s2.y() + 0.190 * last.velocity_m_s.y(), 1e-9);
    }
  }
  EXPECT_TRUE(compensated);
  // Joint 0's gravity compensation at 0.35 sin θ0.
  TickInput tilted = at_home(0.08);
  tilted.joints[0] = 0.2;
  EXPECT_NEAR(r.tick(tilted).extra_joint_torque_nm[0], 0.35 * std::sin(0.2), 1e-12);
}

TEST(Renderer, MethodNamesRoundTrip) {
  for (Method m : kMethods) EXPECT_EQ(parse_method(to_string(m)), m);
  EXPECT_FALSE(parse_method("fixed_origin").has_value());
}

TEST(Renderer, BadConfigIsRefusedNamingTheField) {
  RendererConfig c;
  c.scene.stylus_length_m = 0.0;
  try {
    Renderer r(c);
    FAIL() << "accepted a zero stylus";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("stylus_length_m"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace telementor::rendering
