// Checks the exact discrete jerk / Singer models against the matrix exponential (Van Loan)
// and their convergence to the αT → 0 limit forms of Eq. 3.37–3.38 / 3.25.
#include "telementor/predictor/models.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <unsupported/Eigen/MatrixFunctions>

namespace tp = telementor::predictor;

namespace {

template <int N>
Eigen::Matrix<double, N, N> continuous_f(double alpha) {
  Eigen::Matrix<double, N, N> f = Eigen::Matrix<double, N, N>::Zero();
  for (int i = 0; i + 1 < N; ++i) f(i, i + 1) = 1.0;
  f(N - 1, N - 1) = -alpha;
  return f;
}

// Van Loan (1978): expm([[-F, GqGᵀ],[0, Fᵀ]]·T) = [[·, B12],[0, B22]], Φ = B22ᵀ, Q = Φ·B12.
template <int N>
std::pair<Eigen::Matrix<double, N, N>, Eigen::Matrix<double, N, N>> van_loan(double T, double alpha, double q) {
  Eigen::Matrix<double, 2 * N, 2 * N> m = Eigen::Matrix<double, 2 * N, 2 * N>::Zero();
  const auto f = continuous_f<N>(alpha);
  m.template topLeftCorner<N, N>() = -f;
  m(N - 1, 2 * N - 1) = q;
  m.template bottomRightCorner<N, N>() = f.transpose();
  const Eigen::Matrix<double, 2 * N, 2 * N> e = (m * T).exp();
  const Eigen::Matrix<double, N, N> phi = e.template bottomRightCorner<N, N>().transpose();
  const Eigen::Matrix<double, N, N> Q = phi * e.template topRightCorner<N, N>();
  return {phi, Q};
}

// Largest |A−B|ᵢⱼ / sqrt(|Bᵢᵢ Bⱼⱼ|): relative to the natural scale of each entry.
template <int N>
double scaled_error(const Eigen::Matrix<double, N, N>& a, const Eigen::Matrix<double, N, N>& b) {
  double worst = 0.0;
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j)
      worst = std::max(worst, std::abs(a(i, j) - b(i, j)) / std::sqrt(std::abs(b(i, i) * b(j, j))));
  return worst;
}

template <int N>
double relative_entry_error(const Eigen::Matrix<double, N, N>& a, const Eigen::Matrix<double, N, N>& b) {
  double worst = 0.0;
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j) {
      if (b(i, j) == 0.0) {
        worst = std::max(worst, std::abs(a(i, j)));
      } else {
        worst = std::max(worst, std::abs(a(i, j) / b(i, j) - 1.0));
      }
    }
  return worst;
}

