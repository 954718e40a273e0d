#pragma once
// Interacting-multiple-model estimator (IMM, Blom & Bar-Shalom 1988) over a bank of 4-state
// jerk models [p, v, a, j] (the Eq. 3.36 model of kalman.hpp) that differ only in σ_j, spaced
// evenly in log σ_j (by default 3e2…1e8 mm/s³, 8 models). Each sample the models' estimates are mixed
// by the Markov switching probabilities, each model predicts over dt and folds in the
// position, and the model probabilities are updated from the innovations' likelihoods; the
// output is the probability-weighted mean. Slow, smooth motion then rides the low-σ_j models
// and transients (fast reaches, decaying contact vibration) the high ones, whatever the
// sampling rate: every parameter is physical (mm/s³, 1/s, mm), none is per sample.
//
// Why IMM and not covariance matching (Mehra 1972), measured on the generated family of
// `telementor estimate-family` (ratios to the hindsight-best fixed σ_j, first 24 members): a
// single KF whose q follows the innovation's measured variance (0.05 s memory) had median
// velocity/acceleration ratios 1.76/1.91, worst 4.2/9.8: it reacts a memory too late to a
// transient, and at high rate and low noise the innovations are mostly R, so q wanders. The
// IMM's likelihoods weigh every σ_j at once: median 1.0/1.1 on the same members.
//
// Covariance form per model (symmetric 4×4, double, the axes side by side on SIMD lanes): the models stay well conditioned for the rates
// and noises a haptic sensor gives (R ≥ 1e-8 mm², dt ≤ 0.1 s), and the mixing step needs P.
//
// Units: mm, s; σ_j in mm/s³. Real-time safety: construction validates and may throw
// InvalidArgument; update/predict/state/reset are noexcept, fixed-size, allocation-free.

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>

#include "telementor/predictor/kalman.hpp"
#include "telementor/predictor/motion_state.hpp"

