#pragma once
// UD-factorized kinematic Kalman filters of §3.5 for one Cartesian axis and for three:
//  * JerkKalmanFilter  — the jerk-constrained 4-state filter [p, v, a, j] (Eq. 3.36);
//  * AccelKalmanFilter — the 3-state Singer filter [p, v, a] (Eq. 3.22).
// Each call takes the time since the previous sample (packets arrive irregularly), predicts
// over it (Thornton, full Q) and folds in the position (Bierman, H = [1 0 … 0]). The top
// derivative's σ can adapt within [σ_min, σ_max] as in Fig. 3.8.
//
// Units: position mm, time s; σ of the top derivative in mm/s³ (jerk) or mm/s² (accel).
// Real-time safety: construction validates the config and may throw InvalidArgument;
// every other member is noexcept, fixed-size and allocation-free.

#include <Eigen/Core>
#include <Eigen/LU>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>

#include "telementor/error.hpp"
#include "telementor/predictor/models.hpp"
#include "telementor/predictor/motion_state.hpp"
#include "telementor/predictor/ud.hpp"

namespace telementor::predictor {

/// Defaults per model, chosen by measurement on minimum-jerk hand motion (peak 250–500 mm/s,
/// 100 Hz–1 kHz, ±0.01–0.1 mm; see tests/predictor/estimator_defaults_test.cpp and
/// `telementor estimate-bench`). σ in mm/s^(N-1). With α = 1/s the jerk (acceleration) is
/// nearly a random walk over a servo period, so q = 2ασ² is what the data pin down: the
/// error optimum in q is flat; it moves with how fast the hand moves (slow 100 Hz motion
/// prefers σ_j ≈ 3e3, fast 1 kHz reaches 3e4), much less with the rate or the noise.
/// (The thesis' Table 3.4 ranges, "0.5~2.0 m/s²" and "40~50 m/s³", read as hints only.)
template <int N>
struct KinematicDefaults;
template <>
struct KinematicDefaults<4> {
  static constexpr double alpha_per_s = 1.0;
  static constexpr double sigma_min = 2.0e4;    ///< mm/s³; near the best fixed σ on fast reaches
  static constexpr double sigma_max = 3.0e5;    ///< mm/s³; room for abrupt starts and stops
  static constexpr double sigma_step = 1.0e3;   ///< mm/s³ per update
  static constexpr double sigma_fixed = 2.0e4;  ///< mm/s³ when not adaptive
};
template <>
struct KinematicDefaults<3> {
  static constexpr double alpha_per_s = 1.0;
  static constexpr double sigma_min = 1.5e3;    ///< mm/s²
  static constexpr double sigma_max = 1.5e4;    ///< mm/s²
  static constexpr double sigma_step = 1.0e2;   ///< mm/s² per update
  static constexpr double sigma_fixed = 1.5e3;  ///< mm/s² when not adaptive
};

/// Configuration of a kinematic filter; defaults suit hand motion at 100 Hz–1 kHz with
/// ±0.01–0.1 mm sensor error once resolution_mm is set to the sensor's Δ.
template <int N>
struct KinematicFilterConfig {
  /// Δ of the sensor's uniform ±Δ position error, mm; R = Δ²/3 (Eq. 3.4).
  double resolution_mm = 0.03;
  /// Maneuver rate α of the top derivative's Markov process, 1/s (> 0).
  double alpha_per_s = KinematicDefaults<N>::alpha_per_s;
  /// Adapt σ (Fig. 3.8) or hold it at sigma_fixed.
  bool adaptive = true;
  double sigma_min = KinematicDefaults<N>::sigma_min;    ///< σ lower bound and start value
  double sigma_max = KinematicDefaults<N>::sigma_max;    ///< σ upper bound
  double sigma_step = KinematicDefaults<N>::sigma_step;  ///< Δ_j, change of σ per update
  /// Δ_t: posterior |x̂ − x| above which σ grows, mm; ≤ 0 means resolution_mm (thesis).
  double threshold_mm = 0.0;
  /// σ when not adaptive, mm/s^(N-1).
  double sigma_fixed = KinematicDefaults<N>::sigma_fixed;

