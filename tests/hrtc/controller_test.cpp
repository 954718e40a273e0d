#include "telementor/error.hpp"
#include "telementor/hrtc/controller.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace telementor;
using namespace telementor::hrtc;

namespace {

constexpr core::Nanos kTick = std::chrono::milliseconds(1);

MotionState at(Vec3 p, Vec3 v = Vec3::Zero()) {
  MotionState s;
  s.position_mm = p;
  s.velocity_mm_s = v;
  return s;
}

link::RemoteView up(const MotionState& s, double delay_ms = 0.0) {
  link::RemoteView r;
  r.status = core::LinkState::up;
  r.fresh = true;
  r.state = s;
  r.one_way_delay = core::from_seconds(delay_ms * 1e-3);
  return r;
}

TEST(GuidingForce, MatchesEquation347) {
  const Gains g{0.2, 0.003};
  const MotionState local = at(Vec3(1, 2, 3), Vec3(10, 0, -5));
  const MotionState remote = at(Vec3(4, 0, 3), Vec3(0, 20, 5));
  const Vec3 f = guiding_force(g, local, remote);
  // F = Kp (x_remote − x_local) + Kd (v_remote − v_local)
  EXPECT_NEAR(f.x(), 0.2 * 3 + 0.003 * -10, 1e-15);
  EXPECT_NEAR(f.y(), 0.2 * -2 + 0.003 * 20, 1e-15);
  EXPECT_NEAR(f.z(), 0.0 + 0.003 * 10, 1e-15);
}

TEST(GainSchedule, InterpolatesLinearlyAndHoldsTheEnds) {
  GainSchedule s({{10.0, {0.2, 0.002}}, {50.0, {0.1, 0.001}}, {150.0, {0.05, 0.0}}});
  EXPECT_DOUBLE_EQ(s.at(0.0).kp_n_mm, 0.2);
  EXPECT_DOUBLE_EQ(s.at(10.0).kp_n_mm, 0.2);
  EXPECT_NEAR(s.at(30.0).kp_n_mm, 0.15, 1e-15);
  EXPECT_NEAR(s.at(30.0).kd_n_s_mm, 0.0015, 1e-15);
  EXPECT_NEAR(s.at(100.0).kp_n_mm, 0.075, 1e-15);
  EXPECT_DOUBLE_EQ(s.at(1000.0).kp_n_mm, 0.05);
  EXPECT_DOUBLE_EQ(s.at(std::nan("")).kp_n_mm, 0.2);
  // Lower gains at higher delay in the default.
  GainSchedule d;
  for (double ms = 0; ms < 300; ms += 5) EXPECT_GE(d.at(ms).kp_n_mm, d.at(ms + 5).kp_n_mm);
  EXPECT_THROW(GainSchedule(std::vector<GainPoint>{}), telementor::InvalidArgument);
  EXPECT_THROW(GainSchedule(std::vector<GainPoint>{{10.0, {0.1, 0}}, {10.0, {0.1, 0}}}), telementor::InvalidArgument);
  EXPECT_THROW(GainSchedule(std::vector<GainPoint>{{0.0, {-0.1, 0}}}), telementor::InvalidArgument);
}

TEST(Controller, RampsUpSmoothlyOnStart) {
  ControllerConfig cfg;
  cfg.ramp_up_s = 0.1;
  cfg.schedule = GainSchedule(std::vector<GainPoint>{{0.0, {0.2, 0.0}}});
  Controller c(cfg);
  const MotionState local = at(Vec3::Zero());
  const link::RemoteView r = up(at(Vec3(10, 0, 0)));
  double prev = 0.0;
  core::Nanos t{0};
  for (int i = 0; i <= 100; ++i, t += kTick) {
    const Vec3 f = c.compute(t, local, r);
    EXPECT_GE(f.x(), prev);
    EXPECT_LE(f.x() - prev, 2.0 * 0.02 * 1.5 + 1e-12);  // smoothstep slope ≤ 1.5 × linear
    prev = f.x();
  }
  EXPECT_NEAR(prev, 2.0, 1e-9);
  EXPECT_EQ(c.envelope_state(), EnvelopeState::on);
}

TEST(Controller, LinkDownZeroesTheForceWithinOneTickAndRampsBackUp) {
  ControllerConfig cfg;
  cfg.ramp_up_s = 0.2;
  Controller c(cfg);
  const MotionState local = at(Vec3::Zero());
  link::RemoteView r = up(at(Vec3(5, 5, 0)));
  core::Nanos t{0};
  for (int i = 0; i < 500; ++i, t += kTick) (void)c.compute(t, local, r);
  ASSERT_GT(c.compute(t, local, r).norm(), 0.5);
  r.status = core::LinkState::down;
  t += kTick;
  EXPECT_EQ(c.compute(t, local, r), Vec3::Zero());  // the very next tick
  r.status = core::LinkState::handshaking;
  t += kTick;
  EXPECT_EQ(c.compute(t, local, r), Vec3::Zero());
  r.status = core::LinkState::up;
  t += kTick;
  const double first = c.compute(t, local, r).norm();
  EXPECT_GT(first, 0.0);
  EXPECT_LT(first, 0.01);  // not a step back to full force
  for (int i = 0; i < 250; ++i) (void)c.compute(t += kTick, local, r);
  EXPECT_NEAR(c.envelope(), 1.0, 1e-12);
}

TEST(Controller, StaleDataRampsDownAndStopFinishesAtZero) {
  ControllerConfig cfg;
  cfg.ramp_up_s = 0.0;
  cfg.ramp_down_s = 0.1;
  Controller c(cfg);
  const MotionState local = at(Vec3::Zero());
  link::RemoteView r = up(at(Vec3(5, 0, 0)));
  core::Nanos t{0};
  (void)c.compute(t, local, r);
  EXPECT_NEAR(c.envelope(), 1.0, 1e-12);
  r.fresh = false;
  (void)c.compute(t += 50 * kTick, local, r);
  EXPECT_NEAR(c.envelope(), 0.5, 1e-9);
  EXPECT_EQ(c.envelope_state(), EnvelopeState::ramping_down);
  r.fresh = true;
  (void)c.compute(t += kTick, local, r);
  c.request_stop();
  EXPECT_FALSE(c.stopped());
  int ticks = 0;
  while (!c.stopped() && ticks < 1000) {
    (void)c.compute(t += kTick, local, r);
    ++ticks;
  }
  EXPECT_TRUE(c.stopped());
  EXPECT_LE(ticks, 101);
  EXPECT_EQ(c.compute(t += kTick, local, r), Vec3::Zero());
  EXPECT_EQ(c.envelope_state(), EnvelopeState::stopped);
}

TEST(Controller, GainsFollowTheFilteredDelay) {
  ControllerConfig cfg;
  cfg.delay_filter_s = 0.1;
  cfg.schedule = GainSchedule({{0.0, {0.2, 0.002}}, {100.0, {0.1, 0.001}}});
  Controller c(cfg);
  core::Nanos t{0};
  (void)c.compute(t, at(Vec3::Zero()), up(at(Vec3::Zero()), 20.0));
  EXPECT_NEAR(c.gains().kp_n_mm, 0.18, 1e-12);
  for (int i = 0; i < 1000; ++i) (void)c.compute(t += kTick, at(Vec3::Zero()), up(at(Vec3::Zero()), 80.0));
  EXPECT_NEAR(c.filtered_delay_ms(), 80.0, 0.01);
  EXPECT_NEAR(c.gains().kp_n_mm, 0.12, 1e-5);
  // One outlier barely moves it.
  (void)c.compute(t += kTick, at(Vec3::Zero()), up(at(Vec3::Zero()), 500.0));
  EXPECT_LT(c.filtered_delay_ms(), 90.0);
}

TEST(Controller, AStallOfTheServoZeroesTheForceOnTheNextTickAndRampsUpFromZero) {
  ControllerConfig cfg;
  cfg.ramp_up_s = 0.2;
  Controller c(cfg);
  const MotionState local = at(Vec3::Zero());
  const link::RemoteView r = up(at(Vec3(5, 5, 0)));
  core::Nanos t{0};
  for (int i = 0; i < 500; ++i, t += kTick) (void)c.compute(t, local, r);
  ASSERT_GT(c.compute(t, local, r).norm(), 0.5);
  // Gaps at the threshold are ticks, not stalls (a late tick under load).
  t += std::chrono::milliseconds(50);
  EXPECT_GT(c.compute(t, local, r).norm(), 0.5);
  EXPECT_EQ(c.stalls(), 0U);
  for (const auto gap : {std::chrono::milliseconds(200), std::chrono::milliseconds(2000)}) {
    for (int i = 0; i < 300; ++i) (void)c.compute(t += kTick, local, r);
    ASSERT_NEAR(c.envelope(), 1.0, 1e-12);
    t += gap;
    EXPECT_EQ(c.compute(t, local, r), Vec3::Zero());  // even though the view still says up and fresh
    EXPECT_EQ(c.envelope_state(), EnvelopeState::off);
    const double first = c.compute(t += kTick, local, r).norm();
    EXPECT_GT(first, 0.0);
    EXPECT_LT(first, 0.01);  // from zero, not back to full force
  }
  EXPECT_EQ(c.stalls(), 2U);
  cfg.stall_gap_s = -1;
  EXPECT_THROW(Controller{cfg}, InvalidArgument);
}

}  // namespace

