#include "telementor/error.hpp"
#include "telementor/predictor/estimation.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <cstdio>
#include <numbers>
#include <random>
#include <stdexcept>

#include "telementor/predictor/imm.hpp"
#include "telementor/predictor/kalman.hpp"
#include "telementor/predictor/least_squares.hpp"
#include "telementor/predictor/sensor.hpp"

namespace telementor::predictor {

namespace {

constexpr std::array<std::pair<EstimatorMethod, std::string_view>, 8> kNames{{
    {EstimatorMethod::imm, "imm"},
    {EstimatorMethod::kf4, "kf4"},
    {EstimatorMethod::kf4_adaptive, "kf4-adaptive"},
    {EstimatorMethod::kf3, "kf3"},
    {EstimatorMethod::kf3_adaptive, "kf3-adaptive"},
    {EstimatorMethod::ls, "ls"},
    {EstimatorMethod::ls_adaptive, "ls-adaptive"},
    {EstimatorMethod::diff, "diff"},
}};

constexpr std::size_t kMaxWindow = 256;

bool is_kf(EstimatorMethod m) {
  return m == EstimatorMethod::kf4 || m == EstimatorMethod::kf4_adaptive || m == EstimatorMethod::kf3 ||
         m == EstimatorMethod::kf3_adaptive;
}
bool is_adaptive_kf(EstimatorMethod m) {
  return m == EstimatorMethod::kf4_adaptive || m == EstimatorMethod::kf3_adaptive;
}

void require(bool ok, const std::string& what) {
  if (!ok) throw InvalidArgument(what);
}

// Rejects filter parameters the chosen method does not use, so a typo'd run is not silently
// a different experiment.
void check_applicable(const EstimatorOptions& o) {
  const std::string m(to_string(o.method));
  const bool kf = is_kf(o.method);
  const bool adaptive = is_adaptive_kf(o.method);
  require(kf || o.method == EstimatorMethod::imm || !o.alpha_per_s, "--alpha applies to imm and the kf methods, not " + m);
  require(o.method == EstimatorMethod::imm || !o.vibration_split_hz, "--vibration-split-hz applies to imm, not " + m);
  require(adaptive || (!o.sigma_min && !o.sigma_max && !o.sigma_step && !o.threshold_mm),
          "--sigma-min/--sigma-max/--sigma-step/--threshold-mm apply to kf4-adaptive and kf3-adaptive, not " + m);
  require((kf && !adaptive) || !o.sigma, "--sigma applies to kf4 and kf3 (fixed sigma), not " + m);
  require(std::isfinite(o.noise_mm) && o.noise_mm > 0.0, "--noise-mm must be a finite number > 0");
  require(o.method == EstimatorMethod::ls_adaptive || o.fit == WindowFit::end_fit,
          "--fit applies to ls-adaptive, not " + m);
  require(o.window >= 2 && o.window <= kMaxWindow, "--window must be between 2 and " + std::to_string(kMaxWindow));
}

template <int N>
KinematicFilterConfig<N> kf_config(const EstimatorOptions& o) {
  KinematicFilterConfig<N> c;
  c.resolution_mm = o.noise_mm;
  c.adaptive = is_adaptive_kf(o.method);
  if (o.alpha_per_s) c.alpha_per_s = *o.alpha_per_s;
  if (o.sigma_min) c.sigma_min = *o.sigma_min;
  if (o.sigma_max) c.sigma_max = *o.sigma_max;
  if (o.sigma_step) c.sigma_step = *o.sigma_step;
  if (o.sigma) c.sigma_fixed = *o.sigma;
  if (o.threshold_mm) c.threshold_mm = *o.threshold_mm;
  if (std::string err = c.validate(); !err.empty()) {
    // Name the command-line flag the user typed, not the struct field.
    static constexpr std::pair<std::string_view, std::string_view> kFlags[] = {
        {"resolution_mm", "--noise-mm"}, {"alpha_per_s", "--alpha"},   {"sigma_min", "--sigma-min"},
        {"sigma_max", "--sigma-max"},    {"sigma_step", "--sigma-step"}, {"threshold_mm", "--threshold-mm"},
        {"sigma_fixed", "--sigma"}};
    for (const auto& [field, flag] : kFlags) {
      if (err.rfind(field, 0) == 0) err = std::string(flag) + err.substr(field.size());
    }
    throw InvalidArgument(err);
  }
  return c;
}

template <int N>
void run_kf(const PositionTrack& track, const EstimatorOptions& o, EstimatedTrack& out) {
  KinematicKalmanFilter3<N> f(kf_config<N>(o));
  for (std::size_t k = 0; k < track.size(); ++k) {
    const double dt = k == 0 ? 0.0 : track.t_s[k] - track.t_s[k - 1];
    f.update(track.position_mm[k], dt);
    MotionState s = f.state();
    if (!f.initialized()) s.position_mm = track.position_mm[k];
    out.states.push_back(s);
  }
}

void run_imm(const PositionTrack& track, const EstimatorOptions& o, EstimatedTrack& out) {
  ImmConfig c;
  c.resolution_mm = o.noise_mm;
  if (o.alpha_per_s) c.alpha_per_s = *o.alpha_per_s;
  if (o.vibration_split_hz) c.vibration_split_hz = *o.vibration_split_hz;
  if (std::string err = c.validate(); !err.empty()) {
    if (err.rfind("alpha_per_s", 0) == 0) err = "--alpha" + err.substr(11);
    if (err.rfind("vibration_split_hz", 0) == 0) err = "--vibration-split-hz" + err.substr(18);
    throw InvalidArgument(err);
  }
  ImmJerkFilter3 f(c);
  for (std::size_t k = 0; k < track.size(); ++k) {
    const double dt = k == 0 ? 0.0 : track.t_s[k] - track.t_s[k - 1];
    f.update(track.position_mm[k], dt);
    out.states.push_back(f.state());
  }
}

// v by the least-squares slope over the newest M positions (any spacing), a by the same slope
// over the newest M velocities: the thesis' LS reference, delayed by about M/2 samples twice.
void run_ls(const PositionTrack& track, std::size_t window, EstimatedTrack& out) {
  LsVelocity<kMaxWindow> velocity(window);
  LsVelocity<kMaxWindow> acceleration(window);
  for (std::size_t k = 0; k < track.size(); ++k) {
    velocity.push(track.t_s[k], track.position_mm[k]);
    MotionState s;
    s.position_mm = track.position_mm[k];
    s.velocity_mm_s = velocity.velocity_mm_s();
    acceleration.push(track.t_s[k], s.velocity_mm_s);
    s.acceleration_mm_s2 = acceleration.velocity_mm_s();
    out.states.push_back(s);
  }
}

void run_ls_adaptive(const PositionTrack& track, const EstimatorOptions& o, EstimatedTrack& out) {
  // Eq. 3.27–3.28 assume a fixed interval: the median one (robust to the odd late sample).
  std::vector<double> dts;
  for (std::size_t k = 1; k < track.size(); ++k) dts.push_back(track.t_s[k] - track.t_s[k - 1]);
  double T = 1e-3;
  if (!dts.empty()) {
    std::nth_element(dts.begin(), dts.begin() + static_cast<std::ptrdiff_t>(dts.size() / 2), dts.end());
    T = dts[dts.size() / 2];
  }
  AdaptiveWindowConfig cfg;
  cfg.T_s = T;
  cfg.noise_bound_mm = 2.0 * o.noise_mm;  // peak-to-peak of uniform ±Δ: FOAW's ‖e‖∞
  cfg.max_window = o.window;
  cfg.fit = o.fit;
  AdaptiveWindowVelocity<kMaxWindow> velocity(cfg);
  // The second window runs on velocities: its bound is in mm/s, that of a first difference of
  // positions within d (d/T); longer windows are quieter and pass it easily.
  AdaptiveWindowConfig acceleration_cfg = cfg;
  acceleration_cfg.noise_bound_mm = cfg.noise_bound_mm / T;
  AdaptiveWindowVelocity<kMaxWindow> acceleration(acceleration_cfg);
  for (std::size_t k = 0; k < track.size(); ++k) {
    velocity.push(track.position_mm[k]);
    MotionState s;
    s.position_mm = track.position_mm[k];
    s.velocity_mm_s = velocity.velocity_mm_s();
    acceleration.push(s.velocity_mm_s);
    s.acceleration_mm_s2 = acceleration.velocity_mm_s();
    out.states.push_back(s);
  }
}

void run_diff(const PositionTrack& track, EstimatedTrack& out) {
  for (std::size_t k = 0; k < track.size(); ++k) {
    MotionState s;
    s.position_mm = track.position_mm[k];
    if (k > 0) {
      const double dt = track.t_s[k] - track.t_s[k - 1];
      for (int i = 0; i < 3; ++i) {
        s.velocity_mm_s(i) = first_order_difference(track.position_mm[k](i), track.position_mm[k - 1](i), dt);
        s.acceleration_mm_s2(i) = first_order_difference(s.velocity_mm_s(i), out.states.back().velocity_mm_s(i), dt);
      }
    }
    out.states.push_back(s);
  }
}

class Accumulator {
 public:
  void add(double e) {
    sum_ += e;
    sum2_ += e * e;
    ++n_;
  }
  [[nodiscard]] ErrorStats stats() const {
    ErrorStats s;
    s.samples = n_;
    if (n_ == 0) return s;
    const double n = static_cast<double>(n_);
    s.mean = sum_ / n;
    s.rmse = std::sqrt(sum2_ / n);
    s.std = std::sqrt(std::max(0.0, sum2_ / n - s.mean * s.mean));
    return s;
  }

