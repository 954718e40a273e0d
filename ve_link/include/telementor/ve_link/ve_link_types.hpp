#pragma once
// Plain data exchanged between the HRTC and its VE station over the local TCP channel.
// Fixed-size and trivially copyable so the HRTC can hand them across threads through
// lock-free queues without allocating. Units: mm, mm/s, N, ms, µs as named.

#include <array>
#include <cstdint>
#include <string_view>
#include <type_traits>

#include "telementor/core/role.hpp"
#include "telementor/core/link_state.hpp"
#include "telementor/predictor/method.hpp"

namespace telementor::ve_link {

using Vec3d = std::array<double, 3>;

/// A tool's state in the device frame.
struct ToolState {
  Vec3d position_mm{};
  Vec3d velocity_mm_s{};
};

/// The haptic link as the VE station is shown it, in one status snapshot. Not
/// link::LinkCounters (the link's own per-direction sample counters, which ve_link does not
/// depend on): the HRTC copies four of those here (as packets_*) and adds the delay figures.
struct LinkReport {
  std::uint64_t packets_sent = 0;      ///< link::LinkCounters::sent
  std::uint64_t packets_received = 0;  ///< link::LinkCounters::received (played out)
  std::uint64_t packets_lost = 0;      ///< link::LinkCounters::lost
  std::uint64_t packets_late = 0;      ///< link::LinkCounters::late
  double delay_ms = 0.0;     ///< one-way delay estimate
  double jitter_ms = 0.0;    ///< delay variation estimate
  double td_max_ms = 0.0;    ///< T_d^max, the jitter buffer's delay bound (Appendix C)
};

/// The servo's timing over the HRTC's last status window, as the VE station is shown it. Not
/// hrtc::ServoTiming (the servo thread's own recorder: full histograms since start, overruns
/// by deadline): the HRTC's VE bridge measures these from its tick observer.
struct ServoReport {
  double period_us = 1000.0;  ///< nominal period
  double tick_mean_us = 0.0;  ///< mean tick compute time over the window
  double tick_max_us = 0.0;   ///< longest tick compute time over the window
  std::uint64_t overruns = 0;  ///< ticks whose compute time exceeded the period, since start
  std::uint64_t ticks = 0;
};

/// One HRTC → VE status report. Trivially copyable, 300-odd bytes.
struct StatusSnapshot {
  std::uint64_t seq = 0;          ///< the HRTC's counter; the server does not alter it
  std::int64_t hrtc_time_ns = 0;  ///< HRTC clock when sampled, monotonic ns: the server decimates on it
  core::Role role = core::Role::unspecified;
  ToolState local{};              ///< this site's tool
  ToolState predicted_remote{};   ///< the other site's tool as predicted now
  /// The other site's tool as the link delivered it, before prediction (link::RemoteView::
  /// received), sent received_remote_age_ms before hrtc_time_ns; only while has_received_remote.
  bool has_received_remote = false;
  ToolState received_remote{};
  double received_remote_age_ms = 0.0;
  Vec3d guiding_force_n{};        ///< force commanded to the local device
  LinkReport link{};
  core::LinkState link_status = core::LinkState::down;
  ServoReport servo{};
  predictor::Method predictor = predictor::Method::adaptive;
  bool mentoring = false;
  double kp_n_mm = 0.0;
  double kd_n_s_mm = 0.0;
};
static_assert(std::is_trivially_copyable_v<StatusSnapshot>);

/// What a VE station may ask of its HRTC.
enum class CommandKind : std::uint8_t { start_mentoring, stop_mentoring, set_predictor, set_gains };

/// A validated command from the VE station (gains already checked against the limits).
struct Command {
  std::uint32_t id = 0;  ///< echo it in VeLinkServer::reply()
  CommandKind kind = CommandKind::start_mentoring;
  predictor::Method predictor = predictor::Method::adaptive;  ///< set_predictor only
  double kp_n_mm = 0.0;                       ///< set_gains only
  double kd_n_s_mm = 0.0;                     ///< set_gains only
};
static_assert(std::is_trivially_copyable_v<Command>);

/// The answer to one command.
enum class CommandResult : std::uint8_t { ok, invalid, out_of_limits, rejected, busy, timeout };
/// "ok", "invalid", "out of limits", "rejected", "busy", "timeout".
[[nodiscard]] std::string_view to_string(CommandResult r) noexcept;

}  // namespace telementor::ve_link
