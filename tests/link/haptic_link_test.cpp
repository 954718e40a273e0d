// HapticLink in real time: two sites on 127.0.0.1 over real UDP sockets, the servo-facing API.
#include "telementor/link/haptic_link.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>
#include <thread>
#include <vector>

#include "telementor/link/asio_udp_transport.hpp"

#include "support/allocation_counter.hpp"

namespace telementor::link {
namespace {

using std::chrono::milliseconds;

MotionState circle(double t) {
  MotionState s;
  s.position_mm = {40 * std::cos(t), 40 * std::sin(t), 0};
  s.velocity_mm_s = {-40 * std::sin(t), 40 * std::cos(t), 0};
  s.acceleration_mm_s2 = {-40 * std::cos(t), -40 * std::sin(t), 0};
  return s;
}

struct Wiring {
  AsioUdpConfig::Receive receive = AsioUdpConfig::Receive::io_thread;
  core::Nanos wake_ahead{0};
  int realtime_priority = 0;
  SendThread send_from = SendThread::channel;
};

// Two sites in real time; the servo-facing calls must never allocate, whatever the wiring.
void two_sites_track_each_other(const Wiring& w) {
  core::SteadyClock clock;
  AsioUdpConfig tu{{0x7f000001, 0}, std::nullopt};
  tu.receive = w.receive;
  AsioUdpTransport udp_trainee(tu, clock);
  AsioUdpConfig mu = tu;
  mu.peer = udp_trainee.local_endpoint();
  AsioUdpTransport udp_mentor(mu, clock);
  HapticLinkConfig mentor_cfg;
  mentor_cfg.wake_ahead = w.wake_ahead;
  mentor_cfg.realtime_priority = w.realtime_priority;
  mentor_cfg.send_from = w.send_from;
  mentor_cfg.channel.role = core::Role::mentor;
  mentor_cfg.channel.jitter.mode = DelayBudgetMode::preset;
  mentor_cfg.channel.jitter.preset_max_delay = milliseconds(5);
  mentor_cfg.predictor.method = predictor::Method::first_order;
  HapticLinkConfig trainee_cfg = mentor_cfg;
  trainee_cfg.channel.role = core::Role::trainee;
  HapticLink mentor(udp_mentor, clock, mentor_cfg, &udp_mentor.doorbell());
  HapticLink trainee(udp_trainee, clock, trainee_cfg, &udp_trainee.doorbell());
  (void)mentor.start();
  (void)trainee.start();

  // Mentor's servo thread: push at 1 kHz, and read the remote view each tick.
  std::uint64_t servo_allocations = 0;
  const core::Nanos start = clock.now();
  core::Nanos next = start;
  std::uint64_t ticks = 0;
  while (clock.now() - start < milliseconds(1500)) {
    std::this_thread::sleep_until(std::chrono::steady_clock::time_point(next));
    const core::Nanos now = clock.now();
    const double t = core::to_seconds(now - start);
    const std::uint64_t before = test::t_allocations;
    mentor.push_local(now, circle(t));
    trainee.push_local(now, circle(t + 1.0));
    const link::RemoteView mv = mentor.remote(now);
    const link::RemoteView tv = trainee.remote(now);
    mentor.after_tick();  // the servo thread's own send under SendThread::servo, else nothing
    trainee.after_tick();
    servo_allocations += test::t_allocations - before;
    (void)mv;
    (void)tv;
    next += milliseconds(1);
    ++ticks;
  }
  EXPECT_EQ(servo_allocations, 0U);  // the servo-facing calls never allocate

  // The trainee stops first (its bye goes to the mentor): its channel thread publishes no
  // more, so the snapshot read below is the one every remote() call after it sees.
  trainee.stop();
  const RemoteSnapshot snap = trainee.latest();
  ASSERT_EQ(snap.state, core::LinkState::up);
  ASSERT_TRUE(snap.have_frame);
  EXPECT_EQ(snap.max_delay, milliseconds(5));
  EXPECT_GT(snap.counters.samples.played, ticks / 2);
  // The trainee sees the mentor's circle: the newest frame carries it predicted (first
  // order) to its send time + T_d^max = 5 ms, within a fraction of a mm.
  const MotionState at_due = circle(core::to_seconds(snap.frame.send_time + snap.frame.max_delay - start));
  EXPECT_LT((snap.frame.state.position_mm - at_due.position_mm).norm(), 1.0);
  // remote(now) bridges the phase between the playout tick and the servo tick (≤ 2·T_s):
  // asked one period after the frame's slot, it is where the mentor was then.
  const core::Nanos asked = snap.frame.due_time + mentor_cfg.channel.sample_period;
  const link::RemoteView v = trainee.remote(asked);
  ASSERT_EQ(v.status, core::LinkState::up);
  EXPECT_GT(v.counters.received, ticks / 2);
  EXPECT_LT((v.state.position_mm - circle(core::to_seconds(asked - start)).position_mm).norm(), 1.0);
  // Past the bridge limit the view is held, not extrapolated further, and no longer fresh.
  const link::RemoteView late = trainee.remote(snap.frame.due_time + 10 * mentor_cfg.channel.sample_period);
  const core::Nanos limit = 2 * mentor_cfg.channel.sample_period;
  EXPECT_LT((late.state.position_mm - circle(core::to_seconds(snap.frame.due_time + limit - start)).position_mm).norm(), 1.0);
  EXPECT_FALSE(late.fresh);

  const ChannelStatus s = trainee.status();  // final: published when its thread stopped
  EXPECT_EQ(s.counters.malformed + s.counters.rejected, 0U);
  EXPECT_LT(s.one_way_delay.p50, milliseconds(2));  // loopback, same clock
  EXPECT_LT(std::abs(core::to_seconds(s.clock_offset)), 0.001);
  std::this_thread::sleep_for(milliseconds(30));  // the trainee's bye reaches the mentor
  mentor.stop();
  EXPECT_GE(mentor.status().counters.byes_received, 1U);
  EXPECT_EQ(mentor.dropped_pushes(), 0U);
}

TEST(HapticLink, TwoSitesOverLoopbackUdpComeUpAndTrackEachOther) { two_sites_track_each_other({}); }

TEST(HapticLink, SocketReadOnTheChannelThreadWithWakeAheadWorksTheSame) {
  // The low-latency wiring (see tools/bench/link_bench): no I/O thread, the channel thread
  // wakes ahead of pushes and slots and polls for them (only under SCHED_FIFO: asked for,
  // best effort; refused, the link runs the same without polling).
  two_sites_track_each_other({AsioUdpConfig::Receive::caller, std::chrono::microseconds(100), 10});
}

TEST(HapticLink, TheServoThreadSendingItselfWorksTheSame) {
  // SendThread::servo: each site's samples leave from its servo thread after the tick, the
  // channel's own datagrams through its outbox; the bye from stop(). Same figures, same books.
  two_sites_track_each_other({.send_from = SendThread::servo});
}

// The wire below a servo-sending link: what left, and when the servo thread handed it over.
class RecordingWire final : public core::DatagramTransport {
 public:
  explicit RecordingWire(const core::Clock& clock) : clock_(clock) {}
  std::error_code send(std::span<const std::byte> payload) noexcept override {
    if (sent_.size() < sent_.capacity()) sent_.push_back({clock_.now(), std::vector<std::byte>(payload.begin(), payload.end())});
    return {};
  }
  std::error_code receive(std::span<std::byte>, core::DatagramInfo&) noexcept override {
    return core::TransportErrc::would_block;
  }
  struct Sent {
    core::Nanos at{0};
    std::vector<std::byte> bytes;
  };
  std::vector<Sent> sent_ = [] { std::vector<Sent> v; v.reserve(4096); return v; }();

