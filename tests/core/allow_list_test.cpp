#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "telementor/core/allow_list.hpp"
#include "telementor/error.hpp"

namespace telementor::core {
namespace {

using ::testing::HasSubstr;

std::string error_of(const std::vector<std::string>& entries, std::string_view name = "allow-list") {
  try {
    (void)AddressAllowList::from_strings(entries, name);
  } catch (const telementor::InvalidArgument& e) {
    return e.what();
  }
  return "(no error)";
}

IpAddress ip(std::string_view text) {
  const std::optional<IpAddress> a = IpAddress::parse(text);
  EXPECT_TRUE(a.has_value()) << text;
  return a.value_or(IpAddress{});
}

TEST(AddressAllowList, DefaultIsLoopbackOnlyOnBothFamilies) {
  const AddressAllowList l;
  EXPECT_TRUE(l.allows(IpAddress::v4(0x7f000001)));
  EXPECT_TRUE(l.allows(IpAddress::v4(0x7fffffff)));
  EXPECT_FALSE(l.allows(IpAddress::v4(0x80000000)));
  EXPECT_FALSE(l.allows(ip("192.168.0.1")));
  EXPECT_FALSE(l.allows(IpAddress::v4(0)));
  EXPECT_TRUE(l.allows(ip("::1")));
  EXPECT_FALSE(l.allows(ip("::2")));
  EXPECT_FALSE(l.allows(ip("fe80::1")));
  EXPECT_TRUE(l.allows(ip("::ffff:127.0.0.1")));  // an IPv4 peer on a dual-stack socket
  EXPECT_FALSE(l.allows(ip("::ffff:10.0.0.1")));
  EXPECT_EQ(AddressAllowList::from_strings({}).networks(), l.networks());
}

TEST(AddressAllowList, HostsAndNetworksOfBothFamilies) {
  const auto l = AddressAllowList::from_strings({"192.168.1.20", "10.0.0.0/8", "172.16.4.0/22", "fd00::/8", "2001:db8::7"});
  EXPECT_TRUE(l.allows(ip("192.168.1.20")));
  EXPECT_FALSE(l.allows(ip("192.168.1.21")));
  EXPECT_TRUE(l.allows(ip("10.18.52.86")));
  EXPECT_TRUE(l.allows(ip("172.16.4.0")));
  EXPECT_TRUE(l.allows(ip("172.16.7.255")));
  EXPECT_FALSE(l.allows(ip("172.16.8.0")));
  EXPECT_TRUE(l.allows(ip("::ffff:10.1.2.3")));
  EXPECT_TRUE(l.allows(ip("fd12:3456::1")));
  EXPECT_FALSE(l.allows(ip("fe00::1")));
  EXPECT_TRUE(l.allows(ip("2001:db8::7")));
  EXPECT_FALSE(l.allows(ip("2001:db8::8")));
  EXPECT_FALSE(l.allows(ip("127.0.0.1")));  // a configured list replaces loopback
  EXPECT_FALSE(l.allows(ip("::1")));
}

TEST(AddressAllowList, PrefixZeroAllowsItsWholeFamily) {
  const auto v4 = AddressAllowList::from_strings({"0.0.0.0/0"});
  EXPECT_TRUE(v4.allows(IpAddress::v4(0)));
  EXPECT_TRUE(v4.allows(IpAddress::v4(0xffffffff)));
  EXPECT_FALSE(v4.allows(ip("::1")));  // an IPv6 peer is never in an IPv4 network
  const auto v6 = AddressAllowList::from_strings({"::/0"});
  EXPECT_TRUE(v6.allows(ip("fe80::1")));
  EXPECT_FALSE(v6.allows(ip("10.0.0.1")));
}

TEST(IpNetwork, ParseAndPrint) {
  EXPECT_EQ(IpNetwork::parse("10.1.2.3").to_string(), "10.1.2.3/32");
  EXPECT_EQ(IpNetwork::parse("10.0.0.0/8"), (IpNetwork{IpAddress::v4(0x0a000000), 8}));
  EXPECT_EQ(IpNetwork::parse("fd00::/8").to_string(), "fd00::/8");
  EXPECT_EQ(IpNetwork::parse("FD00:0::1").to_string(), "fd00::1/128");
  // A mapped network is the IPv4 one.
  EXPECT_EQ(IpNetwork::parse("::ffff:10.0.0.0/104"), IpNetwork::parse("10.0.0.0/8"));
  for (const char* t : {"0.0.0.0/0", "::/0", "127.0.0.0/8", "::1", "2001:db8:1::/48"}) {
    const IpNetwork n = IpNetwork::parse(t);
    EXPECT_EQ(IpNetwork::parse(n.to_string()), n) << t;
    EXPECT_TRUE(n.contains(n.address)) << t;
  }
}

TEST(IpAddress, LiteralsOnly) {
  EXPECT_EQ(ip("127.0.0.1"), IpAddress::v4(0x7f000001));
  EXPECT_EQ(ip("::ffff:127.0.0.1").unmapped(), IpAddress::v4(0x7f000001));
  EXPECT_EQ(ip("::1").unmapped(), ip("::1"));
  EXPECT_EQ(ip("::1").to_string(), "::1");
  for (const char* bad : {"", "localhost", "1.2.3", "1.2.3.4.5", "01.2.3.4", "256.0.0.1", "[::1]", "fe80::1%lo", "1.2.3.4 "})
    EXPECT_FALSE(IpAddress::parse(bad).has_value()) << bad;
}

TEST(AddressAllowList, BadEntriesAreNamedWithTheirIndexAndText) {
  EXPECT_EQ(error_of({"10.0.0.0/8", "10.0.0.256"}),
            "allow-list[1] '10.0.0.256': expected an IP address or network (a.b.c.d, a.b.c.d/n, x::y, x::/n)");
  EXPECT_THAT(error_of({"10.0.0.0/33"}), HasSubstr("prefix length 0..32"));
  EXPECT_THAT(error_of({"fd00::/129"}), HasSubstr("prefix length 0..128"));
  EXPECT_THAT(error_of({"10.0.0.0/"}), HasSubstr("prefix length"));
  EXPECT_THAT(error_of({"10.0.0.0/8x"}), HasSubstr("prefix length"));
  EXPECT_THAT(error_of({"10.0.0.0/-0"}), HasSubstr("prefix length"));
  EXPECT_EQ(error_of({"10.0.0.1/8"}, "allowed_peers"), "allowed_peers[0] '10.0.0.1/8': host bits set; did you mean 10.0.0.0/8?");
  EXPECT_THAT(error_of({"fd00::1/8"}), HasSubstr("did you mean fd00::/8?"));
  EXPECT_THAT(error_of({"10.0.0.1:80"}), HasSubstr("without a port"));
  EXPECT_THAT(error_of({"[::1]:80"}), HasSubstr("without brackets or a port"));
  EXPECT_THAT(error_of({"localhost"}), HasSubstr("[0] 'localhost'"));
  EXPECT_THAT(error_of({""}), HasSubstr("allow-list[0] '': empty entry"));
  try {
    (void)IpNetwork::parse("10.0.0.1/8");
    ADD_FAILURE() << "no error";
  } catch (const telementor::InvalidArgument& e) {
    EXPECT_STREQ(e.what(), "'10.0.0.1/8': host bits set; did you mean 10.0.0.0/8?");
  }
  EXPECT_FALSE(IpNetwork::try_parse("10.0.0.1/8").has_value());  // no reason asked for: none given
}

}  // namespace
}  // namespace telementor::core
