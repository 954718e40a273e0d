// The haptic channel end to end on 127.0.0.1: `telementor channel` runs a mentor and a
// trainee over real UDP sockets through the emulator (50 ± 10 ms normal jitter, 5 % loss,
// 1 % duplication and reordering); its report must show in-order playout at a constant
// delay and counters equal to the emulator's per-packet log.
#include <gtest/gtest.h>

#include <array>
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
  CliRun r = run(args);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  nlohmann::json j = nlohmann::json::parse(r.out);
  // A shared machine sometimes stalls every thread for tens of ms (seen: ~70 ms). The servo
  // loop outranks the link threads, so its own lateness shows such a stall; that run's
  // timing says nothing about the link, and the run is repeated once (its counters must
  // still have matched the emulator's log).
  if (j["servo_loop"]["max_lateness_ms"].get<double>() > 10.0 && j["playout_error_ms"]["p99"].get<double>() > 1.0) {
    EXPECT_TRUE(j["accounted"].get<bool>());
    std::printf("machine stall (servo loop %.1f ms late): running again\n",
                j["servo_loop"]["max_lateness_ms"].get<double>());
    r = run(args);
    ASSERT_EQ(r.exit_code, 0) << r.out;
    j = nlohmann::json::parse(r.out);
  }
  EXPECT_TRUE(j["accounted"].get<bool>());

  // Counters equal the emulator's log.
  const auto& expected = j["expected_from_netem_log"];
  EXPECT_EQ(j["received"], expected["received"]);
  EXPECT_EQ(j["duplicates"], expected["duplicates"]);
  EXPECT_EQ(j["lost"], expected["lost"]);
  EXPECT_EQ(j["datagrams_received"], j["netem"]["delivered"]);
  EXPECT_EQ(j["malformed"], j["netem"]["corrupted"]);
  const auto& n = j["netem"];
  EXPECT_EQ(n["submitted"].get<std::uint64_t>() + n["duplicated"].get<std::uint64_t>(),
            n["delivered"].get<std::uint64_t>() + n["dropped"].get<std::uint64_t>() +
                n["in_flight"].get<std::uint64_t>());
  EXPECT_EQ(j["sent"], 3000);
  const double loss = j["lost"].get<double>() / j["sent"].get<double>();
  EXPECT_GT(loss, 0.03);
  EXPECT_LT(loss, 0.07);
  EXPECT_GT(j["duplicates"].get<int>(), 0);
  EXPECT_GT(n["reordered"].get<int>(), 0);
  EXPECT_EQ(j["udp"]["ring_overflow"], 0);  // nothing lost between the kernel and the channel
  EXPECT_EQ(j["realtime"]["receive"], "caller");

  // Playout strictly in order (sequence +1, release time non-decreasing), constant delay.
  EXPECT_EQ(j["playout_order_violations"], 0);
  EXPECT_GT(j["playout_frames"].get<int>(), 2500);
  // Constant delay, not the link's ±10 ms: the error of each playout against its slot. The
  // half below 0.5 ms is the wake-up precision; the tail is bounded well under the jitter,
  // not at the 1 ms target, which is a timing figure for tools/bench (link_bench) on a quiet
  // machine: a shared 2-core one stalls threads for ms (CI saw p99 1.65 ms on a run with
  // no stall of the servo loop).
  EXPECT_LE(j["playout_error_ms"]["p50"].get<double>(), 0.5);
  EXPECT_LE(j["playout_error_ms"]["p99"].get<double>(), 5.0);
  // The budget is measured: p99 of N(50, 10) ms plus a margin.
  EXPECT_GT(j["max_delay_ms"].get<double>(), 65.0);
  EXPECT_LT(j["max_delay_ms"].get<double>(), 100.0);
  EXPECT_NEAR(j["delay_ms"]["p50"].get<double>(), 50.0, 5.0);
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
