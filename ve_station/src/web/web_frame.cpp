#include <telementor/ve_station/web_frame.hpp>

#include <telementor/predictor/method.hpp>
#include <telementor/ve_link/proto_convert.hpp>

#include <telementor/core/clock.hpp>

namespace telementor::ve_station {
namespace {

nlohmann::json vec(const proto::Vec3& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); }

std::string role_name(proto::VeRole r) { return std::string(core::to_string(ve_link::from_proto(r))); }
std::string link_name(proto::VeLinkStatus s) { return std::string(core::to_string(ve_link::from_proto(s))); }
nlohmann::json predictor_name(proto::VePredictor p) {
  const auto m = ve_link::from_proto(p);
  return m ? nlohmann::json(std::string(predictor::to_string(*m))) : nlohmann::json(nullptr);
}

nlohmann::json link_json(const proto::VeLinkReport& l) {
  return {{"delay_ms", l.delay_ms()},       {"jitter_ms", l.jitter_ms()},  {"td_max_ms", l.td_max_ms()},
          {"sent", l.packets_sent()},       {"received", l.packets_received()},
          {"lost", l.packets_lost()},       {"late", l.packets_late()}};
}

nlohmann::json servo_json(const proto::VeServoReport& s) {
  return {{"period_us", s.period_us()}, {"tick_mean_us", s.tick_mean_us()}, {"tick_max_us", s.tick_max_us()},
          {"overruns", s.overruns()},   {"ticks", s.ticks()}};
}

nlohmann::json session_entry(const std::optional<proto::VeSessionState>& e) {
  if (!e || e->leaving()) return nullptr;
  return {{"name", e->station_name()}, {"predictor", predictor_name(e->predictor())}, {"mentoring", e->mentoring()}};
}

}  // namespace

nlohmann::json web_stats_json(const WebServerStats& s) {
  return {{"clients", s.clients_now},          {"clients_total", s.clients_total},
          {"frames_sent", s.frames_sent},      {"frames_dropped", s.frames_dropped},
          {"clients_closed_slow", s.clients_closed_slow}};
}

nlohmann::json scene_frame_json(const SceneSnapshot& s, const WebStationInfo& info, std::uint64_t seq,
                                std::int64_t now_ns) {
  nlohmann::json j;
  j["type"] = "frame";
  j["seq"] = seq;
  j["now_ns"] = now_ns;
  j["station"] = {{"role", info.role}, {"name", info.name}, {"observe", info.observe},
                  {"hrtc_connected", info.hrtc_connected}};
  auto& parts = j["participants"] = nlohmann::json::array();
  for (const ParticipantView& v : s.participants) {
    const proto::VePose& p = v.pose;
    parts.push_back({{"id", v.station_id},
                     {"role", role_name(p.role())},
                     {"name", p.station_name()},
                     {"local", v.local},
                     {"hrtc_connected", p.hrtc_connected()},
                     {"has_tool", p.has_tool()},
                     {"source_ns", p.source_time_ns()},
                     {"position_mm", vec(p.tool().position_mm())},
                     {"velocity_mm_s", vec(p.tool().velocity_mm_s())},
                     {"force_n", vec(p.guiding_force_n())},
                     {"link_status", link_name(p.link_status())},
                     {"predictor", predictor_name(p.predictor())},
                     {"rate_hz", v.rate_hz},
                     {"seq_gaps", v.seq_gaps},
                     {"dds_latency_ms", {{"p50", core::to_ms(v.latency_recent.p50)}, {"p99", core::to_ms(v.latency_recent.p99)}}},
                     {"link", link_json(p.link())},
                     {"servo", servo_json(p.servo())}});
  }
  const bool mentoring = (s.session.mentor && s.session.mentor->mentoring()) ||
                         (s.session.trainee && s.session.trainee->mentoring());
  j["session"] = {{"mentoring", mentoring},
                  {"mentor", session_entry(s.session.mentor)},
                  {"trainee", session_entry(s.session.trainee)}};
  j["tracking_error_mm"] = s.tracking_error_mm ? nlohmann::json(*s.tracking_error_mm) : nlohmann::json(nullptr);
  if (s.hrtc) {
    const proto::VeStatus& h = *s.hrtc;
    j["hrtc"] = {{"role", role_name(h.role())},
                 {"local_mm", vec(h.local().position_mm())},
                 {"predicted_remote_mm", vec(h.predicted_remote().position_mm())},
                 {"predicted_remote_velocity_mm_s", vec(h.predicted_remote().velocity_mm_s())},
                 {"received_remote_mm", h.has_received_remote() ? vec(h.received_remote().tool().position_mm())
                                                                : nlohmann::json(nullptr)},
                 {"received_remote_age_ms", h.has_received_remote() ? nlohmann::json(h.received_remote().age_ms())
                                                                    : nlohmann::json(nullptr)},
                 {"force_n", vec(h.guiding_force_n())},
                 {"link_status", link_name(h.link_status())},
                 {"predictor", predictor_name(h.predictor())},
                 {"mentoring", h.mentoring()},
                 {"kp_n_mm", h.kp_n_mm()},
                 {"kd_n_s_mm", h.kd_n_s_mm()},
                 {"link", link_json(h.link())},
                 {"servo", servo_json(h.servo())},
                 {"status_dropped", h.status_dropped()}};
  } else {
    j["hrtc"] = nullptr;
  }
  return j;
}

}  // namespace telementor::ve_station
