#pragma once
// The stick-on-ball scene of §4.2 with direct rendering (Eq. 4.1), the largest linear
// stiffness at a collision point (Eq. 4.5-4.6), the wrenches of Cases I and II (Eq. 4.7-4.12,
// Fig. 4.4) and the variable stiffness of Eq. 4.24.
// Units SI (m, N, N·m); frames as in freedom6s.hpp. All functions are noexcept and
// allocation-free (per-tick code).

#include <string>

#include "telementor/rendering/freedom6s.hpp"

namespace telementor::rendering {

/// The virtual stick (a capsule from the active end along the stylus) and the static ball.
struct StickOnBall {
  double stylus_length_m = 0.13;    ///< active end to free end (our choice; the thesis taps up to >75 mm out)
  double capsule_radius_m = 0.004;  ///< radius of the virtual stick
  Vec3 ball_centre_m{0.06, -0.04, 0.0};
  double ball_radius_m = 0.03;

  /// Empty if valid, else the field and what was expected.
  [[nodiscard]] std::string validate() const;
};

/// One contact of the stick with the ball.
struct Contact {
  bool touching = false;
  double depth_m = 0.0;            ///< penetration depth (> 0 when touching)
  Vec3 normal = Vec3::UnitY();     ///< unit, out of the ball, world
  Vec3 point_m = Vec3::Zero();     ///< deepest point of the stick's surface, world
  double along_m = 0.0;            ///< where on the stylus axis (from the active end), m
  Vec3 penetration_m = Vec3::Zero();  ///< d of Eq. 4.1: from the stick's point to the ball's surface
};

/// The deepest penetration of the stick (at `pose`) into the ball.
[[nodiscard]] Contact collide(const StickOnBall& scene, const Pose& pose) noexcept;

/// The device's stiffness limits at the distal-stage centre (§4.2.3).
struct StiffnessLimits {
  double linear_n_m = 1000.0;   ///< linear stiffness at the distal-stage centre
  double pitch_nm_rad = 4.0;    ///< about tool z
  double roll_nm_rad = 0.2;     ///< about tool x (the stylus)
  double yaw_nm_rad = 2.5;      ///< about tool y
  [[nodiscard]] std::string validate() const;
};

/// k_max of Eq. 4.5-4.6 for a force along `normal_tool` at `r_tool` from the control point
/// (both in the tool frame): min(linear, K_i / l_i²) over the wrist axes i, l_i the lever
/// |e_i · (r × n)| of the force about axis i (an axis with no lever sets no bound). N/m.
[[nodiscard]] double k_max(const StiffnessLimits& limits, const Vec3& r_tool, const Vec3& normal_tool) noexcept;

/// Eq. 4.7-4.12 with vectors: a contact force f at P, the active end C, the holding point H,
/// and the device's induced force q = m·a + b·v at C.
struct CaseWrenches {
  Wrench at_active_end;  ///< F_c = [f, r_CP × f]  (Eq. 4.7 / 4.10), about C
  Wrench ideal_at_holding;  ///< F_h = [f, r_HP × f] (Eq. 4.8 / 4.11), about H
  Wrench felt_at_holding;   ///< F'_h = [f - q, r_HP × f + r_CH × q] (Eq. 4.9 / 4.12), about H
};
[[nodiscard]] CaseWrenches case_wrenches(const Vec3& f_n, const Vec3& r_cp_m, const Vec3& r_ch_m, const Vec3& q_n) noexcept;

/// Case I: the collision point beyond the holding point (towards the free end); Case II:
/// between the active end and the holding point (Fig. 4.4).
enum class TapCase : unsigned char { one = 1, two = 2 };
[[nodiscard]] inline TapCase tap_case(double collision_along_m, double holding_along_m) noexcept {
  return collision_along_m > holding_along_m ? TapCase::one : TapCase::two;
}

/// Eq. 4.24: K_x = K_min + (K_max - K_min)(x - x_h)²/x_h² for x ≤ x_h, K_min beyond; x along
/// the stylus from the active end, x_h the holding point. N/m.
[[nodiscard]] double variable_stiffness(double x_m, double x_h_m, double k_min_n_m, double k_max_n_m) noexcept;

}  // namespace telementor::rendering
