#pragma once
// Offline velocity/acceleration estimation of a recorded t,x,y,z track with any of the
// Chapter 3 estimators, and the §3.6.1 comparison (Table 3.4) as a library function so the
// `telementor estimate` / `estimate-bench` commands and the tests share one computation.
//
// Units: s, mm, mm/s, mm/s². Not real-time code: these functions allocate and may throw
// std::invalid_argument at setup (bad options); the per-sample filters they drive are the
// real-time ones of kalman.hpp and least_squares.hpp.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "telementor/predictor/csv.hpp"
#include "telementor/predictor/least_squares.hpp"
#include "telementor/predictor/motion_state.hpp"
#include "telementor/predictor/trajectory.hpp"

namespace telementor::predictor {

/// The estimators `telementor estimate --method` offers.
enum class EstimatorMethod : std::uint8_t {
  imm,           ///< IMM over a log-spaced bank of jerk models (imm.hpp): the default
  kf4,           ///< 4-state jerk KF, fixed σ_j
  kf4_adaptive,  ///< 4-state jerk KF, adaptive σ_j (§3.5.2)
  kf3,           ///< 3-state Singer KF, fixed σ_a
  kf3_adaptive,  ///< 3-state Singer KF, adaptive σ_a
  ls,            ///< least-squares slope over M samples (Eq. A.9 / any spacing), twice for a
  ls_adaptive,   ///< FOAW (Janabi-Sharifi's adaptive window, Eq. 3.27–3.28) at the median interval
  diff,          ///< first-order differences (v from p, a from v)
};

/// "imm", "kf4", "kf4-adaptive", "kf3", "kf3-adaptive", "ls", "ls-adaptive", "diff".
[[nodiscard]] std::string_view to_string(EstimatorMethod m) noexcept;
/// Inverse of to_string; nullopt for anything else.
[[nodiscard]] std::optional<EstimatorMethod> parse_estimator_method(std::string_view text) noexcept;
/// All methods, in the order above.
[[nodiscard]] const std::vector<EstimatorMethod>& all_estimator_methods();

/// Options of estimate_track. Unset filter parameters take the filters' tuned defaults.
struct EstimatorOptions {
  EstimatorMethod method = EstimatorMethod::imm;
  double noise_mm = 0.03;      ///< sensor Δ (uniform ±Δ): the KF's R = Δ²/3, the window's bound 2Δ
  std::size_t window = 30;     ///< M for ls (and the cap n of ls-adaptive); 2…256
  WindowFit fit = WindowFit::end_fit;  ///< ls-adaptive: end-fit or best-fit FOAW
  std::optional<double> alpha_per_s;
  std::optional<double> sigma_min;
  std::optional<double> sigma_max;
  std::optional<double> sigma_step;
  std::optional<double> sigma;  ///< σ for the fixed-σ KFs
  std::optional<double> threshold_mm;
  std::optional<double> vibration_split_hz;  ///< imm: ImmConfig::vibration_split_hz (the shadow), Hz
};

/// Estimated kinematics per input sample.
struct EstimatedTrack {
  std::vector<double> t_s;
  std::vector<MotionState> states;  ///< jerk is filled by kf4 only
};

/// Runs the chosen estimator causally over the track (times strictly increasing, any
/// spacing). Throws std::invalid_argument for options that do not fit (naming the option).
[[nodiscard]] EstimatedTrack estimate_track(const PositionTrack& track, const EstimatorOptions& options);

/// Error statistics of one estimated quantity: estimate − truth, pooled over axes and runs.
struct ErrorStats {
  double mean = 0.0;
  double std = 0.0;
  double rmse = 0.0;
  std::size_t samples = 0;
};

/// Table 3.4 of the thesis for one method (velocity mm/s, acceleration mm/s²).
struct ThesisRow {
  double velocity_mean;
  double velocity_std;
  double acceleration_mean;
  double acceleration_std;
};

/// One method's result in the §3.6.1 comparison.
struct MethodErrors {
  std::string name;  ///< e.g. "kf4-adaptive", "ls M=30"
  EstimatorOptions options;
  ErrorStats velocity;
  ErrorStats acceleration;
  std::optional<ThesisRow> thesis;  ///< the thesis' figures where it reports this method
};

/// The §3.6.1 experiment: a 2-D minimum-jerk trajectory through two via points, sampled at
/// rate_hz for its duration with uniform ±noise_mm noise, several seeds.
struct EstimateBenchConfig {
  std::vector<ViaPoint> via = default_bench_via();
  double rate_hz = 1000.0;
  double noise_mm = 0.03;
  std::vector<std::uint64_t> seeds = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
  double warmup_s = 0.05;  ///< errors from the first warmup_s of each run are left out
  /// Methods to compare; empty → imm, kf4-adaptive, kf3-adaptive, ls M=30, kf4, kf3, ls-adaptive, diff.
  std::vector<EstimatorOptions> methods;

