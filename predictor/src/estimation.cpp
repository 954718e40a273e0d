#include "telementor/error.hpp"
#include "telementor/predictor/estimation.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

#include "telementor/predictor/kalman.hpp"
#include "telementor/predictor/least_squares.hpp"
#include "telementor/predictor/sensor.hpp"

namespace telementor::predictor {

namespace {

constexpr std::array<std::pair<EstimatorMethod, std::string_view>, 7> kNames{{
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
  require(kf || !o.alpha_per_s, "--alpha applies to the kf methods, not " + m);
  require(adaptive || (!o.sigma_min && !o.sigma_max && !o.sigma_step && !o.threshold_mm),
          "--sigma-min/--sigma-max/--sigma-step/--threshold-mm apply to kf4-adaptive and kf3-adaptive, not " + m);
  require((kf && !adaptive) || !o.sigma, "--sigma applies to kf4 and kf3 (fixed sigma), not " + m);
  require(std::isfinite(o.noise_mm) && o.noise_mm > 0.0, "--noise-mm must be a finite number > 0");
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
  cfg.noise_bound_mm = 2.0 * o.noise_mm;
  cfg.max_window = o.window;
  cfg.min_window = std::min<std::size_t>(cfg.min_window, o.window);
  AdaptiveWindowVelocity<kMaxWindow> velocity(cfg);
  AdaptiveWindowVelocity<kMaxWindow> acceleration(cfg);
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
  if (o.method == EstimatorMethod::ls_adaptive) name += " M<=" + std::to_string(o.window);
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
    for (EstimatorMethod m : {EstimatorMethod::kf4_adaptive, EstimatorMethod::kf3_adaptive, EstimatorMethod::ls,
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
