// Emulator statistics over 10^5 datagrams (10^6 for burst laws) in simulated time, each
// compared with what the tc-netem model says it should give. Seeded: every run is the same.

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <map>

#include "netem_test_util.hpp"
#include "telementor/netem/distribution.hpp"

namespace tn = telementor::netem;
using namespace std::chrono_literals;
using netem_test::drive;
using netem_test::mean_sd;
using netem_test::Sink;
using telementor::core::Nanos;

namespace {

constexpr std::uint64_t kPackets = 100'000;

struct Emulation {
  explicit Emulation(std::string_view profile, std::uint64_t packets = kPackets, std::uint64_t seed = 1,
               Nanos period = 1ms)
      : sink(clock, packets * 5 / 4 + 16),
        netem(sink, tn::NetemConfig::parse(profile), seed, clock, 65536, packets * 5 / 4 + 16) {
    drive(netem, clock, packets, period);
  }
  telementor::core::SimulatedClock clock;
  Sink sink;
  tn::NetemTransport netem;
};

double rate(std::uint64_t part, std::uint64_t whole) { return static_cast<double>(part) / static_cast<double>(whole); }

// Stationary distribution of a small Markov chain by power iteration (P[i][j] = i -> j).
template <std::size_t N>
std::array<double, N> stationary(const std::array<std::array<double, N>, N>& p) {
  std::array<double, N> pi{};
  pi.fill(1.0 / N);
  for (int it = 0; it < 20000; ++it) {
    std::array<double, N> next{};
    for (std::size_t i = 0; i < N; ++i)
      for (std::size_t j = 0; j < N; ++j) next[j] += pi[i] * p[i][j];
    pi = next;
  }
  return pi;
}

}  // namespace

TEST(NetemStatistics, TablesHaveTheDocumentedMoments) {
  const auto uniform = tn::distribution_moments(tn::Distribution::uniform);
  EXPECT_NEAR(uniform.stddev, 1.0 / std::sqrt(3.0), 1e-12);
  const auto normal = tn::distribution_moments(tn::Distribution::normal);
  EXPECT_NEAR(normal.mean, 0.0, 0.005);
  EXPECT_NEAR(normal.stddev, 1.0, 0.01);
  // Pareto alpha = 3 truncated at x = 4.5 (the 16-bit clamp), shifted by 1.5, scaled by 4/3:
  // E[min(X,c)] = 1.5 - 1/(2c^2), E[min(X,c)^2] = 3 - 2/c.
  const double c = 4.5;
  const double m1 = 1.5 - 1.0 / (2 * c * c), m2 = 3.0 - 2.0 / c;
  const auto pareto = tn::distribution_moments(tn::Distribution::pareto);
  EXPECT_NEAR(pareto.mean, (m1 - 1.5) * 4.0 / 3.0, 0.005);
  EXPECT_NEAR(pareto.stddev, std::sqrt(m2 - m1 * m1) * 4.0 / 3.0, 0.01);
  const auto pn = tn::distribution_moments(tn::Distribution::paretonormal);
  EXPECT_NEAR(pn.mean, (normal.mean + 3 * pareto.mean) / 4, 0.002);
  // Quantile-wise blend: between the two standard deviations, not a mixture's.
  EXPECT_GT(pn.stddev, pareto.stddev);
  EXPECT_LT(pn.stddev, normal.stddev);
  // Tables are sorted quantiles.
  for (auto d : {tn::Distribution::normal, tn::Distribution::pareto, tn::Distribution::paretonormal}) {
    const auto t = tn::distribution_table(d);
    ASSERT_EQ(t.size(), tn::kDistTableSize);
    EXPECT_TRUE(std::is_sorted(t.begin(), t.end()));
  }
}

class DelayDistribution : public testing::TestWithParam<tn::Distribution> {};

