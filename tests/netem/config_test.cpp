#include "telementor/netem/config.hpp"

#include <gtest/gtest.h>

namespace tn = telementor::netem;

TEST(NetemConfig, ParsesDelay) {
  const auto c = tn::NetemConfig::parse("delay 50ms 10ms 25% distribution normal");
  EXPECT_EQ(c.delay, std::chrono::milliseconds(50));
  EXPECT_EQ(c.jitter, std::chrono::milliseconds(10));
  EXPECT_DOUBLE_EQ(c.delay_correlation, 0.25);
  EXPECT_EQ(c.distribution, tn::Distribution::normal);
}
