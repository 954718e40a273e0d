// The cost of the 6-DOF rendering's per-tick path (scene, collision, k_max, wrench, the
// compensation with its 4-state filter, the Jacobian and τ = Jᵀ F), per method; the target
// is under 2 µs per 1 kHz tick. And one tick of the live session (render-session's loop
// body: the script, the simulated device's ten 0.1 ms steps, the renderer, the write).
// Run: build/release/tools/rendering_bench
#include <benchmark/benchmark.h>

#include <chrono>

#include "telementor/rendering/live_session.hpp"
#include "telementor/rendering/renderer.hpp"

namespace tr = telementor::rendering;

static void BM_RenderTick(benchmark::State& state) {
  tr::RendererConfig c;
  c.scene.ball_centre_m = tr::Vec3(0.05, -0.0335, 0.0);  // in contact: the full path runs
  tr::Renderer r(c);
  r.set_stiffness(400.0);
  r.set_method(tr::kMethods[state.range(0)]);
  const tr::Kinematics k;
  tr::TickInput in;
  in.holding_along_m = 0.07;
  double y = 0.0;
  for (auto _ : state) {
    y -= 1e-7;  // a slow descent, so the filter and the depth change every tick
    in.pose.position_m.y() = y;
    const tr::TickOutput out = r.tick(in);
    const tr::Mat6 j = tr::body_jacobian(k, in.joints, 0.0);
    const tr::Joints tau = j.transpose() * out.wrench_tool.stacked() + out.extra_joint_torque_nm;
    benchmark::DoNotOptimize(tau);
  }
  state.SetLabel(std::string(tr::to_string(tr::kMethods[state.range(0)])));
}
BENCHMARK(BM_RenderTick)->DenseRange(0, 3);

// Over whole tap cycles (200 ms: approach, contact, lift, hold), so the average is the
// session's, contact and free motion mixed as they come.
static void BM_LiveSessionTick(benchmark::State& state) {
  tr::LiveConfig c;
  c.tap_period = std::chrono::milliseconds(200);
  c.method = tr::kMethods[state.range(0)];
  tr::LiveSession s(c);
  std::int64_t ms = 0;
  for (auto _ : state) benchmark::DoNotOptimize(s.tick(std::chrono::milliseconds(ms++)));
  state.SetLabel(std::string(tr::to_string(c.method)));
}
BENCHMARK(BM_LiveSessionTick)->DenseRange(0, 3);

BENCHMARK_MAIN();
