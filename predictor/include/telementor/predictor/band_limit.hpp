#pragma once
// The band limit the loop puts on a prediction's increment over the newest received state
// (link::BandLimitedPredictor), as three small functions: the cutoff for a horizon, the blend
// weight of one stage of its critically damped two-stage low-pass, and the cap on the
// displacement it may claim. They live here so the `auto` method can score its candidates
// through the same filter the loop renders them through (method_selector.hpp), with one
// definition for both.
//
// Units: Hz, s, mm, mm/s. Real-time safety: noexcept, no allocation.

#include <algorithm>
#include <cmath>
#include <numbers>

namespace telementor::predictor {

/// The cutoff used for a prediction `horizon_s` past the newest state, Hz: `bandwidth_hz`,
/// lowered to `max_cycles` / horizon on long horizons (max_cycles ≤ 0: never lowered).
[[nodiscard]] inline double band_cutoff_hz(double bandwidth_hz, double max_cycles, double horizon_s) noexcept {
  if (!(max_cycles > 0.0) || !(horizon_s > 0.0)) return bandwidth_hz;
  return std::min(bandwidth_hz, max_cycles / horizon_s);
}

/// Blend weight w of one first-order stage for a step of dt_s (y += w·(x − y)). Each stage runs
/// at 2·f_c·… so the two-stage cascade's −3 dB point is at cutoff_hz (factor √(√2−1) = 0.6436).
[[nodiscard]] inline double band_stage_weight(double cutoff_hz, double dt_s) noexcept {
  const double wc = 2.0 * std::numbers::pi * cutoff_hz / 0.6436;
  return 1.0 - std::exp(-wc * dt_s);
}

/// The most displacement the filtered increment may claim, mm: 1.5 × what the newest speed
/// makes over the horizon, + 0.5 mm. When the remote stops, the filter must not carry it on.
[[nodiscard]] inline double band_cap_mm(double newest_speed_mm_s, double horizon_s) noexcept {
  return 1.5 * newest_speed_mm_s * std::max(0.0, horizon_s) + 0.5;
}

}  // namespace telementor::predictor
