#include "telementor/predictor/imm.hpp"

#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <utility>

#if defined(__GNUC__) && defined(__x86_64__)
#include <immintrin.h>
#define TM_IMM_AVX 1
#else
#define TM_IMM_AVX 0
#endif

#include "telementor/error.hpp"
#include "telementor/predictor/models.hpp"

namespace telementor::predictor {

namespace {

// Index of element (i, j) of a symmetric 4×4 in the 10-entry upper-triangle storage.
constexpr int sym(int i, int j) noexcept {
  if (i > j) std::swap(i, j);
  return i * 4 - i * (i + 1) / 2 + j;
}
static_assert(sym(0, 0) == 0 && sym(0, 3) == 3 && sym(1, 1) == 4 && sym(2, 3) == 8 && sym(3, 3) == 9 && sym(3, 1) == 6);

// The loops over the 4 states and 10 covariance entries are unrolled so that every sym()
// index folds to a constant: left as loops, the index arithmetic costs as much as the math.
#define TM_UNROLL_4 _Pragma("GCC unroll 4")

// e^x for the likelihood weights, x ≤ 0 (the exponents less their maximum), clamped to
// [−700, 0] (e^−700 ≈ 1e−304 is still a normal number; a NaN exponent counts as −700). Our
// own, not Eigen's exp, so that the AVX path (ImmBankAvx::likelihood_exp) can repeat it
// operation for operation, four lanes at once:
// x = n·ln 2 + r (Cody–Waite, |r| ≤ ln 2 / 2), e^r by its Taylor polynomial to r¹¹ (relative
// error < 1e−15), times 2^n built exactly (n ≥ −1010: normal).
inline constexpr double kExpClamp = -700.0;
inline constexpr double kLog2e = 1.4426950408889634074;
inline constexpr double kLn2Hi = 0.693145751953125;           // ln 2's first 20 bits: n·kLn2Hi is exact
inline constexpr double kLn2Lo = 1.42860682030941723212e-6;   // the rest
inline constexpr double kExpTaylor[12] = {1.0,
                                          1.0,
                                          1.0 / 2.0,
                                          1.0 / 6.0,
                                          1.0 / 24.0,
                                          1.0 / 120.0,
                                          1.0 / 720.0,
                                          1.0 / 5040.0,
                                          1.0 / 40320.0,
                                          1.0 / 362880.0,
                                          1.0 / 3628800.0,
                                          1.0 / 39916800.0};

template <int L>
Eigen::Array<double, L, 1> likelihood_exp(const Eigen::Array<double, L, 1>& x_in) noexcept {
  using A = Eigen::Array<double, L, 1>;
  // Into [kExpClamp, 0], NaN to kExpClamp (as AVX's max(x, c) then min(·, 0) take it): n stays
  // a small integer whatever the exponent, so its conversion is defined.
  A x = (x_in > kExpClamp).select(x_in, A::Constant(kExpClamp));
  x = (x < 0.0).select(x, A::Zero());
  const A n = (x * kLog2e + 0.5).floor();
  const A r = (x - n * kLn2Hi) - n * kLn2Lo;
  A p = A::Constant(kExpTaylor[11]);
  for (int k = 10; k >= 0; --k) p = p * r + kExpTaylor[k];
  A scale;
  for (int l = 0; l < L; ++l)  // 2^n from its bits, as the AVX path builds it
    scale(l) = std::bit_cast<double>(static_cast<std::uint64_t>(static_cast<std::int64_t>(n(l)) + 1023) << 52);
  return p * scale;
}

}  // namespace

std::string ImmConfig::validate() const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!positive(resolution_mm)) return "resolution_mm must be finite and > 0";
  if (!positive(alpha_per_s)) return "alpha_per_s must be finite and > 0";
  if (!positive(sigma_low_mm_s3)) return "sigma_low_mm_s3 must be finite and > 0";
  if (!positive(sigma_high_mm_s3) || sigma_high_mm_s3 < sigma_low_mm_s3)
    return "sigma_high_mm_s3 must be finite and >= sigma_low_mm_s3";
  if (models < 2 || models > kImmMaxModels) return "models must be between 2 and " + std::to_string(kImmMaxModels);
  if (!positive(switch_rate_per_s)) return "switch_rate_per_s must be finite and > 0";
  if (!positive(initial_speed_mm_s)) return "initial_speed_mm_s must be finite and > 0";
  if (!positive(initial_acceleration_mm_s2)) return "initial_acceleration_mm_s2 must be finite and > 0";
  if (!(std::isfinite(vibration_split_hz) && vibration_split_hz >= 0.0)) return "vibration_split_hz must be finite and >= 0";
  if (!positive(vibration_window_s)) return "vibration_window_s must be finite and > 0";
  if (!positive(shadow_follow_s)) return "shadow_follow_s must be finite and > 0";
  if (!positive(shadow_rise_s)) return "shadow_rise_s must be finite and > 0";
  if (!positive(shadow_residual_window_s)) return "shadow_residual_window_s must be finite and > 0";
  if (!(shadow_velocity_share >= 0.0 && shadow_velocity_share <= 1.0)) return "shadow_velocity_share must be in [0, 1]";
  return {};
}

