// NetemTransport behaviour: the decorator contract, end-to-end through MemoryTransport,
// trace replay, determinism, overflow, the accounting identity and the threading rule.

#include <gtest/gtest.h>

#include <array>
#include <filesystem>
#include <fstream>
#include <map>
#include <thread>

#include "netem_test_util.hpp"
#include "telementor/error.hpp"
#include "telementor/core/memory_transport.hpp"

namespace tn = telementor::netem;
using namespace std::chrono_literals;
using netem_test::drive;
using netem_test::Sink;
using telementor::core::Nanos;

namespace {

std::uint64_t drain(telementor::core::DatagramTransport& rx, std::vector<std::array<std::byte, 64>>* got = nullptr) {
  std::array<std::byte, 64> buf{};
  telementor::core::DatagramInfo info;
  std::uint64_t n = 0;
  while (!rx.receive(buf, info)) {
    ++n;
    if (got) got->push_back(buf);
  }
  return n;
}

bool same_record(const tn::PacketRecord& a, const tn::PacketRecord& b) {
  return a.index == b.index && a.copy == b.copy && a.fate == b.fate && a.duplicated == b.duplicated &&
         a.reorder_gap == b.reorder_gap && a.reordered == b.reordered && a.corrupted == b.corrupted &&
         a.corrupt_bit == b.corrupt_bit && a.corrupt_byte == b.corrupt_byte && a.size == b.size &&
         a.submit_time == b.submit_time && a.sampled_delay == b.sampled_delay && a.release_time == b.release_time &&
         a.forward_time == b.forward_time;
}

// Recounts the tally from the per-copy log.
void expect_tally_matches_log(const tn::NetemTransport& n) {
  tn::Tally c;
  for (const auto& r : n.log()) {
    if (r.copy == 0) ++c.submitted;
    if (r.duplicated) ++c.duplicated;
    if (r.corrupted) ++c.corrupted;
    if (r.reordered) ++c.reordered;
    if (r.fate == tn::Fate::delivered) ++c.delivered;
    if (r.fate == tn::Fate::overflow) ++c.overflow;
    if (r.fate == tn::Fate::inner_failed) ++c.inner_failed;
    if (tn::is_model_loss(r.fate) || r.fate == tn::Fate::overflow || r.fate == tn::Fate::inner_failed) ++c.dropped;
  }
  const auto& t = n.tally();
  EXPECT_EQ(c.submitted, t.submitted);
  EXPECT_EQ(c.duplicated, t.duplicated);
  EXPECT_EQ(c.corrupted, t.corrupted);
  EXPECT_EQ(c.reordered, t.reordered);
  EXPECT_EQ(c.delivered, t.delivered);
  EXPECT_EQ(c.overflow, t.overflow);
  EXPECT_EQ(c.inner_failed, t.inner_failed);
  EXPECT_EQ(c.dropped, t.dropped);
}

void expect_identity(const tn::NetemTransport& n) {
  const auto& t = n.tally();
  EXPECT_EQ(t.submitted + t.duplicated, t.delivered + t.dropped + n.queued());
}

constexpr const char* kBusyProfile =
    "limit 40 delay 30ms 10ms 20% distribution paretonormal loss gemodel 3% 30% 80% 1% duplicate 5% 10% "
    "corrupt 3% reorder 10% gap 3 rate 2mbit 8";

}  // namespace

TEST(NetemTransport, DelaysAndDropsEndToEnd) {
  telementor::core::SimulatedClock clock;
  auto [a, b] = telementor::core::MemoryTransport::make_pair(clock, 4096);
  tn::NetemTransport netem(*a, tn::NetemConfig::parse("delay 10ms loss 10%"), 42, clock, 1024, 2000);
  std::array<std::byte, 64> buf{};
  std::uint64_t received = 0;
  for (int i = 0; i < 1000; ++i) {
    buf[0] = static_cast<std::byte>(i);
    ASSERT_FALSE(netem.send(buf));
    clock.advance(1ms);
    netem.poll();
    received += drain(*b);
  }
  clock.advance(20ms);
  netem.poll();
  received += drain(*b);
  const auto& t = netem.tally();
  EXPECT_EQ(t.submitted, 1000u);
  EXPECT_EQ(t.delivered, received);
  EXPECT_EQ(t.submitted, t.delivered + t.dropped);
  EXPECT_NEAR(static_cast<double>(t.dropped) / 1000.0, 0.10, 0.03);
  for (const auto& r : netem.log()) {
    if (r.fate == tn::Fate::delivered) {
      EXPECT_EQ(r.release_time - r.submit_time, Nanos{10ms});
      if (r.index < 990) {
        EXPECT_EQ(r.forward_time, r.release_time);  // polled every 1 ms, delay a multiple of it
      } else {
        EXPECT_GE(r.forward_time, r.release_time);  // the tail waited for the final 20 ms step
      }
    }
  }
}

