// The UD kinematic filters: initialization, tracking, prediction, irregular steps, bad
// input, adaptation, the 3-axis wrapper, and agreement with the covariance form.
#include "telementor/error.hpp"
#include "telementor/predictor/kalman.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "telementor/predictor/covariance_kf.hpp"

namespace tp = telementor::predictor;

namespace {

// p(t) = p0 + v0 t + a0 t²/2 + j0 t³/6.
struct Cubic {
  double p0, v0, a0, j0;
  [[nodiscard]] double p(double t) const { return p0 + v0 * t + a0 * t * t / 2 + j0 * t * t * t / 6; }
  [[nodiscard]] double v(double t) const { return v0 + a0 * t + j0 * t * t / 2; }
  [[nodiscard]] double a(double t) const { return a0 + j0 * t; }
};

static_assert(noexcept(std::declval<tp::JerkKalmanFilter&>().update(0.0, 0.0)));
static_assert(noexcept(std::declval<const tp::JerkKalmanFilter&>().predict(0.0)));
static_assert(noexcept(std::declval<tp::AccelKalmanFilter3&>().update(std::declval<const Eigen::Vector3d&>(), 0.0)));

}  // namespace

TEST(Kalman, InitializesExactlyFromSamplesOfAQuadratic) {
  const Cubic c{5.0, 120.0, -900.0, 0.0};
  tp::JerkKalmanFilter f;
  double t = 0.0;
  EXPECT_EQ(f.update(c.p(t), 0.0), tp::UpdateStatus::initializing);
  t += 1e-3;
  EXPECT_EQ(f.update(c.p(t), 1e-3), tp::UpdateStatus::initializing);
  t += 2.5e-3;  // uneven spacing on purpose
  EXPECT_EQ(f.update(c.p(t), 2.5e-3), tp::UpdateStatus::initialized);
  ASSERT_TRUE(f.initialized());
  EXPECT_NEAR(f.state()(tp::kPosition), c.p(t), 1e-9);
  EXPECT_NEAR(f.state()(tp::kVelocity), c.v(t), 1e-6);
  EXPECT_NEAR(f.state()(tp::kAcceleration), c.a(t), 1e-3);
  EXPECT_EQ(f.state()(tp::kJerk), 0.0);
  // The covariance is the exact one of the estimate: symmetric positive definite.
  const Eigen::Matrix4d P = f.covariance();
  EXPECT_LT((P - P.transpose()).norm(), 1e-12 * P.norm());
  EXPECT_GT(f.factors().d.minCoeff(), 0.0);
}

TEST(Kalman, TracksAConstantJerkMotionThroughIrregularSteps) {
  const Cubic c{0.0, 50.0, 300.0, 4000.0};
  tp::JerkFilterConfig cfg;
  cfg.resolution_mm = 0.01;
  tp::JerkKalmanFilter f(cfg);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> dt_dist(0.5e-3, 3e-3);
  std::uniform_real_distribution<double> noise(-0.01, 0.01);
  double t = 0.0;
  f.update(c.p(t), 0.0);
  while (t < 0.6) {
    const double dt = dt_dist(rng);
    t += dt;
    f.update(c.p(t) + noise(rng), dt);
  }
  EXPECT_NEAR(f.state()(tp::kPosition), c.p(t), 0.01);
  EXPECT_NEAR(f.state()(tp::kVelocity), c.v(t), 0.5);
  EXPECT_NEAR(f.state()(tp::kAcceleration), c.a(t), 50.0);
  EXPECT_NEAR(f.state()(tp::kJerk), c.j0, 1500.0);
}

TEST(Kalman, PredictExtrapolatesWithoutChangingTheState) {
  tp::JerkKalmanFilter f;
  const Cubic c{1.0, -20.0, 100.0, 2000.0};
  for (int k = 0; k < 200; ++k) f.update(c.p(k * 1e-3), 1e-3);
  const Eigen::Vector4d before = f.state();
  const Eigen::Vector4d ahead = f.predict(0.05);
  EXPECT_EQ(f.state(), before);
  EXPECT_LT((ahead - tp::jerk_transition(0.05, f.config().alpha_per_s) * before).norm(), 1e-9);
  EXPECT_EQ(f.predict(-1.0), before);
  EXPECT_EQ(f.predict(0.0), before);
  // Extrapolating a cubic is exact up to what the filter knows.
  EXPECT_NEAR(ahead(tp::kPosition), c.p(0.199 + 0.05), 0.05);
}

