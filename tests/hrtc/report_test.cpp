#include "telementor/error.hpp"
#include "telementor/hrtc/report.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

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
  r.period.p50 = std::chrono::microseconds(1000);
  r.period.p999 = std::chrono::microseconds(1250);
  r.period.count = 42;
  r.overruns = 3;
  r.link.lost = 7;
  r.delay_ms = std::nan("");
  r.link_json = {{"state", "up"}, {"udp", {{"received", 5}}}};
  const std::string j = to_json(r);
  EXPECT_NE(j.find("\"servo\":{"), std::string::npos);
  EXPECT_NE(j.find("\"period_us\":{\"p50\":1000"), std::string::npos);
  EXPECT_NE(j.find("\"overruns\":3"), std::string::npos);
  EXPECT_NE(j.find("\"lost\":7"), std::string::npos);
  EXPECT_NE(j.find("\"m\\\"1\""), std::string::npos);
  const nlohmann::json p = nlohmann::json::parse(j);
  EXPECT_EQ(p["name"], "m\"1");
  EXPECT_DOUBLE_EQ(p["servo"]["period_us"]["p999"].get<double>(), 1250.0);
  EXPECT_EQ(p["servo"]["period_us"]["count"], 42);
  EXPECT_TRUE(p["link"]["delay_ms"].is_null());  // no figure, not a NaN
  EXPECT_EQ(p["link"]["detail"]["udp"]["received"], 5);
  EXPECT_EQ(p["log"]["dropped"], 0);
  EXPECT_FALSE(to_text(r).empty());
  r.link_json = nullptr;
  EXPECT_FALSE(nlohmann::json::parse(to_json(r))["link"].contains("detail"));
}

TEST(Report, StabilityLineNamesClampedTicksAndAnOscillation) {
  SiteReport r;
  r.name = "trainee";
  r.device_counters.clamped = 204;
  r.passivity = "tdpa";
  r.energy.in_mj = Vec3(1.0, 2.0, 3.0);
  r.energy.observer_min_mj = -0.25;
  r.oscillation.detected = true;
  r.oscillation.band_rms_n = 0.9;
  r.oscillation.dominant_hz = 8.5;
  r.oscillation.blocks_over = 12;
  r.oscillation_threshold_n = 0.3;
  const nlohmann::json j = nlohmann::json::parse(to_json(r));
  EXPECT_EQ(j["passivity"]["in_mj"], 6.0);
  EXPECT_EQ(j["oscillation"]["detected"], true);
  const std::string line = stability_line(j);
  EXPECT_EQ(line.rfind("trainee: 204 clamped ticks; OSCILLATION", 0), 0u) << line;
  EXPECT_NE(line.find("peak 0.9 N at 8.5 Hz"), std::string::npos) << line;
  EXPECT_NE(line.find("observer min -0.25 mJ"), std::string::npos) << line;
  EXPECT_NE(to_text(r).find(line), std::string::npos);
  // An older hrtc's stats (no passivity, no oscillation) still give a line, with "-".
  EXPECT_EQ(stability_line(nlohmann::json{{"name", "m"}, {"device", {{"clamped", 0}}}})
                .rfind("m: 0 clamped ticks; oscillation - (force RMS - N", 0),
            0u);
}

}  // namespace
