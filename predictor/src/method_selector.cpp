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
  head_ = size_ = 0;
  for (std::size_t c = 0; c < kCandidates; ++c) {
    sum_[c].setZero();
    weight_[c].setZero();
    target_[c].setConstant(c == initial_ ? 1.0 : 0.0);
    output_[c] = target_[c];
  }
  for (std::size_t b = 0; b < kBasisMethods; ++b) basis_weight_[b].setConstant(b == initial_ ? 1.0 : 0.0);
  choice_.fill(initial_);
  last_time_s_ = last_scored_s_ = last_record_s_ = 0.0;
  last_position_mm_.setZero();
  have_sample_ = have_scored_ = have_record_ = false;
  scored_ = switches_ = 0;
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

bool MethodSelector::wants(double target_s) const noexcept {
  if (size_ >= kMaxPending || !have_sample_ || !(target_s > last_time_s_)) return false;
  if (!have_record_) return true;
  // Spread the ring over one horizon: at most kMaxPending − 8 predictions in flight.
  const double spacing_s = (target_s - last_time_s_) / static_cast<double>(kMaxPending - 8);
  return target_s - last_record_s_ >= spacing_s;
}

void MethodSelector::record(double target_s, const Predictions& predicted_mm) noexcept {
  if (size_ >= kMaxPending || !std::isfinite(target_s) || !(target_s > last_time_s_)) return;
  // Targets must stay in order for the scoring sweep; a shrinking horizon can break that.
  if (size_ > 0 && !(target_s > pending_[(head_ + size_ - 1) % kMaxPending].target_s)) return;
  Pending& p = pending_[(head_ + size_) % kMaxPending];
  p.target_s = target_s;
  p.predicted_mm = predicted_mm;
  ++size_;
  last_record_s_ = target_s;
  have_record_ = true;
}

void MethodSelector::observe(double t_s, const Vec3& position_mm) noexcept {
  if (!std::isfinite(t_s) || !position_mm.allFinite()) return;
  if (have_sample_ && !(t_s > last_time_s_)) return;
  const double dt_s = have_sample_ ? t_s - last_time_s_ : 0.0;
  while (size_ > 0) {
    const Pending& p = pending_[head_];
    if (p.target_s > t_s) break;
    if (have_sample_ && p.target_s > last_time_s_) {
      // The received position at the prediction's instant, between the two samples around it.
      const double f = (p.target_s - last_time_s_) / dt_s;
      const Vec3 reference = last_position_mm_ + f * (position_mm - last_position_mm_);
      const double gap_s = have_scored_ ? p.target_s - last_scored_s_ : dt_s;
      const double lambda = -std::expm1(-std::max(gap_s, 0.0) / config_.forgetting_s);
      for (std::size_t c = 0; c < kCandidates; ++c) {
        if (!enabled(c)) continue;
        const Vec3 e = p.predicted_mm[c] - reference;
        sum_[c] += lambda * (e.cwiseProduct(e) - sum_[c]);
        weight_[c] += lambda * (Vec3::Ones() - weight_[c]);
      }
      last_scored_s_ = p.target_s;
      have_scored_ = true;
      ++scored_;
    }
    head_ = (head_ + 1) % kMaxPending;
    --size_;
  }
  last_time_s_ = t_s;
  last_position_mm_ = position_mm;
  have_sample_ = true;
  if (have_scored_) choose(dt_s);
}

void MethodSelector::choose(double dt_s) noexcept {
  const double beta = config_.crossfade_s > 0.0 ? dt_s / (dt_s + config_.crossfade_s) : 1.0;
  for (int i = 0; i < 3; ++i) {
    const auto iu = static_cast<std::size_t>(i);
    std::array<double, kCandidates> mse{};
    for (std::size_t c = 0; c < kCandidates; ++c)
      mse[c] = enabled(c) && weight_[c](i) > 0.0 ? sum_[c](i) / weight_[c](i) : INFINITY;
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
