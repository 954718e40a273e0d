#include <gtest/gtest.h>

#include <array>
#include <cstring>
#include <vector>

#include "telementor/error.hpp"
#include "telementor/security/authenticator.hpp"

namespace telementor::security {
namespace {

SessionKey key_from(std::uint8_t fill) {
  std::array<std::uint8_t, kKeyBytes> b{};
  for (std::size_t i = 0; i < b.size(); ++i) b[i] = static_cast<std::uint8_t>(fill + i);
  return SessionKey(b);
}

const core::Endpoint kMentor{0x0a000001, 40001};
const core::Endpoint kTrainee{0x0a000002, 40002};

AuthenticatorConfig mentor_config() {
  AuthenticatorConfig c;
  c.session_id = 0x1234;
  c.local_id = 1;
  c.peer_id = 2;
  c.key_id = 7;
  c.peer = kTrainee;
  c.initial_sequence = 100;
  return c;
}
AuthenticatorConfig trainee_config() {
  AuthenticatorConfig c = mentor_config();
  c.local_id = 2;
  c.peer_id = 1;
  c.peer = kMentor;
  c.initial_sequence = 5000;
  return c;
}

std::vector<std::byte> bytes(std::string_view s) {
  std::vector<std::byte> v(s.size());
  if (!s.empty()) std::memcpy(v.data(), s.data(), s.size());  // memcpy(nullptr, ..., 0) is UB
  return v;
}

struct Pair {
  SessionKey key = key_from(3);
  Authenticator mentor{key, mentor_config()};
  Authenticator trainee{key, trainee_config()};

