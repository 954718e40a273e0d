// link::LinkStack, the one builder of the link's layers: an authenticated round trip (the
// wire carries sealed datagrams), a wrong key dropped and counted, the emulator present
// only when asked and below the MAC (its duplicates are replays, its corruption a bad MAC),
// the options it refuses, a stack over real sockets, and two channels coming up on it.
#include "telementor/link/stack.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cstring>
#include <memory>
#include <thread>
#include <vector>

#include "telementor/core/memory_transport.hpp"
#include "telementor/error.hpp"
#include "telementor/link/haptic_channel.hpp"

namespace telementor::link {
namespace {

using std::chrono::milliseconds;
using Pair = std::pair<std::unique_ptr<core::MemoryTransport>, std::unique_ptr<core::MemoryTransport>>;

// The wire under the stack, remembering what it carried.
class RecordingWire final : public core::DatagramTransport {
 public:
  explicit RecordingWire(core::DatagramTransport& inner) : inner_(inner) {}
  std::error_code send(std::span<const std::byte> payload) noexcept override {
    sent.emplace_back(payload.begin(), payload.end());
    return inner_.send(payload);
  }
  std::error_code receive(std::span<std::byte> buffer, core::DatagramInfo& info) noexcept override {
    return inner_.receive(buffer, info);
  }
  std::vector<std::vector<std::byte>> sent;

 private:
  core::DatagramTransport& inner_;
};

std::array<std::byte, 40> payload(std::uint8_t seed) {
  std::array<std::byte, 40> p{};
  for (std::size_t i = 0; i < p.size(); ++i) p[i] = static_cast<std::byte>(seed + 3 * i);
  return p;
}

LinkStackOptions over(core::DatagramTransport& wire, core::Role role, const std::optional<StackAuthentication>& auth) {
  LinkStackOptions o;
  o.role = role;
  o.wire = &wire;
  o.authentication = auth;
  return o;
}

// Everything waiting at `stack`'s top.
std::vector<std::vector<std::byte>> drain(LinkStack& stack) {
  std::vector<std::vector<std::byte>> got;
  std::array<std::byte, core::kMaxDatagramBytes> buf{};
  core::DatagramInfo info;
  while (!stack.top().receive(buf, info)) got.emplace_back(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(info.size));
  return got;
}

TEST(LinkStack, AuthenticatedRoundTripCarriesSealedDatagramsOnTheWire) {
  core::SimulatedClock clock;
  Pair wire = core::MemoryTransport::make_pair(clock);
  RecordingWire mentor_wire(*wire.first);
  const StackAuthentication auth = generated_authentication(7);
  LinkStack mentor(over(mentor_wire, core::Role::mentor, auth), clock);
  LinkStack trainee(over(*wire.second, core::Role::trainee, auth), clock);
  ASSERT_TRUE(mentor.authenticated());
  EXPECT_EQ(mentor.netem(), nullptr);
  EXPECT_EQ(mentor.udp(), nullptr);
  EXPECT_EQ(mentor.doorbell(), nullptr);

  const auto p = payload(1);
  ASSERT_FALSE(mentor.top().send(p));
  ASSERT_EQ(mentor_wire.sent.size(), 1u);
  const std::vector<std::byte>& sealed = mentor_wire.sent.front();
  EXPECT_EQ(sealed.size(), p.size() + security::kOverheadBytes);
  EXPECT_EQ(sealed[0], security::kMagic[0]);
  EXPECT_EQ(sealed[3], std::byte{1});  // the mentor's sender id
  const auto got = drain(trainee);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got.front(), std::vector<std::byte>(p.begin(), p.end()));

