#include "telementor/rendering/identification.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <string_view>

#include "telementor/error.hpp"
#include "telementor/predictor/csv.hpp"

namespace telementor::rendering {

namespace {
constexpr double kPi = std::numbers::pi;
double quantize(double x, double q) { return q > 0.0 ? std::round(x / q) * q : x; }
std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}

struct Fit {
  double s = 0, c = 0, offset = 0;
  [[nodiscard]] double amplitude() const { return std::hypot(s, c); }
  [[nodiscard]] double phase() const { return std::atan2(c, s); }  // x = A sin(ωt + phase)
};
Fit fit_sine(const std::vector<double>& t, const std::vector<double>& x, std::size_t from, double omega) {
  Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
  Eigen::Vector3d atb = Eigen::Vector3d::Zero();
  for (std::size_t i = from; i < t.size(); ++i) {
    const Eigen::Vector3d row(std::sin(omega * t[i]), std::cos(omega * t[i]), 1.0);
    ata += row * row.transpose();
    atb += row * x[i];
  }
  const Eigen::Vector3d sol = ata.ldlt().solve(atb);
  return {sol[0], sol[1], sol[2]};
}
double fit_residual(const std::vector<double>& t, const std::vector<double>& x, std::size_t from, double omega) {
  const Fit f = fit_sine(t, x, from, omega);
  double sum = 0.0;
  for (std::size_t i = from; i < t.size(); ++i) {
    const double e = x[i] - (f.s * std::sin(omega * t[i]) + f.c * std::cos(omega * t[i]) + f.offset);
    sum += e * e;
  }
  return sum;
}
}  // namespace

JointParams table_4_2_joint(int joint) {
  if (joint == 1) return {0.0103, 0.0102, 0.3395, 0.0008};
  if (joint == 2) return {0.0073, 0.0076, 0.2847, 0.0014};
  throw InvalidArgument("Table 4.2 has joints 1 and 2, not " + std::to_string(joint));
}

std::vector<Excitation> table_4_1_grid() {
  // Rows of Table 4.1: amplitude (mN·m) and the frequencies (Hz) marked for it.
  const std::vector<std::pair<double, std::vector<int>>> rows = {
      {10, {1}},  {20, {1, 2, 3, 4, 5, 6, 7, 8, 9, 10}}, {30, {1}},  {40, {1, 2, 3, 5, 6, 7, 8, 9, 10}},
      {50, {1}},  {60, {1, 2, 3, 4, 5, 6, 7, 8, 9, 10}}, {80, {2, 3, 5}}, {100, {2, 3, 4, 5, 6, 7, 8, 9, 10}},
      {120, {2, 3, 5}}, {140, {2, 3, 4, 5, 6, 7, 8, 9, 10}}, {160, {3, 5, 10}}, {180, {3, 4, 5, 6, 7, 8, 9, 10}},
      {200, {5, 10}}, {220, {4, 5, 6, 7, 8, 9, 10}}, {240, {5, 10}}, {260, {4, 5, 6, 7, 8, 9, 10}},
      {280, {5, 10}}, {300, {4, 5, 6, 7, 8, 9, 10}}};
  std::vector<Excitation> grid;
  for (const auto& [m, fs] : rows)
    for (int f : fs) grid.push_back({m * 1e-3, static_cast<double>(f)});
  return grid;
}

ExcitationRecord simulate_excitation(const JointSimulation& sim, const Excitation& e, std::uint64_t seed) {
  if (!(sim.duration_s > 0) || !(sim.sample_rate_hz > 0) || !(sim.step_s > 0) || e.frequency_hz <= 0)
    throw InvalidArgument("simulate_excitation: duration, rates and frequency must be > 0");
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, sim.torque_noise_nm);
  ExcitationRecord r;
  r.source = "simulated joint (" + num(e.amplitude_nm * 1e3) + " mN·m at " + num(e.frequency_hz) + " Hz)";
  const JointParams& p = sim.truth;
  const double omega = 2.0 * kPi * e.frequency_hz;
  const double sample_dt = 1.0 / sim.sample_rate_hz;
  const int sub = std::max(1, static_cast<int>(std::lround(sample_dt / sim.step_s)));
  const double h = sample_dt / sub;
  const auto n = static_cast<std::size_t>(std::floor(sim.duration_s * sim.sample_rate_hz)) + 1;
  r.t_s.reserve(n);
  r.torque_nm.reserve(n);
  r.angle_rad.reserve(n);
  double theta = 0.0, w = 0.0, t = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    t = static_cast<double>(k) * sample_dt;
    const double commanded = e.amplitude_nm * std::sin(omega * t);
    r.t_s.push_back(t);
    r.torque_nm.push_back(commanded);
    r.angle_rad.push_back(quantize(theta, sim.encoder_quantum_rad));
    // The excitation is generated at the integration rate (a 1 kHz zero-order hold would
    // delay it by half a sample, ωT/2 = 0.03 rad at 10 Hz, which Eq. 4.20 reads as damping);
    // the noise is held over the sample.
    const double n_nm = noise(rng);
    for (int i = 0; i < sub; ++i) {
      const double applied = e.amplitude_nm * std::sin(omega * (t + i * h)) + n_nm;
      const double friction = p.coulomb_nm * std::tanh(w / sim.friction_smoothing_rad_s);
      const double acc = (applied - p.damping_nm_s * w - p.stiffness_nm_rad * theta - friction) / p.inertia_kg_m2;
      w += acc * h;
      theta += w * h;
    }
  }
  return r;
}

