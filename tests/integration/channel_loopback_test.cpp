// The haptic channel end to end on 127.0.0.1: `telementor channel` runs a mentor and a
// trainee on the hrtc's link stack (real UDP sockets, the emulator: 50 ± 10 ms normal
// jitter, 5 % loss, 1 % duplication and reordering; the datagram authentication); its
// report must show in-order playout at a constant delay and counters equal to the
// emulator's per-packet log.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>

namespace {

struct CliRun {
  int exit_code = -1;
  std::string out;
};

CliRun run(const std::string& args) {
  const std::string cmd = std::string(TELEMENTOR_BINARY_DIR) + "/tools/telementor " + args + " 2>/dev/null";
  CliRun r;
  FILE* p = popen(cmd.c_str(), "r");
  if (p == nullptr) return r;
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), static_cast<int>(buf.size()), p) != nullptr) r.out += buf.data();
  const int status = pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

TEST(ChannelLoopback, ImpairedLinkPlaysOutAtConstantDelayWithEveryPacketAccounted) {
  // `telementor channel` asks for SCHED_FIFO by default (CI runs as root; elsewhere it is
  // refused, reported in "realtime", and the timing figures show it): the playout timing is
  // measured on a shared 2-core machine. The channel threads read their own sockets.
  const std::string args =
      "channel --json --duration 3s --seed 7 "
      "--netem 'delay 50ms 10ms distribution normal loss random 5% duplicate 1% reorder 1%'";
  // The playout timing target (p99 <= 1 ms) is a real-time figure, and this 2-core VM
  // stalls even a bare SCHED_FIFO thread: cyclictest (1 ms, prio 80, mlockall, idle host,
  // 60 s) saw wake-ups p99 0.25-0.31 ms, p99.9 2.6 ms, max 20-95 ms. The run carries its own
  // control: the CLI's servo loop, on absolute 1 ms deadlines above the link threads'
  // priority, reports its worst wake-up lateness. A run whose servo loop was itself over
  // 1 ms late was stalled by the platform and cannot judge the link's timing. The control
  // is not a complete one (its thread is not the link's: a stop CI saw p99 1.53 ms with the
  // servo loop 0.59 ms late at worst, where isolated runs give 0.23-0.39 ms), so a run that
  // misses is run again: up to three runs judged with the servo loop on time, one of which
  // must meet the target. A stalled run is not judged; it is run again (six runs at most),
  // and the reason is recorded (RecordProperty, and a line on stderr) so CI shows it. A host
  // that stalls every run fails the test: a target that could not be judged is not met.
  // Every run must play out in order, near its slots (p50 <= 0.5 ms against the link's
  // +-10 ms) and with its counters equal to the emulator's log.
  constexpr int kJudgedRuns = 3, kMaxRuns = 6;
  CliRun r;
  nlohmann::json j;
  double best_p99_ms = 1e9;
  int runs = 0, stalled = 0, judged = 0;
  bool met = false;
  while (!met && judged < kJudgedRuns && runs < kMaxRuns) {
    ++runs;
    r = run(args);
    ASSERT_EQ(r.exit_code, 0) << r.out;
    j = nlohmann::json::parse(r.out);
    EXPECT_TRUE(j["accounted"].get<bool>()) << "run " << runs;
    EXPECT_EQ(j["playout_order_violations"], 0) << "run " << runs;
    // A stalled sender makes the jitter buffer restart its sequence count (a reschedule); the
    // frames stay in time order, and each restart must be one the buffer counted.
    EXPECT_LE(j["playout_sequence_restarts"].get<std::uint64_t>(), j["rescheduled"].get<std::uint64_t>())
        << "run " << runs;
    const double p50 = j["playout_error_ms"]["p50"].get<double>(), p99 = j["playout_error_ms"]["p99"].get<double>();
    const double servo_late_ms = j["servo_loop"]["max_lateness_ms"].get<double>();
    EXPECT_LE(p50, 0.5) << "run " << runs;
    std::printf("run %d: playout error p50 %.3f ms, p99 %.3f ms, max %.3f ms; servo loop max lateness %.2f ms\n", runs,
                p50, p99, j["playout_error_ms"]["max"].get<double>(), servo_late_ms);
    best_p99_ms = std::min(best_p99_ms, p99);
    met = p99 <= 1.0;
    if (met) break;
    char why[160];
    if (servo_late_ms > 1.0) {
      ++stalled;
      std::snprintf(why, sizeof why, "stalled by the platform (servo loop %.2f ms late): p99 %.3f ms not judged", servo_late_ms, p99);
    } else {
      ++judged;
      std::snprintf(why, sizeof why, "p99 %.3f ms over 1 ms with the servo loop on time (%.2f ms late at worst)", p99, servo_late_ms);
    }
    RecordProperty("run_" + std::to_string(runs), why);
    std::fprintf(stderr, "ChannelLoopback run %d: %s; %s\n", runs, why,
                 judged < kJudgedRuns && runs < kMaxRuns ? "running again" : "no runs left");
  }
  RecordProperty("runs", std::to_string(runs));
  RecordProperty("stalled_runs", std::to_string(stalled));
  RecordProperty("playout_error_p99_ms", std::to_string(best_p99_ms));
  if (!met && judged == 0)
    ADD_FAILURE() << "all " << runs << " runs were stalled by the platform (servo loop over 1 ms late): the playout "
                  << "p99 target could not be judged on this host (best p99 " << best_p99_ms << " ms)";
  else if (!met)
    ADD_FAILURE() << "playout error p99 over 1 ms in all " << judged << " runs judged with the servo loop on time (best "
                  << best_p99_ms << " ms; " << stalled << " more runs stalled)";
  EXPECT_TRUE(j["accounted"].get<bool>());

  // Counters equal the emulator's log.
  const auto& expected = j["expected_from_netem_log"];
  EXPECT_EQ(j["received"], expected["received"]);
  EXPECT_EQ(j["duplicates"], expected["duplicates"]);
  EXPECT_EQ(j["lost"], expected["lost"]);
  // Authenticated, as the hrtc: what the emulator delivered either passed the authenticator
  // (and reached the channel) or was dropped and counted there; the emulator's duplicates
  // are replays to it, so none reaches the jitter buffer.
  const auto& sec = j["security"];
  ASSERT_TRUE(sec["authenticated"].get<bool>());
  EXPECT_EQ(j["datagrams_received"], expected["datagrams_passed"]);
  EXPECT_EQ(j["datagrams_received"], sec["accepted"]);
  EXPECT_EQ(sec["accepted"].get<std::uint64_t>() + sec["dropped"].get<std::uint64_t>(), j["netem"]["delivered"].get<std::uint64_t>());
  EXPECT_EQ(j["malformed"], 0);
  EXPECT_EQ(j["duplicates"], 0);
  const auto& n = j["netem"];
  EXPECT_EQ(n["submitted"].get<std::uint64_t>() + n["duplicated"].get<std::uint64_t>(),
            n["delivered"].get<std::uint64_t>() + n["dropped"].get<std::uint64_t>() +
                n["in_flight"].get<std::uint64_t>());
  EXPECT_EQ(j["sent"], 3000);
  const double loss = j["lost"].get<double>() / j["sent"].get<double>();
  EXPECT_GT(loss, 0.03);
  EXPECT_LT(loss, 0.07);
  EXPECT_GT(sec["replayed"].get<int>(), 0);  // the emulator's duplicates, caught as replays
  EXPECT_GT(n["reordered"].get<int>(), 0);
  EXPECT_EQ(j["udp"]["ring_overflow"], 0);  // nothing lost between the kernel and the channel
  EXPECT_EQ(j["realtime"]["receive"], "caller");

  // Playout strictly in order (sequence +1, release time non-decreasing), constant delay.
  EXPECT_EQ(j["playout_order_violations"], 0);
  EXPECT_GT(j["playout_frames"].get<int>(), 2500);
  // The delays are measured on the clock-sync estimate; both sites share this host's clock,
  // so the estimate's error is what the playout error on the true clock adds to the one on
  // the estimate (due = send - offset + T_d^max). The netem's delay and the budget are judged
  // on the true clock, the estimate against what two-way sync can do here: offset error =
  // (e_forward - e_backward) / 2 of each direction's minimum over the 128-sample window,
  // whose spread for N(0, 10 ms) jitter is about 0.41 sigma (the minimum of 128 normals), so
  // about 2.9 ms for the offset; 12 ms is four of those.
  const double sync_error_ms =
      j["playout_error_ms"]["p50"].get<double>() - j["playout_error_true_clock_ms"]["p50"].get<double>();
  const double delay_p50_true_ms = j["delay_ms"]["p50"].get<double>() - sync_error_ms;
  const double budget_true_ms = j["max_delay_ms"].get<double>() - sync_error_ms;
  std::printf("delay p50 %.2f ms on the true clock (%.2f ms on the estimate), budget %.1f ms on the true clock\n",
              delay_p50_true_ms, j["delay_ms"]["p50"].get<double>(), budget_true_ms);
  EXPECT_LT(std::abs(sync_error_ms), 12.0);
  // The budget is measured: p99 of N(50, 10) ms (73 ms) plus a margin.
  EXPECT_GT(budget_true_ms, 65.0);
  EXPECT_LT(budget_true_ms, 100.0);
  EXPECT_NEAR(delay_p50_true_ms, 50.0, 5.0);
}

TEST(ChannelLoopback, BadFlagsNameTheFlag) {
  CliRun r = run("channel --duration 10 --netem 'delay 5ms'");
  EXPECT_EQ(r.exit_code, 2);
  r = run("channel --duration 1s --netem 'delay banana'");
  EXPECT_EQ(r.exit_code, 2);
  r = run("channel --duration 1s --method psychic");
  EXPECT_EQ(r.exit_code, 2);
  r = run("channel --duration 1s --receive telepathy");
  EXPECT_EQ(r.exit_code, 2);
  r = run("channel --duration 1s --wake-ahead soon");
  EXPECT_EQ(r.exit_code, 2);
}

}  // namespace
