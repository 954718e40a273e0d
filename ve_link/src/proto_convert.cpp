#include <telementor/ve_link/proto_convert.hpp>

namespace telementor::ve_link {

std::string_view to_string(CommandResult r) noexcept {
  switch (r) {
    case CommandResult::ok: return "ok";
    case CommandResult::invalid: return "invalid";
    case CommandResult::out_of_limits: return "out of limits";
    case CommandResult::rejected: return "rejected";
    case CommandResult::busy: return "busy";
    case CommandResult::timeout: return "timeout";
  }
  return "unknown";
}

proto::VeRole to_proto(core::Role r) noexcept {
  switch (r) {
    case core::Role::mentor: return proto::VE_ROLE_MENTOR;
    case core::Role::trainee: return proto::VE_ROLE_TRAINEE;
    case core::Role::observer: return proto::VE_ROLE_OBSERVER;
    case core::Role::unspecified: break;
  }
  return proto::VE_ROLE_UNSPECIFIED;
}

proto::VeLinkStatus to_proto(core::LinkState s) noexcept {
  switch (s) {
    case core::LinkState::down: return proto::VE_LINK_DOWN;
    case core::LinkState::handshaking: return proto::VE_LINK_HANDSHAKING;
    case core::LinkState::up: return proto::VE_LINK_UP;
  }
  return proto::VE_LINK_UNSPECIFIED;
}

proto::VePredictor to_proto(predictor::Method m) noexcept {
  using predictor::Method;
  switch (m) {
    case Method::none: return proto::VE_PREDICTOR_NONE;
    case Method::first_order: return proto::VE_PREDICTOR_FIRST_ORDER;
    case Method::kf4: return proto::VE_PREDICTOR_KF4;
    case Method::adaptive: return proto::VE_PREDICTOR_ADAPTIVE;
    case Method::auto_select: return proto::VE_PREDICTOR_AUTO;
  }
  return proto::VE_PREDICTOR_UNSPECIFIED;
}

proto::VeCommandResult to_proto(CommandResult r) noexcept {
  switch (r) {
    case CommandResult::ok: return proto::VE_RESULT_OK;
    case CommandResult::invalid: return proto::VE_RESULT_INVALID;
    case CommandResult::out_of_limits: return proto::VE_RESULT_OUT_OF_LIMITS;
    case CommandResult::rejected: return proto::VE_RESULT_REJECTED;
    case CommandResult::busy: return proto::VE_RESULT_BUSY;
    case CommandResult::timeout: return proto::VE_RESULT_TIMEOUT;
  }
  return proto::VE_RESULT_UNSPECIFIED;
}

core::Role from_proto(proto::VeRole r) noexcept {
  switch (r) {
    case proto::VE_ROLE_MENTOR: return core::Role::mentor;
    case proto::VE_ROLE_TRAINEE: return core::Role::trainee;
    case proto::VE_ROLE_OBSERVER: return core::Role::observer;
    default: return core::Role::unspecified;
  }
}

core::LinkState from_proto(proto::VeLinkStatus s) noexcept {
  switch (s) {
    case proto::VE_LINK_UP: return core::LinkState::up;
    case proto::VE_LINK_HANDSHAKING: return core::LinkState::handshaking;
    default: return core::LinkState::down;
  }
}

std::optional<predictor::Method> from_proto(proto::VePredictor p) noexcept {
  using predictor::Method;
  switch (p) {
    case proto::VE_PREDICTOR_NONE: return Method::none;
    case proto::VE_PREDICTOR_FIRST_ORDER: return Method::first_order;
    case proto::VE_PREDICTOR_KF4: return Method::kf4;
    case proto::VE_PREDICTOR_ADAPTIVE: return Method::adaptive;
    case proto::VE_PREDICTOR_AUTO: return Method::auto_select;
    default: return std::nullopt;
  }
}

void to_proto(const Vec3d& v, proto::Vec3& out) {
  out.set_x(v[0]);
  out.set_y(v[1]);
  out.set_z(v[2]);
}

Vec3d from_proto(const proto::Vec3& v) noexcept { return {v.x(), v.y(), v.z()}; }

namespace {
void tool_to_proto(const ToolState& t, proto::VeToolState& out) {
  to_proto(t.position_mm, *out.mutable_position_mm());
  to_proto(t.velocity_mm_s, *out.mutable_velocity_mm_s());
}
}  // namespace

void to_proto(const StatusSnapshot& s, proto::VeStatus& out) {
  out.set_seq(s.seq);
  out.set_hrtc_time_ns(s.hrtc_time_ns);
  out.set_role(to_proto(s.role));
  tool_to_proto(s.local, *out.mutable_local());
  tool_to_proto(s.predicted_remote, *out.mutable_predicted_remote());
  if (s.has_received_remote) {
    auto& r = *out.mutable_received_remote();
    tool_to_proto(s.received_remote, *r.mutable_tool());
    r.set_age_ms(s.received_remote_age_ms);
  } else {
    out.clear_received_remote();
  }
  to_proto(s.guiding_force_n, *out.mutable_guiding_force_n());
  auto& l = *out.mutable_link();
  l.set_packets_sent(s.link.packets_sent);
  l.set_packets_received(s.link.packets_received);
  l.set_packets_lost(s.link.packets_lost);
  l.set_packets_late(s.link.packets_late);
  l.set_delay_ms(s.link.delay_ms);
  l.set_jitter_ms(s.link.jitter_ms);
  l.set_td_max_ms(s.link.td_max_ms);
  out.set_link_status(to_proto(s.link_status));
  auto& v = *out.mutable_servo();
  v.set_period_us(s.servo.period_us);
  v.set_tick_mean_us(s.servo.tick_mean_us);
  v.set_tick_max_us(s.servo.tick_max_us);
  v.set_overruns(s.servo.overruns);
  v.set_ticks(s.servo.ticks);
  out.set_predictor(to_proto(s.predictor));
  out.set_mentoring(s.mentoring);
  out.set_kp_n_mm(s.kp_n_mm);
  out.set_kd_n_s_mm(s.kd_n_s_mm);
}

}  // namespace telementor::ve_link
