#pragma once
// Receive-side prediction of a remote haptic device (§3.6.2): the sender ships its
// estimated [p, v, a, j] per axis; the receiver predicts where the device is now.
// This is the contract the haptic link (jitter buffer) and the HRTC use.
//
// Real-time safety: every member except the constructor is noexcept, allocation-free and
// lock-free (fixed-size Eigen types, std::array history).

#include <Eigen/Core>
#include <cstdint>
#include <string_view>
#include <optional>

#include "telementor/predictor/motion_state.hpp"

namespace telementor::predictor {

// Vec3, StateIndex and MotionState live in motion_state.hpp (shared with the estimators).

/// Receive-side prediction methods (configurable, switchable at run time).
enum class Method : std::uint8_t {
  none,         ///< hold the last received position (the plain delayed signal)
  first_order,  ///< p + v·τ with the received velocity
  kf4,          ///< x(n+N) = A(N·T)·x(n), the 4-state jerk model (Eq. 3.48)
  adaptive,     ///< kf4, switched to p + α·τ·v_LS near fast turns (Eq. 3.49–3.50)
};

/// "none", "first-order", "kf4", "adaptive".
[[nodiscard]] std::string_view to_string(Method m) noexcept;
/// Inverse of to_string; nullopt for anything else.
[[nodiscard]] std::optional<Method> parse_method(std::string_view text) noexcept;

/// Parameters of the adaptive switch of Eq. 3.49–3.50, thesis values as defaults.
struct AdaptiveSwitchConfig {
  double speed_threshold_mm_s = 500.0;  ///< enter the adaptive state above this speed while decelerating
  double gain = 0.75;                   ///< α of Eq. 3.50, 0.5 < α < 1
  double blend_in_s = 0.02;             ///< time to blend normal → adaptive
  double blend_out_s = 0.05;            ///< time to blend adaptive → normal
  int ls_window = 10;                   ///< samples in the least-squares velocity fit (≥ 2)
};

struct RemotePredictorConfig {
  Method method = Method::adaptive;
  /// Maneuver rate α of the jerk model used in A(τ), 1/s (≥ 0; 0 = the αT → 0 limit).
  double jerk_rate_per_s = 0.0;
  AdaptiveSwitchConfig adaptive;
};

/// Predicts a remote device from its received states. Per-axis, independent axes.
class RemotePredictor {
 public:
  explicit RemotePredictor(const RemotePredictorConfig& config = {});

  /// Forgets history (link down, new session). noexcept, no allocation.
  void reset() noexcept;
  /// Switches method at run time; history is kept so the switch is seamless.
  void set_method(Method m) noexcept;
  [[nodiscard]] Method method() const noexcept;

  /// Feeds one received sample stamped with the sender's time (s, sender's clock).
  /// Samples must arrive in increasing t_s; older ones are ignored (returns false).
  bool observe(double t_s, const MotionState& state) noexcept;

  /// True once at least one sample was observed since the last reset.
  [[nodiscard]] bool ready() const noexcept;
  /// Sender time of the newest observed sample, s.
  [[nodiscard]] double last_time_s() const noexcept;

  /// The predicted state at sender time t_s (t_s ≥ last_time_s(); earlier → last state).
  [[nodiscard]] MotionState predict(double t_s) const noexcept;

  /// True while the adaptive switch is (partly) in its adaptive state, for status reports.
  [[nodiscard]] bool adaptive_active() const noexcept;

 private:
  // Implementation members (fixed-size: filters, std::array history, switch state).
};

}  // namespace telementor::predictor