 private:
  double sum_ = 0.0;
  double sum2_ = 0.0;
  std::size_t n_ = 0;
};

EstimatorOptions method_options(EstimatorMethod m, double noise_mm, std::size_t window = 30) {
  EstimatorOptions o;
  o.method = m;
  o.noise_mm = noise_mm;
  o.window = window;
  return o;
}

std::string display_name(const EstimatorOptions& o) {
  std::string name(to_string(o.method));
  if (o.method == EstimatorMethod::ls) name += " M=" + std::to_string(o.window);
  if (o.method == EstimatorMethod::ls_adaptive) {
    name += " M<=" + std::to_string(o.window);
    if (o.fit == WindowFit::best_fit) name += " best";
  }
  // The shadow is on by default (ImmConfig): only a split other than the default is named.
  if (o.method == EstimatorMethod::imm && o.vibration_split_hz && *o.vibration_split_hz != ImmConfig{}.vibration_split_hz) {
    char split[32];
    if (*o.vibration_split_hz > 0.0)
      std::snprintf(split, sizeof split, " vib>%gHz", *o.vibration_split_hz);
    else
      std::snprintf(split, sizeof split, " no-shadow");
    name += split;
  }
  return name;
}

std::optional<ThesisRow> thesis_row(const EstimatorOptions& o) {
  switch (o.method) {
    case EstimatorMethod::kf4_adaptive:
      return ThesisRow{0.047, 1.153, 3.648, 131.5};
    case EstimatorMethod::kf3_adaptive:
      return ThesisRow{0.194, 1.580, 32.811, 251.0};
    case EstimatorMethod::ls:
      if (o.window == 30) return ThesisRow{1.535, 17.086, 58.503, 398.4};
      return std::nullopt;
    default:
      return std::nullopt;
  }
}

}  // namespace

std::string_view to_string(EstimatorMethod m) noexcept {
  for (const auto& [method, name] : kNames)
    if (method == m) return name;
  return "?";
}

std::optional<EstimatorMethod> parse_estimator_method(std::string_view text) noexcept {
  for (const auto& [method, name] : kNames)
    if (name == text) return method;
  return std::nullopt;
}

const std::vector<EstimatorMethod>& all_estimator_methods() {
  static const std::vector<EstimatorMethod> all = [] {
    std::vector<EstimatorMethod> v;
    for (const auto& entry : kNames) v.push_back(entry.first);
    return v;
  }();
  return all;
}

EstimatedTrack estimate_track(const PositionTrack& track, const EstimatorOptions& options) {
  check_applicable(options);
  require(track.t_s.size() == track.position_mm.size(), "track: times and positions differ in length");
  for (std::size_t k = 1; k < track.size(); ++k) {
    require(track.t_s[k] > track.t_s[k - 1], "track: time must strictly increase (sample " + std::to_string(k) + ")");
  }
  EstimatedTrack out;
  out.t_s = track.t_s;
  out.states.reserve(track.size());
  switch (options.method) {
    case EstimatorMethod::imm:
      run_imm(track, options, out);
      break;
    case EstimatorMethod::kf4:
    case EstimatorMethod::kf4_adaptive:
      run_kf<4>(track, options, out);
      break;
    case EstimatorMethod::kf3:
    case EstimatorMethod::kf3_adaptive:
      run_kf<3>(track, options, out);
      break;
    case EstimatorMethod::ls:
      run_ls(track, options.window, out);
      break;
    case EstimatorMethod::ls_adaptive:
      run_ls_adaptive(track, options, out);
      break;
    case EstimatorMethod::diff:
      run_diff(track, out);
      break;
  }
  return out;
}

std::vector<ViaPoint> EstimateBenchConfig::default_bench_via() {
  return {{Vec3(-50.0, -20.0, 0.0), 0.0},
          {Vec3(-15.0, 25.0, 0.0), 0.35},
          {Vec3(20.0, -15.0, 0.0), 0.65},
          {Vec3(50.0, 25.0, 0.0), 1.0}};
}

EstimateBenchResult run_estimate_bench(const EstimateBenchConfig& config) {
  require(std::isfinite(config.rate_hz) && config.rate_hz > 0.0, "estimate bench: rate_hz must be > 0");
  require(std::isfinite(config.noise_mm) && config.noise_mm > 0.0, "estimate bench: noise_mm must be > 0");
  require(!config.seeds.empty(), "estimate bench: needs at least one seed");
  require(std::isfinite(config.warmup_s) && config.warmup_s >= 0.0, "estimate bench: warmup_s must be >= 0");
  const MinimumJerkTrajectory trajectory(config.via);

  std::vector<EstimatorOptions> methods = config.methods;
  if (methods.empty()) {
    for (EstimatorMethod m : {EstimatorMethod::imm, EstimatorMethod::kf4_adaptive, EstimatorMethod::kf3_adaptive, EstimatorMethod::ls,
                              EstimatorMethod::kf4, EstimatorMethod::kf3, EstimatorMethod::ls_adaptive,
                              EstimatorMethod::diff}) {
      methods.push_back(method_options(m, config.noise_mm));
    }
  }

  EstimateBenchResult result;
  const double t0 = trajectory.start_time_s();
  const double span = trajectory.end_time_s() - t0;
  const auto samples = static_cast<std::size_t>(std::floor(span * config.rate_hz * (1.0 + 1e-12) + 1e-9)) + 1;
  result.samples_per_run = samples;
  std::vector<MotionState> truth(samples);
  PositionTrack clean;
  for (std::size_t k = 0; k < samples; ++k) {
    const double t = std::min(t0 + static_cast<double>(k) / config.rate_hz, trajectory.end_time_s());
    truth[k] = trajectory.evaluate(t);
    clean.t_s.push_back(t);
    clean.position_mm.push_back(truth[k].position_mm);
    result.peak_speed_mm_s = std::max(result.peak_speed_mm_s, truth[k].velocity_mm_s.norm());
    result.peak_acceleration_mm_s2 = std::max(result.peak_acceleration_mm_s2, truth[k].acceleration_mm_s2.norm());
  }
  // Only the axes that move take part (a 2-D path has z ≡ 0, whose errors would dilute).
  std::array<bool, 3> moving{};
  for (const auto& s : truth)
    for (int i = 0; i < 3; ++i) moving[static_cast<std::size_t>(i)] = moving[static_cast<std::size_t>(i)] || s.velocity_mm_s(i) != 0.0;

  for (const EstimatorOptions& options : methods) {
    Accumulator velocity;
    Accumulator acceleration;
    for (std::uint64_t seed : config.seeds) {
      UniformNoise noise(config.noise_mm, seed);
      PositionTrack noisy = clean;
      for (auto& p : noisy.position_mm) p += noise.vector();
      const EstimatedTrack est = estimate_track(noisy, options);
      for (std::size_t k = 0; k < samples; ++k) {
        if (clean.t_s[k] - t0 < config.warmup_s) continue;
        for (int i = 0; i < 3; ++i) {
          if (!moving[static_cast<std::size_t>(i)]) continue;
          velocity.add(est.states[k].velocity_mm_s(i) - truth[k].velocity_mm_s(i));
          acceleration.add(est.states[k].acceleration_mm_s2(i) - truth[k].acceleration_mm_s2(i));
        }
      }
    }
    MethodErrors m;
    m.name = display_name(options);
    m.options = options;
    m.velocity = velocity.stats();
    m.acceleration = acceleration.stats();
    m.thesis = thesis_row(options);
    result.methods.push_back(m);
  }
  return result;
}

}  // namespace telementor::predictor