TEST_P(DelayDistribution, MeanAndJitterMatchTheModel) {
  const tn::Distribution d = GetParam();
  const char* names[] = {"uniform", "normal", "pareto", "paretonormal"};
  const std::string profile =
      std::string("delay 100ms 20ms distribution ") + names[static_cast<int>(d)];
  Emulation run(profile);
  const auto m = mean_sd(netem_test::delays_ms(run.netem.log()));
  const auto model = tn::distribution_moments(d);
  const double want_mean = 100.0 + 20.0 * model.mean;
  const double want_sd = 20.0 * model.stddev;
  ASSERT_EQ(m.n, kPackets);
  EXPECT_NEAR(m.mean, want_mean, 0.02 * want_mean) << profile;
  EXPECT_NEAR(m.sd, want_sd, 0.05 * want_sd) << profile;
  std::printf("[ stats    ] %-40s mean %.3f ms (model %.3f), sd %.3f ms (model %.3f)\n", profile.c_str(), m.mean,
              want_mean, m.sd, want_sd);
}

INSTANTIATE_TEST_SUITE_P(Netem, DelayDistribution,
                         testing::Values(tn::Distribution::uniform, tn::Distribution::normal,
                                         tn::Distribution::pareto, tn::Distribution::paretonormal));

TEST(NetemStatistics, UniformDelayStaysInItsInterval) {
  Emulation run("delay 50ms 10ms");
  double lo = 1e9, hi = -1e9;
  for (double d : netem_test::delays_ms(run.netem.log())) {
    lo = std::min(lo, d);
    hi = std::max(hi, d);
  }
  EXPECT_GE(lo, 40.0);
  EXPECT_LT(hi, 60.0);
  EXPECT_LT(lo, 40.01);
  EXPECT_GT(hi, 59.99);
}

TEST(NetemStatistics, NormalDelayFollowsTheNormalCdf) {
  Emulation run("delay 100ms 10ms distribution normal");
  auto d = netem_test::delays_ms(run.netem.log());
  std::sort(d.begin(), d.end());
  double ks = 0.0;
  for (std::size_t i = 0; i < d.size(); ++i) {
    const double z = (d[i] - 100.0) / 10.0;
    const double cdf = 0.5 * std::erfc(-z / std::sqrt(2.0));
    const double n = static_cast<double>(d.size());
    ks = std::max({ks, std::abs(cdf - static_cast<double>(i) / n), std::abs(cdf - static_cast<double>(i + 1) / n)});
  }
  // Kolmogorov-Smirnov at alpha = 1 %: 1.63/sqrt(n) = 0.0052, plus the table's 1/4096 steps.
  EXPECT_LT(ks, 0.0052 + 1.0 / 4096) << "KS statistic " << ks;
  std::printf("[ stats    ] normal delay KS distance %.4f over %zu packets\n", ks, d.size());
}

TEST(NetemStatistics, DelayCorrelationIsNearlyErasedAsInTheKernel) {
  // tabledist() takes the correlated draw modulo 2*jitter (or the table size), which keeps
  // only its low bits: "delay 100ms 20ms 90%" is barely correlated in tc. Reproduced, documented.
  Emulation run("delay 100ms 20ms 90%");
  const auto d = netem_test::delays_ms(run.netem.log());
  const auto m = mean_sd(d);
  double lag1 = 0.0;
  for (std::size_t i = 1; i < d.size(); ++i) lag1 += (d[i] - m.mean) * (d[i - 1] - m.mean);
  lag1 /= static_cast<double>(d.size() - 1) * m.sd * m.sd;
  EXPECT_LT(std::abs(lag1), 0.05);
  EXPECT_NEAR(m.mean, 100.0, 2.0);
  std::printf("[ stats    ] delay 100ms 20ms 90%%: lag-1 autocorrelation %.4f\n", lag1);
}

TEST(NetemStatistics, RandomLossRate) {
  for (double p : {0.01, 0.05, 0.20}) {
    const std::string profile = "loss random " + std::to_string(p * 100) + "%";
    Emulation run(profile);
    const double measured = rate(run.netem.tally().dropped, kPackets);
    EXPECT_NEAR(measured, p, 0.005) << profile;
    std::printf("[ stats    ] %-40s loss %.4f (asked %.4f)\n", profile.c_str(), measured, p);
  }
}

