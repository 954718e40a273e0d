#pragma once
// The 6-DOF device of Chapter 4: a seam in the style of hrtc::HapticDevice (read a pose and
// its twist, write a wrench; the one clamp in a non-virtual method) and a simulated MPB
// Freedom6S behind it.
//
// Frames and units (SI inside rendering/: m, s, N, N·m, rad; the servo seam of hrtc uses mm,
// this component follows the thesis' SI tables):
//  * world w: origin at the workspace centre, x right, y up, z towards the user;
//  * tool t: origin at the control point, the centre of the distal stage (the active end,
//    h = 0, §4.2.2); x along the stylus towards its free end, y up and z = x × y at home.
// At home (all joints 0) the two coincide. Joints: θ0, θ1, θ2 place the distal-stage centre
// (the thesis gives no ξ0–ξ2, "lengthy expressions": here each is a lever of `arm_m` whose
// axis is orthogonal to the world axis it moves, z, x and y: exact to first order about
// home, where the thesis identified the device, §4.3.2); θ3, θ4, θ5 are the wrist, whose
// orientation R = R_y(θ3)·R_z(θ5)·R_x(θ4) gives exactly the angular columns of Eq. 4.3.
//
// Real-time safety: every per-tick member is noexcept, fixed-size and allocation-free.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <string_view>

#include "telementor/core/clock.hpp"

namespace telementor::rendering {

using Vec3 = Eigen::Vector3d;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat3 = Eigen::Matrix3d;
using Mat6 = Eigen::Matrix<double, 6, 6>;
/// Joint vector θ0..θ5 (rad) or joint torques (N·m).
using Joints = Vec6;

/// A force and a torque acting about one point, in one frame (N, N·m).
struct Wrench {
  Vec3 force_n = Vec3::Zero();
  Vec3 torque_nm = Vec3::Zero();
  [[nodiscard]] Vec6 stacked() const noexcept {
    Vec6 v;
    v << force_n, torque_nm;
    return v;
  }
};

/// Pose of the tool frame: the control point's position (world, m) and R = world_from_tool.
struct Pose {
  Vec3 position_m = Vec3::Zero();
  Mat3 rotation = Mat3::Identity();
  /// The stylus axis (tool x) in world.
  [[nodiscard]] Vec3 axis() const noexcept { return rotation.col(0); }
};

/// Linear velocity of the control point and angular velocity, world frame (m/s, rad/s).
struct Twist {
  Vec3 linear_m_s = Vec3::Zero();
  Vec3 angular_rad_s = Vec3::Zero();
};

/// Wrist orientation for joint angles θ3, θ4, θ5 (world_from_tool): R_y(θ3)·R_z(θ5)·R_x(θ4).
[[nodiscard]] Mat3 wrist_rotation(double theta3, double theta4, double theta5) noexcept;
/// θ3, θ4, θ5 of a wrist rotation (inverse of wrist_rotation for |θ5| < π/2).
[[nodiscard]] Vec3 wrist_angles(const Mat3& rotation) noexcept;

/// Kinematic constants of the device (m).
struct Kinematics {
  /// Lever of joints 0, 1, 2 to the distal-stage centre at home: 0.2 m for joints 1 and 2
  /// (§4.3.2, "this distance is 0.2 m for both Joint 1 and 2"); joint 0's is not given,
  /// taken equal.
  Vec3 arm_m{0.2, 0.2, 0.2};
};

/// Forward kinematics: the tool-frame pose for joint angles θ.
[[nodiscard]] Pose forward_kinematics(const Kinematics& k, const Joints& theta) noexcept;
/// Inverse kinematics of forward_kinematics (within |θ| < π/2 for joints 0–2).
[[nodiscard]] Joints inverse_kinematics(const Kinematics& k, const Pose& pose) noexcept;

/// The body Jacobian J^b(θ) of Eq. 4.3 for a control point `h_m` along the stylus from the
/// active end: rows (v; ω) of the control point in the tool frame, columns joints 0..5.
/// The wrist columns are those of Eq. 4.3 with one sign taken from the rigid-body relation
/// v = ω × (h x̂): row 6 of column 4 is −cos θ5 sin θ4 (the thesis prints +, which contradicts
/// its own row 2, −h cos θ5 sin θ4 = h ω_z). At h = 0 this is Eq. 4.4.
[[nodiscard]] Mat6 body_jacobian(const Kinematics& k, const Joints& theta, double h_m) noexcept;

/// The largest force/torque the seam lets through.
struct WrenchLimits {
  /// Force norm at the control point, N. The thesis gives none; 2.5 N is the Freedom6S
  /// peak force as MPB lists it (a config field: set your device's).
  double force_n = 2.5;
  /// Torque norm about the control point, N·m (our choice, config field).
  double torque_nm = 0.25;
};

/// Counters of the seam (read after the loop, or as monotone snapshots).
struct WrenchCounters {
  std::uint64_t writes = 0;
  std::uint64_t clamped = 0;     ///< writes whose force or torque norm exceeded its limit
  std::uint64_t non_finite = 0;  ///< writes with NaN/Inf (zeroed)
};

/// Clamps each of force and torque to its norm limit; non-finite → zero. Real-time safe.
[[nodiscard]] Wrench clamp_wrench(const Wrench& w, const WrenchLimits& limits, bool* clamped = nullptr,
                                  bool* non_finite = nullptr) noexcept;

/// A 6-DOF impedance device. Per tick: begin_frame(now) → read_pose/read_joints/read_twist →
/// write_wrench → end_frame. All calls noexcept, allocation-free, servo thread only.
class SixDofDevice {
 public:
  explicit SixDofDevice(const WrenchLimits& limits) noexcept : limits_(limits) {}
  virtual ~SixDofDevice() = default;
  SixDofDevice(const SixDofDevice&) = delete;
  SixDofDevice& operator=(const SixDofDevice&) = delete;