TEST(Kalman, RejectsBadInputAndKeepsItsState) {
  tp::AccelKalmanFilter f;
  EXPECT_EQ(f.update(std::nan(""), 0.0), tp::UpdateStatus::rejected);
  EXPECT_FALSE(f.initialized());
  f.update(1.0, 0.0);
  EXPECT_EQ(f.update(1.1, 0.0), tp::UpdateStatus::rejected);  // no spacing while initializing
  EXPECT_EQ(f.update(1.1, 1e-3), tp::UpdateStatus::initialized);
  const Eigen::Vector3d x = f.state();
  EXPECT_EQ(f.update(1.2, -1e-3), tp::UpdateStatus::rejected);
  EXPECT_EQ(f.update(1.2, std::numeric_limits<double>::infinity()), tp::UpdateStatus::rejected);
  EXPECT_EQ(f.update(std::numeric_limits<double>::infinity(), 1e-3), tp::UpdateStatus::rejected);
  EXPECT_EQ(f.state(), x);
  // dt = 0 after initialization: a second measurement of the same instant.
  const double p_before = f.covariance()(0, 0);
  EXPECT_EQ(f.update(1.1, 0.0), tp::UpdateStatus::ok);
  EXPECT_LT(f.covariance()(0, 0), p_before);
}

TEST(Kalman, ConfigIsValidatedAtConstruction) {
  tp::JerkFilterConfig cfg;
  EXPECT_TRUE(cfg.validate().empty());
  cfg.resolution_mm = 0.0;
  EXPECT_THROW(tp::JerkKalmanFilter{cfg}, telementor::InvalidArgument);
  cfg = {};
  cfg.sigma_max = cfg.sigma_min / 2;
  EXPECT_NE(cfg.validate().find("sigma_max"), std::string::npos);
  EXPECT_THROW(tp::JerkKalmanFilter3{cfg}, telementor::InvalidArgument);
  cfg = {};
  cfg.alpha_per_s = std::nan("");
  EXPECT_THROW(tp::AccelKalmanFilter{tp::AccelFilterConfig{.alpha_per_s = -1.0}}, telementor::InvalidArgument);
  EXPECT_FALSE(cfg.validate().empty());
  EXPECT_DOUBLE_EQ(tp::JerkFilterConfig{}.measurement_variance_mm2(), 0.03 * 0.03 / 3.0);
  EXPECT_DOUBLE_EQ(tp::JerkFilterConfig{}.threshold(), 0.03);
}

TEST(Kalman, AdaptiveSigmaGrowsOnATransientAndDecaysAtRest) {
  tp::JerkFilterConfig cfg;
  tp::JerkKalmanFilter f(cfg);
  for (int k = 0; k < 100; ++k) f.update(0.0, 1e-3);
  EXPECT_EQ(f.sigma(), cfg.sigma_min);
  // A sudden 2 mm jump: the posterior leaves the resolution band, σ climbs.
  double peak = 0.0;
  for (int k = 0; k < 50; ++k) {
    f.update(2.0, 1e-3);
    peak = std::max(peak, f.sigma());
  }
  EXPECT_GT(peak, cfg.sigma_min + 5 * cfg.sigma_step);
  EXPECT_LE(peak, cfg.sigma_max);
  for (int k = 0; k < 2000; ++k) f.update(2.0, 1e-3);
  EXPECT_EQ(f.sigma(), cfg.sigma_min);
  EXPECT_NEAR(f.state()(tp::kPosition), 2.0, 1e-3);

  cfg.adaptive = false;
  tp::JerkKalmanFilter fixed(cfg);
  for (int k = 0; k < 100; ++k) fixed.update(k < 50 ? 0.0 : 2.0, 1e-3);
  EXPECT_EQ(fixed.sigma(), cfg.sigma_fixed);
}

