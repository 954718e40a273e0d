#pragma once
// Time-domain passivity of the two-site loop (Hannaford & Ryu 2002; the two-port with
// energy exchange of Ryu, Kwon & Hannaford 2004; the network view of Artigas et al. 2011).
//
// The network is everything between the two devices: both PD couplings, both predictors,
// the jitter buffers, the gain schedule and the delay. Its ports are the devices. At each
// servo tick a port exchanges power P = F·v with its device (F the force sent to the
// device, N; v the device's estimated velocity, mm/s): P > 0 is energy the network puts
// OUT into the device, P < 0 energy the device puts IN. Each site books, per axis, its
// cumulative input E_in and output E_out (mJ = N·mm) and sends E_in with every sample
// (link/port_energy.hpp). The network is passive when
//     E_in,A + E_in,B − E_out,A − E_out,B ≥ 0,
// which holds if each site never puts out more than the other site's input that has
// reached it (E_in of the remote only grows, so what has arrived is a lower bound of it):
//     W_A = E_in,B(arrived) − E_out,A ≥ 0   and   W_B = E_in,A(arrived) − E_out,B ≥ 0.
// The passivity observer computes W at its site; when this tick's output would take it
// below zero, the passivity controller adds a damper −α v to the force with α chosen to
// dissipate exactly the deficit, capped at what the device can render (damping_cap).
//
// Per axis, not as one 3-D power flow: the coupling gains are diagonal, so each axis is a
// network of its own, and a deficit on one axis is not hidden by a reserve on another (a
// reserve built by the large, slow writing strokes in x would otherwise let an oscillation
// in z through), and damping acts only on the axis that needs it.
//
// The controller first withholds output (scales the force towards zero, which any device
// renders), and brakes with −α v (α ≤ damping_cap) only to pay back a reserve already below
// zero.
//
// A forgetting observer (the "window", as the windowed observer of Sai2's POPC, but
// exponential): the reserve W decays with the time constant `window` while positive, so a
// long session does not build a reserve (input dissipated by the devices long ago) that
// would let a later burst of generated energy pass unchecked. Forgetting only ever drops
// input, so W stays a lower bound of the true one and the guarantee holds. (A sliding window
// W(n) − W(n − N) does not: input leaving the window while the output it paid for stays in
// it drives W below zero with no output at all, and the controller would brake for nothing.)
//
// Units: mJ, N, mm/s, s; damping N·s/mm. Real-time safety: apply(), book() and every
// query are noexcept and allocation-free (the window's ring is allocated by the constructor).

#include <atomic>
#include <cstdint>

#include "telementor/core/clock.hpp"
#include "telementor/link/port_energy.hpp"
#include "telementor/link/remote_link.hpp"

namespace telementor::hrtc {

using Vec3 = Eigen::Vector3d;

/// controller.passivity: what the passivity layer does.
enum class PassivityMode : std::uint8_t {
  off,   ///< books and observer run and are reported, the force is never changed
  tdpa,  ///< the passivity controller adds the damping the observer asks for
};
[[nodiscard]] const char* to_string(PassivityMode m) noexcept;

struct PassivityConfig {
  PassivityMode mode = PassivityMode::tdpa;
  /// Largest damping the controller adds per axis, N·s/mm: what the device renders stably
  /// at the servo rate (> 0).
  double damping_cap_n_s_mm = 0.02;
  /// Observer window: time constant of the reserve's forgetting (> 0, ≤ 60 s), at playout
  /// delays up to `window_delay`.
  core::Nanos window{std::chrono::seconds(1)};
  /// Beyond this T_d^max the window shortens as window · window_delay / T_d^max (0: never):
  /// 1 s up to 45 ms, 0.3 s at 150 ms, 0.09 s at 500 ms. A long reserve lets a loop mode live
  /// off it at long delays (an 8 Hz oscillation at 150 ms with 0.7 s and longer), a short one
  /// withholds force at short delays the channel did not need (x RMSE up to 1.3x at 0-100 ms
  /// with 0.1 s everywhere); docs/telementoring.md. Any window keeps W a lower bound of the
  /// true reserve, so the schedule changes how much is withheld, never the guarantee.
  core::Nanos window_delay{std::chrono::milliseconds(45)};
  /// Release of the withheld output: after the controller scaled an axis' force down, the
  /// scale may return to 1 no faster than from 0 to 1 in this time (0: at once). Scaling
  /// down is immediate (passivity needs it); only the return is slowed, which withholds a
  /// little more and never less, so the bound holds. Without it the scale switches with each
  /// arriving energy chunk and the force chatters at 13-30 Hz (about 0.2-0.3 N RMS at any
  /// delay). 20 ms: the chatter's band moves down to the hand's (docs/telementoring.md)
  /// while the tracking RMSE stays within about 10% of an instant release; 50 ms cost 20%.
  core::Nanos release{std::chrono::milliseconds(20)};
  /// Servo period (Site sets it from servo.rate_hz); the window must be at least one.
  core::Nanos period{std::chrono::milliseconds(1)};
  /// Throws telementor::InvalidArgument naming the field.
  void validate() const;
};

/// One site's energy books since the start, per axis, mJ.
struct EnergyBooks {
  Vec3 in_mj = Vec3::Zero();           ///< into the network at this port
  Vec3 out_mj = Vec3::Zero();          ///< out of the network into this device
  Vec3 dissipated_mj = Vec3::Zero();   ///< taken out by this site's passivity controller
  Vec3 remote_in_mj = Vec3::Zero();    ///< the peer's input that has arrived here
  Vec3 observer_mj = Vec3::Zero();     ///< the observer's reserve W after the last tick
  double observer_min_mj = 0.0;        ///< lowest W of any axis after any tick
  std::uint64_t active_ticks = 0;      ///< ticks the controller added damping
  std::uint64_t capped_ticks = 0;      ///< ... of which the cap limited the braking (W left below 0)
  std::uint64_t ticks = 0;
  std::uint64_t remote_samples = 0;    ///< remote samples that carried books
  /// Ticks with the link up in mode tdpa but no books from the peer yet (an older peer):
  /// the force passed unchanged, as with passivity off.
  std::uint64_t unguarded_ticks = 0;
};

/// The passivity observer and controller of one site. One servo thread calls apply() and
/// book(); set_mode() may be called from any thread.
class PassivityController {
 public:
  /// `epoch` names this site's books on the wire (0: a random one is drawn). Throws
  /// telementor::InvalidArgument on a bad config.
  explicit PassivityController(PassivityConfig config, std::uint64_t epoch = 0);

