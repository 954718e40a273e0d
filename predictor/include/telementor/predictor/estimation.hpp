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
#include "telementor/predictor/motion_state.hpp"
#include "telementor/predictor/trajectory.hpp"

namespace telementor::predictor {

/// The estimators `telementor estimate --method` offers.
enum class EstimatorMethod : std::uint8_t {
  kf4,           ///< 4-state jerk KF, fixed σ_j
  kf4_adaptive,  ///< 4-state jerk KF, adaptive σ_j (§3.5.2)
  kf3,           ///< 3-state Singer KF, fixed σ_a
  kf3_adaptive,  ///< 3-state Singer KF, adaptive σ_a
  ls,            ///< least-squares slope over M samples (Eq. A.9 / any spacing), twice for a
  ls_adaptive,   ///< Janabi-Sharifi adaptive window (Eq. 3.27–3.28), at the median interval
  diff,          ///< first-order differences (v from p, a from v)
};

/// "kf4", "kf4-adaptive", "kf3", "kf3-adaptive", "ls", "ls-adaptive", "diff".
[[nodiscard]] std::string_view to_string(EstimatorMethod m) noexcept;
/// Inverse of to_string; nullopt for anything else.
[[nodiscard]] std::optional<EstimatorMethod> parse_estimator_method(std::string_view text) noexcept;
/// All methods, in the order above.
[[nodiscard]] const std::vector<EstimatorMethod>& all_estimator_methods();

/// Options of estimate_track. Unset filter parameters take the filters' tuned defaults.
struct EstimatorOptions {
  EstimatorMethod method = EstimatorMethod::kf4_adaptive;
  double noise_mm = 0.03;      ///< sensor Δ (uniform ±Δ): the KF's R = Δ²/3, the window's bound 2Δ
  std::size_t window = 30;     ///< M for ls (and the cap of ls-adaptive); 2…256
  std::optional<double> alpha_per_s;
  std::optional<double> sigma_min;
  std::optional<double> sigma_max;
  std::optional<double> sigma_step;
  std::optional<double> sigma;  ///< σ for the fixed-σ KFs
  std::optional<double> threshold_mm;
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
  /// Methods to compare; empty → kf4-adaptive, kf3-adaptive, ls M=30, kf4, kf3, ls-adaptive, diff.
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

}  // namespace telementor::predictor
