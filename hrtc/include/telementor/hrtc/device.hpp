#pragma once
// Haptic devices: the seam between the servo loop and a stylus.
//
// The servo loop talks to exactly one HapticDevice per site, once per tick:
//   begin_frame(now) → read_position() → write_force(f) → end_frame()
// This mirrors the frame discipline of real haptic SDKs (OpenHaptics hdBeginFrame/
// hdEndFrame, CHAI3D cGenericHapticDevice::getPosition/setForce, libnifalcon
// FalconDevice::runIOLoop), so a real driver plugs in by subclassing HapticDevice and
// implementing the do_* hooks; see docs/devices.md.
//
// Every commanded force goes through HapticDevice::write_force, which is not virtual:
// it is the ONE place where the force is clamped to the device's limit (vector norm;
// NaN/Inf → zero), so no path can send an over-limit force to any device.
//
// Frames and units: positions in mm in the device frame (origin at the workspace
// centre, x right, y up, z towards the user, as the OMNI's base frame), forces in N.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "telementor/core/clock.hpp"
#include "telementor/predictor/csv.hpp"
#include "telementor/predictor/sensor.hpp"

namespace telementor::hrtc {

using Vec3 = Eigen::Vector3d;

/// Clamps a force vector to `limit_n` (N) by scaling its norm; any non-finite component
/// (NaN, ±Inf) or a non-finite/negative limit gives zero. Real-time safe.
[[nodiscard]] Vec3 clamp_force(const Vec3& force_n, double limit_n) noexcept;

/// An axis-aligned box in the device frame, mm.
struct Workspace {
  Vec3 min_mm{-80.0, -60.0, -35.0};  ///< OMNI nominal workspace 160 W x 120 H x 70 D mm
  Vec3 max_mm{80.0, 60.0, 35.0};
  [[nodiscard]] bool contains(const Vec3& p_mm) const noexcept {
    return (p_mm.array() >= min_mm.array()).all() && (p_mm.array() <= max_mm.array()).all();
  }
  [[nodiscard]] Vec3 clamp(const Vec3& p_mm) const noexcept { return p_mm.cwiseMax(min_mm).cwiseMin(max_mm); }
};

/// Counters every device keeps (read from any thread after the servo stops, or as a
/// torn-free snapshot of monotone counters while it runs).
struct DeviceCounters {
  std::uint64_t writes = 0;     ///< write_force calls
  std::uint64_t clamped = 0;    ///< writes whose norm exceeded the limit (scaled down)
  std::uint64_t non_finite = 0; ///< writes with NaN/Inf (zeroed)
  double max_commanded_n = 0.0; ///< largest finite norm ever asked for, N
  double max_sent_n = 0.0;      ///< largest norm ever passed to the driver, N (≤ limit)
};

/// A haptic stylus. All per-tick calls are noexcept, allocation-free and lock-free; they
/// are called from the servo thread only.
class HapticDevice {
 public:
  explicit HapticDevice(double force_limit_n) noexcept;
  virtual ~HapticDevice() = default;
  HapticDevice(const HapticDevice&) = delete;
  HapticDevice& operator=(const HapticDevice&) = delete;

  /// Starts a servo frame at `now` (servo clock). Simulated devices integrate their
  /// dynamics up to `now` here; real drivers latch encoders (hdBeginFrame).
  void begin_frame(core::Nanos now) noexcept { do_begin_frame(now); }
  /// Stylus tip position, mm, device frame, as the encoders report it (quantized).
  [[nodiscard]] Vec3 read_position() noexcept { return do_read_position(); }
  /// Commands a force, N, device frame; clamped here to force_limit_n() (the only path).
  /// Returns the force actually sent.
  Vec3 write_force(const Vec3& force_n) noexcept;
  /// Ends the frame: real drivers flush the force to the amplifiers (hdEndFrame).
  void end_frame() noexcept { do_end_frame(); }

