#include "telementor/error.hpp"
#include "telementor/link/link_codec.hpp"

#include <google/protobuf/arena.h>

#include <boost/crc.hpp>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

#include "telementor/proto/haptic.pb.h"

namespace telementor::link {

namespace pb = telementor::proto;

std::string_view to_string(MessageKind k) noexcept {
  switch (k) {
    case MessageKind::none: return "none";
    case MessageKind::sample: return "sample";
    case MessageKind::sync_request: return "sync_request";
    case MessageKind::sync_reply: return "sync_reply";
    case MessageKind::hello: return "hello";
    case MessageKind::bye: return "bye";
    case MessageKind::status: return "status";
  }
  return "?";
}

std::string_view to_string(RejectReason r) noexcept {
  switch (r) {
    case RejectReason::accepted: return "accepted";
    case RejectReason::empty: return "empty";
    case RejectReason::truncated: return "truncated";
    case RejectReason::oversized: return "oversized";
    case RejectReason::bad_checksum: return "bad_checksum";
    case RejectReason::malformed: return "malformed";
    case RejectReason::unknown_version: return "unknown_version";
    case RejectReason::wrong_session: return "wrong_session";
    case RejectReason::wrong_role: return "wrong_role";
    case RejectReason::no_body: return "no_body";
    case RejectReason::bad_sequence: return "bad_sequence";
    case RejectReason::non_finite: return "non_finite";
    case RejectReason::position_out_of_range: return "position_out_of_range";
    case RejectReason::speed_out_of_range: return "speed_out_of_range";
    case RejectReason::acceleration_out_of_range: return "acceleration_out_of_range";
    case RejectReason::jerk_out_of_range: return "jerk_out_of_range";
    case RejectReason::force_out_of_range: return "force_out_of_range";
    case RejectReason::energy_out_of_range: return "energy_out_of_range";
    case RejectReason::starved_out_of_range: return "starved_out_of_range";
    case RejectReason::kCount: break;
  }
  return "?";
}

void ValidationLimits::validate() const {
  const auto check = [](double v, const char* name) {
    if (!std::isfinite(v) || v <= 0.0) {
      throw InvalidArgument(std::string("link validation limit '") + name +
                                  "' must be finite and > 0, got " + std::to_string(v));
    }
  };
  check(max_abs_position_mm, "max_abs_position_mm");
  check(max_speed_mm_s, "max_speed_mm_s");
  check(max_acceleration_mm_s2, "max_acceleration_mm_s2");
  check(max_jerk_mm_s3, "max_jerk_mm_s3");
  check(max_force_n, "max_force_n");
}

std::uint64_t RejectCounters::malformed() const noexcept {
  return (*this)[RejectReason::empty] + (*this)[RejectReason::truncated] + (*this)[RejectReason::oversized] +
         (*this)[RejectReason::bad_checksum] + (*this)[RejectReason::malformed];
}

std::uint64_t RejectCounters::rejected() const noexcept {
  std::uint64_t n = 0;
  for (std::size_t i = static_cast<std::size_t>(RejectReason::unknown_version); i < kRejectReasonCount; ++i) {
    n += by_reason[i];
  }
  return n;
}

std::uint32_t wire_crc32(std::span<const std::byte> bytes) noexcept {
  boost::crc_32_type crc;
  crc.process_bytes(bytes.data(), bytes.size());
  return crc.checksum();
}

namespace {

void put_le32(std::byte* p, std::uint32_t v) noexcept {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::byte>((v >> (8 * i)) & 0xffU);
}
std::uint32_t get_le32(const std::byte* p) noexcept {
  std::uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(p[i]) << (8 * i);
  return v;
}

void to_pb(const Vec3& v, pb::Vec3* out) noexcept {
  out->set_x(v.x());
  out->set_y(v.y());
  out->set_z(v.z());
}
Vec3 from_pb(const pb::Vec3& v) noexcept { return {v.x(), v.y(), v.z()}; }

pb::Role to_pb(core::Role r) noexcept {
  switch (r) {
    case core::Role::mentor: return pb::ROLE_MENTOR;
    case core::Role::trainee: return pb::ROLE_TRAINEE;
    case core::Role::unspecified:
    case core::Role::observer: break;  // observers never send haptic samples
  }
  return pb::ROLE_UNSPECIFIED;
}
core::Role from_pb(pb::Role r) noexcept {
  switch (r) {
    case pb::ROLE_MENTOR: return core::Role::mentor;
    case pb::ROLE_TRAINEE: return core::Role::trainee;
    default: break;
  }
  return core::Role::unspecified;
}

std::uint32_t to_us(core::Nanos d) noexcept {
  const auto us = d.count() / 1000;
  if (us <= 0) return 0;
  return us > 0xffffffffLL ? 0xffffffffU : static_cast<std::uint32_t>(us);
}
core::Nanos from_us(std::uint32_t us) noexcept { return core::Nanos{static_cast<std::int64_t>(us) * 1000}; }

bool finite(const Vec3& v) noexcept { return v.allFinite(); }

}  // namespace

RejectReason validate(const Message& m, const PeerExpectation& peer, const ValidationLimits& limits) noexcept {
  if (m.version != kProtocolVersion) return RejectReason::unknown_version;
  if (m.session_id != peer.session_id) return RejectReason::wrong_session;
  if (peer.peer_role != core::Role::unspecified && m.sender != peer.peer_role) return RejectReason::wrong_role;
  if (m.kind == MessageKind::none) return RejectReason::no_body;
  if (m.kind != MessageKind::sample) return RejectReason::accepted;
  const SampleMessage& s = m.sample;
  if (s.sequence == 0) return RejectReason::bad_sequence;
  if (!finite(s.state.position_mm) || !finite(s.state.velocity_mm_s) || !finite(s.state.acceleration_mm_s2) ||
      !finite(s.state.jerk_mm_s3) || !finite(s.force_n) || !finite(s.energy.in_mj)) {
    return RejectReason::non_finite;
  }
  if (s.state.position_mm.cwiseAbs().maxCoeff() > limits.max_abs_position_mm) {
    return RejectReason::position_out_of_range;
  }
  if (s.state.velocity_mm_s.norm() > limits.max_speed_mm_s) return RejectReason::speed_out_of_range;
  if (s.state.acceleration_mm_s2.norm() > limits.max_acceleration_mm_s2) {
    return RejectReason::acceleration_out_of_range;
  }
  if (s.state.jerk_mm_s3.norm() > limits.max_jerk_mm_s3) return RejectReason::jerk_out_of_range;
  if (s.force_n.norm() > limits.max_force_n) return RejectReason::force_out_of_range;
  if ((s.energy.in_mj.array() < 0.0).any()) return RejectReason::energy_out_of_range;
  if (s.starved_permille > 1000) return RejectReason::starved_out_of_range;
  return RejectReason::accepted;
}

// One Envelope per body kind, its body created once: switching a oneof case frees and
// reallocates the sub-message, so each kind keeps its own envelope and never switches.
struct Encoder::Impl {
  pb::Envelope sample, sync_request, sync_reply, hello, bye, status;
  Impl() {
    sample.mutable_sample()->mutable_position_mm();
    sample.mutable_sample()->mutable_velocity_mm_s();
    sample.mutable_sample()->mutable_acceleration_mm_s2();
    sample.mutable_sample()->mutable_jerk_mm_s3();
    sample.mutable_sample()->mutable_force_n();
    sample.mutable_sample()->mutable_energy_in_mj();
    sync_request.mutable_sync_request();
    sync_reply.mutable_sync_reply();
    hello.mutable_hello();
    bye.mutable_bye();
    status.mutable_status();
  }
};

Encoder::Encoder() : impl_(std::make_unique<Impl>()) {}
Encoder::~Encoder() = default;

std::size_t Encoder::encode(const Message& m, std::span<std::byte> out) noexcept {
  pb::Envelope* env = nullptr;
  switch (m.kind) {
    case MessageKind::none: return 0;
    case MessageKind::sample: {
      env = &impl_->sample;
      pb::HapticSample* s = env->mutable_sample();
      s->set_sequence(m.sample.sequence);
      s->set_send_time_ns(m.sample.send_time.count());
      to_pb(m.sample.state.position_mm, s->mutable_position_mm());
      to_pb(m.sample.state.velocity_mm_s, s->mutable_velocity_mm_s());
      to_pb(m.sample.state.acceleration_mm_s2, s->mutable_acceleration_mm_s2());
      to_pb(m.sample.state.jerk_mm_s3, s->mutable_jerk_mm_s3());
      to_pb(m.sample.force_n, s->mutable_force_n());
      s->set_flags(m.sample.flags);
      // Kept allocated (no clear_*, which would free it): zeros with epoch 0 mean "no books".
      to_pb(m.sample.energy.present() ? m.sample.energy.in_mj : Vec3::Zero(), s->mutable_energy_in_mj());
      s->set_energy_epoch(m.sample.energy.epoch);
      s->set_playout_starved_permille(m.sample.starved_permille);
      break;
    }
    case MessageKind::sync_request: {
      env = &impl_->sync_request;
      pb::ClockSyncRequest* r = env->mutable_sync_request();
      r->set_exchange_id(m.sync_request.exchange_id);
      r->set_t1_origin_ns(m.sync_request.t1_origin.count());
      break;
    }
    case MessageKind::sync_reply: {
      env = &impl_->sync_reply;
      pb::ClockSyncReply* r = env->mutable_sync_reply();
      r->set_exchange_id(m.sync_reply.exchange_id);
      r->set_t1_origin_ns(m.sync_reply.t1_origin.count());
      r->set_t2_receive_ns(m.sync_reply.t2_receive.count());
      r->set_t3_transmit_ns(m.sync_reply.t3_transmit.count());
      break;
    }
    case MessageKind::hello: {
      env = &impl_->hello;
      pb::Hello* h = env->mutable_hello();
      h->set_ack(m.hello.ack);
      h->set_sample_period_us(to_us(m.hello.sample_period));
      h->set_send_time_ns(m.hello.send_time.count());
      break;
    }
    case MessageKind::bye: {
      env = &impl_->bye;
      pb::Bye* b = env->mutable_bye();
      b->set_last_sequence(m.bye.last_sequence);
      b->set_reason(m.bye.reason);
      break;
    }
    case MessageKind::status: {
      env = &impl_->status;
      pb::StatusReport* s = env->mutable_status();
      const StatusMessage& st = m.status;
      s->set_sent(st.sent);
      s->set_received(st.received);
      s->set_lost(st.lost);
      s->set_late(st.late);
      s->set_duplicate(st.duplicate);
      s->set_reordered(st.reordered);
      s->set_malformed(st.malformed);
      s->set_rejected(st.rejected);
      s->set_delay_p50_us(to_us(st.delay_p50));
      s->set_delay_p99_us(to_us(st.delay_p99));
      s->set_jitter_us(to_us(st.jitter));
      s->set_max_delay_budget_us(to_us(st.max_delay_budget));
      s->set_clock_offset_ns(st.clock_offset.count());
      s->set_rtt_us(to_us(st.rtt));
      s->set_link_state(st.link_state);
      break;
    }
  }
  env->set_protocol_version(m.version);
  env->set_session_id(m.session_id);
  env->set_sender_role(to_pb(m.sender));
  const std::size_t body = env->ByteSizeLong();
  const std::size_t total = body + kCrcBytes;
  if (total > out.size() || total > kMaxWireBytes) return 0;
  auto* p = reinterpret_cast<std::uint8_t*>(out.data());
  env->SerializeWithCachedSizesToArray(p);
  put_le32(out.data() + body, wire_crc32(out.first(body)));
  return total;
}

// Parsing into a heap message would free and reallocate the oneof body on every datagram;
// an Arena over a block we own is rewound per datagram instead, so decoding never allocates.
struct Decoder::Impl {
  alignas(std::max_align_t) std::array<char, 16 * 1024> block{};
  google::protobuf::Arena arena;
  Impl() : arena(make_options()) {}
  google::protobuf::ArenaOptions make_options() {
    google::protobuf::ArenaOptions o;
    o.initial_block = block.data();
    o.initial_block_size = block.size();
    // A datagram can never need more than the block; refuse to grow onto the heap.
    o.max_block_size = block.size();
    return o;
  }
};

Decoder::Decoder(PeerExpectation peer, ValidationLimits limits)
    : impl_(std::make_unique<Impl>()), peer_(peer), limits_(limits) {
  limits_.validate();
}
Decoder::~Decoder() = default;

RejectReason Decoder::decode(std::span<const std::byte> datagram, Message& out, bool transport_truncated) noexcept {
  const auto reject = [this](RejectReason r) {
    counters_.count(r);
    return r;
  };
  if (transport_truncated) return reject(RejectReason::truncated);
  if (datagram.empty()) return reject(RejectReason::empty);
  if (datagram.size() > kMaxWireBytes) return reject(RejectReason::oversized);
  if (datagram.size() <= kCrcBytes) return reject(RejectReason::truncated);
  const std::size_t body = datagram.size() - kCrcBytes;
  if (wire_crc32(datagram.first(body)) != get_le32(datagram.data() + body)) return reject(RejectReason::bad_checksum);

  impl_->arena.Reset();
  auto* env = google::protobuf::Arena::CreateMessage<pb::Envelope>(&impl_->arena);
  if (!env->ParseFromArray(datagram.data(), static_cast<int>(body))) return reject(RejectReason::malformed);

  out.version = env->protocol_version();
  out.session_id = env->session_id();
  out.sender = from_pb(env->sender_role());
  switch (env->body_case()) {
    case pb::Envelope::kSample: {
      const pb::HapticSample& s = env->sample();
      // A sample cut at a field boundary still parses; its missing parts give it away.
      if (!s.has_position_mm() || !s.has_velocity_mm_s() || !s.has_acceleration_mm_s2() || !s.has_jerk_mm_s3() ||
          !s.has_force_n()) {
        return reject(RejectReason::truncated);
      }
      out.kind = MessageKind::sample;
      out.sample.sequence = s.sequence();
      out.sample.send_time = core::Nanos{s.send_time_ns()};
      out.sample.state.position_mm = from_pb(s.position_mm());
      out.sample.state.velocity_mm_s = from_pb(s.velocity_mm_s());
      out.sample.state.acceleration_mm_s2 = from_pb(s.acceleration_mm_s2());
      out.sample.state.jerk_mm_s3 = from_pb(s.jerk_mm_s3());
      out.sample.force_n = from_pb(s.force_n());
      out.sample.flags = s.flags();
      // Optional: a peer without passivity books sends neither field.
      out.sample.energy.epoch = s.energy_epoch();
      out.sample.energy.in_mj = s.has_energy_in_mj() ? from_pb(s.energy_in_mj()) : Vec3::Zero();
      out.sample.starved_permille = s.playout_starved_permille();  // unset (older sender): 0
      break;
    }
    case pb::Envelope::kSyncRequest:
      out.kind = MessageKind::sync_request;
      out.sync_request.exchange_id = env->sync_request().exchange_id();
      out.sync_request.t1_origin = core::Nanos{env->sync_request().t1_origin_ns()};
      break;
    case pb::Envelope::kSyncReply:
      out.kind = MessageKind::sync_reply;
      out.sync_reply.exchange_id = env->sync_reply().exchange_id();
      out.sync_reply.t1_origin = core::Nanos{env->sync_reply().t1_origin_ns()};
      out.sync_reply.t2_receive = core::Nanos{env->sync_reply().t2_receive_ns()};
      out.sync_reply.t3_transmit = core::Nanos{env->sync_reply().t3_transmit_ns()};
      break;
    case pb::Envelope::kHello:
      out.kind = MessageKind::hello;
      out.hello.ack = env->hello().ack();
      out.hello.sample_period = from_us(env->hello().sample_period_us());
      out.hello.send_time = core::Nanos{env->hello().send_time_ns()};
      break;
    case pb::Envelope::kBye:
      out.kind = MessageKind::bye;
      out.bye.last_sequence = env->bye().last_sequence();
      out.bye.reason = env->bye().reason();
      break;
    case pb::Envelope::kStatus: {
      out.kind = MessageKind::status;
      const pb::StatusReport& s = env->status();
      StatusMessage& st = out.status;
      st.sent = s.sent();
      st.received = s.received();
      st.lost = s.lost();
      st.late = s.late();
      st.duplicate = s.duplicate();
      st.reordered = s.reordered();
      st.malformed = s.malformed();
      st.rejected = s.rejected();
      st.delay_p50 = from_us(s.delay_p50_us());
      st.delay_p99 = from_us(s.delay_p99_us());
      st.jitter = from_us(s.jitter_us());
      st.max_delay_budget = from_us(s.max_delay_budget_us());
      st.clock_offset = core::Nanos{s.clock_offset_ns()};
      st.rtt = from_us(s.rtt_us());
      st.link_state = s.link_state();
      break;
    }
    case pb::Envelope::BODY_NOT_SET:
    default:
      out.kind = MessageKind::none;
      break;
  }
  const RejectReason r = validate(out, peer_, limits_);
  if (r != RejectReason::accepted) return reject(r);
  return RejectReason::accepted;
}

}  // namespace telementor::link
