// The CLI's bad-input contract: one clear message naming the file, line and column (or the
// flag), a non-zero exit, and no output file left behind as if all were well.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <algorithm>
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

TEST(CliErrors, SweepSetsOnlyThePredictorItModelsAndChecksItAsTheConfigDoes) {
  const std::string base = "sweep --delays 50ms --duration 1s --methods auto --runs 1 --no-plot ";
  struct Case {
    const char* set;
    const char* says;
  };
  for (const Case& c : {Case{"network.peer=1.2.3.4:5", "predictor.* keys only"},
                        Case{"predictor.method=kf4", "--methods"},
                        Case{"predictor.bandwidth_hz=2", "no band limit"},
                        Case{"predictor.auto.settle_s=-1", "predictor.auto.settle_s: must be in [0, 60] s"},
                        Case{"predictor.auto.initial=auto", "predictor.auto.initial"},
                        Case{"predictor.auto.settle", "expected key=value"}}) {
    const Result r = run(base + "--set " + c.set);
    EXPECT_EQ(r.exit_code, 2) << c.set << ": " << r.output;
    EXPECT_NE(r.output.find(c.says), std::string::npos) << c.set << ": " << r.output;
  }
  // A setting that is taken changes auto's figures, and nothing else's.
  const Result plain = run(base + "--json");
  const Result set = run(base + "--json --set predictor.auto.forgetting_s=0.05 --set predictor.auto.initial=none");
  ASSERT_EQ(plain.exit_code, 0) << plain.output;
  ASSERT_EQ(set.exit_code, 0) << set.output;
  EXPECT_NE(plain.output, set.output);
}

TEST(CliErrors, UnknownFlagFails) {
  const Result r = run("estimate-bench --no-such-flag");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("no-such-flag"), std::string::npos) << r.output;
}

TEST(CliErrors, EverySubcommandHasHelp) {
  for (const char* sub : {"trajectory", "estimate", "estimate-bench", "channel", "pair", "sweep", "keygen", "keycheck", "rt-check"}) {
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
                                         {"channel --duration 3", "--duration"},
                                         {"rt-check --duration 3", "--duration"},
                                         {"rt-check --period 1", "--period"}}) {
    const Result r = run(c.args);
    EXPECT_EQ(r.exit_code, 2) << c.args << "\n" << r.output;
    EXPECT_NE(r.output.find(c.flag + ":"), std::string::npos) << c.args << "\n" << r.output;
  }
}