  /// Empty if valid, else what is wrong (field and expectation).
  [[nodiscard]] std::string validate() const {
    auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
    if (!positive(resolution_mm)) return "resolution_mm must be finite and > 0";
    if (!positive(alpha_per_s)) return "alpha_per_s must be finite and > 0";
    if (!positive(sigma_min)) return "sigma_min must be finite and > 0";
    if (!positive(sigma_max) || sigma_max < sigma_min) return "sigma_max must be finite and >= sigma_min";
    if (!std::isfinite(sigma_step) || sigma_step < 0.0) return "sigma_step must be finite and >= 0";
    if (!std::isfinite(threshold_mm)) return "threshold_mm must be finite";
    if (!positive(sigma_fixed)) return "sigma_fixed must be finite and > 0";
    return {};
  }
  [[nodiscard]] double threshold() const noexcept { return threshold_mm > 0.0 ? threshold_mm : resolution_mm; }
  [[nodiscard]] double measurement_variance_mm2() const noexcept { return resolution_mm * resolution_mm / 3.0; }
};

using JerkFilterConfig = KinematicFilterConfig<4>;
using AccelFilterConfig = KinematicFilterConfig<3>;

/// Φ and the UD factors of Q per unit spectral density for one step length: everything a
/// step needs that depends only on (dt, α), so three axes (and equal dt) share it.
template <int N>
struct StepModel {
  double dt_s = -1.0;  ///< < 0: not computed yet
  StateMatrix<N> phi = StateMatrix<N>::Identity();
  UdFactors<N> unit_noise;  ///< Q/q = U·diag(d)·Uᵀ

  /// Recomputes for dt_s unless it is already for that dt and α. noexcept, no allocation.
  void prepare(double dt, double alpha_per_s) noexcept {
    if (dt == dt_s && alpha_per_s == alpha_) return;
    dt_s = dt;
    alpha_ = alpha_per_s;
    phi = markov_transition<N>(dt, alpha_per_s);
    unit_noise = ud_factorize<N>(markov_process_noise_unit<N>(dt, alpha_per_s));
  }

 private:
  double alpha_ = -1.0;
};

/// What one update did.
enum class UpdateStatus : std::uint8_t {
  ok,            ///< predicted over dt and corrected
  initializing,  ///< sample stored; the state is not yet estimated (first N-1 samples)
  initialized,   ///< this sample completed the initialization
  rejected,      ///< non-finite measurement or dt < 0 (or dt ≤ 0 while initializing): ignored
};

/// A UD Kalman filter for one axis of an N-state kinematic chain (N = 4 jerk, N = 3 accel).
template <int N>
class KinematicKalmanFilter {
 public:
  using Config = KinematicFilterConfig<N>;
  using Vector = StateVector<N>;
  using Matrix = StateMatrix<N>;

  KinematicKalmanFilter() : KinematicKalmanFilter(Config{}) {}
  /// Throws std::invalid_argument if config.validate() fails (setup time only).
  explicit KinematicKalmanFilter(const Config& config) : config_(config) {
    if (const std::string err = config.validate(); !err.empty()) {
      throw InvalidArgument("kinematic Kalman filter config: " + err);
    }
    r_ = config_.measurement_variance_mm2();
    reset();
  }

  /// Forgets all samples; σ restarts at sigma_min (adaptive) or sigma_fixed.
  void reset() noexcept {
    x_.setZero();
    ud_ = UdFactors<N>{};
    sigma_ = config_.adaptive ? config_.sigma_min : config_.sigma_fixed;
    samples_ = 0;
    t_rel_s_ = 0.0;
  }

  /// Folds in a position sample z_mm taken dt_s after the previous one (dt of the very
  /// first sample is ignored). dt_s = 0 after initialization corrects without predicting.
  UpdateStatus update(double z_mm, double dt_s) noexcept {
    if (samples_ >= N - 1 && std::isfinite(dt_s) && dt_s > 0.0) model_.prepare(dt_s, config_.alpha_per_s);
    return update(z_mm, dt_s, model_);
  }

