#pragma once
// Causal online forecast combination for the receive-side predictor's `auto` method: the
// real-time switch §3.6.2 ends on (no single method wins at every delay: Fig. 3.14d), learnt
// from the link's own errors instead of a fixed delay threshold.
//
// How: the owner (RemotePredictor) keeps its recent states. When a sample for sender time t
// arrives, each candidate predicts it from the state received at t − τ, τ being the horizon
// the predictor is actually asked to predict over (T_d^max behind the jitter buffer, so the
// choice follows the measured latency): exactly the prediction that candidate made for t, made
// causally (through the loop's band limit when the link has one: scored_band_hz). The errors
// against the received position fold into exponentially weighted means
// per axis (forgetting time `forgetting_s` of sender time): each candidate's squared error, and
// the cross-products of the four basis methods' errors. Until a state past the settling time
// (settle_s) is τ old (link start), the oldest such state stands in over its shorter horizon,
// so the choice is informed a fifth of τ after the settling time. The error of a prediction is
// known τ after it was made: only past arrivals are used.
//
// Per axis the output is, by default (Combination::min_variance), the convex mixture of the
// basis methods with the least recent squared error: min wᵀCw over w ≥ 0, Σw = 1, C the errors'
// recent cross-products (Bates & Granger's combination of forecasts). The methods' errors are
// far from perfectly correlated (the cubic overshoots where the hold lags), so the mixture
// beats the best single method, most at long delays; while the evidence spans few horizons the
// mixture is shrunk towards the single best method (mixture_shrink_horizons), since errors less
// than τ apart are correlated and a few of them fit noise. Combination::softmin instead weighs the
// candidates by their own error averages. Either way the output weights are cross-faded over
// `crossfade_s`, so a change of mixture never jumps the force on the device, and a change of
// τ by more than a quarter discounts the evidence gathered over the old horizon.
//
// softmin's candidates are fixed mixtures of the four basis methods (none, first-order, kf4,
// adaptive), so a blend such as "half the first-order correction" is scored like any method.
//
// Real-time safety: after construction every member is noexcept, allocation-free and lock-free
// (fixed-size std::array / Eigen storage).

#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "telementor/predictor/motion_state.hpp"

