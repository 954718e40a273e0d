#pragma once
// The fixed key and configs shared by the security harnesses and their seed generator, so
// seeds sealed with them authenticate and the fuzzer starts past the MAC check.

#include <array>

#include "telementor/security/authenticator.hpp"

namespace telementor::security::fuzz {

inline SessionKey fixed_key() {
  std::array<std::uint8_t, kKeyBytes> b{};
  for (std::size_t i = 0; i < b.size(); ++i) b[i] = static_cast<std::uint8_t>(0xa5 ^ (i * 7));
  return SessionKey(b);
}

inline constexpr core::Endpoint kPeer{0x7f000001, 40001};
inline constexpr core::Endpoint kStranger{0x7f000001, 40009};

/// The sender whose datagrams the harness receives (sender id 1, session 0xfeed, key id 3).
inline AuthenticatorConfig sender_config() {
  AuthenticatorConfig c;
  c.session_id = 0xfeed;
  c.local_id = 1;
  c.peer_id = 2;
  c.key_id = 3;
  c.initial_sequence = 1000;
  return c;
}

/// The receiver under test.
inline AuthenticatorConfig receiver_config() {
  AuthenticatorConfig c = sender_config();
  c.local_id = 2;
  c.peer_id = 1;
  c.peer = kPeer;
  c.initial_sequence = 1;
  return c;
}

}  // namespace telementor::security::fuzz