  /// (−50,−20) → (−15,25) at 0.35 s → (20,−15) at 0.65 s → (50,25) at 1 s, z = 0 (mm): a
  /// reach inside a PHANToM Omni's workspace, peak speed ≈ 260 mm/s, peak |a| ≈ 2.4 m/s².
  static std::vector<ViaPoint> default_bench_via();
};

struct EstimateBenchResult {
  std::vector<MethodErrors> methods;
  double peak_speed_mm_s = 0.0;
  double peak_acceleration_mm_s2 = 0.0;
  std::size_t samples_per_run = 0;
};

/// Runs the comparison. Errors are taken on the moving axes (x, y) of every sample after the
/// warm-up. Throws std::invalid_argument for a bad config.
[[nodiscard]] EstimateBenchResult run_estimate_bench(const EstimateBenchConfig& config = {});

/// The generated family of `telementor estimate-family`: 3-D minimum-jerk paths through
/// random via points, sampled at 100 Hz–1 kHz with uniform ±0.01–0.1 mm noise, peak speeds
/// 50–2500 mm/s (all log-uniform), half of them with decaying 20–80 Hz vibrations on top (the
/// contact transients of Chapter 4; at most 0.3× the sampling rate so they are not aliased).
struct EstimateFamilyConfig {
  std::size_t members = 48;
  std::uint64_t seed = 2026;
  double warmup_s = 0.1;  ///< errors from the first warmup_s of each member are left out
  /// The hindsight oracle: a fixed-σ_j kf4 at every σ_j = 10^(lo + k·step), best per quantity.
  double oracle_log10_sigma_lo = 1.5;
  double oracle_log10_sigma_hi = 7.5;
  double oracle_log10_sigma_step = 0.125;
  /// Methods scored against the oracle; empty → imm and kf4-adaptive.
  std::vector<EstimatorOptions> methods;
};

/// One generated member: the truth and the noisy samples the estimators see.
struct FamilyMember {
  std::string name;  ///< "m07": index in the family
  double rate_hz = 0.0;
  double noise_mm = 0.0;
  double peak_speed_mm_s = 0.0;
  double duration_s = 0.0;
  double vibration_hz = 0.0;  ///< 0: none
  std::vector<MotionState> truth;
  PositionTrack samples;
};

/// The members of the family (deterministic in config.seed). Throws InvalidArgument on a bad config.
[[nodiscard]] std::vector<FamilyMember> generate_estimate_family(const EstimateFamilyConfig& config);

/// Velocity and acceleration errors of `estimate` against `member`'s truth on all axes,
/// samples after warmup_s.
struct TrackErrors {
  ErrorStats velocity;
  ErrorStats acceleration;
};
[[nodiscard]] TrackErrors score_track(const FamilyMember& member, const EstimatedTrack& estimate, double warmup_s);

/// One member's result: the oracle and each method's RMSE ratio to it.
struct FamilyMemberResult {
  std::string name;
  double rate_hz, noise_mm, peak_speed_mm_s, duration_s, vibration_hz;
  double oracle_velocity_rmse, oracle_velocity_sigma;          ///< mm/s, mm/s³
  double oracle_acceleration_rmse, oracle_acceleration_sigma;  ///< mm/s², mm/s³
  std::vector<double> velocity_ratio;      ///< per method: its velocity RMSE / the oracle's
  std::vector<double> acceleration_ratio;  ///< per method
};

struct EstimateFamilyResult {
  std::vector<std::string> methods;  ///< display names, in the order of the ratios
  std::vector<FamilyMemberResult> members;
};

/// The methods scored when EstimateFamilyConfig::methods is empty: imm and kf4-adaptive.
[[nodiscard]] std::vector<EstimatorOptions> default_family_methods();

/// Scores every method on every member against the hindsight-best fixed-σ kf4.
[[nodiscard]] EstimateFamilyResult run_estimate_family(const EstimateFamilyConfig& config = {});

/// The test signal of the open FOAW implementation (radarsat1/FOAW, testvelocity.py):
/// v(t) = (0.5 + sin 50t·2^−t) + (0.2 + 0.2 sin 500t·2^−t) m/s for 1 s, scaled by 1000 into mm,
/// with uniform noise in [0, 0.01) mm (their 1e−5 m) on the position.
struct FoawSignal {
  PositionTrack samples;               ///< x moves; y = z = 0 plus noise
  std::vector<double> velocity_mm_s;   ///< the true x velocity per sample
  double noise_mm = 0.005;             ///< Δ of the noise as ±Δ (the [0, 2Δ) draw less its mean)
};
/// `exact`: the position is the exact integral of v; otherwise their rectangle rule
/// p_k = p_{k−1} + v_k·T, which makes the backward difference exact up to the noise.
[[nodiscard]] FoawSignal foaw_signal(double rate_hz, bool exact, std::uint64_t seed);
/// Their score: √Σ(v̂ − v)² over the last 80% of the samples, in m/s (their units), x axis.
[[nodiscard]] double foaw_score(const FoawSignal& signal, const EstimatedTrack& estimate);

}  // namespace telementor::predictor
