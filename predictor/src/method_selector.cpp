#include "telementor/error.hpp"
#include "telementor/predictor/method_selector.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace telementor::predictor {

namespace {

void require(bool ok, const char* field, const char* expected, double got) {
  if (!ok)
    throw InvalidArgument(std::string("predictor config: auto_select.") + field + " must be " + expected +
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
  require(std::isfinite(c.horizon_change_keep) && c.horizon_change_keep > 0.0 && c.horizon_change_keep <= 1.0,
          "horizon_change_keep", "in (0, 1]", c.horizon_change_keep);
  require(std::isfinite(c.settle_s) && c.settle_s >= 0.0, "settle_s", "finite and >= 0 s", c.settle_s);
  require(std::isfinite(c.ridge) && c.ridge >= 0.0, "ridge", "finite and >= 0", c.ridge);
  require(std::isfinite(c.adaptive_ridge) && c.adaptive_ridge >= 1.0, "adaptive_ridge", "finite and >= 1",
          c.adaptive_ridge);
  require(std::isfinite(c.unseen_motion_ratio) && c.unseen_motion_ratio >= 0.0, "unseen_motion_ratio", "finite and >= 0",
          c.unseen_motion_ratio);
  require(std::isfinite(c.hold_gate_kf4_ratio) && c.hold_gate_kf4_ratio >= 0.0, "hold_gate_kf4_ratio", "finite and >= 0",
          c.hold_gate_kf4_ratio);
  require(std::isfinite(c.mixture_shrink_horizons) && c.mixture_shrink_horizons >= 0.0, "mixture_shrink_horizons",
          "finite and >= 0", c.mixture_shrink_horizons);
  require(std::isfinite(c.high_order_after_horizons) && c.high_order_after_horizons >= 0.0, "high_order_after_horizons",
          "finite and >= 0", c.high_order_after_horizons);
  require(std::isfinite(c.scored_band_hz) && c.scored_band_hz >= 0.0, "scored_band_hz", "finite and >= 0 Hz",
          c.scored_band_hz);
  require(std::isfinite(c.scored_band_cycles) && c.scored_band_cycles >= 0.0, "scored_band_cycles", "finite and >= 0",
          c.scored_band_cycles);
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
  for (auto& m : cross_) m.setZero();
  cross_weight_.setZero();
  support_.fill(0u);
  for (std::size_t b = 0; b < kBasisMethods; ++b) basis_weight_[b].setConstant(b == initial_ ? 1.0 : 0.0);
  choice_.fill(initial_);
  scored_ = switches_ = 0;
  full_horizon_s_ = horizon_s_ = evidence_horizon_s_ = evidence_s_ = 0.0;
  scored_correction_ = correction_ = Corrections{};
}

void MethodSelector::set_corrections(const Corrections& newest) noexcept {
  if (newest.first_order_mm.allFinite()) correction_.first_order_mm = newest.first_order_mm.cwiseAbs();
  if (newest.kf4_mm.allFinite()) correction_.kf4_mm = newest.kf4_mm.cwiseAbs();
  if (newest.switch_mm.allFinite()) correction_.switch_mm = newest.switch_mm.cwiseAbs();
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
                           bool full_horizon, const Corrections* raw_corrections) noexcept {
  if (!received_mm.allFinite() || !std::isfinite(span_s) || span_s <= 0.0) return;
  horizon_s_ = horizon_s;
  if (evidence_horizon_s_ <= 0.0) evidence_horizon_s_ = horizon_s;
  if (std::abs(horizon_s - evidence_horizon_s_) > std::max(0.25 * evidence_horizon_s_, 0.005)) {
    // The bias-corrected means keep their values; only the new evidence's share grows.
    const double k = config_.horizon_change_keep;
    for (std::size_t c = 0; c < kCandidates; ++c) {
      sum_[c] *= k;
      weight_[c] *= k;
    }
    for (auto& m : cross_) m *= k;
    cross_weight_ *= k;
    evidence_s_ *= k;
    evidence_horizon_s_ = horizon_s;
  }
  if (full_horizon) full_horizon_s_ += span_s;
  evidence_s_ += span_s;
  const double lambda = -std::expm1(-span_s / config_.forgetting_s);
  // What first-order added to the hold, kf4 to first-order and the switch to kf4 in the
  // predictions scored.
  const Corrections scored = raw_corrections != nullptr
                                 ? *raw_corrections
                                 : Corrections{predicted_mm[1] - predicted_mm[0], predicted_mm[2] - predicted_mm[1],
                                               predicted_mm[3] - predicted_mm[2]};
  const auto keep_largest = [lambda](Vec3& largest, const Vec3& correction) noexcept {
    if (correction.allFinite()) largest = (largest * (1.0 - lambda)).cwiseMax(correction.cwiseAbs());
  };
  keep_largest(scored_correction_.first_order_mm, scored.first_order_mm);
  keep_largest(scored_correction_.kf4_mm, scored.kf4_mm);
  keep_largest(scored_correction_.switch_mm, scored.switch_mm);
  for (std::size_t c = 0; c < kCandidates; ++c) {
    if (!enabled(c)) continue;
    const Vec3 e = predicted_mm[c] - received_mm;
    if (!e.allFinite()) continue;
    sum_[c] += lambda * (e.cwiseProduct(e) - sum_[c]);
    weight_[c] += lambda * (Vec3::Ones() - weight_[c]);
  }
  for (int i = 0; i < 3; ++i) {
    Eigen::Vector4d e;
    for (std::size_t b = 0; b < kBasisMethods; ++b) e(static_cast<int>(b)) = predicted_mm[b](i) - received_mm(i);
    if (!e.allFinite()) continue;
    const auto iu = static_cast<std::size_t>(i);
    cross_[iu] += lambda * (e * e.transpose() - cross_[iu]);
    cross_weight_(i) += lambda * (1.0 - cross_weight_(i));
  }
  ++scored_;
}

void MethodSelector::update(double dt_s) noexcept {
  if (!std::isfinite(dt_s) || dt_s < 0.0) return;
  choose(config_.crossfade_s > 0.0 ? dt_s / (dt_s + config_.crossfade_s) : 1.0);
}

void MethodSelector::settle() noexcept { choose(1.0); }

void MethodSelector::choose(double beta) noexcept {
  if (scored_ == 0) return;
  for (int i = 0; i < 3; ++i) {
    const auto iu = static_cast<std::size_t>(i);
    std::array<double, kCandidates> mse{};
    const double ratio = config_.unseen_motion_ratio;
    // The unseen-motion gate, one rule for every correction: the newest state's is within
    // `allowed` × the largest scored (always, with the gate off).
    const auto seen = [ratio](double newest_mm, double largest_mm, double allowed) noexcept {
      return ratio <= 0.0 || newest_mm <= allowed * largest_mm;
    };
    // kf4 erring s times less than first-order over the evidence has got that share of the
    // corrections right; a correction s times larger is then no more unseen than one within
    // the ratio was (gate_trusts_skill).
    double kf4_allowed = ratio;
    if (config_.gate_trusts_skill && weight_[1](i) > 0.0 && weight_[2](i) > 0.0) {
      const double first_order_mse = sum_[1](i) / weight_[1](i), kf4_mse = sum_[2](i) / weight_[2](i);
      if (first_order_mse > kf4_mse)  // an exact kf4 (kf4_mse 0) has vouched for any size
        kf4_allowed = kf4_mse > 0.0 ? ratio * std::sqrt(first_order_mse / kf4_mse) : INFINITY;
    }
    const bool seen_kf4 = seen(correction_.kf4_mm(i), scored_correction_.kf4_mm(i), kf4_allowed);
    // An acceleration whose share of the horizon's correction dwarfs the velocity's leaves
    // first-order no safer than the hold: then the hold stays in (and shares below).
    const double kf4_ratio = config_.hold_gate_kf4_ratio;
    const bool agile = kf4_ratio > 0.0 && correction_.kf4_mm(i) >= kf4_ratio * correction_.first_order_mm(i);
    const bool unseen_speed = !seen(correction_.first_order_mm(i), scored_correction_.first_order_mm(i), ratio);
    const bool seen_speed = !unseen_speed || agile;
    const bool high_order = seen_kf4 && full_horizon_s_ >= config_.high_order_after_horizons * horizon_s_;
    // The speed switch's change to kf4 likewise: a switch that engaged briefly over the
    // evidence, and helped there, says nothing of a change several times that size.
    const bool seen_switch = seen(correction_.switch_mm(i), scored_correction_.switch_mm(i), ratio);
    for (std::size_t c = 0; c < kCandidates; ++c)
      mse[c] = enabled(c) && (kLowOrder[c] || high_order) && (seen_speed || kCandidateMix[c][0] == 0.0) &&
                       (seen_switch || kCandidateMix[c][3] == 0.0) &&
                       weight_[c](i) > 0.0
                   ? sum_[c](i) / weight_[c](i)
                   : INFINITY;
    if (config_.combination == Combination::min_variance && cross_weight_(i) > 0.0) {
      min_variance_target(i, mse);
    } else {
      std::size_t best = choice_[iu];
      for (std::size_t c = 0; c < kCandidates; ++c)
        if (mse[c] < mse[best]) best = c;
      const std::size_t current = choice_[iu];
      if (best != current && mse[best] < (1.0 - config_.hysteresis) * mse[current] - config_.floor_mm2) {
        choice_[iu] = static_cast<std::uint8_t>(best);
        ++switches_;
      }
      softmin_target(i, mse, best);
    }
    if (unseen_speed && agile) {
      // Nothing scored tells the hold from first-order at this speed (their errors differed
      // only by corrections far smaller), so the physics splits what the two carry: the
      // velocity is extrapolated over kf4_ratio / q of the horizon, q = kf4's correction over
      // first-order's, i.e. about the motion's own time scale 2·kf4_ratio·|v|/|a| rather than τ.
      // At q = kf4_ratio that is all of it, as the gate leaves it just below.
      const double share = std::min(1.0, kf4_ratio * correction_.first_order_mm(i) / correction_.kf4_mm(i));
      const double low = target_[0](i) + target_[1](i);
      target_[0](i) = low * (1.0 - share);
      target_[1](i) = low * share;
    }
    for (std::size_t c = 0; c < kCandidates; ++c) output_[c](i) += beta * (target_[c](i) - output_[c](i));
    if (config_.gate_skips_crossfade) {
      // A scored candidate the gates shut has no evidence for this motion: its share leaves the
      // output now, not over the cross-fade; the rest keep their proportions.
      double kept = 0.0;
      for (std::size_t c = 0; c < kCandidates; ++c) {
        if (!std::isfinite(mse[c]) && enabled(c) && weight_[c](i) > 0.0) output_[c](i) = 0.0;
        kept += output_[c](i);
      }
      for (std::size_t c = 0; c < kCandidates; ++c) output_[c](i) = kept > 1e-12 ? output_[c](i) / kept : target_[c](i);
    }
  }
  for (std::size_t b = 0; b < kBasisMethods; ++b) {
    basis_weight_[b].setZero();
    for (std::size_t c = 0; c < kCandidates; ++c) basis_weight_[b] += kCandidateMix[c][b] * output_[c];
  }
}

void MethodSelector::softmin_target(int i, const std::array<double, kCandidates>& mse, std::size_t best) noexcept {
  const auto iu = static_cast<std::size_t>(i);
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
}

void MethodSelector::min_variance_target(int i, const std::array<double, kCandidates>& mse) noexcept {
  // min wᵀCw over the simplex (Σw = 1, w ≥ 0) of the allowed basis methods: the optimum is the
  // equality-constrained solution w ∝ C_S⁻¹·1 on its support S.
  const auto iu = static_cast<std::size_t>(i);
  const Eigen::Matrix4d c = cross_[iu] / cross_weight_(i);
  unsigned allowed = 0;
  double least = INFINITY, most = 0.0;
  for (std::size_t b = 0; b < kBasisMethods; ++b) {
    if (!std::isfinite(mse[b])) continue;
    allowed |= 1u << b;
    least = std::min(least, c(static_cast<int>(b), static_cast<int>(b)));
    most = std::max(most, c(static_cast<int>(b), static_cast<int>(b)));
  }
  if (allowed == 0) return;
  // Relative to the best candidate's error, so an exact candidate keeps (almost) all the weight.
  const double ridge = config_.ridge * least + 1e-12 * most + 1e-300;
  Eigen::Matrix4d cr = c + ridge * Eigen::Matrix4d::Identity();
  // adaptive is kf4 until its switch engages, so over calm evidence the two are one candidate
  // and an even ridge would split the weight between them: the first fast deceleration then
  // costs half of the switch's correction, which nothing has vouched for (a short fast path:
  // 2.3 mm at 50 ms where kf4 alone erred 0.07). The weight stays with kf4 until the errors
  // tell them apart: only then do the cross-products outweigh this ridge.
  cr(3, 3) += (config_.adaptive_ridge - 1.0) * ridge;
  // The equality-constrained optimum on support S, w ∝ C_S⁻¹·1; false unless w ≥ 0 on S.
  const auto solve = [&](unsigned support, Eigen::Vector4d& w) noexcept {
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    Eigen::Vector4d one = Eigen::Vector4d::Zero();
    for (int a = 0; a < 4; ++a) {
      if (!(support & (1u << a))) continue;
      one(a) = 1.0;
      for (int b = 0; b < 4; ++b)
        if (support & (1u << b)) m(a, b) = cr(a, b);
    }
    // Fixed-size 4×4: Eigen's closed-form inverse, cheaper than a factorisation here.
    const Eigen::Vector4d x = m.inverse() * one;
    const double total = x.sum();
    if (!(total > 0.0) || !x.allFinite()) return false;
    w = x / total;
    return !(w.array() < -1e-12).any();
  };
  // KKT: a feasible w is the global optimum iff no method outside S lowers the error at the
  // margin, (C·w)_j ≥ wᵀC·w for every allowed j ∉ S (the problem is convex).
  const auto optimal = [&](unsigned support, const Eigen::Vector4d& w) noexcept {
    const Eigen::Vector4d g = cr * w;
    const double level = w.dot(g) * (1.0 - 1e-9);
    for (int j = 0; j < 4; ++j)
      if ((allowed & (1u << j)) && !(support & (1u << j)) && g(j) < level) return false;
    return true;
  };
  // The support rarely changes from one sample to the next: try the last one first (one
  // solve), then every support (at most 15); the least error among the feasible ones stands
  // if rounding leaves none passing the KKT test.
  Eigen::Vector4d best_w = Eigen::Vector4d::Zero();
  unsigned best_support = 0;
  Eigen::Vector4d w;
  const unsigned last = support_[iu];
  bool settled = last != 0 && (last & allowed) == last && solve(last, w) && optimal(last, w);
  if (settled) {
    best_w = w;
    best_support = last;
  }
  double best_error = INFINITY;
  for (unsigned support = 1; !settled && support < 16; ++support) {
    if ((support & allowed) != support || !solve(support, w)) continue;
    settled = optimal(support, w);
    const double error = w.dot(cr * w);
    if (settled || error < best_error) {
      best_error = error;
      best_w = w;
      best_support = support;
    }
  }
  support_[iu] = best_support;
  if (best_support == 0) return;  // nothing feasible: keep the previous target
  best_w = best_w.cwiseMax(0.0);
  if (config_.mixture_shrink_horizons > 0.0 && horizon_s_ > 0.0) {
    // Errors within a horizon of each other are correlated, so the evidence holds about
    // n = its span / τ independent scores (the averages span at most the forgetting time): a
    // mixture fitted to a few of them is fitted to their noise. Shrink it towards the single
    // candidate with the least error, k / (k + n) of the weight.
    int single = -1;
    for (int b = 0; b < 4; ++b)
      if ((allowed & (1u << b)) && (single < 0 || c(b, b) < c(single, single))) single = b;
    const double n = std::min(evidence_s_, config_.forgetting_s) / horizon_s_;
    const double prior = config_.mixture_shrink_horizons / (config_.mixture_shrink_horizons + n);
    best_w *= 1.0 - prior;
    best_w(single) += prior;
  }
  std::size_t top = 0;
  for (std::size_t c2 = 0; c2 < kCandidates; ++c2)
    target_[c2](i) = c2 < kBasisMethods ? best_w(static_cast<int>(c2)) : 0.0;
  for (std::size_t b = 1; b < kBasisMethods; ++b)
    if (best_w(static_cast<int>(b)) > best_w(static_cast<int>(top))) top = b;
  if (top != choice_[iu]) {
    choice_[iu] = static_cast<std::uint8_t>(top);
    ++switches_;
  }
}

}  // namespace telementor::predictor