namespace telementor::predictor {

/// Upper bound on the number of models in an IMM bank (fixed storage).
inline constexpr int kImmMaxModels = 8;

/// Configuration of the IMM jerk-model bank. Defaults were chosen on the generated family
/// (100 Hz–1 kHz, ±0.01–0.1 mm, peak 50–2500 mm/s, with and without 20–80 Hz decaying
/// vibration): the bank reaches down to slow 100 Hz drifts (σ_j ≈ 3e2) and up to the 80 Hz
/// tremor of FOAW's test signal (σ_j ≈ 5e7); a slow switch rate keeps the agile models'
/// noise out of calm motion while their likelihood still wins within a few samples of a
/// transient. Only resolution_mm should need setting, to the sensor's Δ.
struct ImmConfig {
  /// Δ of the sensor's uniform ±Δ position error, mm; R = Δ²/3 (Eq. 3.4).
  double resolution_mm = 0.03;
  /// Decay rate α of the jerk Markov process, 1/s (as the thesis' kf4).
  double alpha_per_s = 1.0;
  /// σ_j of the calmest and the most agile model, mm/s³; the others are log-spaced between.
  double sigma_low_mm_s3 = 3.0e2;
  double sigma_high_mm_s3 = 1.0e8;
  /// Number of models in the bank, 2…kImmMaxModels. Measured against 9 over the same range
  /// (seeds 2026, 1–4, 77 and 11–15, 528 members): 9 leaves fewer over the velocity bound (24 →
  /// 17) and Table 3.4's σ lower (v 1.079 → 1.045 mm/s), but at the sender it puts one more of
  /// auto's leave-one-out trajectories over target (short_02 1.093 → 1.103) and flips the folds'
  /// choice (7 → 9 held out over), for 6–9 % more time. Raising sigma_high_mm_s3 to 3e8 (with 9)
  /// would track a sustained 80 Hz vibration at 10× FOAW's noise (their signal at ±0.05 mm,
  /// 1 kHz: 2.41 → 1.31, the best fixed σ_j 1.32, FOAW 1.91) but puts 41 members over the
  /// acceleration bound instead of 38 and 26 over the velocity bound instead of 24.
  int models = 8;
  /// Rate of leaving the current model, 1/s: the probability of a switch within dt is
  /// 1 − e^{−λ·dt}, shared evenly among the other models (the same at any sampling rate).
  double switch_rate_per_s = 0.01;
  /// Prior standard deviations at the first sample, mm/s and mm/s² (the hand may already move).
  double initial_speed_mm_s = 1.0e3;
  double initial_acceleration_mm_s2 = 3.0e4;
  /// Vibration (contact transients, 20–80 Hz, Chapter 4) against hand motion (below ~10 Hz):
  /// the bank's agile models chase a vibration late, near anti-phase, so its acceleration errs
  /// by about twice the vibration's own, and its velocity lags too. A shadow model outside the
  /// bank, whose σ_j follows the bank's (slowly up, shadow_rise_s) but stops while a vibration
  /// is seen, keeps the motion's; the output's acceleration leans on it by w = r², r the share
  /// of the bank − shadow difference above vibration_split_hz, Hz (energy averaged over
  /// vibration_window_s), and its velocity by shadow_velocity_share · w, gated (below).
  /// 0 = no shadow. Position is the bank's either way.
  ///
  /// Measured with `telementor estimate-family --seed S [--vibration-split-hz 0]` (48 members;
  /// the constants chosen on seed 2026 and seeds 1–4 and 77, seeds 11–15 looked at once,
  /// after): members over the 1.25 acceleration bound without the shadow → with it: seed 2026
  /// 16 → 3; 11–15: 17, 20, 21, 14, 19 → 3, 4, 2, 3, 3. Over the 1.10 velocity bound: 2026
  /// 7 → 1; 11–15: 7, 10, 9, 6, 8 → 1, 4, 1, 1, 0. A 10 Hz split leaves fewer over on the family
  /// but misreads real hand motion as vibration: at the sender it moves `auto`'s leave-one-out
  /// on a real recording from 1.017 to 1.101 of the best fixed method (tools/sweep/README.md);
  /// at 15 Hz that leave-one-out holds (7 of 29 over, as without the shadow; geometric mean
  /// 0.872 → 0.860). Cost: BM_Imm against BM_ImmNoShadow.
  ///
  /// The split is the bilinear one-pole prewarped to this cutoff (ImmStepModel::split_gain),
  /// so it means the same at every rate. The matched one-pole of the figures above is the
  /// analog filter only far below Nyquist: at the family's low rates (100–150 Hz, vibrations
  /// up to 0.3× the rate) it passed half of a vibration as motion, and the vibrating members
  /// there erred up to 2× the best fixed σ_j in acceleration. Over seeds 1–15 and 77 with 2026
  /// (816 members, whose misses located the cause; the 15 Hz and every time constant kept):
  /// over the acceleration bound 57 → 3, over the velocity bound 36 → 17, medians v 0.927 →
  /// 0.895 and a 0.975 → 0.967. On seeds 16–25 (480 members, run only after): 40 → 10 and
  /// 26 → 18; what is left there is mostly low-noise vibration that the bank could have
  /// tracked (the best fixed σ_j 6e6–3e7) and slow smooth paths. A 10 or 12 Hz split would
  /// leave more over the acceleration bound (18, 11), 20 Hz more over the velocity one (26).
  /// Held-out `auto` moves by ≤ 0.005 (0.836 → 0.834).
  double vibration_split_hz = 15.0;
  double vibration_window_s = 0.01;
  /// Time constants with which the shadow's log σ_j follows the bank's effective one, s: down
  /// (the bank calms) and up (the bank turns agile). Up is slow so that a vibration's onset,
  /// which turns the bank agile within a few samples, leaves the shadow calm until the
  /// detector has seen the oscillation.
  double shadow_follow_s = 0.05;
  double shadow_rise_s = 0.4;
  /// The output's velocity leans on the shadow's by share · w · ρ^¼, ρ = the bank's mean squared
  /// position residual over the shadow's (≤ 1, averaged over shadow_residual_window_s, s): a
  /// vibration buried in the noise (ρ ≈ 1) is left out of the velocity too, one that stands out
  /// (ρ ≪ 1, as on FOAW's test signal) is tracked. 0 = the bank's velocity.
  double shadow_velocity_share = 0.7;
  double shadow_residual_window_s = 0.05;