double ImmConfig::sigma_mm_s3(int m) const noexcept {
  const double f = models > 1 ? static_cast<double>(m) / static_cast<double>(models - 1) : 0.0;
  return sigma_low_mm_s3 * std::pow(sigma_high_mm_s3 / sigma_low_mm_s3, f);
}

void ImmStepModel::prepare(double dt, const ImmConfig& config) noexcept {
  if (dt == dt_s) return;
  dt_s = dt;
  phi = markov_transition<4>(dt, config.alpha_per_s);
  unit_noise = markov_process_noise_unit<4>(dt, config.alpha_per_s);
  if (!(config.vibration_split_hz > 0.0)) return;
  // 1 − e^{−x} on one packet of exponentials: at dt ≤ 0.1 s every x ≥ 1e-4, where the rounding
  // of the difference stays below 1e-12.
  const Eigen::Array4d x(dt / config.shadow_residual_window_s, dt / config.vibration_window_s,
                         dt / config.shadow_follow_s, dt / config.shadow_rise_s);
  const Eigen::Array4d w = 1.0 - (-x).exp();
  shadow_residual = w(0);
  shadow_window = w(1);
  shadow_follow = w(2);
  shadow_rise = w(3);
  // The split. The matched one-pole it replaces (y += (1 − e^{−ω_c·dt})·(x − y)) is the analog
  // filter only far below Nyquist: at 105 Hz it passed half of a 31.5 Hz vibration as motion,
  // so the detector saw a vibration's share of the energy as 0.55 (weight 0.31) where the
  // analog split sees 0.82 (0.66), and the family's vibrating members at 100–150 Hz erred up to
  // 2× the best fixed σ_j in acceleration (ImmConfig::vibration_split_hz). Prewarped Tustin
  // keeps the cutoff where it is set at every rate and puts its zero at Nyquist (here 0.89,
  // weight 0.79).
  const double cycles = config.vibration_split_hz * dt;  // the cutoff in cycles per sample; Nyquist is 0.5
  split_passes_all = !(cycles < 0.45);
  if (split_passes_all) {
    split_gain = 1.0;
    split_feedback = 0.0;
    return;
  }
  const double k = std::tan(std::numbers::pi * cycles);
  split_gain = k / (1.0 + k);
  split_feedback = (k - 1.0) / (1.0 + k);
}

namespace detail {

namespace {
std::atomic<bool> avx_allowed{true};  // read at construction only
}  // namespace

bool imm_avx_available() noexcept {
#if TM_IMM_AVX
  static const bool has = __builtin_cpu_supports("avx") != 0;
  return has;
#else
  return false;
#endif
}

void set_imm_avx_allowed(bool allowed) noexcept { avx_allowed.store(allowed, std::memory_order_relaxed); }

#if TM_IMM_AVX
// ImmBank<4>'s mixing and per-model steps on 256-bit registers: one lane per axis, one
// operation for all four where SSE2 needs two. These functions carry the AVX target themselves
// (only they are compiled for it, and only called when the CPU has it), and they repeat the
// generic code's operations in its order, without fused multiply-adds, so that the results
// are bitwise the generic path's: only the width of the registers differs. What they inline
// (Eigen's element access) stays inside them: no out-of-line function exists in two
// instruction sets, so a CPU without AVX never meets an AVX instruction.
struct ImmBankAvx {
  using Bank = ImmBank<4>;
  using Lanes = Bank::Lanes;

  __attribute__((target("avx"))) static __m256d ld(const Lanes& a) noexcept { return _mm256_loadu_pd(a.data()); }
  __attribute__((target("avx"))) static void st(Lanes& a, __m256d v) noexcept { _mm256_storeu_pd(a.data(), v); }
  __attribute__((target("avx"))) static __m256d set1(double v) noexcept { return _mm256_set1_pd(v); }
  __attribute__((target("avx"))) static __m256d add(__m256d a, __m256d b) noexcept { return _mm256_add_pd(a, b); }
  __attribute__((target("avx"))) static __m256d sub(__m256d a, __m256d b) noexcept { return _mm256_sub_pd(a, b); }
  __attribute__((target("avx"))) static __m256d mul(__m256d a, __m256d b) noexcept { return _mm256_mul_pd(a, b); }

