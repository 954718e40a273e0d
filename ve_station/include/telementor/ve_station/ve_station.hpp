#pragma once
// One VE station (or observer): its HRTC link (VeLinkClient), the DDS scene bus, the
// scene view and the optional recorder, wired together. The ve_station executable is
// a thin CLI over this. Not real-time code.

#include <telementor/ve_station/scene_bus.hpp>
#include <telementor/ve_station/scene_view.hpp>
#include <telementor/ve_link/ve_link_types.hpp>
#include "telementor/core/doorbell.hpp"
#include "telementor/security/authenticator.hpp"

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

namespace telementor::ve_link {
class VeLinkClient;
struct VeLinkClientStats;
}  // namespace telementor::ve_link

namespace telementor::ve_station {

class PoseRecorder;

struct VeStationConfig {
  bool observe = false;               ///< observer: no HRTC, only watches the session
  std::string hrtc_host = "127.0.0.1";
  std::uint16_t hrtc_port = 0;
  core::Role role = core::Role::mentor;           ///< mentor or trainee (ignored when observing)
  /// The site's session key or VE token the HRTC asks proof of (security::load_key_file);
  /// required unless observing.
  std::optional<security::SessionKey> secret;
  std::string name;                   ///< shown to others; default "<role>-<pid>"
  std::string record_path;            ///< empty = no recording
  SceneBusConfig bus;                 ///< domain id, DDS profile

  /// Throws std::invalid_argument naming the field.
  void validate() const;
};

class VeStation {
 public:
  explicit VeStation(VeStationConfig config);  ///< throws on setup failure
  ~VeStation();
  VeStation(const VeStation&) = delete;
  VeStation& operator=(const VeStation&) = delete;

  void start();
  /// Announces leaving (session entry), stops the HRTC link; idempotent.
  void stop();

  /// Republishes this station's session entry (and, with no HRTC, a "not connected"
  /// pose). Call about once a second.
  void heartbeat();

  /// Runs a text command against the HRTC: "start", "stop", "predictor <none|first-order|kf4|adaptive|auto>",
  /// "gains <kp N/mm> <kd N*s/mm>". Returns "" if sent (the outcome goes to on_result),
  /// else what is wrong with the line.
  std::string submit(const std::string& line, std::function<void(const std::string&)> on_result);

  [[nodiscard]] SceneSnapshot snapshot() const;
  [[nodiscard]] const SceneView& view() const noexcept { return view_; }
  [[nodiscard]] std::uint64_t station_id() const noexcept { return station_id_; }
  [[nodiscard]] const VeStationConfig& config() const noexcept { return config_; }
  [[nodiscard]] bool hrtc_connected() const noexcept;
  /// The HRTC link's counters (connections, status frames...); all zero for an observer.
  [[nodiscard]] ve_link::VeLinkClientStats hrtc_link_stats() const noexcept;
  [[nodiscard]] SceneBusStats bus_stats() const;
  /// Time from construction to the first session entry from another station, ns; -1 = none yet.
  /// For a late joiner this shows the transient-local replay (no waiting for a heartbeat).
  [[nodiscard]] std::int64_t first_session_after_ns() const noexcept;
  /// Same for the first pose from another station (discovery time, for comparison).
  [[nodiscard]] std::int64_t first_pose_after_ns() const noexcept;
  /// Title line for the view: who and where.
  [[nodiscard]] std::string title() const;
  /// Rung (any thread) after each pose, HRTC status or session entry reaches the view: the
  /// web page's push thread waits on it (WebServerConfig::news) instead of only a timer.
  [[nodiscard]] core::Doorbell& changes() noexcept { return changes_; }

 private:
  void on_status(const proto::VeStatus& status);
  void publish_session_entry(bool leaving);
  [[nodiscard]] std::string last_link_error() const;

  VeStationConfig config_;
  std::uint64_t station_id_;
  std::int64_t started_ns_;
  std::atomic<std::int64_t> first_session_after_ns_{-1};
  std::atomic<std::int64_t> first_pose_after_ns_{-1};
  SceneView view_;
  core::Doorbell changes_;  // before bus_ and client_: their threads ring it until they are destroyed
  std::unique_ptr<PoseRecorder> recorder_;
  std::unique_ptr<SceneBus> bus_;
  std::unique_ptr<ve_link::VeLinkClient> client_;
  std::atomic<std::uint64_t> pose_seq_{0};
  mutable std::mutex session_mutex_;
  proto::VeSessionState session_;  // this station's entry
  bool stopped_ = false;
};

}  // namespace telementor::ve_station
