#include "telementor/hrtc/site.hpp"

#include <gtest/gtest.h>

#include <filesystem>

#include "support/fake_link.hpp"

using namespace telementor;
using namespace telementor::hrtc;

namespace {

const std::filesystem::path kConfigs = std::filesystem::path(TELEMENTOR_SOURCE_DIR) / "configs";

TEST(Site, ShippedConfigsBuildTwoSitesThatTrackEachOther) {
  const HrtcConfig mc = load_config(kConfigs / "mentor.yaml");
  const HrtcConfig tc = load_config(kConfigs / "trainee.yaml");
  fakes::FakeLinkEnd mw, tw;
  fakes::connect(mw, tw);
  Site mentor(mc, mw);
  Site trainee(tc, tw);
  ASSERT_NE(mentor.simulated(), nullptr);
  EXPECT_EQ(mw.method(), predictor::Method::adaptive);  // the site set the configured predictor
  core::SimulatedClock clock;
  double sum = 0.0, vel_err = 0.0;
  int n = 0;
  run_simulated(mentor.loop(), clock, mc.servo.thread.period, 6000, nullptr, [&](core::Nanos now) {
    trainee.loop().tick(now);
    if (now > std::chrono::seconds(2)) {
      sum += (mentor.simulated()->true_position_mm() - trainee.simulated()->true_position_mm()).squaredNorm();
      vel_err += (mentor.loop().last().local.velocity_mm_s - mentor.simulated()->true_velocity_mm_s()).squaredNorm();
      ++n;
    }
  });
  const double rmse = std::sqrt(sum / n);
  EXPECT_LT(rmse, 6.0);
  // The sender-side estimate (the KF on OMNI-quantized positions) follows the true velocity
  // of a stylus moving at ~80 mm/s. The bound includes the vibration the guidance adds (K_d
  // turns the remote velocity's estimation noise into force): 26 mm/s with the shipped gains
  // (docs/telementoring.md); an estimator that did not follow would be off by the speed.
  EXPECT_LT(std::sqrt(vel_err / n), 30.0);
  EXPECT_LE(trainee.device().counters().max_sent_n, trainee.device().force_limit_n());
  RecordProperty("tracking_rmse_mm", std::to_string(rmse));
  RecordProperty("velocity_rmse_mm_s", std::to_string(std::sqrt(vel_err / n)));
}

TEST(Site, ActiveTraineeAndViaPointScriptsBuild) {
  const HrtcConfig c = parse_config(
      "role: trainee\nhand:\n  mode: active\n  script: via_points\n  via_points_mm: [[0,0,0],[20,0,0],[20,20,0]]\n",
      "inline.yaml");
  fakes::FakeLinkEnd w;
  Site s(c, w);
  core::SimulatedClock clock;
  run_simulated(s.loop(), clock, std::chrono::milliseconds(1), 1000);
  EXPECT_GT(s.simulated()->true_position_mm().norm(), 1.0);  // the hand moved it
}

}  // namespace
