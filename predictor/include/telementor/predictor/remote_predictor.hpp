#pragma once
// Receive-side prediction of a remote haptic device (§3.6.2): the sender ships its
// estimated [p, v, a, j] per axis; the receiver predicts where the device is now.
// This is the contract the haptic link (jitter buffer) and the HRTC use.
//
// Real-time safety: every member except the constructor is noexcept, allocation-free and
// lock-free (fixed-size Eigen types, std::array history).

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <array>
#include <optional>
#include <string_view>

#include "telementor/predictor/least_squares.hpp"
#include "telementor/predictor/method.hpp"
#include "telementor/predictor/method_selector.hpp"
#include "telementor/predictor/motion_state.hpp"

namespace telementor::predictor {

// Vec3, StateIndex and MotionState live in motion_state.hpp (shared with the estimators);
// Method and its spelling in method.hpp.

/// Parameters of the adaptive switch of Eq. 3.49–3.50, thesis values as defaults.
///
/// The switch is a weight w ∈ [0, 1] (0 normal, 1 adaptive) per axis: on each received sample it
/// moves toward 1 at the rate 1/blend_in_s while the condition of Eq. 3.49 holds and back toward 0
/// at 1/blend_out_s otherwise (sender time between samples; a blend time of 0 is a hard switch).
/// The prediction is (1 − w)·kf4 + w·(p + α·τ·v_LS), so it never jumps by more than the change of
/// w times the gap between the two predictions.
struct AdaptiveSwitchConfig {
  double speed_threshold_mm_s = 500.0;  ///< enter the adaptive state above this speed while decelerating
  double gain = 0.75;                   ///< α of Eq. 3.50, 0.5 ≤ α ≤ 1
  double blend_in_s = 0.02;             ///< time to blend normal → adaptive (≥ 0)
  double blend_out_s = 0.05;            ///< time to blend adaptive → normal (≥ 0)
  int ls_window = 10;                   ///< received samples in the least-squares velocity fit (2..64)
  /// true: Eq. 3.49 per Cartesian axis, |v_i| > threshold ∧ a_i·v_i < 0, each axis blends on its
  /// own (the thesis runs its filters and the switch per axis). false: on the 3-D motion,
  /// ‖v‖ > threshold ∧ a·v < 0, one weight for all axes (invariant to rotating the device frame).
  bool per_axis = true;
};

struct RemotePredictorConfig {
  Method method = Method::adaptive;
  /// Maneuver rate α of the jerk model used in A(τ), 1/s (≥ 0; 0 = the αT → 0 limit).
  double jerk_rate_per_s = 0.0;
  /// Longest extrapolation, s (> 0): past it the prediction holds at this horizon, so a stalled
  /// link cannot run the cubic extrapolation away.
  double max_horizon_s = 0.5;
  AdaptiveSwitchConfig adaptive;
  /// The `auto` method's expert selection (scores are kept whatever the method, so switching
  /// to auto at run time starts from what the link has already shown).
  AutoSelectConfig auto_select;
  /// The method auto uses before it has scored anything (a fixed method; first-order: never
  /// far off at short delays, and it does not amplify the estimates' noise at long ones).
  Method auto_initial = Method::first_order;
};

/// Checks a configuration; throws std::invalid_argument naming the first bad field.
void validate(const RemotePredictorConfig& config);

/// Predicts a remote device from its received states. Per-axis, independent axes.
class RemotePredictor {
 public:
  /// Largest adaptive.ls_window (the history ring's capacity).
  static constexpr std::size_t kMaxLsWindow = 64;

  /// Validates config (std::invalid_argument, see validate()).
  explicit RemotePredictor(const RemotePredictorConfig& config = {});

  /// Forgets history (link down, new session). noexcept, no allocation.
  void reset() noexcept;
  /// Switches method at run time; history is kept so the switch is seamless.
  void set_method(Method m) noexcept;
  [[nodiscard]] Method method() const noexcept;
  [[nodiscard]] const RemotePredictorConfig& config() const noexcept { return config_; }

  /// Feeds one received sample stamped with the sender's time (s, sender's clock).
  /// Samples must arrive in increasing t_s; older ones, and non-finite ones, are ignored
  /// (returns false). The history and the switch are updated whatever the method.
  bool observe(double t_s, const MotionState& state) noexcept;

