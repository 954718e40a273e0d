// The CLI's bad-input contract: one clear message naming the file, line and column (or the
// flag), a non-zero exit, and no output file left behind as if all were well.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;

struct Result {
  int exit_code = -1;
  std::string output;  // stdout and stderr
};

// Any command line, stdout and stderr together.
Result run_command(const std::string& command) {
  const std::string cmd = command + " 2>&1";
  Result r;
  FILE* pipe = popen(cmd.c_str(), "r");
  if (pipe == nullptr) return r;
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), buf.size(), pipe) != nullptr) r.output += buf.data();
  const int status = pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

Result run(const std::string& args) { return run_command(std::string(TELEMENTOR_BINARY_DIR) + "/tools/telementor " + args); }

fs::path write_file(const std::string& name, const std::string& text) {
  const fs::path p = fs::temp_directory_path() / ("telementor_cli_errors_" + name);
  std::ofstream(p) << text;
  return p;
}

TEST(CliErrors, NonNumericCellNamesFileLineAndColumn) {
  const fs::path in = write_file("nonnumeric.csv", "t,x,y,z\n0,1,2,3\n0.001,1,abc,3\n");
  const Result r = run("estimate --method kf4 -i " + in.string() + " -o /tmp/telementor_cli_errors_out.csv");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find(in.string()), std::string::npos) << r.output;
  EXPECT_NE(r.output.find(":3"), std::string::npos) << r.output;  // line 3
  EXPECT_NE(r.output.find("y"), std::string::npos) << r.output;   // the column
}

TEST(CliErrors, NonIncreasingTimeIsRefused) {
  const fs::path in = write_file("time.csv", "t,x,y,z\n0,1,2,3\n0,1,2,3\n");
  const Result r = run("estimate --method kf4 -i " + in.string() + " -o /tmp/telementor_cli_errors_out.csv");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find(in.string()), std::string::npos) << r.output;
}

TEST(CliErrors, MissingColumnIsNamed) {
  const fs::path in = write_file("missing.csv", "t,x,y\n0,1,2\n");
  const Result r = run("estimate --method kf4 -i " + in.string() + " -o /tmp/telementor_cli_errors_out.csv");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("z"), std::string::npos) << r.output;
}

TEST(CliErrors, EmptyFileIsRefused) {
  const fs::path in = write_file("empty.csv", "");
  const Result r = run("estimate --method kf4 -i " + in.string() + " -o /tmp/telementor_cli_errors_out.csv");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find(in.string()), std::string::npos) << r.output;
}

TEST(CliErrors, UnknownMethodNamesTheFlag) {
  const fs::path in = write_file("ok.csv", "t,x,y,z\n0,1,2,3\n0.001,1,2,3\n");
  const Result r = run("estimate --method kalman9 -i " + in.string() + " -o /tmp/telementor_cli_errors_out.csv");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("--method"), std::string::npos) << r.output;
}

TEST(CliErrors, BadViaSyntaxNamesTheFlag) {
  const Result r = run("trajectory --via \"0,0,0@0;1,2@0.5\" -o /tmp/telementor_cli_errors_traj.csv");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("--via"), std::string::npos) << r.output;
}

TEST(CliErrors, UnknownFlagFails) {
  const Result r = run("estimate-bench --no-such-flag");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("no-such-flag"), std::string::npos) << r.output;
}

TEST(CliErrors, EverySubcommandHasHelp) {
  for (const char* sub : {"trajectory", "estimate", "estimate-bench", "channel", "pair", "sweep", "keygen", "keycheck"}) {
    const Result r = run(std::string(sub) + " --help");
    EXPECT_EQ(r.exit_code, 0) << sub;
    EXPECT_NE(r.output.find("Usage"), std::string::npos) << sub << ": " << r.output;
  }
}

}  // namespace

// One duration rule everywhere (core/duration.hpp): a bare number is refused before anything
// runs, and so are negative and non-finite values, with the flag named.
TEST(CliErrors, DurationsWithoutAUnitAreRefusedEverywhere) {
  struct Case {
    std::string args, flag;
  };
  for (const Case& c : std::vector<Case>{{"pair --delay 80 --duration 5s", "--delay"},
                                         {"pair --duration 5", "--duration"},
                                         {"pair --jitter -3ms", "--jitter"},
                                         {"sweep --delays 80", "--delays"},
                                         {"sweep --delays 10:100:10", "--delays start"},
                                         {"sweep --margin 1", "--margin"},
                                         {"channel --duration 3", "--duration"}}) {
    const Result r = run(c.args);
    EXPECT_EQ(r.exit_code, 2) << c.args << "\n" << r.output;
    EXPECT_NE(r.output.find(c.flag + ":"), std::string::npos) << c.args << "\n" << r.output;
  }
}

TEST(CliErrors, HrtcRefusesNegativeNonFiniteAndBareDurations) {
  const std::string hrtc = std::string(TELEMENTOR_BINARY_DIR) + "/hrtc/hrtc --solo --duration ";
  for (const char* bad : {"-3s", "nan", "3", "inf"}) {
    const Result r = run_command(hrtc + bad);
    EXPECT_EQ(r.exit_code, 2) << bad << "\n" << r.output;
    EXPECT_NE(r.output.find("hrtc: --duration: "), std::string::npos) << bad << "\n" << r.output;
  }
}

// servo.realtime_policy, on a refusal every host makes (a CPU it does not have): enforce stops
// the hrtc at start with one line and exit 1; best_effort runs and reports the refusal.
TEST(CliErrors, HrtcEnforcesItsRealtimePolicy) {
  const std::string hrtc = std::string(TELEMENTOR_BINARY_DIR) +
                           "/hrtc/hrtc --solo --duration 0.3s --set network.ve_listen='\"\"' --set servo.cpu=1023 "
                           "--set servo.lock_memory=false ";
  Result r = run_command(hrtc + "--set servo.realtime_policy=enforce");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("hrtc: mentor: servo thread: real-time set-up refused (realtime_policy enforce): cpu 1023: "
                          "Invalid argument\n"),
            std::string::npos)
      << r.output;
  const fs::path stats = fs::temp_directory_path() / "telementor_cli_errors_realtime.json";
  fs::remove(stats);
  r = run_command(hrtc + "--stats-json " + stats.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("mentor: realtime_policy best_effort: refused cpu 1023: Invalid argument"), std::string::npos)
      << r.output;
  std::ifstream in(stats);
  std::stringstream text;
  text << in.rdbuf();
  for (const char* part : {"\"realtime\":{", "\"policy\":\"best_effort\"", "\"granted\":false",
                           "\"refused\":\"cpu 1023: Invalid argument\""})
    EXPECT_NE(text.str().find(part), std::string::npos) << part << " not in " << text.str();
}