  ASSERT_FALSE(trainee.top().send(payload(2)));  // and back
  EXPECT_EQ(drain(mentor).size(), 1u);
  const LinkStackCounters c = trainee.counters();
  ASSERT_TRUE(c.security);
  EXPECT_EQ(c.security->accepted, 1u);
  EXPECT_EQ(c.security->sealed, 1u);
  EXPECT_FALSE(c.netem);
  EXPECT_FALSE(c.udp);
}

TEST(LinkStack, AWrongKeyIsDroppedAndCounted) {
  core::SimulatedClock clock;
  Pair wire = core::MemoryTransport::make_pair(clock);
  LinkStack mentor(over(*wire.first, core::Role::mentor, generated_authentication()), clock);
  LinkStack trainee(over(*wire.second, core::Role::trainee, generated_authentication()), clock);  // another key
  for (std::uint8_t i = 0; i < 5; ++i) ASSERT_FALSE(mentor.top().send(payload(i)));
  EXPECT_TRUE(drain(trainee).empty());
  const security::SecurityCounters k = *trainee.counters().security;
  EXPECT_EQ(k.accepted, 0u);
  EXPECT_EQ(k.count(security::SecurityStatus::bad_mac), 5u);
  EXPECT_EQ(k.dropped(), 5u);
}

TEST(LinkStack, UnauthenticatedStackIsTheWireItself) {
  core::SimulatedClock clock;
  Pair wire = core::MemoryTransport::make_pair(clock);
  LinkStack mentor(over(*wire.first, core::Role::mentor, std::nullopt), clock);
  LinkStack trainee(over(*wire.second, core::Role::trainee, std::nullopt), clock);
  EXPECT_FALSE(mentor.authenticated());
  EXPECT_EQ(mentor.authenticator(), nullptr);
  EXPECT_EQ(&mentor.top(), wire.first.get());
  const auto p = payload(9);
  ASSERT_FALSE(mentor.top().send(p));
  const auto got = drain(trainee);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got.front().size(), p.size());  // no header, no tag
  EXPECT_FALSE(trainee.counters().security);
}

TEST(LinkStack, TheEmulatorIsThereWhenAskedAndDelaysTheSealedDatagram) {
  core::SimulatedClock clock;
  Pair wire = core::MemoryTransport::make_pair(clock);
  const StackAuthentication auth = generated_authentication();
  LinkStackOptions mo = over(*wire.first, core::Role::mentor, auth);
  mo.netem = netem::NetemConfig::parse("delay 10ms");
  mo.netem_log_capacity = 16;
  LinkStack mentor(mo, clock);
  LinkStack trainee(over(*wire.second, core::Role::trainee, auth), clock);
  ASSERT_NE(mentor.netem(), nullptr);
  EXPECT_EQ(trainee.netem(), nullptr);
  ASSERT_FALSE(mentor.top().send(payload(3)));
  EXPECT_EQ(mentor.top().next_event_time(), milliseconds(10));  // the emulator's release, through the MAC layer
  EXPECT_TRUE(drain(trainee).empty());
  clock.set(milliseconds(10));
  mentor.netem()->poll();
  EXPECT_EQ(drain(trainee).size(), 1u);
  const LinkStackCounters c = mentor.counters();
  ASSERT_TRUE(c.netem);
  EXPECT_EQ(c.netem->submitted, 1u);
  EXPECT_EQ(c.netem->delivered, 1u);
  ASSERT_EQ(mentor.netem()->log().size(), 1u);
  EXPECT_EQ(mentor.netem()->log()[0].size, 40u + security::kOverheadBytes);  // it emulates the sealed datagram
}

TEST(LinkStack, EmulatedDuplicatesAreReplaysAndCorruptionIsABadMac) {
  core::SimulatedClock clock;
  Pair wire = core::MemoryTransport::make_pair(clock, 1024);
  const StackAuthentication auth = generated_authentication();
  LinkStackOptions mo = over(*wire.first, core::Role::mentor, auth);
  mo.netem = netem::NetemConfig::parse("duplicate 100%");
  LinkStack duplicating(mo, clock);
  LinkStack trainee(over(*wire.second, core::Role::trainee, auth), clock);
  for (std::uint8_t i = 0; i < 20; ++i) ASSERT_FALSE(duplicating.top().send(payload(i)));
  EXPECT_EQ(drain(trainee).size(), 20u);  // each once
  EXPECT_EQ(trainee.counters().security->count(security::SecurityStatus::replayed), 20u);

  Pair wire2 = core::MemoryTransport::make_pair(clock, 1024);
  LinkStackOptions co = over(*wire2.first, core::Role::mentor, auth);
  co.netem = netem::NetemConfig::parse("corrupt 100%");
  co.netem_seed = 5;
  LinkStack corrupting(co, clock);
  LinkStack trainee2(over(*wire2.second, core::Role::trainee, auth), clock);
  for (std::uint8_t i = 0; i < 20; ++i) ASSERT_FALSE(corrupting.top().send(payload(i)));
  EXPECT_TRUE(drain(trainee2).empty());  // not one flipped bit gets through
  const security::SecurityCounters k = *trainee2.counters().security;
  EXPECT_EQ(k.dropped(), 20u);
  EXPECT_GT(k.count(security::SecurityStatus::bad_mac), 10u);  // most flips land in the payload or tag
}