namespace {
void check_record(const ExcitationRecord& r) {
  if (r.t_s.size() != r.torque_nm.size() || r.t_s.size() != r.angle_rad.size())
    throw InputError(r.source + ": t, torque and angle differ in length", r.source, 0, 0, "");
  for (std::size_t i = 1; i < r.t_s.size(); ++i)
    if (!(r.t_s[i] > r.t_s[i - 1]))
      throw InputError(r.source + ": row " + std::to_string(i + 1) + ": t does not increase (" + num(r.t_s[i - 1]) +
                           " then " + num(r.t_s[i]) + ")",
                       r.source, 0, 0, "t");
}
}  // namespace

ExcitationRecord read_excitation_csv(const std::filesystem::path& path) {
  static constexpr std::string_view wanted[] = {"t", "torque", "angle"};
  const predictor::CsvColumns c = predictor::read_csv_columns(path, wanted);
  ExcitationRecord r;
  r.source = path.string();
  r.t_s = c.columns[0];
  r.torque_nm = c.columns[1];
  r.angle_rad = c.columns[2];
  for (std::size_t i = 1; i < r.t_s.size(); ++i)
    if (!(r.t_s[i] > r.t_s[i - 1]))
      throw CsvError(r.source, c.lines[i], "t", "must increase (" + num(r.t_s[i - 1]) + " then " + num(r.t_s[i]) + ")");
  return r;
}

Response analyse_excitation(const ExcitationRecord& r, double frequency_hz, double settle_s) {
  check_record(r);
  if (r.t_s.size() < 16) throw InputError(r.source + ": too few samples (" + std::to_string(r.t_s.size()) + ")", r.source, 0, 0, "t");
  const double t0 = r.t_s.front() + settle_s;
  const auto from = static_cast<std::size_t>(std::lower_bound(r.t_s.begin(), r.t_s.end(), t0) - r.t_s.begin());
  const double span = r.t_s.back() - (from < r.t_s.size() ? r.t_s[from] : r.t_s.back());
  double f = frequency_hz;
  if (f <= 0.0) {
    // Zero crossings of the torque about its mean, then a local least-squares refinement.
    double mean = 0.0;
    for (std::size_t i = from; i < r.t_s.size(); ++i) mean += r.torque_nm[i];
    mean /= static_cast<double>(std::max<std::size_t>(1, r.t_s.size() - from));
    int crossings = 0;
    for (std::size_t i = from + 1; i < r.t_s.size(); ++i)
      if ((r.torque_nm[i - 1] - mean < 0) != (r.torque_nm[i] - mean < 0)) ++crossings;
    if (span <= 0 || crossings < 2)
      throw InputError(r.source + ": too few periods of the excitation after " + num(settle_s) + " s to analyse",
                       r.source, 0, 0, "torque");
    f = crossings / (2.0 * span);
    // The count is within 1/(2·span) of f, inside the fit's main lobe (±1/span): the fitted
    // amplitude is unimodal there.
    double lo = f - 0.5 / span, hi = f + 0.5 / span;
    for (int it = 0; it < 30; ++it) {  // golden-section on the fit's residual
      const double a = hi - (hi - lo) * 0.618, b = lo + (hi - lo) * 0.618;
      if (fit_residual(r.t_s, r.torque_nm, from, 2 * kPi * a) < fit_residual(r.t_s, r.torque_nm, from, 2 * kPi * b))
        hi = b;
      else
        lo = a;
    }
    f = 0.5 * (lo + hi);
  }
  if (span * f < 3.0)
    throw InputError(r.source + ": too few periods of the excitation: " + num(span * f) + " after the " + num(settle_s) +
                         " s transient, need at least 3",
                     r.source, 0, 0, "t");
  const double omega = 2 * kPi * f;
  const Fit torque = fit_sine(r.t_s, r.torque_nm, from, omega);
  const Fit angle = fit_sine(r.t_s, r.angle_rad, from, omega);
  Response out;
  out.frequency_hz = f;
  out.torque_amplitude_nm = torque.amplitude();
  out.angle_amplitude_rad = angle.amplitude();
  if (!(out.angle_amplitude_rad > 1e-9))
    throw InputError(r.source + ": the angle does not respond to the excitation", r.source, 0, 0, "angle");
  out.phase_rad = std::remainder(torque.phase() - angle.phase(), 2 * kPi);
  return out;
}

