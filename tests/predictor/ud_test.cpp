// UD primitives (factorization, Bierman, Thornton with the full Q) against the covariance
// form with the Joseph update, one step and over 10^5 seeded random steps.
#include "telementor/predictor/ud.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "telementor/predictor/covariance_kf.hpp"
#include "telementor/predictor/models.hpp"

namespace tp = telementor::predictor;

namespace {

template <int N>
double scaled_error(const Eigen::Matrix<double, N, N>& a, const Eigen::Matrix<double, N, N>& b) {
  double worst = 0.0;
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j)
      worst = std::max(worst, std::abs(a(i, j) - b(i, j)) / std::sqrt(b(i, i) * b(j, j)));
  return worst;
}

template <int N>
Eigen::Matrix<double, N, N> random_spd(std::mt19937_64& rng) {
  std::normal_distribution<double> g;
  Eigen::Matrix<double, N, N> a;
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j) a(i, j) = g(rng);
  Eigen::Matrix<double, N, N> p = a * a.transpose() + 0.1 * Eigen::Matrix<double, N, N>::Identity();
  // Wildly different scales, like [mm, mm/s, mm/s², mm/s³].
  Eigen::Matrix<double, N, 1> s;
  for (int i = 0; i < N; ++i) s(i) = std::pow(30.0, i);
  return s.asDiagonal() * p * s.asDiagonal();
}

template <int N>
void check_factorize_roundtrip() {
  std::mt19937_64 rng(7);
  for (int k = 0; k < 100; ++k) {
    const auto p = random_spd<N>(rng);
    const auto f = tp::ud_factorize<N>(p);
    EXPECT_LT(scaled_error<N>(tp::ud_compose<N>(f), p), 1e-14);
    for (int i = 0; i < N; ++i) {
      EXPECT_EQ(f.U(i, i), 1.0);
      for (int j = 0; j < i; ++j) EXPECT_EQ(f.U(i, j), 0.0);
      EXPECT_GT(f.d(i), 0.0);
    }
  }
}

// Random-dt filter run: a UD filter and a covariance filter fed the same measurements
// of a noisy wandering trajectory must agree on x and P throughout.
template <int N>
void check_long_run_equivalence(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> dt_dist(0.5e-3, 20e-3);
  std::uniform_real_distribution<double> noise(-0.03, 0.03);
  const double r = 0.03 * 0.03 / 3.0;
  const double alpha = 2.0;
  const double sigma = N == 4 ? 2e4 : 2e3;
  Eigen::Matrix<double, 1, N> h = Eigen::Matrix<double, 1, N>::Zero();
  h(0) = 1.0;

  Eigen::Matrix<double, N, 1> x0 = Eigen::Matrix<double, N, 1>::Zero();
  Eigen::Matrix<double, N, N> p0 = Eigen::Matrix<double, N, N>::Zero();
  for (int i = 0; i < N; ++i) p0(i, i) = std::pow(1e2, 2 * i) * (i == 0 ? r : 1.0);
  tp::CovarianceKalmanFilter<N> cov(x0, p0);
  Eigen::Matrix<double, N, 1> x = x0;
  auto ud = tp::ud_factorize<N>(p0);

  double t = 0.0;
  double worst_state = 0.0;
  double worst_cov = 0.0;
  for (int k = 0; k < 100000; ++k) {
    const double dt = dt_dist(rng);
    t += dt;
    const auto phi = tp::markov_transition<N>(dt, alpha);
    const Eigen::Matrix<double, N, N> q = tp::spectral_density(alpha, sigma) * tp::markov_process_noise_unit<N>(dt, alpha);
    const auto qf = tp::ud_factorize<N>(q);
    tp::thornton_predict<N>(x, ud, phi, qf.U, qf.d);
    cov.predict(phi, q);
    const double z = 40.0 * std::sin(3.0 * t) + 15.0 * std::sin(11.0 * t + 1.0) + noise(rng);
    const auto iu = tp::bierman_update<N>(x, ud, h, z, r);
    const auto ic = cov.update(z, r, h);
    EXPECT_NEAR(iu.innovation, ic.innovation, 1e-9 * std::sqrt(ic.variance) + 1e-12);
    const Eigen::Matrix<double, N, N> pu = tp::ud_compose<N>(ud);
    const auto& pc = cov.covariance();
    worst_cov = std::max(worst_cov, scaled_error<N>(pu, pc));
    for (int i = 0; i < N; ++i) {
      worst_state = std::max(worst_state, std::abs(x(i) - cov.state()(i)) / std::sqrt(pc(i, i)));
    }
  }
  // Differences relative to each state's own uncertainty (the natural scale of an error).
  EXPECT_LT(worst_state, 1e-9);
  EXPECT_LT(worst_cov, 1e-9);
  ::testing::Test::RecordProperty("worst_state", std::to_string(worst_state));
  ::testing::Test::RecordProperty("worst_cov", std::to_string(worst_cov));
}

}  // namespace

