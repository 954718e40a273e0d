#include "telementor/predictor/method_selector.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace telementor::predictor {

namespace {

void require(bool ok, const char* field, const char* expected, double got) {
  if (!ok)
    throw std::invalid_argument(std::string("predictor config: auto_select.") + field + " must be " + expected +
                                ", got " + std::to_string(got));
}

}  // namespace

void validate(const AutoSelectConfig& c) {
  require(std::isfinite(c.forgetting_s) && c.forgetting_s > 0.0, "forgetting_s", "finite and > 0 s", c.forgetting_s);
  require(c.hysteresis >= 0.0 && c.hysteresis < 1.0, "hysteresis", "in [0, 1)", c.hysteresis);
  require(std::isfinite(c.floor_mm2) && c.floor_mm2 >= 0.0, "floor_mm2", "finite and >= 0 mm^2", c.floor_mm2);
  require(std::isfinite(c.softmin_temperature) && c.softmin_temperature >= 0.0, "softmin_temperature",
          "finite and >= 0", c.softmin_temperature);
  require(std::isfinite(c.crossfade_s) && c.crossfade_s >= 0.0, "crossfade_s", "finite and >= 0 s", c.crossfade_s);
  require(std::isfinite(c.high_order_after_horizons) && c.high_order_after_horizons >= 0.0, "high_order_after_horizons",
          "finite and >= 0", c.high_order_after_horizons);
}

std::string_view candidate_name(std::size_t candidate) noexcept {
  constexpr std::array<std::string_view, kCandidates> names{"none",     "first-order",      "kf4",
                                                            "adaptive", "none+first-order", "none+kf4"};
  return candidate < kCandidates ? names[candidate] : "unknown";
}

MethodSelector::MethodSelector(const AutoSelectConfig& config, std::size_t initial)
    : config_(config), initial_(static_cast<std::uint8_t>(std::min(initial, kBasisMethods - 1))) {
  validate(config_);
  reset();
}

bool MethodSelector::enabled(std::size_t candidate) const noexcept {
  return candidate < kBasisMethods || config_.blends;
}

void MethodSelector::reset() noexcept {
  for (std::size_t c = 0; c < kCandidates; ++c) {
    sum_[c].setZero();
    weight_[c].setZero();
    target_[c].setConstant(c == initial_ ? 1.0 : 0.0);
    output_[c] = target_[c];
  }
  for (std::size_t b = 0; b < kBasisMethods; ++b) basis_weight_[b].setConstant(b == initial_ ? 1.0 : 0.0);
  choice_.fill(initial_);
  scored_ = switches_ = 0;
  full_horizon_s_ = horizon_s_ = 0.0;
}

Vec3 MethodSelector::mse_mm2(std::size_t candidate) const noexcept {
  if (candidate >= kCandidates) return Vec3::Zero();
  Vec3 out;
  for (int i = 0; i < 3; ++i) {
    const double w = weight_[candidate](i);
    out(i) = w > 0.0 ? sum_[candidate](i) / w : 0.0;
  }
  return out;
}

void MethodSelector::score(const Predictions& predicted_mm, const Vec3& received_mm, double span_s, double horizon_s,
                           bool full_horizon) noexcept {
  if (!received_mm.allFinite() || !std::isfinite(span_s) || span_s <= 0.0) return;
  horizon_s_ = horizon_s;
  if (full_horizon) full_horizon_s_ += span_s;
  const double lambda = -std::expm1(-span_s / config_.forgetting_s);
  for (std::size_t c = 0; c < kCandidates; ++c) {
    if (!enabled(c)) continue;
    const Vec3 e = predicted_mm[c] - received_mm;
    if (!e.allFinite()) continue;
    sum_[c] += lambda * (e.cwiseProduct(e) - sum_[c]);
    weight_[c] += lambda * (Vec3::Ones() - weight_[c]);
  }
  ++scored_;
}

void MethodSelector::update(double dt_s) noexcept {
  if (scored_ == 0 || !std::isfinite(dt_s) || dt_s < 0.0) return;
  const double beta = config_.crossfade_s > 0.0 ? dt_s / (dt_s + config_.crossfade_s) : 1.0;
  for (int i = 0; i < 3; ++i) {
    const auto iu = static_cast<std::size_t>(i);
    std::array<double, kCandidates> mse{};
    for (std::size_t c = 0; c < kCandidates; ++c)
      mse[c] = enabled(c) && (kLowOrder[c] || full_horizon_s_ >= config_.high_order_after_horizons * horizon_s_) && weight_[c](i) > 0.0
                   ? sum_[c](i) / weight_[c](i)
                   : INFINITY;
    std::size_t best = choice_[iu];
    for (std::size_t c = 0; c < kCandidates; ++c)
      if (mse[c] < mse[best]) best = c;
    const std::size_t current = choice_[iu];
    if (best != current && mse[best] < (1.0 - config_.hysteresis) * mse[current] - config_.floor_mm2) {
      choice_[iu] = static_cast<std::uint8_t>(best);
      ++switches_;
    }
    if (config_.softmin_temperature > 0.0 && std::isfinite(mse[best])) {
      // Relative excess error, so the blend means the same at 0.1 mm and at 10 mm.
      const double scale = std::max(mse[best], config_.floor_mm2) * config_.softmin_temperature;
      double total = 0.0;
      std::array<double, kCandidates> raw{};
      for (std::size_t c = 0; c < kCandidates; ++c) {
        if (!std::isfinite(mse[c])) continue;
        raw[c] = std::exp(-(mse[c] - mse[best]) / scale);
        total += raw[c];
      }
      for (std::size_t c = 0; c < kCandidates; ++c) target_[c](i) = raw[c] / total;
    } else {
      for (std::size_t c = 0; c < kCandidates; ++c) target_[c](i) = c == choice_[iu] ? 1.0 : 0.0;
    }
    for (std::size_t c = 0; c < kCandidates; ++c) output_[c](i) += beta * (target_[c](i) - output_[c](i));
  }
  for (std::size_t b = 0; b < kBasisMethods; ++b) {
    basis_weight_[b].setZero();
    for (std::size_t c = 0; c < kCandidates; ++c) basis_weight_[b] += kCandidateMix[c][b] * output_[c];
  }
}

}  // namespace telementor::predictor