  __attribute__((target("avx"))) static void mix(Bank& k, double dt_s) noexcept {
    const int models = k.models_;
    const double p = -std::expm1(-k.config_.switch_rate_per_s * dt_s);
    const double a = p / static_cast<double>(models - 1);
    const double b = 1.0 - p;
    __m256d mean[4];
    for (auto& e : mean) e = _mm256_setzero_pd();
    for (int m = 0; m < models; ++m) {
      const auto i = static_cast<std::size_t>(m);
      const __m256d mu = ld(k.mu_[i]);
      TM_UNROLL_4
      for (int c = 0; c < 4; ++c) mean[c] = add(mean[c], mul(mu, ld(k.x_[i][static_cast<std::size_t>(c)])));
    }
    __m256d d[kImmMaxModels][4];
    __m256d shared[10];
    for (auto& e : shared) e = _mm256_setzero_pd();
    for (int m = 0; m < models; ++m) {
      const auto i = static_cast<std::size_t>(m);
      const __m256d mu = ld(k.mu_[i]);
      TM_UNROLL_4
      for (int c = 0; c < 4; ++c) d[i][c] = sub(ld(k.x_[i][static_cast<std::size_t>(c)]), mean[c]);
      TM_UNROLL_4
      for (int r = 0; r < 4; ++r)
        TM_UNROLL_4
        for (int c = r; c < 4; ++c) {
          Lanes& e = k.p_[i][static_cast<std::size_t>(sym(r, c))];
          const __m256d v = add(ld(e), mul(d[i][r], d[i][c]));
          st(e, v);
          shared[sym(r, c)] = add(shared[sym(r, c)], mul(mu, v));
        }
    }
    const __m256d av = set1(a);
    for (auto& e : shared) e = mul(e, av);
    for (int m = 0; m < models; ++m) {
      const auto i = static_cast<std::size_t>(m);
      const __m256d own = mul(set1(b - a), ld(k.mu_[i]));
      const __m256d c = add(av, own);
      const __m256d inv_c = _mm256_div_pd(set1(1.0), c);
      const __m256d f = mul(own, inv_c);
      __m256d e[4];
      TM_UNROLL_4
      for (int q = 0; q < 4; ++q) {
        e[q] = mul(f, d[i][q]);
        st(k.x_[i][static_cast<std::size_t>(q)], add(mean[q], e[q]));
      }
      TM_UNROLL_4
      for (int r = 0; r < 4; ++r)
        TM_UNROLL_4
        for (int q = r; q < 4; ++q) {
          Lanes& v = k.p_[i][static_cast<std::size_t>(sym(r, q))];
          st(v, sub(mul(add(shared[sym(r, q)], mul(own, ld(v))), inv_c), mul(e[r], e[q])));
        }
      st(k.mu_[i], c);
    }
  }

  // Φ's upper triangle, broadcast once for all the models.
  struct Phi {
    __m256d f[4][4];
  };
  __attribute__((target("avx"))) static Phi broadcast(const Eigen::Matrix4d& phi) noexcept {
    Phi out;
    for (int r = 0; r < 4; ++r)
      for (int c = r; c < 4; ++c) out.f[r][c] = set1(phi(r, c));
    return out;
  }

  // One jerk model's prediction over the step (when `predict`, with spectral density q per
  // lane) and its correction by z, in place; the innovation ν and 1/s. The generic kf_step's
  // operations in its order (q·Q₁ as q times the entry, which for a model's one q is the
  // product the generic code forms before it broadcasts).
  __attribute__((target("avx"))) static void kf(Bank::State& xs, Bank::Cov& Ps, __m256d q, __m256d z, double r_noise,
                                                bool predict, const Phi& phi, const Eigen::Matrix4d& unit_noise,
                                                __m256d& nu, __m256d& inv_s) noexcept {
    const auto& f = phi.f;
    __m256d x[4], P[10];
    TM_UNROLL_4
    for (int c = 0; c < 4; ++c) x[c] = ld(xs[static_cast<std::size_t>(c)]);
    for (int c = 0; c < 10; ++c) P[c] = ld(Ps[static_cast<std::size_t>(c)]);
    if (predict) {
      TM_UNROLL_4
      for (int r = 0; r < 3; ++r)
        TM_UNROLL_4
        for (int c = r + 1; c < 4; ++c) x[r] = add(x[r], mul(f[r][c], x[c]));
      x[3] = mul(x[3], f[3][3]);
      __m256d A[16];
      TM_UNROLL_4
      for (int r = 0; r < 4; ++r)
        TM_UNROLL_4
        for (int c = 0; c < 4; ++c) {
          __m256d v = r < 3 ? P[sym(r, c)] : mul(f[3][3], P[sym(3, c)]);
          TM_UNROLL_4
          for (int j = r + 1; j < 4; ++j) v = add(v, mul(f[r][j], P[sym(j, c)]));
          A[r * 4 + c] = v;
        }
      TM_UNROLL_4
      for (int c = 0; c < 4; ++c)
        TM_UNROLL_4
        for (int r = 0; r <= c; ++r) {
          __m256d v = add(mul(q, set1(unit_noise(r, c))), c < 3 ? A[r * 4 + c] : mul(f[3][3], A[r * 4 + 3]));
          TM_UNROLL_4
          for (int j = c + 1; j < 4; ++j) v = add(v, mul(A[r * 4 + j], f[c][j]));
          P[sym(r, c)] = v;
        }
    }
    nu = sub(z, x[kPosition]);
    const __m256d s = add(P[sym(0, 0)], set1(r_noise));
    inv_s = _mm256_div_pd(set1(1.0), s);
    const __m256d ph[4] = {P[sym(0, 0)], P[sym(0, 1)], P[sym(0, 2)], P[sym(0, 3)]};
    TM_UNROLL_4
    for (int c = 0; c < 4; ++c) x[c] = add(x[c], mul(nu, mul(ph[c], inv_s)));
    TM_UNROLL_4
    for (int r = 0; r < 4; ++r)
      TM_UNROLL_4
      for (int c = r; c < 4; ++c) P[sym(r, c)] = sub(P[sym(r, c)], mul(mul(ph[r], inv_s), ph[c]));
    TM_UNROLL_4
    for (int c = 0; c < 4; ++c) st(xs[static_cast<std::size_t>(c)], x[c]);
    for (int c = 0; c < 10; ++c) st(Ps[static_cast<std::size_t>(c)], P[c]);
  }

