#pragma once
// Causal online expert selection for the receive-side predictor's `auto` method: the real-time
// switch §3.6.2 ends on (no single method wins at every delay: Fig. 3.14d), learnt from the
// link's own errors instead of a fixed delay threshold.
//
// How: on every received sample the owner (RemotePredictor) hands in each candidate's
// prediction for that sample's time + τ, τ being the horizon it is actually asked to predict
// over (T_d^max behind the jitter buffer, so the choice follows the measured latency). When the
// received samples reach that instant, each stored prediction is scored against the received
// position there (linear interpolation between the two samples around it), and the squared
// error folds into an exponentially weighted mean per candidate and per axis (forgetting time
// `forgetting_s` of sender time). Per axis the output is the candidate with the lowest recent
// error, changed only when a challenger is better by the hysteresis (or, with a softmin
// temperature, a blend favouring the low errors), and cross-faded over `crossfade_s` so a
// change of choice never jumps the force on the device. The error of a prediction is known τ
// after it was made: only past arrivals are used.
//
// Candidates are fixed mixtures of the four basis methods (none, first-order, kf4, adaptive),
// so a blend such as "half the first-order correction" is scored like any method.
//
// Real-time safety: after construction every member is noexcept, allocation-free and lock-free
// (std::array storage; kMaxPending stored predictions cover a 250 ms horizon at 1 kHz, longer
// horizons store a subsample).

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
  double softmin_temperature = 0.0;
  /// Cross-fade time between choices, s (≥ 0; 0 = switch at once).
  double crossfade_s = 0.03;
  /// Score the blends (none/first-order, none/kf4 halves) as candidates too.
  bool blends = true;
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
/// "none", "first-order", "kf4", "adaptive", "none+first-order", "none+kf4".
[[nodiscard]] std::string_view candidate_name(std::size_t candidate) noexcept;

/// Scores the candidates' predictions against the received samples and chooses per axis.
class MethodSelector {
 public:
  static constexpr std::size_t kMaxPending = 256;  ///< stored predictions awaiting their instant
  using Predictions = std::array<Vec3, kCandidates>;

  /// Validates (std::invalid_argument). `initial`: the candidate used before any evidence.
  explicit MethodSelector(const AutoSelectConfig& config = {}, std::size_t initial = 2);

  /// Forgets everything (scores, stored predictions, choice). noexcept, no allocation.
  void reset() noexcept;

  /// A received position at sender time t_s (increasing): scores the stored predictions whose
  /// instant lies in (previous sample, t_s], then updates the choice and cross-fades the
  /// output weights by t_s − previous time.
  void observe(double t_s, const Vec3& position_mm) noexcept;

  /// True when a prediction for target_s should be stored now (keeps the ring within capacity
  /// for long horizons by storing a subsample).
  [[nodiscard]] bool wants(double target_s) const noexcept;
  /// Stores the candidates' predictions for target_s (> the last observed time).
  void record(double target_s, const Predictions& predicted_mm) noexcept;

  /// Output weights per basis method (Method index) per axis; each axis sums to 1.
  [[nodiscard]] const std::array<Vec3, kBasisMethods>& basis_weights() const noexcept { return basis_weight_; }
  /// The chosen candidate per axis.
  [[nodiscard]] const std::array<std::uint8_t, 3>& choice() const noexcept { return choice_; }
  /// Recent squared-error average of a candidate per axis, mm² (0 before any score).
  [[nodiscard]] Vec3 mse_mm2(std::size_t candidate) const noexcept;
  /// Scored predictions since the last reset.
  [[nodiscard]] std::uint64_t scored() const noexcept { return scored_; }
  /// Choice changes since the last reset (all axes).
  [[nodiscard]] std::uint64_t switches() const noexcept { return switches_; }
  [[nodiscard]] const AutoSelectConfig& config() const noexcept { return config_; }

 private:
  struct Pending {
    double target_s = 0.0;
    Predictions predicted_mm{};
  };
  void choose(double dt_s) noexcept;
  [[nodiscard]] bool enabled(std::size_t candidate) const noexcept;

  AutoSelectConfig config_;
  std::uint8_t initial_ = 2;
  std::array<Pending, kMaxPending> pending_{};
  std::size_t head_ = 0, size_ = 0;
  // Bias-corrected exponential average: sum_ / weight_ per candidate and axis.
  std::array<Vec3, kCandidates> sum_{}, weight_{};
  std::array<Vec3, kCandidates> target_{};  // target output weights per candidate
  std::array<Vec3, kCandidates> output_{};  // cross-faded output weights per candidate
  std::array<Vec3, kBasisMethods> basis_weight_{};
  std::array<std::uint8_t, 3> choice_{};
  double last_time_s_ = 0.0, last_scored_s_ = 0.0, last_record_s_ = 0.0;
  Vec3 last_position_mm_ = Vec3::Zero();
  bool have_sample_ = false, have_scored_ = false, have_record_ = false;
  std::uint64_t scored_ = 0, switches_ = 0;
};

}  // namespace telementor::predictor