  /// Empty if valid, else the field and what is expected.
  [[nodiscard]] std::string validate() const;
  /// σ_j of model m (0 = calmest), mm/s³.
  [[nodiscard]] double sigma_mm_s3(int m) const noexcept;
  [[nodiscard]] double measurement_variance_mm2() const noexcept { return resolution_mm * resolution_mm / 3.0; }
};

/// What depends on the step length only, shared by the models and the axes: Φ and the unit-q
/// process noise, the shadow's split filter and its smoothing factors 1 − e^{−dt/τ}
/// (ImmConfig::vibration_*).
struct ImmStepModel {
  double dt_s = -1.0;  ///< < 0: not computed yet
  Eigen::Matrix4d phi = Eigen::Matrix4d::Identity();
  Eigen::Matrix4d unit_noise = Eigen::Matrix4d::Zero();  ///< Q / q
  /// The low-pass at vibration_split_hz, y_k = split_gain·(x_k + x_{k−1}) − split_feedback·y_{k−1}:
  /// the bilinear (Tustin) one-pole with its cutoff prewarped, so that its response is the
  /// analog one's at the cutoff and falls to 0 at Nyquist at any rate. A cutoff within a tenth
  /// of Nyquist or above passes everything (gain 1, feedback 0, no vibration can be told apart).
  double split_gain = 1.0;
  double split_feedback = 0.0;
  bool split_passes_all = true;
  double shadow_window = 0.0;  ///< the energies' average over vibration_window_s
  double shadow_follow = 0.0;  ///< the shadow's σ_j following the bank's down, over shadow_follow_s
  double shadow_rise = 0.0;    ///< and up, over shadow_rise_s
  double shadow_residual = 0.0;  ///< the residuals' average over shadow_residual_window_s
  /// Recomputes for dt unless it is already for dt (a step model serves one filter, so one
  /// config); the shadow's factors only when it is on. noexcept, no allocation.
  void prepare(double dt, const ImmConfig& config) noexcept;
};

namespace detail {

/// Whether ImmBank<4> runs its mixing and per-model steps on 256-bit AVX (four lanes per
/// operation) instead of SSE2 (two): true when the CPU has AVX, checked once. Both paths do
/// the same IEEE operations in the same order, so their results are bitwise the same (tested).
[[nodiscard]] bool imm_avx_available() noexcept;
/// For tests and benchmarks: banks constructed after this call use AVX only if `allowed` and
/// the CPU has it (a bank keeps the path it was built with). Setup time only.
void set_imm_avx_allowed(bool allowed) noexcept;

/// The IMM bank on L lanes at once, one axis per lane, in structure-of-arrays form: every
/// element of every model's state and (symmetric, 10-entry) covariance is an L-wide array, so
/// each step of the algorithm is one SIMD operation for all the axes (they share dt, Φ, Q and
/// the models; only the data differ). L = 4 carries x, y, z and a spare lane: one AVX register
/// where the CPU has AVX, else 2 SSE2 packets, bitwise the same results (imm_avx_available);
/// L = 1 is the single-axis filter. The arithmetic per lane is the same as a scalar bank's.
/// The likelihood weights use our own e^x (likelihood_exp in imm.cpp) rather than Eigen's, so
/// that the AVX path can repeat it four lanes wide. Cost of ImmJerkFilter3's update + predict
/// with the shadow (`predictor_bench --benchmark_filter=BM_Imm`, release, medians of 36 in
/// one run alternating with the bank alone of before): 0.78 µs at fixed steps and 0.91 µs at
/// irregular ones with AVX (the bank alone, Eigen's exp: 0.72 and 0.81); the thesis' UD filter
/// (BM_Ud<4>) took 0.42–0.44 µs in the same run. SSE2 alone: 1.03–1.23 µs (the bank alone).
/// Real-time safety: after construction, noexcept, fixed-size, allocation-free.
template <int L>
class ImmBank {
 public:
  using Lanes = Eigen::Array<double, L, 1>;
  /// Throws InvalidArgument if config.validate() fails.
  explicit ImmBank(const ImmConfig& config);
  void reset() noexcept;
  /// One sample on every lane; a non-finite z on any lane, a non-finite or negative dt: rejected,
  /// nothing changes. dt_s = 0 corrects without predicting; `step` must be prepared for dt_s.
  UpdateStatus update(const Lanes& z_mm, double dt_s, const ImmStepModel& step) noexcept;
  [[nodiscard]] bool initialized() const noexcept { return initialized_; }
  /// The combined estimate [p, v, a, j] of one lane.
  [[nodiscard]] Eigen::Vector4d state(int lane) const noexcept;
  [[nodiscard]] double probability(int lane, int m) const noexcept {
    return mu_[static_cast<std::size_t>(m)](lane);
  }
  [[nodiscard]] double effective_sigma_mm_s3(int lane) const noexcept;
  [[nodiscard]] const ImmConfig& config() const noexcept { return config_; }

