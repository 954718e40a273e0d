#pragma once
// Reference hand trajectories for tests, benchmarks and simulated devices.
//
// MinimumJerkTrajectory: the Flash & Hogan (1985) minimum-jerk path through via points at given
// times (Eq. 3.29–3.30): it minimises ∫|d³p/dt³|² dt, so each segment between via points is a
// quintic, at rest (v = a = 0) at both ends, and the optimum with interior via points at fixed
// times is continuous up to the 4th derivative there (only the 5th jumps). The coefficients of all
// segments come from one linear solve (6 unknowns per segment; the three axes are independent and
// share the matrix, so they are solved as three right-hand sides of one factorisation).
//
// resample(): re-times a recorded t,x,y,z track to a uniform rate (linear or natural cubic).
//
// Construction allocates and may throw; evaluation is noexcept and allocation-free.

#include <Eigen/Core>
#include <span>
#include <vector>

#include "telementor/predictor/csv.hpp"
#include "telementor/predictor/motion_state.hpp"

namespace telementor::predictor {

/// A point the trajectory passes through at time t_s (s); position in mm.
struct ViaPoint {
  Vec3 position_mm = Vec3::Zero();
  double t_s = 0.0;
};

/// Piecewise-quintic minimum-jerk trajectory in 3-D (mm, s).
class MinimumJerkTrajectory {
 public:
  /// Needs ≥ 2 via points with finite positions and strictly increasing finite times;
  /// throws std::invalid_argument naming the offending via point (0-based) otherwise.
  explicit MinimumJerkTrajectory(std::span<const ViaPoint> via);

  [[nodiscard]] double start_time_s() const noexcept { return via_.front().t_s; }
  [[nodiscard]] double end_time_s() const noexcept { return via_.back().t_s; }
  [[nodiscard]] const std::vector<ViaPoint>& via_points() const noexcept { return via_; }

  /// Position, velocity, acceleration and jerk at t_s. Before the start / after the end the
  /// hand rests at the first / last via point (all derivatives zero). noexcept, no allocation.
  [[nodiscard]] MotionState evaluate(double t_s) const noexcept;

  /// The order-th time derivative (0..5) at t_s in mm/s^order; 0 for order > 5 (a quintic).
  /// At a via point time the segment that starts there is used (right-hand limit).
  [[nodiscard]] Vec3 derivative(double t_s, int order) const noexcept;

 private:
  // Segment index for t_s, or -1 before the start, or segments() after the end.
  [[nodiscard]] int segment_at(double t_s) const noexcept;

  std::vector<ViaPoint> via_;
  /// coefficients_[i].row(k): coefficient of u^k (u ∈ [0,1] the segment's normalised time) per axis.
  std::vector<Eigen::Matrix<double, 6, 3>> coefficients_;
};

/// How resample() interpolates between recorded samples.
enum class Interpolation {
  linear,  ///< piecewise linear: never overshoots, kinks at samples
  cubic,   ///< natural cubic spline through every sample (C² smooth)
};

/// Re-times `track` at t0 + k/rate_hz up to its last time (t0 = its first time). Needs ≥ 2
/// samples with strictly increasing times and a finite rate_hz > 0; throws std::invalid_argument.
[[nodiscard]] PositionTrack resample(const PositionTrack& track, double rate_hz, Interpolation method);

}  // namespace telementor::predictor
