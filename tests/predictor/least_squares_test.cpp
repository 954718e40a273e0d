#include "telementor/predictor/least_squares.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cstdio>
#include <random>
#include <vector>

namespace tp = telementor::predictor;
using tp::Vec3;

TEST(LeastSquares, FirstOrderDifference) {
  EXPECT_DOUBLE_EQ(tp::first_order_difference(3.0, 1.0, 0.5), 4.0);
}

TEST(LeastSquares, UniformIsExactOnLines) {
  const double T = 0.001;
  for (std::size_t m = 2; m <= 40; ++m) {
    std::vector<double> y;  // newest first: y_{k-i} = 5 + 250·(k-i)T
    for (std::size_t i = 0; i < m; ++i) y.push_back(5.0 + 250.0 * (100.0 - static_cast<double>(i)) * T);
    EXPECT_NEAR(tp::ls_velocity_uniform(y, T), 250.0, 1e-9) << "M=" << m;
  }
  EXPECT_EQ(tp::ls_velocity_uniform(std::vector<double>{1.0}, T), 0.0);
}

TEST(LeastSquares, EqA9EqualsTheGeneralFitAndTheNormalEquations) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double T = 0.002;
  for (std::size_t m = 2; m <= 30; ++m) {
    std::vector<double> y, t;
    Eigen::MatrixXd a(static_cast<Eigen::Index>(m), 2);
    Eigen::VectorXd b(static_cast<Eigen::Index>(m));
    for (std::size_t i = 0; i < m; ++i) {
      y.push_back(10.0 * u(rng));
      t.push_back(-static_cast<double>(i) * T);  // Eq. A.2: row i is [−iT, 1]
      a.row(static_cast<Eigen::Index>(i)) << t.back(), 1.0;
      b(static_cast<Eigen::Index>(i)) = y.back();
    }
    const Eigen::Vector2d x = a.colPivHouseholderQr().solve(b);  // Eq. A.3 solved independently
    const double eq_a9 = tp::ls_velocity_uniform(y, T);
    EXPECT_NEAR(eq_a9, tp::ls_velocity(t, y), 1e-9 * (1 + std::abs(eq_a9))) << "M=" << m;
    EXPECT_NEAR(eq_a9, x(0), 1e-8 * (1 + std::abs(eq_a9))) << "M=" << m;
  }
}

TEST(LeastSquares, GeneralFitIsExactOnIrregularLinesAtLargeTimes) {
  std::vector<double> t{1e5, 1e5 + 0.003, 1e5 + 0.0041, 1e5 + 0.011, 1e5 + 0.0125};
  std::vector<double> y;
  for (const double ti : t) y.push_back(-40.0 * (ti - 1e5) + 2.0);
  EXPECT_NEAR(tp::ls_velocity(t, y), -40.0, 1e-6);
  EXPECT_EQ(tp::ls_velocity(std::vector<double>{1, 1}, std::vector<double>{0, 5}), 0.0);
}

TEST(LeastSquares, RingBufferKeepsTheNewestNewestFirst) {
  tp::RingBuffer<int, 3> r;
  EXPECT_TRUE(r.empty());
  for (int i = 1; i <= 5; ++i) r.push(i);
  ASSERT_EQ(r.size(), 3U);
  EXPECT_EQ(r[0], 5);
  EXPECT_EQ(r[1], 4);
  EXPECT_EQ(r[2], 3);
  r.clear();
  EXPECT_EQ(r.size(), 0U);
}

TEST(LeastSquares, StreamingClassesAreExactOnLinesAndAgreeWithTheFreeFunctions) {
  const double T = 0.001;
  const Vec3 v(300, -120, 45);
  tp::UniformLsVelocity<64> uniform(T, 12);
  tp::LsVelocity<64> timed(12);
  std::vector<double> xs, ts;
  for (int k = 0; k < 100; ++k) {
    const double t = k * T + (k % 3) * 1e-4;  // jittered stamps for the timed one
    uniform.push(Vec3(1, 2, 3) + v * (k * T));
    ASSERT_TRUE(timed.push(t, Vec3(1, 2, 3) + v * t));
    xs.insert(xs.begin(), 1 + v.x() * k * T);
    ts.push_back(t);
  }
  EXPECT_LT((uniform.velocity_mm_s() - v).norm(), 1e-8);
  EXPECT_LT((timed.velocity_mm_s() - v).norm(), 1e-8);
  EXPECT_NEAR(uniform.velocity_mm_s().x(), tp::ls_velocity_uniform(std::span(xs).first(12), T), 1e-9);
  EXPECT_FALSE(timed.push(ts.back(), Vec3::Zero())) << "a repeated stamp is ignored";
  EXPECT_LT((timed.velocity_mm_s() - v).norm(), 1e-8);
}

