#include "telementor/hrtc/servo.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "support/fake_link.hpp"
#include "telementor/hrtc/hand.hpp"

using namespace telementor;
using namespace telementor::hrtc;
using std::chrono::microseconds;
using std::chrono::milliseconds;

namespace {

// A device whose frame "takes" a scripted compute time on the simulated clock.
class SlowDevice final : public HapticDevice {
 public:
  SlowDevice(core::SimulatedClock& c) : HapticDevice(3.3), clock_(c) {}
  Workspace workspace() const noexcept override { return {}; }
  std::string_view name() const noexcept override { return "slow"; }
  int n = 0;

 protected:
  void do_begin_frame(core::Nanos) noexcept override {
    clock_.advance(++n % 100 == 0 ? microseconds(2500) : microseconds(200));
  }
  Vec3 do_read_position() noexcept override { return Vec3::Zero(); }
  void do_write_force(const Vec3&) noexcept override {}

 private:
  core::SimulatedClock& clock_;
};

TEST(ServoTiming, StatsAndOverrunsOnASimulatedClock) {
  core::SimulatedClock clock;
  SlowDevice dev(clock);
  FiniteDifferenceEstimator est;
  fakes::FakeLinkEnd wire;
  Controller ctl;
  ServoLoop loop(dev, est, wire, ctl);
  ServoTiming timing;
  run_simulated(loop, clock, milliseconds(1), 1000, &timing);
  EXPECT_EQ(timing.ticks(), 1000u);
  EXPECT_EQ(loop.ticks(), 1000u);
  EXPECT_EQ(timing.overruns(), 10u);  // every 100th tick ran 2.5 ms past a 1 ms period
  EXPECT_EQ(timing.missed(), 20u);    // ...and each skipped two deadlines to get back on the grid
  // Quantiles within one histogram bucket (1/128 of the value); max exact.
  const core::DurationSummary c = timing.compute().summary();
  EXPECT_NEAR(core::to_us(c.p50), 200.0, 200.0 / 128);
  EXPECT_EQ(c.max, microseconds(2500));
  EXPECT_EQ(c.count, 1000u);
  const core::DurationSummary p = timing.period().summary();
  EXPECT_NEAR(core::to_us(p.p50), 1000.0, 1000.0 / 128);
  EXPECT_EQ(p.max, microseconds(3000));
  EXPECT_EQ(p.count, 999u);  // between wake-ups: one fewer than ticks
  EXPECT_EQ(timing.lateness().max(), core::Nanos{0});  // simulated wake-ups are exact
}

TEST(NextDeadline, StaysOnTheGrid) {
  std::uint64_t missed = 9;
  EXPECT_EQ(next_deadline(milliseconds(5), microseconds(5300), milliseconds(1), missed), milliseconds(6));
  EXPECT_EQ(missed, 0u);
  EXPECT_EQ(next_deadline(milliseconds(5), microseconds(7200), milliseconds(1), missed), milliseconds(8));
  EXPECT_EQ(missed, 2u);
}

double tracking_rmse_mm(double kp, bool cut_halfway = false) {
  ControllerConfig cc;
  cc.schedule = GainSchedule(std::vector<GainPoint>{{0.0, {kp, kp * 0.01}}});
  auto script = std::make_shared<StrokePath>(letters_script("HI", 40.0, 60.0));
  fakes::SimSite mentor(script, {0.5, 0.004, 15.0}, cc);
  fakes::SimSite trainee(std::make_shared<RestPath>(), {0.01, 0.0005, 15.0}, cc);
  fakes::connect(mentor.wire, trainee.wire);
  core::SimulatedClock clock;
  double sum = 0;
  int n = 0;
  run_simulated(mentor.loop, clock, milliseconds(1), 6000, nullptr, [&](core::Nanos now) {
    trainee.loop.tick(now);
    if (now > std::chrono::seconds(1)) {
      sum += (mentor.device.true_position_mm() - trainee.device.true_position_mm()).squaredNorm();
      ++n;
    }
    (void)cut_halfway;
  });
  return std::sqrt(sum / n);
}

TEST(ServoLoop, PassiveTraineeFollowsTheMentor) {
  const double guided = tracking_rmse_mm(0.2);
  const double unguided = tracking_rmse_mm(0.0);
  RecordProperty("guided_rmse_mm", std::to_string(guided));
  RecordProperty("unguided_rmse_mm", std::to_string(unguided));
  EXPECT_LT(guided, 5.0);
  EXPECT_GT(unguided, 10.0);
  EXPECT_LT(guided, 0.3 * unguided);
}

TEST(ServoLoop, CutWireDrivesTheTraineeForceToZeroAndStatusDown) {
  auto script = std::make_shared<StrokePath>(letters_script("HI"));
  fakes::SimSite mentor(script, {0.5, 0.004, 15.0});
  fakes::SimSite trainee(std::make_shared<RestPath>(), {0.01, 0.0005, 15.0});
  fakes::connect(mentor.wire, trainee.wire);
  core::SimulatedClock clock;
  run_simulated(mentor.loop, clock, milliseconds(1), 3000, nullptr, [&](core::Nanos now) { trainee.loop.tick(now); });
  ASSERT_EQ(trainee.loop.last().remote.status, core::LinkState::up);
  ASSERT_GT(trainee.loop.last().sent_n.norm(), 0.0);
  mentor.wire.cut = true;  // the mentor dies
  const core::Nanos cut_at = clock.now();
  core::Nanos zero_at{-1};
  core::Nanos down_at{-1};
  run_simulated(mentor.loop, clock, milliseconds(1), 500, nullptr, [&](core::Nanos now) {
    trainee.loop.tick(now);
    const TickState& s = trainee.loop.last();
    if (zero_at < core::Nanos{0} && s.sent_n == Vec3::Zero()) zero_at = now;
    if (down_at < core::Nanos{0} && s.remote.status == core::LinkState::down) down_at = now;
    if (down_at >= core::Nanos{0}) {
      EXPECT_EQ(s.sent_n, Vec3::Zero());
    }
  });
  ASSERT_GE(down_at, core::Nanos{0});
  // Zero on the very tick the link is declared down (here after the fake's 100 ms + the
  // last sample's 20 ms delay), earlier if the stale ramp got there first.
  EXPECT_LE(down_at - cut_at, trainee.wire.down_after + trainee.wire.delay + milliseconds(1));
  EXPECT_LE(zero_at, down_at);
  // The mentor comes back: the trainee follows again, ramping up.
  mentor.wire.cut = false;
  run_simulated(mentor.loop, clock, milliseconds(1), 2000, nullptr, [&](core::Nanos now) { trainee.loop.tick(now); });
  EXPECT_EQ(trainee.loop.last().remote.status, core::LinkState::up);
  EXPECT_NEAR(trainee.controller.envelope(), 1.0, 1e-12);
}

class NanDevice final : public HapticDevice {
 public:
  NanDevice() : HapticDevice(3.3) {}
  Workspace workspace() const noexcept override { return {}; }
  std::string_view name() const noexcept override { return "nan"; }
  bool broken = false;

