// telementor pair --out and telementor report, on short real sessions (3 s, no VE stations):
// a session whose haptic link never comes up exits 1 with the reason and no figures; a
// good one writes report.md and its five pictures, and `report` recomputes pair's tracking
// RMSE from the logs alone (as for two hrtc run by hand) within 1%.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>

#include "process.hpp"

using namespace telementor::integration;
namespace fs = std::filesystem;

namespace {

std::string telementor() { return binary("tools/telementor").string(); }

std::string pair_command(const std::string& extra) {
  return telementor() + " pair --json --no-ve --duration 3s --skip 1s --delay 20ms --predictor adaptive --configs " +
         source("configs").string() + " --hrtc " + binary("hrtc/hrtc").string() + " " + extra;
}

// Two sites on different session ids: every datagram is dropped as foreign, the link stays
// handshaking, and the 20 mm of the letters the trainee never sees must not become "a result".
TEST(SessionReport, APairWhoseLinkNeverComesUpFails) {
  int rc = -1;
  const std::string out = run_capture(pair_command("--trainee-set network.session_id=12345") + " 2>&1", rc);
  EXPECT_EQ(rc, 1) << out;
  EXPECT_NE(out.find("never came up"), std::string::npos) << out;
  EXPECT_EQ(out.find("tracking_rmse_mm"), std::string::npos) << "figures printed anyway: " << out;
}

TEST(SessionReport, PairWritesPicturesAndReportReproducesItsRmse) {
  const fs::path dir = temp_dir("telementor-session-report");
  int rc = -1;
  const std::string pair_out = run_capture(pair_command("--out " + dir.string()), rc);
  ASSERT_EQ(rc, 0) << pair_out;
  const nlohmann::json pair = nlohmann::json::parse(pair_out);
  EXPECT_EQ(pair["report"].get<std::string>(), (dir / "report.md").string());
  for (const char* file : {"report.md", "tracking.png", "path.png", "forces.png", "link.png", "servo_period.png"}) {
    ASSERT_TRUE(fs::exists(dir / file)) << file;
    EXPECT_GT(fs::file_size(dir / file), 1000u) << file;
  }
  EXPECT_GE(pair["link_up_share"]["trainee"].get<double>(), 0.9);

  // The logs alone, as two hand-run hrtcs leave them (given as files, the report elsewhere).
  const fs::path elsewhere = dir / "again";
  const std::string report_out = run_capture(telementor() + " report --json --no-plot --skip 1s " + (dir / "mentor.csv").string() +
                                                 " " + (dir / "trainee.csv").string() + " --out " + elsewhere.string(),
                                             rc);
  ASSERT_EQ(rc, 0) << report_out;
  const nlohmann::json report = nlohmann::json::parse(report_out);
  for (const char* axis : {"x", "y", "z"}) {
    const double a = pair["tracking_rmse_mm"][axis].get<double>();
    const double b = report["tracking_rmse_mm"][axis].get<double>();
    EXPECT_GT(a, 0.0) << axis;
    EXPECT_LE(std::abs(a - b), 0.01 * a) << axis << ": pair " << a << ", report " << b;
  }
  EXPECT_TRUE(fs::exists(elsewhere / "report.md"));
  fs::remove_all(dir);
}

}  // namespace
