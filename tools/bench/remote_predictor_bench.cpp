// Per-sample cost of the receive-side predictor (observe one packet, then predict 50 ms ahead)
// for each method, and of the sender-side velocity estimators, on a fast minimum-jerk path.
//
//   remote_predictor_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <array>
#include <vector>

#include "telementor/predictor/least_squares.hpp"
#include "telementor/predictor/remote_predictor.hpp"
#include "telementor/predictor/sensor.hpp"
#include "telementor/predictor/trajectory.hpp"

namespace tp = telementor::predictor;
using tp::Vec3;

namespace {

constexpr int kSamples = 1024;

struct Input {
  std::array<double, kSamples> t_s{};
  std::array<tp::MotionState, kSamples> state{};
};

const Input& input() {
  static const Input in = [] {
    const tp::MinimumJerkTrajectory traj(std::vector<tp::ViaPoint>{
        {Vec3(0, 0, 0), 0.0}, {Vec3(150, 40, 20), 0.35}, {Vec3(20, 140, -30), 0.6}, {Vec3(0, 0, 0), 1.1}});
    tp::UniformNoise noise(0.03, 7);
    Input out;
    for (int k = 0; k < kSamples; ++k) {
      // Irregular sender stamps, ~1 kHz.
      out.t_s[static_cast<std::size_t>(k)] = k * 0.001 + (k % 3) * 1e-4;
      out.state[static_cast<std::size_t>(k)] = traj.evaluate(out.t_s[static_cast<std::size_t>(k)]);
      out.state[static_cast<std::size_t>(k)].position_mm += noise.vector();
    }
    return out;
  }();
  return in;
}

// range(1) for auto: 0 = the min-variance mixture (default), 1 = softmin.
void BM_ObserveAndPredict(benchmark::State& st) {
  const auto method = static_cast<tp::Method>(st.range(0));
  tp::RemotePredictorConfig c;
  c.method = method;
  if (st.range(1) == 1) c.auto_select.combination = tp::Combination::softmin;
  tp::RemotePredictor p(c);
  const Input& in = input();
  std::size_t k = 0;
  double offset = 0.0;  // keeps stamps increasing across passes
  for (auto _ : st) {
    p.observe(in.t_s[k] + offset, in.state[k]);
    benchmark::DoNotOptimize(p.predict(in.t_s[k] + offset + 0.05));
    if (++k == kSamples) {
      k = 0;
      offset += 2.0;
    }
  }
  st.SetLabel(std::string(tp::to_string(method)) +
              (method == tp::Method::auto_select ? (st.range(1) == 1 ? " softmin" : " min-variance") : ""));
}
BENCHMARK(BM_ObserveAndPredict)
    ->Args({static_cast<int>(tp::Method::none), 0})
    ->Args({static_cast<int>(tp::Method::first_order), 0})
    ->Args({static_cast<int>(tp::Method::kf4), 0})
    ->Args({static_cast<int>(tp::Method::adaptive), 0})
    ->Args({static_cast<int>(tp::Method::auto_select), 0})
    ->Args({static_cast<int>(tp::Method::auto_select), 1});

void BM_AdaptiveWindowPush(benchmark::State& st) {
  tp::AdaptiveWindowConfig c;
  c.max_window = static_cast<std::size_t>(st.range(0));
  tp::AdaptiveWindowVelocity<64> est(c);
  const Input& in = input();
  std::size_t k = 0;
  for (auto _ : st) {
    est.push(in.state[k].position_mm);
    benchmark::DoNotOptimize(est.velocity_mm_s());
    k = (k + 1) % kSamples;
  }
}
BENCHMARK(BM_AdaptiveWindowPush)->Arg(10)->Arg(30)->Arg(60);

void BM_LsVelocityIrregular(benchmark::State& st) {
  tp::LsVelocity<64> est(static_cast<std::size_t>(st.range(0)));
  const Input& in = input();
  std::size_t k = 0;
  double offset = 0.0;
  for (auto _ : st) {
    est.push(in.t_s[k] + offset, in.state[k].position_mm);
    benchmark::DoNotOptimize(est.velocity_mm_s());
    if (++k == kSamples) {
      k = 0;
      offset += 2.0;
    }
  }
}
BENCHMARK(BM_LsVelocityIrregular)->Arg(10)->Arg(30);

}  // namespace

BENCHMARK_MAIN();
