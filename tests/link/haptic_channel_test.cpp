// Two HapticChannels in simulated time over MemoryTransport + the emulator on both directions.
#include "telementor/link/haptic_channel.hpp"
#include "telementor/error.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <algorithm>
#include <map>
#include <memory>
#include <vector>

#include "telementor/core/memory_transport.hpp"
#include "telementor/netem/netem.hpp"

namespace telementor::link {
namespace {

using std::chrono::microseconds;
using std::chrono::milliseconds;
using std::chrono::seconds;

// Test double: re-stamps receive times with this site's own clock (MemoryTransport's pair
// shares one clock) and records what kind each sent datagram was, by send() index, so the
// emulator's per-packet log can be matched to samples.
class SiteTransport final : public core::DatagramTransport {
 public:
  SiteTransport(core::DatagramTransport& inner, const core::Clock& clock)
      : inner_(inner), clock_(clock), probe_(PeerExpectation{}, ValidationLimits{}) {}
  std::error_code send(std::span<const std::byte> payload) noexcept override {
    Message m;
    const RejectReason r = probe_.decode(payload, m);
    // The probe expects session 0: it reports wrong_session, but has parsed the body.
    sent_kinds.push_back(r == RejectReason::wrong_session || r == RejectReason::accepted ? m.kind : MessageKind::none);
    sent_sequences.push_back(m.kind == MessageKind::sample ? m.sample.sequence : 0);
    if (m.kind == MessageKind::sample && drop_sample && drop_sample(m.sample.sequence)) return {};  // lost on the way
    return inner_.send(payload);
  }
  std::error_code receive(std::span<std::byte> buffer, core::DatagramInfo& info) noexcept override {
    const std::error_code ec = inner_.receive(buffer, info);
    if (!ec) info.rx_time = clock_.now();
    return ec;
  }
  core::Nanos next_event_time() const noexcept override { return inner_.next_event_time(); }
  std::vector<MessageKind> sent_kinds;
  std::vector<std::uint64_t> sent_sequences;
  /// When set: samples whose sequence it returns true for are lost after sending.
  std::function<bool(std::uint64_t)> drop_sample;

 private:
  core::DatagramTransport& inner_;
  const core::Clock& clock_;
  Decoder probe_;
};

// Double of the predictor: p + v·τ (the buffer's timing is what these tests check).
class FirstOrder final : public StatePredictor {
 public:
  void reset() noexcept override { t_ = 0; }
  void observe(double t_s, const MotionState& s) noexcept override {
    t_ = t_s;
    s_ = s;
  }
  MotionState predict(double t_s) const noexcept override {
    MotionState o = s_;
    o.position_mm += s_.velocity_mm_s * (t_s - t_);
    return o;
  }