// --- the generated family ------------------------------------------------------------------

namespace telementor::predictor {

namespace {

// A contact transient along `direction` from onset t0: A·e·(t/τ)·e^{−t/τ}·sin(ωt), t = time
// since onset, peak envelope A at t = τ. The ramp keeps the velocity continuous at the onset
// while the acceleration jumps, as a force step on the hand–device mass does. With
// s = −1/τ + iω, dᵏ/dtᵏ (t·e^{st}) = e^{st}(sᵏt + k·sᵏ⁻¹), so the truth is exact to the jerk.
struct Vibration {
  double t0_s;
  double amplitude_mm;
  double tau_s;
  double omega_rad_s;
  Vec3 direction;

  void add_to(MotionState& s, double t_s) const {
    if (t_s < t0_s) return;
    const double t = t_s - t0_s;
    const std::complex<double> pole(-1.0 / tau_s, omega_rad_s);
    const std::complex<double> e = std::exp(pole * t);
    const double scale = amplitude_mm * std::numbers::e / tau_s;
    std::complex<double> power(1.0, 0.0);      // sᵏ
    std::complex<double> previous(0.0, 0.0);   // k·sᵏ⁻¹
    std::array<double, 4> d{};
    for (std::size_t k = 0; k < d.size(); ++k) {
      d[k] = scale * (e * (power * t + previous)).imag();
      previous = static_cast<double>(k + 1) * power;
      power *= pole;
    }
    s.position_mm += d[0] * direction;
    s.velocity_mm_s += d[1] * direction;
    s.acceleration_mm_s2 += d[2] * direction;
    s.jerk_mm_s3 += d[3] * direction;
  }
};

double log_uniform(std::mt19937_64& rng, double lo, double hi) {
  return std::exp(std::uniform_real_distribution<double>(std::log(lo), std::log(hi))(rng));
}

double uniform(std::mt19937_64& rng, double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); }

Vec3 random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Vec3 v(n(rng), n(rng), n(rng));
  return v / std::max(v.norm(), 1e-12);
}

