// `telementor keygen` / `keycheck` as a user runs them: exit codes, messages, file mode.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <string>

#include "telementor/security/key_file.hpp"

namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

struct CliResult {
  int exit_code = -1;
  std::string output;  // stdout and stderr
};

CliResult run(const std::string& args) {
  const std::string cmd = std::string(TELEMENTOR_BINARY_DIR) + "/tools/telementor " + args + " 2>&1";
  CliResult r;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (p == nullptr) return r;
  std::array<char, 512> buf{};
  while (std::fgets(buf.data(), buf.size(), p) != nullptr) r.output += buf.data();
  const int status = ::pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

mode_t mode_of(const fs::path& p) {
  struct stat st{};
  return ::stat(p.c_str(), &st) == 0 ? (st.st_mode & 07777) : 07777;
}

class KeygenCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(TELEMENTOR_BINARY_DIR) / "tests" / ("keygen_cli_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(KeygenCli, MakesA0600KeyAndRefusesToOverwriteWithoutForce) {
  const fs::path key = dir_ / "site.key";
  const CliResult first = run("keygen -o " + key.string());
  ASSERT_EQ(first.exit_code, 0) << first.output;
  EXPECT_EQ(mode_of(key), 0600u);
  const auto loaded = telementor::security::load_key_file(key);
  EXPECT_THAT(first.output, HasSubstr("fingerprint " + telementor::security::key_fingerprint(loaded)));

  const CliResult again = run("keygen -o " + key.string());
  EXPECT_EQ(again.exit_code, 2);
  EXPECT_THAT(again.output, HasSubstr("already exists"));
  EXPECT_TRUE(telementor::security::load_key_file(key).equals(loaded));  // untouched

  const CliResult forced = run("keygen --force --base64 -o " + key.string());
  ASSERT_EQ(forced.exit_code, 0) << forced.output;
  EXPECT_EQ(mode_of(key), 0600u);
  EXPECT_FALSE(telementor::security::load_key_file(key).equals(loaded));
}

TEST_F(KeygenCli, KeycheckRefusesAReadableKeyAndNamesTheFix) {
  const fs::path key = dir_ / "k.key";
  ASSERT_EQ(run("keygen -o " + key.string()).exit_code, 0);
  const CliResult ok = run("keycheck " + key.string());
  EXPECT_EQ(ok.exit_code, 0) << ok.output;
  EXPECT_THAT(ok.output, HasSubstr(": ok, fingerprint "));
  ::chmod(key.c_str(), 0644);
  const CliResult bad = run("keycheck " + key.string());
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_THAT(bad.output, HasSubstr("mode 0644"));
  EXPECT_THAT(bad.output, HasSubstr("chmod 600"));
}

TEST_F(KeygenCli, MissingOutputIsAUsageError) {
  EXPECT_NE(run("keygen").exit_code, 0);
  const CliResult r = run("keygen -o " + (dir_ / "no" / "such" / "dir" / "k").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("cannot create a file in"));
}

}  // namespace