  // likelihood_exp on four lanes, the same operations in the same order; 2^n from n's bits
  // (AVX has no 256-bit integer shift: the two halves go through SSE's).
  __attribute__((target("avx"))) static __m256d likelihood_exp(__m256d x) noexcept {
    x = _mm256_min_pd(_mm256_max_pd(x, set1(kExpClamp)), _mm256_setzero_pd());
    const __m256d n = _mm256_floor_pd(add(mul(x, set1(kLog2e)), set1(0.5)));
    const __m256d r = sub(sub(x, mul(n, set1(kLn2Hi))), mul(n, set1(kLn2Lo)));
    __m256d p = set1(kExpTaylor[11]);
    for (int k = 10; k >= 0; --k) p = add(mul(p, r), set1(kExpTaylor[k]));
    const __m128i biased = _mm_add_epi32(_mm256_cvtpd_epi32(n), _mm_set1_epi32(1023));
    const __m128i lo = _mm_slli_epi64(_mm_cvtepi32_epi64(biased), 52);
    const __m128i hi = _mm_slli_epi64(_mm_cvtepi32_epi64(_mm_srli_si128(biased, 8)), 52);
    const __m256d scale = _mm256_castsi256_pd(_mm256_insertf128_si256(_mm256_castsi128_si256(lo), hi, 1));
    return mul(p, scale);
  }

  // weigh's first loop: μ_m ← μ_m · e^{exponent − best} / √s, and their sum.
  __attribute__((target("avx"))) static void likelihoods(Bank& k, const std::array<Lanes, kImmMaxModels>& exponent,
                                                         const std::array<Lanes, kImmMaxModels>& inv_sqrt_s,
                                                         const Lanes& best, Lanes& total) noexcept {
    const __m256d b = ld(best);
    __m256d sum = _mm256_setzero_pd();
    for (int m = 0; m < k.models_; ++m) {
      const auto i = static_cast<std::size_t>(m);
      const __m256d mu = mul(ld(k.mu_[i]), mul(likelihood_exp(sub(ld(exponent[i]), b)), ld(inv_sqrt_s[i])));
      st(k.mu_[i], mu);
      sum = add(sum, mu);
    }
    st(total, sum);
  }