FamilyMember make_member(std::size_t index, bool vibrating, std::mt19937_64& rng) {
  FamilyMember m;
  m.name = (index < 10 ? "m0" : "m") + std::to_string(index);
  m.rate_hz = log_uniform(rng, 100.0, 1000.0);
  m.noise_mm = log_uniform(rng, 0.01, 0.1);
  const double target_speed = log_uniform(rng, 50.0, 2500.0);
  // Via points on a unit scale at segment durations of 0.15–0.8 s, then scaled in space so
  // the peak speed is the target (a quintic's peak speed is linear in its extent).
  std::vector<ViaPoint> via{{Vec3::Zero(), 0.0}};
  while (via.back().t_s < 1.5) {
    via.push_back({via.back().position_mm + random_unit(rng) * uniform(rng, 0.3, 1.0),
                   via.back().t_s + uniform(rng, 0.15, 0.8)});
  }
  double unit_peak = 0.0;
  {
    const MinimumJerkTrajectory unit(via);
    for (double t = 0.0; t <= unit.end_time_s(); t += 1e-3) unit_peak = std::max(unit_peak, unit.derivative(t, 1).norm());
  }
  for (auto& v : via) v.position_mm *= target_speed / unit_peak;
  const MinimumJerkTrajectory path(via);
  m.duration_s = path.end_time_s();

  std::vector<Vibration> vibrations;
  if (vibrating) {
    m.vibration_hz = std::min(uniform(rng, 20.0, 80.0), 0.3 * m.rate_hz);
    const int onsets = 1 + static_cast<int>(rng() % 3);
    for (int k = 0; k < onsets; ++k) {
      vibrations.push_back({uniform(rng, 0.2, m.duration_s - 0.2), log_uniform(rng, 0.1, 1.0), uniform(rng, 0.02, 0.1),
                            2.0 * std::numbers::pi * m.vibration_hz, random_unit(rng)});
    }
  }
  UniformNoise noise(m.noise_mm, rng());
  const auto samples = static_cast<std::size_t>(std::floor(m.duration_s * m.rate_hz)) + 1;
  for (std::size_t k = 0; k < samples; ++k) {
    const double t = static_cast<double>(k) / m.rate_hz;
    MotionState s = path.evaluate(t);
    for (const auto& v : vibrations) v.add_to(s, t);
    m.peak_speed_mm_s = std::max(m.peak_speed_mm_s, s.velocity_mm_s.norm());
    m.truth.push_back(s);
    m.samples.t_s.push_back(t);
    m.samples.position_mm.push_back(s.position_mm + noise.vector());
  }
  return m;
}

}  // namespace

