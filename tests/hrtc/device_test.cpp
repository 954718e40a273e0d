#include "telementor/error.hpp"
#include "telementor/hrtc/device.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

using namespace telementor;
using namespace telementor::hrtc;

namespace {

constexpr core::Nanos kTick = std::chrono::milliseconds(1);

// Pushes a constant force on a device from rest and checks the exact mass-damper solution.
TEST(SimulatedDevice, MassDamperStepResponseMatchesTheAnalyticSolution) {
  SimulatedDeviceConfig cfg;  // Table 4.3 defaults
  cfg.workspace.min_mm = Vec3::Constant(-1e6);
  cfg.workspace.max_mm = Vec3::Constant(1e6);
  SimulatedDevice dev(cfg);
  const Vec3 f(1.0, -0.5, 0.25);
  core::Nanos t{0};
  dev.begin_frame(t);
  dev.write_force(f);
  for (int i = 0; i < 2000; ++i) {
    t += kTick;
    dev.begin_frame(t);
    dev.write_force(f);
  }
  const double ts = core::to_seconds(t);
  for (int i = 0; i < 3; ++i) {
    const double m = cfg.mass_kg[i], b = cfg.damping_kg_s[i];
    const double v = f[i] / b * (1.0 - std::exp(-b / m * ts));                        // m/s
    const double x = f[i] / b * ts - f[i] / b * m / b * (1.0 - std::exp(-b / m * ts));  // m
    EXPECT_NEAR(dev.true_velocity_mm_s()[i], v * 1e3, 1e-6 * std::abs(v * 1e3) + 1e-9) << "axis " << i;
    EXPECT_NEAR(dev.true_position_mm()[i], x * 1e3, 1e-6 * std::abs(x * 1e3) + 1e-9) << "axis " << i;
  }
  // Table 4.3: the lighter y axis accelerates more for the same force.
  SimulatedDevice dev2(cfg);
  dev2.begin_frame(core::Nanos{0});
  dev2.write_force(Vec3(1.0, 1.0, 0.0));
  dev2.begin_frame(std::chrono::milliseconds(10));
  EXPECT_GT(dev2.true_velocity_mm_s().y(), dev2.true_velocity_mm_s().x());
}

TEST(SimulatedDevice, ZeroForceDecaysVelocityAtTheDampingRate) {
  SimulatedDeviceConfig cfg;
  cfg.workspace.min_mm = Vec3::Constant(-1e6);
  cfg.workspace.max_mm = Vec3::Constant(1e6);
  SimulatedDevice dev(cfg);
  dev.begin_frame(core::Nanos{0});
  dev.write_force(Vec3(3.0, 0, 0));
  dev.begin_frame(std::chrono::milliseconds(100));
  const double v0 = dev.true_velocity_mm_s().x();
  dev.write_force(Vec3::Zero());
  dev.begin_frame(std::chrono::milliseconds(1100));
  EXPECT_NEAR(dev.true_velocity_mm_s().x(), v0 * std::exp(-cfg.damping_kg_s.x() / cfg.mass_kg.x() * 1.0), 1e-6 * v0);
}

TEST(SimulatedDevice, StopsAtTheWorkspaceWall) {
  SimulatedDevice dev;
  dev.begin_frame(core::Nanos{0});
  dev.write_force(Vec3(3.3, 0, 0));
  for (int i = 1; i <= 3000; ++i) dev.begin_frame(kTick * i);
  EXPECT_DOUBLE_EQ(dev.true_position_mm().x(), dev.workspace().max_mm.x());
  EXPECT_LE(dev.true_velocity_mm_s().x(), 0.0);
  EXPECT_TRUE(dev.workspace().contains(dev.read_position()));
}

TEST(SimulatedDevice, QuantizationIsVisibleThroughTheSensor) {
  const GridSensor sensor(Vec3::Constant(0.1));
  SimulatedDevice dev({}, &sensor);
  dev.begin_frame(core::Nanos{0});
  dev.write_force(Vec3(0.0, 0.002, 0.0));
  int changes = 0;
  Vec3 last = dev.read_position();
  for (int i = 1; i <= 1000; ++i) {
    dev.begin_frame(kTick * i);
    const Vec3 p = dev.read_position();
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(std::remainder(p[k], 0.1), 0.0, 1e-9);
    if (p != last) ++changes;
    last = p;
  }
  // The tip moved smoothly every tick, but the reading changed once per 0.1 mm step.
  const double travel = dev.true_position_mm().y();
  EXPECT_GT(travel, 0.5);
  EXPECT_NEAR(changes, std::round(travel / 0.1), 1.0);
  EXPECT_GT(std::abs(dev.read_position().y() - travel), 0.0);
}

TEST(OmniSensor, ReportsEncoderStepsThroughTheKinematics) {
  const OmniSensor omni;
  // Sub-resolution motion: the reading moves in steps of the joints' encoders, not smoothly.
  int changes = 0;
  Vec3 last = omni.measure(Vec3(10, 5, 0));
  double worst = 0.0;
  for (int i = 1; i <= 1000; ++i) {
    const Vec3 p(10.0 + 1e-3 * i, 5.0, 0.0);  // 1 mm in 1 µm steps
    const Vec3 m = omni.measure(p);
    worst = std::max(worst, (m - p).norm());
    if (m != last) ++changes;
    last = m;
  }
  EXPECT_GT(changes, 5);    // ~0.055 mm per count at 133 mm links: about 18 changes per mm
  EXPECT_LT(changes, 100);
  EXPECT_GT(worst, 0.01);   // the error is visible...
  EXPECT_LT(worst, 0.25);   // ...and bounded by the encoder resolution
  EXPECT_GT(omni.resolution_mm(), 0.02);
  EXPECT_LT(omni.resolution_mm(), 0.2);
  EXPECT_EQ(omni.unreachable(), 0u);
  (void)omni.measure(Vec3(1000, 0, 0));  // out of reach: reported as is, counted
  EXPECT_EQ(omni.unreachable(), 1u);
}

TEST(ForceLimit, NeverExceededWhateverIsCommanded) {
  SimulatedDevice dev;
  const double lim = dev.force_limit_n();
  EXPECT_DOUBLE_EQ(lim, 3.3);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  const double big = std::numeric_limits<double>::max();
  const std::vector<Vec3> nasty = {Vec3(nan, 0, 0), Vec3(0, inf, 0), Vec3(-inf, inf, nan), Vec3(big, big, big),
                                   Vec3(1e300, -1e300, 0), Vec3(3.3, 0, 0), Vec3(3.3000001, 0, 0),
                                   Vec3(2.0, 2.0, 2.0), Vec3(-1e-320, 0, 0)};
  for (const Vec3& f : nasty) {
    const Vec3 sent = dev.write_force(f);
    EXPECT_TRUE(sent.allFinite());
    EXPECT_LE(sent.norm(), lim) << f.transpose();
    EXPECT_EQ(sent, dev.last_force_n());
  }
  EXPECT_EQ(dev.write_force(Vec3(nan, 1, 1)), Vec3::Zero());
  const Vec3 scaled = dev.write_force(Vec3(30.0, 0, 40.0));
  EXPECT_NEAR(scaled.norm(), lim, 1e-12);
  EXPECT_NEAR(scaled.x() / scaled.z(), 0.75, 1e-12);  // direction kept
  const Vec3 small(0.1, -0.2, 0.3);
  EXPECT_EQ(dev.write_force(small), small);  // below the limit: untouched
  std::mt19937_64 rng(42);
  std::normal_distribution<double> n(0.0, 100.0);
  for (int i = 0; i < 10000; ++i) EXPECT_LE(dev.write_force(Vec3(n(rng), n(rng), n(rng))).norm(), lim);
  EXPECT_LE(dev.counters().max_sent_n, lim);
  EXPECT_GE(dev.counters().non_finite, 4u);
  EXPECT_GT(dev.counters().clamped, 9000u);
}

TEST(ForceLimit, ClampFunctionEdgeCases) {
  EXPECT_EQ(clamp_force(Vec3(1, 0, 0), std::numeric_limits<double>::quiet_NaN()), Vec3::Zero());
  EXPECT_EQ(clamp_force(Vec3(1, 0, 0), -1.0), Vec3::Zero());
  EXPECT_EQ(clamp_force(Vec3(1, 0, 0), 0.0), Vec3::Zero());
  EXPECT_EQ(clamp_force(Vec3::Zero(), 3.3), Vec3::Zero());
}

TEST(ReplayDevice, InterpolatesTheRecordingAtServoTime) {
  predictor::PositionTrack rec{{10.0, 10.1, 10.3}, {Vec3(0, 0, 0), Vec3(10, 0, 0), Vec3(10, 20, 0)}};
  ReplayDevice dev(rec);
  const core::Nanos t0 = std::chrono::seconds(5);  // servo time is unrelated to recording time
  dev.begin_frame(t0);
  EXPECT_EQ(dev.read_position(), Vec3(0, 0, 0));
  dev.begin_frame(t0 + std::chrono::milliseconds(50));
  EXPECT_NEAR((dev.read_position() - Vec3(5, 0, 0)).norm(), 0.0, 1e-9);
  dev.begin_frame(t0 + std::chrono::milliseconds(200));
  EXPECT_NEAR((dev.read_position() - Vec3(10, 10, 0)).norm(), 0.0, 1e-9);
  dev.begin_frame(t0 + std::chrono::seconds(2));
  EXPECT_EQ(dev.read_position(), Vec3(10, 20, 0));  // holds the end
  EXPECT_LE(dev.write_force(Vec3(100, 0, 0)).norm(), 3.3);
  EXPECT_THROW(ReplayDevice(predictor::PositionTrack{}), telementor::InvalidArgument);
  EXPECT_THROW(ReplayDevice(predictor::PositionTrack{{0.0, 0.0}, {Vec3::Zero(), Vec3::Ones()}}), telementor::InvalidArgument);
}

TEST(ReplayDevice, LoopsWhenAsked) {
  ReplayDevice dev(predictor::PositionTrack{{0.0, 1.0}, {Vec3(0, 0, 0), Vec3(10, 0, 0)}}, 3.3, true);
  dev.begin_frame(core::Nanos{0});
  dev.begin_frame(std::chrono::milliseconds(1250));
  EXPECT_NEAR(dev.read_position().x(), 2.5, 1e-9);
}

}  // namespace