 private:
  double t_ = 0;
  MotionState s_;
};

struct Recorder final : PlayoutSink {
  void on_frame(const PlayoutFrame& f) noexcept override { frames.push_back(f); }
  void on_max_delay_changed(core::Nanos, core::Nanos v, core::Nanos) noexcept override { budgets.push_back(v); }
  void on_link_down(core::Nanos now) noexcept override { downs.push_back(now); }
  std::vector<PlayoutFrame> frames;
  std::vector<core::Nanos> budgets;
  std::vector<core::Nanos> downs;
};

// Mentor (a) on the base clock, trainee (b) on a clock `offset` ahead; netem egress each way.
struct SimPair {
  SimPair(const std::string& a_to_b, const std::string& b_to_a, core::Nanos offset, std::uint64_t seed,
          HapticChannelConfig base = {})
      : remote_clock(clock, offset),
        wires(core::MemoryTransport::make_pair(clock, 4096)),
        netem_ab(*wires.first, netem::NetemConfig::parse(a_to_b), seed, clock, 4096, 1 << 15),
        netem_ba(*wires.second, netem::NetemConfig::parse(b_to_a), seed + 1, remote_clock, 4096, 1 << 15),
        site_a(netem_ab, clock),
        site_b(netem_ba, remote_clock),
        a(site_a, pa, with_role(base, core::Role::mentor), &rec_a),
        b(site_b, pb, with_role(base, core::Role::trainee), &rec_b) {}
  static HapticChannelConfig with_role(HapticChannelConfig c, core::Role r) {
    c.role = r;
    return c;
  }
  // Runs until `end`, a sending a sample every period (when send_samples), both polling.
  void run_until(core::Nanos end, bool send_samples = true, core::Nanos step = microseconds(100)) {
    for (; clock.now() <= end; clock.advance(step)) {
      const core::Nanos now = clock.now();
      if (send_samples && now >= next_sample) {
        MotionState s;
        const double t = core::to_seconds(now);
        s.position_mm = {50 * std::sin(2 * t), 30 * std::cos(3 * t), 10 * t};
        s.velocity_mm_s = {100 * std::cos(2 * t), -90 * std::sin(3 * t), 10};
        (void)a.send_sample(now, s);
        next_sample += milliseconds(1);
      }
      a.poll(now);
      b.poll(remote_clock.now());
    }
  }
  core::SimulatedClock clock;
  core::OffsetClock remote_clock;
  std::pair<std::unique_ptr<core::MemoryTransport>, std::unique_ptr<core::MemoryTransport>> wires;
  netem::NetemTransport netem_ab, netem_ba;
  SiteTransport site_a, site_b;
  FirstOrder pa, pb;
  Recorder rec_a, rec_b;
  HapticChannel a, b;
  core::Nanos next_sample{0};
};

TEST(HapticChannel, ClockOffsetConvergesWithin2sThroughTheEmulatorBothWays) {
  for (std::uint64_t seed : {1, 2, 3, 4, 5}) {
    SimPair p("delay 20ms 5ms", "delay 20ms 5ms", seconds(5), seed);
    core::Nanos converged_at = core::Nanos::max();
    for (core::Nanos t = milliseconds(10); t <= seconds(4); t += milliseconds(10)) {
      p.run_until(t, /*send_samples=*/true);
      const core::Nanos err_a = p.a.clock_sync().offset() - seconds(5);   // a's view: remote - local = +5 s
      const core::Nanos err_b = p.b.clock_sync().offset() + seconds(5);   // b's view: -5 s
      const bool ok = p.a.clock_sync().valid() && p.b.clock_sync().valid() &&
                      std::abs(static_cast<double>(err_a.count())) < 0.5e6 &&
                      std::abs(static_cast<double>(err_b.count())) < 0.5e6;
      if (ok && converged_at == core::Nanos::max()) converged_at = t;
      if (!ok) converged_at = core::Nanos::max();
    }
    EXPECT_LE(converged_at, seconds(2)) << "seed " << seed;
    EXPECT_EQ(p.a.state(), core::LinkState::up);
    EXPECT_EQ(p.b.state(), core::LinkState::up);
    // One-way delay measured through the offset: ~20 ms mean.
    const ChannelStatus s = p.b.status(p.remote_clock.now());
    EXPECT_NEAR(core::to_seconds(s.one_way_delay.mean), 0.020, 0.001);
  }
}

TEST(HapticChannel, ImpairedLinkPlaysOutInOrderAtConstantDelayAndCountsMatchTheEmulator) {
  HapticChannelConfig cfg;
  SimPair p("delay 50ms 10ms distribution normal loss random 5% duplicate 1% reorder 5% gap 3",
            "delay 50ms 10ms distribution normal", seconds(5), 11, cfg);
  p.run_until(seconds(5));
  p.a.send_bye(p.clock.now());
  p.run_until(seconds(6), /*send_samples=*/false);  // drain: the emulator's queue empties

  ASSERT_EQ(p.a.state(), core::LinkState::up);
  ASSERT_FALSE(p.rec_b.frames.empty());
  // Playout: consecutive sequences, release times non-decreasing, constant delay.
  const auto& frames = p.rec_b.frames;
  for (std::size_t i = 1; i < frames.size(); ++i) {
    ASSERT_EQ(frames[i].sequence, frames[i - 1].sequence + 1);
    ASSERT_GE(frames[i].release_time, frames[i - 1].release_time);
    ASSERT_GT(frames[i].send_time, frames[i - 1].send_time);
  }
  const ChannelStatus s = p.b.status(p.remote_clock.now());
  // Within one simulation step, or one T_s (+ a step) while the measured budget slews down.
  EXPECT_LE(s.playout_error.max, milliseconds(1) + microseconds(200));
  EXPECT_LE(s.playout_error.p99, microseconds(100));
  EXPECT_GE(s.max_delay, milliseconds(70));  // measured: p99 of N(50, 10) = 73 ms, + margin
  EXPECT_LE(s.max_delay, milliseconds(85));
  // Two-way sync under N(50, 10) jitter: the offset (and so the measured delay) is off by
  // a few ms at most (noisy minima), not by the half path delay netem's immediate
  // `reorder` packets would cause.
  EXPECT_NEAR(core::to_seconds(s.clock_offset), -5.0, 0.004);
  EXPECT_NEAR(core::to_seconds(s.one_way_delay.p50), 0.050, 0.004);

  // Ground truth from the emulator's per-packet log, matched to what a sent.
  EXPECT_EQ(p.netem_ab.log_overflow(), 0U);
  std::map<std::uint64_t, int> copies_delivered;  // sample sequence -> copies that reached b
  std::uint64_t samples_sent = 0;
  for (std::size_t i = 0; i < p.site_a.sent_kinds.size(); ++i) {
    if (p.site_a.sent_kinds[i] == MessageKind::sample) {
      ++samples_sent;
      copies_delivered[p.site_a.sent_sequences[i]] = 0;
    }
  }
  std::uint64_t delivered_all = 0;
  for (const netem::PacketRecord& r : p.netem_ab.log()) {
    if (r.fate != netem::Fate::delivered) continue;
    ++delivered_all;
    if (p.site_a.sent_kinds[r.index] == MessageKind::sample) ++copies_delivered[p.site_a.sent_sequences[r.index]];
  }
  std::uint64_t received = 0, duplicates = 0, lost = 0, first = 0;
  for (const auto& [seq, n] : copies_delivered) {
    if (first == 0 && n > 0) first = seq;
    if (first == 0) continue;  // before b listened: sent while b was not yet up does not matter here
    received += static_cast<std::uint64_t>(n);
    duplicates += n > 1 ? static_cast<std::uint64_t>(n - 1) : 0;
    lost += n == 0 ? 1 : 0;
  }
  const ChannelCounters& c = s.counters;
  const netem::Tally& t = p.netem_ab.tally();
  EXPECT_EQ(p.a.counters().samples_sent, samples_sent);
  EXPECT_EQ(t.submitted, p.a.counters().datagrams_sent);
  // Samples stopped at 5 s and have all been resolved; control traffic may still be in flight.
  EXPECT_EQ(t.submitted + t.duplicated, t.delivered + t.dropped + p.netem_ab.queued());
  EXPECT_EQ(c.datagrams_received, delivered_all);
  EXPECT_EQ(c.datagrams_received, t.delivered);
  EXPECT_EQ(c.samples.received, received);
  EXPECT_EQ(c.samples.duplicate, duplicates);
  EXPECT_EQ(c.samples.lost(), lost);
  EXPECT_EQ(c.malformed, t.corrupted);
  EXPECT_GT(c.samples.late, 0U);       // N(50, 10) has tails beyond any budget
  EXPECT_GT(c.samples.reordered, 0U);
  EXPECT_GT(c.samples.concealed, 0U);
  EXPECT_EQ(c.samples.played + c.samples.concealed, frames.size());
  EXPECT_NEAR(static_cast<double>(lost) / static_cast<double>(samples_sent), 0.05, 0.01);
  // RFC 3550 jitter by hand from the emulator's log: first copies of samples in arrival
  // order, transit = forward time - submit time (b receives in the step a forwards).
  std::vector<std::pair<core::Nanos, core::Nanos>> arrivals;  // (forward, submit)
  std::map<std::uint64_t, bool> first_copy_seen;
  std::vector<const netem::PacketRecord*> delivered_records;
  for (const netem::PacketRecord& r : p.netem_ab.log()) {
    if (r.fate == netem::Fate::delivered && p.site_a.sent_kinds[r.index] == MessageKind::sample) {
      delivered_records.push_back(&r);
    }
  }
  std::stable_sort(delivered_records.begin(), delivered_records.end(),
                   [](const auto* x, const auto* y) {  // the emulator forwards by release time
                     return std::pair(x->forward_time, x->release_time) < std::pair(y->forward_time, y->release_time);
                   });
  double jitter_ns = 0;
  bool have_previous = false;
  std::int64_t previous_transit = 0;
  for (const netem::PacketRecord* r : delivered_records) {
    const std::uint64_t seq = p.site_a.sent_sequences[r->index];
    if (first_copy_seen[seq]) continue;
    first_copy_seen[seq] = true;
    const std::int64_t transit = (r->forward_time - r->submit_time).count();
    if (have_previous) jitter_ns += (std::abs(static_cast<double>(transit - previous_transit)) - jitter_ns) / 16.0;
    previous_transit = transit;
    have_previous = true;
  }
  EXPECT_NEAR(static_cast<double>(s.jitter.count()), jitter_ns, 1000.0);
  EXPECT_GE(c.byes_received, 1U);  // sent three times, any may be lost
}

TEST(HapticChannel, OutageTakesTheLinkDownAndAFreshHandshakeBringsItBack) {
  HapticChannelConfig cfg;
  cfg.jitter.mode = DelayBudgetMode::preset;
  cfg.jitter.preset_max_delay = milliseconds(30);
  cfg.jitter.max_missing_steps = 20;
  SimPair p("delay 10ms", "delay 10ms", core::Nanos{0}, 5, cfg);
  p.run_until(seconds(1));
  ASSERT_EQ(p.b.state(), core::LinkState::up);
  // a stops sending samples (its control traffic continues): b must go down after M steps.
  const core::Nanos silence_from = p.clock.now();
  p.run_until(seconds(1) + milliseconds(200), /*send_samples=*/false);
  ASSERT_EQ(p.rec_b.downs.size(), 1U);
  // Down when the slot M+1 periods after the newest sample's own playout time falls due:
  // send + T_d^max + (M + 1)·T_s, whatever the network delay.
  EXPECT_GE(p.rec_b.downs[0] - silence_from, milliseconds(30 + 20));
  EXPECT_LE(p.rec_b.downs[0] - silence_from, milliseconds(30 + 20 + 2));
  // While down, b's hellos are answered by a, so it handshakes and comes back up at once,
  // but nothing is played until samples flow again.
  const std::size_t frames_before = p.rec_b.frames.size();
  p.run_until(seconds(2), /*send_samples=*/true);
  EXPECT_EQ(p.b.state(), core::LinkState::up);
  EXPECT_GT(p.rec_b.frames.size(), frames_before + 500);
  const ChannelStatus s = p.b.status(p.remote_clock.now());
  EXPECT_GE(s.counters.state_changes, 3U);  // up, down, handshaking, up
  EXPECT_GT(s.counters.time_down, core::Nanos{0});
  EXPECT_EQ(s.counters.samples.down_events, 1U);
}

TEST(HapticChannel, GarbageAndForeignSessionsAreCountedNeverPlayed) {
  SimPair p("delay 5ms", "delay 5ms", core::Nanos{0}, 3);
  p.run_until(milliseconds(500));
  // Inject straight into b's inbound wire: garbage, and a sample from another session.
  const std::array<std::byte, 4> junk{std::byte{1}, std::byte{2}, std::byte{3}, std::byte{4}};
  ASSERT_FALSE(p.wires.first->send(junk));
  Encoder enc;
  Message m;
  m.session_id = 999;
  m.sender = core::Role::mentor;
  m.kind = MessageKind::sample;
  m.sample.sequence = 1'000'000;
  std::array<std::byte, kMaxWireBytes> buf{};
  ASSERT_FALSE(p.wires.first->send(std::span(buf).first(enc.encode(m, buf))));
  const std::uint64_t received_before = p.b.counters().samples.received;
  p.b.poll(p.remote_clock.now());
  const ChannelCounters& c = p.b.counters();
  EXPECT_EQ(c.malformed, 1U);
  EXPECT_EQ(c.rejected, 1U);
  EXPECT_EQ(c.reject_reasons[RejectReason::wrong_session], 1U);
  EXPECT_EQ(c.samples.received, received_before);
}

// Both sites send samples; b's process is stopped (no poll, no send) for `stall`, as under
// SIGSTOP: what reached its socket meanwhile is read at the resume, stamped then.
struct StallRun {
  core::Nanos pre_a{0}, pre_b{0};           // T_d^max just before the stall
  core::Nanos resume{0};
  std::vector<core::Nanos> max_b_after, max_a_after;  // every 10 ms after the resume, for 2 s
  core::Nanos b_up_again{core::Nanos::max()};
};

StallRun run_with_stall(SimPair& p, core::Nanos stall) {
  StallRun r;
  core::Nanos next_b{0};
  const auto drive = [&](core::Nanos end, bool b_runs) {
    for (; p.clock.now() <= end; p.clock.advance(microseconds(100))) {
      const core::Nanos now = p.clock.now();
      MotionState s;
      s.position_mm = {10 * std::sin(core::to_seconds(now)), 0, 0};
      if (now >= p.next_sample) {
        (void)p.a.send_sample(now, s);
        p.next_sample += milliseconds(1);
      }
      p.a.poll(now);
      if (!b_runs) {
        next_b = now;  // a stopped servo does not catch up its missed ticks
        continue;
      }
      if (now >= next_b) {
        (void)p.b.send_sample(p.remote_clock.now(), s);
        next_b += milliseconds(1);
      }
      p.b.poll(p.remote_clock.now());
      if (r.resume > core::Nanos{0} && r.b_up_again == core::Nanos::max() && p.b.state() == core::LinkState::up) {
        r.b_up_again = now;
      }
    }
  };
  drive(seconds(4), true);
  r.pre_a = p.a.jitter_buffer().max_delay();
  r.pre_b = p.b.jitter_buffer().max_delay();
  drive(seconds(4) + stall, false);
  r.resume = p.clock.now();
  for (int i = 1; i <= 200; ++i) {
    drive(r.resume + milliseconds(10 * i), true);
    r.max_a_after.push_back(p.a.jitter_buffer().max_delay());
    r.max_b_after.push_back(p.b.jitter_buffer().max_delay());
  }
  return r;
}

TEST(HapticChannel, ALocalStallTakesTheLinkDownAndTheBudgetStaysWhereTheNetworkPutIt) {
  for (const core::Nanos stall : {core::Nanos{milliseconds(200)}, core::Nanos{seconds(2)}, core::Nanos{seconds(5)}}) {
    for (std::uint64_t seed : {11, 12}) {
      SCOPED_TRACE("stall " + std::to_string(core::to_seconds(stall)) + " s, seed " + std::to_string(seed));
      SimPair p("delay 5ms 1ms", "delay 5ms 1ms", milliseconds(700), seed);
      const StallRun r = run_with_stall(p, stall);
      ASSERT_EQ(p.b.counters().local_stalls, 1U);
      EXPECT_GE(p.b.counters().longest_stall, stall - milliseconds(5));
      // b declares its own link down at the resume, before it plays anything stale...
      ASSERT_FALSE(p.rec_b.downs.empty());
      const core::Nanos b_down = p.rec_b.downs.back() - (p.remote_clock.now() - p.clock.now());
      EXPECT_LE(b_down - r.resume, milliseconds(1));
      EXPECT_GE(p.b.counters().samples.local_stalls, 1U);
      // ...and plays nothing from the resume until a fresh handshake brought it back up.
      ASSERT_LT(r.b_up_again, r.resume + seconds(1));
      for (const PlayoutFrame& f : p.rec_b.frames) {
        const core::Nanos at = f.release_time - (p.remote_clock.now() - p.clock.now());
        EXPECT_FALSE(at >= r.resume && at < r.b_up_again) << "frame " << f.sequence;
      }
      // a saw b silent (Case II) during the stall.
      ASSERT_FALSE(p.rec_a.downs.empty());
      EXPECT_GT(p.rec_a.downs.front(), seconds(4));
      EXPECT_LT(p.rec_a.downs.front(), seconds(4) + milliseconds(100));
      // T_d^max: within 10 % of its pre-stall value at every instant of the 2 s after the
      // resume, on both sites (the stall's backlog was not taken for network delay).
      for (std::size_t i = 0; i < r.max_b_after.size(); ++i) {
        EXPECT_LE(std::abs(static_cast<double>((r.max_b_after[i] - r.pre_b).count())), 0.1 * static_cast<double>(r.pre_b.count()))
            << "b at +" << 10 * (i + 1) << " ms: " << r.max_b_after[i].count() << " ns, before " << r.pre_b.count();
        EXPECT_LE(std::abs(static_cast<double>((r.max_a_after[i] - r.pre_a).count())), 0.1 * static_cast<double>(r.pre_a.count()))
            << "a at +" << 10 * (i + 1) << " ms";
      }
      EXPECT_EQ(p.b.state(), core::LinkState::up);
      EXPECT_EQ(p.a.state(), core::LinkState::up);
      EXPECT_EQ(p.a.counters().local_stalls, 0U);
    }
  }
}

TEST(HapticChannel, PollingOnTimeIsNeverAStall) {
  SimPair p("delay 20ms 5ms loss 2%", "delay 20ms 5ms", seconds(1), 21);
  p.run_until(seconds(3));
  EXPECT_EQ(p.a.counters().local_stalls, 0U);
  EXPECT_EQ(p.b.counters().local_stalls, 0U);
  // Polled only when due (next_event_time), as a sleeping thread is: still no stall.
  const core::Nanos ahead = p.remote_clock.now() - p.clock.now();
  while (p.clock.now() < seconds(6)) {
    const core::Nanos now = p.clock.now();
    if (now >= p.next_sample) {
      (void)p.a.send_sample(now, MotionState{});
      p.next_sample += milliseconds(1);
    }
    p.a.poll(now);
    p.b.poll(p.remote_clock.now());
    const core::Nanos next = std::min({p.a.next_event_time(), p.b.next_event_time() - ahead, p.next_sample});
    p.clock.set(std::clamp(next, now + microseconds(10), now + milliseconds(1)));
  }
  EXPECT_EQ(p.a.counters().local_stalls, 0U);
  EXPECT_EQ(p.b.counters().local_stalls, 0U);
}

}  // namespace
}  // namespace telementor::link