JointParams fit_describing_function(const std::vector<Response>& responses) {
  if (responses.size() < 2) throw InputError("describing function: need at least 2 excitations", "", 0, 0, "");
  // Eq. 4.20, two rows per excitation: (M/A)cos φ = -ω² J + K_r; (M/A) sin φ = ω B_r + 4σ_r/(πA).
  // The rows are scaled by 1/|N| so every excitation weighs alike in relative terms (the
  // gains span two decades over Table 4.1).
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(2 * static_cast<Eigen::Index>(responses.size()), 4);
  Eigen::VectorXd b(a.rows());
  Eigen::Index row = 0;
  for (const Response& r : responses) {
    const double w = 2 * kPi * r.frequency_hz;
    const double gain = r.torque_amplitude_nm / r.angle_amplitude_rad;
    const double scale = 1.0 / gain;
    a(row, 0) = -w * w * scale;
    a(row, 1) = 1.0 * scale;
    b(row++) = gain * std::cos(r.phase_rad) * scale;
    a(row, 2) = w * scale;
    a(row, 3) = 4.0 / (kPi * r.angle_amplitude_rad) * scale;
    b(row++) = gain * std::sin(r.phase_rad) * scale;
  }
  const Eigen::Vector4d x = a.colPivHouseholderQr().solve(b);
  return {x[0], x[2], x[1], x[3]};
}

std::vector<GravitySample> simulate_gravity_steps(const GravitySimulation& s, std::uint64_t seed) {
  if (!(s.step_rad > 0) || !(s.range_rad > 0) || !(s.hold_s > 0)) throw InvalidArgument("gravity steps: step, range, hold must be > 0");
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, s.torque_noise_nm);
  std::vector<double> targets;
  const int n = static_cast<int>(std::floor(s.range_rad / s.step_rad + 1e-9));
  for (int i = -n; i <= n; ++i) targets.push_back(i * s.step_rad);
  for (int i = n - 1; i >= -n; --i) targets.push_back(i * s.step_rad);  // and back: friction cancels
  const double dt = 1e-3, h = 1e-4;
  double theta = targets.front(), w = 0.0, integral = s.g0_nm * std::sin(theta) / s.ki_nm_rad_s;
  double previous = theta;
  std::vector<GravitySample> out;
  for (double target : targets) {
    const int ticks = static_cast<int>(std::lround(s.hold_s / dt));
    double sum_a = 0.0, sum_t = 0.0;
    int count = 0;
    for (int k = 0; k < ticks; ++k) {
      const double measured = quantize(theta, s.encoder_quantum_rad);
      const double error = target - measured;
      integral += error * dt;
      const double torque = s.kp_nm_rad * error + s.ki_nm_rad_s * integral - s.kd_nm_s * (measured - previous) / dt;
      previous = measured;
      if (k >= ticks * 2 / 3) {
        sum_a += measured;
        sum_t += torque;
        ++count;
      }
      const double applied = torque + noise(rng);
      for (int i = 0; i < 10; ++i) {
        const double acc = (applied - s.g0_nm * std::sin(theta) - s.damping_nm_s * w - s.coulomb_nm * std::tanh(w / 2e-3)) /
                           s.inertia_kg_m2;
        w += acc * h;
        theta += w * h;
      }
    }
    out.push_back({sum_a / count, sum_t / count});
  }
  return out;
}

std::vector<GravitySample> read_gravity_csv(const std::filesystem::path& path) {
  static constexpr std::string_view wanted[] = {"angle", "torque"};
  const predictor::CsvColumns c = predictor::read_csv_columns(path, wanted);
  std::vector<GravitySample> out;
  for (std::size_t i = 0; i < c.rows(); ++i) out.push_back({c.columns[0][i], c.columns[1][i]});
  return out;
}

double fit_gravity(const std::vector<GravitySample>& samples) {
  double lo = 1e9, hi = -1e9, num_ = 0.0, den = 0.0;
  for (const GravitySample& s : samples) {
    lo = std::min(lo, s.angle_rad);
    hi = std::max(hi, s.angle_rad);
    num_ += s.torque_nm * std::sin(s.angle_rad);
    den += std::sin(s.angle_rad) * std::sin(s.angle_rad);
  }
  if (samples.empty() || hi - lo < 0.2)
    throw InputError("gravity fit: the steps span " + num(samples.empty() ? 0.0 : hi - lo) + " rad, need at least 0.2", "", 0, 0, "angle");
  return num_ / den;
}

TranslationalParams to_translational(const JointParams& j, double arm_m) {
  if (!(arm_m > 0)) throw InvalidArgument("to_translational: arm must be > 0");
  const double r2 = arm_m * arm_m;
  return {j.inertia_kg_m2 / r2, j.damping_nm_s / r2, j.stiffness_nm_rad / r2, j.coulomb_nm / arm_m};
}

}  // namespace telementor::rendering
