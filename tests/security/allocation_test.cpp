// Steady-state seal/open must not allocate: counted with a replaced global operator new
// (this test is its own executable so the replacement touches nothing else).
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "support/allocation_counter.hpp"
#include "telementor/core/memory_transport.hpp"
#include "telementor/security/authenticator.hpp"

using telementor::test::g_allocations;

namespace telementor::security {
namespace {

AuthenticatorConfig config(std::uint8_t local, std::uint8_t peer) {
  AuthenticatorConfig c;
  c.session_id = 42;
  c.local_id = local;
  c.peer_id = peer;
  c.initial_sequence = 1;
  return c;
}

TEST(Allocation, ReplacedNewIsCounting) {
  const std::size_t before = g_allocations.load();
  // Through a volatile pointer: the compiler may not elide the allocation.
  int* volatile p = new int(3);
  delete p;
  EXPECT_EQ(g_allocations.load(), before + 1);
}

TEST(Allocation, TenThousandSealOpenAllocateNothing) {
  const SessionKey key = SessionKey::generate();
  Authenticator a(key, config(1, 2));
  Authenticator b(key, config(2, 1));
  std::array<std::byte, 96> payload{};
  std::array<std::byte, core::kMaxDatagramBytes> wire{};
  std::size_t accepted = 0;
  const std::size_t before = g_allocations.load();
  for (int i = 0; i < 10'000; ++i) {
    payload[0] = static_cast<std::byte>(i);
    std::size_t n = 0;
    if (a.seal(payload, wire, n) != SecurityStatus::ok) break;
    std::span<const std::byte> out;
    if (b.open(std::span(wire.data(), n), core::Endpoint{}, out) == SecurityStatus::ok) ++accepted;
    // A replay and a forgery (fresh sequence number, so the MAC is what fails) on the drop path too.
    b.open(std::span(wire.data(), n), core::Endpoint{}, out);
    wire[12] ^= std::byte{0x80};
    b.open(std::span(wire.data(), n), core::Endpoint{}, out);
    (void)b.counters();
  }
  const std::size_t after = g_allocations.load();
  EXPECT_EQ(after - before, 0u);
  EXPECT_EQ(accepted, 10'000u);
  EXPECT_EQ(b.counters().count(SecurityStatus::replayed), 10'000u);
  EXPECT_EQ(b.counters().count(SecurityStatus::bad_mac), 10'000u);
}

TEST(Allocation, AuthenticatedTransportSteadyStateAllocatesNothing) {
  core::SimulatedClock clock;
  auto [x, y] = core::MemoryTransport::make_pair(clock, 16);
  const SessionKey key = SessionKey::generate();
  Authenticator a(key, config(1, 2));
  Authenticator b(key, config(2, 1));
  AuthenticatedTransport ta(*x, a);
  AuthenticatedTransport tb(*y, b);
  std::array<std::byte, 64> payload{};
  std::array<std::byte, 256> rx{};
  std::size_t got = 0;
  const std::size_t before = g_allocations.load();
  for (int i = 0; i < 10'000; ++i) {
    payload[1] = static_cast<std::byte>(i);
    if (ta.send(payload)) break;
    core::DatagramInfo info;
    if (!tb.receive(rx, info) && info.size == payload.size()) ++got;
  }
  EXPECT_EQ(g_allocations.load() - before, 0u);
  EXPECT_EQ(got, 10'000u);
}

}  // namespace
}  // namespace telementor::security
