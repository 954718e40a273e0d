#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "telementor/error.hpp"
#include "telementor/core/allow_list.hpp"

namespace telementor::security {
namespace {

using ::testing::HasSubstr;

std::string error_of(const std::vector<std::string>& entries) {
  try {
    (void)core::AddressAllowList::from_strings(entries);
  } catch (const telementor::InvalidArgument& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(AddressAllowList, DefaultIsLoopbackOnly) {
  const core::AddressAllowList l;
  EXPECT_TRUE(l.allows(0x7f000001));
  EXPECT_TRUE(l.allows(0x7fffffff));
  EXPECT_FALSE(l.allows(0x80000000));
  EXPECT_FALSE(l.allows(0xc0a80001));
  EXPECT_FALSE(l.allows(0));
  EXPECT_EQ(core::AddressAllowList::from_strings({}).networks(), l.networks());
}

TEST(AddressAllowList, HostsAndCidrs) {
  const auto l = core::AddressAllowList::from_strings({"192.168.1.20", "10.0.0.0/8", "172.16.4.0/22"});
  EXPECT_TRUE(l.allows(0xc0a80114));   // 192.168.1.20
  EXPECT_FALSE(l.allows(0xc0a80115));  // .21
  EXPECT_TRUE(l.allows(0x0a123456));
  EXPECT_TRUE(l.allows(0xac100400));   // 172.16.4.0
  EXPECT_TRUE(l.allows(0xac1007ff));   // 172.16.7.255
  EXPECT_FALSE(l.allows(0xac100800));  // 172.16.8.0
  EXPECT_FALSE(l.allows(0x7f000001));  // a configured list replaces loopback
}

TEST(AddressAllowList, PrefixZeroAllowsEverything) {
  const auto l = core::AddressAllowList::from_strings({"0.0.0.0/0"});
  EXPECT_TRUE(l.allows(0));
  EXPECT_TRUE(l.allows(0xffffffff));
}

TEST(Ipv4Network, ParseAndPrint) {
  EXPECT_EQ(core::Ipv4Network::parse("10.1.2.3").to_string(), "10.1.2.3/32");
  EXPECT_EQ(core::Ipv4Network::parse("10.0.0.0/8"), (core::Ipv4Network{0x0a000000, 8}));
}

TEST(AddressAllowList, BadEntriesAreNamed) {
  EXPECT_THAT(error_of({"10.0.0.0/8", "10.0.0.256"}), HasSubstr("entry 1: expected an IPv4 address or CIDR"));
  EXPECT_THAT(error_of({"10.0.0.256"}), HasSubstr("'10.0.0.256'"));
  EXPECT_THAT(error_of({"10.0.0.0/33"}), HasSubstr("prefix length 0..32"));
  EXPECT_THAT(error_of({"10.0.0.0/"}), HasSubstr("prefix length"));
  EXPECT_THAT(error_of({"10.0.0.0/8x"}), HasSubstr("prefix length"));
  EXPECT_THAT(error_of({"10.0.0.1/8"}), HasSubstr("did you mean 10.0.0.0/8?"));
  EXPECT_THAT(error_of({"10.0.0.1:80"}), HasSubstr("no port"));
  EXPECT_THAT(error_of({"localhost"}), HasSubstr("'localhost'"));
  EXPECT_THAT(error_of({""}), HasSubstr("entry 0"));
}

}  // namespace
}  // namespace telementor::security
