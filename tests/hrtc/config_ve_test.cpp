// network.ve_listen and the VE channel's limits: defaults, the shipped configs, and
// errors that name the file, line, column and key.
#include <gtest/gtest.h>

#include "telementor/hrtc/config.hpp"

using namespace telementor::hrtc;

namespace {

telementor::ConfigError error_of(const std::string& yaml) {
  try {
    (void)parse_config(yaml, "ve.yaml");
  } catch (const telementor::ConfigError& e) {
    return e;
  }
  ADD_FAILURE() << "no ConfigError for:\n" << yaml;
  return telementor::ConfigError("", 0, 0, "", "");
}

TEST(ConfigVe, DefaultsListenOnLoopbackAnyPortAt100Hz) {
  const HrtcConfig c = parse_config("", "empty.yaml");
  EXPECT_EQ(c.network.ve_listen, "127.0.0.1:0");
  EXPECT_DOUBLE_EQ(c.network.ve_status_rate_hz, 100.0);
  EXPECT_DOUBLE_EQ(c.network.ve_kp_max_n_mm, 1.0);
  EXPECT_DOUBLE_EQ(c.network.ve_kd_max_n_s_mm, 0.02);
  for (const char* f : {"mentor.yaml", "trainee.yaml"}) {
    const HrtcConfig s = load_config(std::filesystem::path(TELEMENTOR_SOURCE_DIR) / "configs" / f);
    EXPECT_EQ(s.network.ve_listen, "127.0.0.1:0") << f;
    EXPECT_DOUBLE_EQ(s.network.ve_status_rate_hz, 100.0) << f;
  }
}

TEST(ConfigVe, EmptyTurnsTheChannelOffAndAFixedPortIsKept) {
  EXPECT_EQ(parse_config("network:\n  ve_listen: \"\"\n", "x.yaml").network.ve_listen, "");
  EXPECT_EQ(parse_config("network:\n  ve_listen: 0.0.0.0:7600\n", "x.yaml").network.ve_listen, "0.0.0.0:7600");
  EXPECT_EQ(parse_config("", "x.yaml", {}, {{"network.ve_listen", "127.0.0.1:7601"}}).network.ve_listen,
            "127.0.0.1:7601");
}

TEST(ConfigVe, BadValuesNameTheirKeyAndPlace) {
  const telementor::ConfigError e = error_of("role: mentor\nnetwork:\n  ve_listen: localhost:7600\n");
  EXPECT_EQ(e.key(), "network.ve_listen");
  EXPECT_EQ(e.line(), 3);
  EXPECT_EQ(e.column(), 14);
  EXPECT_NE(std::string(e.what()).find("ve.yaml:3:14: network.ve_listen: expected an IPv4"), std::string::npos) << e.what();
  EXPECT_EQ(error_of("network:\n  ve_status_rate_hz: 0\n").key(), "network.ve_status_rate_hz");
  EXPECT_EQ(error_of("network:\n  ve_status_rate_hz: 5000\n").key(), "network.ve_status_rate_hz");
  EXPECT_EQ(error_of("network:\n  ve_kp_max_n_mm: -1\n").key(), "network.ve_kp_max_n_mm");
  EXPECT_EQ(error_of("network:\n  ve_kd_max_n_s_mm: x\n").key(), "network.ve_kd_max_n_s_mm");
  EXPECT_EQ(error_of("network:\n  ve_station: 127.0.0.1:1\n").key(), "network.ve_station");  // the old key is gone
}

}  // namespace
