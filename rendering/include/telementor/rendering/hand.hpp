#pragma once
// The simulated user's hand of Chapter 4, one for the study (`simulate_tap`, simulated time)
// and the live session (`LiveSession`, a wall-clock 1 kHz loop): a pinch grasp at the holding
// point following a planned straight, accelerating descent onto the ball, and the plan of one
// tap (how long before contact it starts, from what speed, how far it descends).
//
// Units SI (m, s, N, N·m); frames as in freedom6s.hpp. Real-time safety: PinchHand's members
// are noexcept, fixed-size and allocation-free (the device calls it inside its step).

#include "telementor/rendering/freedom6s.hpp"
#include "telementor/rendering/scene.hpp"

namespace telementor::rendering {

/// A pinch grasp: spring-dampers between the hand's intended motion and the stylus at the
/// holding point (translation) and about it (rotation).
struct HandImpedance {
  double stiffness_n_m = 400.0;
  double damping_n_s_m = 3.0;
  double rot_stiffness_nm_rad = 0.3;
  double rot_damping_nm_s_rad = 0.006;
};

/// One tap's descent: the plan starts `lead_s` before the planned contact at speed
/// `start_velocity_m_s` and accelerates; it has descended `descent_m` at contact. The lead is
/// 50 ms, shortened when the acceleration would otherwise start it below half the incoming
/// speed.
struct TapPlan {
  double lead_s = 0.05;
  double start_velocity_m_s = 0.0;
  double acceleration_m_s2 = 0.0;
  double descent_m = 0.0;
};
/// The plan that meets the ball at `velocity_m_s` with `acceleration_m_s2` (both > 0).
[[nodiscard]] TapPlan plan_tap(double velocity_m_s, double acceleration_m_s2) noexcept;
/// Where the ball's centre goes so that the stick, starting at home (the identity pose) on
/// `plan`, first touches it at `collision_m` along the stylus when the plan reaches contact.
[[nodiscard]] Vec3 ball_under_tap(const StickOnBall& scene, const TapPlan& plan, double collision_m) noexcept;

/// The hand as a load on the simulated stylus. Before contact the plan already carries the
/// force the device's own mass, damping, friction and spring ask for (the user has adapted to
/// them, §4.3.1), so the approach is steady; the first 50 ms after contact are shorter than a
/// voluntary reaction, so the plan does not change. A plan with no speed and no acceleration
/// holds the stylus still at home.
class PinchHand final : public StylusLoad {
 public:
  /// `device` must outlive the hand. The plan starts at device time `start_s`.
  PinchHand(const HandImpedance& impedance, double holding_m, const Freedom6SParams& device, double start_velocity_m_s,
            double acceleration_m_s2, double start_s = 0.0) noexcept
      : imp_(impedance), holding_m_(holding_m), dev_(device), v0_(start_velocity_m_s), a_(acceleration_m_s2), t0_(start_s) {}

  /// A new plan from device time `start_s` (a tap: plan.start_velocity_m_s and its
  /// acceleration; a hold: both 0). noexcept.
  void replan(double holding_m, double start_velocity_m_s, double acceleration_m_s2, double start_s) noexcept {
    holding_m_ = holding_m;
    v0_ = start_velocity_m_s;
    a_ = acceleration_m_s2;
    t0_ = start_s;
  }
  void set_impedance(const HandImpedance& impedance) noexcept { imp_ = impedance; }

  Wrench wrench_at_control_point(double t_s, const Pose& pose, const Twist& twist) noexcept override;
  /// The wrench the hand applied to the stylus at the holding point (world), at the last call.
  [[nodiscard]] const Wrench& grasp() const noexcept { return last_; }
  [[nodiscard]] double holding_m() const noexcept { return holding_m_; }

 private:
  HandImpedance imp_;
  double holding_m_;
  const Freedom6SParams& dev_;
  double v0_, a_, t0_;
  Wrench last_;
};

}  // namespace telementor::rendering
