#pragma once
// Sender-side estimation of the local stylus' p, v, a, j from its quantized positions.
// The servo loop depends on this interface only; the adaptive jerk-constrained 4-state
// Kalman filter (§3.5, telementor::predictor) is the production implementation, the
// finite-difference one below a baseline for comparison and for tests.
//
// Real-time safety: update() and reset() are noexcept, allocation-free and lock-free.

#include "telementor/hrtc/device.hpp"
#include "telementor/predictor/remote_predictor.hpp"

namespace telementor::hrtc {

/// Estimates the kinematic state of the local stylus, per axis.
class MotionEstimator {
 public:
  virtual ~MotionEstimator() = default;
  /// One measurement `dt_s` seconds after the previous one (dt_s ≤ 0 → first sample).
  virtual predictor::MotionState update(const Vec3& position_mm, double dt_s) noexcept = 0;
  virtual void reset() noexcept = 0;
};

/// Backward differences of successive positions, each derivative low-passed with a
/// first-order filter of time constant `smoothing_s` (0 = raw differences).
class FiniteDifferenceEstimator final : public MotionEstimator {
 public:
  explicit FiniteDifferenceEstimator(double smoothing_s = 0.005) noexcept : smoothing_s_(smoothing_s) {}
  predictor::MotionState update(const Vec3& position_mm, double dt_s) noexcept override;
  void reset() noexcept override { have_ = false; }

 private:
  double smoothing_s_;
  bool have_ = false;
  predictor::MotionState state_{};
};

}  // namespace telementor::hrtc
