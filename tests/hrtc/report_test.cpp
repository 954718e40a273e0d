#include "telementor/error.hpp"
#include "telementor/hrtc/report.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace telementor;
using namespace telementor::hrtc;

namespace {

predictor::PositionTrack line(double t0, double t1, double dt, const Vec3& offset, double lag_s) {
  predictor::PositionTrack p;
  const auto n = static_cast<int>(std::floor((t1 - t0) / dt + 1e-9));
  for (int i = 0; i <= n; ++i) {
    const double t = t0 + i * dt;
    p.t_s.push_back(t);
    p.position_mm.push_back(Vec3(10.0 * (t - lag_s), std::sin(t - lag_s), 0.0) + offset);
  }
  return p;
}

TEST(Tracking, RmsePerAxisOnTheCommonTimeline) {
  const auto ref = line(100.0, 110.0, 0.001, Vec3::Zero(), 0.0);
  // Another sampling grid, offset in z by 2 mm, lagging by 0.1 s.
  const auto fol = line(101.0, 112.0, 0.0007, Vec3(0, 0, 2.0), 0.1);
  const TrackingResult r = tracking_rmse(ref, fol, 1.0);
  EXPECT_NEAR(r.from_s, 102.0, 1e-9);
  EXPECT_NEAR(r.to_s, 110.0, 1e-6);
  EXPECT_NEAR(r.rmse_mm.x(), 1.0, 1e-3);  // 10 mm/s × 0.1 s
  EXPECT_NEAR(r.rmse_mm.z(), 2.0, 1e-9);
  EXPECT_GT(r.rmse_mm.y(), 0.0);
  EXPECT_LT(r.rmse_mm.y(), 0.1);
  EXPECT_NEAR(static_cast<double>(r.samples), 8000.0, 2.0);
  EXPECT_THROW((void)tracking_rmse(ref, line(200.0, 201.0, 0.01, Vec3::Zero(), 0.0), 0.0), telementor::InvalidArgument);
}

TEST(Report, JsonHasTheFieldsPairReads) {
  SiteReport r;
  r.role = "mentor";
  r.name = "m\"1";
  r.period.p50_us = 1000.0;
  r.overruns = 3;
  r.link.lost = 7;
  const std::string j = to_json(r);
  EXPECT_NE(j.find("\"servo\":{"), std::string::npos);
  EXPECT_NE(j.find("\"period_us\":{\"p50\":1000"), std::string::npos);
  EXPECT_NE(j.find("\"overruns\":3"), std::string::npos);
  EXPECT_NE(j.find("\"lost\":7"), std::string::npos);
  EXPECT_NE(j.find("\"m\\\"1\""), std::string::npos);
  EXPECT_FALSE(to_text(r).empty());
}

}  // namespace