template <int N>
void check_against_expm() {
  // T = 1 s covers every αT; Q(T, α) = T^{a+b+1}·Q̃(αT), checked separately at T = 1 ms.
  // Van Loan's own exp(+αT) block limits it as a reference to moderate αT; larger αT is
  // checked against independent references below.
  for (double alpha : {0.0, 1e-6, 1e-3, 0.1, 0.5, 1.0, 2.0, 5.0}) {
    SCOPED_TRACE(alpha);
    const auto [phi_ref, q_ref] = van_loan<N>(1.0, alpha, 1.0);
    const auto phi = tp::markov_transition<N>(1.0, alpha);
    const auto q = tp::markov_process_noise_unit<N>(1.0, alpha);
    EXPECT_LT((phi - phi_ref).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_LT(scaled_error<N>(q, q_ref), 1e-11);
  }
  for (double T : {0.5e-3, 1e-3, 8.7e-3, 20e-3}) {
    for (double alpha : {0.5, 30.0}) {
      SCOPED_TRACE(T);
      const Eigen::Matrix<double, N, N> ft = continuous_f<N>(alpha) * T;
      const Eigen::Matrix<double, N, N> phi_ref = ft.exp();
      EXPECT_LT((tp::markov_transition<N>(T, alpha) - phi_ref).cwiseAbs().maxCoeff(), 1e-14);
      // Scaling law Q(T, α) = T^{a+b+1} Q̃(αT): compare with Van Loan at T' = 1, α' = αT.
      const auto q1 = van_loan<N>(1.0, alpha * T, 1.0).second;
      const auto q = tp::markov_process_noise_unit<N>(T, alpha);
      Eigen::Matrix<double, N, N> scaled;
      for (int i = 0; i < N; ++i)
        for (int j = 0; j < N; ++j) scaled(i, j) = q(i, j) / std::pow(T, (N - 1 - i) + (N - 1 - j) + 1);
      EXPECT_LT(scaled_error<N>(scaled, q1), 1e-11);
    }
  }
}

template <int N>
void check_series_against_quadrature() {
  // Q̃(x) by its series (x ≤ 0.25, every servo step) and by the quadrature agree to rounding,
  // from x = 0 (the pure chain) to the switch between them.
  for (double x : {0.0, 1e-9, 1e-6, 1e-4, 1e-3, 3.7e-3, 0.01, 0.05, 0.1, 0.2, tp::detail::kNoiseSeriesMaxX}) {
    const auto a = tp::detail::markov_unit_noise_series<N>(x);
    const auto b = tp::detail::markov_unit_noise_quadrature<N>(x);
    for (int i = 0; i < N; ++i)
      for (int j = 0; j < N; ++j) EXPECT_NEAR(a[i][j] / b[i][j], 1.0, 2e-15) << "x=" << x << " [" << i << "][" << j << "]";
  }
}

template <int N>
void check_symmetric_psd() {
  for (double T : {1e-4, 1e-3, 0.02, 1.0}) {
    for (double alpha : {0.0, 0.01, 1.0, 50.0, 1000.0}) {
      const Eigen::Matrix<double, N, N> q = tp::markov_process_noise_unit<N>(T, alpha);
      EXPECT_EQ(q, q.transpose());
      // Eigenvalues of the diagonally scaled matrix: PSD without scale-induced round-off.
      Eigen::Matrix<double, N, 1> s = q.diagonal().cwiseSqrt().cwiseInverse();
      const Eigen::Matrix<double, N, N> c = s.asDiagonal() * q * s.asDiagonal();
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, N, N>> eig(c);
      EXPECT_GT(eig.eigenvalues().minCoeff(), -1e-12) << "T=" << T << " alpha=" << alpha;
    }
  }
}

template <int N>
void check_limit_convergence() {
  // Hold q = 2ασ² fixed as α → 0: the exact forms approach the limit forms at rate O(αT),
  // and never lose accuracy to cancellation however small αT gets.
  const double T = 1e-3;
  const double q = 1e8;
  double previous = 1.0;
  for (double alpha : {1e2, 1e1, 1.0, 1e-1, 1e-2, 1e-4, 1e-6, 1e-9}) {
    const double sigma = std::sqrt(q / (2.0 * alpha));
    Eigen::Matrix<double, N, N> q_exact;
    if constexpr (N == 4) {
      q_exact = tp::jerk_process_noise(T, alpha, sigma);
      EXPECT_LT(relative_entry_error<N>(tp::jerk_transition(T, alpha), tp::jerk_transition_limit(T)),
                2.0 * alpha * T + 1e-15);
      EXPECT_LT(relative_entry_error<N>(q_exact, tp::jerk_process_noise_limit(T, q)), 2.0 * alpha * T + 1e-13);
    } else {
      q_exact = tp::accel_process_noise(T, alpha, sigma);
      EXPECT_LT(relative_entry_error<N>(tp::accel_transition(T, alpha), tp::accel_transition_limit(T)),
                2.0 * alpha * T + 1e-15);
      EXPECT_LT(relative_entry_error<N>(q_exact, tp::accel_process_noise_limit(T, q)), 2.0 * alpha * T + 1e-13);
    }
    const double err = relative_entry_error<N>(q_exact, tp::markov_process_noise_limit<N>(T, q));
    EXPECT_LE(err, previous);
    previous = err;
  }
  EXPECT_LT(previous, 1e-11);  // αT = 1e-12 at the last step
}

// Singer (1970) closed forms of Q/q: free of cancellation once αT is large.
Eigen::Matrix3d singer_closed_form(double T, double a) {
  const double x = a * T;
  const double e1 = std::exp(-x);
  const double e2 = std::exp(-2.0 * x);
  Eigen::Matrix3d q;
  q(0, 0) = (1.0 - e2 + 2.0 * x + 2.0 * x * x * x / 3.0 - 2.0 * x * x - 4.0 * x * e1) / (2.0 * std::pow(a, 5));
  q(0, 1) = (e2 + 1.0 - 2.0 * e1 + 2.0 * x * e1 - 2.0 * x + x * x) / (2.0 * std::pow(a, 4));
  q(0, 2) = (1.0 - e2 - 2.0 * x * e1) / (2.0 * std::pow(a, 3));
  q(1, 1) = (4.0 * e1 - 3.0 - e2 + 2.0 * x) / (2.0 * std::pow(a, 3));
  q(1, 2) = (e2 + 1.0 - 2.0 * e1) / (2.0 * a * a);
  q(2, 2) = (1.0 - e2) / (2.0 * a);
  q(1, 0) = q(0, 1);
  q(2, 0) = q(0, 2);
  q(2, 1) = q(1, 2);
  return q;
}

// Brute-force composite Simpson in long double of ∫₀¹ c(u)c(u)ᵀ du, c from the closed forms.
Eigen::Matrix4d jerk_unit_noise_simpson(double x) {
  const int n = 200000;
  long double acc[4][4] = {};
  for (int k = 0; k <= n; ++k) {
    const long double u = static_cast<long double>(k) / n;
    const long double w = (k == 0 || k == n) ? 1.0L : (k % 2 ? 4.0L : 2.0L);
    const long double xu = x * u;
    const long double e = std::exp(-xu);
    const long double xl = x;
    const long double c[4] = {(xu * xu / 2 - xu + 1 - e) / (xl * xl * xl), (xu - 1 + e) / (xl * xl), (1 - e) / xl, e};
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) acc[i][j] += w * c[i] * c[j];
  }
  Eigen::Matrix4d q;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) q(i, j) = static_cast<double>(acc[i][j] / (3.0L * n));
  return q;
}

}  // namespace

