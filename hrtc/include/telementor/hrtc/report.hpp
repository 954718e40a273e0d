#pragma once
// What a site reports when it stops (stdout text and JSON for `telementor pair`), and the
// tracking comparison of two sites' position logs. Not real-time code.

#include <nlohmann/json.hpp>
#include <string>

#include "telementor/core/histogram.hpp"
#include "telementor/hrtc/servo.hpp"
#include "telementor/predictor/csv.hpp"

namespace telementor::hrtc {

/// The host baseline beside a servo (host_baseline.hpp): the bare thread's figures, the
/// servo's period split by the baseline's windows, and the verdict on the host.
struct HostReport {
  bool measured = false;               ///< a baseline ran (servo.host_baseline)
  core::DurationSummary period{};      ///< the bare thread's period
  core::DurationSummary lateness{};    ///< its wake-up after the deadline
  double window_s = 0.0;               ///< on/off windows (0: always on)
  core::DurationSummary servo_with{};     ///< the servo's period in the baseline's on windows
  core::DurationSummary servo_without{};  ///< and in its off windows
  std::string realtime;                ///< what its real-time set-up got ("SCHED_FIFO 80" / refused ...)
  bool holds = false;                  ///< HostVerdict::holds
  std::string verdict;                 ///< HostVerdict::line
};

/// A site's end-of-run figures.
struct SiteReport {
  std::string role;
  std::string name;
  std::string realtime;      ///< ServoThread::realtime_report()
  double rate_hz = 0.0;
  double duration_s = 0.0;   ///< wall time the servo ran
  core::DurationSummary period{};   ///< servo period between wake-ups
  core::DurationSummary compute{};  ///< tick compute time
  core::DurationSummary lateness{}; ///< wake-up after the deadline
  std::uint64_t ticks = 0;
  std::uint64_t overruns = 0;
  std::uint64_t missed = 0;
  std::string device;
  double force_limit_n = 0.0;
  DeviceCounters device_counters{};
  ServoFaults faults{};
  std::string predictor;       ///< receive-side method at the end
  std::string link_status;     ///< at the end
  double delay_ms = 0.0;       ///< controller's filtered one-way delay at the end
  link::LinkCounters link{};
  /// Ticks with the link up while the peer said its playout of us starved (the controller
  /// eased off, ControllerConfig::peer_starving_ease_s).
  std::uint64_t peer_starving_ticks = 0;
  nlohmann::ordered_json link_json;  ///< extra link figures as a JSON object (null = none)
  std::uint64_t log_written = 0;
  std::uint64_t log_dropped = 0;
  std::string passivity = "off";       ///< controller.passivity at the end
  EnergyBooks energy{};                ///< the passivity layer's books (mJ)
  OscillationSummary oscillation{};    ///< of the force sent to the device
  double oscillation_threshold_n = 0.0;
  HostReport host{};
};

/// A duration summary as {"p50","p99","p999","max","mean" (µs),"count"}, the layout of every
/// timing figure in the reports.
[[nodiscard]] nlohmann::ordered_json latency_us(const core::DurationSummary& s);

/// {"role":..,"servo":{"period_us":{"p50":..,"p99":..,"p999":..,"max":..,"mean":..,"count":..},..},
/// with a host baseline also servo.host_baseline_us (p50, p99, p999, max, mean, count),
/// servo.period_us.excess_over_host (p50, p99, p999: servo minus baseline), servo.host
/// (verdict, the baseline's lateness and real-time set-up) and servo.baseline_perturbation_us
/// (the servo's period with and without the baseline running, and their p99/p99.9 differences);
///  "device":{..},"link":{..,"detail":link_json},"log":{..}}, keys in that order; durations in µs.
[[nodiscard]] std::string to_json(const SiteReport& r);
/// Copies the passivity layer's mode, books and the oscillation summary into `r`.
void add_passivity(SiteReport& r, const PassivityController& passivity, const OscillationDetector& oscillation);

/// A few human-readable lines.
[[nodiscard]] std::string to_text(const SiteReport& r);
/// One line on the loop's stability from a site's stats JSON (to_json's "device",
/// "passivity" and "oscillation"): "mentor: 0 clamped ticks; no oscillation (...); passivity
/// tdpa: ...". Shared by the hrtc's own report and `telementor pair`. Figures missing from
/// the JSON (an older hrtc) read as "-".
[[nodiscard]] std::string stability_line(const nlohmann::json& stats);

/// Per-axis RMSE of `follower` against `reference` (Eq. 3.51) on their common timeline:
/// every reference sample from max(starts) + skip_s to min(ends), the follower linearly
/// interpolated at its time.
struct TrackingResult {
  Vec3 rmse_mm = Vec3::Zero();
  std::size_t samples = 0;
  double from_s = 0.0;
  double to_s = 0.0;
};
/// Throws std::invalid_argument when the logs do not overlap by more than skip_s.
[[nodiscard]] TrackingResult tracking_rmse(const predictor::PositionTrack& reference,
                                           const predictor::PositionTrack& follower, double skip_s);

}  // namespace telementor::hrtc