  /// Largest force norm ever sent, N (> 0).
  [[nodiscard]] double force_limit_n() const noexcept { return force_limit_n_; }
  /// The force last sent (after the clamp), N.
  [[nodiscard]] const Vec3& last_force_n() const noexcept { return last_force_n_; }
  [[nodiscard]] const DeviceCounters& counters() const noexcept { return counters_; }
  [[nodiscard]] virtual Workspace workspace() const noexcept = 0;
  [[nodiscard]] virtual std::string_view name() const noexcept = 0;

 protected:
  // The driver seam. do_write_force receives an already clamped, finite force.
  virtual void do_begin_frame(core::Nanos now) noexcept { (void)now; }
  virtual Vec3 do_read_position() noexcept = 0;
  virtual void do_write_force(const Vec3& clamped_force_n) noexcept = 0;
  virtual void do_end_frame() noexcept {}

 private:
  double force_limit_n_;
  Vec3 last_force_n_ = Vec3::Zero();
  DeviceCounters counters_;
};

/// A force acting on a simulated stylus besides the motors (the hand holding it).
class ExternalForce {
 public:
  virtual ~ExternalForce() = default;
  /// Force on the stylus at time t_s (s, the servo clock) given its true state. N.
  /// Real-time safe.
  [[nodiscard]] virtual Vec3 force_n(double t_s, const Vec3& position_mm, const Vec3& velocity_mm_s) noexcept = 0;
};

/// How a simulated device's encoders turn the true tip position into the reported one.
/// The default is ideal; the OMNI model (IK → joint quantization → FK, Eq. 3.6 and
/// Table 3.1) plugs in here. Real-time safe.
class PositionSensor {
 public:
  virtual ~PositionSensor() = default;
  [[nodiscard]] virtual Vec3 measure(const Vec3& true_position_mm) const noexcept = 0;
};

/// A sensor that reports the true position (no quantization).
class IdealSensor final : public PositionSensor {
 public:
  [[nodiscard]] Vec3 measure(const Vec3& p) const noexcept override { return p; }
};

/// Per-axis quantization on a Cartesian grid (a linear-encoder stand-in, mm/count).
class GridSensor final : public PositionSensor {
 public:
  explicit GridSensor(Vec3 step_mm) noexcept : step_mm_(step_mm) {}
  [[nodiscard]] Vec3 measure(const Vec3& p) const noexcept override;

 private:
  Vec3 step_mm_;
};

/// The PHANToM OMNI's encoders (§3.2): the true tip position goes through the inverse
/// kinematics to joint angles, each joint is read by an incremental encoder of Table 3.1's
/// resolution, and the readings go back through the forward kinematics of Eq. 3.6 — so the
/// reported position moves in the workspace-dependent steps of a real OMNI. Device frame =
/// predictor::OmniKinematics' centre-relative frame. Points out of the arm's reach are
/// reported unquantized (and counted).
class OmniSensor final : public PositionSensor {
 public:
  explicit OmniSensor(const predictor::OmniGeometry& geometry = {},
                      Vec3 resolution_rad = predictor::omni_joint_resolution_rad());
  [[nodiscard]] Vec3 measure(const Vec3& true_position_mm) const noexcept override;
  [[nodiscard]] const predictor::OmniKinematics& kinematics() const noexcept { return kinematics_; }
  /// Uniform-error half-width Δ (mm) equivalent to the encoders at the workspace centre,
  /// the largest axis (what a filter's resolution_mm should be set to).
  [[nodiscard]] double resolution_mm() const noexcept;
  [[nodiscard]] std::uint64_t unreachable() const noexcept { return unreachable_; }

