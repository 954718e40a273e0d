#include "ve_bridge.hpp"

#include <algorithm>
#include <sstream>
#include <stdexcept>

#include "telementor/core/transport.hpp"
#include "telementor/error.hpp"
#include "telementor/security/key_file.hpp"
#include "telementor/ve_link/ve_link_server.hpp"

namespace telementor::hrtc {

namespace {

ve_link::Vec3d to_array(const Vec3& v) { return {v.x(), v.y(), v.z()}; }

// What the VE station must prove it holds: the VE token, else the session key. Without
// either any local process could steer the session (docs/security.md, "The VE channel").
security::SessionKey ve_secret(const VeBridgeSettings& s) {
  const bool token = !s.ve_token_file.empty();
  if (!token && s.key_file.empty())
    throw telementor::ConfigError(
        s.source, 0, 0, "network.ve_token_file",
        "the VE channel (network.ve_listen) needs a secret its VE station proves it holds: set network.key_file "
        "(the session key) or network.ve_token_file (make one with `telementor keygen -o ve.token`), and give the "
        "same file to ve_station --key-file; or network.ve_listen: \"\" for no VE channel");
  try {
    return security::load_key_file(token ? s.ve_token_file : s.key_file);
  } catch (const telementor::KeyFileError& e) {
    throw telementor::KeyFileError(std::string(token ? "network.ve_token_file: " : "network.key_file: ") + e.what(),
                                   e.file(), e.line());
  }
}

}  // namespace

VeBridgeSettings VeBridgeSettings::from(const HrtcConfig& config) {
  VeBridgeSettings s;
  const core::Endpoint e = core::Endpoint::parse(config.network.ve_listen);
  const std::string text = e.to_string();
  s.bind_address = text.substr(0, text.rfind(':'));
  s.port = e.port;
  s.status_rate_hz = config.network.ve_status_rate_hz;
  s.kp_max_n_mm = config.network.ve_kp_max_n_mm;
  s.kd_max_n_s_mm = config.network.ve_kd_max_n_s_mm;
  s.role = config.role;
  s.servo_period = config.servo.thread.period;
  s.source = config.source;
  s.ve_token_file = config.network.ve_token_file;
  s.key_file = config.network.key_file;
  s.handshake_timeout = std::chrono::milliseconds(
      std::max<std::int64_t>(1, static_cast<std::int64_t>(config.network.ve_handshake_timeout_s * 1000.0)));
  return s;
}

VeBridge::VeBridge(const VeBridgeSettings& settings, SiteLink& link, const core::Clock& servo_clock, TickObserver* next)
    : settings_(settings), link_(link), clock_(servo_clock), next_(next) {
  ve_link::VeLinkServerConfig c;
  c.bind_address = settings.bind_address;
  c.port = settings.port;
  c.role = settings.role == core::Role::mentor ? core::Role::mentor : core::Role::trainee;
  c.status_rate_hz = settings.status_rate_hz;
  c.limits.kp_max_n_mm = settings.kp_max_n_mm;
  c.limits.kd_max_n_s_mm = settings.kd_max_n_s_mm;
  c.handshake_timeout = settings.handshake_timeout;
  c.secret = ve_secret(settings);
  server_ = std::make_unique<ve_link::VeLinkServer>(c);  // validates and binds; throws at setup
  // Snapshots go out at twice the status rate and the server decimates them on their own
  // timestamps, so a late wake-up of the monitoring thread costs no frame; it wakes at
  // four times the rate to keep the commands' round trip short too.
  service_period_ = std::chrono::nanoseconds(static_cast<std::int64_t>(1e9 / (4.0 * settings.status_rate_hz)));
}

VeBridge::~VeBridge() { stop(); }

void VeBridge::start() {
  server_->start();
  next_publish_ = std::chrono::steady_clock::now();
}

void VeBridge::stop() noexcept {
  if (server_) server_->stop();
}

std::uint16_t VeBridge::port() const noexcept { return server_->port(); }

void VeBridge::on_tick(const TickState& tick) noexcept {
  if (reset_window_.load(std::memory_order_relaxed) && reset_window_.exchange(false, std::memory_order_acq_rel)) {
    building_.window_ticks = 0;
    building_.window_compute_sum_us = 0.0;
    building_.window_compute_max_us = 0.0;
  }
  // Compute time of this tick so far: from its start (tick.now) to here, the end of it.
  const double compute_us = static_cast<double>((clock_.now() - tick.now).count()) * 1e-3;
  ++building_.window_ticks;
  building_.window_compute_sum_us += compute_us;
  building_.window_compute_max_us = std::max(building_.window_compute_max_us, compute_us);
  if (compute_us * 1e3 > static_cast<double>(settings_.servo_period.count())) ++building_.overruns;
  building_.tick = tick;
  if (controller_ != nullptr) building_.gains = controller_->gains();
  building_.valid = true;
  samples_.back() = building_;
  samples_.publish();
  if (next_ != nullptr) next_->on_tick(tick);
}

void VeBridge::apply_commands() {
  ve_link::Command c;
  while (server_->poll_command(c)) {
    ve_link::CommandResult r = ve_link::CommandResult::ok;
    switch (c.kind) {
      case ve_link::CommandKind::start_mentoring:
      case ve_link::CommandKind::stop_mentoring:
        // While the site is stopping the force only goes down: no new session.
        if (controller_ == nullptr || controller_->stop_requested()) r = ve_link::CommandResult::rejected;
        else controller_->set_guiding(c.kind == ve_link::CommandKind::start_mentoring);
        break;
      case ve_link::CommandKind::set_predictor:
        link_.remote_link().set_method(c.predictor);
        break;
      case ve_link::CommandKind::set_gains:
        // The server has checked them against the configured limits already.
        if (controller_ == nullptr) r = ve_link::CommandResult::rejected;
        else controller_->set_gain_override(true, Gains{c.kp_n_mm, c.kd_n_s_mm});
        break;
    }
    (r == ve_link::CommandResult::ok ? commands_applied_ : commands_rejected_)++;
    (void)server_->reply(c.id, r);
  }
}

void VeBridge::service() {
  apply_commands();
  const auto now = std::chrono::steady_clock::now();
  if (now < next_publish_) return;
  const auto half_period = std::chrono::nanoseconds(static_cast<std::int64_t>(5e8 / settings_.status_rate_hz));
  next_publish_ += half_period;
  if (next_publish_ <= now) next_publish_ = now + half_period;  // after a long stall: no burst

  samples_.update();
  const Sample& s = samples_.front();
  if (!s.valid) return;  // the servo has not ticked yet
  reset_window_.store(true, std::memory_order_release);
  const LinkHealth h = link_.health();

  ve_link::StatusSnapshot out;
  out.seq = ++seq_;
  out.hrtc_time_ns = s.tick.now.count();
  out.role = settings_.role == core::Role::mentor ? core::Role::mentor : core::Role::trainee;
  out.local.position_mm = to_array(s.tick.local.position_mm);
  out.local.velocity_mm_s = to_array(s.tick.local.velocity_mm_s);
  out.predicted_remote.position_mm = to_array(s.tick.remote.state.position_mm);
  out.predicted_remote.velocity_mm_s = to_array(s.tick.remote.state.velocity_mm_s);
  if (s.tick.remote.has_received) {
    out.has_received_remote = true;
    out.received_remote.position_mm = to_array(s.tick.remote.received.position_mm);
    out.received_remote.velocity_mm_s = to_array(s.tick.remote.received.velocity_mm_s);
    out.received_remote_age_ms = core::to_seconds(s.tick.now - s.tick.remote.received_sent_at) * 1e3;
  }
  out.guiding_force_n = to_array(s.tick.sent_n);
  const link::LinkCounters& k = s.tick.remote.counters;
  out.link.packets_sent = k.sent;
  out.link.packets_received = k.received;
  out.link.packets_lost = k.lost;
  out.link.packets_late = k.late;
  out.link.delay_ms = core::to_seconds(s.tick.remote.one_way_delay) * 1e3;
  out.link.jitter_ms = h.jitter_ms;
  out.link.td_max_ms = h.max_delay_ms;
  out.link_status = s.tick.remote.status;
  out.servo.period_us = static_cast<double>(settings_.servo_period.count()) * 1e-3;
  out.servo.tick_mean_us = s.window_ticks > 0 ? s.window_compute_sum_us / static_cast<double>(s.window_ticks) : 0.0;
  out.servo.tick_max_us = s.window_compute_max_us;
  out.servo.overruns = s.overruns;
  out.servo.ticks = s.tick.index + 1;
  out.predictor = link_.remote_link().method();
  out.mentoring = controller_ != nullptr && controller_->guiding();
  out.kp_n_mm = s.gains.kp_n_mm;
  out.kd_n_s_mm = s.gains.kd_n_s_mm;
  (void)server_->publish_status(out);  // a full feed queue is counted by the server
}

nlohmann::ordered_json VeBridge::stats_json() const {
  const ve_link::VeLinkServerStats s = server_->stats();
  return {{"port", port()},
          {"connections_accepted", s.connections_accepted},
          {"connections_refused", s.connections_refused},
          {"connections_replaced", s.connections_replaced},
          {"handshakes_failed", s.handshakes_failed},
          {"auth_failed", s.auth_failed},
          {"pending_evicted", s.pending_evicted},
          {"slow_clients_closed", s.slow_clients_closed},
          {"protocol_errors", s.protocol_errors},
          {"status_published", s.status_published},
          {"status_feed_overflow", s.status_feed_overflow},
          {"status_sent", s.status_sent},
          {"status_dropped", s.status_dropped},
          {"commands_received", s.commands_received},
          {"commands_rejected_by_server", s.commands_rejected},
          {"commands_applied", commands_applied_},
          {"commands_rejected", commands_rejected_},
          {"commands_timed_out", s.commands_timed_out},
          {"replies_sent", s.replies_sent},
          {"client_connected", s.client_connected}};
}

std::string VeBridge::stats_text() const {
  const ve_link::VeLinkServerStats s = server_->stats();
  std::ostringstream o;
  o << "VE channel " << settings_.bind_address << ":" << port() << ": connections " << s.connections_accepted << " (refused "
    << s.connections_refused << ", failed handshakes " << s.handshakes_failed << ", bad proofs " << s.auth_failed
    << ", closed for not reading " << s.slow_clients_closed << "), status sent " << s.status_sent << " (dropped " << s.status_dropped
    << ", feed overflow " << s.status_feed_overflow << "), commands " << s.commands_received << " (applied "
    << commands_applied_ << ", rejected " << commands_rejected_ + s.commands_rejected << ", timed out "
    << s.commands_timed_out << ")";
  const std::string err = server_->last_error();
  if (!err.empty()) o << "; last error: " << err;
  return o.str();
}

}  // namespace telementor::hrtc