 protected:
  Vec3 do_read_position() noexcept override { return broken ? Vec3::Constant(std::nan("")) : Vec3(1, 2, 3); }
  void do_write_force(const Vec3& f) noexcept override { EXPECT_TRUE(f.allFinite()); }
};

TEST(ServoLoop, ABrokenReadingNeverReachesThePeerOrTheMotors) {
  NanDevice dev;
  FiniteDifferenceEstimator est;
  fakes::FakeLinkEnd wire, peer;
  fakes::connect(wire, peer);
  wire.deliver({core::Nanos{0}, core::Nanos{0}, MotionState{}, true});
  Controller ctl(ControllerConfig{GainSchedule{}, 0.0, 0.2, 0.25});
  ServoLoop loop(dev, est, wire, ctl);
  core::SimulatedClock clock;
  run_simulated(loop, clock, milliseconds(1), 10);
  dev.broken = true;
  const std::uint64_t sent = wire.remote(clock.now()).counters.sent;
  run_simulated(loop, clock, milliseconds(1), 10);
  EXPECT_EQ(loop.faults().bad_position, 10u);
  EXPECT_EQ(loop.last().sent_n, Vec3::Zero());
  EXPECT_EQ(wire.remote(clock.now()).counters.sent, sent);
}

// The real-time policy, on a refusal that does not depend on privilege (a CPU this host
// does not have): best_effort runs and reports it, enforce refuses to start.
TEST(ServoThread, ARefusedSettingIsReportedUnderBestEffortAndFatalUnderEnforce) {
  NanDevice dev;
  FiniteDifferenceEstimator est;
  fakes::FakeLinkEnd wire, peer;
  fakes::connect(wire, peer);
  Controller ctl(ControllerConfig{GainSchedule{}, 0.0, 0.2, 0.25});
  ServoLoop loop(dev, est, wire, ctl);
  core::SteadyClock clock;
  ServoThreadConfig cfg;
  cfg.realtime = false;
  cfg.lock_memory = false;
  cfg.cpu = CPU_SETSIZE - 1;
  {
    ServoThread servo(cfg);
    servo.start(loop, clock);
    EXPECT_TRUE(servo.running());
    servo.stop();
    EXPECT_TRUE(servo.realtime_result().affinity.refused());
    EXPECT_NE(servo.realtime_report().find("refused: cpu " + std::to_string(cfg.cpu) + ": Invalid argument"),
              std::string::npos)
        << servo.realtime_report();
  }
  cfg.realtime_policy = core::RealtimePolicy::enforce;
  ServoThread servo(cfg);
  EXPECT_THROW(servo.start(loop, clock), telementor::RealtimeError);
  EXPECT_FALSE(servo.running());
  EXPECT_EQ(loop.ticks(), 0u) << "ticked although the policy refused to run";
}

}  // namespace
