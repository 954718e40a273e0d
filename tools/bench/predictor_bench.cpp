// One 3-axis filter step (update over dt, then a 50 ms predict) for the UD filters and the
// covariance (Joseph) form side by side, at a fixed 1 kHz step (the step model is cached)
// and at irregular steps (Φ and Q rebuilt every call, as for jittery packets).
//
//   predictor_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <array>
#include <cmath>
#include <random>

#include "telementor/predictor/covariance_kf.hpp"
#include "telementor/predictor/imm.hpp"
#include "telementor/predictor/kalman.hpp"

namespace tp = telementor::predictor;

namespace {

constexpr int kSamples = 1024;
constexpr double kHorizonS = 0.05;

struct Input {
  std::array<Eigen::Vector3d, kSamples> z;
  std::array<double, kSamples> dt;
};

Input make_input(bool irregular) {
  Input in;
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> noise(-0.03, 0.03);
  std::uniform_real_distribution<double> jitter(0.5e-3, 2e-3);
  double t = 0.0;
  for (int k = 0; k < kSamples; ++k) {
    const double dt = irregular ? jitter(rng) : 1e-3;
    t += dt;
    in.dt[static_cast<std::size_t>(k)] = dt;
    in.z[static_cast<std::size_t>(k)] =
        Eigen::Vector3d(40 * std::sin(3 * t), 25 * std::cos(5 * t), 10 * std::sin(7 * t)) +
        Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
  }
  return in;
}

// The same filter in covariance form: three axes, one shared Φ/Q per dt, Joseph update.
template <int N>
class CovarianceFilter3 {
 public:
  explicit CovarianceFilter3(const tp::KinematicFilterConfig<N>& cfg)
      : cfg_(cfg), q_(tp::spectral_density(cfg.alpha_per_s, cfg.sigma_fixed)) {
    h_.setZero();
    h_(0) = 1.0;
  }
  void update(const Eigen::Vector3d& z, double dt) noexcept {
    if (dt != dt_) {
      dt_ = dt;
      phi_ = tp::markov_transition<N>(dt, cfg_.alpha_per_s);
      Q_ = q_ * tp::markov_process_noise_unit<N>(dt, cfg_.alpha_per_s);
    }
    for (int i = 0; i < 3; ++i) {
      auto& f = axes_[static_cast<std::size_t>(i)];
      f.predict(phi_, Q_);
      f.update(z(i), cfg_.measurement_variance_mm2(), h_);
    }
  }
  [[nodiscard]] Eigen::Matrix<double, N, 3> predict(double horizon) const noexcept {
    const tp::StateMatrix<N> phi = tp::markov_transition<N>(horizon, cfg_.alpha_per_s);
    Eigen::Matrix<double, N, 3> out;
    for (int i = 0; i < 3; ++i) out.col(i) = phi * axes_[static_cast<std::size_t>(i)].state();
    return out;
  }

 private:
  tp::KinematicFilterConfig<N> cfg_;
  double q_;
  double dt_ = -1.0;
  tp::StateMatrix<N> phi_;
  tp::StateMatrix<N> Q_;
  Eigen::Matrix<double, 1, N> h_;
  std::array<tp::CovarianceKalmanFilter<N>, 3> axes_{};
};

// Steps `filter` through the input, one 3-axis update + predict per iteration.
template <typename Filter>
void run_steps(benchmark::State& state, Filter& filter, const Input& in) {
  std::size_t k = 0;
  for (auto _ : state) {
    filter.update(in.z[k], in.dt[k]);
    benchmark::DoNotOptimize(filter.predict(kHorizonS));
    k = (k + 1) % kSamples;
  }
}

template <int N>
void BM_Ud(benchmark::State& state) {
  tp::KinematicFilterConfig<N> cfg;
  cfg.adaptive = false;  // same arithmetic as the covariance form
  tp::KinematicKalmanFilter3<N> f(cfg);
  run_steps(state, f, make_input(state.range(0) != 0));
}

template <int N>
void BM_UdAdaptive(benchmark::State& state) {
  tp::KinematicKalmanFilter3<N> f;
  run_steps(state, f, make_input(state.range(0) != 0));
}

template <int N>
void BM_Covariance(benchmark::State& state) {
  CovarianceFilter3<N> f(tp::KinematicFilterConfig<N>{});
  run_steps(state, f, make_input(state.range(0) != 0));
}

// The default sender estimator: the IMM bank with its vibration shadow (imm.hpp), 3 axes,
// update + predict.
void BM_Imm(benchmark::State& state) {
  tp::ImmJerkFilter3 f;
  run_steps(state, f, make_input(state.range(0) != 0));
}

// The bank alone (ImmConfig::vibration_split_hz = 0): what the shadow costs.
void BM_ImmNoShadow(benchmark::State& state) {
  tp::ImmConfig c;
  c.vibration_split_hz = 0.0;
  tp::ImmJerkFilter3 f(c);
  run_steps(state, f, make_input(state.range(0) != 0));
}

// The default on the generic SSE2 path, as on a CPU without AVX.
void BM_ImmGeneric(benchmark::State& state) {
  tp::detail::set_imm_avx_allowed(false);
  tp::ImmJerkFilter3 f;
  tp::detail::set_imm_avx_allowed(true);
  run_steps(state, f, make_input(state.range(0) != 0));
}

}  // namespace

// Arg 0: fixed 1 ms steps; arg 1: irregular 0.5–2 ms steps.
BENCHMARK(BM_Imm)->ArgName("irregular")->Arg(0)->Arg(1);
BENCHMARK(BM_ImmNoShadow)->ArgName("irregular")->Arg(0)->Arg(1);
BENCHMARK(BM_ImmGeneric)->ArgName("irregular")->Arg(0)->Arg(1);
BENCHMARK_TEMPLATE(BM_Ud, 4)->ArgName("irregular")->Arg(0)->Arg(1);
BENCHMARK_TEMPLATE(BM_UdAdaptive, 4)->ArgName("irregular")->Arg(0)->Arg(1);
BENCHMARK_TEMPLATE(BM_Covariance, 4)->ArgName("irregular")->Arg(0)->Arg(1);
BENCHMARK_TEMPLATE(BM_Ud, 3)->ArgName("irregular")->Arg(0)->Arg(1);
BENCHMARK_TEMPLATE(BM_UdAdaptive, 3)->ArgName("irregular")->Arg(0)->Arg(1);
BENCHMARK_TEMPLATE(BM_Covariance, 3)->ArgName("irregular")->Arg(0)->Arg(1);

BENCHMARK_MAIN();
