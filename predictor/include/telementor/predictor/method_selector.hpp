#pragma once
// Causal online expert selection for the receive-side predictor's `auto` method: the real-time
// switch §3.6.2 ends on (no single method wins at every delay: Fig. 3.14d), learnt from the
// link's own errors instead of a fixed delay threshold.
//
// How: the owner (RemotePredictor) keeps its recent states. When a sample for sender time t
// arrives, each candidate predicts it from the state received at t − τ, τ being the horizon
// the predictor is actually asked to predict over (T_d^max behind the jitter buffer, so the
// choice follows the measured latency): exactly the prediction that candidate made for t, made
// causally. The squared error against the received position folds into an exponentially
// weighted mean per candidate and per axis (forgetting time `forgetting_s` of sender time).
// Until the first τ has passed (link start) the oldest state stands in over its shorter
// horizon, so the choice is informed from the first few samples on. Per axis the output is the candidate with the lowest recent
// error, changed only when a challenger is better by the hysteresis (or, with a softmin
// temperature, a blend favouring the low errors), and cross-faded over `crossfade_s` so a
// change of choice never jumps the force on the device. The error of a prediction is known τ
// after it was made: only past arrivals are used.
//
// Candidates are fixed mixtures of the four basis methods (none, first-order, kf4, adaptive),
// so a blend such as "half the first-order correction" is scored like any method.
//
// Real-time safety: after construction every member is noexcept, allocation-free and lock-free
// (fixed-size std::array / Eigen storage).

#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "telementor/predictor/motion_state.hpp"

namespace telementor::predictor {

/// Settings of the `auto` method (RemotePredictorConfig::auto_select).
struct AutoSelectConfig {
  /// Time constant of the per-candidate error averages, s of sender time (> 0). Long: the
  /// choice converges to the best method over the recent motion; short: follows changes of
  /// motion or delay faster but chases noise.
  double forgetting_s = 2.0;
  /// A challenger replaces the current choice only when its error average is below
  /// (1 − hysteresis) × the current one's minus floor_mm2 (0 ≤ hysteresis < 1).
  double hysteresis = 0.05;
  /// Absolute margin for the switch, mm² (≥ 0): while the hand rests every error is noise.
  double floor_mm2 = 1e-4;
  /// 0: pick the best candidate per axis. > 0: blend with weights exp(−(mse/mse_best − 1)/T),
  /// T this temperature (the relative excess error that costs a factor e of weight).
  double softmin_temperature = 0.1;
  /// Cross-fade time between choices, s (≥ 0; 0 = switch at once).
  double crossfade_s = 0.03;
  /// Score the blends (none/first-order, none/kf4 halves) as candidates too.
  bool blends = true;
  /// Full-horizon evidence, in horizons τ of sender time, before a candidate with acceleration
  /// or jerk terms (kf4, adaptive, none+kf4) may be chosen (≥ 0). At link start the motion
  /// seen is short and often slow, where the cubic extrapolation looks best, and the error of a
  /// choice is known only τ later: a burst of fast motion then costs a kf4-sized error for τ.
  double high_order_after_horizons = 2.0;
};

/// Throws std::invalid_argument naming the first bad field.
void validate(const AutoSelectConfig& config);

/// The candidates, as mixtures of the basis methods (index order of Method: none,
/// first-order, kf4, adaptive).
inline constexpr std::size_t kBasisMethods = 4;
inline constexpr std::size_t kCandidates = 6;
/// candidate c's prediction = Σ_b kCandidateMix[c][b] · basis_b.
inline constexpr std::array<std::array<double, kBasisMethods>, kCandidates> kCandidateMix{{
    {1.0, 0.0, 0.0, 0.0},  // none
    {0.0, 1.0, 0.0, 0.0},  // first-order
    {0.0, 0.0, 1.0, 0.0},  // kf4
    {0.0, 0.0, 0.0, 1.0},  // adaptive
    {0.5, 0.5, 0.0, 0.0},  // half the first-order correction (p + v·τ/2)
    {0.5, 0.0, 0.5, 0.0},  // half the kf4 correction
}};
/// Candidates whose error grows at most like the velocity's over the horizon (no acceleration
/// or jerk terms): the only ones a score over a shorter horizon than τ can vouch for, since the
/// cubic extrapolation looks best at short horizons and worst at long ones on noisy motion.
inline constexpr std::array<bool, kCandidates> kLowOrder{true, true, false, false, true, false};
/// "none", "first-order", "kf4", "adaptive", "none+first-order", "none+kf4".
[[nodiscard]] std::string_view candidate_name(std::size_t candidate) noexcept;

/// Keeps the candidates' recent errors and chooses per axis. Fed by RemotePredictor, which
/// makes the predictions (from its stored past states) and knows the horizon.
class MethodSelector {
 public:
  using Predictions = std::array<Vec3, kCandidates>;

  /// Validates (std::invalid_argument). `initial`: the basis method used before any evidence.
  explicit MethodSelector(const AutoSelectConfig& config = {}, std::size_t initial = 2);

  /// Forgets everything (scores, choice). noexcept, no allocation.
  void reset() noexcept;

  /// Folds one scored instant into the error averages: each candidate's prediction for it
  /// against the received position there; `span_s` is the sender time this score stands for
  /// (the time since the previous score), which sets its weight against the forgetting time.
  /// `full_horizon`: false for the stand-in scores over a shorter horizon at link start; until
  /// the first full-horizon score only the kLowOrder candidates are chosen.
  /// `horizon_s` is τ (the full horizon).
  void score(const Predictions& predicted_mm, const Vec3& received_mm, double span_s, double horizon_s,
             bool full_horizon) noexcept;

  /// Updates the choice from the averages and cross-fades the output weights over dt_s.
  void update(double dt_s) noexcept;

  /// Output weights per basis method (Method index) per axis; each axis sums to 1.
  [[nodiscard]] const std::array<Vec3, kBasisMethods>& basis_weights() const noexcept { return basis_weight_; }
  /// The chosen candidate per axis.
  [[nodiscard]] const std::array<std::uint8_t, 3>& choice() const noexcept { return choice_; }
  /// Recent squared-error average of a candidate per axis, mm² (0 before any score).
  [[nodiscard]] Vec3 mse_mm2(std::size_t candidate) const noexcept;
  /// Scores since the last reset.
  [[nodiscard]] std::uint64_t scored() const noexcept { return scored_; }
  /// Choice changes since the last reset (all axes).
  [[nodiscard]] std::uint64_t switches() const noexcept { return switches_; }
  [[nodiscard]] const AutoSelectConfig& config() const noexcept { return config_; }

 private:
  [[nodiscard]] bool enabled(std::size_t candidate) const noexcept;

  AutoSelectConfig config_;
  std::uint8_t initial_ = 2;
  // Bias-corrected exponential average: sum_ / weight_ per candidate and axis.
  std::array<Vec3, kCandidates> sum_{}, weight_{};
  std::array<Vec3, kCandidates> target_{};  // target output weights per candidate
  std::array<Vec3, kCandidates> output_{};  // cross-faded output weights per candidate
  std::array<Vec3, kBasisMethods> basis_weight_{};
  std::array<std::uint8_t, 3> choice_{};
  std::uint64_t scored_ = 0, switches_ = 0;
  double full_horizon_s_ = 0.0;  // full-horizon evidence since the last reset, s
  double horizon_s_ = 0.0;       // τ of the last score
};

}  // namespace telementor::predictor
