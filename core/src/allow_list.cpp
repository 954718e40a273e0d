#include "telementor/core/allow_list.hpp"

#include <arpa/inet.h>

#include <algorithm>
#include <charconv>

#include "telementor/error.hpp"

namespace telementor::core {

namespace {

constexpr std::string_view kForms = "expected an IP address or network (a.b.c.d, a.b.c.d/n, x::y, x::/n)";

bool is_v4_mapped(const std::array<std::uint8_t, 16>& b) noexcept {
  return std::all_of(b.begin(), b.begin() + 10, [](std::uint8_t x) { return x == 0; }) && b[10] == 0xff && b[11] == 0xff;
}

// Bit i (0 = the most significant bit of byte 0).
bool bit(const std::array<std::uint8_t, 16>& b, int i) noexcept {
  return (b[static_cast<std::size_t>(i / 8)] & (0x80U >> (i % 8))) != 0;
}

std::optional<IpNetwork> fail(std::string* why, std::string reason) {
  if (why != nullptr) *why = std::move(reason);
  return std::nullopt;
}

}  // namespace

IpAddress IpAddress::v4(std::uint32_t host_order) noexcept {
  IpAddress a;
  a.family = Family::v4;
  for (std::size_t i = 0; i < 4; ++i) a.bytes[i] = static_cast<std::uint8_t>(host_order >> (24 - 8 * i));
  return a;
}

IpAddress IpAddress::v6(const std::array<std::uint8_t, 16>& bytes) noexcept {
  IpAddress a;
  a.family = Family::v6;
  a.bytes = bytes;
  return a;
}

std::optional<IpAddress> IpAddress::parse(std::string_view text) {
  // inet_pton wants a C string: no embedded NUL, and nothing longer than an IPv6 text form.
  if (text.empty() || text.size() > 64 || text.find('\0') != std::string_view::npos) return std::nullopt;
  const std::string s(text);
  IpAddress a;
  if (::inet_pton(AF_INET, s.c_str(), a.bytes.data()) == 1) {
    a.family = Family::v4;
    return a;
  }
  if (::inet_pton(AF_INET6, s.c_str(), a.bytes.data()) == 1) {
    a.family = Family::v6;
    return a;
  }
  return std::nullopt;
}

IpAddress IpAddress::unmapped() const noexcept {
  if (family != Family::v6 || !is_v4_mapped(bytes)) return *this;
  IpAddress a;
  a.family = Family::v4;
  std::copy(bytes.begin() + 12, bytes.end(), a.bytes.begin());
  return a;
}

std::string IpAddress::to_string() const {
  char buf[INET6_ADDRSTRLEN] = {};
  const int af = family == Family::v4 ? AF_INET : AF_INET6;
  return ::inet_ntop(af, bytes.data(), buf, sizeof buf) != nullptr ? std::string(buf) : std::string("?");
}

std::optional<IpNetwork> IpNetwork::try_parse(std::string_view text, std::string* why) {
  if (text.empty()) return fail(why, "empty entry; " + std::string(kForms));
  const std::size_t slash = text.find('/');
  const std::string_view addr = text.substr(0, slash);
  if (addr.starts_with('['))
    return fail(why, std::string(kForms) + ", without brackets or a port");
  if (addr.find('.') != std::string_view::npos && std::count(addr.begin(), addr.end(), ':') == 1)
    return fail(why, std::string(kForms) + ", without a port");
  const std::optional<IpAddress> a = IpAddress::parse(addr);
  if (!a) return fail(why, std::string(kForms));
  IpNetwork n;
  n.address = *a;
  const int max_bits = a->bit_count();
  n.prefix_bits = max_bits;
  if (slash != std::string_view::npos) {
    const std::string_view digits = text.substr(slash + 1);
    int value = -1;
    const auto [end, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), value);
    if (digits.empty() || digits.front() == '-' || ec != std::errc{} || end != digits.data() + digits.size() ||
        value < 0 || value > max_bits)
      return fail(why, "expected a prefix length 0.." + std::to_string(max_bits) + " after '/'");
    n.prefix_bits = value;
  }
  for (int i = n.prefix_bits; i < max_bits; ++i) {
    if (!bit(n.address.bytes, i)) continue;
    IpNetwork meant = n;
    for (int j = n.prefix_bits; j < max_bits; ++j)
      meant.address.bytes[static_cast<std::size_t>(j / 8)] &= static_cast<std::uint8_t>(~(0x80U >> (j % 8)));
    return fail(why, "host bits set; did you mean " + meant.to_string() + "?");
  }
  // ::ffff:a.b.c.d/n is the IPv4 network: the peers it means are judged as IPv4 (allows()).
  if (n.address.family == IpAddress::Family::v6 && n.prefix_bits >= 96 && is_v4_mapped(n.address.bytes)) {
    n.address = n.address.unmapped();
    n.prefix_bits -= 96;
  }
  return n;
}

IpNetwork IpNetwork::parse(std::string_view text) {
  std::string why;
  const std::optional<IpNetwork> n = try_parse(text, &why);
  if (!n) throw InvalidArgument("'" + std::string(text) + "': " + why);
  return *n;
}

bool IpNetwork::contains(const IpAddress& a) const noexcept {
  if (a.family != address.family) return false;
  for (int i = 0; i < prefix_bits; ++i)
    if (bit(a.bytes, i) != bit(address.bytes, i)) return false;
  return true;
}

std::string IpNetwork::to_string() const { return address.to_string() + "/" + std::to_string(prefix_bits); }

AddressAllowList::AddressAllowList()
    : networks_{IpNetwork{IpAddress::v4(0x7f000000U), 8},
                IpNetwork{IpAddress::v6({0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1}), 128}} {}

AddressAllowList AddressAllowList::from_strings(const std::vector<std::string>& entries, std::string_view name) {
  if (entries.empty()) return AddressAllowList{};
  std::vector<IpNetwork> nets;
  nets.reserve(entries.size());
  for (std::size_t i = 0; i < entries.size(); ++i) {
    std::string why;
    const std::optional<IpNetwork> n = IpNetwork::try_parse(entries[i], &why);
    if (!n) {
      std::string msg(name);
      msg.append("[").append(std::to_string(i)).append("] '").append(entries[i]).append("': ").append(why);
      throw InvalidArgument(msg);
    }
    nets.push_back(*n);
  }
  return AddressAllowList(std::move(nets));
}

bool AddressAllowList::allows(const IpAddress& a) const noexcept {
  const IpAddress peer = a.unmapped();
  return std::any_of(networks_.begin(), networks_.end(), [&](const IpNetwork& n) { return n.contains(peer); });
}

}  // namespace telementor::core
