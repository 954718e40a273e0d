// Files that are not files (issue 19): /dev/zero, /dev/urandom, a FIFO, a directory, and a
// symbolic link to each, given to the programs as a config, a key, a netem trace or .dist
// file, and a CSV input. Each must fail within 1 s with one line and a non-zero exit: no
// 1 GB config read from /dev/zero, no hang on a FIFO. The reader is core::read_regular_file
// (tests/core/regular_file_test.cpp); this holds the programs to it.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <chrono>
#include <filesystem>
#include <string>
#include <vector>

#include "process.hpp"

namespace fs = std::filesystem;
using namespace telementor::integration;

namespace {

struct Kind {
  std::string name;
  fs::path path;
};

// The eight things that are not regular files, made once per test run.
std::vector<Kind> kinds(const fs::path& dir) {
  const fs::path fifo = dir / "fifo";
  const fs::path folder = dir / "folder";
  ::mkfifo(fifo.c_str(), 0600);
  fs::create_directory(folder);
  std::vector<Kind> k{{"/dev/zero", "/dev/zero"}, {"/dev/urandom", "/dev/urandom"}, {"a FIFO", fifo}, {"a directory", folder}};
  const std::size_t n = k.size();
  for (std::size_t i = 0; i < n; ++i) {
    const fs::path link = dir / ("link" + std::to_string(i));
    fs::create_symlink(k[i].path, link);
    k.push_back({"a symlink to " + k[i].name, link});
  }
  return k;
}

std::size_t lines_of(const std::string& s) {
  std::size_t n = 0;
  bool in_line = false;
  for (char c : s) {
    if (c == '\n') {
      n += in_line ? 1 : 0;
      in_line = false;
    } else {
      in_line = true;
    }
  }
  return n + (in_line ? 1 : 0);
}

// Runs `command` (with a 5 s guard so a hang fails the test instead of the suite) and
// checks: non-zero exit, one line of output naming the path, within 1 s.
void expect_refused(const std::string& what, const Kind& k, const std::string& command) {
  SCOPED_TRACE(what + " = " + k.name + " (" + k.path.string() + ")");
  int rc = 0;
  const auto t0 = std::chrono::steady_clock::now();
  const std::string out = run_capture("timeout -s KILL 5 " + command + " 2>&1 < /dev/null", rc);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_NE(rc, 0) << out;
  EXPECT_NE(rc, 137) << "killed after 5 s: it hung\n" << out;
  EXPECT_LT(s, 1.0) << out;
  EXPECT_EQ(lines_of(out), 1u) << out;
  EXPECT_NE(out.find(k.path.string()), std::string::npos) << out;
}

class NotAFile : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = temp_dir("telementor-notafile");
    kinds_ = kinds(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  fs::path dir_;
  std::vector<Kind> kinds_;
};

std::string hrtc() { return binary("hrtc/hrtc").string(); }
std::string cli() { return binary("tools/telementor").string(); }

}  // namespace

TEST_F(NotAFile, AsTheConfig) {
  for (const Kind& k : kinds_) expect_refused("hrtc --config", k, hrtc() + " --solo --config " + k.path.string());
}

TEST_F(NotAFile, AsTheKeyFile) {
  // ve_station --key-file and hrtc --key-file load it with the same security::load_key_file.
  for (const Kind& k : kinds_) expect_refused("telementor keycheck", k, cli() + " keycheck " + k.path.string());
}

TEST_F(NotAFile, AsANetemTraceOrDistribution) {
  // .dist files go through the same netem open_data_file as traces; one kind of each is enough
  // for the second (a character device and a FIFO).
  for (const Kind& k : kinds_)
    expect_refused("netem trace", k, cli() + " channel --duration 1s --netem 'trace " + k.path.string() + "'");
  for (std::size_t i : {std::size_t{0}, std::size_t{2}})
    expect_refused("netem distribution", kinds_[i],
                   cli() + " channel --duration 1s --netem 'delay 10ms 2ms distribution " + kinds_[i].path.string() + "'");
}

TEST_F(NotAFile, AsACsvInput) {
  for (const Kind& k : kinds_)
    expect_refused("telementor estimate --input", k,
                   cli() + " estimate --input " + k.path.string() + " --output " + (dir_ / "out.csv").string());
}