namespace telementor::link {
namespace {

// Both sites send samples every ms; `until` in simulated time.
void drive_both(SimPair& p, core::Nanos until) {
  for (; p.clock.now() <= until; p.clock.advance(microseconds(100))) {
    const core::Nanos now = p.clock.now();
    if (now >= p.next_sample) {
      MotionState s;
      s.position_mm = {10 * std::sin(core::to_seconds(now)), 0, 0};
      (void)p.a.send_sample(now, s);
      (void)p.b.send_sample(p.remote_clock.now(), s);
      p.next_sample += milliseconds(1);
    }
    p.a.poll(now);
    p.b.poll(p.remote_clock.now());
  }
}

TEST(HapticChannel, AStarvingPlayoutSaysSoInItsSamplesAndStopsSayingSoOnceFed) {
  SimPair p("delay 5ms", "delay 5ms", core::Nanos{0}, 11);
  drive_both(p, seconds(2));
  ASSERT_EQ(p.a.state(), core::LinkState::up);
  ASSERT_EQ(p.b.state(), core::LinkState::up);
  EXPECT_FALSE(p.b.starving());
  EXPECT_FALSE(p.a.peer_starving());
  EXPECT_EQ(p.b.counters().starving_samples_sent, 0U);

  // Three in four of a's samples lost on the way to b (b's link stays up: no 50-slot hole):
  // b's playout conceals three frames in four, b says so, a hears it.
  p.site_a.drop_sample = [](std::uint64_t seq) { return seq % 4 != 0; };
  drive_both(p, seconds(2) + milliseconds(100));
  EXPECT_EQ(p.b.state(), core::LinkState::up);
  EXPECT_TRUE(p.b.starving());
  EXPECT_NEAR(p.b.starved_permille(), 750, 20);
  EXPECT_TRUE(p.a.peer_starving());
  EXPECT_NEAR(p.a.peer_starved_permille(), 750, 20);
  EXPECT_EQ(p.a.status(p.clock.now()).peer_starving, true);
  // From the first lost sample's slot (~9 ms, T_d^max), 32 of 64 frames starved take ~43
  // frames, then the flag travels one 5 ms delay: flagged from ~57 ms of the 100.
  const std::uint64_t flagged = p.a.counters().peer_starving_samples;
  EXPECT_GE(flagged, 30U);
  EXPECT_LE(flagged, 55U);

  // Fed again: within a window's worth of good frames (here ~22) it stops saying so.
  p.site_a.drop_sample = nullptr;
  drive_both(p, seconds(2) + milliseconds(200));
  EXPECT_FALSE(p.b.starving());
  EXPECT_FALSE(p.a.peer_starving());
  EXPECT_EQ(p.b.starved_permille(), 0U);

  // Everything from a lost: b's link goes down (Case II) while a's stays up, and b's
  // samples say it starves outright; its hellos and clock sync still get through, so it
  // comes up again, but with nothing to play it still starves until samples flow.
  p.site_a.drop_sample = [](std::uint64_t) { return true; };
  bool b_went_down = false;
  for (int i = 1; i <= 40; ++i) {
    drive_both(p, seconds(2) + milliseconds(200 + 10 * i));
    if (p.b.state() != core::LinkState::up) b_went_down = true;
    if (!b_went_down) continue;
    // From the down on, whether handshaking again or up with nothing to play: starving.
    EXPECT_TRUE(p.b.starving()) << i;
    EXPECT_EQ(p.b.starved_permille(), 1000U) << i;
    if (i > 10) {
      EXPECT_TRUE(p.a.peer_starving()) << i;  // the flag's way back: b's next samples
    }
  }
  EXPECT_TRUE(b_went_down);
  EXPECT_EQ(p.a.state(), core::LinkState::up);
  p.site_a.drop_sample = nullptr;
  drive_both(p, seconds(5));
  EXPECT_EQ(p.b.state(), core::LinkState::up);
  EXPECT_FALSE(p.b.starving());
  EXPECT_FALSE(p.a.peer_starving());
}

TEST(HapticChannel, RandomLossOfAFewPercentIsNotStarvation) {
  // 5 % random loss each way for 20 s: 64-frame windows with 16 losses do not happen.
  SimPair p("delay 5ms loss 5%", "delay 5ms loss 5%", core::Nanos{0}, 12);
  drive_both(p, seconds(20));
  ASSERT_EQ(p.b.state(), core::LinkState::up);
  EXPECT_GT(p.b.counters().samples.concealed, 500U);  // the loss is real
  EXPECT_EQ(p.b.counters().starving_samples_sent, 0U);
  EXPECT_EQ(p.a.counters().starving_samples_sent, 0U);
  EXPECT_EQ(p.a.counters().peer_starving_samples, 0U);
}

TEST(HapticChannel, StarvingShareIsValidated) {
  HapticChannelConfig c;
  c.starving_share = 0.0;
  EXPECT_THROW(c.validate(), InvalidArgument);
  c.starving_share = 1.5;
  EXPECT_THROW(c.validate(), InvalidArgument);
  c.starving_share = 1.0;
  EXPECT_NO_THROW(c.validate());
}

}  // namespace
}  // namespace telementor::link