TEST(NetemTransport, EmptyProfilePassesThroughAtOnce) {
  telementor::core::SimulatedClock clock;
  auto [a, b] = telementor::core::MemoryTransport::make_pair(clock);
  tn::NetemTransport netem(*a, tn::NetemConfig{}, 1, clock);
  std::array<std::byte, 10> buf{};
  ASSERT_FALSE(netem.send(buf));
  EXPECT_EQ(netem.queued(), 0u);
  EXPECT_EQ(drain(*b), 1u);
  EXPECT_EQ(netem.next_event_time(), Nanos::max());
}

TEST(NetemTransport, NextEventTimeIsTheEarliestRelease) {
  telementor::core::SimulatedClock clock;
  Sink sink(clock, 10);
  tn::NetemTransport netem(sink, tn::NetemConfig::parse("delay 10ms"), 1, clock);
  std::array<std::byte, 8> buf{};
  ASSERT_FALSE(netem.send(buf));
  clock.advance(3ms);
  ASSERT_FALSE(netem.send(buf));
  EXPECT_EQ(netem.next_event_time(), Nanos{10ms});
  clock.set(Nanos{10ms});
  netem.poll();
  EXPECT_EQ(netem.next_event_time(), Nanos{13ms});
  EXPECT_EQ(sink.arrivals.size(), 1u);
  clock.set(Nanos{13ms});
  netem.poll();
  EXPECT_EQ(netem.next_event_time(), Nanos::max());
}

TEST(NetemTransport, CorruptionFlipsExactlyTheLoggedBit) {
  telementor::core::SimulatedClock clock;
  auto [a, b] = telementor::core::MemoryTransport::make_pair(clock, 4096);
  tn::NetemTransport netem(*a, tn::NetemConfig::parse("corrupt 30%"), 9, clock, 64, 2000);
  std::vector<std::array<std::byte, 64>> got;
  std::array<std::byte, 64> buf{};
  for (std::uint64_t i = 0; i < 2000; ++i) {
    buf.fill(std::byte{0});
    std::memcpy(buf.data(), &i, sizeof i);
    ASSERT_FALSE(netem.send(buf));
    drain(*b, &got);
  }
  ASSERT_EQ(got.size(), 2000u);
  std::uint64_t corrupted = 0;
  for (const auto& r : netem.log()) {
    std::array<std::byte, 64> want{};
    std::memcpy(want.data(), &r.index, sizeof r.index);
    if (r.corrupted) {
      ++corrupted;
      want[r.corrupt_byte] ^= static_cast<std::byte>(1U << r.corrupt_bit);
    }
    EXPECT_EQ(got[r.index], want) << "datagram " << r.index;
  }
  EXPECT_EQ(corrupted, netem.tally().corrupted);
  EXPECT_GT(corrupted, 500u);
}

