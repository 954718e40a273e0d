#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "telementor/security/key_file.hpp"

namespace telementor::security {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

constexpr const char* kHex = "000102030405060708090a0b0c0d0e0f101112131415161718191a1b1c1d1e1f";
// The same 32 bytes in standard base64.
constexpr const char* kB64 = "AAECAwQFBgcICQoLDA0ODxAREhMUFRYXGBkaGxwdHh8=";

SessionKey counting_key() {
  std::array<std::uint8_t, kKeyBytes> b{};
  for (std::size_t i = 0; i < b.size(); ++i) b[i] = static_cast<std::uint8_t>(i);
  return SessionKey(b);
}

class KeyFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(TELEMENTOR_BINARY_DIR) / "tests" / "security_keys" /
           (std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + "_" +
            std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path write(const std::string& name, const std::string& text, mode_t mode = 0600) {
    const fs::path p = dir_ / name;
    std::ofstream(p) << text;
    ::chmod(p.c_str(), mode);
    return p;
  }
  static std::string error_of(const fs::path& p) {
    try {
      (void)load_key_file(p);
    } catch (const telementor::KeyFileError& e) {
      return e.what();
    }
    return "(no error)";
  }
  fs::path dir_;
};

TEST(ParseKeyText, HexAndBase64GiveTheSameKey) {
  EXPECT_TRUE(parse_key_text(kHex, "k").equals(counting_key()));
  EXPECT_TRUE(parse_key_text(kB64, "k").equals(counting_key()));
  std::string upper = kHex;
  for (char& c : upper) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  EXPECT_TRUE(parse_key_text(upper, "k").equals(counting_key()));
}

TEST(ParseKeyText, CommentsBlankLinesAndCrlfAreIgnored) {
  const std::string text = "# a comment\r\n\r\n   \t" + std::string(kHex) + "  \r\n# trailing\n\n";
  EXPECT_TRUE(parse_key_text(text, "k").equals(counting_key()));
}

TEST(ParseKeyText, ErrorsNameTheFileLineAndColumn) {
  const auto err = [](const std::string& text) {
    try {
      (void)parse_key_text(text, "site.key");
    } catch (const telementor::KeyFileError& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  EXPECT_THAT(err(""), HasSubstr("site.key: no key line"));
  EXPECT_THAT(err("# only a comment\n"), HasSubstr("no key line"));
  EXPECT_THAT(err(std::string(kHex).substr(0, 62)), HasSubstr("site.key:1: the key is 62 characters"));
  EXPECT_THAT(err(std::string(kHex) + "00"), HasSubstr("66 characters"));
  std::string bad = kHex;
  bad[10] = 'g';  // 'g' is base64 but not hex: 64 characters can only be hex, so name it (issue 19)
  EXPECT_THAT(err(bad), HasSubstr("site.key:1: column 11: unexpected character 'g' (not a hex digit"));
  bad[10] = '!';
  EXPECT_THAT(err("#c\n  " + bad), HasSubstr("site.key:2: column 13: unexpected character '!'"));
  bad[10] = '\0';
  EXPECT_THAT(err(bad), HasSubstr("unexpected character 0x00"));
  EXPECT_THAT(err(std::string(kHex) + "\n" + kHex), HasSubstr("site.key:2: a second key line"));
  std::string b64 = kB64;
  b64[42] = '9';  // '8' plus a stray low bit before the padding
  EXPECT_THAT(err(b64), HasSubstr("not valid canonical base64"));
  EXPECT_THAT(err(std::string(kB64).substr(0, 43) + "A"), HasSubstr("44 characters"));
}

TEST_F(KeyFileTest, LoadsAPrivateFile) {
  const auto p = write("ok.key", "# telementor session key\n" + std::string(kHex) + "\n");
  EXPECT_TRUE(load_key_file(p).equals(counting_key()));
  ::chmod(p.c_str(), 0400);
  EXPECT_TRUE(load_key_file(p).equals(counting_key()));
}

TEST_F(KeyFileTest, RefusesGroupOrOtherAccess) {
  for (mode_t mode : {0644, 0640, 0604, 0601, 0610, 0660}) {
    const auto p = write("open.key", std::string(kHex) + "\n", mode);
    const std::string e = error_of(p);
    EXPECT_THAT(e, HasSubstr(p.string())) << std::oct << mode;
    EXPECT_THAT(e, HasSubstr("lets group or others access the key")) << std::oct << mode;
    EXPECT_THAT(e, HasSubstr("chmod 600")) << std::oct << mode;
  }
  const auto p = write("open.key", std::string(kHex) + "\n", 0644);
  EXPECT_THAT(error_of(p), HasSubstr("mode 0644"));
}

TEST_F(KeyFileTest, RefusesMissingWrongLengthBadCharactersDirectoriesAndHugeFiles) {
  EXPECT_THAT(error_of(dir_ / "absent.key"), HasSubstr("absent.key': cannot open: No such file or directory"));
  EXPECT_THAT(error_of(dir_ / "absent.key"), HasSubstr("telementor keygen -o"));
  EXPECT_THAT(error_of(write("short.key", "abcd\n")), HasSubstr("short.key:1: the key is 4 characters"));
  EXPECT_THAT(error_of(write("chars.key", std::string(63, 'a') + "?\n")), HasSubstr("unexpected character '?'"));
  fs::create_directories(dir_ / "adir");
  ::chmod((dir_ / "adir").c_str(), 0700);
  EXPECT_THAT(error_of(dir_ / "adir"), HasSubstr("not a regular file"));
  EXPECT_THAT(error_of(write("huge.key", std::string(5000, '#'))), HasSubstr("at most 4096"));
  // A FIFO used to hang the blocking open before the regular-file check (issue 19).
  ASSERT_EQ(::mkfifo((dir_ / "fifo.key").c_str(), 0600), 0);
  EXPECT_THAT(error_of(dir_ / "fifo.key"), HasSubstr("not a regular file (a FIFO)"));
  const SessionKey k = SessionKey::generate();
  write_key_file(dir_ / "real.key", k, false);
  fs::create_symlink(dir_ / "real.key", dir_ / "link.key");
  EXPECT_THAT(error_of(dir_ / "link.key"), HasSubstr("is a symbolic link"));
}

TEST_F(KeyFileTest, WriteMakesAMode0600FileThatLoadsBack) {
  const SessionKey k = SessionKey::generate();
  const fs::path p = dir_ / "new.key";
  const mode_t old_umask = ::umask(0);  // even a permissive umask must not widen the mode
  write_key_file(p, k, false);
  ::umask(old_umask);
  struct stat st{};
  ASSERT_EQ(::stat(p.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 07777, 0600u);
  EXPECT_TRUE(load_key_file(p).equals(k));
  // Nothing else left in the folder (the temporary file is gone).
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator{}), 1);
}

TEST_F(KeyFileTest, WriteRefusesToOverwriteUnlessAsked) {
  const fs::path p = dir_ / "k.key";
  const SessionKey first = SessionKey::generate();
  write_key_file(p, first, false);
  try {
    write_key_file(p, SessionKey::generate(), false);
    FAIL() << "overwrote";
  } catch (const telementor::KeyFileError& e) {
    EXPECT_THAT(std::string(e.what()), HasSubstr("already exists"));
    EXPECT_THAT(std::string(e.what()), HasSubstr("--force"));
  }
  EXPECT_TRUE(load_key_file(p).equals(first));
  ::chmod(p.c_str(), 0644);  // --force also repairs a widened mode
  const SessionKey second = SessionKey::generate();
  write_key_file(p, second, true, KeyEncoding::base64);
  struct stat st{};
  ASSERT_EQ(::stat(p.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 07777, 0600u);
  EXPECT_TRUE(load_key_file(p).equals(second));
}

TEST(KeyFingerprint, IsShortStableAndKeyDependent) {
  const std::string f = key_fingerprint(counting_key());
  EXPECT_EQ(f.size(), 16u);
  EXPECT_EQ(f, key_fingerprint(counting_key()));
  EXPECT_NE(f, key_fingerprint(SessionKey::generate()));
  EXPECT_THAT(format_key_text(counting_key()), HasSubstr(f));
  EXPECT_THAT(format_key_text(counting_key()), HasSubstr(kHex));
  EXPECT_THAT(format_key_text(counting_key(), KeyEncoding::base64), HasSubstr(kB64));
}

}  // namespace
}  // namespace telementor::security
