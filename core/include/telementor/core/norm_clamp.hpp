#pragma once
// The one norm clamp of the device seams: hrtc::clamp_force (the 3-DOF force) and
// rendering::clamp_wrench (the 6-DOF force and torque). A vector scaled down to a norm limit,
// never an ulp over it and never a NaN. Header-only and generic over an Eigen fixed-size
// vector (norm(), allFinite(), isZero(), Zero()), so core itself needs no Eigen.
//
// Real-time safety: noexcept, no allocation.

#include <cmath>

namespace telementor::core {

/// `v` scaled to a norm of at most `limit`. Zero for a non-finite component, a non-finite or
/// non-positive limit, or a norm that overflows. Scaled, then guarded: rounding can leave the
/// scaled norm an ulp over the limit. `*clamped` is set to true when the result differs from
/// `v`, and left as it was otherwise, so one flag can gather several clamps.
template <class Vector>
[[nodiscard]] Vector clamp_norm(const Vector& v, double limit, bool* clamped = nullptr) noexcept {
  const auto zero = [&]() noexcept {
    if (clamped != nullptr && !v.isZero(0.0)) *clamped = true;
    return Vector::Zero();
  };
  if (!std::isfinite(limit) || limit <= 0.0 || !v.allFinite()) return zero();
  const double norm = v.norm();  // finite components can still overflow the norm
  if (!std::isfinite(norm)) return zero();
  if (norm <= limit) return v;
  if (clamped != nullptr) *clamped = true;
  Vector out = v * (limit / norm);
  if (const double n = out.norm(); n > limit) out *= limit / n * (1.0 - 1e-15);
  return out;
}

}  // namespace telementor::core
