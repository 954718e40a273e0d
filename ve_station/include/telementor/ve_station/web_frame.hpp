#pragma once
// The scene as the web page sees it: one JSON object per frame, built from a SceneSnapshot.
// Units as on the wire (mm, mm/s, N, ms); times are this host's CLOCK_MONOTONIC ns. Not
// real-time code (allocates); called on the web server's push thread.
//
// {"type":"frame", "seq", "now_ns", "station":{"role","name","observe","hrtc_connected"},
//  "participants":[{"id","role","name","local","hrtc_connected","source_ns","position_mm":[x,y,z],
//                   "velocity_mm_s","force_n","link_status","predictor","rate_hz","seq_gaps",
//                   "dds_latency_ms":{"p50","p99"},
//                   "link":{"delay_ms","jitter_ms","td_max_ms","sent","received","lost","late"},
//                   "servo":{"period_us","tick_mean_us","tick_max_us","overruns","ticks"}}],
//  "session":{"mentoring", "mentor":{"name","predictor","mentoring"}|null, "trainee":...},
//  "tracking_error_mm": number|null,
//  "hrtc": null | {"role","local_mm","predicted_remote_mm","predicted_remote_velocity_mm_s",
//                  "received_remote_mm": [x,y,z]|null, "received_remote_age_ms": number|null
//                  (the remote as the link delivered it; null from an HRTC that does not say),
//                  "force_n","link_status","predictor","mentoring","kp_n_mm","kd_n_s_mm",
//                  "link":{...},"servo":{...},"status_dropped"},
//  "web": {"clients","clients_total","frames_sent","frames_dropped","clients_closed_slow"}}
//  ("web": the page server's own counters, added by start_station_web)

#include <telementor/ve_station/scene_view.hpp>
#include <telementor/ve_station/web_server.hpp>

#include <nlohmann/json.hpp>

#include <cstdint>
#include <string>

namespace telementor::ve_station {

/// Who serves the frame (the page's title and whether it offers commands).
struct WebStationInfo {
  std::string role;   ///< "mentor", "trainee" or "observer"
  std::string name;
  bool observe = false;
  bool hrtc_connected = false;
};

/// The page server's counters as the frame's "web" object (what ve_web_load reads).
[[nodiscard]] nlohmann::json web_stats_json(const WebServerStats& s);

/// The frame for `s`, numbered `seq`, taken at `now_ns`.
[[nodiscard]] nlohmann::json scene_frame_json(const SceneSnapshot& s, const WebStationInfo& info, std::uint64_t seq,
                                              std::int64_t now_ns);

}  // namespace telementor::ve_station
