#include "telementor/error.hpp"
#include "telementor/core/transport.hpp"

#include <charconv>
#include <stdexcept>

namespace telementor::core {

namespace {
class TransportCategory final : public std::error_category {
 public:
  const char* name() const noexcept override { return "telementor.transport"; }
  std::string message(int ev) const override {
    switch (static_cast<TransportErrc>(ev)) {
      case TransportErrc::ok: return "ok";
      case TransportErrc::would_block: return "nothing ready (would block)";
      case TransportErrc::too_large: return "datagram larger than the transport's limit";
      case TransportErrc::closed: return "transport closed";
      case TransportErrc::io_error: return "I/O error";
    }
    return "unknown transport error";
  }
};
}  // namespace

const std::error_category& transport_category() noexcept {
  static const TransportCategory category;
  return category;
}

std::string Endpoint::to_string() const {
  return std::to_string((address >> 24) & 0xff) + "." + std::to_string((address >> 16) & 0xff) + "." +
         std::to_string((address >> 8) & 0xff) + "." + std::to_string(address & 0xff) + ":" + std::to_string(port);
}

Endpoint Endpoint::parse(const std::string& text) {
  Endpoint e;
  const char* p = text.data();
  const char* end = text.data() + text.size();
  for (int i = 0; i < 4; ++i) {
    unsigned octet = 0;
    auto [next, ec] = std::from_chars(p, end, octet);
    if (ec != std::errc{} || octet > 255 || (i < 3 && (next == end || *next != '.'))) {
      throw InvalidArgument("expected an IPv4 address a.b.c.d[:port], got '" + text + "'");
    }
    e.address = (e.address << 8) | octet;
    p = (i < 3) ? next + 1 : next;
  }
  if (p != end) {
    unsigned port = 0;
    if (*p != ':') throw InvalidArgument("expected ':' before the port in '" + text + "'");
    auto [next, ec] = std::from_chars(p + 1, end, port);
    if (ec != std::errc{} || next != end || port > 65535) {
      throw InvalidArgument("expected a port 0..65535 in '" + text + "'");
    }
    e.port = static_cast<std::uint16_t>(port);
  }
  return e;
}

}  // namespace telementor::core