// rt-check measures and says it in one line, whatever this host can do (the verdict itself is
// tests/hrtc/host_baseline_test.cpp's); --require is the exit code of that verdict.
TEST(CliErrors, RtCheckSaysInOneLineWhetherTheHostHoldsTheRate) {
  const Result r = run("rt-check --duration 200ms --priority 10");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  const bool holds = r.output.rfind("host holds 1000 Hz: bare-loop period p99 ", 0) == 0;
  EXPECT_TRUE(holds || r.output.rfind("host cannot hold 1000 Hz: bare-loop period p99 ", 0) == 0) << r.output;
  EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
  const Result strict = run("rt-check --duration 200ms --priority 10 --require");
  EXPECT_TRUE(strict.exit_code == 0 || strict.exit_code == 1) << strict.output;
  EXPECT_EQ(strict.exit_code == 0, strict.output.rfind("host holds", 0) == 0) << strict.output;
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

// One exit-code table (0 ok, 1 run-time failure, 2 usage or input), CLI11's own codes
// included, and every message naming the program once.
TEST(CliErrors, ParseErrorsExitTwoNamingTheProgramOnce) {
  for (const char* args : {"estimate-bench --no-such-flag", "pair --bogus", "sweep --runs", "estimate --method",
                           "", "no-such-subcommand", "report"}) {
    const Result r = run(args);
    EXPECT_EQ(r.exit_code, 2) << args << "\n" << r.output;
    EXPECT_EQ(r.output.rfind("telementor", 0), 0u) << args << "\n" << r.output;
    EXPECT_EQ(r.output.find("telementor", 1), r.output.find("(see 'telementor") + 6) << "named twice: " << r.output;
    EXPECT_EQ(r.output.find("error: "), std::string::npos) << r.output;
  }
  const Result hrtc = run_command(std::string(TELEMENTOR_BINARY_DIR) + "/hrtc/hrtc --no-such-flag");
  EXPECT_EQ(hrtc.exit_code, 2) << hrtc.output;
  EXPECT_EQ(hrtc.output.rfind("hrtc: ", 0), 0u) << hrtc.output;
}

TEST(CliErrors, RunTimeFailuresExitOneAndNameTheSubcommandOnce) {
  // The sweep runs (a fraction of a second), then cannot write its results.
  const Result r = run("sweep --out /proc/no/such/dir --delays 10ms --duration 1s --methods none --runs 1 --no-plot");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  const std::size_t at = r.output.find("telementor sweep: ");
  ASSERT_NE(at, std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("sweep: ", at + 18), std::string::npos) << "prefix doubled: " << r.output;
}

TEST(CliErrors, EveryHelpShowsDefaultsAndAnExample) {
  for (const char* sub : {"pair", "report", "sweep", "channel", "estimate", "trajectory"}) {
    const Result r = run(std::string(sub) + " --help");
    EXPECT_EQ(r.exit_code, 0) << sub;
    EXPECT_NE(r.output.find("Example"), std::string::npos) << sub << ": " << r.output;
  }
  EXPECT_NE(run("pair --help").output.find("--duration TEXT=20s"), std::string::npos);
  EXPECT_NE(run("pair --help").output.find("auto"), std::string::npos);
  const Result hrtc = run_command(std::string(TELEMENTOR_BINARY_DIR) + "/hrtc/hrtc --help");
  EXPECT_EQ(hrtc.exit_code, 0);
  EXPECT_NE(hrtc.output.find("auto"), std::string::npos) << hrtc.output;
  EXPECT_NE(hrtc.output.find("Example"), std::string::npos) << hrtc.output;
}

// An output naming an input (by another path, too) is refused before anything is written.
TEST(CliErrors, AnOutputNamingAnInputIsRefused) {
  const std::string text = "t,x,y,z\n0,1,2,3\n0.01,1,2,3\n0.02,1,2,3\n";
  const fs::path in = write_file("in_is_out.csv", text);
  const std::string other_path = in.parent_path().string() + "/./" + in.filename().string();
  Result r = run("estimate --method kf4 -i " + in.string() + " -o " + other_path);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("-o: "), std::string::npos) << r.output;
  std::ifstream back(in);
  std::stringstream now;
  now << back.rdbuf();
  EXPECT_EQ(now.str(), text) << "the input was touched";
  r = run("trajectory --via \"0,0,0@0;1,2,3@0.5\" -o " + in.string() + " --truth " + other_path);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--truth: "), std::string::npos) << r.output;
  const fs::path dir = fs::temp_directory_path() / "telementor_cli_errors_sweep_in";
  fs::create_directories(dir);
  std::ofstream(dir / "sweep.csv") << text;
  r = run("sweep --trajectory " + (dir / "sweep.csv").string() + " --out " + dir.string() + " --delays 10ms --no-plot");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--out: "), std::string::npos) << r.output;
}