  // Every model's step (kf); the likelihoods' exponents and 1/√s, and their maximum per lane.
  __attribute__((target("avx"))) static void step(Bank& k, const Lanes& z_mm, bool predict, const ImmStepModel& model,
                                                  std::array<Lanes, kImmMaxModels>& exponent,
                                                  std::array<Lanes, kImmMaxModels>& inv_sqrt_s, Lanes& best) noexcept {
    const Phi phi = broadcast(model.phi);
    const __m256d z = ld(z_mm), half = set1(-0.5);
    // The shadow first: its step needs nothing of this sample's bank, so its chain of
    // dependent operations overlaps the models' instead of following them.
    if (k.config_.vibration_split_hz > 0.0) {
      __m256d nu, inv_s;
      kf(k.shadow_x_, k.shadow_p_, ld(k.shadow_q_), z, k.r_, predict, phi, model.unit_noise, nu, inv_s);
    }
    __m256d top = _mm256_set1_pd(-INFINITY);
    for (int m = 0; m < k.models_; ++m) {
      const auto i = static_cast<std::size_t>(m);
      __m256d nu, inv_s;
      kf(k.x_[i], k.p_[i], set1(k.q_[i]), z, k.r_, predict, phi, model.unit_noise, nu, inv_s);
      const __m256d ex = mul(mul(mul(half, nu), nu), inv_s);
      st(exponent[i], ex);
      st(inv_sqrt_s[i], _mm256_sqrt_pd(inv_s));
      // The generic best.max(e) is Eigen's maxpd(e, best): best when they are equal or one is
      // NaN. The same operand order here.
      top = _mm256_max_pd(ex, top);
    }
    st(best, top);
  }

};
#endif

template <int L>
ImmBank<L>::ImmBank(const ImmConfig& config) : config_(config), models_(config.models) {
  if (const std::string err = config.validate(); !err.empty()) throw InvalidArgument("IMM config: " + err);
  avx_ = L == 4 && avx_allowed.load(std::memory_order_relaxed) && imm_avx_available();
  r_ = config_.measurement_variance_mm2();
  for (int m = 0; m < models_; ++m) {
    q_[static_cast<std::size_t>(m)] = spectral_density(config_.alpha_per_s, config_.sigma_mm_s3(m));
    log_sigma_[static_cast<std::size_t>(m)] = std::log(config_.sigma_mm_s3(m));
  }
  reset();
}

template <int L>
void ImmBank<L>::reset() noexcept {
  initialized_ = false;
  for (auto& e : combined_) e.setZero();
  vibration_weight_.setZero();
  for (int m = 0; m < kImmMaxModels; ++m) {
    const auto i = static_cast<std::size_t>(m);
    for (auto& e : x_[i]) e.setZero();
    for (auto& e : p_[i]) e.setZero();
    mu_[i].setConstant(m < models_ ? 1.0 / models_ : 0.0);
  }
}

template <int L>
void ImmBank<L>::start(const Lanes& z_mm) noexcept {
  const double diag[4] = {r_, config_.initial_speed_mm_s * config_.initial_speed_mm_s,
                          config_.initial_acceleration_mm_s2 * config_.initial_acceleration_mm_s2, 0.0};
  for (int m = 0; m < models_; ++m) {
    const auto i = static_cast<std::size_t>(m);
    const double s = config_.sigma_mm_s3(m);
    x_[i] = {z_mm, Lanes::Zero(), Lanes::Zero(), Lanes::Zero()};
    for (auto& e : p_[i]) e.setZero();
    TM_UNROLL_4
    for (int k = 0; k < 3; ++k) p_[i][sym(k, k)].setConstant(diag[k]);
    p_[i][sym(3, 3)].setConstant(s * s);
    mu_[i].setConstant(1.0 / models_);
  }
  combined_ = x_[0];
  // The shadow starts as the calmest model: it follows the bank's σ_j only while no vibration
  // is seen, and a start that looks like one (noise) must not leave it at an agile σ_j.
  shadow_x_ = x_[0];
  shadow_p_ = p_[0];
  shadow_log_sigma_.setConstant(log_sigma_[0]);
  shadow_q_ = shadow_q(shadow_log_sigma_);
  shadow_low_.setZero();
  split_input_.setZero();
  residual_bank_.setZero();
  residual_shadow_.setZero();
  energy_high_.setZero();
  energy_low_.setZero();
  vibration_weight_.setZero();
  initialized_ = true;
}

// Interaction: model j starts from Σ_i μ_{i|j} (x_i, P_i + spread), μ_{i|j} ∝ π_ij μ_i. With a
// leave probability p shared evenly (π_ij = a for i ≠ j, b = 1 − p on the diagonal), every sum
// over i is a shared term plus model j's own, so mixing is O(M) instead of O(M²). Deviations
// are taken from the combined mean so the spread terms do not cancel against mm² positions.
template <int L>
void ImmBank<L>::mix(double dt_s) noexcept {
  const double p = -std::expm1(-config_.switch_rate_per_s * dt_s);
  const double a = p / static_cast<double>(models_ - 1);
  const double b = 1.0 - p;
  State mean{};
  for (auto& e : mean) e.setZero();
  for (int m = 0; m < models_; ++m)
    TM_UNROLL_4
    for (int k = 0; k < 4; ++k) mean[k] += mu_[static_cast<std::size_t>(m)] * x_[static_cast<std::size_t>(m)][k];
  std::array<State, kImmMaxModels> d;
  Cov shared{};
  for (auto& e : shared) e.setZero();
  for (int m = 0; m < models_; ++m) {
    const auto i = static_cast<std::size_t>(m);
    TM_UNROLL_4
    for (int k = 0; k < 4; ++k) d[i][k] = x_[i][k] - mean[k];
    // P_i + d_i d_iᵀ, the model's second moment about the mean.
    TM_UNROLL_4
    for (int r = 0; r < 4; ++r)
      TM_UNROLL_4
      for (int k = r; k < 4; ++k) {
        Lanes& e = p_[i][sym(r, k)];
        e += d[i][r] * d[i][k];
        shared[sym(r, k)] += mu_[i] * e;
      }
  }
  for (auto& e : shared) e *= a;  // only a·shared is used below
  for (int m = 0; m < models_; ++m) {
    const auto i = static_cast<std::size_t>(m);
    const Lanes own = (b - a) * mu_[i];
    const Lanes c = a + own;  // Σ_i π_ij μ_i (Σ μ = 1)
    const Lanes inv_c = c.inverse();
    const Lanes f = own * inv_c;
    State e;
    TM_UNROLL_4
    for (int k = 0; k < 4; ++k) {
      e[k] = f * d[i][k];
      x_[i][k] = mean[k] + e[k];
    }
    TM_UNROLL_4
    for (int r = 0; r < 4; ++r)
      TM_UNROLL_4
      for (int k = r; k < 4; ++k) {
        Lanes& v = p_[i][sym(r, k)];
        v = (shared[sym(r, k)] + own * v) * inv_c - e[r] * e[k];
      }
    mu_[i] = c;  // the predicted model probability, weighted by the likelihood below
  }
}

template <int L>
UpdateStatus ImmBank<L>::update(const Lanes& z_mm, double dt_s, const ImmStepModel& step) noexcept {
  if (!z_mm.allFinite() || !std::isfinite(dt_s) || dt_s < 0.0) return UpdateStatus::rejected;
  if (!initialized_) {
    start(z_mm);
    return UpdateStatus::initialized;
  }
  const bool predict = dt_s > 0.0;
#if TM_IMM_AVX
  if constexpr (L == 4) {
    if (avx_) {
      if (predict) ImmBankAvx::mix(*this, dt_s);
      std::array<Lanes, kImmMaxModels> exponent;
      std::array<Lanes, kImmMaxModels> inv_sqrt_s;
      Lanes best = Lanes::Constant(-INFINITY);
      ImmBankAvx::step(*this, z_mm, predict, step, exponent, inv_sqrt_s, best);
      weigh(exponent, inv_sqrt_s, best);
      if (config_.vibration_split_hz > 0.0) shadow_step(z_mm, predict, step);
      return UpdateStatus::ok;
    }
  }
#endif
  if (predict) mix(dt_s);
  // The likelihood N(ν; 0, s) as e^{−ν²/2s − max}/√s, the max taken out of the exponents so the
  // best model never underflows.
  std::array<Lanes, kImmMaxModels> exponent;
  std::array<Lanes, kImmMaxModels> inv_sqrt_s;
  Lanes best = Lanes::Constant(-INFINITY);
  if (config_.vibration_split_hz > 0.0) {
    Lanes nu, inv_s;
    kf_step(shadow_x_, shadow_p_, shadow_q_, z_mm, predict, step, nu, inv_s);
  }
  for (int m = 0; m < models_; ++m) {
    const auto i = static_cast<std::size_t>(m);
    Lanes nu, inv_s;
    kf_step(x_[i], p_[i], q_[i], z_mm, predict, step, nu, inv_s);
    exponent[i] = -0.5 * nu * nu * inv_s;
    inv_sqrt_s[i] = inv_s.sqrt();  // 1/√s from 1/s: one division per model, not two
    best = best.max(exponent[i]);
  }
  weigh(exponent, inv_sqrt_s, best);
  if (config_.vibration_split_hz > 0.0) shadow_step(z_mm, predict, step);
  return UpdateStatus::ok;
}

template <int L>
void ImmBank<L>::weigh(const std::array<Lanes, kImmMaxModels>& exponent, const std::array<Lanes, kImmMaxModels>& inv_sqrt_s,
                       const Lanes& best) noexcept {
  Lanes total = Lanes::Zero();
#if TM_IMM_AVX
  if constexpr (L == 4) {
    if (avx_) ImmBankAvx::likelihoods(*this, exponent, inv_sqrt_s, best, total);
  }
  if (!avx_)
#endif
    for (int m = 0; m < models_; ++m) {
      const auto i = static_cast<std::size_t>(m);
      mu_[i] *= likelihood_exp<L>(exponent[i] - best) * inv_sqrt_s[i];
      total += mu_[i];
    }
  // A lane whose every likelihood underflowed (a jump far outside all models) starts its
  // weights afresh.
  const auto good = (total > 0.0) && total.isFinite();
  const Lanes inv_total = total.inverse();
  const Lanes uniform = Lanes::Constant(1.0 / models_);
  for (int m = 0; m < models_; ++m) {
    const auto i = static_cast<std::size_t>(m);
    mu_[i] = good.select(mu_[i] * inv_total, uniform);
  }
  TM_UNROLL_4
  for (int k = 0; k < 4; ++k) {
    combined_[k].setZero();
    for (int m = 0; m < models_; ++m) combined_[k] += mu_[static_cast<std::size_t>(m)] * x_[static_cast<std::size_t>(m)][k];
  }
}

// One jerk model's prediction over the step (when `predict`, with spectral density q: one
// value for a model, one per lane for the shadow) and its correction by z; the innovation ν and
// 1/s for the likelihood.
template <int L>
template <class Q>
void ImmBank<L>::kf_step(State& x, Cov& P, const Q& q, const Lanes& z_mm, bool predict, const ImmStepModel& step,
                         Lanes& nu, Lanes& inv_s) const noexcept {
  const Eigen::Matrix4d& phi = step.phi;
  const Eigen::Matrix4d& unit_noise = step.unit_noise;
  if (predict) {
    // x ← Φx, Φ upper triangular: row r reads only rows ≥ r, so in place from the top.
    // Φ's first three diagonal entries are exactly 1 (the Taylor terms T⁰/0!), only the
    // jerk's decays: those multiplications are left out.
    TM_UNROLL_4
    for (int r = 0; r < 3; ++r)
      TM_UNROLL_4
      for (int k = r + 1; k < 4; ++k) x[r] += phi(r, k) * x[k];
    x[3] *= phi(3, 3);
    // P ← Φ·P·Φᵀ + q·Q₁ on the upper triangle: A = Φ·P, then P' = A·Φᵀ.
    std::array<Lanes, 16> A;
    TM_UNROLL_4
    for (int r = 0; r < 4; ++r)
      TM_UNROLL_4
      for (int k = 0; k < 4; ++k) {
        Lanes v = r < 3 ? P[sym(r, k)] : phi(3, 3) * P[sym(3, k)];
        TM_UNROLL_4
        for (int j = r + 1; j < 4; ++j) v += phi(r, j) * P[sym(j, k)];
        A[r * 4 + k] = v;
      }
    TM_UNROLL_4
    for (int k = 0; k < 4; ++k)
      TM_UNROLL_4
      for (int r = 0; r <= k; ++r) {
        Lanes v = q * unit_noise(r, k) + (k < 3 ? A[r * 4 + k] : phi(3, 3) * A[r * 4 + 3]);
        TM_UNROLL_4
        for (int j = k + 1; j < 4; ++j) v += A[r * 4 + j] * phi(k, j);
        P[sym(r, k)] = v;
      }
  }
  nu = z_mm - x[kPosition];
  const Lanes s = P[sym(0, 0)] + r_;
  inv_s = s.inverse();
  const State ph{P[sym(0, 0)], P[sym(0, 1)], P[sym(0, 2)], P[sym(0, 3)]};
  TM_UNROLL_4
  for (int k = 0; k < 4; ++k) x[k] += nu * (ph[k] * inv_s);
  TM_UNROLL_4
  for (int r = 0; r < 4; ++r)
    TM_UNROLL_4
    for (int k = r; k < 4; ++k) P[sym(r, k)] -= (ph[r] * inv_s) * ph[k];
}

// The shadow: one jerk model outside the bank (never mixed), whose σ_j follows the bank's
// effective σ_j (down over shadow_follow_s, up over the slower shadow_rise_s) except while a
// vibration is seen. The bank's
// acceleration minus the shadow's is split at vibration_split_hz: smooth motion the bank
// follows faster than the shadow leaves the difference below the split; a vibration the bank
// chases leaves it above. The share r of the energy above (averaged over vibration_window_s)
// sets w = r², and the output's acceleration is w · the shadow's + (1 − w) · the bank's.
template <int L>
void ImmBank<L>::shadow_step(const Lanes& z_mm, bool predict, const ImmStepModel& step) noexcept {
  const Lanes log_sigma = mean_log_sigma();
  const Lanes diff = combined_[kAcceleration] - shadow_x_[kAcceleration];
  // A correction without a step (dt = 0) moves none of the averages (1 − e^0) and leaves the
  // split's state as it is; a split that passes everything reads the whole difference as motion.
  const double window = predict ? step.shadow_window : 0.0;
  const double follow = predict ? step.shadow_follow : 0.0;
  const double rise = predict ? step.shadow_rise : 0.0;
  if (step.split_passes_all) {
    shadow_low_ = diff;
  } else if (predict) {
    shadow_low_ = step.split_gain * (diff + split_input_) - step.split_feedback * shadow_low_;
    split_input_ = diff;
  }
  const Lanes high = diff - shadow_low_;
  energy_high_ += window * (high * high - energy_high_);
  energy_low_ += window * (shadow_low_ * shadow_low_ - energy_low_);
  const Lanes total = energy_high_ + energy_low_;
  const Lanes r = (total > 0.0).select(energy_high_ / total, Lanes::Zero());
  vibration_weight_ = r * r;
  const Lanes towards = (log_sigma > shadow_log_sigma_).select(Lanes::Constant(rise), Lanes::Constant(follow));
  shadow_log_sigma_ += towards * (1.0 - vibration_weight_) * (log_sigma - shadow_log_sigma_);
  shadow_q_ = shadow_q(shadow_log_sigma_);  // for the next sample
  combined_[kAcceleration] =
      vibration_weight_ * shadow_x_[kAcceleration] + (1.0 - vibration_weight_) * combined_[kAcceleration];
  // The velocity leans on the shadow's only as far as the shadow still explains the samples:
  // ρ, the bank's mean squared residual over the shadow's (≤ 1), is near 1 when the vibration
  // is buried in the noise and near 0 when it stands out of it, where the bank tracks it.
  const double residual = predict ? step.shadow_residual : 0.0;
  const Lanes bank_res = z_mm - combined_[kPosition], shadow_res = z_mm - shadow_x_[kPosition];
  residual_bank_ += residual * (bank_res * bank_res - residual_bank_);
  residual_shadow_ += residual * (shadow_res * shadow_res - residual_shadow_);
  const Lanes rho = (residual_shadow_ > 0.0).select((residual_bank_ / residual_shadow_).min(1.0), Lanes::Ones());
  const Lanes wv = config_.shadow_velocity_share * vibration_weight_ * rho.sqrt().sqrt();
  combined_[kVelocity] = wv * shadow_x_[kVelocity] + (1.0 - wv) * combined_[kVelocity];
}

template <int L>
Eigen::Vector4d ImmBank<L>::state(int lane) const noexcept {
  return {combined_[0](lane), combined_[1](lane), combined_[2](lane), combined_[3](lane)};
}

template <int L>
typename ImmBank<L>::Lanes ImmBank<L>::mean_log_sigma() const noexcept {
  Lanes log_sigma = Lanes::Zero();
  for (int m = 0; m < models_; ++m)
    log_sigma += mu_[static_cast<std::size_t>(m)] * log_sigma_[static_cast<std::size_t>(m)];
  return log_sigma;
}

template <int L>
double ImmBank<L>::effective_sigma_mm_s3(int lane) const noexcept {
  return std::exp(mean_log_sigma()(lane));
}

template class ImmBank<1>;
template class ImmBank<4>;

}  // namespace detail

