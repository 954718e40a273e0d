// `telementor render-session` for real: a 1.5 s live session at 1 kHz, one stdin command, one
// bad stdin line and one scheduled switch. The report and the CSV must agree (one row per
// tick, the header the docs give), the stdin command and the schedule must show in the
// method column at the right times, the force sent never exceeds the device's limit, and
// no partial file is left behind. Nothing here is judged on timing.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "process.hpp"

namespace fs = std::filesystem;
using namespace telementor::integration;

namespace {

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream s(line);
  for (std::string f; std::getline(s, f, ',');) out.push_back(f);
  return out;
}

TEST(RenderSession, LogsEveryTickAndSwitchesByStdinAndBySchedule) {
  const fs::path dir = temp_dir("telementor-live");
  const fs::path csv = dir / "live.csv";
  int rc = -1;
  const std::string out = run_capture("printf 'method fixed-origin\\nmethod telepathy\\n' | timeout -s KILL 30 " +
                                          binary("tools/telementor").string() +
                                          " render-session --duration 1500ms --tap-period 250ms --stiffness 0.4 --switch 1s:direct"
                                          " --json --out " + csv.string(),
                                      rc);
  ASSERT_EQ(rc, 0) << out;
  const nlohmann::json j = nlohmann::json::parse(out);
  EXPECT_EQ(j["taps"], 6);  // at 125, 375, ..., 1375 ms of session time
  EXPECT_EQ(j["taps_without_contact"], 0);
  EXPECT_EQ(j["commands"]["accepted"], 1);
  EXPECT_EQ(j["commands"]["refused"], 1);
  EXPECT_EQ(j["rows_dropped"], 0);
  EXPECT_EQ(j["rows"], j["ticks"]);
  EXPECT_EQ(j["method_at_end"], "direct");
  EXPECT_LE(j["peak_sent_force_n"].get<double>(), j["force_limit_n"].get<double>());
  EXPECT_GT(j["period_us"]["count"].get<int>(), 0);
  EXPECT_FALSE(fs::exists(dir / "live.csv.part"));

  std::ifstream f(csv);
  std::string line;
  ASSERT_TRUE(std::getline(f, line));
  EXPECT_EQ(line,
            "t_s,tick,tap,method,case,contact,hp_force_x_n,hp_force_y_n,hp_force_z_n,hp_torque_x_nm,hp_torque_y_nm,hp_torque_z_nm,"
            "depth_mm,k_commanded_n_mm,k_max_n_mm,k_clamped,wrench_clamped,sent_force_n,sent_torque_nm");
  std::uint64_t rows = 0, contact = 0, fixed_origin = 0;
  double last_t = -1.0;
  bool after_fixed = false;
  while (std::getline(f, line)) {
    const std::vector<std::string> c = split(line);
    ASSERT_EQ(c.size(), 19u) << line;
    const double t = std::stod(c[0]);
    EXPECT_GT(t, last_t) << line;
    last_t = t;
    EXPECT_EQ(std::stoull(c[1]), rows) << line;
    const std::string& method = c[3];
    if (t >= 1.0) {
      EXPECT_EQ(method, "direct") << line;
    } else if (method == "fixed-origin") {
      after_fixed = true;
      ++fixed_origin;
    } else {
      EXPECT_EQ(method, "none") << line;
      EXPECT_FALSE(after_fixed) << "back to none after the stdin command: " << line;
    }
    if (c[5] == "1") {
      ++contact;
      EXPECT_TRUE(c[4] == "1" || c[4] == "2") << line;
      EXPECT_GT(std::stod(c[12]), 0.0) << line;  // depth
    }
    EXPECT_LE(std::stod(c[17]), j["force_limit_n"].get<double>() + 1e-6) << line;
    ++rows;
  }
  EXPECT_EQ(rows, j["ticks"].get<std::uint64_t>());
  EXPECT_GT(fixed_origin, 0u) << "the stdin command never showed before the 1 s switch";
  EXPECT_GT(contact, 6u * 10u);
  std::error_code ec;
  fs::remove_all(dir, ec);
}

}  // namespace
