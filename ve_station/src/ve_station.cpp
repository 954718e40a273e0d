#include "telementor/error.hpp"
#include <telementor/ve_station/pose_recorder.hpp>
#include <telementor/predictor/method.hpp>
#include <telementor/ve_link/proto_convert.hpp>
#include <telementor/ve_link/ve_link_client.hpp>
#include <telementor/ve_station/ve_station.hpp>

#include <random>
#include <sstream>
#include <stdexcept>
#include <unistd.h>

namespace telementor::ve_station {

void VeStationConfig::validate() const {
  auto fail = [](const std::string& what) { throw InvalidArgument("ve_station: " + what); };
  if (!observe) {
    if (hrtc_port == 0) fail("--hrtc HOST:PORT is required (port 1..65535) unless --observe");
    if (role != core::Role::mentor && role != core::Role::trainee) fail("--role must be mentor or trainee");
    if (!secret) fail("--key-file is required unless --observe: the HRTC asks proof of its key");
  }
  bus.validate();
}

namespace {
std::uint64_t random_station_id() {
  std::random_device rd;
  std::uint64_t id = (std::uint64_t{rd()} << 32) ^ rd() ^ static_cast<std::uint64_t>(::getpid());
  return id == 0 ? 1 : id;
}
}  // namespace

VeStation::VeStation(VeStationConfig config)
    : config_(std::move(config)), station_id_(random_station_id()), started_ns_(monotonic_now_ns()) {
  config_.validate();
  if (config_.observe) config_.role = core::Role::observer;
  if (config_.name.empty()) config_.name = std::string(core::to_string(config_.role)) + "-" + std::to_string(::getpid());
  if (config_.bus.participant_name == "ve_station") config_.bus.participant_name = config_.name;
  if (!config_.record_path.empty()) recorder_ = std::make_unique<PoseRecorder>(config_.record_path);

  session_.set_station_id(station_id_);
  session_.set_role(ve_link::to_proto(config_.role));
  session_.set_station_name(config_.name);
  session_.set_predictor(proto::VE_PREDICTOR_UNSPECIFIED);

  bus_ = make_dds_scene_bus(
      config_.bus,
      [this](const proto::VePose& pose, std::int64_t receive_ns) {
        if (pose.station_id() == station_id_) return;  // our own sample, looped back
        std::int64_t none = -1;
        first_pose_after_ns_.compare_exchange_strong(none, receive_ns - started_ns_);
        view_.on_pose(pose, receive_ns);
        changes_.ring();
        if (recorder_) recorder_->record(pose, receive_ns);
      },
      [this](const proto::VeSessionState& s, std::int64_t receive_ns) {
        if (s.station_id() == station_id_) return;
        std::int64_t none = -1;
        first_session_after_ns_.compare_exchange_strong(none, receive_ns - started_ns_);
        view_.on_session(s);
        changes_.ring();
      });

  if (!config_.observe) {
    ve_link::VeLinkClientConfig c;
    c.host = config_.hrtc_host;
    c.port = config_.hrtc_port;
    c.station_name = config_.name;
    c.role = config_.role;
    c.secret = config_.secret;
    client_ = std::make_unique<ve_link::VeLinkClient>(
        c, [this](const proto::VeStatus& s) { on_status(s); },
        [this](bool, const proto::VeHelloAck&, const std::string&) { heartbeat(); });
  }
}

VeStation::~VeStation() { stop(); }

void VeStation::start() {
  if (client_) client_->start();
  heartbeat();
}

void VeStation::stop() {
  {
    std::lock_guard lock(session_mutex_);
    if (stopped_) return;
    stopped_ = true;
  }
  if (client_) client_->stop();
  if (!config_.observe) publish_session_entry(true);
  if (recorder_) recorder_->flush();
}

bool VeStation::hrtc_connected() const noexcept { return client_ && client_->connected(); }
ve_link::VeLinkClientStats VeStation::hrtc_link_stats() const noexcept { return client_ ? client_->stats() : ve_link::VeLinkClientStats{}; }

std::string VeStation::last_link_error() const {
  if (!client_) return "";
  const auto e = client_->last_error();
  return e.empty() ? "" : ": " + e;
}

std::int64_t VeStation::first_session_after_ns() const noexcept { return first_session_after_ns_.load(); }
std::int64_t VeStation::first_pose_after_ns() const noexcept { return first_pose_after_ns_.load(); }

SceneBusStats VeStation::bus_stats() const { return bus_->stats(); }

void VeStation::on_status(const proto::VeStatus& s) {
  proto::VePose pose;
  pose.set_station_id(station_id_);
  pose.set_role(ve_link::to_proto(config_.role));
  pose.set_station_name(config_.name);
  pose.set_seq(++pose_seq_);
  *pose.mutable_tool() = s.local();
  *pose.mutable_guiding_force_n() = s.guiding_force_n();
  *pose.mutable_link() = s.link();
  pose.set_link_status(s.link_status());
  *pose.mutable_servo() = s.servo();
  pose.set_predictor(s.predictor());
  pose.set_hrtc_connected(true);
  pose.set_source_time_ns(monotonic_now_ns());
  bus_->publish_pose(pose);
  view_.on_pose(pose, pose.source_time_ns(), /*local=*/true);
  view_.on_hrtc_status(s, pose.source_time_ns());
  changes_.ring();

  bool changed = false;
  {
    std::lock_guard lock(session_mutex_);
    if (session_.mentoring() != s.mentoring() || session_.predictor() != s.predictor()) {
      session_.set_mentoring(s.mentoring());
      session_.set_predictor(s.predictor());
      changed = true;
    }
  }
  if (changed) publish_session_entry(false);
}

void VeStation::publish_session_entry(bool leaving) {
  proto::VeSessionState copy;
  {
    std::lock_guard lock(session_mutex_);
    session_.set_revision(session_.revision() + 1);
    session_.set_source_time_ns(monotonic_now_ns());
    session_.set_leaving(leaving);
    copy = session_;
  }
  bus_->publish_session(copy);
  view_.on_session(copy);
}

void VeStation::heartbeat() {
  if (config_.observe) return;
  {
    std::lock_guard lock(session_mutex_);
    if (stopped_) return;
  }
  publish_session_entry(false);
  if (!hrtc_connected()) {
    // Let the others see that this station is alive but its HRTC is not.
    proto::VePose pose;
    pose.set_station_id(station_id_);
    pose.set_role(ve_link::to_proto(config_.role));
    pose.set_station_name(config_.name);
    pose.set_seq(++pose_seq_);
    pose.set_link_status(proto::VE_LINK_DOWN);
    pose.set_hrtc_connected(false);
    pose.set_source_time_ns(monotonic_now_ns());
    bus_->publish_pose(pose);
  }
}

namespace {

// A reply as the user reads it, not the wire enum's name.
std::string result_text(proto::VeCommandResult r) {
  switch (r) {
    case proto::VE_RESULT_OK: return "ok";
    case proto::VE_RESULT_INVALID: return "refused: the HRTC does not know this command or its values";
    case proto::VE_RESULT_OUT_OF_LIMITS: return "refused: outside the HRTC's configured limits";
    case proto::VE_RESULT_REJECTED: return "refused: not possible in the HRTC's current state";
    case proto::VE_RESULT_BUSY: return "not sent: too many commands waiting for an answer, try again";
    case proto::VE_RESULT_TIMEOUT: return "no answer from the HRTC in time";
    default: return "unexpected reply from the HRTC";
  }
}

}  // namespace

std::string VeStation::submit(const std::string& line, std::function<void(const std::string&)> on_result) {
  if (!client_) return "an observer has no HRTC to command";
  std::istringstream in(line);
  std::string verb;
  in >> verb;
  proto::VeCommand cmd;
  if (verb == "start") {
    cmd.mutable_start_mentoring();
  } else if (verb == "stop") {
    cmd.mutable_stop_mentoring();
  } else if (verb == "predictor") {
    std::string name;
    in >> name;
    const auto p = predictor::parse_method(name);
    if (!p) return "predictor: expected " + predictor::method_names(", ", " or ") + ", got '" + name + "'";
    cmd.mutable_set_predictor()->set_predictor(ve_link::to_proto(*p));
  } else if (verb == "gains") {
    double kp = 0, kd = 0;
    if (!(in >> kp >> kd)) return "gains: expected two numbers, kp in N/mm and kd in N*s/mm";
    cmd.mutable_set_gains()->set_kp_n_mm(kp);
    cmd.mutable_set_gains()->set_kd_n_s_mm(kd);
  } else {
    return "unknown command '" + verb + "' (type help for the commands)";
  }
  client_->send(cmd, [line, on_result = std::move(on_result)](const proto::VeCommandReply& r) {
    std::string text = "'" + line + "': ";
    text += result_text(r.result());
    if (!r.message().empty()) text += " (" + r.message() + ")";
    if (on_result) on_result(text);
  });
  return "";
}

SceneSnapshot VeStation::snapshot() const { return view_.snapshot(monotonic_now_ns()); }

std::string VeStation::title() const {
  std::string t = "telementor VE " + std::string(config_.observe ? "observer" : "station") + " '" + config_.name +
                  "' domain " + std::to_string(config_.bus.domain_id);
  if (!config_.observe)
    t += " | HRTC " + config_.hrtc_host + ":" + std::to_string(config_.hrtc_port) +
         (hrtc_connected() ? " connected" : " NOT connected (retrying" + last_link_error() + ")");
  return t;
}

}  // namespace telementor::ve_station
