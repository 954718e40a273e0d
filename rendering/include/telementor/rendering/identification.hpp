#pragma once
// Identification of the Freedom6S (§4.3.2): the describing-function method of Eq. 4.15-4.20
// for Joints 1 and 2 over the excitation grid of Table 4.1, the gravity fit of Eq. 4.14 for
// Joint 0 from a stepped rotation (Ma and Hollerbach), and the conversion to translational
// parameters at the distal-stage centre (Table 4.2 → Table 4.3).
//
// Inputs are excitation records (t, torque, angle), simulated here (Eq. 4.15 with Coulomb
// friction, encoder quantization and torque noise, seeded) or read from a lab's CSV files.
// Units SI: s, N·m, rad. Not real-time code: allocates freely, throws InputError on bad data.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace telementor::rendering {

/// The parameters of Eq. 4.15 for one joint.
struct JointParams {
  double inertia_kg_m2 = 0.0;   ///< J
  double damping_nm_s = 0.0;    ///< B_r, N·m·s/rad (the thesis' kg·m²/s)
  double stiffness_nm_rad = 0.0;///< K_r
  double coulomb_nm = 0.0;      ///< σ_r
};
/// Table 4.2.
[[nodiscard]] JointParams table_4_2_joint(int joint);

/// One sinusoidal excitation T = M sin(ωt) (Eq. 4.21).
struct Excitation {
  double amplitude_nm = 0.0;
  double frequency_hz = 0.0;
};
/// Table 4.1's amplitude/frequency combinations (our reading of its crosses, 94 cells).
[[nodiscard]] std::vector<Excitation> table_4_1_grid();

/// A recorded excitation: strictly increasing t, the driving torque and the joint angle.
struct ExcitationRecord {
  std::string source;  ///< a file name or "simulated joint 1, 20 mN·m at 2 Hz", for errors
  std::vector<double> t_s;
  std::vector<double> torque_nm;
  std::vector<double> angle_rad;
};

/// The simulated joint and its measurement chain.
struct JointSimulation {
  JointParams truth;
  double duration_s = 20.0;           ///< per excitation, as in the thesis
  double sample_rate_hz = 1000.0;     ///< recording rate
  double step_s = 2e-4;               ///< integration step (5 per sample)
  double encoder_quantum_rad = 1e-5;  ///< ≈ 2 µm at the 0.2 m arm (our choice)
  double torque_noise_nm = 5e-4;      ///< σ of white noise on the applied torque (our choice)
  /// Coulomb friction is σ·tanh(ω/ε): smooth over ε (rad/s) so a fixed step integrates it.
  double friction_smoothing_rad_s = 2e-3;
};
/// Simulates one excitation from rest at the equilibrium (seeded).
[[nodiscard]] ExcitationRecord simulate_excitation(const JointSimulation& sim, const Excitation& e, std::uint64_t seed);

/// A recorded excitation from CSV with header columns t, torque, angle (s, N·m, rad; others
/// ignored). Throws CsvError naming the file, line and column.
[[nodiscard]] ExcitationRecord read_excitation_csv(const std::filesystem::path& path);

/// The response to one excitation: the fundamental's amplitudes and the phase of the torque
/// relative to the angle (Eq. 4.18-4.19).
struct Response {
  double frequency_hz = 0.0;
  double torque_amplitude_nm = 0.0;  ///< M
  double angle_amplitude_rad = 0.0;  ///< A
  double phase_rad = 0.0;            ///< φ: torque leads angle by φ
};
/// Fits the fundamental over the record after `settle_s` (the transient). frequency_hz ≤ 0
/// estimates it from the torque's zero crossings, refined by least squares. Throws InputError
/// naming the record if t does not increase, if fewer than 3 periods remain after settle_s,
/// or if the angle does not move (amplitude below 2 quanta).
[[nodiscard]] Response analyse_excitation(const ExcitationRecord& r, double frequency_hz, double settle_s);

/// Least squares of Eq. 4.20 over the responses (needs ≥ 2 frequencies and ≥ 2 amplitudes).
[[nodiscard]] JointParams fit_describing_function(const std::vector<Response>& responses);

/// Joint 0 for the gravity fit.
struct GravitySimulation {
  double g0_nm = 0.3855;            ///< Eq. 4.14 truth
  double inertia_kg_m2 = 0.012;     ///< our choice (not identified in the thesis)
  double damping_nm_s = 0.01;
  double coulomb_nm = 0.002;
  double range_rad = 1.0;           ///< steps over [-range, +range] and back
  double step_rad = 5.0 * 3.14159265358979323846 / 180.0;
  double hold_s = 1.5;              ///< per step; the last third is averaged
  double kp_nm_rad = 2.0, kd_nm_s = 0.08, ki_nm_rad_s = 6.0;  ///< the position servo of the test
  double encoder_quantum_rad = 1e-5;
  double torque_noise_nm = 5e-4;
};
/// One held step: the mean measured angle and driving torque.
struct GravitySample {
  double angle_rad = 0.0;
  double torque_nm = 0.0;
};
[[nodiscard]] std::vector<GravitySample> simulate_gravity_steps(const GravitySimulation& sim, std::uint64_t seed);
/// Reads held steps from CSV (columns angle, torque). Throws CsvError.
[[nodiscard]] std::vector<GravitySample> read_gravity_csv(const std::filesystem::path& path);
/// G0 of T = G0 sin θ by least squares. Throws InputError if the angles span less than 0.2 rad.
[[nodiscard]] double fit_gravity(const std::vector<GravitySample>& samples);

/// Translational parameters at the distal-stage centre from a joint's at lever `arm_m`:
/// m = J/r², b = B_r/r², k_t = K_r/r², σ = σ_r/r (a torque over a lever; Table 4.3 prints
/// σ_r/r², see docs/hardness.md).
struct TranslationalParams {
  double mass_kg = 0.0;
  double damping_n_s_m = 0.0;
  double stiffness_n_m = 0.0;
  double coulomb_n = 0.0;
};
[[nodiscard]] TranslationalParams to_translational(const JointParams& joint, double arm_m);

}  // namespace telementor::rendering