// Chapter 4's subcommands: a bad stick-on-ball config is named by file, line and key, and the
// study never writes over the config it reads.
TEST(CliErrors, HardnessAndIdentifyNameTheConfigsFileLineAndKey) {
  const fs::path bad = write_file("stick_bad.yaml", "scene:\n  stylus_length_mm: 130\ndevice:\n  mass_kg: [0.2, -1, 0.2]\n");
  for (const std::string& sub : {"hardness --no-plot --out " + (fs::temp_directory_path() / "telementor_cli_errors_h").string(),
                                std::string("identify")}) {
    const Result r = run(sub + " --config " + bad.string());
    EXPECT_EQ(r.exit_code, 2) << sub << ": " << r.output;
    EXPECT_NE(r.output.find(bad.string() + ":4"), std::string::npos) << sub << ": " << r.output;
    EXPECT_NE(r.output.find("mass_kg"), std::string::npos) << sub << ": " << r.output;
  }
  const fs::path dir = fs::temp_directory_path() / "telementor_cli_errors_hardness_in";
  fs::create_directories(dir);
  const std::string yaml = "description: mine\n";
  std::ofstream(dir / "summary.json") << yaml;
  const Result r = run("hardness --no-plot --config " + (dir / "summary.json").string() + " --out " + dir.string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--out: "), std::string::npos) << r.output;
  std::ifstream back(dir / "summary.json");
  std::stringstream now;
  now << back.rdbuf();
  EXPECT_EQ(now.str(), yaml) << "the config was overwritten";
}

// pair checks everything it can before it starts a process: no hrtc output, no run directory.
TEST(CliErrors, PairChecksItsArgumentsBeforeStartingAnything) {
  const fs::path tmp = fs::temp_directory_path() / "telementor_cli_errors_pair_tmp";
  fs::remove_all(tmp);
  fs::create_directories(tmp);
  for (const char* args : {"--predictor bogus", "--mentor-set servo.rate_hz=-5", "--trainee-set nosuchkey=1",
                           "--script nosuch", "--configs /nonexistent"}) {
    const Result r = run_command("TMPDIR=" + tmp.string() + " " + std::string(TELEMENTOR_BINARY_DIR) +
                                 "/tools/telementor pair --no-ve --duration 3s " + args);
    EXPECT_EQ(r.exit_code, 2) << args << "\n" << r.output;
    EXPECT_EQ(r.output.find("pair: mentor"), std::string::npos) << "a session started: " << r.output;
    EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << "one line: " << r.output;
  }
  EXPECT_TRUE(fs::is_empty(tmp)) << "a run directory was left in " << tmp;
  fs::remove_all(tmp);
}

TEST(CliErrors, ReportRefusesWhatIsNotASession) {
  Result r = run("report /nonexistent/dir");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  const fs::path bad = write_file("report_bad.csv", "t,x,y\n0,1,2\n");
  r = run("report " + bad.string() + " " + bad.string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find(bad.string()), std::string::npos) << r.output;
}

// The shipped configs are found from any directory, beside the binary or in the source tree.
TEST(CliErrors, HrtcRunsFromAnyDirectory) {
  const Result r = run_command("cd / && " + std::string(TELEMENTOR_BINARY_DIR) +
                               "/hrtc/hrtc --config configs/mentor.yaml --solo --duration 0.2s --set network.ve_listen='\"\"'");
  EXPECT_EQ(r.exit_code, 0) << r.output;
}

// A port someone else holds: exit 1, the port and the flag that moves it named.
TEST(CliErrors, HrtcNamesAPortInUseAndTheFlagToChangeIt) {
  const std::string hrtc = std::string(TELEMENTOR_BINARY_DIR) + "/hrtc/hrtc";
  const Result r = run_command(
      "/usr/bin/python3 -c \"import socket, subprocess, sys; s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); "
      "s.bind(('127.0.0.1', 0)); port = s.getsockname()[1]; "
      "sys.exit(subprocess.call(['" + hrtc + "', '--peer', '127.0.0.1:9', '--set', 'network.authenticate=false', "
      "'--duration', '0.2s', '--set', 'network.ve_listen=\\\"\\\"', "
      "'--local', '127.0.0.1:%d' % port]))\"");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("is taken: choose another with --local"), std::string::npos) << r.output;
}

TEST(CliErrors, VeStationWithoutRoleIsRefused) {
  const Result r = run_command(std::string(TELEMENTOR_BINARY_DIR) + "/ve_station/ve_station --hrtc 127.0.0.1:7600 --domain 5");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("ve_station: --role mentor|trainee is required"), std::string::npos) << r.output;
}
