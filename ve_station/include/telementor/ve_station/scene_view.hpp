#pragma once
// What a VE station knows of the session: every participant's newest pose and status
// (from DDS, and for a station its own HRTC's report), the session entries, receive
// rates and DDS latency. Thread-safe (one mutex; DDS and TCP threads write, the
// terminal view reads). Not real-time code.

#include <telementor/proto/ve.pb.h>

#include <telementor/core/histogram.hpp>

#include <cstdint>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

namespace telementor::ve_station {

struct ParticipantView {
  std::uint64_t station_id = 0;
  proto::VePose pose;                 ///< newest received
  std::int64_t last_receive_ns = 0;
  std::uint64_t received = 0;
  std::uint64_t seq_gaps = 0;         ///< poses missing between received seq numbers
  double rate_hz = 0.0;               ///< over the last second
  core::DurationSummary latency_recent;  ///< DDS source → receive, last ~2 s
  bool local = false;                 ///< this station's own tool (from its HRTC)
};

struct SessionView {
  std::map<std::uint64_t, proto::VeSessionState> entries;  ///< by station_id, newest revision
  std::optional<proto::VeSessionState> mentor;             ///< the mentor's entry, if any
  std::optional<proto::VeSessionState> trainee;
};

struct SceneSnapshot {
  std::vector<ParticipantView> participants;  ///< mentor first, then trainee, then others
  SessionView session;
  std::optional<double> tracking_error_mm;    ///< |mentor − trainee| from the newest poses
  std::optional<proto::VeStatus> hrtc;        ///< a station's newest report from its own HRTC
};

class SceneView {
 public:
  /// Participants silent for longer than this are dropped from snapshots.
  explicit SceneView(std::int64_t stale_after_ns = 3'000'000'000);

  /// A pose received over DDS (or the station's own, with local = true).
  void on_pose(const proto::VePose& pose, std::int64_t receive_ns, bool local = false);
  void on_session(const proto::VeSessionState& state);
  /// The station's own HRTC report (predicted remote, guiding force, gains...).
  void on_hrtc_status(const proto::VeStatus& status, std::int64_t receive_ns);
  [[nodiscard]] SceneSnapshot snapshot(std::int64_t now_ns) const;

  /// All latency samples of remote poses since start, per station (for the exit report).
  [[nodiscard]] std::map<std::uint64_t, std::pair<proto::VeRole, core::DurationSummary>> latency_report() const;
  /// The same samples pooled per role (a restarted station adds its samples to its
  /// role's), and over all remote poses (role unspecified).
  [[nodiscard]] std::map<proto::VeRole, core::DurationSummary> latency_by_role() const;
  /// Mean receive rate of remote poses per station since its first pose, Hz.
  [[nodiscard]] std::map<std::uint64_t, double> mean_rates_hz() const;

 private:
  struct Entry {
    ParticipantView view;
    std::deque<std::int64_t> recent_receive_ns;
    std::deque<std::pair<std::int64_t, core::Nanos>> recent_latency;  // (receive ns, latency)
    core::DurationHistogram all_latency;  // every remote pose since start, in constant memory
    std::int64_t first_receive_ns = 0;
  };
  std::int64_t stale_after_ns_;
  mutable std::mutex mutex_;
  std::map<std::uint64_t, Entry> entries_;
  std::map<std::uint64_t, proto::VeSessionState> sessions_;
  std::optional<proto::VeStatus> hrtc_;
  std::int64_t hrtc_receive_ns_ = 0;
};

/// Renders a snapshot for the terminal. ansi = clear screen and colours (a TTY), every
/// line at most `width_columns` wide (clamped to 40..1000; escape codes not counted): one
/// table row per participant from 155 columns on, two lines each below that (80 fits);
/// otherwise (ansi false) one long line per participant, for logs. The session line names
/// each site's station and its own predictor.
[[nodiscard]] std::string render(const SceneSnapshot& s, const std::string& title, bool ansi,
                                 int width_columns = 80);

}  // namespace telementor::ve_station