namespace telementor::predictor {

/// How `auto` turns the candidates' recent errors into output weights.
enum class Combination : std::uint8_t {
  /// Softmin over the candidates' error averages (see softmin_temperature).
  softmin,
  /// The convex mixture of the basis methods with the least recent squared error, from the
  /// errors' cross-products (Bates & Granger's minimum-variance forecast combination).
  min_variance,
};

/// Settings of the `auto` method (RemotePredictorConfig::auto_select).
struct AutoSelectConfig {
  Combination combination = Combination::min_variance;
  /// min_variance: ridge added to the error covariance's diagonal, as a fraction of the least
  /// squared error among the candidates (≥ 0), so identical candidates (kf4 = adaptive while
  /// the switch is off) stay solvable.
  double ridge = 1e-6;
  /// min_variance: the ridge on adaptive's diagonal, in units of `ridge` (≥ 1; the others get
  /// one). adaptive is kf4 until its speed switch engages: while the two have erred identically
  /// they share the weight 1 : 1/adaptive_ridge instead of evenly, so the switch's correction
  /// carries weight only once its own errors have vouched for it. 1000: judged by leave-one-out
  /// over 10 and 1000 (tools/auto_loo.py, tools/sweep/README.md); at 10 the switch's share
  /// (about 1/11) cost short fast paths up to 1.6× kf4's error at 10 ms.
  double adaptive_ridge = 1000.0;
  /// Time constant of the error averages, s of sender time (> 0). Long: the mixture converges
  /// to the best over the recent motion; short: follows changes of motion faster but chases
  /// calm spells (a mixture leaning on the cubic after 2 s of smooth motion pays for the next
  /// burst). 6 s: the sweep's best on the recordings (tools/sweep/README.md).
  double forgetting_s = 6.0;
  /// softmin: a challenger replaces the current choice only when its error average is below
  /// (1 − hysteresis) × the current one's minus floor_mm2 (0 ≤ hysteresis < 1).
  double hysteresis = 0.05;
  /// softmin: absolute margin for the switch, mm² (≥ 0): while the hand rests every error is
  /// noise.
  double floor_mm2 = 1e-4;
  /// softmin: 0 picks the best candidate per axis; > 0 blends with weights
  /// exp(−(mse/mse_best − 1)/T), T this temperature (the relative excess error that costs a
  /// factor e of weight).
  double softmin_temperature = 0.1;
  /// Cross-fade time between choices, s (≥ 0; 0 = switch at once). 0.01: judged by
  /// leave-one-out over 0.01 and 0.03 with gate_skips_crossfade, on a corpus with the presets
  /// cut to 1.5 and 2 s (tools/auto_loo.py, tools/sweep/README.md): there the start weighs, and
  /// the mixture's targets move fast while its evidence is short. The loop's band limit
  /// (scored_band_hz) smooths what the device renders either way.
  double crossfade_s = 0.01;
  /// A candidate that the unseen-motion gate (unseen_motion_ratio) shuts leaves the output at
  /// once instead of over crossfade_s, the others keeping their proportions: the gate says its
  /// evidence does not cover the motion now, and a hold fading out over the first tens of ms
  /// of a stroke costs v·τ the whole time (hand3d cut to 2 s: 1.39 → 0.97× the best fixed
  /// method at 10–30 ms). Judged by leave-one-out with crossfade_s.
  bool gate_skips_crossfade = true;
  /// softmin: score the blends (none/first-order, none/kf4 halves) as candidates too
  /// (min_variance mixes the basis methods freely).
  bool blends = true;
  /// min_variance: the mixture is shrunk towards the single basis method with the least recent
  /// error, by k / (k + n) of the weight, k this many horizons and n the evidence's span in
  /// horizons τ (at most forgetting_s / τ) (≥ 0; 0 = no shrinkage). Why: errors less than a
  /// horizon apart are correlated, so n counts the evidence's independent scores, and a mixture
  /// fitted to a few of them is fitted to their noise. Over the first strokes of a short path
  /// the errors of kf4 and first-order looked anti-correlated (one overshoots where the other
  /// lags) and the mixture gave first-order a third of the weight for the next half second,
  /// where it erred 20× kf4 (1.29× the best fixed method at 100 ms, 1.01 with 2). After a
  /// forgetting time at 100 ms it leaves 1/31 of the weight. 2: judged by leave-one-out over 0,
  /// 1, 2 and 4 (tools/auto_loo.py, tools/sweep/README.md).
  double mixture_shrink_horizons = 2.0;
  /// Full-horizon evidence, in horizons τ of sender time, before a candidate with acceleration
  /// or jerk terms (kf4, adaptive, none+kf4) may carry weight (≥ 0). At link start the motion
  /// seen is short and often slow, where the cubic extrapolation looks best, and the error of a
  /// choice is known only τ later: a burst of fast motion then costs a kf4-sized error for τ.
  /// 0: unseen_motion_ratio guards that case without holding a short fast path on the low-order
  /// candidates for its first horizons (judged by leave-one-out, tools/sweep/README.md).
  double high_order_after_horizons = 0.0;
  /// Unseen motion: on an axis, the candidates with acceleration or jerk terms carry weight only
  /// while the correction kf4 adds to first-order over the horizon from the newest state
  /// (set_corrections) is at most this multiple of the largest such correction among the
  /// scored instants (each decaying with forgetting_s); likewise the candidates with the hold
  /// in them (none, none+first-order, none+kf4) only while first-order's correction to the hold
  /// (v·τ) is; 0 = no such gate (≥ 0). A calm stretch cannot show what a cubic extrapolation
  /// costs in a stroke unlike anything scored: a first fast stroke after a calm start (luduo_03
  /// x @ 100 ms: 329 mm with no guard) is then predicted by the low-order candidates until
  /// corrections of its size have been scored, while a smooth path whose correction grows
  /// gradually keeps kf4. Nor can a slow start, where the hold erred little, show what holding
  /// costs once the hand moves several times faster (a short fast path: 1.83 → 1.38× the best
  /// fixed method at 100 ms): first-order then stands in. The same holds for adaptive while
  /// the change its speed switch makes to kf4 is beyond this multiple of the largest scored: a
  /// switch that engaged briefly over the evidence and helped there (a short fast path at
  /// 90 ms: adaptive's error 20× kf4's in the next 100 ms, auto 1.71× the best fixed method)
  /// vouches for nothing larger; kf4 then stands in (1.71 → 1.02). Through the loop's band limit
  /// (scored_band_hz) the corrections are taken before the band. 3: judged by leave-one-out over
  /// 1.5–20 with settle_s (tools/auto_loo.py --rule real-first, tools/sweep/README.md); it
  /// failed from 10 on.
  double unseen_motion_ratio = 3.0;
  /// kf4's gate (above) allows s × unseen_motion_ratio × the largest scored correction, s the
  /// ratio of first-order's RMS error to kf4's over the evidence on that axis (when s > 1). Why:
  /// first-order's error is about the correction the motion needed and kf4's what it left, so
  /// s says how much of the corrections kf4 got right; on a smooth path where kf4 erred 4× less
  /// a stroke from rest 10× anything scored is no more unseen than a 3× one was, while on a real
  /// hand, where kf4 is no better than first-order at the delays the gate matters at, s ≈ 1
  /// leaves the gate as it was. A short path at 100 ms: 1.29 → 1.15× the best fixed method; drawing
  /// cut to 2 s 1.59 → 1.38; no recording moves. Judged by leave-one-out (tools/auto_loo.py,
  /// tools/sweep/README.md).
  bool gate_trusts_skill = true;
  /// The hold's gate (above) stays open on an axis while kf4's correction to first-order is at
  /// least this multiple c of first-order's correction to the hold, from the newest state (≥ 0;
  /// 0 = the gate always applies). Why: the gate hands an unseen speed to first-order, whose
  /// error over τ grows like the acceleration's a·τ²/2 where the hold's grows like v·τ. When the
  /// acceleration's share dwarfs the velocity's (q = kf4's correction / first-order's ≥ c), the
  /// velocity will not last the horizon: τ is long against the motion's own time scale v/a. Then
  /// nothing scored tells the two apart at this speed, and the weight they carry is split by
  /// the physics instead: first-order's share c/q, the velocity extrapolated over about
  /// 2c·|v|/|a| rather than τ (all of it at q = c, as the gate leaves it just below).
  /// At 10–100 ms this moves no short path's or cut preset's figure and the recordings' worst
  /// from 1.026 (luduo_jisuanji_02) to 1.013 (luduo_jisuanji_01); over 10–300 ms, where the
  /// hold is the best fixed method on a real hand, the recordings' worst goes from 1.888 to
  /// 1.374 (luduo_01; luduo_03 1.888 → 1.328). 3, of 0, 1, 3 and 10 (tools/auto_loo.py, tools/sweep/README.md): 1 is
  /// better on the recordings past 100 ms but worse on the short family and the cut presets at
  /// 10–100 ms (short_08 1.30 → 1.40); 10 gains less.
  double hold_gate_kf4_ratio = 3.0;
  /// Weight left to the evidence gathered over the old horizon when τ changes by more than a
  /// quarter (and 5 ms) from the horizon it was gathered over, in (0, 1]: errors over 20 ms say
  /// little about which method predicts best over 100 ms.
  double horizon_change_keep = 0.1;
  /// Predictions made from the states of the link's first settle_s s (since a reset) are not
  /// scored (≥ 0): the sender's estimator may have started with the link, and the
  /// acceleration and jerk of its first tens of ms are a transient that would weigh in the
  /// averages for a whole forgetting time. 0.1: judged by leave-one-out over 0.05–0.2 with
  /// unseen_motion_ratio. Until a settled state is τ old, the oldest settled one stands in over
  /// its shorter horizon, so the evidence starts 0.2 τ after settle_s, not τ after it.
  double settle_s = 0.1;
  /// The band limit the loop puts on the prediction (link::BandLimitedPredictor, band_limit.hpp),
  /// Hz and cycles per horizon (0 = none). The candidates are then scored through the same
  /// low-pass, so the mixture is fitted to what the loop renders: raw, a cubic extrapolation's
  /// error is mostly high-frequency, which the band removes, and a mixture fitted to raw errors
  /// leans on `none` and under-compensates the delay. Set by the link from
  /// HapticLinkConfig::prediction_bandwidth_hz / prediction_bandwidth_cycles (≥ 0).
  double scored_band_hz = 0.0;
  double scored_band_cycles = 0.0;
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

/// What each order adds over the horizon, per axis, mm (for unseen_motion_ratio): first-order's
/// prediction minus the hold's (v·τ), kf4's minus first-order's (a·τ²/2 + j·τ³/6), and
/// adaptive's minus kf4's (what the speed switch changes; 0 while it is off).
struct Corrections {
  Vec3 first_order_mm = Vec3::Zero();
  Vec3 kf4_mm = Vec3::Zero();
  Vec3 switch_mm = Vec3::Zero();
};

/// Keeps the candidates' recent errors and mixes or chooses per axis. Fed by RemotePredictor, which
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
  /// high_order_after_horizons · τ of full-horizon scores only the kLowOrder candidates count.
  /// `horizon_s` is τ (the full horizon).
  /// `raw_corrections`: the corrections in this instant's predictions before the loop's band
  /// limit, brought to the horizon τ (nullptr: taken from predicted_mm as they are), so they
  /// compare with set_corrections', which are before the band too.
  void score(const Predictions& predicted_mm, const Vec3& received_mm, double span_s, double horizon_s,
             bool full_horizon, const Corrections* raw_corrections = nullptr) noexcept;

