// The jitter buffer's cases I, II and III in simulated time (Appendix C.4).
#include "telementor/error.hpp"
#include "telementor/link/jitter_buffer.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <random>
#include <vector>

namespace telementor::link {
namespace {

using std::chrono::microseconds;
using std::chrono::milliseconds;

// Test double of the predictor: records what it is fed and extrapolates p + v·τ, so the
// tests can tell exactly which sample and horizon the buffer used.
class FirstOrderDouble final : public StatePredictor {
 public:
  void reset() noexcept override {
    ready = false;
    ++resets;
  }
  void observe(double t_s, const MotionState& s) noexcept override {
    EXPECT_TRUE(!ready || t_s > last_t) << "observe() out of order";
    last_t = t_s;
    last = s;
    ready = true;
    ++observed;
  }
  MotionState predict(double t_s) const noexcept override {
    MotionState out = last;
    out.position_mm = last.position_mm + last.velocity_mm_s * (t_s - last_t);
    return out;
  }
  bool ready = false;
  double last_t = 0;
  MotionState last;
  int observed = 0, resets = 0;
};

struct RecordingSink final : PlayoutSink {
  void on_frame(const PlayoutFrame& f) noexcept override { frames.push_back(f); }
  void on_max_delay_changed(core::Nanos old_value, core::Nanos new_value, core::Nanos) noexcept override {
    changes.emplace_back(old_value, new_value);
  }
  void on_link_down(core::Nanos now) noexcept override { downs.push_back(now); }
  std::vector<PlayoutFrame> frames;
  std::vector<std::pair<core::Nanos, core::Nanos>> changes;
  std::vector<core::Nanos> downs;
};

// Sample k sent at remote time k ms (+ remote offset), moving along x at 100 mm/s.
SampleMessage make_sample(std::uint64_t k, core::Nanos remote_offset = core::Nanos{0}) {
  SampleMessage s;
  s.sequence = k;
  s.send_time = milliseconds(static_cast<std::int64_t>(k)) + remote_offset;
  s.state.position_mm = {0.1 * static_cast<double>(k), 0, 0};
  s.state.velocity_mm_s = {100.0, 0, 0};
  return s;
}

// Drives a buffer in simulated time: each arrival is delivered at its time, and advance()
// runs every `step`.
struct Harness {
  explicit Harness(JitterBufferConfig c) : config(c), buffer(config, predictor) {}
  void arrive(std::uint64_t k, core::Nanos local_arrival, core::Nanos remote_offset = core::Nanos{0}) {
    arrivals.emplace(local_arrival, make_sample(k, remote_offset));
  }
  void run_until(core::Nanos end, core::Nanos step = microseconds(100)) {
    for (; now <= end; now += step) {
      while (!arrivals.empty() && arrivals.begin()->first <= now) {
        verdicts.push_back(buffer.on_sample(arrivals.begin()->second, arrivals.begin()->first));
        arrivals.erase(arrivals.begin());
      }
      buffer.advance(now, sink);
    }
  }
  JitterBufferConfig config;
  FirstOrderDouble predictor;
  JitterBuffer buffer;
  RecordingSink sink;
  // Frames up to sequence `last` (after the last sample, the buffer conceals M more slots
  // before declaring the link down).
  [[nodiscard]] std::vector<PlayoutFrame> frames_upto(std::uint64_t last) const {
    std::vector<PlayoutFrame> out;
    for (const PlayoutFrame& f : sink.frames) {
      if (f.sequence <= last) out.push_back(f);
    }
    return out;
  }
  std::multimap<core::Nanos, SampleMessage> arrivals;
  std::vector<JitterBuffer::Arrival> verdicts;
  core::Nanos now{0};
};

JitterBufferConfig preset(core::Nanos max_delay, int m = 20) {
  JitterBufferConfig c;
  c.mode = DelayBudgetMode::preset;
  c.preset_max_delay = max_delay;
  c.max_missing_steps = m;
  return c;
}

TEST(JitterBuffer, CaseIVariableDelayBecomesConstant) {
  Harness h(preset(milliseconds(40)));
  h.buffer.set_clock_offset_valid(true);
  h.buffer.start(core::Nanos{0});
  std::mt19937_64 rng(1);
  std::uniform_int_distribution<int> delay_us(10'000, 30'000);
  for (std::uint64_t k = 1; k <= 500; ++k) {
    h.arrive(k, milliseconds(static_cast<std::int64_t>(k)) + microseconds(delay_us(rng)));
  }
  h.run_until(milliseconds(540));  // the last sample's playout time
  const auto frames = h.frames_upto(500);
  ASSERT_EQ(frames.size(), 500U);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const PlayoutFrame& f = frames[i];
    EXPECT_EQ(f.sequence, i + 1);
    EXPECT_EQ(f.source, PlayoutFrame::Source::received);
    EXPECT_EQ(f.due_time, f.send_time + milliseconds(40));  // constant delay T_d^max
    EXPECT_GE(f.release_time, f.due_time);
    EXPECT_LT(f.release_time - f.due_time, microseconds(100));  // one simulation step
    // Predicted to send time + T_d^max: 40 ms ahead at 100 mm/s = +4 mm.
    EXPECT_NEAR(f.state.position_mm.x(), 0.1 * static_cast<double>(i + 1) + 4.0, 1e-9);
  }
  const JitterCounters& c = h.buffer.counters();
  EXPECT_EQ(c.received, 500U);
  EXPECT_EQ(c.played, 500U);
  EXPECT_EQ(c.concealed + c.late + c.lost() + c.duplicate, 0U);
  EXPECT_GT(c.reordered, 0U);  // 1 ms spacing with ±10 ms jitter reorders plenty
  EXPECT_EQ(h.predictor.observed, 500);
  EXPECT_NEAR(static_cast<double>(h.buffer.delay().mean().count()), 20e6, 1e6);
  EXPECT_LT(h.buffer.playout_error().max(), microseconds(100));
}

// A peer that was killed and restarted numbers its samples from 1 again. Once the link
// is back up they must play (a fresh sequence space), not count as duplicates of the old
// session; a peer that was only silent (a blackout) continues in the same space and its
// gap counts as lost.
TEST(JitterBuffer, RestartedPeerStartsANewSequenceSpace) {
  Harness h(preset(milliseconds(40)));
  h.buffer.set_clock_offset_valid(true);
  h.buffer.start(core::Nanos{0});
  for (std::uint64_t k = 1; k <= 2000; ++k) h.arrive(k, milliseconds(static_cast<std::int64_t>(k) + 10));
  h.run_until(milliseconds(2300));  // past the last playout and M steps: down
  ASSERT_EQ(h.sink.downs.size(), 1U);
  const std::uint64_t played_before = h.buffer.counters().played;
  // The new process: its clock runs on, its numbering starts again.
  h.buffer.start(h.now);
  for (std::uint64_t k = 1; k <= 300; ++k)
    h.arrive(k, milliseconds(3000 + static_cast<std::int64_t>(k) + 10), milliseconds(3000));
  h.run_until(milliseconds(3360));
  const JitterCounters& c = h.buffer.counters();
  EXPECT_EQ(c.sequence_restarts, 1U);
  EXPECT_EQ(c.duplicate, 0U);
  EXPECT_EQ(c.late, 0U);
  EXPECT_EQ(c.played - played_before, 300U);
  EXPECT_EQ(c.lost(), 0U);
  EXPECT_EQ(c.unique, 2300U);
}

TEST(JitterBuffer, SilentPeerContinuesItsSequenceSpace) {
  Harness h(preset(milliseconds(40)));
  h.buffer.set_clock_offset_valid(true);
  h.buffer.start(core::Nanos{0});
  for (std::uint64_t k = 1; k <= 300; ++k) h.arrive(k, milliseconds(static_cast<std::int64_t>(k) + 10));
  h.run_until(milliseconds(600));
  ASSERT_EQ(h.sink.downs.size(), 1U);
  h.buffer.start(h.now);
  for (std::uint64_t k = 701; k <= 1000; ++k) h.arrive(k, milliseconds(static_cast<std::int64_t>(k) + 10));
  h.run_until(milliseconds(1060));
  const JitterCounters& c = h.buffer.counters();
  EXPECT_EQ(c.sequence_restarts, 0U);
  EXPECT_EQ(c.duplicate, 0U);
  EXPECT_EQ(c.lost(), 400U);  // 301..700 never arrived
  EXPECT_EQ(c.unique, 600U);
}

TEST(JitterBuffer, ClockOffsetMapsRemoteTimes) {
  Harness h(preset(milliseconds(30)));
  const core::Nanos remote_ahead = std::chrono::seconds(5);  // remote clock = local + 5 s
  h.buffer.set_clock_offset(remote_ahead);
  h.buffer.set_clock_offset_valid(true);
  h.buffer.start(core::Nanos{0});
  for (std::uint64_t k = 1; k <= 50; ++k) h.arrive(k, milliseconds(static_cast<std::int64_t>(k) + 20), remote_ahead);
  h.run_until(milliseconds(100));
  ASSERT_EQ(h.frames_upto(50).size(), 50U);
  EXPECT_EQ(h.sink.frames[0].due_time, milliseconds(1 + 30));
  EXPECT_EQ(h.buffer.delay().max(), milliseconds(20));
  EXPECT_EQ(h.buffer.delay().min(), milliseconds(20));
}

TEST(JitterBuffer, CaseIIIOutOfOrderInTimeIsRestoredAndLateIsDropped) {
  Harness h(preset(milliseconds(30)));
  h.buffer.start(core::Nanos{0});
  for (std::uint64_t k = 1; k <= 100; ++k) {
    core::Nanos delay = milliseconds(10);
    if (k == 20) delay = milliseconds(25);  // overtaken by 21..34, still in time (due 50 ms)
    if (k == 40) delay = milliseconds(35);  // past its playout time (due 70 ms): late
    h.arrive(k, milliseconds(static_cast<std::int64_t>(k)) + delay);
  }
  h.arrive(60, milliseconds(60 + 12));  // a duplicate
  h.run_until(milliseconds(130));       // the last sample's playout time
  ASSERT_EQ(h.frames_upto(100).size(), 100U);
  for (std::size_t i = 0; i < 100; ++i) {
    EXPECT_EQ(h.sink.frames[i].sequence, i + 1);
    EXPECT_EQ(h.sink.frames[i].source,
              i + 1 == 40 ? PlayoutFrame::Source::concealed : PlayoutFrame::Source::received)
        << i + 1;
  }
  // The concealed slot is extrapolated from sample 39: 1 ms further along than it.
  EXPECT_NEAR(h.sink.frames[39].state.position_mm.x(), 3.9 + 0.1 + 3.0, 1e-9);
  const JitterCounters& c = h.buffer.counters();
  EXPECT_EQ(c.received, 101U);
  EXPECT_EQ(c.late, 1U);
  EXPECT_EQ(c.duplicate, 1U);
  EXPECT_EQ(c.reordered, 2U);  // 20 and 40 arrived after higher sequences
  EXPECT_EQ(c.concealed, 1U);
  EXPECT_EQ(c.lost(), 0U);     // 40 did arrive, if too late
  EXPECT_EQ(c.played, 99U);
}

TEST(JitterBuffer, FramesCarryTheSampleAsReceivedAndWhenItWasSentOnOurClock) {
  Harness h(preset(milliseconds(30)));
  const core::Nanos remote_ahead = std::chrono::seconds(5);
  h.buffer.set_clock_offset(remote_ahead);
  h.buffer.set_clock_offset_valid(true);
  h.buffer.start(core::Nanos{0});
  for (std::uint64_t k = 1; k <= 40; ++k)
    if (k != 20) h.arrive(k, milliseconds(static_cast<std::int64_t>(k) + 10), remote_ahead);  // 20 is lost
  h.run_until(milliseconds(70));
  const auto frames = h.frames_upto(40);
  ASSERT_EQ(frames.size(), 40U);
  for (const PlayoutFrame& f : frames) {
    // A concealed slot shows the last sample that did arrive (19), not a made-up one.
    const std::uint64_t k = f.source == PlayoutFrame::Source::received ? f.sequence : f.sequence - 1;
    EXPECT_EQ(f.received_sent_local, milliseconds(static_cast<std::int64_t>(k))) << f.sequence;
    EXPECT_DOUBLE_EQ(f.received_state.position_mm.x(), 0.1 * static_cast<double>(k)) << f.sequence;
    if (f.source == PlayoutFrame::Source::received) {
      EXPECT_EQ(f.received_sent_local, f.due_time - f.max_delay);
    }
  }
  EXPECT_EQ(frames[19].source, PlayoutFrame::Source::concealed);
  // The prediction moved on (to send + T_d^max); the received sample did not.
  EXPECT_NEAR(frames[10].state.position_mm.x() - frames[10].received_state.position_mm.x(), 100.0 * 0.030, 1e-9);
}

TEST(JitterBuffer, CaseIIILossGapsAreFilledByPrediction) {
  Harness h(preset(milliseconds(20)));
  h.buffer.start(core::Nanos{0});
  for (std::uint64_t k = 1; k <= 100; ++k) {
    if (k >= 30 && k < 35) continue;  // lost
    if (k == 77) continue;
    h.arrive(k, milliseconds(static_cast<std::int64_t>(k) + 5));
  }
  h.run_until(milliseconds(125));
  ASSERT_EQ(h.frames_upto(100).size(), 100U);
  int concealed = 0;
  for (std::size_t i = 0; i < 100; ++i) {
    EXPECT_EQ(h.sink.frames[i].sequence, i + 1);
    if (h.sink.frames[i].source == PlayoutFrame::Source::concealed) {
      ++concealed;
      // Concealed slots keep the nominal schedule (send k ms + 20 ms).
      EXPECT_EQ(h.sink.frames[i].due_time, milliseconds(static_cast<std::int64_t>(i + 1) + 20));
    }
  }
  EXPECT_EQ(concealed, 6);
  EXPECT_EQ(h.buffer.counters().lost(), 6U);
  EXPECT_EQ(h.buffer.counters().concealed, 6U + 5U);  // + slots 101..105 by 125 ms
  EXPECT_EQ(h.buffer.counters().late, 0U);
  EXPECT_TRUE(h.sink.downs.empty());
}

TEST(JitterBuffer, CaseIIOutageDeclaresTheLinkDownAfterMSteps) {
  const int m = 10;
  Harness h(preset(milliseconds(20), m));
  h.buffer.start(core::Nanos{0});
  for (std::uint64_t k = 1; k <= 50; ++k) h.arrive(k, milliseconds(static_cast<std::int64_t>(k) + 5));
  h.run_until(milliseconds(150));
  // Samples 1..50 played, then exactly M slots extrapolated, then down at the (M+1)-th slot.
  ASSERT_EQ(h.sink.frames.size(), 50U + m);
  for (int i = 0; i < m; ++i) EXPECT_EQ(h.sink.frames[50 + i].source, PlayoutFrame::Source::concealed);
  ASSERT_EQ(h.sink.downs.size(), 1U);
  // Newest sample sent at 50 ms, due at 70 ms; down when slot 50+M+1 falls due.
  EXPECT_GE(h.sink.downs[0], milliseconds(70) + milliseconds(m + 1));
  EXPECT_LT(h.sink.downs[0], milliseconds(70) + milliseconds(m + 1) + microseconds(100));
  EXPECT_FALSE(h.buffer.playing());
  EXPECT_EQ(h.buffer.counters().down_events, 1U);
  EXPECT_EQ(h.buffer.next_due(), core::Nanos::max());

  // Traffic returning while down is counted but not played, until playout is restarted.
  const std::size_t frames_before = h.sink.frames.size();
  h.arrive(200, milliseconds(205));
  h.run_until(milliseconds(210));
  EXPECT_EQ(h.sink.frames.size(), frames_before);
  EXPECT_EQ(h.buffer.counters().idle, 1U);
  h.buffer.start(h.now);
  for (std::uint64_t k = 250; k <= 260; ++k) h.arrive(k, milliseconds(static_cast<std::int64_t>(k) + 5));
  h.run_until(milliseconds(300));
  ASSERT_EQ(h.frames_upto(260).size(), frames_before + 11);
  EXPECT_EQ(h.sink.frames[frames_before].sequence, 250U);
  EXPECT_EQ(h.sink.frames[frames_before].source, PlayoutFrame::Source::received);
}

// A sender whose host stalled for 15 ms skipped 15 ticks, but its sequence numbers ran on:
// sample 101 was sent at 116 ms, not 101 ms. Its slot was concealed at the estimated 101 ms
// before it arrived; the samples after it must still play on their own send times, not all
// arrive "late" behind an estimate running 15 ms ahead until Case II takes the link down
// (seen on a loaded CI machine: a 14 ms stall cost ~0.2 s of link).
TEST(JitterBuffer, ASenderThatSkippedTicksIsPlayedOnItsOwnSendTimes) {
  Harness h(preset(milliseconds(27), 50));
  h.buffer.start(core::Nanos{0});
  const auto sent_ms = [](std::uint64_t k) { return static_cast<std::int64_t>(k <= 100 ? k : k + 15); };
  for (std::uint64_t k = 1; k <= 300; ++k) {
    SampleMessage s = make_sample(k);
    s.send_time = milliseconds(sent_ms(k));
    h.arrivals.emplace(milliseconds(sent_ms(k) + 20), s);
  }
  h.run_until(milliseconds(315 + 27));
  const JitterCounters& c = h.buffer.counters();
  EXPECT_TRUE(h.sink.downs.empty());
  EXPECT_EQ(c.late, 0U);
  EXPECT_EQ(c.played, 300U);
  EXPECT_EQ(c.rescheduled, 1U);
  // The gap was concealed (the slots estimated at 101..107 ms fell due before sample 101
  // arrived at 136 ms), and the time line never went back (the sequence labels do: the
  // concealed frames had taken 101.. as estimates).
  EXPECT_GT(c.concealed, 0U);
  EXPECT_LE(c.concealed, 15U);
  for (std::size_t i = 1; i < h.sink.frames.size(); ++i) {
    EXPECT_GT(h.sink.frames[i].send_time, h.sink.frames[i - 1].send_time) << i;
  }
  for (const PlayoutFrame& f : h.sink.frames) {
    if (f.source == PlayoutFrame::Source::received) {
      EXPECT_EQ(f.send_time, milliseconds(sent_ms(f.sequence))) << f.sequence;
    }
  }
}

TEST(JitterBuffer, MeasuredBudgetFollowsTheDelayWithHysteresis) {
  JitterBufferConfig c;
  c.mode = DelayBudgetMode::measured;
  c.preset_max_delay = milliseconds(40);
  c.percentile = 0.99;
  c.margin = milliseconds(2);
  c.hysteresis = milliseconds(5);
  c.window = 1000;
  c.min_samples = 200;
  c.update_interval = milliseconds(100);
  Harness h(c);
  h.buffer.set_clock_offset_valid(true);
  h.buffer.start(core::Nanos{0});
  std::mt19937_64 rng(3);
  std::uniform_int_distribution<int> first_us(20'000, 30'000), second_us(25'000, 35'000), third_us(10'000, 20'000);
  for (std::uint64_t k = 1; k <= 4500; ++k) {
    const int d = k <= 1500 ? first_us(rng) : (k <= 3000 ? second_us(rng) : third_us(rng));
    h.arrive(k, milliseconds(static_cast<std::int64_t>(k)) + microseconds(d));
  }
  h.run_until(milliseconds(1500));
  // p99 of U(20, 30) ms ≈ 29.9 ms, + 2 ms margin, rounded up to whole ms: 32 ms.
  EXPECT_EQ(h.buffer.max_delay(), milliseconds(32));
  ASSERT_FALSE(h.sink.changes.empty());
  EXPECT_EQ(h.sink.changes.front().first, milliseconds(40));
  // Slewed down one shrink_step (250 µs) per step, monotonically: no flapping on noise
  // (hysteresis); 40 -> 32 ms is 32 steps.
  EXPECT_EQ(h.sink.changes.size(), 32U);
  for (const auto& [from, to] : h.sink.changes) EXPECT_EQ(from - to, microseconds(250));
  h.run_until(milliseconds(3000));
  // Some samples of U(25, 35) are late for 32 ms until the budget grows to 35 + 2 ms.
  EXPECT_EQ(h.buffer.max_delay(), milliseconds(37));
  EXPECT_GT(h.buffer.counters().late, 0U);
  EXPECT_TRUE(h.sink.downs.empty());
  h.run_until(milliseconds(4500));
  EXPECT_EQ(h.buffer.max_delay(), milliseconds(22));  // shrank: more than the hysteresis below
  EXPECT_EQ(h.buffer.counters().max_delay_changes, h.sink.changes.size());
  // Playout order survives the budget changes, and no frame is released more than one
  // shrink step after its due time (+ the harness's 100 µs poll step).
  for (const PlayoutFrame& f : h.sink.frames) ASSERT_LE(f.release_time - f.due_time, microseconds(350));
  for (std::size_t i = 1; i < h.sink.frames.size(); ++i) {
    ASSERT_EQ(h.sink.frames[i].sequence, h.sink.frames[i - 1].sequence + 1);
    ASSERT_GE(h.sink.frames[i].release_time, h.sink.frames[i - 1].release_time);
  }
}

TEST(JitterBuffer, TrailingLossesCountOnceTheLastSequenceIsKnown) {
  Harness h(preset(milliseconds(20)));
  h.buffer.start(core::Nanos{0});
  for (std::uint64_t k = 1; k <= 10; ++k) h.arrive(k, milliseconds(static_cast<std::int64_t>(k) + 5));
  h.run_until(milliseconds(20));
  EXPECT_EQ(h.buffer.counters().lost(), 0U);
  h.buffer.note_last_sent(13);
  EXPECT_EQ(h.buffer.counters().lost(), 3U);
}

TEST(JitterBuffer, BadConfigIsRefusedWithTheField) {
  JitterBufferConfig c;
  c.capacity = 10;
  FirstOrderDouble p;
  try {
    JitterBuffer b(c, p);
    FAIL();
  } catch (const telementor::InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("capacity"), std::string::npos);
  }
  c = {};
  c.percentile = 1.5;
  EXPECT_THROW(JitterBuffer(c, p), telementor::InvalidArgument);
}

}  // namespace
}  // namespace telementor::link