  void begin_frame(core::Nanos now) noexcept { do_begin_frame(now); }
  /// The tool pose as the encoders report it (quantized).
  [[nodiscard]] Pose read_pose() noexcept { return do_read_pose(); }
  /// Joint angles as the encoders report them, rad.
  [[nodiscard]] Joints read_joints() noexcept { return do_read_joints(); }
  /// The driver's twist: difference of the last two reported poses over the frame time.
  [[nodiscard]] Twist read_twist() noexcept { return do_read_twist(); }
  /// Commands a wrench at the control point in the tool frame (Eq. 4.2 turns it into joint
  /// torques) plus extra joint torques (Joint 0's gravity compensation, §4.4.1). The wrench is
  /// clamped here, the only path to the motors; returns what was sent.
  Wrench write_wrench(const Wrench& at_control_point_tool, const Joints& extra_joint_torque_nm) noexcept;
  void end_frame() noexcept { do_end_frame(); }

  [[nodiscard]] const WrenchLimits& limits() const noexcept { return limits_; }
  [[nodiscard]] const WrenchCounters& counters() const noexcept { return counters_; }
  [[nodiscard]] const Wrench& last_wrench() const noexcept { return last_; }
  [[nodiscard]] virtual std::string_view name() const noexcept = 0;

 protected:
  virtual void do_begin_frame(core::Nanos now) noexcept { (void)now; }
  virtual Pose do_read_pose() noexcept = 0;
  virtual Joints do_read_joints() noexcept = 0;
  virtual Twist do_read_twist() noexcept = 0;
  /// Receives an already clamped, finite wrench.
  virtual void do_write_wrench(const Wrench& clamped, const Joints& extra_joint_torque_nm) noexcept = 0;
  virtual void do_end_frame() noexcept {}

