// Cost of authenticating one haptic datagram: seal, seal+open, and the drop paths an attacker
// can trigger (a replay, dropped before the MAC; a forgery, dropped by the MAC); and the
// candidate MACs side by side, verifying a forged tag on the datagram sizes we send (a
// forgery flood pays exactly one verify per datagram): HMAC-SHA-512-256 (wire version 1), keyed
// BLAKE2b (crypto_generichash, wire version 2: what Authenticator uses), Poly1305 under a per-datagram ChaCha20 key (the
// crypto_onetimeauth construction, and the same as ChaCha20-Poly1305 AEAD with the datagram
// as associated data) and SipHash-2-4 (crypto_shorthash, 64-bit tag) for scale.
//   build/dev/tools/security_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
// docs/security.md ("Which MAC, under a flood") quotes the figures.
#include <benchmark/benchmark.h>
#include <sodium.h>

#include <array>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "telementor/security/authenticator.hpp"

namespace {

using namespace telementor;
using namespace telementor::security;

AuthenticatorConfig config(std::uint8_t local, std::uint8_t peer) {
  AuthenticatorConfig c;
  c.session_id = 1;
  c.local_id = local;
  c.peer_id = peer;
  c.initial_sequence = 1;
  return c;
}

const SessionKey& key() {
  static const SessionKey k = SessionKey::generate();
  return k;
}

void BM_Seal(benchmark::State& state) {
  Authenticator a(key(), config(1, 2));
  std::vector<std::byte> payload(static_cast<std::size_t>(state.range(0)));
  std::array<std::byte, core::kMaxDatagramBytes> wire{};
  std::size_t n = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(a.seal(payload, wire, n));
    benchmark::DoNotOptimize(wire.data());
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * state.range(0));
}
BENCHMARK(BM_Seal)->Arg(100)->Arg(512);

void BM_SealOpen(benchmark::State& state) {
  Authenticator a(key(), config(1, 2));
  Authenticator b(key(), config(2, 1));
  std::vector<std::byte> payload(static_cast<std::size_t>(state.range(0)));
  std::array<std::byte, core::kMaxDatagramBytes> wire{};
  std::size_t n = 0;
  std::span<const std::byte> out;
  for (auto _ : state) {
    a.seal(payload, wire, n);
    benchmark::DoNotOptimize(b.open(std::span(wire.data(), n), core::Endpoint{}, out));
  }
}
BENCHMARK(BM_SealOpen)->Arg(100)->Arg(512);

void BM_DropReplay(benchmark::State& state) {
  Authenticator a(key(), config(1, 2));
  Authenticator b(key(), config(2, 1));
  std::array<std::byte, 100> payload{};
  std::array<std::byte, core::kMaxDatagramBytes> wire{};
  std::size_t n = 0;
  std::span<const std::byte> out;
  a.seal(payload, wire, n);
  b.open(std::span(wire.data(), n), core::Endpoint{}, out);
  for (auto _ : state) benchmark::DoNotOptimize(b.open(std::span(wire.data(), n), core::Endpoint{}, out));
}
BENCHMARK(BM_DropReplay);

void BM_DropForgery(benchmark::State& state) {
  Authenticator b(key(), config(2, 1));
  Authenticator forger(SessionKey::generate(), config(1, 2));
  std::array<std::byte, 100> payload{};
  std::array<std::byte, core::kMaxDatagramBytes> wire{};
  std::size_t n = 0;
  std::span<const std::byte> out;
  forger.seal(payload, wire, n);
  for (auto _ : state) benchmark::DoNotOptimize(b.open(std::span(wire.data(), n), core::Endpoint{}, out));
}
BENCHMARK(BM_DropForgery);

// ---- the candidate MACs, verifying a forged tag (the flood's cost per datagram) ----------

struct MacInput {
  explicit MacInput(std::size_t n) : message(n, std::byte{0x5a}) {
    if (sodium_init() < 0) std::abort();
    randombytes_buf(key.data(), key.size());
    randombytes_buf(tag.data(), tag.size());  // wrong with overwhelming probability
  }
  std::vector<std::byte> message;
  std::array<unsigned char, 32> key{};
  std::array<unsigned char, 32> tag{};
  const unsigned char* m() const { return reinterpret_cast<const unsigned char*>(message.data()); }
};

