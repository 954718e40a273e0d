#pragma once
// The study of §4.5 in simulation: simulated users tap the stick on the ball in Case I and
// Case II at the stiffness levels, for each method, and each pair of taps becomes a rating
// A-E as in the thesis' questionnaire.
//
// What a simulated user "feels" is objective: the rate-hardness (Lawrence et al., 2000: the
// initial rate of change of the contact force over the incoming velocity) of the wrench at
// the holding point, for the force along the contact normal and for the torque about the
// holding point (over the lever |HP|, so both read in N/m). Case II is compared with Case I
// per cue in units of that cue's just-noticeable difference; the mean of the two is the
// user's judgement. See docs/hardness.md for the choices and the literature.
//
// Everything runs in simulated time at the servo rate (the device integrates at 10 kHz),
// seeded. Not real-time code.

#include <array>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "telementor/rendering/freedom6s.hpp"
#include "telementor/rendering/hand.hpp"
#include "telementor/rendering/renderer.hpp"

namespace telementor::rendering {

/// The simulated population. Ranges are uniform per user unless said otherwise.
struct Population {
  int users = 10;
  /// Fingertip/pinch translational impedance, of the order Hajian and Howe (1997) report
  /// for the index finger (a few hundred N/m, a few N·s/m); see docs/hardness.md.
  double stiffness_lo_n_m = 200.0, stiffness_hi_n_m = 800.0;
  double damping_lo_n_s_m = 2.0, damping_hi_n_s_m = 4.0;
  /// Rotational pinch impedance about the holding point (of the order of the wrist/grasp
  /// values of Kuchenbecker et al., 2003); see docs/hardness.md.
  double rot_stiffness_lo_nm_rad = 0.1, rot_stiffness_hi_nm_rad = 0.6;
  double rot_damping_lo_nm_s_rad = 0.003, rot_damping_hi_nm_s_rad = 0.010;
  /// Holding point along the stylus from the active end, m.
  double holding_lo_m = 0.05, holding_hi_m = 0.08;
  /// Incoming velocity and acceleration, log-normal with 95 % inside these ranges (the
  /// thesis' recordings: 0.1-0.45 m/s and 0.5-5.4 m/s²).
  double velocity_lo_m_s = 0.1, velocity_hi_m_s = 0.45;
  double acceleration_lo_m_s2 = 0.5, acceleration_hi_m_s2 = 5.4;
  /// Collision point: Case I at this distance beyond the holding point; Case II this far
  /// from either end of [active end, holding point], m.
  double case1_offset_lo_m = 0.015, case1_offset_hi_m = 0.04;
  double case2_margin_m = 0.012;
  int taps_per_case = 3;
  /// JNDs (Weber fractions): torque 12.7 % in a pinch grasp (the thesis' [111]); force
  /// about 10 % (Jones, 1989; Pang, Tan and Durlach, 1991: 5-10 %). Each user's JND is the
  /// mean times a log-normal factor of this σ.
  double jnd_force = 0.10;
  double jnd_torque = 0.127;
  double jnd_spread = 0.25;
  /// Rating bands in JNDs: |z| < slight → C; slight ≤ |z| < clear → B/D; ≥ clear → A/E.
  double slight_jnd = 1.0;
  double clear_jnd = 2.0;

  [[nodiscard]] std::string validate(double stylus_length_m) const;
};

struct StudyConfig {
  Freedom6SParams device;
  RendererConfig renderer;
  Population population;
  std::vector<double> stiffness_n_m{100, 200, 300, 400, 500, 600};
  std::vector<Method> methods{kMethods[0], kMethods[1], kMethods[2], kMethods[3]};
  double servo_rate_hz = 1000.0;
  double window_s = 0.010;                 ///< rate-hardness window after the first contact tick
  double holding_quantum_m = 0.001;        ///< the membrane potentiometer's resolution
  std::uint64_t seed = 1;

