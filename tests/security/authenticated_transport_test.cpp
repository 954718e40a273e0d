#include <gtest/gtest.h>

#include <cstring>
#include <random>
#include <vector>

#include "telementor/core/memory_transport.hpp"
#include "telementor/security/authenticator.hpp"

namespace telementor::security {
namespace {

// A wire that damages what passes through it (what netem's corruption or a hostile router
// does), placed between the authenticator and the memory pipe, as netem would be.
class CorruptingTransport final : public core::DatagramTransport {
 public:
  enum class Mode { pass, flip_bit, truncate, extend, replay };
  explicit CorruptingTransport(core::DatagramTransport& inner) : inner_(inner) {}
  std::error_code send(std::span<const std::byte> payload) noexcept override {
    std::vector<std::byte> d(payload.begin(), payload.end());
    switch (mode) {
      case Mode::pass: break;
      case Mode::flip_bit: d[rng() % d.size()] ^= std::byte{static_cast<unsigned char>(1u << (rng() % 8))}; break;
      case Mode::truncate: d.resize(rng() % d.size()); break;
      case Mode::extend: d.push_back(std::byte{0}); break;
      case Mode::replay:
        if (auto ec = inner_.send(d)) return ec;
        break;
    }
    return inner_.send(d);
  }
  std::error_code receive(std::span<std::byte> b, core::DatagramInfo& i) noexcept override { return inner_.receive(b, i); }
  Mode mode = Mode::pass;
  std::mt19937 rng{7};

