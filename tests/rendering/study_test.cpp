// The hardness study on a small seeded population: what the physics gives without
// compensation (Case II felt softer: most ratings D/E), repeatability, and the refusals.
#include <gtest/gtest.h>

#include <array>
#include <cmath>

#include "telementor/error.hpp"
#include "telementor/rendering/study.hpp"

namespace telementor::rendering {
namespace {

StudyConfig small() {
  StudyConfig c;
  c.population.users = 3;
  c.population.taps_per_case = 2;
  c.stiffness_n_m = {100, 300, 600};
  c.seed = 12;
  return c;
}

TEST(Study, WithoutCompensationCaseIIIsFeltSofterThanCaseI) {
  const StudyConfig c = small();
  const StudyResult r = run_study(c);
  ASSERT_EQ(r.trials.size(), 3u * 3u * 4u);
  const auto& none = r.counts[0];
  const int total = none[0] + none[1] + none[2] + none[3] + none[4];
  EXPECT_EQ(total, 9);
  EXPECT_GE(none[3] + none[4], 7) << "D " << none[3] << " E " << none[4];
  EXPECT_EQ(none[0] + none[1], 0);  // never Case II harder
  // Each cue on its own says so too, on average (force and torque rate-hardness, in JNDs).
  double z_force = 0.0, z_torque = 0.0;
  for (const Trial& t : r.trials)
    if (t.method == Method::none) {
      z_force += t.z_force;
      z_torque += t.z_torque;
    }
  EXPECT_LT(z_force / 9, -1.0);
  EXPECT_LT(z_torque / 9, -1.0);
}

// What each compensation does to the two cues in this model (docs/hardness.md, "What comes out
// and what does not"): held so that a change of the physics that moves them is seen, whichever
// way. Fixed origin fixes the torque cue and collapses the force cue; variable stiffness
// narrows the torque gap; direct, switched on with the approach's a and v, widens both.
TEST(Study, WhatEachCompensationDoesToTheCues) {
  const StudyResult r = run_study(small());
  std::array<double, 4> zf{}, zt{};
  std::array<int, 4> n{};
  for (const Trial& t : r.trials) {
    const auto m = static_cast<std::size_t>(t.method);
    zf[m] += t.z_force;
    zt[m] += t.z_torque;
    ++n[m];
  }
  for (std::size_t m = 0; m < 4; ++m) {
    ASSERT_EQ(n[m], 9);
    zf[m] /= n[m];
    zt[m] /= n[m];
  }
  const auto none = static_cast<std::size_t>(Method::none), direct = static_cast<std::size_t>(Method::direct),
             fixed = static_cast<std::size_t>(Method::fixed_origin),
             variable = static_cast<std::size_t>(Method::variable_stiffness);
  EXPECT_LT(std::abs(zt[fixed]), 3.0) << zt[fixed];
  EXPECT_LT(zf[fixed], zf[none] - 10.0) << zf[fixed] << " vs " << zf[none];
  EXPECT_GT(zt[variable], zt[none] + 3.0) << zt[variable] << " vs " << zt[none];
  EXPECT_LT(zt[variable], -2.0) << zt[variable];
  EXPECT_LT(zf[direct], zf[none]) << zf[direct] << " vs " << zf[none];
  EXPECT_LT(zt[direct], zt[none]) << zt[direct] << " vs " << zt[none];
}

TEST(Study, IsRepeatableOnASeedAndChangesWithIt) {
  StudyConfig c = small();
  c.population.users = 1;
  c.stiffness_n_m = {400};
  const StudyResult a = run_study(c), b = run_study(c);
  ASSERT_EQ(a.trials.size(), b.trials.size());
  for (std::size_t i = 0; i < a.trials.size(); ++i) EXPECT_EQ(a.trials[i].z, b.trials[i].z);
  c.seed = 13;
  const StudyResult d = run_study(c);
  EXPECT_NE(a.trials[0].z, d.trials[0].z);
}

TEST(Study, RateHardnessOfARigidlyRenderedTapIsNearTheStiffnessAtLowSpeed) {
  // A check of the metric itself: Case I far out on a stiff hand, no compensation, the force
  // rate-hardness is of the order of the rendered stiffness (Lawrence et al.'s definition).
  const StudyConfig c = small();
  TapSpec s;
  s.holding_m = 0.06;
  s.collision_m = 0.08;
  s.velocity_m_s = 0.2;
  s.acceleration_m_s2 = 1.0;
  const TapResult r = simulate_tap(c, Method::none, 300, s);
  ASSERT_TRUE(r.contact);
  EXPECT_NEAR(r.incoming_m_s, 0.2, 0.02);
  EXPECT_GT(r.force_hardness_n_m, 100.0);
  EXPECT_LT(r.force_hardness_n_m, 600.0);
}

TEST(Study, BadSettingsAreRefusedNamingTheField) {
  auto message = [](const StudyConfig& c) {
    try {
      c.validate();
    } catch (const InvalidArgument& e) {
      return std::string(e.what());
    }
    return std::string("(accepted)");
  };
  StudyConfig c = small();
  c.stiffness_n_m = {100, 1200};
  EXPECT_NE(message(c).find("k_max"), std::string::npos) << message(c);
  c = small();
  c.stiffness_n_m = {0.0};
  EXPECT_NE(message(c).find("stiffness"), std::string::npos);
  c = small();
  c.population.holding_hi_m = 0.2;
  EXPECT_NE(message(c).find("on the stylus"), std::string::npos) << message(c);
  c = small();
  c.renderer.scene.stylus_length_m = 0.0;
  EXPECT_NE(message(c).find("stylus_length_m"), std::string::npos) << message(c);
}

}  // namespace
}  // namespace telementor::rendering