  /// Throws InvalidArgument naming the field.
  void validate() const;
};

/// One simulated tap's draws.
struct TapSpec {
  TapCase tap_case = TapCase::one;
  double holding_m = 0.065;
  double collision_m = 0.1;
  double velocity_m_s = 0.25;
  double acceleration_m_s2 = 2.0;
  HandImpedance hand;
};

/// What one tap gave.
struct TapResult {
  bool contact = false;
  double incoming_m_s = 0.0;        ///< true normal speed of the contact point at the first contact tick
  double force_rate_n_s = 0.0;      ///< slope of the felt normal force over the window
  double torque_rate_nm_s = 0.0;    ///< slope of the felt torque (expected direction) over the window
  double force_hardness_n_m = 0.0;  ///< force_rate / incoming
  double torque_hardness_n_m = 0.0; ///< torque_rate / (incoming |HP|)
  std::uint64_t k_clamps = 0;       ///< contact ticks bounded by k_max
  std::uint64_t wrench_clamps = 0;  ///< writes the device seam clamped
};

/// The felt wrench at the holding point over one tap, sampled each servo tick.
struct TapTrace {
  std::vector<double> t_s;  ///< relative to the first contact tick
  std::vector<double> force_n;    ///< along the contact normal
  std::vector<double> torque_nm;  ///< about the holding point, along the expected direction
  std::vector<double> contact_force_n;  ///< the rendered contact force k·d
};

/// A simulated user: the grasp's impedance and where they hold the stylus.
struct SimulatedUser {
  HandImpedance hand;
  double holding_m = 0.065;
};

/// The study's seeded random stream for (seed, a, b, c): per user (user, 0xFFFF, 1) and per
/// user and stiffness level (user, level, 2); the live session draws from its own.
[[nodiscard]] std::mt19937_64 draw_stream(std::uint64_t seed, std::uint64_t a, std::uint64_t b, std::uint64_t c);
/// One user from the population: hand impedance, then holding point (uniform in the ranges).
[[nodiscard]] SimulatedUser draw_user(std::mt19937_64& rng, const Population& pop) noexcept;
/// One tap of `user` in `tap_case`: incoming velocity and acceleration (log-normal, 95 % in
/// the ranges), then the collision point (Case I beyond the holding point, Case II between
/// the margins). noexcept and allocation-free (the live session draws inside its tick).
[[nodiscard]] TapSpec draw_tap(std::mt19937_64& rng, const Population& pop, TapCase tap_case, const SimulatedUser& user) noexcept;
/// The holding point as the membrane potentiometer reports it (rounded to holding_quantum_m).
[[nodiscard]] double measured_holding_m(const StudyConfig& c, double holding_m) noexcept;

/// Simulates one tap; `trace` (optional) gets the felt wrench from 30 ms before to
/// `trace_after_s` after the first contact.
[[nodiscard]] TapResult simulate_tap(const StudyConfig& c, Method m, double stiffness_n_m, const TapSpec& tap,
                                     TapTrace* trace = nullptr, double trace_after_s = 0.05);

/// One rating of the questionnaire.
enum class Rating : unsigned char { A, B, C, D, E };
[[nodiscard]] char letter(Rating r) noexcept;
/// On the scale of Fig. 4.10: A = E = 1, B = D = 2, C = 3.
[[nodiscard]] int score(Rating r) noexcept;

struct Trial {
  int user = 0;
  double stiffness_n_m = 0.0;
  Method method = Method::none;
  Rating rating = Rating::C;
  double z = 0.0, z_force = 0.0, z_torque = 0.0;  ///< Case II vs Case I, in JNDs (> 0: II harder)
  double holding_m = 0.0;
  std::array<double, 2> force_hardness_n_m{};  ///< geometric mean over the taps, Case I and II
  std::array<double, 2> torque_hardness_n_m{};
  std::array<double, 2> incoming_m_s{};         ///< mean
  std::uint64_t k_clamps = 0;
  int taps_without_contact = 0;
};

struct StudyResult {
  std::vector<Trial> trials;
  /// counts[method index][A..E]
  std::vector<std::array<int, 5>> counts;
  /// mean score per method and stiffness level
  std::vector<std::vector<double>> mean_score;
};

/// Runs the study. Throws RunError if a tap never touches the ball (a result that cannot be
/// trusted).
[[nodiscard]] StudyResult run_study(const StudyConfig& c);

/// Table 4.4: counts[method][A..E] of the thesis (none, method 1, 2, 3).
[[nodiscard]] std::array<std::array<int, 5>, 4> thesis_table_4_4();

}  // namespace telementor::rendering
