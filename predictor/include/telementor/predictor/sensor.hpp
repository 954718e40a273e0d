#pragma once
// Position measurement models for haptic devices (§3.2): uniform noise, quantisation, and the
// SensAble PHANToM Omni's kinematics with its encoder resolution (Eq. 3.6, 3.10–3.14, Table 3.1).
//
// Kinematics note. Eq. 3.6 as printed uses cos θ3 in the horizontal reach
// R = L1 cos θ2 + L2 cos θ3, which is not a rigid link (link 2 would add L2 cos θ3 both across and
// up). Its own Jacobian, Eq. 3.11, and the expectations of Eq. 3.9 (which use E{sin θ3}) are those
// of R = L1 cos θ2 + L2 sin θ3: link 1 at θ2 above horizontal, link 2 at θ3 from the downward
// vertical (the zero pose of Fig. 3.2). That is the form used here:
//   x = sin θ1 (L1 cos θ2 + L2 sin θ3)
//   y = L2 − L2 cos θ3 + L1 sin θ2
//   z = −L1 + cos θ1 (L1 cos θ2 + L2 sin θ3)
// in the device frame of Fig. 3.2 (y up, z toward the user, x to the user's right; mm). Eq. 3.11 is
// then exactly ∂(x,y,z)/∂θ; Eq. 3.12 (the operating point) has typos (cos θ1 for cos θ2) and is
// simply the forward kinematics at θ.
//
// Workspace centre. The formulas put the zero pose (the inkwell) at the origin, which is at the
// edge of the workspace. OmniKinematics reports positions relative to a configurable centre pose
// (default θ = (0, 0.35, 0.35) rad: link 1 raised 20°, link 2 swung 20° forward of vertical), so
// positions are centred on the device's origin as the vendor API reports them.
//
// Real-time safety: everything except constructors is noexcept and allocation-free.

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <random>

#include "telementor/predictor/motion_state.hpp"

namespace telementor::predictor {

/// Seeded uniform noise in [−half_width, half_width]. The mapping from std::mt19937_64's
/// (standardised) output is done here, not by std::uniform_real_distribution (whose algorithm
/// differs between standard libraries), so a seed gives the same numbers everywhere.
class UniformNoise {
 public:
  /// half_width ≥ 0 (negative is treated as its magnitude).
  UniformNoise(double half_width, std::uint64_t seed) noexcept;
  /// One draw in [−half_width, half_width).
  [[nodiscard]] double operator()() noexcept;
  /// Three independent draws (one per axis).
  [[nodiscard]] Vec3 vector() noexcept;
  [[nodiscard]] double half_width() const noexcept { return half_width_; }

 private:
  double half_width_;
  std::mt19937_64 engine_;
};

/// value rounded to the nearest multiple of resolution (> 0; resolution ≤ 0 returns value).
[[nodiscard]] double quantize(double value, double resolution) noexcept;
/// Per component.
[[nodiscard]] Vec3 quantize(const Vec3& value, const Vec3& resolution) noexcept;
/// An incremental encoder's reading: resolution · floor(angle / resolution) (§3.2.1: the count
/// changes at each transition edge, so the error lies in (−Δ, 0] for a rising count).
[[nodiscard]] Vec3 encoder_reading(const Vec3& joint_rad, const Vec3& resolution_rad) noexcept;

/// Table 3.1: the Omni's joint resolutions, rad per encoder transition (θ1, θ2, θ3).
[[nodiscard]] inline Vec3 omni_joint_resolution_rad() noexcept { return {4.1120e-4, 4.0806e-4, 4.0749e-4}; }

/// Geometry of the Omni's arm.
struct OmniGeometry {
  double l1_mm = 133.35;  ///< link 1 (shoulder to elbow)
  double l2_mm = 133.35;  ///< link 2 (elbow to the gimbal centre)
  /// Joint angles (rad) of the pose reported as the origin.
  Vec3 center_joint_rad = Vec3(0.0, 0.35, 0.35);
};

/// Forward/inverse kinematics and encoder-noise propagation of the Omni's 3 positioning joints.
class OmniKinematics {
 public:
  /// Throws std::invalid_argument for non-positive or non-finite lengths or a non-finite centre.
  explicit OmniKinematics(const OmniGeometry& geometry = {});

  [[nodiscard]] const OmniGeometry& geometry() const noexcept { return geometry_; }

  /// Tip position (mm) in the frame of Fig. 3.2 whose origin is the zero pose (Eq. 3.6, corrected).
  [[nodiscard]] Vec3 forward_zero_frame(const Vec3& joint_rad) const noexcept;
  /// Tip position (mm) relative to the workspace centre (forward_zero_frame(θ) − forward_zero_frame(θc)).
  [[nodiscard]] Vec3 forward(const Vec3& joint_rad) const noexcept;
  /// Closed-form inverse of forward(): joint angles for a centre-relative position, on the
  /// Omni's branch (elbow below the line shoulder–tip, as in the zero pose). θ1 ∈ (−π, π].
  /// nullopt if the point is out of the arm's reach (|L1 − L2| ≤ distance ≤ L1 + L2 in the arm's
  /// plane), or not finite.
  [[nodiscard]] std::optional<Vec3> inverse(const Vec3& position_mm) const noexcept;

  /// A of Eq. 3.10–3.11: ∂(x, y, z)/∂(θ1, θ2, θ3), mm/rad, at joint_rad.
  [[nodiscard]] Eigen::Matrix3d jacobian(const Vec3& joint_rad) const noexcept;
  /// Eq. 3.13–3.14: covariance (mm²) of the position error when each joint's error is uniform in
  /// ±resolution_rad (variance Δ²/3), linearised at joint_rad.
  [[nodiscard]] Eigen::Matrix3d position_covariance(const Vec3& joint_rad,
                                                    const Vec3& resolution_rad = omni_joint_resolution_rad()) const noexcept;
  /// sqrt of the diagonal of position_covariance(), mm per axis.
  [[nodiscard]] Vec3 position_std_mm(const Vec3& joint_rad,
                                     const Vec3& resolution_rad = omni_joint_resolution_rad()) const noexcept;

  /// What the device reports for true joint angles: the encoder readings pushed through forward().
  [[nodiscard]] Vec3 measured_position(const Vec3& joint_rad,
                                       const Vec3& resolution_rad = omni_joint_resolution_rad()) const noexcept;

 private:
  OmniGeometry geometry_;
  Vec3 center_offset_mm_;  // forward_zero_frame(center_joint_rad)
};

}  // namespace telementor::predictor
