// Clock-sync estimator: four-timestamp exchanges in simulated time over jittery paths.
// (The end-to-end version through the emulator on both directions is in
// haptic_channel_test.cpp; this one isolates the estimator and its filters.)
#include "telementor/error.hpp"
#include "telementor/link/clock_sync.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <map>
#include <random>
#include <string>

namespace telementor::link {
namespace {

using std::chrono::microseconds;
using std::chrono::milliseconds;
using std::chrono::seconds;

struct Path {
  core::Nanos base, jitter;  // uniform in [base - jitter, base + jitter], as tc-netem "delay base jitter"
};

// Runs exchanges for `duration` and returns the time after which |offset error| stayed
// below `tolerance` (Nanos::max() if it never did).
core::Nanos converge_time(const ClockSyncConfig& config, Path forward, Path backward, core::Nanos true_offset, core::Nanos tolerance,
                    std::uint64_t seed, core::Nanos duration, core::Nanos* final_error = nullptr) {
  ClockSync sync(config);
  std::mt19937_64 rng(seed);
  const auto draw = [&](Path p) {
    std::uniform_int_distribution<std::int64_t> d((p.base - p.jitter).count(), (p.base + p.jitter).count());
    return core::Nanos{d(rng)};
  };
  std::multimap<core::Nanos, SyncReplyMessage> in_flight;  // arrival time at the requester -> reply
  core::Nanos converged = core::Nanos::max();
  for (core::Nanos now{0}; now <= duration; now += microseconds(500)) {
    while (!in_flight.empty() && in_flight.begin()->first <= now) {
      sync.on_reply(in_flight.begin()->second, in_flight.begin()->first);
      in_flight.erase(in_flight.begin());
    }
    if (auto request = sync.poll(now)) {
      const core::Nanos arrive_remote_local = now + draw(forward);  // on the local time line
      const core::Nanos t2 = arrive_remote_local + true_offset;    // the responder's clock
      const core::Nanos t3 = t2 + microseconds(50);
      in_flight.emplace(arrive_remote_local + microseconds(50) + draw(backward), ClockSync::make_reply(*request, t2, t3));
    }
    const core::Nanos error = sync.offset() - true_offset;
    const bool ok = sync.valid() && (error < tolerance && error > -tolerance);
    if (ok && converged == core::Nanos::max()) converged = now;
    if (!ok) converged = core::Nanos::max();
    if (final_error) *final_error = error;
  }
  return converged;
}

TEST(ClockSync, ConvergesWithin2sTo05msWith5sOffsetAnd20pm5msDelay) {
  // Many seeds: the requirement must hold for the filter, not for a lucky draw.
  for (std::uint64_t seed = 1; seed <= 100; ++seed) {
    const core::Nanos t = converge_time(ClockSyncConfig{}, {milliseconds(20), milliseconds(5)},
                                  {milliseconds(20), milliseconds(5)}, seconds(5), microseconds(500), seed, seconds(6));
    EXPECT_LE(t, seconds(2)) << "seed " << seed;
  }
}

TEST(ClockSync, NtpMinRttFilterAlsoConvergesGivenEnoughSamples) {
  ClockSyncConfig c;
  c.filter = OffsetFilter::min_rtt;
  c.window = 256;
  int converged = 0;
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    core::Nanos err{0};
    converge_time(c, {milliseconds(20), milliseconds(5)}, {milliseconds(20), milliseconds(5)}, seconds(5),
                  microseconds(500), seed, seconds(6), &err);
    if (std::abs(static_cast<double>(err.count())) < 1e6) ++converged;  // within 1 ms after 6 s
  }
  EXPECT_GE(converged, 18);
}

TEST(ClockSync, NegativeOffsetAndAsymmetricJitter) {
  // Same fixed 20 ms floor both ways, very different jitter on top.
  const core::Nanos t = converge_time(ClockSyncConfig{}, {milliseconds(30), milliseconds(10)},
                                {milliseconds(22), milliseconds(2)}, -seconds(3) - microseconds(123), microseconds(500),
                                7, seconds(6));
  EXPECT_LE(t, seconds(3));
}

TEST(ClockSync, RttAndOffsetOfOneExchange) {
  ClockSync sync;
  auto req = sync.poll(milliseconds(100));
  ASSERT_TRUE(req);
  EXPECT_EQ(req->t1_origin, milliseconds(100));
  EXPECT_FALSE(sync.poll(milliseconds(101)));  // not due yet
  // Remote = local + 1 s; forward 10 ms, hold 1 ms, backward 20 ms.
  const SyncReplyMessage reply = ClockSync::make_reply(*req, milliseconds(1110), milliseconds(1111));
  ASSERT_TRUE(sync.on_reply(reply, milliseconds(131)));
  EXPECT_TRUE(sync.valid());
  EXPECT_EQ(sync.rtt(), milliseconds(30));
  EXPECT_EQ(sync.last_sample().offset(), milliseconds(995));  // (10 - 20) / 2 off: asymmetry
  EXPECT_EQ(sync.offset(), milliseconds(995));
  EXPECT_EQ(sync.to_local(milliseconds(2000)), milliseconds(1005));
  // A duplicated or forged reply is refused.
  EXPECT_FALSE(sync.on_reply(reply, milliseconds(132)));
  SyncReplyMessage forged = reply;
  forged.exchange_id = 999;
  EXPECT_FALSE(sync.on_reply(forged, milliseconds(132)));
  EXPECT_EQ(sync.rejected(), 2U);
  sync.reset();
  EXPECT_FALSE(sync.valid());
  EXPECT_TRUE(sync.poll(milliseconds(133)));  // a reset asks again at once
}

// tc-netem's `reorder` sends a datagram with no delay at all. In a full window the outlier
// fence drops it; with the handful of samples a link has just after coming up or after a
// reset, one such exchange made a channel on one host report a 24 ms offset for a true 0.
TEST(ClockSync, AFewSamplesAreNotPulledByOneUndelayedDatagram) {
  ClockSync sync;
  const core::Nanos true_offset = seconds(2);
  // (forward, backward) delays in ms; the second exchange's request was not delayed.
  const std::array<std::pair<int, int>, 5> delays{{{48, 52}, {0, 47}, {51, 49}, {53, 50}, {46, 51}}};
  core::Nanos now = milliseconds(10);
  for (std::size_t i = 0; i < delays.size(); ++i) {
    const auto request = sync.poll(now);
    ASSERT_TRUE(request) << i;
    const core::Nanos t2 = now + milliseconds(delays[i].first) + true_offset;
    const core::Nanos arrival = now + milliseconds(delays[i].first + delays[i].second);
    ASSERT_TRUE(sync.on_reply(ClockSync::make_reply(*request, t2, t2), arrival)) << i;
    // The samples' own offsets are -2, -23.5, +1, +1.5, -2.5 ms: the median is what one
    // outlier cannot move; the per-direction minima would give -23.5.
    if (i >= 2) {
      EXPECT_LT(std::abs(core::to_ms(sync.offset() - true_offset)), 2.6) << "after " << i + 1 << " samples";
    }
    now = arrival + milliseconds(10);
  }
  EXPECT_EQ(sync.offset() - true_offset, -milliseconds(2));
}

// Long links: every reply must still find its request. A ring that forgets requests older
// than 64 fast-cadence periods (640 ms) never synchronised a 400 ms one-way link.
TEST(ClockSync, SynchronisesLongLinksUpTo900msOneWay) {
  for (int one_way_ms : {150, 320, 400, 500, 700, 900}) {
    for (std::uint64_t seed = 1; seed <= 5; ++seed) {
      core::Nanos error{0};
      const core::Nanos t = converge_time(ClockSyncConfig{}, {milliseconds(one_way_ms), milliseconds(5)},
                                          {milliseconds(one_way_ms), milliseconds(5)}, seconds(-3), milliseconds(1),
                                          seed, seconds(8), &error);
      EXPECT_LE(t, seconds(4)) << one_way_ms << " ms one way, seed " << seed;
      EXPECT_LT(std::abs(core::to_ms(error)), 1.0) << one_way_ms << " ms one way, seed " << seed;
    }
  }
}

TEST(ClockSync, ARequestRestampedAtTransmitMatchesWithinTheTolerance) {
  // A sending thread below (HapticLink's servo outbox) re-stamps t1 when the request really
  // leaves: its reply echoes a later t1 than poll() kept.
  ClockSyncConfig c;
  c.transmit_restamp_tolerance = milliseconds(5);
  ClockSync sync(c);
  auto req = sync.poll(milliseconds(100));
  ASSERT_TRUE(req);
  SyncRequestMessage left = *req;
  left.t1_origin = milliseconds(103);  // waited 3 ms before it left
  // Same clocks, 10 ms each way, answered at once.
  ASSERT_TRUE(sync.on_reply(ClockSync::make_reply(left, milliseconds(113), milliseconds(113)), milliseconds(123)));
  EXPECT_EQ(sync.rtt(), milliseconds(20));        // the wait is not network
  EXPECT_EQ(sync.offset(), core::Nanos{0});
  // Beyond the tolerance, or earlier than the stamp kept: not ours.
  for (core::Nanos echoed : {milliseconds(206), milliseconds(199)}) {
    auto r = sync.poll(milliseconds(200));
    ASSERT_TRUE(r);
    r->t1_origin = echoed;
    EXPECT_FALSE(sync.on_reply(ClockSync::make_reply(*r, echoed + milliseconds(10), echoed + milliseconds(10)),
                               echoed + milliseconds(20)));
    sync.reset();
  }
  EXPECT_EQ(sync.rejected(), 2U);
  // Without a tolerance t1 must echo exactly (the default).
  ClockSync exact;
  auto r = exact.poll(milliseconds(100));
  ASSERT_TRUE(r);
  r->t1_origin += milliseconds(1);
  EXPECT_FALSE(exact.on_reply(ClockSync::make_reply(*r, milliseconds(111), milliseconds(111)), milliseconds(121)));
  ClockSyncConfig bad;
  bad.transmit_restamp_tolerance = -milliseconds(1);
  EXPECT_THROW(ClockSync{bad}, telementor::InvalidArgument);
}

TEST(ClockSync, BadConfigIsRefused) {
  ClockSyncConfig c;
  c.window = 0;
  EXPECT_THROW(ClockSync{c}, telementor::InvalidArgument);
  ClockSyncConfig too_long;  // 10 s at one request per 10 ms: 1001 exchanges in flight
  too_long.max_rtt = seconds(10);
  try {
    ClockSync{too_long};
    ADD_FAILURE() << "a max_rtt the ring cannot cover was accepted";
  } catch (const telementor::InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("clock_sync.max_rtt"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace telementor::link
