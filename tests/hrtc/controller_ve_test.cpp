// The controller's run-time controls a VE station drives: mentoring off ramps the force
// to zero and holds it there, on ramps it back; a gain override replaces the schedule
// from the next tick, and clearing it restores the schedule.
#include <gtest/gtest.h>

#include "telementor/hrtc/controller.hpp"

using namespace telementor;
using namespace telementor::hrtc;

namespace {

constexpr core::Nanos kTick = std::chrono::milliseconds(1);

link::RemoteView up_at(const Vec3& p, double delay_ms) {
  link::RemoteView r;
  r.status = core::LinkState::up;
  r.fresh = true;
  r.state.position_mm = p;
  r.one_way_delay = core::from_seconds(delay_ms * 1e-3);
  return r;
}

TEST(ControllerVe, GuidingOffRampsDownAndHoldsZeroThenOnRampsUp) {
  ControllerConfig cfg;
  cfg.ramp_up_s = 0.05;
  cfg.ramp_down_s = 0.02;
  Controller c(cfg);
  const MotionState local{};
  const link::RemoteView remote = up_at(Vec3(10, 0, 0), 0.0);
  core::Nanos t{0};
  for (int i = 0; i < 100; ++i) (void)c.compute(t += kTick, local, remote);
  const double full = c.compute(t += kTick, local, remote).norm();
  ASSERT_GT(full, 0.0);
  EXPECT_TRUE(c.guiding());

  c.set_guiding(false);
  double previous = full;
  int ticks_to_zero = 0;
  for (; ticks_to_zero < 100; ++ticks_to_zero) {
    const double f = c.compute(t += kTick, local, remote).norm();
    EXPECT_LE(f, previous + 1e-12);  // monotone ramp down, no step up
    previous = f;
    if (f == 0.0) break;
  }
  EXPECT_LE(ticks_to_zero, 21);  // ramp_down_s = 20 ms
  for (int i = 0; i < 200; ++i) EXPECT_EQ(c.compute(t += kTick, local, remote).norm(), 0.0);
  EXPECT_FALSE(c.stopped());  // paused, not stopped: the site keeps running

  c.set_guiding(true);
  for (int i = 0; i < 60; ++i) (void)c.compute(t += kTick, local, remote);
  EXPECT_NEAR(c.compute(t += kTick, local, remote).norm(), full, 1e-9);
}

TEST(ControllerVe, GainOverrideReplacesTheScheduleUntilCleared) {
  ControllerConfig cfg;
  cfg.ramp_up_s = 0.0;
  cfg.delay_filter_s = 0.0;
  Controller c(cfg);
  const MotionState local{};
  const link::RemoteView remote = up_at(Vec3(10, 0, 0), 100.0);
  core::Nanos t{0};
  (void)c.compute(t += kTick, local, remote);
  const Gains scheduled = cfg.schedule.at(100.0);
  EXPECT_DOUBLE_EQ(c.gains().kp_n_mm, scheduled.kp_n_mm);

  c.set_gain_override(true, Gains{0.3, 0.004});
  const Vec3 f = c.compute(t += kTick, local, remote);
  EXPECT_DOUBLE_EQ(c.gains().kp_n_mm, 0.3);
  EXPECT_DOUBLE_EQ(c.gains().kd_n_s_mm, 0.004);
  EXPECT_NEAR(f.x(), 0.3 * 10.0, 1e-12);

  c.set_gain_override(false);
  (void)c.compute(t += kTick, local, remote);
  EXPECT_DOUBLE_EQ(c.gains().kp_n_mm, scheduled.kp_n_mm);
}

}  // namespace