TEST(LinkStack, RefusesOptionsThatMakeNoStack) {
  core::SimulatedClock clock;
  Pair wire = core::MemoryTransport::make_pair(clock);
  LinkStackOptions none;
  EXPECT_THROW(LinkStack(none, clock), InvalidArgument);  // no wire
  LinkStackOptions both = over(*wire.first, core::Role::mentor, std::nullopt);
  both.udp = AsioUdpConfig{};
  EXPECT_THROW(LinkStack(both, clock), InvalidArgument);  // two wires
  LinkStackOptions observer = over(*wire.first, core::Role::observer, generated_authentication());
  EXPECT_THROW(LinkStack(observer, clock), InvalidArgument);  // no peer to authenticate
  LinkStackOptions bad_netem = over(*wire.first, core::Role::mentor, std::nullopt);
  bad_netem.netem = netem::NetemConfig::parse("limit 10");
  bad_netem.netem_queue_capacity = 5;
  EXPECT_THROW(LinkStack(bad_netem, clock), InvalidArgument);  // the emulator's own check
}

TEST(LinkStack, OverRealSocketsTheAuthenticatorTakesTheSocketsPeer) {
  core::SteadyClock clock;
  const StackAuthentication auth = generated_authentication();
  LinkStackOptions to;
  to.role = core::Role::trainee;
  to.udp = AsioUdpConfig{{0x7f000001, 0}, std::nullopt};  // learns its peer
  to.authentication = auth;
  LinkStack trainee(to, clock);
  LinkStackOptions mo = to;
  mo.role = core::Role::mentor;
  mo.udp->peer = trainee.udp()->local_endpoint();
  LinkStack mentor(mo, clock);
  ASSERT_NE(mentor.udp(), nullptr);
  EXPECT_EQ(mentor.doorbell(), &mentor.udp()->doorbell());
  EXPECT_EQ(mentor.authenticator()->config().peer, trainee.udp()->local_endpoint());
  EXPECT_FALSE(trainee.authenticator()->config().peer.has_value());

  const auto p = payload(4);
  ASSERT_FALSE(mentor.top().send(p));
  std::vector<std::vector<std::byte>> got;
  for (int i = 0; i < 2000 && got.empty(); ++i) {
    trainee.top().wait_readable(milliseconds(1));
    got = drain(trainee);
  }
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got.front(), std::vector<std::byte>(p.begin(), p.end()));
  const LinkStackCounters c = trainee.counters();
  ASSERT_TRUE(c.udp);
  EXPECT_EQ(c.udp->received, 1u);
  EXPECT_EQ(c.security->accepted, 1u);
}

// The full chain in simulated time: two channels on authenticated, emulated stacks come up
// and play; the authenticator passed exactly what the channel received.
TEST(LinkStack, TwoChannelsComeUpOnAuthenticatedEmulatedStacks) {
  struct Hold final : StatePredictor {
    void reset() noexcept override {}
    void observe(double, const MotionState& s) noexcept override { last = s; }
    MotionState predict(double) const noexcept override { return last; }
    MotionState last;
  };
  core::SimulatedClock clock;
  Pair wire = core::MemoryTransport::make_pair(clock, 4096);
  const StackAuthentication auth = generated_authentication();
  LinkStackOptions mo = over(*wire.first, core::Role::mentor, auth);
  mo.netem = netem::NetemConfig::parse("delay 15ms 2ms loss random 1%");
  LinkStackOptions to = over(*wire.second, core::Role::trainee, auth);
  to.netem = mo.netem;
  to.netem_seed = 2;
  LinkStack ms(mo, clock), ts(to, clock);
  Hold mp, tp;
  HapticChannelConfig cc;
  cc.jitter.mode = DelayBudgetMode::preset;
  cc.jitter.preset_max_delay = milliseconds(25);
  cc.role = core::Role::mentor;
  HapticChannel mentor(ms.top(), mp, cc);
  cc.role = core::Role::trainee;
  HapticChannel trainee(ts.top(), tp, cc);
  for (core::Nanos t{0}; t < std::chrono::seconds(2); t += milliseconds(1)) {
    clock.set(t);
    MotionState s;
    s.position_mm.x() = core::to_seconds(t);
    (void)mentor.send_sample(t, s);
    mentor.poll(t);
    trainee.poll(t);
  }
  EXPECT_EQ(mentor.state(), core::LinkState::up);
  EXPECT_EQ(trainee.state(), core::LinkState::up);
  const ChannelCounters& c = trainee.counters();
  EXPECT_GT(c.samples.played, 1500u);
  EXPECT_EQ(c.malformed + c.rejected, 0u);
  EXPECT_EQ(ts.counters().security->accepted, c.datagrams_received);
  EXPECT_EQ(ts.counters().security->dropped(), 0u);
}

}  // namespace
}  // namespace telementor::link