TEST(Ud, FactorizeRoundTrip4) { check_factorize_roundtrip<4>(); }
TEST(Ud, FactorizeRoundTrip3) { check_factorize_roundtrip<3>(); }

TEST(Ud, FactorizeSemiDefinite) {
  Eigen::Matrix3d p = Eigen::Matrix3d::Zero();
  p(0, 0) = 4.0;  // rank one: only the first state uncertain
  const auto f = tp::ud_factorize<3>(p);
  EXPECT_EQ(f.d(1), 0.0);
  EXPECT_EQ(f.d(2), 0.0);
  EXPECT_LT((tp::ud_compose<3>(f) - p).cwiseAbs().maxCoeff(), 1e-15);
}

TEST(Ud, OneStepMatchesTextbook) {
  std::mt19937_64 rng(11);
  const Eigen::Matrix4d p = random_spd<4>(rng);
  const Eigen::Matrix4d phi = tp::jerk_transition(0.01, 3.0);
  const Eigen::Matrix4d q = tp::jerk_process_noise(0.01, 3.0, 5e3);
  Eigen::Vector4d x(1.0, 2.0, 3.0, 4.0);
  auto f = tp::ud_factorize<4>(p);
  const auto qf = tp::ud_factorize<4>(q);
  tp::thornton_predict<4>(x, f, phi, qf.U, qf.d);
  const Eigen::Matrix4d p_pred = phi * p * phi.transpose() + q;
  EXPECT_LT(scaled_error<4>(tp::ud_compose<4>(f), p_pred), 1e-13);
  const Eigen::Vector4d x_pred = phi * Eigen::Vector4d(1.0, 2.0, 3.0, 4.0);
  EXPECT_LT((x - x_pred).norm(), 1e-12 * x_pred.norm());

  // Bierman with a general h against K = PHᵀ/(HPHᵀ+r), P − KHP.
  const Eigen::RowVector4d h(0.3, -1.0, 0.02, 0.0);
  const double r = 0.5;
  const double z = 7.0;
  const Eigen::Vector4d k = p_pred * h.transpose() / (h * p_pred * h.transpose() + r);
  const Eigen::Vector4d x_ref = x + k * (z - h.dot(x));
  const Eigen::Matrix4d p_ref = p_pred - k * h * p_pred;
  tp::bierman_update<4>(x, f, h, z, r);
  EXPECT_LT(scaled_error<4>(tp::ud_compose<4>(f), p_ref), 1e-11);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(x(i), x_ref(i), 1e-10 * std::sqrt(p_ref(i, i)));
}

TEST(Ud, LongRunMatchesJosephJerk) { check_long_run_equivalence<4>(1234); }
TEST(Ud, LongRunMatchesJosephAccel) { check_long_run_equivalence<3>(4321); }

TEST(Ud, StructuredVariantsMatchGeneral) {
  std::mt19937_64 rng(21);
  std::normal_distribution<double> g;
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Matrix4d p = random_spd<4>(rng);
    const Eigen::Matrix4d q = random_spd<4>(rng) * 1e-3;
    Eigen::Matrix4d phi = Eigen::Matrix4d::Zero();
    for (int i = 0; i < 4; ++i)
      for (int j = i; j < 4; ++j) phi(i, j) = g(rng);
    Eigen::Vector4d x1(g(rng), g(rng), g(rng), g(rng));
    Eigen::Vector4d x2 = x1;
    auto f1 = tp::ud_factorize<4>(p);
    auto f2 = f1;
    const auto qf = tp::ud_factorize<4>(q);
    tp::thornton_predict<4>(x1, f1, phi, qf.U, qf.d);
    tp::thornton_predict_upper<4>(x2, f2, phi, qf.U, qf.d);
    const Eigen::Matrix4d p1 = tp::ud_compose<4>(f1);
    EXPECT_LT(scaled_error<4>(tp::ud_compose<4>(f2), p1), 1e-10);
    EXPECT_LT((x1 - x2).norm(), 1e-12 * (1.0 + x1.norm()));
    EXPECT_EQ(f2.U(1, 0), 0.0);
    const double z = g(rng);
    const auto i1 = tp::bierman_update<4>(x1, f1, Eigen::RowVector4d(1, 0, 0, 0), z, 0.3);
    const auto i2 = tp::bierman_update_first<4>(x2, f2, z, 0.3);
    EXPECT_NEAR(i1.innovation, i2.innovation, 1e-12 * (1.0 + std::abs(i1.innovation)));
    EXPECT_NEAR(i1.variance, i2.variance, 1e-12 * i1.variance);
    EXPECT_LT(scaled_error<4>(tp::ud_compose<4>(f2), tp::ud_compose<4>(f1)), 1e-10);
  }
}
