#pragma once
// The telementoring controller (§3.6.2, Eq. 3.47): a PD guiding force pulling the local
// stylus towards the (predicted) remote one,
//     F = K_p (x_remote − x_local) + K_d (ẋ_remote − ẋ_local),
// with K_p, K_d scheduled against the delay the loop sees — the playout delay T_d^max, or the
// measured one-way delay when no playout delay is reported (Appendix C.3: lower gains at
// higher delay keep the loop stable) and a force envelope that ramps smoothly on start,
// stop and stale data, and drops to zero within one tick when the link goes down.
//
// Units: mm, mm/s, N; K_p N/mm, K_d N·s/mm; delays ms in the schedule.
// Real-time safety: compute() and the state queries are noexcept and allocation-free.

#include <atomic>
#include <vector>

#include "telementor/link/remote_link.hpp"
#include "telementor/core/triple_buffer.hpp"

namespace telementor::hrtc {

using predictor::MotionState;
using Vec3 = Eigen::Vector3d;

/// PD gains at one point of the schedule.
struct Gains {
  double kp_n_mm = 0.0;    ///< N/mm
  double kd_n_s_mm = 0.0;  ///< N·s/mm
};

/// One row of the gain schedule.
struct GainPoint {
  double delay_ms = 0.0;
  Gains gains;
};

/// Gains against one-way delay: piecewise-linear through the rows, held flat beyond the
/// first and last rows.
class GainSchedule {
 public:
  /// Rows in strictly increasing delay_ms, gains ≥ 0, at least one row. Throws
  /// std::invalid_argument naming the offending row otherwise.
  explicit GainSchedule(std::vector<GainPoint> rows);
  /// The default, against the playout delay T_d^max: 0.20 N/mm, 0.0032 N·s/mm at 0 ms down
  /// to 0.015 N/mm, 0.00024 N·s/mm at 200 ms. Derived for the default devices and hands
  /// (Table 4.3 masses, mentor hand 0.5 N/mm, passive trainee) with band-limited
  /// prediction at 1.5 Hz: the linearised two-site loop gain stays at or below 0.8 at every
  /// frequency for every predictor (docs/telementoring.md).
  GainSchedule();
  [[nodiscard]] Gains at(double delay_ms) const noexcept;
  [[nodiscard]] const std::vector<GainPoint>& rows() const noexcept { return rows_; }

 private:
  std::vector<GainPoint> rows_;
};

/// The pure PD law of Eq. 3.47 (no scheduling, no envelope).
[[nodiscard]] Vec3 guiding_force(const Gains& g, const MotionState& local, const MotionState& remote) noexcept;

struct ControllerConfig {
  GainSchedule schedule{};
  double ramp_up_s = 0.5;        ///< envelope 0 → 1 on start and when the link returns
  double ramp_down_s = 0.2;      ///< envelope 1 → 0 on stop and while the data is stale
  double delay_filter_s = 0.25;  ///< time constant of the delay low-pass feeding the schedule
  /// A gap between two compute() calls longer than this, s, is a stall of the servo itself
  /// (SIGSTOP, a starved host): the state it last acted on is that old on both sides, so
  /// the force goes to zero on the tick after the gap and ramps up again from zero (counted
  /// in Controller::stalls()). 0 = never.
  double stall_gap_s = 0.05;
  /// Easing off while the peer starves (RemoteView::peer_starving, issue 19): a peer whose
  /// playout of our samples is starving (flooded, its channel thread behind) is not being
  /// guided towards us, so it drifts, and pulling our hand towards it would push us to the
  /// force limit for a fault that is not ours. While the peer says so, a gain factor goes
  /// linearly (smoothstep-shaped, no force-rate step) from 1 down to peer_starving_gain in
  /// peer_starving_ease_s; once it stops saying so, back to 1 in peer_starving_recover_s.
  /// The factor scales the whole PD force on top of the envelope (and of a gain override).
  double peer_starving_ease_s = 0.1;
  double peer_starving_recover_s = 0.5;
  double peer_starving_gain = 0.0;  ///< the factor's floor, 0…1 (0: no force while it lasts)
};

/// Why the envelope is where it is (for status reports).
enum class EnvelopeState : std::uint8_t { off, ramping_up, on, ramping_down, stopped };

/// Scheduled PD with a force envelope. One servo thread calls compute(); request_stop()
/// may be called from any thread.
class Controller {
 public:
  explicit Controller(ControllerConfig config = {});