  /// True once at least one sample was observed since the last reset.
  [[nodiscard]] bool ready() const noexcept;
  /// Sender time of the newest observed sample, s.
  [[nodiscard]] double last_time_s() const noexcept;

  /// The predicted state at sender time t_s (t_s ≥ last_time_s(); earlier → last state;
  /// before any sample → all zero). noexcept, no allocation.
  /// Also the horizon auto scores over: unless set_horizon() fixed it, the first call after
  /// each observe() records t_s − last_time_s() (T_d^max behind the jitter buffer).
  [[nodiscard]] MotionState predict(double t_s) const noexcept;
  /// The prediction a given method would make now (auto_select: the current choice/blend,
  /// which is updated only while method() is auto: the scores are kept whatever the method),
  /// whatever method() is; records nothing. noexcept, no allocation.
  [[nodiscard]] MotionState predict_as(Method m, double t_s) const noexcept;

  /// Fixes the horizon auto scores its candidates over, s (> 0; anything else: learn it from
  /// predict() again). For callers whose first predict() after a sample is not the playout one.
  void set_horizon(double horizon_s) noexcept;
  /// The horizon in use for auto's scores, s (0 until known).
  [[nodiscard]] double horizon_s() const noexcept { return horizon_s_; }
  /// auto's scores and choice (per axis; the choice is current while method() is auto), for
  /// status reports and tests.
  [[nodiscard]] const MethodSelector& selector() const noexcept { return selector_; }

  /// True while the adaptive switch is (partly) in its adaptive state, for status reports.
  [[nodiscard]] bool adaptive_active() const noexcept;
  /// The switch weight per axis, 0 (normal) .. 1 (adaptive); tracked whatever the method.
  [[nodiscard]] Vec3 adaptive_weight() const noexcept { return weight_; }
  /// v_LS of Eq. 3.50 from the newest received positions, mm/s.
  [[nodiscard]] Vec3 ls_velocity_mm_s() const noexcept { return ls_velocity_mm_s_; }

 private:
  // What a prediction is made from: a received state and the adaptive switch's inputs then.
  struct Snapshot {
    double t_s = 0.0;
    MotionState state;
    Vec3 ls_velocity_mm_s = Vec3::Zero();
    Vec3 weight = Vec3::Zero();
  };
  /// Stored past states for auto's scores: 256 cover a 250 ms horizon at 1 kHz; longer
  /// horizons keep a subsample.
  static constexpr std::size_t kScoreHistory = 256;

  void update_switch(double dt_s) noexcept;
  // The basis methods (none, first-order, kf4, adaptive) from `from` over τ; only those in
  // `mask` (bit = Method index).
  void basis(const Snapshot& from, double tau_s, unsigned mask, std::array<MotionState, kBasisMethods>& out) const noexcept;
  // auto's bookkeeping for a new sample: score the candidates' predictions for it, then store it.
  void score_and_store(double t_s, double dt_s) noexcept;
  [[nodiscard]] Snapshot current() const noexcept { return {last_time_s_, last_, ls_velocity_mm_s_, weight_}; }

  RemotePredictorConfig config_;
  RingBuffer<TimedPosition, kMaxLsWindow> history_;
  MotionState last_;
  double last_time_s_ = 0.0;
  bool ready_ = false;
  Vec3 weight_ = Vec3::Zero();
  Vec3 ls_velocity_mm_s_ = Vec3::Zero();
  MethodSelector selector_;
  RingBuffer<Snapshot, kScoreHistory> snapshots_;
  double last_scored_s_ = 0.0;
  bool full_horizon_scored_ = false;  // since the last reset
  double first_time_s_ = 0.0;         // the first sample's time since the last reset
  // auto's scores through the loop's band limit (AutoSelectConfig::scored_band_hz): the two
  // low-pass stages per basis method, on the candidates' increments in scoring order.
  std::array<Vec3, kBasisMethods> band1_{}, band2_{};
  bool band_started_ = false;
  // Learnt from predict() (const: the record of the horizon asked for is bookkeeping, not state
  // of the prediction); single-threaded like the rest of the predictor.
  mutable double horizon_s_ = 0.0;
  mutable bool horizon_open_ = false;
  bool horizon_fixed_ = false;
};

}  // namespace telementor::predictor
