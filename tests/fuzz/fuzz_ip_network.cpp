// Fuzzes the allow-list entry parser (config text for the VE channel), IPv4 and IPv6. Any input
// parses or throws telementor::InvalidArgument (and try_parse agrees, with a reason); a parsed
// network has a prefix within its family, prints back to text that parses to itself and
// contains its own address; an allow-list of it allows that address.
#include <stdexcept>
#include <string>
#include <string_view>

#include "fuzz_check.hpp"
#include "telementor/core/allow_list.hpp"
#include "telementor/error.hpp"

using telementor::core::AddressAllowList;
using telementor::core::IpNetwork;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  std::string why;
  const auto tried = IpNetwork::try_parse(text, &why);
  FUZZ_CHECK(tried.has_value() == why.empty());
  try {
    const IpNetwork n = IpNetwork::parse(text);
    FUZZ_CHECK(tried.has_value() && *tried == n);
    FUZZ_CHECK(n.prefix_bits >= 0 && n.prefix_bits <= n.address.bit_count());
    FUZZ_CHECK(IpNetwork::parse(n.to_string()) == n);
    FUZZ_CHECK(n.contains(n.address));
    FUZZ_CHECK(AddressAllowList({n}).allows(n.address));
  } catch (const telementor::InvalidArgument&) {
    FUZZ_CHECK(!tried.has_value());
  }
  return 0;
}
