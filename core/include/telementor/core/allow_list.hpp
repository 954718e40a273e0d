#pragma once
// Which peers may connect to a TCP listener (the VE station channel). The VE channel is not
// authenticated cryptographically; it relies on listening on loopback or on this list.

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace telementor::core {

/// An IPv4 network: address/prefix (host byte order), e.g. 10.0.0.0/8.
struct Ipv4Network {
  std::uint32_t address = 0;  ///< host byte order, host bits zero
  int prefix_bits = 32;       ///< 0..32
  /// Parses "a.b.c.d" (a /32) or "a.b.c.d/n". Host bits must be zero ("10.0.0.1/8" is refused
  /// as a likely typo). Throws std::invalid_argument quoting the text.
  static Ipv4Network parse(std::string_view text);
  [[nodiscard]] bool contains(std::uint32_t ipv4) const noexcept;
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const Ipv4Network&, const Ipv4Network&) = default;
};

/// An allow-list of IPv4 networks. Default-constructed: loopback only (127.0.0.0/8).
/// allows() is noexcept and allocation-free (safe in an accept handler).
class AddressAllowList {
 public:
  AddressAllowList();
  explicit AddressAllowList(std::vector<Ipv4Network> networks) : networks_(std::move(networks)) {}
  /// From config strings; an empty list means loopback only. Throws std::invalid_argument
  /// naming the entry's index and text.
  static AddressAllowList from_strings(const std::vector<std::string>& entries);

  /// Is `ipv4` (host byte order) inside any listed network?
  [[nodiscard]] bool allows(std::uint32_t ipv4) const noexcept;
  [[nodiscard]] const std::vector<Ipv4Network>& networks() const noexcept { return networks_; }

 private:
  std::vector<Ipv4Network> networks_;
};

}  // namespace telementor::core
