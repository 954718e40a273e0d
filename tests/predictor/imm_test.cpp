// The IMM bank of jerk models (imm.hpp): configuration errors, rejection of bad samples, exact
// tracking of what its models contain, and its adaptation across rates and motions.
#include "telementor/error.hpp"
#include "telementor/predictor/imm.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "telementor/predictor/estimation.hpp"
#include "telementor/predictor/sensor.hpp"
#include "telementor/predictor/trajectory.hpp"

namespace tp = telementor::predictor;
using tp::Vec3;

TEST(ImmConfig, NamesTheBadField) {
  tp::ImmConfig c;
  c.models = 1;
  EXPECT_NE(c.validate().find("models"), std::string::npos);
  EXPECT_THROW(tp::ImmJerkFilter{c}, telementor::InvalidArgument);
  c = {};
  c.sigma_high_mm_s3 = c.sigma_low_mm_s3 / 2;
  EXPECT_NE(c.validate().find("sigma_high_mm_s3"), std::string::npos);
  c = {};
  c.switch_rate_per_s = 0.0;
  EXPECT_NE(c.validate().find("switch_rate_per_s"), std::string::npos);
  c = {};
  c.resolution_mm = std::nan("");
  EXPECT_NE(c.validate().find("resolution_mm"), std::string::npos);
  EXPECT_TRUE(tp::ImmConfig{}.validate().empty());
  // The bank spans its range evenly in log σ.
  const tp::ImmConfig d;
  EXPECT_DOUBLE_EQ(d.sigma_mm_s3(0), d.sigma_low_mm_s3);
  EXPECT_NEAR(d.sigma_mm_s3(d.models - 1), d.sigma_high_mm_s3, 1e-6 * d.sigma_high_mm_s3);
}

TEST(Imm, RejectsNonFiniteSamplesAndKeepsItsState) {
  tp::ImmJerkFilter f;
  EXPECT_EQ(f.update(std::nan(""), 0.0), tp::UpdateStatus::rejected);
  EXPECT_FALSE(f.initialized());
  EXPECT_EQ(f.update(1.0, 0.0), tp::UpdateStatus::initialized);
  for (int k = 1; k < 200; ++k) EXPECT_EQ(f.update(1.0 + 0.1 * k, 0.001), tp::UpdateStatus::ok);
  const Eigen::Vector4d before = f.state();
  EXPECT_EQ(f.update(INFINITY, 0.001), tp::UpdateStatus::rejected);
  EXPECT_EQ(f.update(1.0, -0.001), tp::UpdateStatus::rejected);
  EXPECT_EQ(f.state(), before);
  double total = 0.0;
  for (int m = 0; m < f.config().models; ++m) total += f.probability(m);
  EXPECT_NEAR(total, 1.0, 1e-12);
}

TEST(Imm, TracksAConstantVelocityExactlyWithoutNoise) {
  tp::ImmConfig c;
  c.resolution_mm = 1e-4;
  tp::ImmJerkFilter3 f(c);
  for (int k = 0; k < 500; ++k) f.update(Vec3(2.0, -1.0, 0.5) + Vec3(100.0, -50.0, 0.0) * (k * 0.002), k == 0 ? 0.0 : 0.002);
  const tp::MotionState s = f.state();
  EXPECT_NEAR(s.velocity_mm_s.x(), 100.0, 1e-3);
  EXPECT_NEAR(s.velocity_mm_s.y(), -50.0, 1e-3);
  EXPECT_NEAR(s.acceleration_mm_s2.x(), 0.0, 0.1);
  // predict() extrapolates the combined state along the model.
  EXPECT_NEAR(f.predict(0.05).position_mm.x() - s.position_mm.x(), 100.0 * 0.05, 1e-3);
}

// On a calm path the bank leans on its calm models, on a fast one on its agile ones: the
// σ_j it behaves like follows the motion, whatever the rate.
TEST(Imm, EffectiveSigmaFollowsTheMotion) {
  auto run = [](double scale_mm, double duration_s, double rate_hz) {
    const tp::MinimumJerkTrajectory path(std::vector<tp::ViaPoint>{
        {Vec3(0, 0, 0), 0.0}, {Vec3(1, 0.5, -0.3) * scale_mm, duration_s / 2}, {Vec3(0.2, 1, 0) * scale_mm, duration_s}});
    tp::ImmConfig c;
    c.resolution_mm = 0.02;
    tp::ImmJerkFilter3 f(c);
    tp::UniformNoise noise(0.02, 5);
    double log_sigma = 0.0;
    int n = 0;
    for (int k = 0; k * (1.0 / rate_hz) <= duration_s; ++k) {
      f.update(path.evaluate(k / rate_hz).position_mm + noise.vector(), k == 0 ? 0.0 : 1.0 / rate_hz);
      if (k / rate_hz > 0.2) {
        log_sigma += std::log(f.axis(0).effective_sigma_mm_s3());
        ++n;
      }
    }
    return std::exp(log_sigma / n);
  };
  for (double rate : {100.0, 1000.0}) {
    const double calm = run(20.0, 3.0, rate);   // ~15 mm/s
    const double fast = run(300.0, 0.6, rate);  // ~1.2 m/s
    EXPECT_GT(fast, 5.0 * calm) << rate << " Hz";
  }
}
