#include "telementor/predictor/imm.hpp"

#include <algorithm>
#include <cmath>

#include "telementor/error.hpp"
#include "telementor/predictor/models.hpp"

namespace telementor::predictor {

namespace {

// P ← Φ·P·Φᵀ + q·Q₁ for the upper triangular Φ of the jerk chain, on the upper triangle only
// (then mirrored): about half the multiplications of the dense product, and exactly symmetric.
void predict_covariance(Eigen::Matrix4d& P, const Eigen::Matrix4d& phi, const Eigen::Matrix4d& unit_noise,
                        double q) noexcept {
  Eigen::Matrix4d a;  // Φ·P
  for (int i = 0; i < 4; ++i)
    for (int k = 0; k < 4; ++k) {
      double sum = 0.0;
      for (int j = i; j < 4; ++j) sum += phi(i, j) * P(j, k);
      a(i, k) = sum;
    }
  for (int k = 0; k < 4; ++k)
    for (int i = 0; i <= k; ++i) {
      double sum = q * unit_noise(i, k);
      for (int j = k; j < 4; ++j) sum += a(i, j) * phi(k, j);
      P(i, k) = sum;
      P(k, i) = sum;
    }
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
  return {};
}

double ImmConfig::sigma_mm_s3(int m) const noexcept {
  const double f = models > 1 ? static_cast<double>(m) / static_cast<double>(models - 1) : 0.0;
  return sigma_low_mm_s3 * std::pow(sigma_high_mm_s3 / sigma_low_mm_s3, f);
}

void ImmStepModel::prepare(double dt, double alpha_per_s) noexcept {
  if (dt == dt_s && alpha_per_s == alpha_) return;
  dt_s = dt;
  alpha_ = alpha_per_s;
  phi = markov_transition<4>(dt, alpha_per_s);
  unit_noise = markov_process_noise_unit<4>(dt, alpha_per_s);
}

ImmJerkFilter::ImmJerkFilter(const ImmConfig& config) : config_(config), models_(config.models) {
  if (const std::string err = config.validate(); !err.empty()) throw InvalidArgument("IMM config: " + err);
  r_ = config_.measurement_variance_mm2();
  for (int m = 0; m < models_; ++m) {
    q_[static_cast<std::size_t>(m)] = spectral_density(config_.alpha_per_s, config_.sigma_mm_s3(m));
  }
  reset();
}

void ImmJerkFilter::reset() noexcept {
  initialized_ = false;
  combined_.setZero();
  for (int m = 0; m < kImmMaxModels; ++m) {
    const auto i = static_cast<std::size_t>(m);
    x_[i].setZero();
    p_[i].setZero();
    mu_[i] = m < models_ ? 1.0 / models_ : 0.0;
  }
}

void ImmJerkFilter::start(double z_mm) noexcept {
  for (int m = 0; m < models_; ++m) {
    const auto i = static_cast<std::size_t>(m);
    const double s = config_.sigma_mm_s3(m);
    x_[i] = Eigen::Vector4d(z_mm, 0.0, 0.0, 0.0);
    p_[i] = Eigen::Vector4d(r_, config_.initial_speed_mm_s * config_.initial_speed_mm_s,
                            config_.initial_acceleration_mm_s2 * config_.initial_acceleration_mm_s2, s * s)
                .asDiagonal();
    mu_[i] = 1.0 / models_;
  }
  combined_ = x_[0];
  initialized_ = true;
}

// Interaction: model j starts from Σ_i μ_{i|j} (x_i, P_i + spread), μ_{i|j} ∝ π_ij μ_i. With a
// leave probability p shared evenly (π_ij = a for i ≠ j, b = 1 − p on the diagonal), every sum
// over i is a shared term plus model j's own, so mixing is O(M) instead of O(M²). Deviations
// are taken from the combined mean so the spread terms do not cancel against mm² positions.
void ImmJerkFilter::mix(double dt_s) noexcept {
  const double p = -std::expm1(-config_.switch_rate_per_s * dt_s);
  const double a = p / static_cast<double>(models_ - 1);
  const double b = 1.0 - p;
  Eigen::Vector4d mean = Eigen::Vector4d::Zero();
  for (int m = 0; m < models_; ++m) mean += mu_[static_cast<std::size_t>(m)] * x_[static_cast<std::size_t>(m)];
  std::array<Eigen::Vector4d, kImmMaxModels> d;
  Eigen::Matrix4d shared = Eigen::Matrix4d::Zero();
  for (int m = 0; m < models_; ++m) {
    const auto i = static_cast<std::size_t>(m);
    d[i] = x_[i] - mean;
    p_[i] += d[i] * d[i].transpose();  // P_i + d_i d_iᵀ, the model's second moment about the mean
    shared += mu_[i] * p_[i];
  }
  for (int m = 0; m < models_; ++m) {
    const auto i = static_cast<std::size_t>(m);
    const double own = (b - a) * mu_[i];
    const double c = a + own;  // Σ_i π_ij μ_i (Σ μ = 1)
    const Eigen::Vector4d e = (own / c) * d[i];
    x_[i] = mean + e;
    p_[i] = (a * shared + own * p_[i]) / c - e * e.transpose();
    mu_[i] = c;  // the predicted model probability, weighted by the likelihood below
  }
}

UpdateStatus ImmJerkFilter::update(double z_mm, double dt_s) noexcept {
  if (initialized_ && std::isfinite(dt_s) && dt_s > 0.0) model_.prepare(dt_s, config_.alpha_per_s);
  return update(z_mm, dt_s, model_);
}

UpdateStatus ImmJerkFilter::update(double z_mm, double dt_s, const ImmStepModel& step) noexcept {
  if (!std::isfinite(z_mm) || !std::isfinite(dt_s) || dt_s < 0.0) return UpdateStatus::rejected;
  if (!initialized_) {
    start(z_mm);
    return UpdateStatus::initialized;
  }
  const bool predict = dt_s > 0.0;
  if (predict) mix(dt_s);
  // The likelihood N(ν; 0, s) as e^{−ν²/2s − max}/√s: one exp and one sqrt per model (no log),
  // the max taken out of the exponents so the best model never underflows.
  std::array<double, kImmMaxModels> exponent{};
  std::array<double, kImmMaxModels> inv_sqrt_s{};
  double best = -INFINITY;
  for (int m = 0; m < models_; ++m) {
    const auto i = static_cast<std::size_t>(m);
    Eigen::Vector4d& x = x_[i];
    Eigen::Matrix4d& P = p_[i];
    if (predict) {
      x = step.phi.triangularView<Eigen::Upper>() * x;
      predict_covariance(P, step.phi, step.unit_noise, q_[i]);
    }
    const double nu = z_mm - x(kPosition);
    const double s = P(0, 0) + r_;
    const Eigen::Vector4d ph = P.col(0);
    const Eigen::Vector4d gain = ph / s;
    x += nu * gain;
    for (int k = 0; k < 4; ++k)
      for (int j = 0; j <= k; ++j) {
        P(j, k) -= gain(j) * ph(k);
        P(k, j) = P(j, k);
      }
    exponent[i] = -0.5 * nu * nu / s;
    inv_sqrt_s[i] = 1.0 / std::sqrt(s);
    best = std::max(best, exponent[i]);
  }
  double total = 0.0;
  for (int m = 0; m < models_; ++m) {
    const auto i = static_cast<std::size_t>(m);
    mu_[i] *= std::exp(exponent[i] - best) * inv_sqrt_s[i];
    total += mu_[i];
  }
  if (!(total > 0.0) || !std::isfinite(total)) {
    // Every likelihood underflowed (a jump far outside all models): start the weights afresh.
    for (int m = 0; m < models_; ++m) mu_[static_cast<std::size_t>(m)] = 1.0;
    total = static_cast<double>(models_);
  }
  for (int m = 0; m < models_; ++m) mu_[static_cast<std::size_t>(m)] /= total;
  combined_.setZero();
  for (int m = 0; m < models_; ++m) combined_ += mu_[static_cast<std::size_t>(m)] * x_[static_cast<std::size_t>(m)];
  return UpdateStatus::ok;
}

Eigen::Vector4d ImmJerkFilter::predict(double horizon_s) const noexcept {
  if (!(horizon_s > 0.0)) return combined_;
  return markov_transition<4>(horizon_s, config_.alpha_per_s) * combined_;
}

double ImmJerkFilter::effective_sigma_mm_s3() const noexcept {
  double log_sigma = 0.0;
  for (int m = 0; m < models_; ++m) log_sigma += mu_[static_cast<std::size_t>(m)] * std::log(config_.sigma_mm_s3(m));
  return std::exp(log_sigma);
}

ImmJerkFilter3::ImmJerkFilter3(const ImmConfig& config)
    : axes_{ImmJerkFilter(config), ImmJerkFilter(config), ImmJerkFilter(config)} {}

void ImmJerkFilter3::reset() noexcept {
  for (auto& a : axes_) a.reset();
}

UpdateStatus ImmJerkFilter3::update(const Eigen::Vector3d& z_mm, double dt_s) noexcept {
  if (axes_[0].initialized() && std::isfinite(dt_s) && dt_s > 0.0) model_.prepare(dt_s, axes_[0].config().alpha_per_s);
  UpdateStatus status = UpdateStatus::ok;
  for (int i = 0; i < 3; ++i) {
    const UpdateStatus s = axes_[static_cast<std::size_t>(i)].update(z_mm(i), dt_s, model_);
    if (i == 0 || s == UpdateStatus::rejected) status = s;
  }
  return status;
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

MotionState ImmJerkFilter3::state() const noexcept {
  return pack({axes_[0].state(), axes_[1].state(), axes_[2].state()});
}

MotionState ImmJerkFilter3::predict(double horizon_s) const noexcept {
  if (!(horizon_s > 0.0)) return state();
  const Eigen::Matrix4d phi = markov_transition<4>(horizon_s, axes_[0].config().alpha_per_s);
  return pack({phi * axes_[0].state(), phi * axes_[1].state(), phi * axes_[2].state()});
}

}  // namespace telementor::predictor
