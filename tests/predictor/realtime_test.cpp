// The per-sample paths documented as real-time safe must not touch the heap: counted here by
// replacing the global operator new for this test binary. Eigen's dynamic-size matrices allocate
// with malloc, which this does not see; the per-sample code uses fixed-size Eigen types only.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>
#include <vector>

#include "support/allocation_counter.hpp"
#include "telementor/predictor/imm.hpp"
#include "telementor/predictor/least_squares.hpp"
#include "telementor/predictor/remote_predictor.hpp"
#include "telementor/predictor/sensor.hpp"
#include "telementor/predictor/trajectory.hpp"

using telementor::test::g_allocations;

namespace tp = telementor::predictor;
using tp::Vec3;

TEST(RealTime, PerSampleMethodsDoNotAllocate) {
  const tp::MinimumJerkTrajectory traj(
      std::vector<tp::ViaPoint>{{Vec3(0, 0, 0), 0.0}, {Vec3(150, 40, 20), 0.3}, {Vec3(0, 100, 0), 0.6}});
  tp::RemotePredictor predictor;
  tp::AdaptiveWindowVelocity<64> adaptive(tp::AdaptiveWindowConfig{});
  tp::LsVelocity<32> ls(16);
  tp::UniformLsVelocity<32> uniform(0.001, 16);
  tp::ImmJerkFilter3 imm;  // the default sender estimator
  tp::UniformNoise noise(0.03, 1);
  const tp::OmniKinematics omni;
  double sink = 0.0;
  const long before = g_allocations.load();
  for (int k = 0; k < 600; ++k) {
    const double t = k * 0.001;
    const tp::MotionState s = traj.evaluate(t);
    predictor.set_method(k % 300 < 100 ? tp::Method::adaptive : (k % 300 < 200 ? tp::Method::kf4 : tp::Method::auto_select));
    predictor.observe(t, s);
    sink += predictor.predict(t + 0.05).position_mm.x();
    const Vec3 measured = s.position_mm + noise.vector();
    adaptive.push(measured);
    ls.push(t, measured);
    uniform.push(measured);
    (void)imm.update(measured, k == 0 ? 0.0 : (k % 2 == 0 ? 0.0009 : 0.0011));
    sink += imm.predict(0.02).velocity_mm_s.x();
    sink += adaptive.velocity_mm_s().x() + ls.velocity_mm_s().y() + uniform.velocity_mm_s().z();
    if (const auto q = omni.inverse(s.position_mm * 0.2)) sink += omni.measured_position(*q).x();
  }
  const long allocations = g_allocations.load() - before;
  // The counter itself works (otherwise a zero above proves nothing).
  const long probe = g_allocations.load();
  {
    std::vector<double> escaped(16);
    asm volatile("" : : "g"(escaped.data()) : "memory");  // keep the allocation from being elided
  }
  EXPECT_EQ(g_allocations.load() - probe, 1);
  EXPECT_EQ(allocations, 0);
  EXPECT_TRUE(std::isfinite(sink));
}