TEST(NetemStatistics, CorrelatedRandomLossShowsNetemsKnownBias) {
  // netem's correlated generator is not uniform for rho > 0: it concentrates around 1/2, so
  // a threshold far from 1/2 is crossed far less often than asked ("loss 10% 50%" loses
  // about 0.1 %). Near 50 % the rate holds and the correlation lengthens the bursts.
  // Reproduced on purpose to match tc; use gemodel or state for bursty loss at a given rate.
  Emulation biased("loss random 10% 50%");
  const double p_biased = rate(biased.netem.tally().dropped, kPackets);
  EXPECT_LT(p_biased, 0.01);
  Emulation plain("loss random 50%");
  Emulation correlated("loss random 50% 90%");
  const double p0 = rate(plain.netem.tally().dropped, kPackets);
  const double p1 = rate(correlated.netem.tally().dropped, kPackets);
  EXPECT_NEAR(p0, 0.50, 0.005);
  EXPECT_NEAR(p1, 0.50, 0.02);
  const auto bursts0 = netem_test::loss_bursts(plain.netem.log());
  const auto bursts1 = netem_test::loss_bursts(correlated.netem.log());
  const auto b0 = mean_sd(std::vector<double>(bursts0.begin(), bursts0.end()));
  const auto b1 = mean_sd(std::vector<double>(bursts1.begin(), bursts1.end()));
  EXPECT_NEAR(b0.mean, 2.0, 0.05);  // independent: geometric, mean 1/(1-p)
  EXPECT_GT(b1.mean, 2.0 * b0.mean);
  std::printf("[ stats    ] loss random 10%% 50%%: rate %.4f; loss random 50%% 90%%: rate %.4f, mean burst %.2f "
              "(uncorrelated 50%%: %.4f, %.2f)\n",
              p_biased, p1, b1.mean, p0, b0.mean);
}

TEST(NetemStatistics, FourStateLossRateMatchesTheChain) {
  const double p13 = 0.01, p31 = 0.30, p32 = 0.10, p23 = 0.05, p14 = 0.005;
  Emulation run("loss state 1% 30% 10% 5% 0.5%");
  // States 1 gap-rx, 2 burst-rx, 3 burst-loss, 4 isolated loss; a packet is lost on entering 3 or 4.
  const std::array<std::array<double, 4>, 4> p{{{1 - p13 - p14, 0, p13, p14},
                                                 {0, 1 - p23, p23, 0},
                                                 {p31, p32, 1 - p31 - p32, 0},
                                                 {1, 0, 0, 0}}};
  const auto pi = stationary(p);
  const double want = pi[2] + pi[3];
  const double measured = rate(run.netem.tally().dropped, kPackets);
  EXPECT_NEAR(measured, want, 0.005);
  std::printf("[ stats    ] loss state 1%% 30%% 10%% 5%% 0.5%%: loss %.4f (chain %.4f)\n", measured, want);
}

TEST(NetemStatistics, TwoStateCornerOfTheFourStateModelHasGeometricBursts) {
  // p32 = p14 = 0 leaves states 1 <-> 3 only: bursts have mean 1/p31, gaps mean 1/p13.
  constexpr std::uint64_t kMany = 500'000;
  Emulation run("loss state 2% 25%", kMany, 5, 1us);
  const auto bursts = netem_test::loss_bursts(run.netem.log());
  double sum = 0.0;
  for (auto b : bursts) sum += static_cast<double>(b);
  const double mean = sum / static_cast<double>(bursts.size());
  EXPECT_NEAR(mean, 4.0, 0.12);
  EXPECT_NEAR(rate(run.netem.tally().dropped, kMany), 0.02 / (0.02 + 0.25), 0.005);
  std::printf("[ stats    ] loss state 2%% 25%%: mean burst %.3f (model 4)\n", mean);
}

TEST(NetemStatistics, GilbertElliottLossRateMatchesTheChain) {
  const double p = 0.01, r = 0.25, one_minus_h = 0.70, one_minus_k = 0.001;
  Emulation run("loss gemodel 1% 25% 70% 0.1%");
  const double pi_bad = p / (p + r);
  const double want = (1 - pi_bad) * one_minus_k + pi_bad * one_minus_h;
  const double measured = rate(run.netem.tally().dropped, kPackets);
  EXPECT_NEAR(measured, want, 0.005);
  std::printf("[ stats    ] loss gemodel 1%% 25%% 70%% 0.1%%: loss %.4f (chain %.4f)\n", measured, want);
}

