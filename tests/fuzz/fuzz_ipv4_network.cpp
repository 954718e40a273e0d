// Fuzzes the allow-list entry parser (config text for the VE channel). Any input parses or
// throws telementor::InvalidArgument; a parsed network prints back to text that parses to itself
// and contains its own address.
#include <stdexcept>
#include <string_view>

#include "fuzz_check.hpp"
#include "telementor/error.hpp"
#include "telementor/core/allow_list.hpp"

using telementor::core::Ipv4Network;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const Ipv4Network n = Ipv4Network::parse(text);
    FUZZ_CHECK(n.prefix_bits >= 0 && n.prefix_bits <= 32);
    FUZZ_CHECK(Ipv4Network::parse(n.to_string()) == n);
    FUZZ_CHECK(n.contains(n.address));
  } catch (const telementor::InvalidArgument&) {
  }
  return 0;
}