  // Seals on the mentor side and returns the datagram.
  std::vector<std::byte> seal(std::string_view payload) {
    std::vector<std::byte> out(core::kMaxDatagramBytes);
    std::size_t n = 0;
    EXPECT_EQ(mentor.seal(bytes(payload), out, n), SecurityStatus::ok);
    out.resize(n);
    return out;
  }
  SecurityStatus open(const std::vector<std::byte>& d, core::Endpoint from = kMentor) {
    std::span<const std::byte> payload;
    return trainee.open(d, from, payload);
  }
};

TEST(Authenticator, SealOpenRoundTripGivesThePayloadBackInPlace) {
  Pair p;
  const auto d = p.seal("force 1.5 N");
  ASSERT_EQ(d.size(), kOverheadBytes + 11);
  std::span<const std::byte> payload;
  ASSERT_EQ(p.trainee.open(d, kMentor, payload), SecurityStatus::ok);
  ASSERT_EQ(payload.size(), 11u);
  EXPECT_EQ(payload.data(), d.data() + kHeaderBytes);  // a view, no copy
  EXPECT_EQ(std::memcmp(payload.data(), "force 1.5 N", 11), 0);
  EXPECT_EQ(p.mentor.counters().sealed, 1u);
  EXPECT_EQ(p.trainee.counters().accepted, 1u);
  EXPECT_EQ(p.trainee.counters().dropped(), 0u);
}

TEST(Authenticator, HeaderCarriesMagicVersionSenderSessionKeyAndSequence) {
  Pair p;
  const auto d = p.seal("x");
  EXPECT_EQ(d[0], std::byte{0x54});
  EXPECT_EQ(d[1], std::byte{0x4d});
  EXPECT_EQ(d[2], std::byte{kWireVersion});
  EXPECT_EQ(d[3], std::byte{1});
  EXPECT_EQ(d[6], std::byte{0x12});
  EXPECT_EQ(d[7], std::byte{0x34});
  EXPECT_EQ(d[11], std::byte{7});
  EXPECT_EQ(d[19], std::byte{100});
  EXPECT_EQ(p.mentor.next_sequence(), 101u);
}

TEST(Authenticator, EmptyPayloadIsAllowed) {
  Pair p;
  const auto d = p.seal("");
  std::span<const std::byte> payload;
  EXPECT_EQ(p.trainee.open(d, kMentor, payload), SecurityStatus::ok);
  EXPECT_TRUE(payload.empty());
}

TEST(Authenticator, BothDirectionsWork) {
  Pair p;
  std::array<std::byte, 64> out{};
  std::size_t n = 0;
  ASSERT_EQ(p.trainee.seal(bytes("back"), out, n), SecurityStatus::ok);
  std::span<const std::byte> payload;
  EXPECT_EQ(p.mentor.open(std::span(out.data(), n), kTrainee, payload), SecurityStatus::ok);
  EXPECT_EQ(payload.size(), 4u);
}

TEST(Authenticator, EveryTamperedByteIsCaught) {
  Pair p;
  const auto good = p.seal("position 12.5 mm");
  for (std::size_t i = 0; i < good.size(); ++i) {
    auto bad = good;
    bad[i] ^= std::byte{0x01};
    EXPECT_NE(p.open(bad), SecurityStatus::ok) << "byte " << i;
  }
  // Each header field has its own reason; payload and tag bytes can only be caught by the MAC.
  const auto c = p.trainee.counters();
  EXPECT_EQ(c.count(SecurityStatus::bad_header), 3u);    // magic x2, version
  EXPECT_EQ(c.count(SecurityStatus::wrong_sender), 1u);
  EXPECT_EQ(c.count(SecurityStatus::wrong_session), 4u);
  EXPECT_EQ(c.count(SecurityStatus::unknown_key), 4u);
  // 8 sequence bytes: flipping a high bit makes a fresh number (MAC fails); none is replayed
  // or too old because nothing was accepted yet.
  EXPECT_EQ(c.count(SecurityStatus::bad_mac), 8u + 16u + kTagBytes);
  EXPECT_EQ(c.dropped(), good.size());
  EXPECT_EQ(c.accepted, 0u);
  EXPECT_EQ(p.open(good), SecurityStatus::ok);  // the original still verifies
}

TEST(Authenticator, TamperedPayloadIsBadMac) {
  Pair p;
  auto d = p.seal("abc");
  d[kHeaderBytes + 1] = std::byte{'X'};
  EXPECT_EQ(p.open(d), SecurityStatus::bad_mac);
}

TEST(Authenticator, TamperedHeaderSequenceIsBadMac) {
  Pair p;
  auto d = p.seal("abc");
  d[19] ^= std::byte{0x40};
  EXPECT_EQ(p.open(d), SecurityStatus::bad_mac);
}

TEST(Authenticator, TruncatedDatagrams) {
  Pair p;
  const auto d = p.seal("0123456789");
  for (std::size_t len = 0; len < d.size(); ++len) {
    std::vector<std::byte> cut(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(len));
    const SecurityStatus s = p.open(cut);
    if (len < kOverheadBytes) {
      EXPECT_EQ(s, SecurityStatus::too_short) << len;
    } else {
      EXPECT_EQ(s, SecurityStatus::bad_mac) << len;
    }
  }
  const auto c = p.trainee.counters();
  EXPECT_EQ(c.count(SecurityStatus::too_short), kOverheadBytes);
  EXPECT_EQ(c.count(SecurityStatus::bad_mac), d.size() - kOverheadBytes);
}

TEST(Authenticator, WrongKeyFailsTheMac) {
  Pair p;
  Authenticator intruder(key_from(99), mentor_config());
  std::array<std::byte, 128> out{};
  std::size_t n = 0;
  ASSERT_EQ(intruder.seal(bytes("push"), out, n), SecurityStatus::ok);
  std::span<const std::byte> payload;
  EXPECT_EQ(p.trainee.open(std::span(out.data(), n), kMentor, payload), SecurityStatus::bad_mac);
  EXPECT_TRUE(payload.empty());
  EXPECT_EQ(p.trainee.counters().count(SecurityStatus::bad_mac), 1u);
}

TEST(Authenticator, WrongSessionIsDropped) {
  Pair p;
  AuthenticatorConfig other = mentor_config();
  other.session_id = 0x9999;
  Authenticator stranger(p.key, other);
  std::array<std::byte, 128> out{};
  std::size_t n = 0;
  ASSERT_EQ(stranger.seal(bytes("push"), out, n), SecurityStatus::ok);
  std::span<const std::byte> payload;
  EXPECT_EQ(p.trainee.open(std::span(out.data(), n), kMentor, payload), SecurityStatus::wrong_session);
  // Rewriting the session id does not help: the MAC key depends on the session.
  out[6] = std::byte{0x12};
  out[7] = std::byte{0x34};
  EXPECT_EQ(p.trainee.open(std::span(out.data(), n), kMentor, payload), SecurityStatus::bad_mac);
}

TEST(Authenticator, ReflectedDatagramIsDropped) {
  Pair p;
  const auto d = p.seal("mine");
  std::span<const std::byte> payload;
  // The attacker sends the mentor's own datagram back to it.
  EXPECT_EQ(p.mentor.open(d, kTrainee, payload), SecurityStatus::wrong_sender);
  // Rewriting the sender id does not help either: each direction has its own MAC key.
  auto forged = d;
  forged[3] = std::byte{2};
  EXPECT_EQ(p.mentor.open(forged, kTrainee, payload), SecurityStatus::bad_mac);
}

TEST(Authenticator, UnknownAddressIsDroppedBeforeAnythingElse) {
  Pair p;
  const auto d = p.seal("hi");
  EXPECT_EQ(p.open(d, core::Endpoint{0x0a000063, 40001}), SecurityStatus::unknown_address);
  EXPECT_EQ(p.open(d, core::Endpoint{kMentor.address, 40009}), SecurityStatus::unknown_address);
  EXPECT_EQ(p.open({}, core::Endpoint{0x0a000063, 1}), SecurityStatus::unknown_address);
  EXPECT_EQ(p.trainee.counters().count(SecurityStatus::unknown_address), 3u);
  EXPECT_EQ(p.open(d), SecurityStatus::ok);
}

TEST(Authenticator, PortZeroAcceptsAnyPortOfThePeer) {
  SessionKey key = key_from(3);
  AuthenticatorConfig c = trainee_config();
  c.peer = core::Endpoint{kMentor.address, 0};
  Authenticator m(key, mentor_config());
  Authenticator t(key, c);
  std::array<std::byte, 64> out{};
  std::size_t n = 0;
  ASSERT_EQ(m.seal(bytes("p"), out, n), SecurityStatus::ok);
  std::span<const std::byte> payload;
  EXPECT_EQ(t.open(std::span(out.data(), n), core::Endpoint{kMentor.address, 5555}, payload), SecurityStatus::ok);
}

TEST(Authenticator, ReplayedAndTooOldAreDropped) {
  Pair p;
  const auto first = p.seal("a");
  EXPECT_EQ(p.open(first), SecurityStatus::ok);
  EXPECT_EQ(p.open(first), SecurityStatus::replayed);
  std::vector<std::byte> last;
  for (std::uint64_t i = 0; i < ReplayWindow::kWindow; ++i) last = p.seal("b");
  EXPECT_EQ(p.open(last), SecurityStatus::ok);
  EXPECT_EQ(p.open(first), SecurityStatus::too_old);
  const auto c = p.trainee.counters();
  EXPECT_EQ(c.count(SecurityStatus::replayed), 1u);
  EXPECT_EQ(c.count(SecurityStatus::too_old), 1u);
  EXPECT_EQ(c.accepted, 2u);
}

TEST(Authenticator, ForgedDatagramsDoNotMoveTheWindow) {
  Pair p;
  const auto d = p.seal("a");
  auto forged = d;
  forged[12] = std::byte{0x7f};  // a far-future sequence number, no valid tag
  EXPECT_EQ(p.open(forged), SecurityStatus::bad_mac);
  EXPECT_EQ(p.open(d), SecurityStatus::ok);  // still inside the window
}

TEST(Authenticator, BadMagicAndVersionAreBadHeader) {
  Pair p;
  auto d = p.seal("a");
  d[2] = std::byte{kWireVersion + 1};
  EXPECT_EQ(p.open(d), SecurityStatus::bad_header);
}

TEST(Authenticator, SealRefusals) {
  Pair p;
  std::vector<std::byte> big(kMaxPayloadBytes + 1);
  std::vector<std::byte> out(core::kMaxDatagramBytes + 64);
  std::size_t n = 99;
  EXPECT_EQ(p.mentor.seal(big, out, n), SecurityStatus::payload_too_large);
  EXPECT_EQ(n, 0u);
  big.pop_back();
  EXPECT_EQ(p.mentor.seal(big, out, n), SecurityStatus::ok);
  EXPECT_EQ(n, core::kMaxDatagramBytes);
  std::array<std::byte, kOverheadBytes + 3> small{};
  EXPECT_EQ(p.mentor.seal(bytes("four"), small, n), SecurityStatus::buffer_too_small);
  const auto c = p.mentor.counters();
  EXPECT_EQ(c.count(SecurityStatus::payload_too_large), 1u);
  EXPECT_EQ(c.count(SecurityStatus::buffer_too_small), 1u);
  EXPECT_EQ(c.sealed, 1u);
  EXPECT_EQ(c.dropped(), 0u);  // refusals to send are not receive drops
}

TEST(Authenticator, SequenceExhaustionRefusesToSeal) {
  SessionKey key = key_from(3);
  AuthenticatorConfig c = mentor_config();
  c.initial_sequence = UINT64_MAX - 1;
  Authenticator a(key, c);
  std::array<std::byte, 64> out{};
  std::size_t n = 0;
  EXPECT_EQ(a.seal(bytes("x"), out, n), SecurityStatus::ok);
  EXPECT_EQ(a.seal(bytes("x"), out, n), SecurityStatus::sequence_exhausted);
}

TEST(Authenticator, DefaultInitialSequenceIsWallClockMicroseconds) {
  SessionKey key = key_from(3);
  AuthenticatorConfig c = mentor_config();
  c.initial_sequence.reset();
  Authenticator a(key, c);
  const auto us = std::chrono::duration_cast<std::chrono::microseconds>(
                      std::chrono::system_clock::now().time_since_epoch())
                      .count();
  EXPECT_LE(a.next_sequence(), static_cast<std::uint64_t>(us));
  EXPECT_GT(a.next_sequence(), static_cast<std::uint64_t>(us) - 60'000'000u);
}

TEST(Authenticator, RotatedOutKeyIsStillAcceptedWithItsOwnWindow) {
  SessionKey old_key = key_from(3);
  SessionKey new_key = key_from(50);
  AuthenticatorConfig tc = trainee_config();
  tc.key_id = 8;
  Authenticator trainee(new_key, tc);
  trainee.accept_key(7, old_key);
  EXPECT_THROW(trainee.accept_key(9, old_key), telementor::InvalidArgument);  // only two slots
  Authenticator mentor_old(old_key, mentor_config());
  AuthenticatorConfig mc = mentor_config();
  mc.key_id = 8;
  mc.initial_sequence = 0;  // a new key may start its numbers afresh
  Authenticator mentor_new(new_key, mc);
  std::array<std::byte, 64> out{};
  std::size_t n = 0;
  std::span<const std::byte> payload;
  ASSERT_EQ(mentor_old.seal(bytes("o"), out, n), SecurityStatus::ok);
  EXPECT_EQ(trainee.open(std::span(out.data(), n), kMentor, payload), SecurityStatus::ok);
  ASSERT_EQ(mentor_new.seal(bytes("n"), out, n), SecurityStatus::ok);
  EXPECT_EQ(trainee.open(std::span(out.data(), n), kMentor, payload), SecurityStatus::ok);
  out[11] = std::byte{9};
  EXPECT_EQ(trainee.open(std::span(out.data(), n), kMentor, payload), SecurityStatus::unknown_key);
}

TEST(Authenticator, RejectsBadConfigs) {
  SessionKey key = key_from(3);
  AuthenticatorConfig c = mentor_config();
  c.peer_id = c.local_id;
  EXPECT_THROW(Authenticator(key, c), telementor::InvalidArgument);
  c.peer_id = 0;
  EXPECT_THROW(Authenticator(key, c), telementor::InvalidArgument);
}

TEST(Authenticator, StatusNamesAndErrorCodes) {
  EXPECT_STREQ(to_string(SecurityStatus::bad_mac), "bad_mac");
  const std::error_code ec = SecurityStatus::replayed;
  EXPECT_EQ(ec.message(), "replayed");
  EXPECT_STREQ(ec.category().name(), "telementor.security");
}

TEST(SessionKey, GenerateGivesDistinctKeysAndEqualsIsByValue) {
  const SessionKey a = SessionKey::generate();
  const SessionKey b = SessionKey::generate();
  EXPECT_FALSE(a.equals(b));
  EXPECT_TRUE(a.equals(SessionKey(a)));
}

}  // namespace
}  // namespace telementor::security