 private:
  const core::Clock& clock_;
};

TEST(HapticLink, TheServoOutboxStampsSyncAndHelloAsTheyLeaveNotAsTheyWaited) {
  // Under SendThread::servo the channel's sync requests wait for the servo thread's next
  // after_tick(). Stamped when made, that wait was read as network delay and moved the
  // clock offset by up to ±0.46 ms. Here the servo drains only every 20 ms: each request
  // must still carry the time it really left, between the drain's start and the send.
  core::SteadyClock clock;
  RecordingWire wire(clock);
  HapticLinkConfig cfg;
  cfg.send_from = SendThread::servo;
  HapticLink link(wire, clock, cfg);
  (void)link.start();
  std::vector<core::Nanos> drain_started;
  const core::Nanos start = clock.now();
  while (clock.now() - start < milliseconds(300)) {
    std::this_thread::sleep_for(milliseconds(20));
    drain_started.push_back(clock.now());
    link.after_tick();
  }
  link.stop();
  Decoder own({cfg.channel.session_id, cfg.channel.role});
  std::size_t requests = 0, hellos = 0;
  for (const RecordingWire::Sent& d : wire.sent_) {
    Message m;
    ASSERT_EQ(own.decode(d.bytes, m), RejectReason::accepted);
    core::Nanos stamp{0};
    if (m.kind == MessageKind::sync_request) {
      stamp = m.sync_request.t1_origin;
      ++requests;
    } else if (m.kind == MessageKind::hello) {
      stamp = m.hello.send_time;
      ++hellos;
    } else {
      continue;
    }
    // The last drain that began before this datagram left.
    core::Nanos drain{core::Nanos::min()};
    for (core::Nanos t : drain_started) if (t <= d.at) drain = t;
    EXPECT_GE(stamp, drain) << to_string(m.kind) << " stamped before the drain that sent it";
    EXPECT_LE(stamp, d.at) << to_string(m.kind);
  }
  EXPECT_GT(requests, 10U);  // one per 10 ms until synchronised
  EXPECT_GT(hellos, 0U);
  EXPECT_EQ(link.outbox_restamped(), requests + hellos);
}

TEST(HapticLink, SetMethodIsAppliedAndReported) {
  core::SteadyClock clock;
  AsioUdpTransport udp(AsioUdpConfig{{0x7f000001, 0}, std::nullopt}, clock);
  HapticLinkConfig cfg;
  HapticLink link(udp, clock, cfg, &udp.doorbell());
  (void)link.start();
  EXPECT_EQ(link.method(), predictor::Method::adaptive);
  link.set_method(predictor::Method::kf4);
  EXPECT_EQ(link.method(), predictor::Method::kf4);
  // No peer: the link handshakes forever and says so.
  std::this_thread::sleep_for(milliseconds(50));
  EXPECT_EQ(link.remote(clock.now()).status, core::LinkState::handshaking);
  EXPECT_FALSE(link.remote(clock.now()).fresh);
  EXPECT_GT(link.loops(), 0U);
  link.stop();
}

}  // namespace
}  // namespace telementor::link