  /// The corrections over the horizon from the newest state, for unseen_motion_ratio. Until
  /// they are set (or while one is 0) its gate stays open.
  void set_corrections(const Corrections& newest) noexcept;

  /// Updates the choice from the averages and cross-fades the output weights over dt_s.
  void update(double dt_s) noexcept;
  /// Updates the choice and moves the output weights onto it at once (no cross-fade): for a
  /// switch of method to auto, which jumps the output anyway.
  void settle() noexcept;

  /// Output weights per basis method (Method index) per axis; each axis sums to 1.
  [[nodiscard]] const std::array<Vec3, kBasisMethods>& basis_weights() const noexcept { return basis_weight_; }
  /// The chosen candidate per axis (min_variance: the basis method with the largest weight).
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
  void choose(double crossfade_step) noexcept;
  void softmin_target(int axis, const std::array<double, kCandidates>& mse, std::size_t best) noexcept;
  void min_variance_target(int axis, const std::array<double, kCandidates>& mse) noexcept;

  AutoSelectConfig config_;
  std::uint8_t initial_ = 2;
  // Bias-corrected exponential average: sum_ / weight_ per candidate and axis.
  std::array<Vec3, kCandidates> sum_{}, weight_{};
  // Bias-corrected exponential average of the basis methods' error cross-products per axis.
  std::array<Eigen::Matrix4d, 3> cross_{};
  Vec3 cross_weight_ = Vec3::Zero();
  std::array<unsigned, 3> support_{};  // min_variance: the last mixture's support per axis
  std::array<Vec3, kCandidates> target_{};  // target output weights per candidate
  std::array<Vec3, kCandidates> output_{};  // cross-faded output weights per candidate
  std::array<Vec3, kBasisMethods> basis_weight_{};
  std::array<std::uint8_t, 3> choice_{};
  std::uint64_t scored_ = 0, switches_ = 0;
  Corrections scored_correction_;  // largest |correction| scored per axis, decaying
  Corrections correction_;         // the newest state's, from set_corrections
  double full_horizon_s_ = 0.0;  // full-horizon evidence since the last reset, s
  double horizon_s_ = 0.0;       // τ of the last score
  double evidence_horizon_s_ = 0.0;  // τ the current evidence was gathered over
  double evidence_s_ = 0.0;          // the evidence's span, s (discounted with it on a change of τ)
};

}  // namespace telementor::predictor
