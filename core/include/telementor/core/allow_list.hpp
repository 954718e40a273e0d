#pragma once
// Which peers may connect to a TCP listener (the VE station channel). That channel is not
// authenticated cryptographically; it relies on listening on loopback or on this list
// (docs/security.md). IPv4 and IPv6 alike; an IPv4 peer seen on a dual-stack socket as
// ::ffff:a.b.c.d is judged as a.b.c.d.

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace telementor::core {

/// An IP address, IPv4 or IPv6.
struct IpAddress {
  enum class Family : std::uint8_t { v4, v6 };
  Family family = Family::v4;
  std::array<std::uint8_t, 16> bytes{};  ///< network byte order; an IPv4 address in the first 4, the rest zero

  /// From an IPv4 address in host byte order (127.0.0.1 == 0x7f000001).
  [[nodiscard]] static IpAddress v4(std::uint32_t host_order) noexcept;
  /// From the 16 bytes of an IPv6 address (network byte order).
  [[nodiscard]] static IpAddress v6(const std::array<std::uint8_t, 16>& bytes) noexcept;
  /// A literal: "a.b.c.d" (four decimal octets) or an IPv6 text form ("::1", "fd00::7",
  /// "::ffff:10.0.0.1"); no brackets, port or zone. nullopt for anything else.
  [[nodiscard]] static std::optional<IpAddress> parse(std::string_view text);

  /// 32 or 128.
  [[nodiscard]] int bit_count() const noexcept { return family == Family::v4 ? 32 : 128; }
  /// An IPv4-mapped IPv6 address (::ffff:a.b.c.d) as the IPv4 address; anything else as is.
  [[nodiscard]] IpAddress unmapped() const noexcept;
  /// The canonical text ("10.1.2.3", "fd00::7").
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const IpAddress&, const IpAddress&) = default;
};

/// An IP network: address/prefix, host bits zero, e.g. 10.0.0.0/8 or fd00::/8.
struct IpNetwork {
  IpAddress address{};  ///< host bits zero
  int prefix_bits = 32; ///< 0..32 (IPv4) or 0..128 (IPv6)

  /// Parses "a.b.c.d", "a.b.c.d/n", "x::y", "x::/n" (an address alone is a /32 or /128). Host
  /// bits must be zero ("10.0.0.1/8" is refused as a likely typo, with the network it would
  /// mean); an IPv4-mapped network (::ffff:a.b.c.d/n, n >= 96) is the IPv4 one. On failure:
  /// nullopt and, when `why` is given, the reason (without the text).
  [[nodiscard]] static std::optional<IpNetwork> try_parse(std::string_view text, std::string* why = nullptr);
  /// try_parse that throws telementor::InvalidArgument "'<text>': <reason>".
  [[nodiscard]] static IpNetwork parse(std::string_view text);

  /// Is `a` inside this network? Families must match (use IpAddress::unmapped() first, as
  /// AddressAllowList::allows does). noexcept, no allocation.
  [[nodiscard]] bool contains(const IpAddress& a) const noexcept;
  /// "10.0.0.0/8", "fd00::/8"; parses back to the same network.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const IpNetwork&, const IpNetwork&) = default;
};

/// An allow-list of IP networks. Default-constructed (or from an empty list): loopback only,
/// 127.0.0.0/8 and ::1. allows() is noexcept and allocation-free (safe in an accept handler).
class AddressAllowList {
 public:
  AddressAllowList();
  explicit AddressAllowList(std::vector<IpNetwork> networks) : networks_(std::move(networks)) {}
  /// From config strings; an empty list means loopback only. Throws telementor::InvalidArgument
  /// naming the entry: "<name>[<index>] '<text>': <reason>", e.g.
  /// "allowed_peers[1] '10.0.0.1/8': host bits set; did you mean 10.0.0.0/8?".
  [[nodiscard]] static AddressAllowList from_strings(const std::vector<std::string>& entries,
                                                     std::string_view name = "allow-list");

  /// Is `a` (an IPv4-mapped address counts as its IPv4 address) inside any listed network?
  [[nodiscard]] bool allows(const IpAddress& a) const noexcept;
  [[nodiscard]] const std::vector<IpNetwork>& networks() const noexcept { return networks_; }

 private:
  std::vector<IpNetwork> networks_;
};

}  // namespace telementor::core
