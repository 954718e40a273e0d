#pragma once
// Latency-aware choice of the receive-side prediction method ("auto"), the real-time switch
// §3.6.2 ends on: no single method wins at every delay (Fig. 3.14d: kf4 below ~70 ms, the
// adaptive switch above, first-order in between on some motions), so pick per axis, from
// what the receiver knows causally:
//  * the horizon it predicts over (T_d^max under the jitter buffer, i.e. the measured
//    delay plus margin): every candidate is scored on predictions made over exactly that
//    horizon, so the choice follows the latency;
//  * the recent motion: the scores are kept per motion context, per axis — the received
//    speed |v| (below / above speed_split_mm_s) crossed with decelerating (a·v < 0) or not,
//    the condition of Eq. 3.49 — so it learns e.g. that near fast turns the adaptive
//    switch beats the cubic extrapolation at long delays but not at short ones.
// How: four RemotePredictors (none, first-order, kf4, adaptive) observe every received
// sample. When sample k arrives, each one's prediction for t_k + τ is stored; when the
// sample stamped (about) t_k + τ arrives, the squared error of each stored prediction
// against its received position is folded into an exponentially weighted mean per axis,
// context and method. The output per axis blends the methods with weights ∝ mse^-sharpness
// (sharpness → ∞: pick the best), low-passed so a context change never jumps the output.
// Only past samples are used: the error of a prediction is known τ after it was made.
//
// Real-time safety: after construction every member is noexcept and allocation-free
// (fixed-size arrays; the pending-prediction ring holds kMaxPending entries, enough for
// a 1 s horizon at 1 kHz; longer horizons score a subsample).

#include <array>
#include <cstddef>
#include <cstdint>

#include "telementor/predictor/remote_predictor.hpp"

namespace telementor::predictor {

struct LatencyAwareConfig {
  /// The candidates' shared settings (jerk model, horizon cap, adaptive switch); method ignored.
  RemotePredictorConfig base;
  /// Time constant of the error averages, s of sender time (> 0). Long: stable choice; short:
  /// follows changes of motion or delay faster.
  double score_time_constant_s = 2.0;
  /// Context split of the received speed per axis, mm/s (≥ 0).
  double speed_split_mm_s = 250.0;
  /// Exponent of the inverse-mse weights (≥ 0; 0 = plain average, large = pick the best).
  double sharpness = 4.0;
  /// Time constant of the output weights' low-pass, s (≥ 0; 0 = none).
  double weight_smoothing_s = 0.01;
  /// Scored sender time a context needs before its own scores are trusted, s (≥ 0); until
  /// then the axis' scores over all contexts are used.
  double min_context_s = 0.3;
  /// Include `none` among the candidates (it rarely wins; excluding it saves nothing).
  bool include_none = true;
};

/// Throws std::invalid_argument naming the first bad field.
void validate(const LatencyAwareConfig& config);

/// Blends none / first-order / kf4 / adaptive per axis from their measured errors.
class LatencyAwarePredictor {
 public:
  static constexpr std::size_t kMethods = 4;       ///< none, first-order, kf4, adaptive (Method order)
  static constexpr std::size_t kContexts = 4;      ///< {slow, fast} × {not decelerating, decelerating}
  static constexpr std::size_t kMaxPending = 1024; ///< stored predictions awaiting their sample

  /// Validates (std::invalid_argument, see validate()).
  explicit LatencyAwarePredictor(const LatencyAwareConfig& config = {});

  /// Forgets everything, scores included. noexcept, no allocation.
  void reset() noexcept;

  /// The horizon τ the caller predicts over, s (T_d^max). Optional: predict() also records
  /// the horizon it is asked for, which is T_d^max under the jitter buffer. τ ≤ 0 or non-finite
  /// is ignored.
  void set_horizon(double horizon_s) noexcept;
  [[nodiscard]] double horizon_s() const noexcept { return horizon_s_; }

  /// Feeds one received sample (sender time, increasing). Scores the stored predictions
  /// that fall due and stores the new ones. false if the sample was refused (old, non-finite).
  bool observe(double t_s, const MotionState& state) noexcept;

  /// The blended prediction at sender time t_s (≥ the last observed time). Records
  /// t_s − last time as the horizon when set_horizon() was never called.
  [[nodiscard]] MotionState predict(double t_s) const noexcept;

  [[nodiscard]] bool ready() const noexcept { return predictors_[2].ready(); }
  /// Current output weight per method (index = Method) per axis; each axis sums to 1.
  [[nodiscard]] const std::array<Vec3, kMethods>& weights() const noexcept { return weight_; }
  /// Error average of a method per axis in the current context, mm² (what the weights use).
  [[nodiscard]] Vec3 mse_mm2(Method m) const noexcept;
  [[nodiscard]] const LatencyAwareConfig& config() const noexcept { return config_; }

 private:
  struct Pending {
    double target_s = 0.0;
    std::array<Vec3, kMethods> predicted{};
    std::array<std::uint8_t, 3> context{};
  };
  struct Score {
    double mse = 0.0;     // EW mean of squared error, mm²
    double mass_s = 0.0;  // scored sender time, s (saturates)
  };
  [[nodiscard]] std::uint8_t context_of(int axis, const MotionState& s) const noexcept;
  void score(double t_s, const MotionState& state, double dt_s) noexcept;
  void update_weights(double dt_s) noexcept;
  [[nodiscard]] double effective_mse(int axis, std::size_t context, std::size_t method) const noexcept;

  LatencyAwareConfig config_;
  std::array<RemotePredictor, kMethods> predictors_;
  std::array<Pending, kMaxPending> pending_{};
  std::size_t pending_head_ = 0, pending_size_ = 0;
  // scores_[axis][context][method]; context kContexts = all contexts of the axis.
  std::array<std::array<std::array<Score, kMethods>, kContexts + 1>, 3> scores_{};
  std::array<Vec3, kMethods> weight_{};
  std::array<std::uint8_t, 3> current_context_{};
  double horizon_s_ = 0.0;
  bool horizon_set_ = false;
  mutable double requested_horizon_s_ = 0.0;
  double last_time_s_ = 0.0;
  bool ready_ = false;
};

}  // namespace telementor::predictor
