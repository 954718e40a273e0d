#pragma once
// The app's view of a site's haptic link: the servo-facing RemoteLink plus the lifecycle
// (I/O and clock-sync threads, bye on stop) and the link's own figures for the report.

#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "telementor/hrtc/config.hpp"
#include "telementor/link/remote_link.hpp"

namespace telementor::hrtc {

/// Link figures the VE station shows next to the servo's own view.
struct LinkHealth {
  core::LinkState status = core::LinkState::down;
  double max_delay_ms = 0.0;  ///< T_d^max in use
  double jitter_ms = 0.0;     ///< RFC 3550 interarrival jitter
};

class SiteLink {
 public:
  virtual ~SiteLink() = default;
  /// What the servo loop ticks against; lives as long as this object.
  virtual link::RemoteLink& remote_link() noexcept = 0;
  /// Starts the channel's threads (UDP I/O, clock sync). Throws on socket errors.
  virtual void start() = 0;
  /// Sends bye, stops and joins the threads. Idempotent.
  virtual void stop() noexcept = 0;
  /// Status for the console (the one monitoring thread: main).
  [[nodiscard]] virtual core::LinkState status() noexcept = 0;
  /// Status with T_d^max and jitter (the monitoring thread: main).
  [[nodiscard]] virtual LinkHealth health() noexcept { return {status(), 0.0, 0.0}; }
  /// Extra figures as a JSON object, or null (the monitoring thread). Integration tests and
  /// `telementor pair` read them as the stats file's link.detail.
  [[nodiscard]] virtual nlohmann::ordered_json stats_json() { return nullptr; }
  /// One line on the authentication of the link ("security: accepted N, dropped M (bad_mac 2)"),
  /// or "" (the monitoring thread).
  [[nodiscard]] virtual std::string security_text() { return ""; }
};

/// The link the config asks for; `solo` gives a link with no peer (status always down).
[[nodiscard]] std::unique_ptr<SiteLink> make_site_link(const HrtcConfig& config, const core::Clock& clock, bool solo);

}  // namespace telementor::hrtc
