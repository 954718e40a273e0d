// telementor pair end to end: two hrtc processes over UDP on 127.0.0.1 with 50 ± 10 ms
// delay and 2% loss on each direction; the trainee must follow the mentor, better with the
// adaptive predictor than with none.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "process.hpp"

using namespace telementor::integration;

namespace {

nlohmann::json pair(const std::string& predictor) {
  const std::string cmd = binary("tools/telementor").string() + " pair --json --duration 7s --skip 2s" +
                          " --delay 50ms --jitter 10ms --loss 2% --predictor " + predictor +
                          " --configs " + source("configs").string() +
                          " --hrtc " + binary("hrtc/hrtc").string();
  int rc = -1;
  const std::string out = run_capture(cmd, rc);
  EXPECT_EQ(rc, 0) << cmd << "\n" << out;
  return nlohmann::json::parse(out);
}

double sum_rmse(const nlohmann::json& j) {
  const auto& r = j["tracking_rmse_mm"];
  return r["x"].get<double>() + r["y"].get<double>() + r["z"].get<double>();
}

void expect_sane(const nlohmann::json& j) {
  for (const char* site : {"mentor", "trainee"}) {
    const nlohmann::json& s = j[site];
    EXPECT_GT(s["servo"]["ticks"].get<std::uint64_t>(), 3000u) << site;
    EXPECT_GT(s["link"]["received"].get<std::uint64_t>(), 1000u) << site;
    EXPECT_LE(s["device"]["max_sent_n"].get<double>(), s["device"]["force_limit_n"].get<double>());
  }
  // 2 % random loss each way over thousands of samples: some must be missing.
  EXPECT_GT(j["mentor"]["link"]["lost"].get<std::uint64_t>() + j["trainee"]["link"]["lost"].get<std::uint64_t>(), 0u);
}

TEST(Pair, TraineeFollowsTheMentor) {
  const nlohmann::json none = pair("none");
  expect_sane(none);
  RecordProperty("rmse_none_mm", std::to_string(sum_rmse(none)));
  // The letters are 40 mm tall: a trainee that did not follow would be off by tens of mm.
  for (const char* axis : {"x", "y", "z"}) EXPECT_LT(none["tracking_rmse_mm"][axis].get<double>(), 10.0) << axis;
  EXPECT_EQ(none["trainee"]["device"]["clamped"].get<std::uint64_t>(), 0u) << "the trainee was not tracking smoothly";
}

// The delay compensation pays off inside the closed two-site loop (band-limited prediction
// and the playout-delay gain schedule keep it stable: docs/telementoring.md).
TEST(Pair, AdaptiveBeatsNone) {
  const nlohmann::json adaptive = pair("adaptive");
  const nlohmann::json none = pair("none");
  expect_sane(adaptive);
  RecordProperty("rmse_adaptive_mm", std::to_string(sum_rmse(adaptive)));
  RecordProperty("rmse_none_mm", std::to_string(sum_rmse(none)));
  EXPECT_LT(sum_rmse(adaptive), sum_rmse(none)) << adaptive["tracking_rmse_mm"] << " vs " << none["tracking_rmse_mm"];
  // A stable loop never needs the clamp; an unstable one lives on it.
  EXPECT_EQ(adaptive["trainee"]["device"]["clamped"].get<std::uint64_t>(), 0u);
  EXPECT_EQ(adaptive["mentor"]["device"]["clamped"].get<std::uint64_t>(), 0u);
}

}  // namespace