template <int N>
void check_matches_covariance_form() {
  // Same filter, covariance form with Joseph update, fed the same irregular steps.
  tp::KinematicFilterConfig<N> cfg;
  cfg.adaptive = false;
  tp::KinematicKalmanFilter<N> ud(cfg);
  std::mt19937_64 rng(99);
  std::uniform_real_distribution<double> dt_dist(0.5e-3, 20e-3);
  std::uniform_real_distribution<double> noise(-0.03, 0.03);
  double t = 0.0;
  for (int k = 0; k < N - 1; ++k) {
    const double dt = k == 0 ? 0.0 : dt_dist(rng);
    t += dt;
    ud.update(30.0 * std::sin(4.0 * t) + noise(rng), dt);
  }
  tp::CovarianceKalmanFilter<N> cov(ud.state(), ud.covariance());
  Eigen::Matrix<double, 1, N> h = Eigen::Matrix<double, 1, N>::Zero();
  h(0) = 1.0;
  const double q = tp::spectral_density(cfg.alpha_per_s, cfg.sigma_fixed);
  for (int k = 0; k < 5000; ++k) {
    const double dt = dt_dist(rng);
    t += dt;
    const double z = 30.0 * std::sin(4.0 * t) + noise(rng);
    ud.update(z, dt);
    cov.predict(tp::markov_transition<N>(dt, cfg.alpha_per_s), q * tp::markov_process_noise_unit<N>(dt, cfg.alpha_per_s));
    cov.update(z, cfg.measurement_variance_mm2(), h);
    const auto P = cov.covariance();
    for (int i = 0; i < N; ++i) {
      ASSERT_NEAR(ud.state()(i), cov.state()(i), 1e-9 * std::sqrt(P(i, i))) << "step " << k;
      for (int j = 0; j < N; ++j) ASSERT_NEAR(ud.covariance()(i, j), P(i, j), 1e-9 * std::sqrt(P(i, i) * P(j, j)));
    }
  }
}

TEST(Kalman, JerkFilterMatchesCovarianceForm) { check_matches_covariance_form<4>(); }
TEST(Kalman, AccelFilterMatchesCovarianceForm) { check_matches_covariance_form<3>(); }

TEST(Kalman, ThreeAxisWrapperEqualsThreeFilters) {
  tp::JerkKalmanFilter3 f3;
  std::array<tp::JerkKalmanFilter, 3> f1{};
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> dt_dist(0.5e-3, 5e-3);
  double t = 0.0;
  for (int k = 0; k < 500; ++k) {
    const double dt = k == 0 ? 0.0 : dt_dist(rng);
    t += dt;
    const Eigen::Vector3d z(10 * std::sin(3 * t), 20 * std::cos(2 * t), 5 * t * t);
    f3.update(z, dt);
    for (int i = 0; i < 3; ++i) f1[static_cast<std::size_t>(i)].update(z(i), dt);
  }
  const tp::MotionState s = f3.state();
  const tp::MotionState ahead = f3.predict(0.03);
  for (int i = 0; i < 3; ++i) {
    const auto& x = f1[static_cast<std::size_t>(i)].state();
    EXPECT_DOUBLE_EQ(s.position_mm(i), x(0));
    EXPECT_DOUBLE_EQ(s.velocity_mm_s(i), x(1));
    EXPECT_DOUBLE_EQ(s.acceleration_mm_s2(i), x(2));
    EXPECT_DOUBLE_EQ(s.jerk_mm_s3(i), x(3));
    EXPECT_NEAR(ahead.position_mm(i), f1[static_cast<std::size_t>(i)].predict(0.03)(0), 1e-12);
  }
  tp::AccelKalmanFilter3 a3;
  a3.update(Eigen::Vector3d(1, 2, 3), 0.0);
  a3.update(Eigen::Vector3d(1, 2, std::nan("")), 1e-3);  // one bad coordinate
  EXPECT_FALSE(a3.axis(2).initialized());
  EXPECT_TRUE(a3.axis(0).initialized());
  EXPECT_EQ(a3.state().jerk_mm_s3, Eigen::Vector3d::Zero());
}