namespace telementor::link {
namespace {

// The remote clock steps 1 s ahead at sample 2001; clock sync reports it 50 ms later.
Harness& run_clock_step(Harness& h) {
  h.buffer.set_clock_offset(core::Nanos{0});
  h.buffer.set_clock_offset_valid(true);
  h.buffer.start(core::Nanos{0});
  for (std::uint64_t k = 1; k <= 3000; ++k)
    h.arrive(k, milliseconds(static_cast<std::int64_t>(k) + 10), k > 2000 ? std::chrono::seconds(1) : core::Nanos{0});
  h.run_until(milliseconds(2050));
  h.buffer.set_clock_offset(std::chrono::seconds(1));
  h.run_until(milliseconds(3000));
  return h;
}

JitterBufferConfig step_config() {
  JitterBufferConfig c;
  c.mode = DelayBudgetMode::measured;
  c.preset_max_delay = milliseconds(40);
  c.window = 1000;
  c.min_samples = 200;
  c.update_interval = milliseconds(100);
  return c;
}

TEST(JitterBuffer, AClockStepRestartsPlayoutOnTheNewOffsetInsteadOfSlewingFor50s) {
  Harness h(step_config());
  run_clock_step(h);
  EXPECT_EQ(h.buffer.counters().clock_steps, 1u);
  // Frames after the step are played about T_d^max after they were sent, not 1 s later.
  std::size_t after = 0;
  for (const PlayoutFrame& f : h.sink.frames) {
    if (f.sequence <= 2100 || f.source != PlayoutFrame::Source::received) continue;
    ++after;
    EXPECT_LT(f.release_time - (f.send_time - std::chrono::seconds(1)), milliseconds(45)) << f.sequence;
  }
  EXPECT_GT(after, 800u);
  // The delays measured across the step were forgotten: the budget restarted from 40 ms.
  EXPECT_LE(h.buffer.max_delay(), milliseconds(40));
  EXPECT_TRUE(h.sink.downs.empty());
}

TEST(JitterBuffer, WithoutAStepThresholdAClockStepIsSlewedSlowly) {
  JitterBufferConfig c = step_config();
  c.offset_step_threshold = core::Nanos{0};
  Harness h(c);
  run_clock_step(h);
  EXPECT_EQ(h.buffer.counters().clock_steps, 0u);
  // At 20 ms/s the playout offset is still ~1 s behind: nothing sent after the step plays yet.
  for (const PlayoutFrame& f : h.sink.frames) EXPECT_LE(f.sequence, 2100u);
}

// After a local stall the socket's backlog is read at the resume and stamped then; its
// "delays" are the stall. Kept out of the window, T_d^max stays what the network asked for,
// and a real, sustained increase of the network delay afterwards is still followed, at
// once: no Case II while the budget waits for its next update.
TEST(JitterBuffer, ALocalStallsBacklogIsNotNetworkDelayButASustainedIncreaseStillIs) {
  JitterBufferConfig c;
  c.mode = DelayBudgetMode::measured;
  c.preset_max_delay = milliseconds(40);
  c.window = 1000;
  c.min_samples = 200;
  c.update_interval = milliseconds(250);
  for (const bool report_stall : {true, false}) {
    SCOPED_TRACE(report_stall ? "stall reported" : "stall not reported");
    Harness h(c);
    h.buffer.set_clock_offset_valid(true);
    h.buffer.start(core::Nanos{0});
    std::mt19937_64 rng(7);
    std::uniform_int_distribution<int> before_us(4'000, 6'000), after_us(30'000, 40'000);
    const auto at = [](std::uint64_t k) { return milliseconds(static_cast<std::int64_t>(k)); };
    for (std::uint64_t k = 1; k <= 3000; ++k) h.arrive(k, at(k) + microseconds(before_us(rng)));
    for (std::uint64_t k = 3001; k <= 5000; ++k) h.arrive(k, at(5000));  // waited out the stall
    for (std::uint64_t k = 5001; k <= 6500; ++k) h.arrive(k, at(k) + microseconds(before_us(rng)));
    for (std::uint64_t k = 6501; k <= 8000; ++k) h.arrive(k, at(k) + microseconds(after_us(rng)));
    h.run_until(at(3000));
    const core::Nanos before = h.buffer.max_delay();
    EXPECT_EQ(before, milliseconds(9));  // p99 of U(4, 6) ms + 3 ms margin, whole ms
    h.now = at(5000);  // stopped: nothing ran for 2 s
    if (report_stall) h.buffer.on_local_stall(h.now);
    h.run_until(at(5100));
    h.buffer.start(h.now);  // the fresh handshake
    h.run_until(at(6500));
    if (!report_stall) {
      EXPECT_GE(h.buffer.max_delay(), milliseconds(500));  // the stall taken for network delay
      continue;
    }
    EXPECT_EQ(h.buffer.counters().local_stalls, 1U);
    EXPECT_EQ(h.buffer.max_delay(), before);
    const std::size_t changes_before = h.sink.changes.size();
    h.run_until(at(8000));
    EXPECT_TRUE(h.sink.downs.empty());
    EXPECT_EQ(h.buffer.max_delay(), milliseconds(43));  // p99 of U(30, 40) + 3 ms
    // It grew within a few samples of the step, not at the next 250 ms update.
    ASSERT_GT(h.sink.changes.size(), changes_before);
    std::uint64_t late_after_step = 0;
    for (std::size_t i = 6501 - 1; i < h.verdicts.size(); ++i) late_after_step += h.verdicts[i] == JitterBuffer::Arrival::late;
    EXPECT_LE(late_after_step, 40U);
  }
}

}  // namespace
// Every unique sample ends in exactly one of played, late, idle, overrun, cleared or still
// buffered, at every instant, through reordering, duplicates, losses, bursts too far ahead,
// stops, restarts and a sender restarting its numbering (the books the fault tests balance).
void expect_books(const JitterCounters& c, const char* when) {
  EXPECT_EQ(c.received, c.unique + c.duplicate + c.too_old) << when;
  EXPECT_EQ(c.unique, c.played + (c.late - c.too_old) + c.idle + c.overrun + c.cleared + c.buffered) << when;
}

TEST(JitterBuffer, BooksBalanceAtEveryInstantUnderRandomFaults) {
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    JitterBufferConfig cfg = preset(milliseconds(30), 20);
    cfg.max_max_delay = milliseconds(40);
    cfg.capacity = 64;  // small (>= 40 ms + (M + 2)·T_s): a sample far ahead overruns it
    Harness h(cfg);
    h.buffer.set_clock_offset_valid(true);
    h.buffer.start(core::Nanos{0});
    std::mt19937_64 rng(seed);
    std::uniform_int_distribution<int> delay_us(1'000, 45'000);  // some past T_d^max: late
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::uint64_t seq = 0;
    core::Nanos send{0};
    for (int k = 0; k < 3000; ++k) {
      send += milliseconds(1);
      ++seq;
      // The sender goes quiet for 110 ms and comes back numbering from 1 (a restart), while
      // the receiver's playout is stopped and started again (it looks for a restart then).
      if (send > milliseconds(2150) && send < milliseconds(2260)) continue;
      if (send == milliseconds(2260)) seq = 1;
      if (u(rng) < 0.05) continue;  // lost
      const core::Nanos at = send + microseconds(delay_us(rng));
      SampleMessage m = make_sample(seq);
      m.send_time = send;
      h.arrivals.emplace(at, m);
      if (u(rng) < 0.03) h.arrivals.emplace(at + microseconds(300), m);  // duplicate
      if (u(rng) < 0.002) {  // far ahead of everything: overruns the 64 slots
        SampleMessage ahead = make_sample(seq + 500);
        ahead.send_time = send;
        h.arrivals.emplace(at, ahead);
      }
    }
    const core::Nanos step = microseconds(250);
    for (core::Nanos end = milliseconds(3100); h.now <= end; h.now += step) {
      while (!h.arrivals.empty() && h.arrivals.begin()->first <= h.now) {
        (void)h.buffer.on_sample(h.arrivals.begin()->second, h.arrivals.begin()->first);
        h.arrivals.erase(h.arrivals.begin());
      }
      if (h.now == milliseconds(700)) h.buffer.stop();   // samples now arrive idle
      if (h.now == milliseconds(900)) h.buffer.start(h.now);  // buffered ones are cleared later
      if (h.now == milliseconds(2170)) h.buffer.stop();  // with samples buffered: cleared
      if (h.now == milliseconds(2250)) h.buffer.start(h.now);
      h.buffer.advance(h.now, h.sink);
      expect_books(h.buffer.counters(), "during the run");
      if (::testing::Test::HasFailure()) return;
    }
    const JitterCounters& c = h.buffer.counters();
    // Each fate occurred, so the identity was exercised term by term.
    EXPECT_GT(c.played, 1000U) << seed;
    EXPECT_GT(c.late, 0U) << seed;
    EXPECT_GT(c.idle, 0U) << seed;
    EXPECT_GT(c.cleared, 0U) << seed;
    EXPECT_GT(c.duplicate, 0U) << seed;
    EXPECT_EQ(c.sequence_restarts, 1U) << seed;
  }
}

}  // namespace telementor::link