 private:
  WrenchLimits limits_;
  WrenchCounters counters_;
  Wrench last_;
};

/// Dynamic parameters of the simulated Freedom6S (SI). Defaults: Table 4.3 as printed for x
/// and y, Eq. 4.14 for Joint 0; the rest (z, the wrist) are our choices, see each field.
struct Freedom6SParams {
  Kinematics kinematics;
  /// Effective mass at the distal-stage centre, kg: x_w 0.2575, y_w 0.1825 (Table 4.3); z is
  /// not identified in the thesis (Joint 0 is gravity-dominated), taken as x's.
  Vec3 mass_kg{0.2575, 0.1825, 0.2575};
  /// Viscous damping, N·s/m: 0.255, 0.190 (Table 4.3); z as x.
  Vec3 damping_n_s_m{0.255, 0.190, 0.255};
  /// Coulomb friction, N: 0.02, 0.035 (Table 4.3 as printed); z as x.
  Vec3 coulomb_n{0.02, 0.035, 0.02};
  /// Inherent stiffness, N/m: 7.2, 8.5 (Table 4.3, 0.0072 and 0.0085 N/mm); z as x.
  Vec3 spring_n_m{7.2, 8.5, 7.2};
  /// Joint 0's gravity torque G0 sin θ0, N·m (Eq. 4.14, 0.3855).
  double gravity_g0_nm = 0.3855;
  /// Rotational inertia of stylus + wrist about the control point, tool axes (roll, yaw,
  /// pitch), kg·m². Not in the thesis: a 20 g, 0.13 m stylus pivoted at one end has
  /// m L²/3 ≈ 1.1e-4 about yaw and pitch; roll: the roll stage itself, 5e-6.
  Vec3 rot_inertia_kg_m2{5.0e-6, 1.1e-4, 1.1e-4};
  /// Rotational damping of the wrist, N·m·s/rad (our choice: small, tendon-driven).
  Vec3 rot_damping_nm_s{1.0e-5, 2.0e-4, 2.0e-4};
  /// Encoder quantum of the reported position per axis, m (0.002 mm, our choice near the
  /// Freedom6S' listed resolution).
  double position_quantum_m = 2.0e-6;
  /// Quantum of the reported wrist angles, rad (our choice).
  double angle_quantum_rad = 1.0e-4;
  /// Integration step of the simulation, s (10 steps per 1 kHz tick).
  double sim_step_s = 1.0e-4;
  WrenchLimits limits;

  /// Empty if valid, else the field and what was expected.
  [[nodiscard]] std::string validate() const;
};

/// A force on the simulated stylus besides the motors (the hand), as a wrench about the
/// control point in world. Real-time safe.
class StylusLoad {
 public:
  virtual ~StylusLoad() = default;
  /// `pose`/`twist` are the true state at time t_s.
  [[nodiscard]] virtual Wrench wrench_at_control_point(double t_s, const Pose& pose, const Twist& twist) noexcept = 0;
};

/// The simulated Freedom6S: rigid-body dynamics at the distal-stage centre with the effective
/// mass, damping, Coulomb friction (smoothed over 1 mm/s) and spring per world axis, the
/// wrist's rotational inertia and damping, Joint 0's gravity, the motors' joint torques
/// τ = Jᵀ F held over each frame, and quantized encoders.
class SimulatedFreedom6S final : public SixDofDevice {
 public:
  /// Throws InvalidArgument if params.validate() fails.
  explicit SimulatedFreedom6S(const Freedom6SParams& params, const Pose& start = {});
  /// Sets the true state (setup, or between taps).
  void reset(const Pose& pose, const Twist& twist, core::Nanos now) noexcept;
  void set_load(StylusLoad* load) noexcept { load_ = load; }
  [[nodiscard]] const Pose& true_pose() const noexcept { return pose_; }
  [[nodiscard]] const Twist& true_twist() const noexcept { return twist_; }
  /// The joint torques last applied (motors + extra), N·m.
  [[nodiscard]] const Joints& joint_torques() const noexcept { return tau_; }
  [[nodiscard]] const Freedom6SParams& params() const noexcept { return p_; }
  [[nodiscard]] std::string_view name() const noexcept override { return "simulated-freedom6s"; }
  /// Advances the true state by dt (used by do_begin_frame; public for the tests).
  void step(double dt_s) noexcept;

 private:
  void do_begin_frame(core::Nanos now) noexcept override;
  Pose do_read_pose() noexcept override { return measured_; }
  Joints do_read_joints() noexcept override;
  Twist do_read_twist() noexcept override { return measured_twist_; }
  void do_write_wrench(const Wrench& clamped, const Joints& extra) noexcept override;
  void latch() noexcept;

  Freedom6SParams p_;
  Pose pose_;
  Twist twist_;
  Pose measured_;
  Pose previous_measured_;
  Twist measured_twist_;
  Joints tau_ = Joints::Zero();
  Wrench motor_world_;  ///< Jᵀ-mapped motor torques as a wrench about the control point, world
  StylusLoad* load_ = nullptr;
  double t_s_ = 0.0;
  double frame_dt_s_ = 1e-3;
  bool started_ = false;
};

}  // namespace telementor::rendering