 private:
  core::DatagramTransport& inner_;
};

struct Link {
  core::SimulatedClock clock;
  std::unique_ptr<core::MemoryTransport> a_end, b_end;
  SessionKey key = SessionKey::generate();
  std::unique_ptr<Authenticator> a_auth, b_auth;
  std::unique_ptr<CorruptingTransport> wire;
  std::unique_ptr<AuthenticatedTransport> a, b;
  Link() {
    auto [x, y] = core::MemoryTransport::make_pair(clock, 8192);
    a_end = std::move(x);
    b_end = std::move(y);
    AuthenticatorConfig ca;
    ca.session_id = 77;
    ca.local_id = 1;
    ca.peer_id = 2;
    ca.peer = b_end->local();
    ca.initial_sequence = 1;
    AuthenticatorConfig cb = ca;
    cb.local_id = 2;
    cb.peer_id = 1;
    cb.peer = a_end->local();
    a_auth = std::make_unique<Authenticator>(key, ca);
    b_auth = std::make_unique<Authenticator>(key, cb);
    wire = std::make_unique<CorruptingTransport>(*a_end);
    a = std::make_unique<AuthenticatedTransport>(*wire, *a_auth);
    b = std::make_unique<AuthenticatedTransport>(*b_end, *b_auth);
  }
  // Drains b (receive() gives up after kMaxDropsPerReceive drops, so call until a call
  // neither delivers nor drops); returns the number of datagrams delivered.
  int drain() {
    int n = 0;
    std::array<std::byte, core::kMaxDatagramBytes> buf{};
    core::DatagramInfo info;
    for (;;) {
      const std::uint64_t dropped = b_auth->counters().dropped();
      if (!b->receive(buf, info)) {
        ++n;
      } else if (b_auth->counters().dropped() == dropped) {
        return n;
      }
    }
  }
};

std::vector<std::byte> sample(int i) {
  std::vector<std::byte> v(40);
  for (std::size_t k = 0; k < v.size(); ++k) v[k] = static_cast<std::byte>(i + static_cast<int>(k));
  return v;
}

TEST(AuthenticatedTransport, DeliversPayloadsIntact) {
  Link l;
  ASSERT_FALSE(l.a->send(sample(3)));
  std::array<std::byte, 128> buf{};
  core::DatagramInfo info;
  ASSERT_FALSE(l.b->receive(buf, info));
  EXPECT_EQ(info.size, 40u);
  EXPECT_FALSE(info.truncated);
  EXPECT_EQ(info.from, l.a_end->local());
  EXPECT_EQ(std::memcmp(buf.data(), sample(3).data(), 40), 0);
  EXPECT_EQ(l.b->receive(buf, info), core::TransportErrc::would_block);
}

TEST(AuthenticatedTransport, ShortCallerBufferIsReportedAsTruncated) {
  Link l;
  ASSERT_FALSE(l.a->send(sample(3)));
  std::array<std::byte, 10> buf{};
  core::DatagramInfo info;
  ASSERT_FALSE(l.b->receive(buf, info));
  EXPECT_EQ(info.size, 10u);
  EXPECT_TRUE(info.truncated);
}

TEST(AuthenticatedTransport, CorruptedBytesAreAllDroppedAndCounted) {
  Link l;
  l.wire->mode = CorruptingTransport::Mode::flip_bit;
  for (int i = 0; i < 1000; ++i) ASSERT_FALSE(l.a->send(sample(i)));
  EXPECT_EQ(l.drain(), 0);
  auto c = l.b_auth->counters();
  EXPECT_EQ(c.accepted, 0u);
  EXPECT_EQ(c.dropped(), 1000u);
  // Whatever field a flipped bit lands in, it is caught; most land in payload or tag.
  EXPECT_GT(c.count(SecurityStatus::bad_mac), 700u);

  l.wire->mode = CorruptingTransport::Mode::truncate;
  for (int i = 0; i < 500; ++i) ASSERT_FALSE(l.a->send(sample(i)));
  EXPECT_EQ(l.drain(), 0);
  c = l.b_auth->counters();
  EXPECT_EQ(c.dropped(), 1500u);
  EXPECT_GT(c.count(SecurityStatus::too_short), 0u);

  l.wire->mode = CorruptingTransport::Mode::extend;
  for (int i = 0; i < 100; ++i) ASSERT_FALSE(l.a->send(sample(i)));
  EXPECT_EQ(l.drain(), 0);
  EXPECT_EQ(l.b_auth->counters().dropped(), 1600u);

  // The link recovers as soon as the wire is clean again.
  l.wire->mode = CorruptingTransport::Mode::pass;
  for (int i = 0; i < 10; ++i) ASSERT_FALSE(l.a->send(sample(i)));
  EXPECT_EQ(l.drain(), 10);
  EXPECT_EQ(l.b_auth->counters().accepted, 10u);
}

TEST(AuthenticatedTransport, DuplicatedDatagramsAreDeliveredOnce) {
  Link l;
  l.wire->mode = CorruptingTransport::Mode::replay;
  for (int i = 0; i < 50; ++i) ASSERT_FALSE(l.a->send(sample(i)));
  EXPECT_EQ(l.drain(), 50);
  EXPECT_EQ(l.b_auth->counters().count(SecurityStatus::replayed), 50u);
}

TEST(AuthenticatedTransport, SpoofedSourceIsDropped) {
  Link l;
  // A third party on another port sends a well-formed datagram sealed with the right key.
  core::SimulatedClock clock;
  auto [evil, victim] = core::MemoryTransport::make_pair(clock, 16, core::Endpoint{0x7f000001, 6666}, core::Endpoint{0x7f000001, 40002});
  AuthenticatorConfig c = l.a_auth->config();
  Authenticator forger(l.key, c);
  AuthenticatedTransport evil_t(*evil, forger);
  AuthenticatedTransport victim_t(*victim, *l.b_auth);
  ASSERT_FALSE(evil_t.send(sample(1)));
  std::array<std::byte, 128> buf{};
  core::DatagramInfo info;
  EXPECT_EQ(victim_t.receive(buf, info), core::TransportErrc::would_block);
  EXPECT_EQ(l.b_auth->counters().count(SecurityStatus::unknown_address), 1u);
}

TEST(AuthenticatedTransport, FloodIsDrainedInBoundedSteps) {
  Link l;
  l.wire->mode = CorruptingTransport::Mode::flip_bit;
  for (int i = 0; i < AuthenticatedTransport::kMaxDropsPerReceive + 5; ++i) ASSERT_FALSE(l.a->send(sample(i)));
  l.wire->mode = CorruptingTransport::Mode::pass;
  ASSERT_FALSE(l.a->send(sample(1)));
  std::array<std::byte, 128> buf{};
  core::DatagramInfo info;
  // First call gives up after kMaxDropsPerReceive drops; the next finds the good one.
  EXPECT_EQ(l.b->receive(buf, info), core::TransportErrc::would_block);
  EXPECT_FALSE(l.b->receive(buf, info));
  EXPECT_EQ(l.b_auth->counters().dropped(), static_cast<std::uint64_t>(AuthenticatedTransport::kMaxDropsPerReceive + 5));
}

TEST(AuthenticatedTransport, OversizedPayloadIsRefused) {
  Link l;
  std::vector<std::byte> big(kMaxPayloadBytes + 1);
  EXPECT_EQ(l.a->send(big), core::TransportErrc::too_large);
  big.pop_back();
  EXPECT_FALSE(l.a->send(big));
  std::vector<std::byte> buf(core::kMaxDatagramBytes);
  core::DatagramInfo info;
  EXPECT_FALSE(l.b->receive(buf, info));
  EXPECT_EQ(info.size, kMaxPayloadBytes);
}

}  // namespace
}  // namespace telementor::security
