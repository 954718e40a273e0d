#include "telementor/error.hpp"
#include "telementor/core/allow_list.hpp"

#include <charconv>
#include <stdexcept>

#include "telementor/core/transport.hpp"

namespace telementor::core {

namespace {
std::uint32_t mask_of(int prefix_bits) noexcept {
  return prefix_bits == 0 ? 0U : ~std::uint32_t{0} << (32 - prefix_bits);
}
}  // namespace

Ipv4Network Ipv4Network::parse(std::string_view text) {
  const std::string quoted = "'" + std::string(text) + "'";
  const std::size_t slash = text.find('/');
  const std::string_view addr = text.substr(0, slash);
  Ipv4Network n;
  // Endpoint::parse does the dotted quad; a port would be meaningless here.
  if (addr.find(':') != std::string_view::npos) {
    throw InvalidArgument("expected an IPv4 address or CIDR a.b.c.d[/n], got " + quoted + " (no port here)");
  }
  try {
    n.address = Endpoint::parse(std::string(addr)).address;
  } catch (const InvalidArgument&) {
    throw InvalidArgument("expected an IPv4 address or CIDR a.b.c.d[/n], got " + quoted);
  }
  if (slash != std::string_view::npos) {
    const std::string_view bits = text.substr(slash + 1);
    int value = -1;
    const auto [end, ec] = std::from_chars(bits.data(), bits.data() + bits.size(), value);
    if (bits.empty() || ec != std::errc{} || end != bits.data() + bits.size() || value < 0 || value > 32) {
      throw InvalidArgument("expected a prefix length 0..32 after '/' in " + quoted);
    }
    n.prefix_bits = value;
  }
  if ((n.address & ~mask_of(n.prefix_bits)) != 0) {
    throw InvalidArgument("host bits set in " + quoted + "; did you mean " +
                                Ipv4Network{n.address & mask_of(n.prefix_bits), n.prefix_bits}.to_string() + "?");
  }
  return n;
}

bool Ipv4Network::contains(std::uint32_t ipv4) const noexcept {
  return (ipv4 & mask_of(prefix_bits)) == address;
}

std::string Ipv4Network::to_string() const {
  std::string s = Endpoint{address, 0}.to_string();
  s.erase(s.rfind(':'));
  return s + "/" + std::to_string(prefix_bits);
}

AddressAllowList::AddressAllowList() : networks_{Ipv4Network{0x7f000000U, 8}} {}

AddressAllowList AddressAllowList::from_strings(const std::vector<std::string>& entries) {
  if (entries.empty()) return AddressAllowList{};
  std::vector<Ipv4Network> nets;
  nets.reserve(entries.size());
  for (std::size_t i = 0; i < entries.size(); ++i) {
    try {
      nets.push_back(Ipv4Network::parse(entries[i]));
    } catch (const InvalidArgument& e) {
      throw InvalidArgument("allow-list entry " + std::to_string(i) + ": " + e.what());
    }
  }
  return AddressAllowList(std::move(nets));
}

bool AddressAllowList::allows(std::uint32_t ipv4) const noexcept {
  for (const Ipv4Network& n : networks_) {
    if (n.contains(ipv4)) return true;
  }
  return false;
}

}  // namespace telementor::core
