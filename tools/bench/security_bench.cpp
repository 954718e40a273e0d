// Cost of authenticating one haptic datagram: seal, seal+open, and the drop paths an attacker
// can trigger (a replay, dropped before the MAC; a forgery, dropped by the MAC).
//   build/dev/tools/security_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <array>
#include <cstdint>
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

}  // namespace

BENCHMARK_MAIN();