std::vector<FamilyMember> generate_estimate_family(const EstimateFamilyConfig& config) {
  require(config.members >= 1 && config.members <= 10000, "estimate family: members must be between 1 and 10000");
  require(std::isfinite(config.warmup_s) && config.warmup_s >= 0.0, "estimate family: warmup_s must be >= 0");
  std::mt19937_64 rng(config.seed);
  std::vector<FamilyMember> members;
  for (std::size_t i = 0; i < config.members; ++i) members.push_back(make_member(i, i % 2 == 1, rng));
  return members;
}

TrackErrors score_track(const FamilyMember& member, const EstimatedTrack& estimate, double warmup_s) {
  require(estimate.states.size() == member.truth.size(), "score_track: estimate and truth differ in length");
  Accumulator velocity;
  Accumulator acceleration;
  const double t0 = member.samples.t_s.empty() ? 0.0 : member.samples.t_s.front();
  for (std::size_t k = 0; k < member.truth.size(); ++k) {
    if (member.samples.t_s[k] - t0 < warmup_s) continue;
    for (int i = 0; i < 3; ++i) {
      velocity.add(estimate.states[k].velocity_mm_s(i) - member.truth[k].velocity_mm_s(i));
      acceleration.add(estimate.states[k].acceleration_mm_s2(i) - member.truth[k].acceleration_mm_s2(i));
    }
  }
  return {velocity.stats(), acceleration.stats()};
}

