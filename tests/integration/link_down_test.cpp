// kill -9 of the mentor: the trainee's guiding force must be zero and its link down within
// M·T_s + T_d^max + 1 ms of the kill, and a restarted mentor must be followed again.
#include <gtest/gtest.h>

#include <cmath>

#include "process.hpp"
#include "telementor/predictor/csv.hpp"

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
  std::this_thread::sleep_for(std::chrono::seconds(4));
  const double kill_s = monotonic_s();
  mentor->signal(SIGKILL);
  ASSERT_TRUE(mentor->wait(std::chrono::seconds(2)));
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  const double restart_s = monotonic_s();
  mentor = std::make_unique<Process>(hrtc, site_args("configs/mentor.yaml", am, at, dir / "mentor2.csv"),
                                     dir / "mentor2.out");
  std::this_thread::sleep_for(std::chrono::seconds(5));
  trainee.signal(SIGTERM);
  mentor->signal(SIGTERM);
  ASSERT_TRUE(trainee.wait(std::chrono::seconds(5))) << trainee.output();
  ASSERT_TRUE(mentor->wait(std::chrono::seconds(5))) << mentor->output();
  EXPECT_TRUE(trainee.exited_ok()) << trainee.output();

  const std::vector<std::string_view> cols = {"t", "fx", "fy", "fz", "status"};
  const auto log = telementor::predictor::read_csv_columns(dir / "trainee.csv", cols);
  const auto& t = log.columns[0];
  const auto& st = log.columns[4];
  auto force = [&](std::size_t i) {
    return std::sqrt(log.columns[1][i] * log.columns[1][i] + log.columns[2][i] * log.columns[2][i] +
                     log.columns[3][i] * log.columns[3][i]);
  };
  bool was_up = false;
  double zero_at = -1.0, down_at = -1.0, up_again_at = -1.0, force_again_at = -1.0;
  for (std::size_t i = 0; i < log.rows(); ++i) {
    if (t[i] < kill_s) {
      if (st[i] == 2.0 && force(i) > 0.0) was_up = true;
      continue;
    }
    if (t[i] < restart_s) {
      if (zero_at < 0 && force(i) == 0.0) zero_at = t[i];
      if (down_at < 0 && st[i] == 0.0) down_at = t[i];
      if (down_at >= 0) {
        EXPECT_EQ(force(i), 0.0) << "force while down at t = " << t[i];
      }
      continue;
    }
    if (up_again_at < 0 && st[i] == 2.0) up_again_at = t[i];
    if (up_again_at >= 0 && force_again_at < 0 && force(i) > 0.0) force_again_at = t[i];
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