 private:
  using State = std::array<Lanes, 4>;   // p, v, a, j
  using Cov = std::array<Lanes, 10>;    // upper triangle, row by row: 00 01 02 03 11 12 13 22 23 33
  friend struct ImmBankAvx;
  void start(const Lanes& z_mm) noexcept;
  void mix(double dt_s) noexcept;
  // The model probabilities from the likelihoods' exponents (less their maximum) and 1/√s;
  // then the combined estimate.
  void weigh(const std::array<Lanes, kImmMaxModels>& exponent, const std::array<Lanes, kImmMaxModels>& inv_sqrt_s,
             const Lanes& best) noexcept;
  template <class Q>
  void kf_step(State& x, Cov& P, const Q& q, const Lanes& z_mm, bool predict, const ImmStepModel& step, Lanes& nu,
               Lanes& inv_s) const noexcept;
  // After the bank's step and the shadow's (which runs with the models): the vibration weight,
  // the blended acceleration, the shadow's σ_j and its q for the next sample.
  void shadow_step(const Lanes& z_mm, bool predict, const ImmStepModel& step) noexcept;
  // Σ_m μ_m ln σ_m per lane: the bank's σ_j on a log scale (what the shadow follows).
  [[nodiscard]] Lanes mean_log_sigma() const noexcept;
  // The shadow's spectral density 2ασ² from its ln σ.
  [[nodiscard]] Lanes shadow_q(const Lanes& log_sigma) const noexcept {
    return (2.0 * config_.alpha_per_s) * (2.0 * log_sigma).exp();
  }