TEST(NetemTransport, DuplicatesAreIdenticalCopiesAndGoThroughTheModelAgain) {
  telementor::core::SimulatedClock clock;
  Sink sink(clock, 100'000);
  tn::NetemTransport netem(sink, tn::NetemConfig::parse("delay 10ms 5ms duplicate 50% loss 20%"), 5, clock, 4096,
                           100'000);
  drive(netem, clock, 20'000, 1ms);
  const auto& t = netem.tally();
  std::uint64_t copies = 0, lost_copies = 0, independent_delay = 0;
  for (const auto& r : netem.log()) {
    if (r.copy == 1) {
      ++copies;
      lost_copies += tn::is_model_loss(r.fate) ? 1 : 0;
    }
  }
  EXPECT_EQ(copies, t.duplicated);
  EXPECT_GT(lost_copies, 0u);  // a loss drawn with a duplicate takes the copy (tc's count = 2 - 1)
  // Copies draw their own delay (tc re-enqueues them at the root).
  const auto log = netem.log();
  for (std::size_t i = 0; i + 1 < log.size(); ++i) {
    if (log[i].copy == 0 && log[i + 1].copy == 1 && log[i + 1].index == log[i].index &&
        log[i + 1].fate == tn::Fate::delivered && log[i].sampled_delay != log[i + 1].sampled_delay) {
      ++independent_delay;
    }
  }
  EXPECT_GT(independent_delay, 1000u);
  expect_identity(netem);
}

TEST(NetemTransport, TraceReplaysDelaysExactlyAndRepeats) {
  const auto path = std::filesystem::path(testing::TempDir()) / "netem_replay.csv";
  std::ofstream(path) << "delay_ms,lost\n12.345678,0\n0,0\n100.5,1\n7.000001\n3\n";
  const std::vector<Nanos> delays{Nanos{12'345'678}, Nanos{0}, Nanos{100'500'000}, Nanos{7'000'001}, Nanos{3'000'000}};
  telementor::core::SimulatedClock clock;
  Sink sink(clock, 1000);
  tn::NetemTransport netem(sink, tn::NetemConfig::parse("trace " + path.string()), 1, clock, 1024, 1000);
  drive(netem, clock, 23, 1ms);
  for (const auto& r : netem.log()) {
    const std::size_t k = r.index % delays.size();
    if (k == 2) {
      EXPECT_EQ(r.fate, tn::Fate::lost_trace) << r.index;
    } else {
      EXPECT_EQ(r.fate, tn::Fate::delivered) << r.index;
      EXPECT_EQ(r.release_time - r.submit_time, delays[k]) << r.index;
    }
  }
  EXPECT_EQ(netem.tally().dropped, 5u);  // datagrams 2, 7, 12, 17, 22

  tn::NetemTransport once(sink, tn::NetemConfig::parse("trace " + path.string() + " once"), 1, clock, 1024, 1000);
  drive(once, clock, 8, 1ms);
  for (const auto& r : once.log()) {
    if (r.index >= 5) {
      EXPECT_EQ(r.fate, tn::Fate::delivered);
      EXPECT_EQ(r.release_time, r.submit_time);
    }
  }
}

TEST(NetemTransport, BlackoutDropsEverythingInItsWindowFromConstruction) {
  telementor::core::SimulatedClock clock;
  clock.advance(7s);  // the window counts from construction, not from the clock's zero
  Sink sink(clock, 20'000);
  tn::NetemTransport netem(sink, tn::NetemConfig::parse("delay 10ms loss gemodel 1% duplicate 1% blackout 3s 5s"), 5,
                           clock, 1024, 30'000);
  EXPECT_EQ(netem.created(), Nanos{7s});
  drive(netem, clock, 10'000, 1ms);  // datagram i submitted at 7 s + i ms
  std::uint64_t in_window = 0;
  for (const auto& r : netem.log()) {
    const bool inside = r.index >= 3000 && r.index < 8000;
    if (inside) {
      ++in_window;
      EXPECT_EQ(r.fate, tn::Fate::lost_blackout) << r.index;
      EXPECT_EQ(r.copy, 0) << "no duplicate is drawn inside the window";
    } else {
      EXPECT_NE(r.fate, tn::Fate::lost_blackout) << r.index;
    }
  }
  EXPECT_EQ(in_window, 5000u);
  EXPECT_TRUE(tn::is_model_loss(tn::Fate::lost_blackout));
  for (const auto& a : sink.arrivals) EXPECT_FALSE(a.seq >= 3000 && a.seq < 8000) << a.seq;
  expect_identity(netem);
}

TEST(NetemTransport, DistributionFileDrawsFromItsTable) {
  const auto path = std::filesystem::path(testing::TempDir()) / "netem_three_point.dist";
  std::ofstream(path) << "-8192 0 0 8192\n";
  telementor::core::SimulatedClock clock;
  Sink sink(clock);
  tn::NetemTransport netem(sink, tn::NetemConfig::parse("delay 10ms 2ms distribution " + path.string()), 3, clock,
                           1024, 40'000);
  drive(netem, clock, 40'000, 1ms);
  std::map<std::int64_t, std::size_t> seen;
  for (const auto& r : netem.log()) ++seen[(r.release_time - r.submit_time).count()];
  ASSERT_EQ(seen.size(), 3u);
  EXPECT_NEAR(static_cast<double>(seen[8'000'000]) / 40'000, 0.25, 0.01);
  EXPECT_NEAR(static_cast<double>(seen[10'000'000]) / 40'000, 0.50, 0.01);
  EXPECT_NEAR(static_cast<double>(seen[12'000'000]) / 40'000, 0.25, 0.01);
}

TEST(NetemTransport, SameSeedSameLogDifferentSeedDifferentLog) {
  auto run = [](std::uint64_t seed) {
    auto clock = std::make_unique<telementor::core::SimulatedClock>();
    auto sink = std::make_unique<Sink>(*clock, 20'000);
    auto netem = std::make_unique<tn::NetemTransport>(*sink, tn::NetemConfig::parse(kBusyProfile), seed, *clock,
                                                      1024, 20'000);
    drive(*netem, *clock, 5000, 1ms, 200);
    std::vector<tn::PacketRecord> log(netem->log().begin(), netem->log().end());
    return log;
  };
  const auto a = run(11), b = run(11), c = run(12);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) ASSERT_TRUE(same_record(a[i], b[i])) << "record " << i;
  bool differs = a.size() != c.size();
  for (std::size_t i = 0; !differs && i < a.size(); ++i) differs = !same_record(a[i], c[i]);
  EXPECT_TRUE(differs);
}

TEST(NetemTransport, AccountingIdentityHoldsAtEveryStep) {
  telementor::core::SimulatedClock clock;
  Sink sink(clock, 0, /*fail_every=*/97);  // the wire refuses some datagrams too
  tn::NetemTransport netem(sink, tn::NetemConfig::parse(kBusyProfile), 77, clock, 64, 50'000);
  std::array<std::byte, 300> buf{};
  for (int i = 0; i < 20'000; ++i) {
    (void)netem.send({buf.data(), static_cast<std::size_t>(i % 300)});
    expect_identity(netem);
    if (i % 3 == 0) clock.advance(1ms);
    netem.poll();
    expect_identity(netem);
  }
  while (netem.queued() > 0) {
    clock.set(netem.next_event_time());
    netem.poll();
  }
  const auto& t = netem.tally();
  expect_identity(netem);
  EXPECT_EQ(t.submitted + t.duplicated, t.delivered + t.dropped);
  EXPECT_GT(t.overflow, 0u);
  EXPECT_GT(t.inner_failed, 0u);
  EXPECT_GT(t.duplicated, 0u);
  EXPECT_GT(t.corrupted, 0u);
  EXPECT_GT(t.reordered, 0u);
  EXPECT_GT(t.dropped, t.overflow + t.inner_failed);  // the loss model dropped some as well
  // The log tells the same story, copy by copy.
  ASSERT_EQ(netem.log_overflow(), 0u);
  expect_tally_matches_log(netem);
}

TEST(NetemTransport, QueueLimitOverflowsWithWouldBlock) {
  telementor::core::SimulatedClock clock;
  Sink sink(clock, 100);
  tn::NetemTransport netem(sink, tn::NetemConfig::parse("limit 10 delay 100ms"), 1, clock, 16, 100);
  std::array<std::byte, 8> buf{};
  for (int i = 0; i < 10; ++i) EXPECT_FALSE(netem.send(buf));
  EXPECT_EQ(netem.send(buf), telementor::core::TransportErrc::would_block);
  EXPECT_EQ(netem.tally().overflow, 1u);
  EXPECT_EQ(netem.tally().dropped, 1u);
  EXPECT_EQ(netem.log().back().fate, tn::Fate::overflow);
  EXPECT_EQ(netem.queued(), 10u);
  EXPECT_THROW(tn::NetemTransport(sink, tn::NetemConfig::parse("limit 100"), 1, clock, 16), telementor::InvalidArgument);
  EXPECT_THROW(tn::NetemTransport(sink, tn::NetemConfig{}, 1, clock, 0), telementor::InvalidArgument);
}

TEST(NetemTransport, RefusesOversizedDatagrams) {
  telementor::core::SimulatedClock clock;
  Sink sink(clock);
  tn::NetemTransport netem(sink, tn::NetemConfig{}, 1, clock, 4);
  std::vector<std::byte> big(telementor::core::kMaxDatagramBytes + 1);
  EXPECT_EQ(netem.send(big), telementor::core::TransportErrc::too_large);
  EXPECT_EQ(netem.tally().submitted, 0u);
  EXPECT_EQ(netem.tally().too_large, 1u);
}

TEST(NetemTransport, LogKeepsItsCapacityAndCountsTheRest) {
  telementor::core::SimulatedClock clock;
  Sink sink(clock);
  tn::NetemTransport netem(sink, tn::NetemConfig::parse("delay 1ms"), 1, clock, 16, 5);
  drive(netem, clock, 8, 1ms);
  EXPECT_EQ(netem.log().size(), 5u);
  EXPECT_EQ(netem.log_overflow(), 3u);
  EXPECT_EQ(netem.tally().delivered, 8u);
}

TEST(NetemTransport, ReceivePollsOnlyOnTheSendingThread) {
  telementor::core::SimulatedClock clock;
  auto [a, b] = telementor::core::MemoryTransport::make_pair(clock);
  tn::NetemTransport netem(*a, tn::NetemConfig::parse("delay 5ms"), 1, clock);
  std::array<std::byte, 16> buf{};
  ASSERT_FALSE(netem.send(buf));
  ASSERT_FALSE(b->send(buf));  // the peer talks back: netem's receive() passes it through
  clock.advance(5ms);
  telementor::core::DatagramInfo info;
  std::error_code other_thread;
  std::thread([&] { other_thread = netem.receive(buf, info); }).join();
  EXPECT_FALSE(other_thread);                  // the peer's datagram, passed through
  EXPECT_EQ(netem.queued(), 1u);               // ...without touching the queue
  EXPECT_EQ(netem.receive(buf, info), telementor::core::TransportErrc::would_block);  // sending thread: polls
  EXPECT_EQ(netem.queued(), 0u);
  EXPECT_EQ(drain(*b), 1u);
}
