// kill -9 of the mentor: the trainee's guiding force must be zero and its link down within
// M·T_s + T_d^max + 1 ms of the kill, and a restarted mentor must be followed again.
#include <gtest/gtest.h>

#include <cmath>

#include "site.hpp"

using namespace telementor::integration;

namespace {

constexpr double kTdMaxS = 0.080;   // preset jitter buffer: T_d^max = 80 ms
constexpr int kM = 50;              // max_missing_steps
constexpr double kTsS = 0.001;      // 1 kHz

std::vector<std::string> site_args(const std::string& cfg, const std::string& local, const std::string& peer,
                                   const std::filesystem::path& log) {
  const std::filesystem::path key = log.parent_path() / "session.key";
  return {"--config", source(cfg.c_str()).string(), "--local", local, "--peer", peer, "--key-file", key.string(), "--netem",
          "delay 30ms 5ms loss random 2%", "--set", "jitter_buffer.mode=preset", "--set",
          "jitter_buffer.preset_max_delay_ms=80", "--set", "jitter_buffer.max_missing_steps=50",
          "--position-log", log.string()};
}

TEST(LinkDown, KilledMentorZeroesTheTraineeForceAndARestartedMentorIsFollowed) {
  const auto dir = temp_dir("telementor-linkdown");
  (void)make_key(dir);
  const std::string am = "127.0.0.1:" + std::to_string(free_udp_port());
  const std::string at = "127.0.0.1:" + std::to_string(free_udp_port());
  const auto hrtc = binary("hrtc/hrtc");
  Process trainee(hrtc, site_args("configs/trainee.yaml", at, am, dir / "trainee.csv"), dir / "trainee.out");
  auto mentor = std::make_unique<Process>(hrtc, site_args("configs/mentor.yaml", am, at, dir / "mentor1.csv"),
                                          dir / "mentor1.out");
  // Every step waits for what the trainee's own log shows, never for a fixed time.
  TickLogTail watch(dir / "trainee.csv");
  constexpr int kUp = 2, kDown = 0;
  const auto limit = std::chrono::seconds(20);
  ASSERT_EQ(wait_until([&] { return watch.seen(0.0, kUp, /*with_force=*/true); }, limit, &trainee), WaitResult::ready)
      << "the trainee never tracked the first mentor:\n" << trainee.output() << mentor->output();
  const double kill_s = monotonic_s();
  mentor->signal(SIGKILL);
  ASSERT_TRUE(mentor->wait(std::chrono::seconds(2)));
  ASSERT_EQ(wait_until([&] { return watch.seen(kill_s, kDown); }, limit, &trainee), WaitResult::ready)
      << "the trainee's link never went down:\n" << trainee.output();
  const double restart_s = monotonic_s();
  mentor = std::make_unique<Process>(hrtc, site_args("configs/mentor.yaml", am, at, dir / "mentor2.csv"),
                                     dir / "mentor2.out");
  ASSERT_EQ(wait_until([&] { return watch.seen(restart_s, kUp, /*with_force=*/true); }, limit, &trainee),
            WaitResult::ready)
      << "the restarted mentor was never followed:\n" << trainee.output() << mentor->output();
  trainee.signal(SIGTERM);
  mentor->signal(SIGTERM);
  ASSERT_TRUE(trainee.wait(std::chrono::seconds(5))) << trainee.output();
  ASSERT_TRUE(mentor->wait(std::chrono::seconds(5))) << mentor->output();
  EXPECT_TRUE(trainee.exited_ok()) << trainee.output();

  const TickLog log = read_ticks(dir / "trainee.csv");
  bool was_up = false;
  double zero_at = -1.0, down_at = -1.0, up_again_at = -1.0, force_again_at = -1.0;
  for (std::size_t i = 0; i < log.size(); ++i) {
    const double t = log.t[i], force = log.force_n[i];
    const int st = log.status[i];
    if (t < kill_s) {
      if (st == kUp && force > 0.0) was_up = true;
      continue;
    }
    if (t < restart_s) {
      if (zero_at < 0 && force == 0.0) zero_at = t;
      if (down_at < 0 && st == kDown) down_at = t;
      if (down_at >= 0) {
        EXPECT_EQ(force, 0.0) << "force while down at t = " << t;
      }
      continue;
    }
    if (up_again_at < 0 && st == kUp) up_again_at = t;
    if (up_again_at >= 0 && force_again_at < 0 && force > 0.0) force_again_at = t;
  }
  ASSERT_TRUE(was_up) << "the trainee never tracked the first mentor";
  ASSERT_GE(down_at, 0.0) << "the trainee's link never went down";
  const double bound_s = kM * kTsS + kTdMaxS + 0.001;
  RecordProperty("zero_after_kill_ms", std::to_string((zero_at - kill_s) * 1e3));
  RecordProperty("down_after_kill_ms", std::to_string((down_at - kill_s) * 1e3));
  EXPECT_LE(zero_at - kill_s, bound_s);
  EXPECT_LE(down_at - kill_s, bound_s);
  ASSERT_GE(up_again_at, 0.0) << "the restarted mentor was never followed";
  EXPECT_GE(force_again_at, 0.0);
}

}  // namespace
