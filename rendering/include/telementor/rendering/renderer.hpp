#pragma once
// The per-tick 6-DOF rendering of Chapter 4: the stick-on-ball scene, the collision, the
// wrench at the fixed control point (h = 0), the k_max bound, and the three compensations of
// §4.4 (plus none), selectable at run time.
//
// Real-time safety: construction validates and may throw InvalidArgument; set_method,
// set_stiffness, reset and tick are noexcept, fixed-size and allocation-free.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "telementor/predictor/kalman.hpp"
#include "telementor/rendering/freedom6s.hpp"
#include "telementor/rendering/scene.hpp"

namespace telementor::rendering {

/// The compensations of §4.4.
enum class Method : std::uint8_t {
  none,                ///< Eq. 4.1 rendered at the control point as is
  direct,              ///< Eq. 4.22: + (m·a + b·v) while the depth grows, + Joint 0 gravity
  fixed_origin,        ///< Eq. 4.23: in Case II the desired F_h is written at the control point
  variable_stiffness,  ///< Eq. 4.24: stiffness along the stylus from holding and collision points
};
inline constexpr Method kMethods[] = {Method::none, Method::direct, Method::fixed_origin, Method::variable_stiffness};
/// "none", "direct", "fixed-origin", "variable-stiffness".
[[nodiscard]] std::string_view to_string(Method m) noexcept;
[[nodiscard]] std::optional<Method> parse_method(std::string_view name) noexcept;
/// "none, direct, fixed-origin or variable-stiffness" (for messages).
[[nodiscard]] std::string method_list();

/// What the compensations know about the device (identified, not the simulator's truth).
struct Compensation {
  /// m of Eq. 4.22 per world axis, kg (default: Table 4.3; z as x, see Freedom6SParams).
  Vec3 mass_kg{0.2575, 0.1825, 0.2575};
  /// b of Eq. 4.22 per world axis, N·s/m.
  Vec3 damping_n_s_m{0.255, 0.190, 0.255};
  /// Joint 0's gravity compensation of the direct method: 0.35 sin θ0 N·m (§4.4.1, lowered
  /// from the identified 0.3855 against sluggishness).
  double gravity_nm = 0.35;
  /// K_max/K_min of Eq. 4.24 at and below `ratio_switch_n_m` (0.1-0.3 N/mm: 2.0) and above it
  /// (0.4-0.6 N/mm: 2.25). K_max is the stiffness level, K_min = level / ratio.
  double ratio_low = 2.0;
  double ratio_high = 2.25;
  double ratio_switch_n_m = 350.0;
  /// The Chapter 3 4-state filter that gives a and v from the quantized position (mm inside).
  predictor::JerkFilterConfig filter = default_filter();

  [[nodiscard]] static predictor::JerkFilterConfig default_filter() {
    predictor::JerkFilterConfig f;
    f.resolution_mm = 0.001;  // ±Δ of a 0.002 mm quantum
    return f;
  }
  [[nodiscard]] std::string validate() const;
};

struct RendererConfig {
  StickOnBall scene;
  StiffnessLimits limits;
  Compensation compensation;
  [[nodiscard]] std::string validate() const;
};

/// What the servo hands the renderer each tick (all from the device, none from truth).
struct TickInput {
  Pose pose;                      ///< the encoders' pose
  Joints joints = Joints::Zero(); ///< the encoders' joint angles
  Twist twist;                    ///< the driver's twist (the angular part is used)
  double holding_along_m = 0.0;   ///< the measured holding point along the stylus
  double dt_s = 1e-3;             ///< since the previous tick
};

/// The input of one tick as `device` reports it this frame (after begin_frame): its pose,
/// joints and twist, with the measured holding point and the time since the last tick.
/// noexcept, allocation-free.
[[nodiscard]] TickInput read_input(SixDofDevice& device, double holding_along_m, double dt_s) noexcept;

/// What one tick decided.
struct TickOutput {
  Wrench wrench_tool;               ///< at the control point, tool frame: write_wrench's argument
  Joints extra_joint_torque_nm = Joints::Zero();
  Contact contact;
  TapCase tap_case = TapCase::one;
  double k_commanded_n_m = 0.0;     ///< stiffness used this tick (after the k_max bound)
  double k_max_n_m = 0.0;           ///< Eq. 4.5-4.6 at the collision point
  bool k_clamped = false;           ///< the wanted stiffness exceeded k_max
  bool compensating = false;        ///< the direct method's term was added
  Vec3 velocity_m_s = Vec3::Zero(); ///< the filter's estimate at C, world
  Vec3 acceleration_m_s2 = Vec3::Zero();
};

struct RendererCounters {
  std::uint64_t ticks = 0;
  std::uint64_t contact_ticks = 0;
  std::uint64_t k_clamps = 0;  ///< contact ticks whose stiffness was bounded by k_max
};

class Renderer {
 public:
  /// Throws InvalidArgument naming the field if config.validate() fails.
  explicit Renderer(const RendererConfig& config);
  void set_method(Method m) noexcept { method_ = m; }
  [[nodiscard]] Method method() const noexcept { return method_; }
  /// The stiffness level k of Eq. 4.1, N/m. Refused (false, level unchanged) unless finite, > 0
  /// and at most the device's linear stiffness limit.
  bool set_stiffness(double k_n_m) noexcept;
  [[nodiscard]] double stiffness() const noexcept { return k_; }
  /// Moves the ball's centre (world, m, finite): the live session puts the ball under each
  /// scripted tap. noexcept.
  void set_ball_centre(const Vec3& centre_m) noexcept { config_.scene.ball_centre_m = centre_m; }
  /// Forgets the filter's state (a new session or tap).
  void reset() noexcept;
  [[nodiscard]] TickOutput tick(const TickInput& in) noexcept;
  [[nodiscard]] const RendererCounters& counters() const noexcept { return counters_; }
  [[nodiscard]] const RendererConfig& config() const noexcept { return config_; }

 private:
  RendererConfig config_;
  predictor::JerkKalmanFilter3 filter_;
  Method method_ = Method::none;
  double k_ = 100.0;
  RendererCounters counters_;
};

}  // namespace telementor::rendering
