// link::InlineLink: two sites in one thread and in simulated time over the in-memory wire
// and the emulator: handshake, the remote view tracked through delay and prediction, the
// playout delay it reports, the predictor switch, allocation-free ticks, and the view
// going stale (not up, not fresh) once the peer goes quiet.
#include "telementor/link/inline_link.hpp"

#include <gtest/gtest.h>

#include <memory>

#include "support/allocation_counter.hpp"
#include "telementor/core/memory_transport.hpp"
#include "telementor/netem/netem.hpp"

namespace telementor::link {
namespace {

using std::chrono::milliseconds;

constexpr double kSpeedMmS = 100.0;  // the mentor moves along x at constant speed

MotionState moving(core::Nanos t) {
  MotionState s;
  s.position_mm = {kSpeedMmS * core::to_seconds(t), 5.0, -2.0};
  s.velocity_mm_s = {kSpeedMmS, 0.0, 0.0};
  return s;
}

struct Sites {
  explicit Sites(predictor::Method method = predictor::Method::first_order)
      : wire(core::MemoryTransport::make_pair(clock, 4096)),
        mentor_out(*wire.first, netem::NetemConfig::parse("delay 20ms"), 1, clock),
        trainee_out(*wire.second, netem::NetemConfig::parse("delay 20ms"), 2, clock),
        mentor(mentor_out, config(core::Role::mentor, method)),
        trainee(trainee_out, config(core::Role::trainee, method)) {}
  static HapticLinkConfig config(core::Role role, predictor::Method method) {
    HapticLinkConfig c;
    c.channel.role = role;
    c.channel.jitter.mode = DelayBudgetMode::preset;
    c.channel.jitter.preset_max_delay = milliseconds(30);
    c.predictor.method = method;
    return c;
  }
  // One servo tick of both sites at 1 kHz; the mentor pushes while `mentor_pushes`.
  void tick(bool mentor_pushes = true) {
    clock.advance(milliseconds(1));
    const core::Nanos now = clock.now();
    if (mentor_pushes) mentor.push_local(now, moving(now));
    trainee.push_local(now, MotionState{});
    mentor_view = mentor.remote(now);
    trainee_view = trainee.remote(now);
  }
  void run(core::Nanos duration, bool mentor_pushes = true) {
    for (const core::Nanos end = clock.now() + duration; clock.now() < end;) tick(mentor_pushes);
  }
  core::SimulatedClock clock;
  std::pair<std::unique_ptr<core::MemoryTransport>, std::unique_ptr<core::MemoryTransport>> wire;
  netem::NetemTransport mentor_out, trainee_out;
  InlineLink mentor, trainee;
  RemoteView mentor_view, trainee_view;
};

TEST(InlineLink, ComesUpAndTheTraineeSeesTheMentorWhereItIsNow) {
  Sites s;
  s.tick();
  EXPECT_NE(s.trainee_view.status, core::LinkState::up);  // nothing exchanged yet
  EXPECT_FALSE(s.trainee_view.fresh);
  s.run(milliseconds(1500));
  ASSERT_EQ(s.trainee_view.status, core::LinkState::up);
  ASSERT_EQ(s.mentor_view.status, core::LinkState::up);
  EXPECT_TRUE(s.trainee_view.fresh);
  // The frame is 30 ms old (T_d^max) and first-order prediction cancels that exactly for a
  // constant velocity: the view is where the mentor is now, not 3 mm behind.
  const MotionState truth = moving(s.clock.now());
  EXPECT_LT((s.trainee_view.state.position_mm - truth.position_mm).norm(), 0.1);
  EXPECT_NEAR(s.trainee_view.state.velocity_mm_s.x(), kSpeedMmS, 1.0);
  EXPECT_EQ(s.trainee_view.playout_delay, milliseconds(30));
  EXPECT_EQ(s.trainee.max_delay(), milliseconds(30));
  EXPECT_NEAR(core::to_ms(s.trainee_view.one_way_delay), 20.0, 0.5);
  EXPECT_EQ(s.trainee_view.counters.lost, 0u);
  EXPECT_GT(s.trainee_view.counters.received, 1000u);
  EXPECT_EQ(s.trainee.channel().counters().samples_sent, 1501u);  // the trainee pushed every tick too
}

TEST(InlineLink, WithoutPredictionTheViewLagsByThePlayoutDelay) {
  Sites s(predictor::Method::none);
  s.run(milliseconds(1500));
  ASSERT_EQ(s.trainee_view.status, core::LinkState::up);
  // "none" holds the newest played sample, sent T_d^max = 30 ms before its slot; the view
  // bridges only the playout-to-servo phase (≤ 2 ms) with the sample's own velocity.
  const double lag_mm = moving(s.clock.now()).position_mm.x() - s.trainee_view.state.position_mm.x();
  EXPECT_NEAR(lag_mm, kSpeedMmS * 0.030, kSpeedMmS * 0.003);
}

TEST(InlineLink, TheViewCarriesTheSampleAsReceivedBeforeItsPrediction) {
  Sites s;  // first-order prediction over T_d^max = 30 ms, 20 ms one way
  s.tick();
  EXPECT_FALSE(s.trainee_view.has_received);  // nothing played out yet
  s.run(milliseconds(1500));
  ASSERT_EQ(s.trainee_view.status, core::LinkState::up);
  ASSERT_TRUE(s.trainee_view.has_received);
  // The mentor's own sample, as it was when sent (clock-sync corrected onto our clock), not
  // the prediction: the view 30 ms + the playout-to-servo phase after it.
  const core::Nanos age = s.clock.now() - s.trainee_view.received_sent_at;
  EXPECT_GE(age, milliseconds(30));
  EXPECT_LE(age, milliseconds(32));
  const MotionState then = moving(s.trainee_view.received_sent_at);
  EXPECT_LT((s.trainee_view.received.position_mm - then.position_mm).norm(), 0.05);
  EXPECT_NEAR(s.trainee_view.received.velocity_mm_s.x(), kSpeedMmS, 1e-6);
  // ... while the tracked state is predicted ahead of it by that age.
  EXPECT_NEAR(s.trainee_view.state.position_mm.x() - s.trainee_view.received.position_mm.x(),
              kSpeedMmS * core::to_seconds(age), 0.1);
  // The peer goes quiet: concealed slots still show the last sample that came, growing
  // older (not a made-up one), and once the link is down nothing is shown as received.
  const core::Nanos last_push = s.clock.now();
  s.run(milliseconds(60), /*mentor_pushes=*/false);
  ASSERT_EQ(s.trainee_view.status, core::LinkState::up);
  ASSERT_TRUE(s.trainee_view.has_received);
  EXPECT_FALSE(s.trainee_view.fresh);
  EXPECT_LE(s.trainee_view.received_sent_at, last_push);
  EXPECT_GE(s.clock.now() - s.trainee_view.received_sent_at, milliseconds(60));
  for (int i = 0; i < 500 && s.trainee_view.status == core::LinkState::up; ++i) s.tick(/*mentor_pushes=*/false);
  ASSERT_NE(s.trainee_view.status, core::LinkState::up);
  EXPECT_FALSE(s.trainee_view.has_received);
}

TEST(InlineLink, SetMethodSwitchesThePredictor) {
  Sites s;
  EXPECT_EQ(s.trainee.method(), predictor::Method::first_order);
  s.trainee.set_method(predictor::Method::kf4);
  EXPECT_EQ(s.trainee.method(), predictor::Method::kf4);
}

TEST(InlineLink, TicksAllocateNothing) {
  Sites s;
  s.run(milliseconds(1500));  // up, buffers warm
  const test::LimitMalloc window;
  s.run(milliseconds(500));
  EXPECT_EQ(window.allocations(), 0u);
  EXPECT_EQ(s.trainee_view.status, core::LinkState::up);
}

TEST(InlineLink, AQuietPeerMakesTheViewStaleThenDown) {
  Sites s;
  s.run(milliseconds(1500));
  ASSERT_EQ(s.trainee_view.status, core::LinkState::up);
  const core::Nanos quiet_from = s.clock.now();
  // The mentor stops pushing. Its newest sample plays T_d^max (30 ms) after it was sent;
  // later slots are concealed (never fresh), and M·T_s (50 ms) past that sample's own slot
  // the trainee's jitter buffer declares the link down (Case II).
  s.run(milliseconds(40), /*mentor_pushes=*/false);
  EXPECT_EQ(s.trainee_view.status, core::LinkState::up);
  EXPECT_FALSE(s.trainee_view.fresh);
  core::Nanos down_at = core::Nanos::max();
  while (s.clock.now() - quiet_from < milliseconds(500)) {
    s.tick(/*mentor_pushes=*/false);
    if (s.trainee_view.status != core::LinkState::up) {
      down_at = s.clock.now() - quiet_from;
      break;
    }
  }
  // 30 ms to the last slot + 50 ms of concealment, to within a couple of ticks.
  EXPECT_NEAR(core::to_ms(down_at), 80.0, 3.0);
  EXPECT_FALSE(s.trainee_view.fresh);
  EXPECT_GE(s.trainee_view.counters.held, 49u);
}

}  // namespace
}  // namespace telementor::link
