// network.authenticate / key_file / session_id / key_id: defaults, the shipped files, paths
// relative to the config file, and errors that name file, line and key.
#include "telementor/hrtc/config.hpp"

#include <gtest/gtest.h>

#include <filesystem>

using namespace telementor::hrtc;

namespace {

const std::filesystem::path kConfigs = std::filesystem::path(TELEMENTOR_SOURCE_DIR) / "configs";

std::string error_text(const std::string& yaml) {
  try {
    (void)parse_config(yaml, "site.yaml", "/etc/telementor");
  } catch (const telementor::ConfigError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(ConfigNetworkAuth, DefaultsAuthenticateWithSession1Key1AndNoKeyFile) {
  const HrtcConfig c = parse_config("", "empty.yaml");
  EXPECT_TRUE(c.network.authenticate);
  EXPECT_EQ(c.network.key_file, "");
  EXPECT_EQ(c.network.session_id, 1u);
  EXPECT_EQ(c.network.key_id, 1u);
  // The shipped files state the defaults (they cannot ship a key: git keeps no file modes).
  for (const char* f : {"mentor.yaml", "trainee.yaml"}) {
    const HrtcConfig s = load_config(kConfigs / f);
    EXPECT_TRUE(s.network.authenticate) << f;
    EXPECT_EQ(s.network.key_file, "") << f;
    EXPECT_EQ(s.network.session_id, 1u) << f;
    EXPECT_EQ(s.network.key_id, 1u) << f;
  }
}

TEST(ConfigNetworkAuth, KeyFileIsRelativeToTheConfigFileAndIdsTakeTheFull32Bits) {
  const HrtcConfig c = parse_config(
      "network:\n  key_file: keys/site.key\n  session_id: 4294967295\n  key_id: 0\n  authenticate: false\n",
      "site.yaml", "/etc/telementor");
  EXPECT_EQ(c.network.key_file, "/etc/telementor/keys/site.key");
  EXPECT_EQ(c.network.session_id, 4294967295u);
  EXPECT_EQ(c.network.key_id, 0u);
  EXPECT_FALSE(c.network.authenticate);
  const HrtcConfig abs = parse_config("network:\n  key_file: /run/k.key\n", "site.yaml", "/etc/telementor");
  EXPECT_EQ(abs.network.key_file, "/run/k.key");
}

TEST(ConfigNetworkAuth, BadValuesNameFileLineAndKey) {
  EXPECT_NE(error_text("network:\n  session_id: 4294967296\n").find("site.yaml:2:15: network.session_id: must be in"),
            std::string::npos)
      << error_text("network:\n  session_id: 4294967296\n");
  EXPECT_NE(error_text("network:\n  key_id: -1\n").find("site.yaml:2:11: network.key_id: expected a non-negative"),
            std::string::npos)
      << error_text("network:\n  key_id: -1\n");
  EXPECT_NE(error_text("network:\n  authenticate: maybe\n").find("site.yaml:2:17: network.authenticate: expected true or false"),
            std::string::npos)
      << error_text("network:\n  authenticate: maybe\n");
  EXPECT_NE(error_text("network:\n  key_file: [a, b]\n").find("network.key_file: expected a string"), std::string::npos);
  EXPECT_NE(error_text("network:\n  keyfile: a.key\n").find("network.keyfile: unknown key"), std::string::npos);
}

}  // namespace