TEST(Models, LargeAlphaTAgainstIndependentReferences) {
  for (double alpha : {5.0, 20.0, 100.0, 1000.0}) {
    SCOPED_TRACE(alpha);
    const Eigen::Matrix3d singer = tp::markov_process_noise_unit<3>(1.0, alpha);
    EXPECT_LT(scaled_error<3>(singer, singer_closed_form(1.0, alpha)), 1e-12);
    // [v, a, j] of the jerk model is itself a Singer chain.
    const Eigen::Matrix4d jerk = tp::markov_process_noise_unit<4>(1.0, alpha);
    EXPECT_LT(scaled_error<3>(Eigen::Matrix3d(jerk.bottomRightCorner<3, 3>()), singer_closed_form(1.0, alpha)),
              1e-12);
    if (alpha <= 100.0) {
      EXPECT_LT(scaled_error<4>(jerk, jerk_unit_noise_simpson(alpha)), 1e-9);
    }
  }
}

TEST(Models, JerkMatchesMatrixExponential) { check_against_expm<4>(); }
TEST(Models, AccelMatchesMatrixExponential) { check_against_expm<3>(); }
TEST(Models, JerkNoiseSymmetricPsd) { check_symmetric_psd<4>(); }
TEST(Models, AccelNoiseSymmetricPsd) { check_symmetric_psd<3>(); }
TEST(Models, NoiseSeriesMatchesTheQuadratureUpToItsSwitch) {
  check_series_against_quadrature<4>();
  check_series_against_quadrature<3>();
}
TEST(Models, JerkConvergesToLimitForms) { check_limit_convergence<4>(); }
TEST(Models, AccelConvergesToLimitForms) { check_limit_convergence<3>(); }

TEST(Models, LimitFormsMatchThesis) {
  const double T = 2e-3;
  const double q = 3.0;
  const Eigen::Matrix4d Q = tp::jerk_process_noise_limit(T, q);
  EXPECT_DOUBLE_EQ(Q(0, 0), q * std::pow(T, 7) / 252.0);
  EXPECT_DOUBLE_EQ(Q(0, 1), q * std::pow(T, 6) / 72.0);
  EXPECT_DOUBLE_EQ(Q(0, 2), q * std::pow(T, 5) / 30.0);
  EXPECT_DOUBLE_EQ(Q(0, 3), q * std::pow(T, 4) / 24.0);
  EXPECT_DOUBLE_EQ(Q(1, 1), q * std::pow(T, 5) / 20.0);
  EXPECT_DOUBLE_EQ(Q(2, 3), q * T * T / 2.0);
  EXPECT_DOUBLE_EQ(Q(3, 3), q * T);
  const Eigen::Matrix4d phi = tp::jerk_transition_limit(T);
  EXPECT_DOUBLE_EQ(phi(0, 3), T * T * T / 6.0);
  EXPECT_DOUBLE_EQ(phi(1, 3), T * T / 2.0);
  // Singer's Eq. 3.22 closed form at a comfortable αT.
  const double alpha = 40.0;
  const double x = alpha * T;
  const Eigen::Matrix3d s = tp::accel_transition(T, alpha);
  EXPECT_NEAR(s(0, 2), (-1.0 + x + std::exp(-x)) / (alpha * alpha), 1e-15);
  EXPECT_NEAR(s(1, 2), (1.0 - std::exp(-x)) / alpha, 1e-15);
  EXPECT_DOUBLE_EQ(s(2, 2), std::exp(-x));
  EXPECT_DOUBLE_EQ(s(0, 0), 1.0);
}
