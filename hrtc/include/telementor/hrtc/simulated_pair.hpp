#pragma once
// A whole telementoring session in one process and in simulated time: the mentor's and the
// trainee's Site (device, hand, estimator, controller, servo loop) built from their configs,
// joined by the hrtc's own link stack (link/stack.hpp: each site's egress emulator and, with
// network.authenticate as in the configs, the datagram authentication, with a key made for
// the run) and the real wire codec, HapticChannel, jitter buffer and predictor, on one
// SimulatedClock. Deterministic for a given pair of configs (emulator seeds included) and
// much faster than real time, so gains, predictors and delays can be explored, and tested,
// without real-time noise.
//
// Setup code: allocates and throws (std::invalid_argument, ConfigError). Units: mm, N, s.

#include <cstdint>
#include <optional>

#include "telementor/hrtc/config.hpp"
#include "telementor/hrtc/report.hpp"
#include "telementor/link/haptic_link.hpp"
#include "telementor/link/remote_link.hpp"
#include "telementor/link/stack.hpp"

namespace telementor::hrtc {

/// The haptic link's settings from a site's config: role, sample period, handshake,
/// jitter buffer (Appendix C.4) and the receive-side predictor. One mapping for the UDP
/// link of the hrtc executable and for the simulated pair.
[[nodiscard]] link::HapticLinkConfig haptic_link_config(const HrtcConfig& config);

/// The link stack a site's config asks for, wire left to the caller (a UDP socket for the
/// hrtc, one end of a MemoryTransport for the simulated pair): the role, the emulator
/// section (profile resolved against the config file's folder, seed) and, when
/// network.authenticate, the session (network.session_id, key_id) sealed with `key`.
/// Throws InvalidArgument: a profile netem refuses (load_config has checked it) or
/// network.authenticate without a key.
[[nodiscard]] link::LinkStackOptions link_stack_options(const HrtcConfig& config,
                                                        const std::optional<security::SessionKey>& key);

/// What one site did during a simulated session.
struct SimulatedSiteResult {
  double max_force_n = 0.0;        ///< largest force norm sent to the device
  double force_limit_n = 0.0;
  std::uint64_t clamped = 0;       ///< ticks whose force was clamped to the limit
  double rms_force_n = 0.0;        ///< over the scored interval
  link::LinkCounters link{};             ///< this site's receive side at the end
  double max_delay_ms = 0.0;       ///< T_d^max at the end
  double up_fraction = 0.0;        ///< of the scored ticks, with the link up
  /// RMS error of this site's view of the remote tip (RemoteView::state, what the
  /// controller tracks) against the remote tip's true state at the same instant, per axis,
  /// over the scored ticks with the link up: the predictor's error inside the closed loop.
  Vec3 remote_position_error_mm = Vec3::Zero();
  Vec3 remote_velocity_error_mm_s = Vec3::Zero();
  /// The site's report as the hrtc writes it (timing fields empty: simulated time); its
  /// passivity books and oscillation summary are those of the whole run.
  SiteReport report{};
};

struct SimulatedPairResult {
  Vec3 tracking_rmse_mm = Vec3::Zero();  ///< trainee vs mentor tip, true positions, same instant
  std::uint64_t scored_ticks = 0;
  SimulatedSiteResult mentor, trainee;
};

struct SimulatedPairOptions {
  double duration_s = 10.0;  ///< simulated session length
  double skip_s = 2.0;       ///< left out of the scores (handshake, ramp-up)
};

/// Runs the session. Both configs' emulator sections apply to their own egress.
[[nodiscard]] SimulatedPairResult run_simulated_pair(const HrtcConfig& mentor, const HrtcConfig& trainee,
                                                     const SimulatedPairOptions& options = {});

}  // namespace telementor::hrtc