  /// As update(z, dt) with a shared, already prepared step model (model.dt_s == dt_s).
  UpdateStatus update(double z_mm, double dt_s, const StepModel<N>& model) noexcept {
    if (!std::isfinite(z_mm) || !std::isfinite(dt_s) || dt_s < 0.0) return UpdateStatus::rejected;
    if (samples_ < N - 1) return collect(z_mm, dt_s);
    if (dt_s > 0.0) {
      const double q = spectral_density(config_.alpha_per_s, sigma_);
      thornton_predict_upper<N>(x_, ud_, model.phi, model.unit_noise.U, q * model.unit_noise.d);
    }
    const auto innovation = bierman_update_first<N>(x_, ud_, z_mm, r_);
    last_innovation_mm_ = innovation.innovation;
    if (config_.adaptive) adapt(x_(0) - z_mm);
    return UpdateStatus::ok;
  }

  /// The state extrapolated horizon_s ahead (≥ 0; negative → now) without changing it.
  [[nodiscard]] Vector predict(double horizon_s) const noexcept {
    if (!(horizon_s > 0.0)) return x_;
    return markov_transition<N>(horizon_s, config_.alpha_per_s) * x_;
  }

  /// True once the first N-1 samples have initialized the state.
  [[nodiscard]] bool initialized() const noexcept { return samples_ >= N - 1; }
  /// Posterior state [p, v, a(, j)] in mm, mm/s, mm/s²(, mm/s³); before initialization the
  /// last position with zero derivatives.
  [[nodiscard]] const Vector& state() const noexcept { return x_; }
  /// Posterior covariance P = U·D·Uᵀ.
  [[nodiscard]] Matrix covariance() const noexcept { return ud_compose<N>(ud_); }
  [[nodiscard]] const UdFactors<N>& factors() const noexcept { return ud_; }
  /// Current σ of the top derivative (adaptive or fixed), mm/s^(N-1).
  [[nodiscard]] double sigma() const noexcept { return sigma_; }
  /// Innovation z − x̂⁻ of the last update, mm.
  [[nodiscard]] double last_innovation_mm() const noexcept { return last_innovation_mm_; }
  [[nodiscard]] const Config& config() const noexcept { return config_; }

 private:
  void adapt(double residual_mm) noexcept {
    // Fig. 3.8: a posterior outside the resolution band means σ is too small for the
    // transient; inside it, shrink σ toward the minimum-jerk (minimum-acceleration) prior.
    const double step = std::abs(residual_mm) > config_.threshold() ? config_.sigma_step : -config_.sigma_step;
    sigma_ = std::clamp(sigma_ + step, config_.sigma_min, config_.sigma_max);
  }

  // Stores one of the first N-1 samples; the last of them sets the state by interpolating a
  // polynomial of degree N-2 (v, a from divided differences at the newest sample) with the
  // top derivative 0 ± σ, and P the exact covariance of that estimate (a generalized Eq. 3.39).
  UpdateStatus collect(double z_mm, double dt_s) noexcept {
    if (samples_ > 0) {
      if (!(dt_s > 0.0)) return UpdateStatus::rejected;
      t_rel_s_ += dt_s;
    }
    init_t_[samples_] = t_rel_s_;
    init_z_[samples_] = z_mm;
    ++samples_;
    x_.setZero();
    x_(0) = z_mm;
    if (samples_ < N - 1) return UpdateStatus::initializing;
    initialize();
    return UpdateStatus::initialized;
  }

  void initialize() noexcept {
    constexpr int M = N - 1;  // samples used, and states estimated from them
    const double t_last = init_t_[M - 1];
    const double scale = M > 1 ? t_last - init_t_[0] : 1.0;  // conditioning of V
    Eigen::Matrix<double, M, M> V;
    Eigen::Matrix<double, M, 1> z;
    Eigen::Matrix<double, M, 1> top;  // τ^{N-1}/(N-1)! per sample, the top state's imprint
    for (int i = 0; i < M; ++i) {
      const double s = (init_t_[i] - t_last) / scale;
      double power = 1.0;
      for (int k = 0; k < M; ++k) {
        V(i, k) = power / detail::kFactorial[k];
        power *= s;
      }
      top(i) = power / detail::kFactorial[M];
      z(i) = init_z_[i];
    }
    const Eigen::Matrix<double, M, M> L = V.inverse();
    Eigen::Matrix<double, M, 1> inv_scale;
    for (int k = 0; k < M; ++k) inv_scale(k) = std::pow(scale, -k);
    const Eigen::Matrix<double, M, 1> coeff = inv_scale.cwiseProduct(L * z);
    const Eigen::Matrix<double, M, M> Ls = inv_scale.asDiagonal() * L;
    const Eigen::Matrix<double, M, 1> b = inv_scale.cwiseProduct(L * top) * std::pow(scale, M);
    x_.template head<M>() = coeff;
    x_(M) = 0.0;
    const double s2 = (config_.adaptive ? config_.sigma_max : config_.sigma_fixed);
    const double var_top = s2 * s2;
    Matrix P;
    P.template topLeftCorner<M, M>() = r_ * Ls * Ls.transpose() + var_top * b * b.transpose();
    P.template topRightCorner<M, 1>() = -var_top * b;
    P.template bottomLeftCorner<1, M>() = -var_top * b.transpose();
    P(M, M) = var_top;
    ud_ = ud_factorize<N>(P);
  }