  /// The guiding force for this tick, N (not yet clamped: the device does that).
  [[nodiscard]] Vec3 compute(core::Nanos now, const MotionState& local, const link::RemoteView& remote) noexcept;

  /// Starts the stop ramp (any thread). stopped() turns true once the force is zero.
  void request_stop() noexcept { stop_requested_.store(true, std::memory_order_release); }
  [[nodiscard]] bool stop_requested() const noexcept { return stop_requested_.load(std::memory_order_acquire); }
  [[nodiscard]] bool stopped() const noexcept { return stopped_.load(std::memory_order_acquire); }
  /// Forgets the ramp and delay filter (a new session).
  void reset() noexcept;

  /// Mentoring on/off (one control thread, e.g. the VE station's commands): off ramps the
  /// force down over ramp_down_s and holds it at zero; on ramps it up again. Default on.
  void set_guiding(bool on) noexcept { guiding_.store(on, std::memory_order_release); }
  [[nodiscard]] bool guiding() const noexcept { return guiding_.load(std::memory_order_acquire); }
  /// Fixed gains instead of the delay schedule (active = false restores the schedule).
  /// ONE writer thread; the servo thread picks it up on its next tick. Wait-free.
  void set_gain_override(bool active, Gains gains = {}) noexcept {
    gain_override_.back() = {active, gains};
    gain_override_.publish();
  }

  /// Envelope value applied to the last force, 0…1 (smoothstep of the linear ramp).
  [[nodiscard]] double envelope() const noexcept { return envelope_; }
  [[nodiscard]] EnvelopeState envelope_state() const noexcept { return state_; }
  /// Gains used for the last force and the filtered delay they came from.
  [[nodiscard]] const Gains& gains() const noexcept { return gains_; }
  [[nodiscard]] double filtered_delay_ms() const noexcept { return delay_ms_; }
  [[nodiscard]] const ControllerConfig& config() const noexcept { return config_; }
  /// Gaps longer than stall_gap_s seen between ticks (any thread).
  [[nodiscard]] std::uint64_t stalls() const noexcept { return stalls_.load(std::memory_order_relaxed); }
  /// The peer-starving gain factor applied to the last force, peer_starving_gain…1.
  [[nodiscard]] double peer_ease() const noexcept { return peer_ease_; }
  /// Ticks computed while the link was up and the peer said it was starving (any thread).
  [[nodiscard]] std::uint64_t peer_starving_ticks() const noexcept {
    return peer_starving_ticks_.load(std::memory_order_relaxed);
  }

 private:
  ControllerConfig config_;
  std::atomic<bool> stop_requested_{false};
  std::atomic<bool> stopped_{false};
  std::atomic<std::uint64_t> stalls_{0};
  std::atomic<std::uint64_t> peer_starving_ticks_{0};
  double peer_ramp_ = 1.0;  // linear peer_starving ramp, 0…1 (1: the peer is fine)
  double peer_ease_ = 1.0;  // the factor from it
  double ramp_ = 0.0;  // linear 0…1
  double envelope_ = 0.0;
  EnvelopeState state_ = EnvelopeState::off;
  double delay_ms_ = 0.0;
  bool have_delay_ = false;
  bool have_time_ = false;
  core::Nanos last_{0};
  Gains gains_{};
  struct GainOverride {
    bool active = false;
    Gains gains{};
  };
  std::atomic<bool> guiding_{true};
  core::TripleBuffer<GainOverride> gain_override_{};
  GainOverride override_now_{};  // servo thread's copy
};

}  // namespace telementor::hrtc
