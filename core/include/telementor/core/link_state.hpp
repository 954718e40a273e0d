#pragma once
// The state of the haptic link between the two sites, as the channel, the servo, the VE
// channel and the VE stations all see it (Appendix C.4: down after M·T_s + T_d^max of
// silence).

#include <cstdint>
#include <string_view>

namespace telementor::core {

enum class LinkState : std::uint8_t {
  down = 0,         ///< no peer, or the peer has been silent longer than M·T_s + T_d^max
  handshaking = 1,  ///< a peer answers but the session (clock sync) is not ready
  up = 2,           ///< samples are flowing; the remote state is usable
};

/// "down", "handshaking", "up".
[[nodiscard]] std::string_view to_string(LinkState s) noexcept;

}  // namespace telementor::core
