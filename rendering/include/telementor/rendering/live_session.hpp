#pragma once
// The live 6-DOF session's loop body: the simulated Freedom6S, the renderer with its method
// switchable between ticks, and a scripted hand that taps the ball over and over, Case I and
// Case II in turn, with the study's hand (hand.hpp) and the study's draws of each tap
// (study.hpp: the incoming velocity, acceleration and collision point of a seeded user).
//
// Each tap is the study's tap (simulate_tap): the device starts at home on the tap's plan
// and the ball is placed under the tap's collision point; after `press` in contact the hand
// lifts (the device is put back at home, at rest, held still above the ball) until the next
// tap. One servo tick per tick() call, at session time `now`: the caller owns the clock (a
// wall-clock 1 kHz thread in `telementor render-session`, a simulated clock in the tests).
//
// Real-time safety: the constructor validates and allocates (setup, may throw
// InvalidArgument naming the field); tick(), set_method() and set_stiffness() are noexcept,
// fixed-size and allocation-free. No threads here: one thread ticks the session.

#include <array>
#include <chrono>
#include <cstdint>
#include <random>
#include <vector>

#include "telementor/core/clock.hpp"
#include "telementor/rendering/freedom6s.hpp"
#include "telementor/rendering/hand.hpp"
#include "telementor/rendering/renderer.hpp"
#include "telementor/rendering/study.hpp"

namespace telementor::rendering {

/// A scheduled change of the compensation at session time `at`.
struct MethodSwitch {
  core::Nanos at{0};
  Method method = Method::none;
};

struct LiveConfig {
  /// The device, the renderer (scene, limits, compensation), the population the user and the
  /// taps are drawn from, the servo rate, the holding point's quantum and the seed.
  StudyConfig study;
  double stiffness_n_m = 300.0;  ///< the ball's stiffness level k of Eq. 4.1
  double holding_m = 0.0;        ///< the holding point along the stylus; 0: the seeded user's
  core::Nanos tap_period = std::chrono::milliseconds(500);  ///< one tap starts every period
  /// Time in contact before the hand lifts: at most 50 ms, as long as the hand's plan holds
  /// (no voluntary reaction yet, hand.hpp).
  core::Nanos press = std::chrono::milliseconds(50);
  Method method = Method::none;       ///< the compensation at the start
  std::vector<MethodSwitch> switches;  ///< ascending in `at`

  /// Throws InvalidArgument naming the field and what was expected.
  void validate() const;
};

/// What one tick did: one row of the session's log. Trivially copyable.
struct LiveSample {
  core::Nanos t{0};            ///< session time of the tick
  std::uint64_t tick = 0;      ///< 0-based
  std::uint32_t tap = 0;       ///< the current or last tap, 1-based; 0 before the first
  Method method = Method::none;
  std::uint8_t tap_case = 0;   ///< 1 or 2 while a tap is scripted, 0 while the hand holds the stylus off the ball
  bool contact = false;
  bool k_clamped = false;      ///< the commanded stiffness was bounded by k_max
  bool wrench_clamped = false; ///< the device seam clamped the wrench
  /// The wrench the stylus exerts on the fingers at the holding point (world; the torque
  /// about the holding point), N and N·m.
  Vec3 hp_force_n = Vec3::Zero();
  Vec3 hp_torque_nm = Vec3::Zero();
  double depth_m = 0.0;
  double k_commanded_n_m = 0.0;
  double k_max_n_m = 0.0;       ///< Eq. 4.5-4.6 at the collision point (0 out of contact)
  Vec3 sent_force_n = Vec3::Zero();   ///< what the seam let through, control point, tool frame
  Vec3 sent_torque_nm = Vec3::Zero();
};

struct LiveCounters {
  std::uint64_t ticks = 0;
  std::uint64_t contact_ticks = 0;
  std::uint64_t k_clamps = 0;
  std::uint64_t wrench_clamps = 0;
  std::uint64_t taps = 0;                  ///< taps started
  std::uint64_t taps_without_contact = 0;  ///< taps that never reached the ball (a fault: reported)
  std::uint64_t method_changes = 0;        ///< set_method calls that changed the method (schedule or command)
  /// Taps that touched the ball, by the method at the first contact and the case: [method][case - 1].
  std::array<std::array<std::uint64_t, 2>, 4> taps_by_method{};
  double peak_hp_force_n = 0.0;    ///< largest |force| felt at the holding point
  double peak_hp_torque_nm = 0.0;  ///< largest |torque| felt about the holding point
  double peak_sent_force_n = 0.0;  ///< largest |force| sent to the device (never above its limit)
  double peak_sent_torque_nm = 0.0;
};

class LiveSession {
 public:
  /// Throws InvalidArgument naming the field if config.validate() fails.
  explicit LiveSession(const LiveConfig& config);
  LiveSession(const LiveSession&) = delete;
  LiveSession& operator=(const LiveSession&) = delete;

  /// One servo tick at session time `now` (from 0, increasing): the scheduled switches now
  /// due, the script's transitions, the device frame, the renderer, the write. noexcept,
  /// allocation-free.
  LiveSample tick(core::Nanos now) noexcept;
  /// The compensation from the next tick on. noexcept.
  void set_method(Method m) noexcept;
  /// The stiffness level from the next tick on; refused (false) as Renderer::set_stiffness.
  bool set_stiffness(double k_n_m) noexcept { return renderer_.set_stiffness(k_n_m); }
  [[nodiscard]] Method method() const noexcept { return renderer_.method(); }
  [[nodiscard]] double stiffness() const noexcept { return renderer_.stiffness(); }
  [[nodiscard]] const LiveCounters& counters() const noexcept { return counters_; }
  [[nodiscard]] const LiveConfig& config() const noexcept { return config_; }
  [[nodiscard]] const SimulatedFreedom6S& device() const noexcept { return device_; }
  /// The simulated user (the holding point is the one used, given or drawn).
  [[nodiscard]] const SimulatedUser& user() const noexcept { return user_; }

 private:
  enum class Phase : std::uint8_t { hold, tap };
  void start_tap(core::Nanos now) noexcept;
  void lift(core::Nanos now) noexcept;

  LiveConfig config_;
  SimulatedUser user_;
  std::mt19937_64 rng_;
  SimulatedFreedom6S device_;
  Renderer renderer_;
  PinchHand hand_;  // refers to config_.study.device
  double measured_holding_m_ = 0.0;
  std::size_t next_switch_ = 0;
  Phase phase_ = Phase::hold;
  core::Nanos next_tap_at_{0};
  core::Nanos tap_started_{0};
  core::Nanos contact_at_{0};
  bool touched_ = false;
  TapSpec tap_;
  TapPlan plan_;
  core::Nanos last_now_{0};
  bool ticked_ = false;
  LiveCounters counters_;
};

}  // namespace telementor::rendering
