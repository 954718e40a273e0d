// core::read_regular_file: what is refused, with which line, and that nothing blocks.
#include "telementor/core/regular_file.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

namespace fs = std::filesystem;
using telementor::core::read_regular_file;
using telementor::core::RegularFileRules;

namespace {

class RegularFile : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("telementor-regular-" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  fs::path write(const std::string& name, const std::string& text, fs::perms mode = fs::perms::owner_read | fs::perms::owner_write) {
    const fs::path p = dir_ / name;
    std::ofstream(p, std::ios::binary) << text;
    fs::permissions(p, mode);
    return p;
  }
  std::string refusal(const fs::path& p, const RegularFileRules& rules = {}) {
    std::string why;
    const auto text = read_regular_file(p, rules, why);
    EXPECT_FALSE(text.has_value()) << p;
    EXPECT_EQ(why.find('\n'), std::string::npos) << why;  // one line
    return why;
  }
  fs::path dir_;
};

}  // namespace

TEST_F(RegularFile, ReadsARegularFileWhole) {
  std::string why;
  const std::string body(10000, 'x');
  const auto text = read_regular_file(write("a.yaml", body), {}, why);
  ASSERT_TRUE(text.has_value()) << why;
  EXPECT_EQ(*text, body);
  const auto empty = read_regular_file(write("empty", ""), {}, why);
  ASSERT_TRUE(empty.has_value()) << why;
  EXPECT_TRUE(empty->empty());
}

TEST_F(RegularFile, RefusesEachKindThatIsNotARegularFileAndEveryLinkToOne) {
  const fs::path fifo = dir_ / "fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  fs::create_directory(dir_ / "folder");
  const std::pair<fs::path, const char*> kinds[] = {
      {"/dev/zero", "a character device"}, {"/dev/urandom", "a character device"},
      {fifo, "a FIFO"},                    {dir_ / "folder", "a directory"}};
  int i = 0;
  for (const auto& [path, kind] : kinds) {
    EXPECT_EQ(refusal(path), std::string("not a regular file (") + kind + ")") << path;
    const fs::path link = dir_ / ("link" + std::to_string(i++));
    fs::create_symlink(path, link);
    EXPECT_EQ(refusal(link), std::string("not a regular file (") + kind + ")") << link;  // followed, then refused
    EXPECT_EQ(refusal(link, {.follow_symlinks = false}), "is a symbolic link; give the file itself") << link;
  }
}

TEST_F(RegularFile, CapsTheSizeAndChecksTheMode) {
  const fs::path big = write("big", std::string(5000, '#'));
  EXPECT_EQ(refusal(big, {.max_bytes = 4096}), "5000 bytes; at most 4096");
  std::string why;
  EXPECT_TRUE(read_regular_file(big, {.max_bytes = 5000}, why).has_value()) << why;
  const fs::path shared = write("shared.key", "k", fs::perms::owner_read | fs::perms::group_read);
  EXPECT_EQ(refusal(shared, {.owner_only = true}), "mode 0440 lets group or others access the key");
  EXPECT_TRUE(read_regular_file(shared, {}, why).has_value()) << why;
  EXPECT_EQ(refusal(dir_ / "absent"), "cannot open: No such file or directory");
}