namespace {

// Uniform noise ±noise_mm on a 1-D signal sampled at T, fed to the x axis of an estimator with
// bound d. The end-to-end line of Eq. 3.27 carries its end samples' noise too, so a sample can sit
// up to twice the peak noise off it: d = 2·noise is what lets steady motion use long windows.
struct AdaptiveRun {
  std::vector<std::size_t> windows;
  std::vector<double> velocity;
};

template <class Signal>
AdaptiveRun run_adaptive(const Signal& signal, int steps, double noise_mm, double d, std::uint64_t seed) {
  tp::AdaptiveWindowConfig cfg;
  cfg.T_s = 0.001;
  cfg.noise_bound_mm = d;
  cfg.min_window = 3;
  cfg.max_window = 40;
  tp::AdaptiveWindowVelocity<64> est(cfg);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> noise(-noise_mm, noise_mm);
  AdaptiveRun run;
  for (int k = 0; k < steps; ++k) {
    est.push(Vec3(signal(k * cfg.T_s) + noise(rng), 0.0, 0.0));
    run.windows.push_back(est.window()[0]);
    run.velocity.push_back(est.velocity_mm_s().x());
  }
  return run;
}

double mean(const std::vector<std::size_t>& w, std::size_t from, std::size_t to) {
  double s = 0.0;
  for (std::size_t i = from; i < to; ++i) s += static_cast<double>(w[i]);
  return s / static_cast<double>(to - from);
}

}  // namespace

TEST(AdaptiveWindow, ExactOnNoiselessLinesWithTheLargestWindow) {
  const auto run = run_adaptive([](double t) { return 4.0 + 80.0 * t; }, 100, 0.0, 1e-9, 1);
  EXPECT_EQ(run.windows.back(), 40U);
  EXPECT_NEAR(run.velocity.back(), 80.0, 1e-5);
}

TEST(AdaptiveWindow, LargeWindowsOnConstantVelocitySmallAfterAFastChange) {
  // 100 mm/s, then a sharp reversal to -300 mm/s at t = 0.3 s (a kink), with ±0.015 mm noise.
  auto signal = [](double t) { return t < 0.3 ? 100.0 * t : 30.0 - 300.0 * (t - 0.3); };
  const auto run = run_adaptive(signal, 600, 0.015, 0.03, 11);
  const double steady = mean(run.windows, 200, 300);
  const double after_kink = mean(run.windows, 301, 311);
  const double settled = mean(run.windows, 500, 600);
  std::printf("adaptive window mean M: steady %.1f, first 10 ms after the kink %.1f, settled %.1f\n", steady,
              after_kink, settled);
  EXPECT_GT(steady, 20.0);
  EXPECT_GT(settled, 20.0);
  EXPECT_LT(after_kink, 10.0);
  // The windows shrink right after the kink, so the estimate catches up within ~10 ms.
  EXPECT_NEAR(run.velocity[315], -300.0, 60.0);
  EXPECT_NEAR(run.velocity[599], -300.0, 10.0);
  // A fixed 40-sample LS fit is still far off 15 ms after the kink.
  std::vector<double> y;
  for (int i = 0; i < 40; ++i) y.push_back(signal((315 - i) * 0.001));
  EXPECT_GT(std::abs(tp::ls_velocity_uniform(y, 0.001) + 300.0), 60.0);
}

TEST(AdaptiveWindow, MinimumWindowHoldsOnAStillNoisySignal) {
  // With d equal to the peak noise, the plain criterion keeps shrinking the window (the thesis'
  // observation of M = 2 a quarter of the time); the minimum window is what stops that.
  const auto run = run_adaptive([](double) { return 1.0; }, 2000, 0.03, 0.03, 3);
  EXPECT_EQ(*std::min_element(run.windows.begin() + 10, run.windows.end()), 3U);
  EXPECT_LT(mean(run.windows, 100, 2000), 10.0);
  const auto wide = run_adaptive([](double) { return 1.0; }, 2000, 0.03, 0.06, 3);
  EXPECT_GT(mean(wide.windows, 100, 2000), 20.0);
}
