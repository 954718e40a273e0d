// Issue 12's bad inputs, on the real programs: `telementor identify`, `telementor hardness`
// and `telementor render-session` given a holding point off the stylus, a stiffness above
// k_max or not positive, an unknown method, a stylus length of zero, a recorded CSV with
// missing columns, non-increasing t or too few periods of the excitation. Each must give one
// line naming the file:line:key or the flag, exit 2 (bad input), and write nothing: the
// output directory is not even created. Start-up refusals only: no loop runs.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "process.hpp"

namespace fs = std::filesystem;
using namespace telementor::integration;

namespace {

std::string cli() { return binary("tools/telementor").string(); }

std::size_t lines_of(const std::string& s) {
  std::size_t n = 0;
  for (std::size_t i = 0; i < s.size(); ++i)
    if (s[i] == '\n' || i + 1 == s.size()) ++n;
  return n;
}

class BadInput : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = temp_dir("telementor-badinput"); }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  fs::path write(const std::string& name, const std::string& text) const {
    const fs::path p = dir_ / name;
    std::ofstream(p) << text;
    return p;
  }
  fs::path out() const { return dir_ / "out"; }

  // `args` after the program; `needles` must all be in the one line of output.
  void expect_refused(const std::string& args, const std::vector<std::string>& needles) const {
    SCOPED_TRACE(args);
    int rc = 0;
    const std::string output = run_capture("timeout -s KILL 20 " + cli() + " " + args + " 2>&1 < /dev/null", rc);
    EXPECT_EQ(rc, 2) << output;
    EXPECT_EQ(lines_of(output), 1u) << output;
    for (const std::string& n : needles) EXPECT_NE(output.find(n), std::string::npos) << "no '" << n << "' in: " << output;
    EXPECT_FALSE(fs::exists(out())) << "wrote into " << out() << " on bad input";
  }
  std::string hardness(const std::string& more) const { return "hardness --no-plot --out " + out().string() + " " + more; }
  std::string live(const std::string& more) const {
    return "render-session --no-stdin --duration 1s --out " + (out() / "live.csv").string() + " " + more;
  }

  fs::path dir_;
};

// A config with one bad line; the error must name the file, that line and the key.
std::string config_with(const std::string& section, const std::string& line) { return "description: bad input\n" + section + ":\n  " + line + "\n"; }

TEST_F(BadInput, AHoldingPointOffTheStylus) {
  const fs::path c = write("holding.yaml", config_with("users", "holding_mm: [50, 200]"));
  expect_refused(hardness("--config " + c.string()), {c.string() + ":3", "users.holding_mm", "off the stylus"});
  expect_refused(live("--config " + c.string()), {c.string() + ":3", "users.holding_mm"});
  expect_refused(live("--holding-mm 200"), {"--holding-mm", "off the stylus"});
  expect_refused(live("--holding-mm -5"), {"--holding-mm", "off the stylus"});
  expect_refused(live("--holding-mm 120"), {"holding", "Case I"});  // on it, but no room beyond for Case I taps
}

TEST_F(BadInput, AStiffnessAboveKmaxOrNotPositive) {
  const fs::path high = write("high.yaml", config_with("study", "stiffness_n_mm: [0.1, 1.5]"));
  expect_refused(hardness("--config " + high.string()), {high.string() + ":3", "study.stiffness_n_mm", "k_max"});
  const fs::path zero = write("zero.yaml", config_with("study", "stiffness_n_mm: [0.0, 0.3]"));
  expect_refused(hardness("--config " + zero.string()), {zero.string() + ":3", "study.stiffness_n_mm", "> 0"});
  const fs::path neg = write("negative.yaml", config_with("study", "stiffness_n_mm: [-0.2]"));
  expect_refused(hardness("--config " + neg.string()), {neg.string() + ":3", "study.stiffness_n_mm"});
  expect_refused(live("--stiffness 1.5"), {"--stiffness", "k_max"});
  expect_refused(live("--stiffness 0"), {"--stiffness", "> 0"});
  expect_refused(live("--stiffness -0.3"), {"--stiffness", "> 0"});
  // k_max at the distal-stage centre lowered below the level asked for.
  expect_refused(live("--stiffness 0.7 --set device.linear_stiffness_n_mm=0.65"), {"--stiffness", "k_max", "0.650"});
}

TEST_F(BadInput, AnUnknownMethod) {
  const fs::path c = write("method.yaml", config_with("study", "methods: [none, telepathy]"));
  expect_refused(hardness("--config " + c.string()), {c.string() + ":3", "study.methods", "telepathy", "variable-stiffness"});
  expect_refused(hardness("--methods none,telepathy"), {"--methods", "telepathy"});
  expect_refused(live("--method telepathy"), {"--method", "telepathy", "fixed-origin"});
  expect_refused(live("--switch 500ms:telepathy"), {"--switch", "telepathy"});
  expect_refused(live("--switch 500:direct"), {"--switch", "no unit"});
  expect_refused(live("--switch 2s:direct"), {"--switch", "after the end"});
}

TEST_F(BadInput, AStylusLengthOfZero) {
  const fs::path c = write("stylus.yaml", config_with("scene", "stylus_length_mm: 0"));
  expect_refused(hardness("--config " + c.string()), {c.string() + ":3", "scene.stylus_length_mm"});
  expect_refused("identify --config " + c.string(), {c.string() + ":3", "scene.stylus_length_mm"});
  expect_refused(live("--config " + c.string()), {c.string() + ":3", "scene.stylus_length_mm"});
  expect_refused(live("--set scene.stylus_length_mm=0"), {"--set scene.stylus_length_mm=0"});
}

// Recorded excitations for `identify --csv`: a 2 Hz sine of torque and its angle.
std::string excitation(double seconds, bool increasing = true, bool angle = true) {
  std::string s = angle ? "t,torque,angle\n" : "t,torque\n";
  for (int i = 0; i < static_cast<int>(seconds * 1000); ++i) {
    const double t = increasing || i != 500 ? i * 1e-3 : 0.2;
    s += std::to_string(t) + "," + std::to_string(0.05 * std::sin(2 * 3.14159265 * 2.0 * t));
    if (angle) s += "," + std::to_string(0.01 * std::sin(2 * 3.14159265 * 2.0 * t - 0.3));
    s += "\n";
  }
  return s;
}

TEST_F(BadInput, ARecordedCsvWithMissingColumns) {
  const fs::path f = write("no_angle.csv", excitation(20.0, true, false));
  expect_refused("identify --csv 1:" + f.string(), {f.string(), "angle"});
}

TEST_F(BadInput, ARecordedCsvWhoseTimeDoesNotIncrease) {
  const fs::path f = write("time.csv", excitation(20.0, false));
  // Row 501 of the data is line 502 of the file.
  expect_refused("identify --csv 1:" + f.string(), {f.string() + ":502", "t", "increase"});
}

TEST_F(BadInput, TooFewPeriodsOfTheExcitation) {
  const fs::path f = write("short.csv", excitation(11.0));  // 1 s = 2 periods after the 10 s settle
  expect_refused("identify --csv 1:" + f.string(), {f.string(), "too few periods"});
  expect_refused("identify --csv 3:" + f.string(), {"--csv", "JOINT"});
}

}  // namespace