  Config config_;
  double r_ = 0.0;
  Vector x_ = Vector::Zero();
  UdFactors<N> ud_;
  StepModel<N> model_;
  double sigma_ = 0.0;
  double last_innovation_mm_ = 0.0;
  int samples_ = 0;
  double t_rel_s_ = 0.0;
  std::array<double, N - 1> init_t_{};
  std::array<double, N - 1> init_z_{};
};

using JerkKalmanFilter = KinematicKalmanFilter<4>;
using AccelKalmanFilter = KinematicKalmanFilter<3>;

/// Three independent per-axis filters (x, y, z) sharing one step model per dt.
template <int N>
class KinematicKalmanFilter3 {
 public:
  using Config = KinematicFilterConfig<N>;

  KinematicKalmanFilter3() : KinematicKalmanFilter3(Config{}) {}
  /// Throws std::invalid_argument on a bad config.
  explicit KinematicKalmanFilter3(const Config& config) : axes_{Axis(config), Axis(config), Axis(config)} {}

  void reset() noexcept {
    for (auto& a : axes_) a.reset();
  }

  /// One 3-D position sample dt_s after the previous; the status of the x axis (all axes
  /// see the same dt, so they agree unless a single coordinate is non-finite).
  UpdateStatus update(const Eigen::Vector3d& z_mm, double dt_s) noexcept {
    if (axes_[0].initialized() && std::isfinite(dt_s) && dt_s > 0.0) {
      model_.prepare(dt_s, axes_[0].config().alpha_per_s);
    }
    UpdateStatus status = UpdateStatus::ok;
    for (int i = 0; i < 3; ++i) {
      const UpdateStatus s = axes_[i].update(z_mm(i), dt_s, model_);
      if (i == 0 || s == UpdateStatus::rejected) status = s;
    }
    return status;
  }

  /// The estimate now (device frame; jerk is zero for the 3-state model).
  [[nodiscard]] MotionState state() const noexcept { return unpack([&](int i) { return axes_[i].state(); }); }
  /// The estimate extrapolated horizon_s ahead, state unchanged.
  [[nodiscard]] MotionState predict(double horizon_s) const noexcept {
    if (!(horizon_s > 0.0)) return state();
    const StateMatrix<N> phi = markov_transition<N>(horizon_s, axes_[0].config().alpha_per_s);
    return unpack([&](int i) -> StateVector<N> { return phi * axes_[i].state(); });
  }

  [[nodiscard]] bool initialized() const noexcept { return axes_[0].initialized(); }
  [[nodiscard]] const KinematicKalmanFilter<N>& axis(int i) const noexcept { return axes_[static_cast<std::size_t>(i)]; }

 private:
  using Axis = KinematicKalmanFilter<N>;

  template <typename F>
  static MotionState unpack_impl(F&& per_axis) noexcept {
    MotionState k;
    for (int i = 0; i < 3; ++i) {
      const StateVector<N> s = per_axis(i);
      k.position_mm(i) = s(kPosition);
      k.velocity_mm_s(i) = s(kVelocity);
      k.acceleration_mm_s2(i) = s(kAcceleration);
      if constexpr (N > 3) k.jerk_mm_s3(i) = s(kJerk);
    }
    return k;
  }
  template <typename F>
  MotionState unpack(F&& per_axis) const noexcept {
    return unpack_impl(per_axis);
  }

  std::array<Axis, 3> axes_;
  StepModel<N> model_;
};

using JerkKalmanFilter3 = KinematicKalmanFilter3<4>;
using AccelKalmanFilter3 = KinematicKalmanFilter3<3>;

}  // namespace telementor::predictor