std::vector<EstimatorOptions> default_family_methods() {
  return {method_options(EstimatorMethod::imm, 0.0), method_options(EstimatorMethod::kf4_adaptive, 0.0)};
}

EstimateFamilyResult run_estimate_family(const EstimateFamilyConfig& config) {
  require(config.oracle_log10_sigma_step > 0.0 && config.oracle_log10_sigma_hi >= config.oracle_log10_sigma_lo,
          "estimate family: the oracle's sigma grid must have step > 0 and hi >= lo");
  const std::vector<EstimatorOptions> methods = config.methods.empty() ? default_family_methods() : config.methods;
  EstimateFamilyResult result;
  for (const auto& o : methods) result.methods.push_back(display_name(o));
  for (const FamilyMember& member : generate_estimate_family(config)) {
    FamilyMemberResult r{member.name, member.rate_hz, member.noise_mm, member.peak_speed_mm_s, member.duration_s,
                         member.vibration_hz, INFINITY, 0.0, INFINITY, 0.0, {}, {}};
    for (double e = config.oracle_log10_sigma_lo; e <= config.oracle_log10_sigma_hi + 1e-9;
         e += config.oracle_log10_sigma_step) {
      EstimatorOptions o = method_options(EstimatorMethod::kf4, member.noise_mm);
      o.sigma = std::pow(10.0, e);
      const TrackErrors err = score_track(member, estimate_track(member.samples, o), config.warmup_s);
      if (err.velocity.rmse < r.oracle_velocity_rmse) {
        r.oracle_velocity_rmse = err.velocity.rmse;
        r.oracle_velocity_sigma = *o.sigma;
      }
      if (err.acceleration.rmse < r.oracle_acceleration_rmse) {
        r.oracle_acceleration_rmse = err.acceleration.rmse;
        r.oracle_acceleration_sigma = *o.sigma;
      }
    }
    for (EstimatorOptions o : methods) {
      o.noise_mm = member.noise_mm;  // every method is told the sensor's Δ, as a user would
      const TrackErrors err = score_track(member, estimate_track(member.samples, o), config.warmup_s);
      r.velocity_ratio.push_back(err.velocity.rmse / r.oracle_velocity_rmse);
      r.acceleration_ratio.push_back(err.acceleration.rmse / r.oracle_acceleration_rmse);
    }
    result.members.push_back(std::move(r));
  }
  return result;
}

}  // namespace telementor::predictor

