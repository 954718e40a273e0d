// The CLI's bad-input contract: one clear message naming the file, line and column (or the
// flag), a non-zero exit, and no output file left behind as if all were well.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

namespace {

namespace fs = std::filesystem;

struct Result {
  int exit_code = -1;
  std::string output;  // stdout and stderr
};

Result run(const std::string& args) {
  const std::string cmd = std::string(TELEMENTOR_BINARY_DIR) + "/tools/telementor " + args + " 2>&1";
  Result r;
  FILE* pipe = popen(cmd.c_str(), "r");
  if (pipe == nullptr) return r;
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), buf.size(), pipe) != nullptr) r.output += buf.data();
  const int status = pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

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
