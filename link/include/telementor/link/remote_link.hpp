#pragma once
// What the servo loop needs from the haptic link to the other site, and nothing more:
// push the local state each tick, read the remote site's playout state at `now`.
// The UDP channel (telementor::link) implements it; tests use an in-process fake, so the
// servo loop and the controller run deterministically in simulated time.
//
// Real-time safety: both per-tick calls are noexcept, allocation-free, lock-free and do
// no I/O (the channel's own thread does the sockets).

#include <cstdint>

#include "telementor/core/link_state.hpp"
#include "telementor/core/clock.hpp"
#include "telementor/link/port_energy.hpp"
#include "telementor/predictor/remote_predictor.hpp"

namespace telementor::link {

using predictor::MotionState;
using Vec3 = Eigen::Vector3d;

/// Counters of one direction of the link, monotone over a session.
struct LinkCounters {
  std::uint64_t sent = 0;        ///< samples we sent
  std::uint64_t received = 0;    ///< samples received in time for playout
  std::uint64_t lost = 0;        ///< sequence gaps never filled (Case III)
  std::uint64_t late = 0;        ///< arrived after their playout time, discarded
  std::uint64_t duplicates = 0;  ///< seen twice
  std::uint64_t held = 0;        ///< playout ticks served from held/extrapolated data (Case II)
};

/// The remote site's state for this tick.
struct RemoteView {
  core::LinkState status = core::LinkState::down;
  /// False while the playout is holding or extrapolating stale data (Case II, m > 0):
  /// the controller ramps its force down rather than trusting it.
  bool fresh = false;
  /// Predicted remote device state at `now`, mm etc., in the shared device frame.
  MotionState state{};
  /// Measured one-way delay, ns (clock-sync corrected); 0 when unknown.
  core::Nanos one_way_delay{0};
  /// The constant delay the remote state carries before compensation (T_d^max of the
  /// jitter buffer), ns; 0 when unknown. What the loop actually sees, so the gain schedule
  /// follows it.
  core::Nanos playout_delay{0};
  LinkCounters counters{};
  /// The newest remote sample as received, before prediction (PlayoutFrame::received_state),
  /// and when the peer sent it, servo clock (clock-sync corrected); only while has_received
  /// (a frame played out and the link up). For display: `state` is what the servo tracks.
  bool has_received = false;
  MotionState received{};
  core::Nanos received_sent_at{0};
  /// The remote input energy that has arrived so far, per axis, mJ, monotone over the
  /// session (RemoteEnergyBooks::received_mj; it keeps counting across down and up).
  Vec3 remote_energy_in_mj = Vec3::Zero();
  /// Samples that carried energy books (0: the peer sends none).
  std::uint64_t remote_energy_samples = 0;
  /// The peer says its playout of OUR samples is starving (a flood, a starved thread): it
  /// is not tracking us, so the controller eases its force off (ControllerConfig::
  /// peer_starving_ease_s). Taken from the peer's newest sample on arrival, not at playout.
  bool peer_starving = false;
  std::uint32_t peer_starved_permille = 0;  ///< the share it reports, per mille
};

/// The servo-facing side of the haptic link. One servo thread calls push_local/remote.
class RemoteLink {
 public:
  virtual ~RemoteLink() = default;
  /// Hands this tick's local estimate to the link (copied into a lock-free queue).
  virtual void push_local(core::Nanos now, const MotionState& local) noexcept = 0;
  /// The input-energy books to send with the following samples (time-domain passivity).
  /// Same thread as push_local; a link that cannot carry them ignores them.
  virtual void set_local_energy(const PortEnergy& energy) noexcept { (void)energy; }
  /// The remote state to track at `now` (servo clock).
  [[nodiscard]] virtual RemoteView remote(core::Nanos now) noexcept = 0;
  /// Called on the servo thread after each tick (outside it): a link that sends from the
  /// servo thread (HapticLinkConfig::send_from servo) hands this tick's sample to the socket
  /// here, non-blocking; a full or failing socket is counted and the datagram dropped.
  virtual void after_tick() noexcept {}
  /// Switches the receive-side predictor at run time (any thread).
  virtual void set_method(predictor::Method method) noexcept = 0;
  [[nodiscard]] virtual predictor::Method method() const noexcept = 0;
};

}  // namespace telementor::link

namespace telementor::link {

/// No peer at all (`hrtc --solo`: the servo runs alone, e.g. to measure its timing).
/// Status is always down, so the guiding force is always zero.
class NullLink final : public RemoteLink {
 public:
  void push_local(core::Nanos, const MotionState&) noexcept override { ++counters_.sent; }
  [[nodiscard]] RemoteView remote(core::Nanos) noexcept override {
    RemoteView v;
    v.counters = counters_;
    return v;
  }
  void set_method(predictor::Method m) noexcept override { method_ = m; }
  [[nodiscard]] predictor::Method method() const noexcept override { return method_; }

 private:
  LinkCounters counters_{};
  predictor::Method method_ = predictor::Method::none;
};

}  // namespace telementor::link
