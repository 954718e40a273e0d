// The documented stack, end to end: channel -> AuthenticatedTransport -> netem -> wire.
// netem sits below the authenticator, so every datagram it corrupts must be dropped by the
// MAC, every duplicate by the replay window, and what gets through must be exactly what was sent.
#include <gtest/gtest.h>

#include <cstring>
#include <set>
#include <vector>

#include "telementor/core/memory_transport.hpp"
#include "telementor/security/authenticator.hpp"
#include "telementor/netem/netem.hpp"

namespace telementor::security {
namespace {

std::array<std::byte, 64> payload_for(std::uint32_t index) {
  std::array<std::byte, 64> p{};
  for (std::size_t k = 0; k < p.size(); ++k) p[k] = static_cast<std::byte>((index * 31 + k * 7) & 0xff);
  std::memcpy(p.data(), &index, sizeof index);
  return p;
}

TEST(NetemBelowAuthenticator, CorruptionAndDuplicatesNeverGetThrough) {
  core::SimulatedClock clock;
  auto [a_end, b_end] = core::MemoryTransport::make_pair(clock, 8192);
  netem::NetemTransport wire(*a_end,
                             netem::NetemConfig::parse("delay 5ms 2ms corrupt 20% duplicate 10% loss 2%"),
                             /*seed=*/20261213, clock);
  const SessionKey key = SessionKey::generate();
  AuthenticatorConfig ca;
  ca.session_id = 9;
  ca.local_id = 1;
  ca.peer_id = 2;
  ca.initial_sequence = 1;
  ca.peer = b_end->local();
  AuthenticatorConfig cb = ca;
  cb.local_id = 2;
  cb.peer_id = 1;
  cb.peer = a_end->local();
  Authenticator auth_a(key, ca);
  Authenticator auth_b(key, cb);
  AuthenticatedTransport sender(wire, auth_a);
  AuthenticatedTransport receiver(*b_end, auth_b);

  constexpr std::uint32_t kSent = 3000;
  std::set<std::uint32_t> got;
  std::array<std::byte, core::kMaxDatagramBytes> buf{};
  const auto drain = [&] {
    core::DatagramInfo info;
    for (;;) {
      const std::uint64_t dropped = auth_b.counters().dropped();
      if (!receiver.receive(buf, info)) {
        ASSERT_EQ(info.size, 64u);
        std::uint32_t index = 0;
        std::memcpy(&index, buf.data(), sizeof index);
        ASSERT_LT(index, kSent);
        const auto expect = payload_for(index);
        ASSERT_EQ(std::memcmp(buf.data(), expect.data(), 64), 0) << "index " << index;
        ASSERT_TRUE(got.insert(index).second) << "delivered twice: " << index;
      } else if (auth_b.counters().dropped() == dropped) {
        return;
      }
    }
  };
  for (std::uint32_t i = 0; i < kSent; ++i) {
    ASSERT_FALSE(sender.send(payload_for(i)));
    clock.advance(std::chrono::milliseconds(1));
    wire.poll();
    drain();
  }
  clock.advance(std::chrono::seconds(1));
  wire.poll();
  drain();

  const netem::Tally& t = wire.tally();
  const SecurityCounters c = auth_b.counters();
  ASSERT_GT(t.corrupted, 300u);
  ASSERT_GT(t.duplicated, 100u);
  // Everything netem handed on was either accepted or dropped, nothing is unaccounted for.
  EXPECT_EQ(c.accepted + c.dropped(), t.delivered);
  EXPECT_EQ(c.accepted, got.size());
  // Every corrupted copy is a drop; duplicates of intact datagrams are replays.
  EXPECT_GE(c.dropped(), t.corrupted);
  EXPECT_GT(c.count(SecurityStatus::replayed), 0u);
  EXPECT_EQ(c.count(SecurityStatus::bad_mac) + c.count(SecurityStatus::bad_header) +
                c.count(SecurityStatus::wrong_sender) + c.count(SecurityStatus::wrong_session) +
                c.count(SecurityStatus::unknown_key) + c.count(SecurityStatus::replayed) +
                c.count(SecurityStatus::too_old),
            c.dropped());
  // Roughly 2 % lost and 20 % corrupted: about three quarters arrive intact.
  EXPECT_GT(got.size(), kSent / 2);
  EXPECT_LT(got.size(), kSent);
}

}  // namespace
}  // namespace telementor::security