TEST(NetemStatistics, SimpleGilbertBurstsAreGeometric) {
  // 1-h = 100 %, 1-k = 0: every packet in the bad state is lost, none in the good one, so
  // loss bursts are the bad-state sojourns: P(L = n) = (1-r)^(n-1) r, mean 1/r; gaps have mean 1/p.
  constexpr std::uint64_t kMany = 1'000'000;
  const double p = 0.02, r = 0.20;
  Emulation run("loss gemodel 2% 20%", kMany, 3, 1us);
  const auto bursts = netem_test::loss_bursts(run.netem.log());
  ASSERT_GT(bursts.size(), 10'000u);
  std::map<std::size_t, std::size_t> histogram;
  double sum = 0.0;
  for (auto b : bursts) {
    ++histogram[b];
    sum += static_cast<double>(b);
  }
  const double mean = sum / static_cast<double>(bursts.size());
  EXPECT_NEAR(mean, 1.0 / r, 0.03 / r);
  for (std::size_t n = 1; n <= 10; ++n) {
    const double want = std::pow(1 - r, static_cast<double>(n - 1)) * r;
    const double got = static_cast<double>(histogram[n]) / static_cast<double>(bursts.size());
    EXPECT_NEAR(got, want, 0.01) << "burst length " << n;
  }
  const double want_loss = p / (p + r);
  EXPECT_NEAR(rate(run.netem.tally().dropped, kMany), want_loss, 0.005);
  // Gap (good-run) lengths: geometric with mean 1/p.
  std::size_t gaps = 0, gap_packets = 0, run_len = 0;
  bool seen_loss = false;
  for (const auto& rec : run.netem.log()) {
    if (tn::is_model_loss(rec.fate)) {
      if (seen_loss && run_len > 0) {
        ++gaps;
        gap_packets += run_len;
      }
      seen_loss = true;
      run_len = 0;
    } else {
      ++run_len;
    }
  }
  const double mean_gap = static_cast<double>(gap_packets) / static_cast<double>(gaps);
  EXPECT_NEAR(mean_gap, 1.0 / p, 0.03 / p);
  std::printf("[ stats    ] loss gemodel 2%% 20%%: %zu bursts, mean %.3f (model %.3f), mean gap %.2f (model %.2f)\n",
              bursts.size(), mean, 1.0 / r, mean_gap, 1.0 / p);
}

TEST(NetemStatistics, DuplicationRate) {
  Emulation run("duplicate 5%");
  const auto& t = run.netem.tally();
  EXPECT_NEAR(rate(t.duplicated, kPackets), 0.05, 0.005);
  EXPECT_EQ(t.delivered, t.submitted + t.duplicated);
  EXPECT_EQ(run.sink.arrivals.size(), t.delivered);
  std::printf("[ stats    ] duplicate 5%%: %.4f\n", rate(t.duplicated, kPackets));
}

TEST(NetemStatistics, CorruptionRate) {
  Emulation run("corrupt 2%");
  const auto& t = run.netem.tally();
  EXPECT_NEAR(rate(t.corrupted, kPackets), 0.02, 0.005);
  std::array<std::size_t, 8> bits{};
  for (const auto& r : run.netem.log()) {
    if (!r.corrupted) continue;
    EXPECT_LT(r.corrupt_byte, r.size);
    ++bits[r.corrupt_bit];
  }
  for (auto n : bits) EXPECT_GT(n, t.corrupted / 16);  // every bit position gets hit
  std::printf("[ stats    ] corrupt 2%%: %.4f\n", rate(t.corrupted, kPackets));
}

TEST(NetemStatistics, ReorderWithoutGapIsPerPacket) {
  Emulation run("delay 10ms reorder 25%");
  std::uint64_t immediate = 0;
  for (const auto& r : run.netem.log()) immediate += r.reorder_gap ? 1 : 0;
  EXPECT_NEAR(rate(immediate, kPackets), 0.25, 0.005);
  for (const auto& r : run.netem.log()) {
    if (r.reorder_gap) {
      EXPECT_EQ(r.release_time, r.submit_time);
    } else {
      EXPECT_EQ(r.release_time - r.submit_time, Nanos{10ms});
    }
  }
}

TEST(NetemStatistics, ReorderGapRestartsAfterEachReorder) {
  // tc-netem(8): with "reorder 25% gap 5", the first 4 packets are delayed, later ones go at
  // once with probability 25 %; after one goes, the next 4 are delayed again.
  Emulation run("delay 10ms reorder 25% 0% gap 5");
  std::uint64_t since = 0, candidates = 0, reordered = 0;
  for (const auto& r : run.netem.log()) {
    if (since < 4) {
      EXPECT_FALSE(r.reorder_gap) << "packet " << r.index << " inside the gap";
    } else {
      ++candidates;
    }
    if (r.reorder_gap) {
      ++reordered;
      since = 0;
    } else {
      ++since;
    }
  }
  EXPECT_NEAR(rate(reordered, candidates), 0.25, 0.01);
  // Every gap packet overtakes the ~10 still held: the tally counts each once.
  EXPECT_EQ(run.netem.tally().reordered, reordered);
}

TEST(NetemStatistics, ReorderHundredPercentGapSendsEveryFifthAtOnce) {
  Emulation run("delay 10ms reorder 100% gap 5", 1000);
  for (const auto& r : run.netem.log()) EXPECT_EQ(r.reorder_gap, r.index % 5 == 4) << r.index;
  // Arrival order at the wire: 4 arrives before 0..3.
  ASSERT_GE(run.sink.arrivals.size(), 5u);
  EXPECT_EQ(run.sink.arrivals[0].seq, 4u);
}

TEST(NetemStatistics, RateGivesTheSerializationDelay) {
  // A burst of 100 datagrams of 1000 bytes at t = 0 through 1 Mbit/s: each takes
  // (1000 + 42) * 8 us = 8.336 ms on the wire, one after the other.
  telementor::core::SimulatedClock clock;
  Sink sink(clock, 1000);
  tn::NetemTransport netem(sink, tn::NetemConfig::parse("delay 5ms rate 1mbit"), 1, clock, 1024, 1000);
  std::array<std::byte, 1000> buf{};
  for (std::uint64_t i = 0; i < 100; ++i) {
    std::memcpy(buf.data(), &i, sizeof i);
    ASSERT_FALSE(netem.send(buf));
  }
  const Nanos serial{8'336'000};
  for (const auto& r : netem.log()) {
    EXPECT_EQ(r.release_time, 5ms + serial * static_cast<std::int64_t>(r.index + 1)) << r.index;
  }
  // Slower than the link: every datagram just gets delay + its own serialization.
  telementor::core::SimulatedClock clock2;
  Sink sink2(clock2);
  tn::NetemTransport slow(sink2, tn::NetemConfig::parse("delay 5ms rate 1mbit"), 1, clock2, 1024, 1000);
  drive(slow, clock2, 100, 20ms, 1000);
  for (const auto& r : slow.log()) EXPECT_EQ(r.release_time - r.submit_time, 5ms + serial) << r.index;
  // Throughput check through the drained queue: 100 packets in 100 x 8.336 ms.
  clock.set(5ms + serial * 100);
  netem.poll();
  EXPECT_EQ(netem.tally().delivered, 100u);
  EXPECT_EQ(netem.queued(), 0u);
}

// Release times in submission order never decrease, and nothing was counted as reordered.
static void expect_in_order(const tn::NetemTransport& netem) {
  Nanos last{0};
  std::uint64_t backwards = 0;
  for (const auto& r : netem.log()) {
    backwards += r.release_time < last ? 1 : 0;
    last = r.release_time;
  }
  EXPECT_EQ(backwards, 0u);
  EXPECT_EQ(netem.tally().reordered, 0u);
}

TEST(NetemStatistics, RateWithJitterNeverReorders) {
  Emulation run("delay 20ms 10ms rate 10mbit", 20'000);
  expect_in_order(run.netem);
}

TEST(NetemStatistics, NoReorderGivesNonDecreasingReleaseTimes) {
  Emulation jittery("delay 50ms 20ms", 20'000);
  EXPECT_GT(jittery.netem.tally().reordered, 1000u);  // tc's default: jitter reorders
  Emulation ordered("delay 50ms 20ms noreorder", 20'000);
  expect_in_order(ordered.netem);
  for (std::size_t i = 1; i < ordered.sink.arrivals.size(); ++i) {
    EXPECT_GT(ordered.sink.arrivals[i].seq, ordered.sink.arrivals[i - 1].seq);
  }
  // The price of order: packets wait for their predecessors, so the mean delay grows.
  EXPECT_GT(netem_test::mean_sd(netem_test::delays_ms(ordered.netem.log())).mean, 52.0);
}
