#include "telementor/error.hpp"
#include "telementor/hrtc/hand.hpp"

#include <gtest/gtest.h>

using namespace telementor;
using namespace telementor::hrtc;

namespace {

TEST(StrokePath, PassesThroughItsViaPointsOnTime) {
  StrokePath path({Vec3(0, 0, 0), Vec3(10, 0, 0), Vec3(10, 20, 5)}, {0.5, 1.0}, false);
  EXPECT_DOUBLE_EQ(path.duration_s(), 1.5);
  EXPECT_NEAR((path.at(0.0).position_mm - Vec3(0, 0, 0)).norm(), 0.0, 1e-9);
  EXPECT_NEAR((path.at(0.5).position_mm - Vec3(10, 0, 0)).norm(), 0.0, 1e-9);
  EXPECT_NEAR((path.at(1.5).position_mm - Vec3(10, 20, 5)).norm(), 0.0, 1e-9);
  EXPECT_NEAR(path.at(0.0).velocity_mm_s.norm(), 0.0, 1e-9);  // at rest at the ends
  EXPECT_NEAR(path.at(1.5).velocity_mm_s.norm(), 0.0, 1e-9);
  EXPECT_NEAR((path.at(2.0).position_mm - Vec3(10, 20, 5)).norm(), 0.0, 1e-9);  // holds the end
  // Velocity is the derivative of position.
  const double h = 1e-6;
  const Vec3 fd = (path.at(0.8 + h).position_mm - path.at(0.8 - h).position_mm) / (2 * h);
  EXPECT_NEAR((fd - path.at(0.8).velocity_mm_s).norm(), 0.0, 1e-4);
  EXPECT_THROW(StrokePath({Vec3::Zero()}, {}), telementor::InvalidArgument);
  EXPECT_THROW(StrokePath({Vec3::Zero(), Vec3::Ones()}, {0.0}), telementor::InvalidArgument);
}

TEST(StrokePath, RepeatsAfterItsLastPoint) {
  StrokePath path({Vec3(0, 0, 0), Vec3(10, 0, 0), Vec3(0, 0, 0)}, {0.5, 0.5}, true);
  EXPECT_NEAR(path.at(1.25).position_mm.x(), path.at(0.25).position_mm.x(), 1e-9);
}

TEST(LettersScript, WritesKnownLettersInsideTheWorkspaceAndRejectsOthers) {
  const StrokePath s = letters_script("HI", 40.0, 80.0, 10.0);
  EXPECT_GT(s.duration_s(), 1.0);
  const Workspace ws;
  double max_speed = 0.0;
  for (double t = 0; t < s.duration_s(); t += 0.001) {
    const PathPoint p = s.at(t);
    EXPECT_TRUE(ws.contains(p.position_mm)) << t;
    max_speed = std::max(max_speed, p.velocity_mm_s.norm());
  }
  EXPECT_GT(max_speed, 80.0);
  EXPECT_LT(max_speed, 600.0);
  // Continuous at the repeat.
  EXPECT_NEAR((s.at(0.0).position_mm - s.at(s.duration_s() - 1e-9).position_mm).norm(), 0.0, 1e-6);
  EXPECT_THROW((void)letters_script("Q"), telementor::InvalidArgument);
  EXPECT_THROW((void)letters_script(""), telementor::InvalidArgument);
}

TEST(Hand, ImpedanceForceAndStartTime) {
  auto path = std::make_shared<StrokePath>(std::vector<Vec3>{Vec3(0, 0, 0), Vec3(10, 0, 0)},
                                           std::vector<double>{1.0}, false);
  Hand hand(path, {0.5, 0.004, 15.0});
  hand.start(100.0);  // the script starts at servo time 100 s
  const Vec3 f = hand.force_n(100.5, Vec3(4, 1, 0), Vec3(2, 0, 0));
  const PathPoint ref = path->at(0.5);
  const Vec3 expect = 0.5 * (ref.position_mm - Vec3(4, 1, 0)) + 0.004 * (ref.velocity_mm_s - Vec3(2, 0, 0));
  EXPECT_NEAR((f - expect).norm(), 0.0, 1e-12);
  EXPECT_LE(hand.force_n(100.5, Vec3(1000, 0, 0), Vec3::Zero()).norm(), 15.0 + 1e-12);
}

TEST(TransformedPath, ScalesOffsetsAndLags) {
  auto base = std::make_shared<StrokePath>(std::vector<Vec3>{Vec3(0, 0, 0), Vec3(10, 0, 0)},
                                           std::vector<double>{1.0}, false);
  TransformedPath t(base, Vec3(0, 2, 0), 1.1, 0.1);
  EXPECT_NEAR((t.at(0.6).position_mm - (1.1 * base->at(0.5).position_mm + Vec3(0, 2, 0))).norm(), 0.0, 1e-12);
  EXPECT_NEAR((t.at(0.6).velocity_mm_s - 1.1 * base->at(0.5).velocity_mm_s).norm(), 0.0, 1e-12);
}

TEST(SampledPath, InterpolatesAndRepeats) {
  SampledPath p(predictor::PositionTrack{{1.0, 2.0}, {Vec3(0, 0, 0), Vec3(10, 0, 0)}}, true);
  EXPECT_NEAR(p.at(0.5).position_mm.x(), 5.0, 1e-12);
  EXPECT_NEAR(p.at(0.5).velocity_mm_s.x(), 10.0, 1e-12);
  EXPECT_NEAR(p.at(1.5).position_mm.x(), 5.0, 1e-12);
}

}  // namespace
