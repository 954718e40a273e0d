#pragma once
// Challenge-response proofs for a local channel (the HRTC <-> VE station TCP channel,
// docs/security.md "The VE channel"): each side sends a fresh random nonce and proves it
// holds the shared 32-byte secret by a MAC over both nonces, its side and the role of the
// site. The proof key is derived from the secret (crypto_kdf, context "tmveauth"), so a
// proof can never be replayed as a haptic datagram tag or the other way round, and a
// client proof is never accepted as a server proof. Not real-time code (setup, I/O thread).

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "telementor/security/authenticator.hpp"

namespace telementor::security {

inline constexpr std::size_t kNonceBytes = 32;
inline constexpr std::size_t kProofBytes = 32;
using Nonce = std::array<std::uint8_t, kNonceBytes>;
using Proof = std::array<std::uint8_t, kProofBytes>;

/// Which end of the channel a proof speaks for.
enum class ProofSide : std::uint8_t { client = 1, server = 2 };

/// A fresh nonce from the OS CSPRNG (libsodium randombytes_buf).
[[nodiscard]] Nonce random_nonce();

/// MAC(derived key, side | role | client_nonce | server_nonce): HMAC-SHA-512-256.
/// `role` is the site's role as a number (the channel's own encoding).
[[nodiscard]] Proof challenge_proof(const SessionKey& secret, ProofSide side, std::uint8_t role, const Nonce& client_nonce,
                                    const Nonce& server_nonce);

/// Constant-time check of a received proof; false for a proof of the wrong length.
[[nodiscard]] bool verify_challenge_proof(const SessionKey& secret, ProofSide side, std::uint8_t role,
                                          const Nonce& client_nonce, const Nonce& server_nonce,
                                          std::span<const std::uint8_t> proof);

}  // namespace telementor::security
