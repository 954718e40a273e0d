#pragma once
// One site assembled from its configuration: the device (with its sensor and, when
// simulated, the hand holding it), the sender-side estimator, the controller and the
// servo loop, plus the position log that pair uses to compare the two sites.
// Setup code: constructors allocate and throw; the parts they build are real-time safe.

#include <atomic>
#include <cstdio>
#include <memory>
#include <string>
#include <thread>

#include "telementor/hrtc/config.hpp"
#include "telementor/hrtc/servo.hpp"

namespace telementor::hrtc {

/// The simulated encoders named by device.sensor ("omni", "ideal", "grid").
[[nodiscard]] std::unique_ptr<PositionSensor> make_sensor(const DeviceSection& device);
/// The sender-side estimator named by servo.estimator ("imm": the IMM bank of jerk models,
/// the default; "kf4": the thesis' adaptive jerk-constrained 4-state Kalman filter; both with
/// resolution_mm set to the sensor's Δ; "finite-difference").
[[nodiscard]] std::unique_ptr<MotionEstimator> make_estimator(const HrtcConfig& config, const PositionSensor& sensor);
/// The reference path of the hand (script, or a rest point for a passive hand); nullptr
/// when the hand mode is none.
[[nodiscard]] std::shared_ptr<const ReferencePath> make_hand_path(const HrtcConfig& config);

/// Writes t,x,y,z,fx,fy,fz,status,envelope,remote_x,remote_y,remote_z,playout_ms,delay_ms lines
/// (s on `log_clock`, mm, N, LinkStatus as 0/1/2, 0…1, the remote state the controller tracked
/// mm, the playout delay T_d^max behind it ms, the measured one-way delay ms; README "Log
/// files" documents each) of the stylus from the servo thread without blocking
/// it: on_tick pushes into a lock-free SPSC ring, a writer thread drains it to the file.
/// Samples that find the ring full are counted, never waited for.
class PositionLog final : public TickObserver {
 public:
  /// Opens `path` (throws std::runtime_error naming it); logs one tick in `every_n`.
  /// Times are written on `log_clock` (the host monotonic clock for pair), s.
  PositionLog(const std::string& path, int every_n, const core::Clock& log_clock);
  ~PositionLog() override;
  void on_tick(const TickState& tick) noexcept override;
  /// Drains what is left and closes the file (idempotent).
  void close();
  [[nodiscard]] std::uint64_t dropped() const noexcept { return dropped_.load(std::memory_order_relaxed); }
  [[nodiscard]] std::uint64_t written() const noexcept { return written_.load(std::memory_order_relaxed); }

 private:
  struct Ring;  // boost::lockfree::spsc_queue, kept out of the header
  void drain();
  std::FILE* file_ = nullptr;
  int every_n_;
  const core::Clock& clock_;
  std::unique_ptr<Ring> ring_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> dropped_{0};
  std::atomic<std::uint64_t> written_{0};
  std::thread writer_;
};

/// The servo side of one site.
class Site {
 public:
  /// Builds everything the config names; `link` and `observer` must outlive the Site.
  Site(const HrtcConfig& config, link::RemoteLink& link, TickObserver* observer = nullptr);

  [[nodiscard]] ServoLoop& loop() noexcept { return *loop_; }
  [[nodiscard]] Controller& controller() noexcept { return *controller_; }
  [[nodiscard]] PassivityController& passivity() noexcept { return *passivity_; }
  [[nodiscard]] const OscillationDetector& oscillation() const noexcept { return *oscillation_; }
  [[nodiscard]] HapticDevice& device() noexcept { return *device_; }
  /// The simulated device, or nullptr for other devices.
  [[nodiscard]] SimulatedDevice* simulated() noexcept { return simulated_; }
  [[nodiscard]] const HrtcConfig& config() const noexcept { return config_; }

 private:
  HrtcConfig config_;
  std::unique_ptr<PositionSensor> sensor_;
  std::unique_ptr<Hand> hand_;
  std::unique_ptr<HapticDevice> device_;
  SimulatedDevice* simulated_ = nullptr;
  std::unique_ptr<MotionEstimator> estimator_;
  std::unique_ptr<Controller> controller_;
  std::unique_ptr<PassivityController> passivity_;
  std::unique_ptr<OscillationDetector> oscillation_;
  std::unique_ptr<ServoLoop> loop_;
};

}  // namespace telementor::hrtc