namespace {

// The peer says its playout of us starves: the force eases off to the floor in
// peer_starving_ease_s, stays there while it lasts, and comes back in peer_starving_recover_s.
TEST(Controller, APeerThatStarvesEasesTheForceOffAndItComesBackAfter) {
  ControllerConfig cfg;
  cfg.ramp_up_s = 0.0;
  cfg.peer_starving_ease_s = 0.1;
  cfg.peer_starving_recover_s = 0.5;
  cfg.schedule = GainSchedule(std::vector<GainPoint>{{0.0, {0.2, 0.0}}});
  Controller c(cfg);
  const MotionState local = at(Vec3::Zero());
  link::RemoteView r = up(at(Vec3(10, 0, 0)));  // 2 N at full gain
  core::Nanos t{0};
  for (int i = 0; i < 10; ++i) (void)c.compute(t += kTick, local, r);
  ASSERT_NEAR(c.compute(t += kTick, local, r).x(), 2.0, 1e-12);
  EXPECT_DOUBLE_EQ(c.peer_ease(), 1.0);

  r.peer_starving = true;
  double prev = 2.0;
  for (int i = 1; i <= 100; ++i) {
    const double f = c.compute(t += kTick, local, r).x();
    EXPECT_LE(f, prev + 1e-12);                   // monotone down
    EXPECT_LE(prev - f, 2.0 * 0.01 * 1.5 + 1e-9);  // no step: smoothstep slope <= 1.5 x linear
    if (i == 50) {
      EXPECT_NEAR(f, 1.0, 1e-9);  // half way in time, half the force
    }
    prev = f;
  }
  EXPECT_NEAR(prev, 0.0, 1e-12);
  for (int i = 0; i < 1000; ++i) EXPECT_EQ(c.compute(t += kTick, local, r), Vec3::Zero());
  EXPECT_EQ(c.peer_starving_ticks(), 1100U);
  // The envelope itself is untouched: only the peer's word holds the force down.
  EXPECT_EQ(c.envelope_state(), EnvelopeState::on);

  r.peer_starving = false;
  for (int i = 1; i <= 500; ++i) {
    const double f = c.compute(t += kTick, local, r).x();
    EXPECT_GE(f, prev - 1e-12);
    EXPECT_LE(f - prev, 2.0 * 0.002 * 1.5 + 1e-9);
    if (i == 250) {
      EXPECT_NEAR(f, 1.0, 1e-9);
    }
    prev = f;
  }
  EXPECT_NEAR(prev, 2.0, 1e-12);
  EXPECT_EQ(c.peer_starving_ticks(), 1100U);
}

TEST(Controller, PeerStarvingFloorAndValidation) {
  ControllerConfig cfg;
  cfg.ramp_up_s = 0.0;
  cfg.peer_starving_ease_s = 0.0;  // at once
  cfg.peer_starving_gain = 0.25;
  cfg.schedule = GainSchedule(std::vector<GainPoint>{{0.0, {0.2, 0.0}}});
  Controller c(cfg);
  const MotionState local = at(Vec3::Zero());
  link::RemoteView r = up(at(Vec3(10, 0, 0)));
  core::Nanos t{0};
  (void)c.compute(t += kTick, local, r);
  r.peer_starving = true;
  EXPECT_NEAR(c.compute(t += kTick, local, r).x(), 0.5, 1e-12);  // the floor: a quarter of 2 N
  // Not counted while the link is not up (its own rule zeroes the force then).
  r.status = core::LinkState::down;
  const std::uint64_t ticks = c.peer_starving_ticks();
  EXPECT_EQ(c.compute(t += kTick, local, r), Vec3::Zero());
  EXPECT_EQ(c.peer_starving_ticks(), ticks);
  c.reset();
  EXPECT_DOUBLE_EQ(c.peer_ease(), 1.0);

  for (double g : {-0.1, 1.1, std::nan("")}) {
    ControllerConfig bad;
    bad.peer_starving_gain = g;
    EXPECT_THROW(Controller{bad}, InvalidArgument);
  }
  ControllerConfig bad;
  bad.peer_starving_recover_s = -1.0;
  EXPECT_THROW(Controller{bad}, InvalidArgument);
}

}  // namespace
