#pragma once
// The hrtc's side of the HRTC ⇄ VE station TCP channel: owns a VeLinkServer and turns
// the servo's ticks into VeStatus frames and the VE station's commands into actions.
//
//   servo thread ── on_tick ──► TripleBuffer (wait-free, newest tick + timing window)
//                                   │
//   main (monitoring) thread ── service() ──► VeLinkServer::publish_status ──► VE station
//                            ◄── poll_command / reply ◄──────────────────────┘
//
// The servo thread only copies a fixed-size struct into a triple buffer per tick (no
// allocation, lock or I/O); everything else runs on the monitoring thread, which also
// owns SiteLink::health(). With no VE station connected the server drops the frames; a
// slow station never blocks either thread (the server's queues are bounded).

#include <nlohmann/json.hpp>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

#include "site_link.hpp"
#include "telementor/hrtc/config.hpp"
#include "telementor/hrtc/servo.hpp"
#include "telementor/core/triple_buffer.hpp"

namespace telementor::ve_link {
class VeLinkServer;
}

namespace telementor::hrtc {

/// VeLinkServer settings from the site config (bind address/port from network.ve_listen,
/// role, status rate, gain limits, servo period). Call only when ve_listen is not empty
/// (the config loader has validated it).
struct VeBridgeSettings {
  std::string bind_address = "127.0.0.1";
  std::uint16_t port = 0;
  double status_rate_hz = 100.0;
  double kp_max_n_mm = 1.0;
  double kd_max_n_s_mm = 0.02;
  core::Role role = core::Role::mentor;
  core::Nanos servo_period = std::chrono::milliseconds(1);
  std::string source;         ///< the config file, for errors
  std::string ve_token_file;  ///< network.ve_token_file ("" = key_file)
  std::string key_file;       ///< network.key_file
  std::chrono::milliseconds handshake_timeout{1000};
  [[nodiscard]] static VeBridgeSettings from(const HrtcConfig& config);
};

class VeBridge final : public TickObserver {
 public:
  /// Binds the listening socket now (throws std::runtime_error / std::invalid_argument,
  /// setup only). `next` gets every tick after this bridge (e.g. the position log).
  VeBridge(const VeBridgeSettings& settings, SiteLink& link, const core::Clock& servo_clock, TickObserver* next);
  ~VeBridge() override;
  VeBridge(const VeBridge&) = delete;
  VeBridge& operator=(const VeBridge&) = delete;

  /// The controller whose gains and mentoring flag the commands change. Call before the
  /// servo thread starts (its start() orders this write before the first tick).
  void attach(Controller& controller) noexcept { controller_ = &controller; }
  /// Starts the server's I/O thread.
  void start();
  /// Stops the server (idempotent).
  void stop() noexcept;
  /// The TCP port the VE station should connect to (the real one when configured 0).
  [[nodiscard]] std::uint16_t port() const noexcept;

  /// Servo thread, every tick: copies what the status needs into a triple buffer.
  /// noexcept, allocation-, lock- and I/O-free.
  void on_tick(const TickState& tick) noexcept override;

  /// Monitoring thread: answers the VE station's commands and publishes a status frame
  /// when one is due. Call at least every 1/(2·status_rate_hz); not real-time code.
  void service();
  /// How long the monitoring thread may sleep between service() calls.
  [[nodiscard]] std::chrono::nanoseconds service_period() const noexcept { return service_period_; }

  /// Server counters as a JSON object (the stats JSON's "ve"); a short text line for stdout.
  [[nodiscard]] nlohmann::ordered_json stats_json() const;
  [[nodiscard]] std::string stats_text() const;

 private:
  // What the servo thread hands over: the newest tick plus its timing since the last
  // window reset (requested by the monitoring thread through reset_window_).
  struct Sample {
    TickState tick{};
    Gains gains{};
    std::uint64_t window_ticks = 0;
    double window_compute_sum_us = 0.0;
    double window_compute_max_us = 0.0;
    std::uint64_t overruns = 0;  // ticks whose compute time exceeded the period, since start
    bool valid = false;
  };
  void apply_commands();

  VeBridgeSettings settings_;
  SiteLink& link_;
  const core::Clock& clock_;
  TickObserver* next_;
  Controller* controller_ = nullptr;
  std::unique_ptr<ve_link::VeLinkServer> server_;
  core::TripleBuffer<Sample> samples_{};
  // servo thread only
  Sample building_{};
  std::atomic<bool> reset_window_{false};
  // monitoring thread only
  std::chrono::nanoseconds service_period_{std::chrono::milliseconds(5)};
  std::chrono::steady_clock::time_point next_publish_{};
  std::uint64_t seq_ = 0;
  std::uint64_t commands_applied_ = 0;
  std::uint64_t commands_rejected_ = 0;
};

}  // namespace telementor::hrtc