  /// The force to send instead of `force_n` (the controller's, N), given the device's
  /// velocity estimate and what the link delivered this tick. In mode off returns force_n.
  [[nodiscard]] Vec3 apply(double dt_s, const Vec3& velocity_mm_s, const Vec3& force_n,
                           const link::RemoteView& remote) noexcept;
  /// Books the tick once the device took `sent_n` (after its clamp). Call once per apply().
  void book(double dt_s, const Vec3& velocity_mm_s, const Vec3& sent_n) noexcept;

  /// What to send to the peer with the next samples.
  [[nodiscard]] link::PortEnergy local_energy() const noexcept { return {books_.in_mj, epoch_}; }
  [[nodiscard]] const EnergyBooks& books() const noexcept { return books_; }
  /// The damping force added on the last tick, N.
  [[nodiscard]] const Vec3& damping_n() const noexcept { return damping_n_; }
  [[nodiscard]] const PassivityConfig& config() const noexcept { return config_; }
  /// The observer window in use at playout delay (T_d^max) `playout_delay`, s.
  [[nodiscard]] double window_s(core::Nanos playout_delay) const noexcept;
  [[nodiscard]] PassivityMode mode() const noexcept { return mode_.load(std::memory_order_relaxed); }
  /// Switches at run time (safe at any instant: the books keep running in both modes).
  void set_mode(PassivityMode m) noexcept { mode_.store(m, std::memory_order_relaxed); }

 private:
  PassivityConfig config_;
  std::uint64_t epoch_;
  std::atomic<PassivityMode> mode_;
  EnergyBooks books_{};
  Vec3 w_ = Vec3::Zero();          // the observer's reserve per axis, mJ
  Vec3 damping_n_ = Vec3::Zero();  // F' − F of the last apply(), N
  Vec3 scale_ = Vec3::Ones();      // the output scale per axis after the last apply(), 0..1
  [[nodiscard]] double tick_s(double dt_s) const noexcept;
};

/// The oscillation detector: the force sent to the device, high-passed above `min_hz`
/// (the hand's own strokes live below it), its RMS and dominant frequency over blocks of
/// `block`. A block is over when the high-passed RMS of the axes that cross zero at `min_hz`
/// or faster exceeds `threshold_n` (a slow stroke the high-pass lets through is not an
/// oscillation); an oscillation is detected after `sustained_blocks` consecutive blocks over.
struct OscillationConfig {
  double min_hz = 2.5;       ///< high-pass corner, Hz
  double threshold_n = 0.3;  ///< RMS of the high-passed force, N
  core::Nanos block{std::chrono::seconds(1)};
  int sustained_blocks = 2;
  void validate() const;
};

struct OscillationSummary {
  double force_rms_n = 0.0;      ///< RMS of |F| over everything added
  double band_rms_n = 0.0;       ///< largest high-passed RMS of a block
  double dominant_hz = 0.0;      ///< of that block (zero crossings of its strongest axis)
  std::uint64_t blocks = 0;
  std::uint64_t blocks_over = 0; ///< blocks over the threshold (axes at min_hz or faster)
  std::uint64_t longest_run = 0; ///< most consecutive blocks above threshold
  bool detected = false;         ///< longest_run >= sustained_blocks
};

/// Real-time safe: add() is noexcept, allocation-free, O(1).
class OscillationDetector {
 public:
  explicit OscillationDetector(OscillationConfig config = {});
  /// One servo tick's force, N, `dt_s` since the last one.
  void add(double dt_s, const Vec3& force_n) noexcept;
  [[nodiscard]] const OscillationSummary& summary() const noexcept { return summary_; }
  [[nodiscard]] const OscillationConfig& config() const noexcept { return config_; }

 private:
  OscillationConfig config_;
  OscillationSummary summary_{};
  double tau_s_;
  Vec3 x1_ = Vec3::Zero(), y1_ = Vec3::Zero(), y2_ = Vec3::Zero();  // two first-order stages
  bool have_ = false;
  double total_sq_ = 0.0, total_s_ = 0.0;
  Vec3 block_sq_ = Vec3::Zero();
  double block_s_ = 0.0;
  Eigen::Vector3i sign_ = Eigen::Vector3i::Zero();
  Eigen::Vector3i crossings_ = Eigen::Vector3i::Zero();
  std::uint64_t run_ = 0;
};

}  // namespace telementor::hrtc