void BM_VerifyHmacSha512256(benchmark::State& state) {
  const MacInput in(static_cast<std::size_t>(state.range(0)));
  for (auto _ : state) {
    benchmark::DoNotOptimize(crypto_auth_hmacsha512256_verify(in.tag.data(), in.m(), in.message.size(), in.key.data()));
  }
}
BENCHMARK(BM_VerifyHmacSha512256)->Arg(100)->Arg(512);

void BM_VerifyKeyedBlake2b256(benchmark::State& state) {
  const MacInput in(static_cast<std::size_t>(state.range(0)));
  std::array<unsigned char, 32> mac{};
  for (auto _ : state) {
    crypto_generichash(mac.data(), mac.size(), in.m(), in.message.size(), in.key.data(), in.key.size());
    benchmark::DoNotOptimize(crypto_verify_32(mac.data(), in.tag.data()));
  }
}
BENCHMARK(BM_VerifyKeyedBlake2b256)->Arg(100)->Arg(512);

void BM_VerifyKeyedBlake2b128(benchmark::State& state) {
  const MacInput in(static_cast<std::size_t>(state.range(0)));
  std::array<unsigned char, 16> mac{};
  for (auto _ : state) {
    crypto_generichash(mac.data(), mac.size(), in.m(), in.message.size(), in.key.data(), in.key.size());
    benchmark::DoNotOptimize(crypto_verify_16(mac.data(), in.tag.data()));
  }
}
BENCHMARK(BM_VerifyKeyedBlake2b128)->Arg(100)->Arg(512);

void BM_VerifyChaCha20Poly1305(benchmark::State& state) {
  // crypto_onetimeauth needs a fresh key per message: the first 32 bytes of the ChaCha20
  // stream under (key, nonce = the datagram's sequence), as the AEAD constructions do.
  const MacInput in(static_cast<std::size_t>(state.range(0)));
  std::array<unsigned char, crypto_stream_chacha20_ietf_NONCEBYTES> nonce{};
  std::array<unsigned char, crypto_onetimeauth_KEYBYTES> one_time{};
  std::uint64_t seq = 0;
  for (auto _ : state) {
    std::memcpy(nonce.data(), &++seq, sizeof seq);
    crypto_stream_chacha20_ietf(one_time.data(), one_time.size(), nonce.data(), in.key.data());
    benchmark::DoNotOptimize(crypto_onetimeauth_verify(in.tag.data(), in.m(), in.message.size(), one_time.data()));
  }
}
BENCHMARK(BM_VerifyChaCha20Poly1305)->Arg(100)->Arg(512);

void BM_VerifyAeadChaCha20Poly1305AdOnly(benchmark::State& state) {
  const MacInput in(static_cast<std::size_t>(state.range(0)));
  std::array<unsigned char, crypto_aead_chacha20poly1305_ietf_NPUBBYTES> nonce{};
  std::uint64_t seq = 0;
  std::array<unsigned char, 1> none{};  // no ciphertext: the datagram is all associated data
  for (auto _ : state) {
    std::memcpy(nonce.data(), &++seq, sizeof seq);
    benchmark::DoNotOptimize(crypto_aead_chacha20poly1305_ietf_decrypt_detached(
        none.data(), nullptr, none.data(), 0, in.tag.data(), in.m(), in.message.size(), nonce.data(), in.key.data()));
  }
}
BENCHMARK(BM_VerifyAeadChaCha20Poly1305AdOnly)->Arg(100)->Arg(512);

void BM_VerifySipHash24(benchmark::State& state) {
  const MacInput in(static_cast<std::size_t>(state.range(0)));
  std::array<unsigned char, crypto_shorthash_BYTES> mac{};
  for (auto _ : state) {
    crypto_shorthash(mac.data(), in.m(), in.message.size(), in.key.data());
    benchmark::DoNotOptimize(sodium_memcmp(mac.data(), in.tag.data(), mac.size()));
  }
}
BENCHMARK(BM_VerifySipHash24)->Arg(100)->Arg(512);

}  // namespace

BENCHMARK_MAIN();
