// The wire codec: round trips, every rejection reason, size budget, no heap in steady state.
#include "telementor/error.hpp"
#include "telementor/link/link_codec.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstring>
#include <iostream>
#include <cstdlib>
#include <limits>
#include <new>
#include <vector>

#include "telementor/proto/haptic.pb.h"

#include "support/allocation_counter.hpp"

namespace telementor::link {
namespace {

constexpr std::uint64_t kSession = 0xC0FFEE1234ULL;

Message sample_message(std::uint64_t seq) {
  Message m;
  m.session_id = kSession;
  m.sender = core::Role::mentor;
  m.kind = MessageKind::sample;
  m.sample.sequence = seq;
  m.sample.send_time = core::Nanos{1'234'567'890'123LL + static_cast<std::int64_t>(seq) * 1'000'000};
  m.sample.state.position_mm = {12.5, -33.25, 101.0};
  m.sample.state.velocity_mm_s = {250.0, -10.0, 0.5};
  m.sample.state.acceleration_mm_s2 = {-1500.0, 20.0, 3.0};
  m.sample.state.jerk_mm_s3 = {1e5, -2e5, 7.0};
  m.sample.force_n = {0.5, -1.25, 2.0};
  m.sample.flags = sample_flags::kForceActive | sample_flags::kAdaptiveActive;
  return m;
}

Decoder make_decoder() { return Decoder(PeerExpectation{kSession, core::Role::mentor}); }

std::vector<std::byte> encode(const Message& m) {
  Encoder enc;
  std::vector<std::byte> buf(kMaxWireBytes);
  const std::size_t n = enc.encode(m, buf);
  EXPECT_GT(n, 0U);
  buf.resize(n);
  return buf;
}

TEST(LinkCodec, SampleRoundTrip) {
  const Message in = sample_message(42);
  const auto bytes = encode(in);
  Decoder dec = make_decoder();
  Message out;
  ASSERT_EQ(dec.decode(bytes, out), RejectReason::accepted);
  EXPECT_EQ(out.kind, MessageKind::sample);
  EXPECT_EQ(out.version, kProtocolVersion);
  EXPECT_EQ(out.session_id, kSession);
  EXPECT_EQ(out.sender, core::Role::mentor);
  EXPECT_EQ(out.sample.sequence, 42U);
  EXPECT_EQ(out.sample.send_time, in.sample.send_time);
  EXPECT_EQ(out.sample.state.position_mm, in.sample.state.position_mm);
  EXPECT_EQ(out.sample.state.velocity_mm_s, in.sample.state.velocity_mm_s);
  EXPECT_EQ(out.sample.state.acceleration_mm_s2, in.sample.state.acceleration_mm_s2);
  EXPECT_EQ(out.sample.state.jerk_mm_s3, in.sample.state.jerk_mm_s3);
  EXPECT_EQ(out.sample.force_n, in.sample.force_n);
  EXPECT_EQ(out.sample.flags, in.sample.flags);
}

TEST(LinkCodec, PassivityEnergyRoundTripsAndIsOptional) {
  Message in = sample_message(7);
  in.sample.energy = PortEnergy{{12.5, 0.0, 3.25}, 0x8000000000000001ULL};
  Decoder dec = make_decoder();
  Message out;
  ASSERT_EQ(dec.decode(encode(in), out), RejectReason::accepted);
  EXPECT_EQ(out.sample.energy.in_mj, in.sample.energy.in_mj);
  EXPECT_EQ(out.sample.energy.epoch, in.sample.energy.epoch);
  // A sender without books (or an older build) sends neither field: no books, not zero books.
  proto::Envelope env;
  const auto plain = encode(sample_message(8));
  ASSERT_TRUE(env.ParseFromArray(plain.data(), static_cast<int>(plain.size() - kCrcBytes)));
  env.mutable_sample()->clear_energy_in_mj();
  env.mutable_sample()->clear_energy_epoch();
  std::vector<std::byte> old(env.ByteSizeLong() + kCrcBytes);
  env.SerializeToArray(old.data(), static_cast<int>(old.size() - kCrcBytes));
  const std::uint32_t crc = wire_crc32(std::span(old).first(old.size() - kCrcBytes));
  for (int i = 0; i < 4; ++i) old[old.size() - kCrcBytes + i] = static_cast<std::byte>((crc >> (8 * i)) & 0xffU);
  ASSERT_EQ(dec.decode(old, out), RejectReason::accepted);
  EXPECT_FALSE(out.sample.energy.present());
  EXPECT_EQ(out.sample.starved_permille, 0U);  // nor the starvation share: 0
  // Books that cannot be true are refused, the sample with them.
  in.sample.energy.in_mj.y() = -1.0;
  EXPECT_EQ(dec.decode(encode(in), out), RejectReason::energy_out_of_range);
  in.sample.energy.in_mj.y() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(dec.decode(encode(in), out), RejectReason::non_finite);
}

TEST(LinkCodec, PlayoutStarvationRoundTripsAndAnImpossibleShareIsRefused) {
  Decoder dec = make_decoder();
  Message in = sample_message(9);
  in.sample.flags = sample_flags::kPlayoutStarving | sample_flags::kForceActive;
  in.sample.starved_permille = 734;
  Message out;
  ASSERT_EQ(dec.decode(encode(in), out), RejectReason::accepted);
  EXPECT_EQ(out.sample.flags, in.sample.flags);
  EXPECT_EQ(out.sample.starved_permille, 734U);
  in.sample.starved_permille = 1000;
  ASSERT_EQ(dec.decode(encode(in), out), RejectReason::accepted);
  in.sample.starved_permille = 1001;
  EXPECT_EQ(dec.decode(encode(in), out), RejectReason::starved_out_of_range);
  EXPECT_EQ(dec.counters()[RejectReason::starved_out_of_range], 1U);
  EXPECT_EQ(to_string(RejectReason::starved_out_of_range), "starved_out_of_range");
}

TEST(LinkCodec, ControlMessagesRoundTrip) {
  Decoder dec = make_decoder();
  Message m;
  m.session_id = kSession;
  m.sender = core::Role::mentor;

  m.kind = MessageKind::sync_request;
  m.sync_request = {7, core::Nanos{-5}};
  Message out;
  ASSERT_EQ(dec.decode(encode(m), out), RejectReason::accepted);
  EXPECT_EQ(out.kind, MessageKind::sync_request);
  EXPECT_EQ(out.sync_request.exchange_id, 7U);
  EXPECT_EQ(out.sync_request.t1_origin, core::Nanos{-5});

  m.kind = MessageKind::sync_reply;
  m.sync_reply = {9, core::Nanos{100}, core::Nanos{5'000'000'200}, core::Nanos{5'000'000'300}};
  ASSERT_EQ(dec.decode(encode(m), out), RejectReason::accepted);
  EXPECT_EQ(out.kind, MessageKind::sync_reply);
  EXPECT_EQ(out.sync_reply.exchange_id, 9U);
  EXPECT_EQ(out.sync_reply.t1_origin, core::Nanos{100});
  EXPECT_EQ(out.sync_reply.t2_receive, core::Nanos{5'000'000'200});
  EXPECT_EQ(out.sync_reply.t3_transmit, core::Nanos{5'000'000'300});

  m.kind = MessageKind::hello;
  m.hello = {true, core::Nanos{1'000'000}, core::Nanos{77}};
  ASSERT_EQ(dec.decode(encode(m), out), RejectReason::accepted);
  EXPECT_EQ(out.kind, MessageKind::hello);
  EXPECT_TRUE(out.hello.ack);
  EXPECT_EQ(out.hello.sample_period, core::Nanos{1'000'000});
  EXPECT_EQ(out.hello.send_time, core::Nanos{77});

  m.kind = MessageKind::bye;
  m.bye = {123456, 3};
  ASSERT_EQ(dec.decode(encode(m), out), RejectReason::accepted);
  EXPECT_EQ(out.kind, MessageKind::bye);
  EXPECT_EQ(out.bye.last_sequence, 123456U);
  EXPECT_EQ(out.bye.reason, 3U);

  m.kind = MessageKind::status;
  m.status = {};
  m.status.sent = 1;
  m.status.received = 2;
  m.status.lost = 3;
  m.status.late = 4;
  m.status.duplicate = 5;
  m.status.reordered = 6;
  m.status.malformed = 7;
  m.status.rejected = 8;
  m.status.delay_p50 = core::Nanos{50'000'000};
  m.status.delay_p99 = core::Nanos{70'000'000};
  m.status.jitter = core::Nanos{3'000'000};
  m.status.max_delay_budget = core::Nanos{80'000'000};
  m.status.clock_offset = core::Nanos{-5'000'000'123};
  m.status.rtt = core::Nanos{100'000'000};
  m.status.link_state = 1;
  ASSERT_EQ(dec.decode(encode(m), out), RejectReason::accepted);
  EXPECT_EQ(out.kind, MessageKind::status);
  EXPECT_EQ(out.status.sent, 1U);
  EXPECT_EQ(out.status.rejected, 8U);
  EXPECT_EQ(out.status.delay_p99, core::Nanos{70'000'000});
  EXPECT_EQ(out.status.clock_offset, core::Nanos{-5'000'000'123});
  EXPECT_EQ(out.status.link_state, 1U);
  EXPECT_EQ(dec.counters().malformed() + dec.counters().rejected(), 0U);
}

TEST(LinkCodec, MaximumEncodedSizeFitsWithRoomToSpare) {
  // Worst case: every field present and at its widest varint.
  Message m = sample_message(std::numeric_limits<std::uint64_t>::max());
  m.session_id = std::numeric_limits<std::uint64_t>::max();
  m.sample.flags = std::numeric_limits<std::uint32_t>::max();
  const std::size_t sample_size = encode(m).size();
  Message s;
  s.kind = MessageKind::status;
  s.session_id = m.session_id;
  s.sender = core::Role::trainee;
  s.status.sent = s.status.received = s.status.lost = s.status.late = s.status.duplicate = s.status.reordered =
      s.status.malformed = s.status.rejected = std::numeric_limits<std::uint64_t>::max();
  s.status.delay_p50 = s.status.delay_p99 = s.status.jitter = s.status.max_delay_budget = s.status.rtt =
      core::Nanos{std::numeric_limits<std::int64_t>::max()};
  s.status.clock_offset = core::Nanos{std::numeric_limits<std::int64_t>::min()};
  s.status.link_state = std::numeric_limits<std::uint32_t>::max();
  const std::size_t status_size = encode(s).size();
  std::cout << "max encoded sizes: sample " << sample_size << " B, status " << status_size << " B\n";
  EXPECT_LT(sample_size, 512U);
  EXPECT_LT(status_size, 512U);
  EXPECT_LT(sample_size, 256U);  // room to spare in one datagram
}

TEST(LinkCodec, RejectsTransportIssues) {
  Decoder dec = make_decoder();
  Message out;
  const auto good = encode(sample_message(1));
  EXPECT_EQ(dec.decode({}, out), RejectReason::empty);
  EXPECT_EQ(dec.decode(good, out, /*transport_truncated=*/true), RejectReason::truncated);
  EXPECT_EQ(dec.decode(std::span(good).first(3), out), RejectReason::truncated);
  std::vector<std::byte> big(kMaxWireBytes + 1, std::byte{0});
  EXPECT_EQ(dec.decode(big, out), RejectReason::oversized);
  auto flipped = good;
  flipped[10] ^= std::byte{0x40};
  EXPECT_EQ(dec.decode(flipped, out), RejectReason::bad_checksum);
  // Cut short: the CRC trailer no longer matches, whatever the cut.
  for (std::size_t n = 5; n < good.size(); n += 7) {
    EXPECT_NE(dec.decode(std::span(good).first(n), out), RejectReason::accepted) << n;
  }
  EXPECT_EQ(dec.counters()[RejectReason::empty], 1U);
  EXPECT_EQ(dec.counters()[RejectReason::oversized], 1U);
  EXPECT_EQ(dec.counters().rejected(), 0U);
}

// Appends the CRC trailer to raw bytes (what a buggy or hostile peer with a valid checksum sends).
std::vector<std::byte> with_crc(std::vector<std::byte> bytes) {
  const std::uint32_t crc = wire_crc32(bytes);
  for (int i = 0; i < 4; ++i) bytes.push_back(static_cast<std::byte>((crc >> (8 * i)) & 0xffU));
  return bytes;
}
std::vector<std::byte> raw_datagram(const proto::Envelope& env) {
  const std::string s = env.SerializeAsString();
  std::vector<std::byte> bytes(s.size());
  std::memcpy(bytes.data(), s.data(), s.size());
  return with_crc(std::move(bytes));
}

TEST(LinkCodec, RejectsUnparsableAndIncomplete) {
  Decoder dec = make_decoder();
  Message out;
  // Garbage with a valid CRC: not a protobuf Envelope.
  const auto g = with_crc({std::byte{0xff}, std::byte{0xff}, std::byte{0xff}, std::byte{0xff}, std::byte{0xff},
                           std::byte{0x0f}});
  EXPECT_EQ(dec.decode(g, out), RejectReason::malformed);

  // A sample whose vectors are missing (cut at a field boundary by a sender bug).
  proto::Envelope env;
  env.set_protocol_version(kProtocolVersion);
  env.set_session_id(kSession);
  env.set_sender_role(proto::ROLE_MENTOR);
  env.mutable_sample()->set_sequence(5);
  env.mutable_sample()->mutable_position_mm()->set_x(1);
  EXPECT_EQ(dec.decode(raw_datagram(env), out), RejectReason::truncated);

  proto::Envelope empty_body;
  empty_body.set_protocol_version(kProtocolVersion);
  empty_body.set_session_id(kSession);
  empty_body.set_sender_role(proto::ROLE_MENTOR);
  EXPECT_EQ(dec.decode(raw_datagram(empty_body), out), RejectReason::no_body);
  EXPECT_EQ(dec.counters()[RejectReason::malformed], 1U);
  EXPECT_EQ(dec.counters()[RejectReason::truncated], 1U);
  EXPECT_EQ(dec.counters()[RejectReason::no_body], 1U);
}

TEST(LinkCodec, RejectsHeaderMismatches) {
  Decoder dec = make_decoder();
  Message out;
  Message m = sample_message(1);
  m.version = kProtocolVersion + 1;
  EXPECT_EQ(dec.decode(encode(m), out), RejectReason::unknown_version);
  m = sample_message(1);
  m.session_id = kSession + 1;
  EXPECT_EQ(dec.decode(encode(m), out), RejectReason::wrong_session);
  m = sample_message(1);
  m.sender = core::Role::trainee;
  EXPECT_EQ(dec.decode(encode(m), out), RejectReason::wrong_role);
  m = sample_message(0);
  EXPECT_EQ(dec.decode(encode(m), out), RejectReason::bad_sequence);
  EXPECT_EQ(dec.counters().rejected(), 4U);
  EXPECT_EQ(dec.counters().malformed(), 0U);
}

TEST(LinkCodec, RejectsAbsurdValues) {
  ValidationLimits limits;
  limits.max_abs_position_mm = 500;
  limits.max_speed_mm_s = 2000;
  limits.max_acceleration_mm_s2 = 1e5;
  limits.max_jerk_mm_s3 = 1e7;
  limits.max_force_n = 10;
  Decoder dec(PeerExpectation{kSession, core::Role::mentor}, limits);
  Message out;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  struct Case {
    void (*mutate)(Message&, double);
    double value;
    RejectReason expected;
  };
  const Case cases[] = {
      {[](Message& m, double v) { m.sample.state.position_mm.y() = v; }, nan, RejectReason::non_finite},
      {[](Message& m, double v) { m.sample.state.velocity_mm_s.x() = v; }, inf, RejectReason::non_finite},
      {[](Message& m, double v) { m.sample.state.acceleration_mm_s2.z() = v; }, -inf, RejectReason::non_finite},
      {[](Message& m, double v) { m.sample.state.jerk_mm_s3.z() = v; }, nan, RejectReason::non_finite},
      {[](Message& m, double v) { m.sample.force_n.x() = v; }, nan, RejectReason::non_finite},
      {[](Message& m, double v) { m.sample.state.position_mm.z() = v; }, -500.5, RejectReason::position_out_of_range},
      {[](Message& m, double v) { m.sample.state.velocity_mm_s = {v, v, 0}; }, 1500, RejectReason::speed_out_of_range},
      {[](Message& m, double v) { m.sample.state.acceleration_mm_s2.x() = v; }, 2e5,
       RejectReason::acceleration_out_of_range},
      {[](Message& m, double v) { m.sample.state.jerk_mm_s3.y() = v; }, -3e7, RejectReason::jerk_out_of_range},
      {[](Message& m, double v) { m.sample.force_n.z() = v; }, 10.5, RejectReason::force_out_of_range},
  };
  for (const Case& c : cases) {
    Message m = sample_message(3);
    c.mutate(m, c.value);
    EXPECT_EQ(dec.decode(encode(m), out), c.expected) << to_string(c.expected);
  }
  // Just inside every bound is fine.
  Message m = sample_message(3);
  m.sample.state.position_mm = {500, -500, 0};
  m.sample.force_n = {10, 0, 0};
  EXPECT_EQ(dec.decode(encode(m), out), RejectReason::accepted);
  EXPECT_EQ(dec.counters()[RejectReason::non_finite], 5U);
  EXPECT_EQ(dec.counters().rejected(), 10U);
}

TEST(LinkCodec, BadLimitsAreRefusedAtSetup) {
  ValidationLimits limits;
  limits.max_speed_mm_s = -1;
  EXPECT_THROW(limits.validate(), telementor::InvalidArgument);
  EXPECT_THROW(Decoder(PeerExpectation{}, limits), telementor::InvalidArgument);
}

TEST(LinkCodec, SteadyStateEncodeDecodeNeverAllocates) {
  Encoder enc;
  Decoder dec = make_decoder();
  std::array<std::byte, kMaxWireBytes> buf{};
  Message in = sample_message(1);
  Message sync;
  sync.session_id = kSession;
  sync.sender = core::Role::mentor;
  sync.kind = MessageKind::sync_reply;
  Message out;
  // Warm-up: first use of each kind may allocate (lazy protobuf defaults).
  for (int i = 0; i < 10; ++i) {
    ASSERT_EQ(dec.decode(std::span(buf).first(enc.encode(in, buf)), out), RejectReason::accepted);
    ASSERT_EQ(dec.decode(std::span(buf).first(enc.encode(sync, buf)), out), RejectReason::accepted);
  }
  const std::uint64_t before = test::g_allocations.load();
  for (std::uint64_t i = 0; i < 10'000; ++i) {
    in.sample.sequence = i + 2;
    in.sample.state.position_mm.x() = static_cast<double>(i) * 0.01;
    const std::size_t n = enc.encode(in, buf);
    if (dec.decode(std::span(buf).first(n), out) != RejectReason::accepted) FAIL();
    if (i % 10 == 0) {  // interleave another kind: oneof switches must not allocate either
      sync.sync_reply.exchange_id = static_cast<std::uint32_t>(i);
      if (dec.decode(std::span(buf).first(enc.encode(sync, buf)), out) != RejectReason::accepted) FAIL();
    }
  }
  EXPECT_EQ(test::g_allocations.load() - before, 0U);
  EXPECT_EQ(out.kind, MessageKind::sample);
  EXPECT_EQ(out.sample.sequence, 10'001U);
}

}  // namespace
}  // namespace telementor::link