  ImmConfig config_;
  int models_;
  double r_;
  std::array<double, kImmMaxModels> q_{};  ///< spectral density 2ασ² per model
  std::array<double, kImmMaxModels> log_sigma_{};  ///< ln σ_j per model
  std::array<State, kImmMaxModels> x_{};
  std::array<Cov, kImmMaxModels> p_{};
  std::array<Lanes, kImmMaxModels> mu_{};
  State combined_{};
  bool initialized_ = false;
  bool avx_ = false;  ///< L = 4 on a CPU with AVX: the 256-bit path (imm_avx_available)
  // The shadow model (ImmConfig::vibration_split_hz) and its vibration detector.
  State shadow_x_{};
  Cov shadow_p_{};
  Lanes shadow_log_sigma_ = Lanes::Zero();
  Lanes shadow_q_ = Lanes::Zero();  ///< 2ασ² of shadow_log_sigma_
  Lanes split_input_ = Lanes::Zero();  ///< the split filter's previous input, mm/s²
  Lanes shadow_low_ = Lanes::Zero(), energy_high_ = Lanes::Zero(), energy_low_ = Lanes::Zero();
  Lanes vibration_weight_ = Lanes::Zero();
  Lanes residual_bank_ = Lanes::Zero(), residual_shadow_ = Lanes::Zero();  ///< mean squared, mm²
};

extern template class ImmBank<1>;
extern template class ImmBank<4>;

}  // namespace detail

/// The IMM bank for one Cartesian axis.
class ImmJerkFilter {
 public:
  /// Throws InvalidArgument if config.validate() fails (setup time only).
  explicit ImmJerkFilter(const ImmConfig& config = {});

  /// Forgets all samples; model probabilities restart uniform.
  void reset() noexcept;
  /// Folds in a position z_mm taken dt_s after the previous sample (ignored for the first).
  /// dt_s = 0 after the first sample corrects without predicting.
  UpdateStatus update(double z_mm, double dt_s) noexcept;

  [[nodiscard]] bool initialized() const noexcept { return bank_.initialized(); }
  /// The combined estimate [p, v, a, j], mm, mm/s, mm/s², mm/s³.
  [[nodiscard]] const Eigen::Vector4d& state() const noexcept { return combined_; }
  /// The combined estimate extrapolated horizon_s ahead (≥ 0), state unchanged.
  [[nodiscard]] Eigen::Vector4d predict(double horizon_s) const noexcept;
  /// Probability of model m (0 = calmest).
  [[nodiscard]] double probability(int m) const noexcept { return bank_.probability(0, m); }
  /// exp(Σ μ_m ln σ_m): the σ_j the bank currently behaves like, mm/s³.
  [[nodiscard]] double effective_sigma_mm_s3() const noexcept { return bank_.effective_sigma_mm_s3(0); }
  [[nodiscard]] const ImmConfig& config() const noexcept { return bank_.config(); }

 private:
  detail::ImmBank<1> bank_;
  ImmStepModel model_;
  Eigen::Vector4d combined_ = Eigen::Vector4d::Zero();
};

/// Three IMM banks (x, y, z), run side by side on SIMD lanes with one step model per dt; the
/// same interface as KinematicKalmanFilter3 so the sender and the tools can take either.
/// Each axis' result is what a single-axis ImmJerkFilter would give on that axis.
class ImmJerkFilter3 {
 public:
  /// Throws InvalidArgument on a bad config.
  explicit ImmJerkFilter3(const ImmConfig& config = {});
  void reset() noexcept;
  /// One 3-D sample dt_s after the previous. A non-finite coordinate rejects the whole sample
  /// (no axis changes): a position with a bad coordinate is not a position.
  UpdateStatus update(const Eigen::Vector3d& z_mm, double dt_s) noexcept;
  /// The combined estimate now (device frame).
  [[nodiscard]] MotionState state() const noexcept;
  /// The estimate extrapolated horizon_s ahead, state unchanged.
  [[nodiscard]] MotionState predict(double horizon_s) const noexcept;
  [[nodiscard]] bool initialized() const noexcept { return bank_.initialized(); }
  /// Per axis (0 = x): the σ_j the axis' bank behaves like, mm/s³, and model m's probability.
  [[nodiscard]] double effective_sigma_mm_s3(int axis) const noexcept { return bank_.effective_sigma_mm_s3(axis); }
  [[nodiscard]] double probability(int axis, int m) const noexcept { return bank_.probability(axis, m); }
  [[nodiscard]] const ImmConfig& config() const noexcept { return bank_.config(); }

 private:
  detail::ImmBank<4> bank_;  // lanes x, y, z and a spare that mirrors x
  ImmStepModel model_;
};

}  // namespace telementor::predictor