 private:
  predictor::OmniKinematics kinematics_;
  Vec3 resolution_rad_;
  mutable std::uint64_t unreachable_ = 0;
};

/// Parameters of the simulated stylus: a mass-damper per axis (device frame).
struct SimulatedDeviceConfig {
  /// Effective tip mass, kg. x, y from Table 4.3 (x_w 0.2575, y_w 0.1825); z has no
  /// measurement in the thesis: the mean of x and y (the OMNI's z is driven by the same
  /// two arm joints as x/y in combination).
  Vec3 mass_kg{0.2575, 0.1825, 0.2200};
  /// Viscous damping, kg/s (N·s/m). x, y from Table 4.3; z the mean, as above.
  Vec3 damping_kg_s{0.255, 0.190, 0.2225};
  double force_limit_n = 3.3;  ///< OMNI peak force
  Workspace workspace{};
  Vec3 start_mm = Vec3::Zero();  ///< initial tip position
  std::string name = "simulated-omni";
};

/// A simulated OMNI-like stylus: m·a = F_motor + F_hand − b·v per axis, integrated exactly
/// for a zero-order-held force (the DAC holds the force between frames), hard stops at
/// the workspace walls, position reported through a PositionSensor.
class SimulatedDevice final : public HapticDevice {
 public:
  explicit SimulatedDevice(const SimulatedDeviceConfig& config = {}, const PositionSensor* sensor = nullptr,
                           ExternalForce* hand = nullptr);

  /// Attaches the hand (or nullptr); setup only.
  void set_hand(ExternalForce* hand) noexcept { hand_ = hand; }
  /// Replaces the sensor (nullptr → ideal); setup only.
  void set_sensor(const PositionSensor* sensor) noexcept;

  /// Integrates the dynamics from the last frame to t. Called by begin_frame; public so
  /// a simulated plant can be stepped without a servo loop.
  void advance_to(core::Nanos t) noexcept;

  /// Ground truth (no quantization), for tests and logs.
  [[nodiscard]] const Vec3& true_position_mm() const noexcept { return position_mm_; }
  [[nodiscard]] const Vec3& true_velocity_mm_s() const noexcept { return velocity_mm_s_; }
  /// The hand's force during the last integrated interval, N.
  [[nodiscard]] const Vec3& last_hand_force_n() const noexcept { return hand_force_n_; }
  [[nodiscard]] const SimulatedDeviceConfig& config() const noexcept { return config_; }

  [[nodiscard]] Workspace workspace() const noexcept override { return config_.workspace; }
  [[nodiscard]] std::string_view name() const noexcept override { return config_.name; }

 protected:
  void do_begin_frame(core::Nanos now) noexcept override { advance_to(now); }
  Vec3 do_read_position() noexcept override;
  void do_write_force(const Vec3& clamped_force_n) noexcept override { motor_force_n_ = clamped_force_n; }

 private:
  SimulatedDeviceConfig config_;
  IdealSensor ideal_;
  const PositionSensor* sensor_;
  ExternalForce* hand_;
  Vec3 position_mm_;
  Vec3 velocity_mm_s_ = Vec3::Zero();
  Vec3 motor_force_n_ = Vec3::Zero();
  Vec3 hand_force_n_ = Vec3::Zero();
  core::Nanos time_{0};
  bool started_ = false;
};

/// Plays a recorded trajectory: the position at servo time t is the recording linearly
/// interpolated at (t − t_start) + first sample time; it holds the last sample after the
/// end (or loops). Forces are accepted (clamped, counted) and have no effect.
class ReplayDevice final : public HapticDevice {
 public:
  /// `track` (e.g. predictor::read_position_csv of a t,x,y,z file) in strictly increasing
  /// time; throws std::invalid_argument otherwise or when empty.
  ReplayDevice(predictor::PositionTrack track, double force_limit_n = 3.3, bool loop = false,
               std::string name = "replay");

  [[nodiscard]] Vec3 position_at(double t_s) const noexcept;  ///< recording time t_s
  [[nodiscard]] double duration_s() const noexcept;
  [[nodiscard]] Workspace workspace() const noexcept override { return workspace_; }
  [[nodiscard]] std::string_view name() const noexcept override { return name_; }

 protected:
  void do_begin_frame(core::Nanos now) noexcept override;
  Vec3 do_read_position() noexcept override { return current_mm_; }
  void do_write_force(const Vec3&) noexcept override {}

 private:
  predictor::PositionTrack track_;
  bool loop_;
  std::string name_;
  Workspace workspace_;
  core::Nanos start_{0};
  bool started_ = false;
  mutable std::size_t cursor_ = 0;  // last interpolation segment: O(1) for monotone time
  Vec3 current_mm_;
};

}  // namespace telementor::hrtc
