#include "telementor/security/challenge.hpp"

#include <sodium.h>

#include "telementor/error.hpp"

namespace telementor::security {

namespace {

static_assert(kProofBytes == crypto_auth_BYTES);
static_assert(kKeyBytes == crypto_auth_KEYBYTES);

void init() {
  if (sodium_init() < 0) throw IoError("libsodium failed to initialise (sodium_init)");
}

}  // namespace

Nonce random_nonce() {
  init();
  Nonce n{};
  randombytes_buf(n.data(), n.size());
  return n;
}

Proof challenge_proof(const SessionKey& secret, ProofSide side, std::uint8_t role, const Nonce& client_nonce,
                      const Nonce& server_nonce) {
  init();
  // Its own subkey: the haptic link derives with context "tmhaptic", this with "tmveauth".
  static constexpr char kContext[crypto_kdf_CONTEXTBYTES] = {'t', 'm', 'v', 'e', 'a', 'u', 't', 'h'};
  std::array<std::uint8_t, kKeyBytes> key{};
  if (crypto_kdf_derive_from_key(key.data(), key.size(), 1, kContext, secret.bytes().data()) != 0)
    throw IoError("libsodium crypto_kdf_derive_from_key failed");
  static constexpr unsigned char kLabel[] = "telementor ve channel v2";
  std::array<std::uint8_t, sizeof kLabel - 1 + 2 + 2 * kNonceBytes> msg{};
  std::size_t at = 0;
  for (std::size_t i = 0; i + 1 < sizeof kLabel; ++i) msg[at++] = kLabel[i];
  msg[at++] = static_cast<std::uint8_t>(side);
  msg[at++] = role;
  for (std::uint8_t b : client_nonce) msg[at++] = b;
  for (std::uint8_t b : server_nonce) msg[at++] = b;
  Proof p{};
  crypto_auth(p.data(), msg.data(), msg.size(), key.data());
  sodium_memzero(key.data(), key.size());
  return p;
}

bool verify_challenge_proof(const SessionKey& secret, ProofSide side, std::uint8_t role, const Nonce& client_nonce,
                            const Nonce& server_nonce, std::span<const std::uint8_t> proof) {
  if (proof.size() != kProofBytes) return false;
  const Proof want = challenge_proof(secret, side, role, client_nonce, server_nonce);
  return sodium_memcmp(want.data(), proof.data(), kProofBytes) == 0;
}

}  // namespace telementor::security
