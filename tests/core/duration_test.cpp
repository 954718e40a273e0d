#include "telementor/core/duration.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <random>
#include <string>

namespace telementor::core {
namespace {

using namespace std::chrono_literals;

std::string why_of(std::string_view text, DurationRule rule = {}) {
  std::string why;
  EXPECT_FALSE(parse_duration(text, rule, &why).has_value()) << text;
  return why;
}

TEST(Duration, EveryUnitIsExact) {
  EXPECT_EQ(parse_duration("50ms"), Nanos{50ms});
  EXPECT_EQ(parse_duration("1.5s"), Nanos{1500ms});
  EXPECT_EQ(parse_duration("250us"), Nanos{250us});
  EXPECT_EQ(parse_duration("250\xC2\xB5s"), Nanos{250us});
  EXPECT_EQ(parse_duration("7ns"), Nanos{7});
  EXPECT_EQ(parse_duration("2min"), Nanos{120s});
  EXPECT_EQ(parse_duration("1h"), Nanos{3600s});
  EXPECT_EQ(parse_duration("10msec"), Nanos{10ms});
  EXPECT_EQ(parse_duration("3secs"), Nanos{3s});
  // Decimal, not binary: 0.1 s is exactly 10^8 ns, and 1.0000005 ms rounds to the nearest ns.
  EXPECT_EQ(parse_duration("0.1s"), Nanos{100'000'000});
  EXPECT_EQ(parse_duration("1.0000005ms"), Nanos{1'000'001});
  EXPECT_EQ(parse_duration(".5s"), Nanos{500ms});
  EXPECT_EQ(parse_duration("+2s"), Nanos{2s});
}

TEST(Duration, ABareNumberIsRefusedWithTheAcceptedForms) {
  const std::string why = why_of("80");
  EXPECT_NE(why.find("'80' has no unit"), std::string::npos) << why;
  EXPECT_NE(why.find("50ms, 1.5s"), std::string::npos) << why;
  EXPECT_NE(why_of("0").find("no unit"), std::string::npos);
}

TEST(Duration, NegativeZeroAndGarbageFollowTheRule) {
  EXPECT_NE(why_of("-3s").find("must not be negative"), std::string::npos);
  EXPECT_EQ(parse_duration("-3s", {.allow_zero = true, .allow_negative = true}), Nanos{-3s});
  EXPECT_NE(why_of("0s", {.allow_zero = false}).find("greater than zero"), std::string::npos);
  EXPECT_EQ(parse_duration("0ms"), Nanos{0});
  for (const char* bad : {"", "ms", "nan", "nans", "infs", "1e3ms", "1..2s", "1.2.3s", "5 ms", "5mss", "--1s", "1,5s"})
    EXPECT_FALSE(parse_duration(bad).has_value()) << bad;
  EXPECT_NE(why_of("5parsecs").find("unknown unit 'parsecs'"), std::string::npos);
  EXPECT_NE(why_of("99999999999h").find("at most 100 years"), std::string::npos);
}

TEST(Duration, FormatReadsBackExactly) {
  EXPECT_EQ(format_duration(Nanos{50ms}), "50ms");
  EXPECT_EQ(format_duration(Nanos{1500ms}), "1.5s");
  EXPECT_EQ(format_duration(Nanos{250us}), "250us");
  EXPECT_EQ(format_duration(Nanos{7}), "7ns");
  EXPECT_EQ(format_duration(Nanos{0}), "0s");
  EXPECT_EQ(format_duration(Nanos{-2s}), "-2s");
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<std::int64_t> ns(-3'600'000'000'000, 3'600'000'000'000);
  for (int i = 0; i < 20000; ++i) {
    const Nanos d{ns(rng) / (i % 3 == 0 ? 1 : (i % 3 == 1 ? 1000 : 1'000'000)) * (i % 3 == 0 ? 1 : (i % 3 == 1 ? 1000 : 1'000'000))};
    EXPECT_EQ(parse_duration(format_duration(d), {.allow_zero = true, .allow_negative = true}), d) << format_duration(d);
  }
}

}  // namespace
}  // namespace telementor::core