// --- FOAW's test signal ---------------------------------------------------------------------

namespace telementor::predictor {

namespace {
constexpr double kLn2 = 0.69314718055994531;
// ∫₀ᵗ e^{−cs} sin(ωs) ds, c = ln 2.
double damped_sine_integral(double omega, double t) {
  return (omega - std::exp(-kLn2 * t) * (kLn2 * std::sin(omega * t) + omega * std::cos(omega * t))) /
         (kLn2 * kLn2 + omega * omega);
}
double foaw_velocity_m_s(double t) {
  const double decay = std::exp(-kLn2 * t);
  return (0.5 + std::sin(50.0 * t) * decay) + (0.2 + 0.2 * std::sin(500.0 * t) * decay);
}
double foaw_position_m(double t) {
  return 0.7 * t + damped_sine_integral(50.0, t) + 0.2 * damped_sine_integral(500.0, t);
}
}  // namespace

FoawSignal foaw_signal(double rate_hz, bool exact, std::uint64_t seed) {
  require(std::isfinite(rate_hz) && rate_hz >= 10.0, "foaw signal: rate_hz must be >= 10");
  FoawSignal s;
  UniformNoise noise(s.noise_mm, seed);
  const auto n = static_cast<std::size_t>(std::llround(rate_hz));
  const double T = 1.0 / rate_hz;
  double rectangle_m = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) * T;
    const double v = foaw_velocity_m_s(t);
    if (k > 0) rectangle_m += v * T;
    const double p_m = exact ? foaw_position_m(t) : rectangle_m;
    s.samples.t_s.push_back(t);
    s.samples.position_mm.push_back(Vec3(1000.0 * p_m, 0.0, 0.0) + noise.vector());
    s.velocity_mm_s.push_back(1000.0 * v);
  }
  return s;
}

double foaw_score(const FoawSignal& signal, const EstimatedTrack& estimate) {
  require(estimate.states.size() == signal.velocity_mm_s.size(), "foaw score: estimate and signal differ in length");
  const std::size_t first = signal.velocity_mm_s.size() / 5;
  double sum = 0.0;
  for (std::size_t k = first; k < signal.velocity_mm_s.size(); ++k) {
    const double e = (estimate.states[k].velocity_mm_s.x() - signal.velocity_mm_s[k]) * 1e-3;
    sum += e * e;
  }
  return std::sqrt(sum);
}

}  // namespace telementor::predictor