ImmJerkFilter::ImmJerkFilter(const ImmConfig& config) : bank_(config) {}

void ImmJerkFilter::reset() noexcept {
  bank_.reset();
  combined_.setZero();
}

UpdateStatus ImmJerkFilter::update(double z_mm, double dt_s) noexcept {
  if (bank_.initialized() && std::isfinite(dt_s) && dt_s > 0.0) model_.prepare(dt_s, config());
  const UpdateStatus status = bank_.update(detail::ImmBank<1>::Lanes::Constant(z_mm), dt_s, model_);
  if (status != UpdateStatus::rejected) combined_ = bank_.state(0);
  return status;
}

Eigen::Vector4d ImmJerkFilter::predict(double horizon_s) const noexcept {
  if (!(horizon_s > 0.0)) return combined_;
  return markov_transition<4>(horizon_s, config().alpha_per_s) * combined_;
}

ImmJerkFilter3::ImmJerkFilter3(const ImmConfig& config) : bank_(config) {}

void ImmJerkFilter3::reset() noexcept { bank_.reset(); }

UpdateStatus ImmJerkFilter3::update(const Eigen::Vector3d& z_mm, double dt_s) noexcept {
  if (bank_.initialized() && std::isfinite(dt_s) && dt_s > 0.0) model_.prepare(dt_s, config());
  return bank_.update(detail::ImmBank<4>::Lanes(z_mm.x(), z_mm.y(), z_mm.z(), z_mm.x()), dt_s, model_);
}

namespace {
MotionState pack(const std::array<Eigen::Vector4d, 3>& s) noexcept {
  MotionState k;
  for (int i = 0; i < 3; ++i) {
    const auto& v = s[static_cast<std::size_t>(i)];
    k.position_mm(i) = v(kPosition);
    k.velocity_mm_s(i) = v(kVelocity);
    k.acceleration_mm_s2(i) = v(kAcceleration);
    k.jerk_mm_s3(i) = v(kJerk);
  }
  return k;
}
}  // namespace

MotionState ImmJerkFilter3::state() const noexcept { return pack({bank_.state(0), bank_.state(1), bank_.state(2)}); }

MotionState ImmJerkFilter3::predict(double horizon_s) const noexcept {
  if (!(horizon_s > 0.0)) return state();
  const Eigen::Matrix4d phi = markov_transition<4>(horizon_s, config().alpha_per_s);
  return pack({phi * bank_.state(0), phi * bank_.state(1), phi * bank_.state(2)});
}

#undef TM_UNROLL_4

}  // namespace telementor::predictor
