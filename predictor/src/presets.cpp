#include "telementor/predictor/presets.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include "telementor/predictor/sensor.hpp"

namespace telementor::predictor {

namespace {

constexpr std::array<TrajectoryPresetInfo, 2> kPresets{{
    {"hand3d", "3-D hand motion with fast sharp turns (peak > 800 mm/s, like Fig. 3.13a)"},
    {"drawing", "slow drawing: a wobbly loop of radius ~50 mm at ~60-120 mm/s"},
}};

// Uniform draw in [lo, hi) from the portable generator of sensor.hpp.
double draw(UniformNoise& u, double lo, double hi) { return lo + (hi - lo) * (u() + 0.5); }

// Each axis zig-zags between alternating extremes on its own tempo; the 3-D via points are
// the union of the axes' turning times, with the other axes interpolated (so each axis
// turns sharply at its own extremes while the others keep moving: a 3-D path whose
// speed and curvature differ per direction, as the thesis stresses for Fig. 3.14d).
std::vector<ViaPoint> hand3d(double duration_s) {
  UniformNoise u(0.5, 0x5eed'3d'01);
  struct Axis {
    double amp_lo, amp_hi, dt_lo, dt_hi;
  };
  // Amplitudes (mm, half the excursion) and times between turns (s).
  const std::array<Axis, 3> axes{{{70.0, 110.0, 0.28, 0.42}, {35.0, 70.0, 0.30, 0.50}, {15.0, 30.0, 0.45, 0.80}}};
  std::array<std::vector<std::pair<double, double>>, 3> turns;  // (t, value) per axis
  for (int i = 0; i < 3; ++i) {
    double t = 0.0;
    double sign = (i == 1) ? -1.0 : 1.0;
    turns[i].push_back({0.0, 0.0});
    t += 0.3;  // start from rest at the origin
    while (t < duration_s + 1.0) {
      turns[i].push_back({t, sign * draw(u, axes[i].amp_lo, axes[i].amp_hi)});
      sign = -sign;
      t += draw(u, axes[i].dt_lo, axes[i].dt_hi);
    }
    turns[i].push_back({t, 0.0});
  }
  // Via times: every axis' turning times (merged, de-duplicated within 60 ms).
  std::vector<double> times;
  for (const auto& axis : turns)
    for (const auto& [t, v] : axis) times.push_back(t);
  std::sort(times.begin(), times.end());
  std::vector<double> merged;
  for (double t : times)
    if (merged.empty() || t - merged.back() > 0.06) merged.push_back(t);
  // Axis value at time t: its own turning value there, else a smooth (cosine) blend
  // between its neighbouring turning values, so non-turning axes pass through monotonically.
  auto value_at = [&](int i, double t) {
    const auto& a = turns[i];
    for (std::size_t k = 0; k + 1 < a.size(); ++k) {
      if (t >= a[k].first && t <= a[k + 1].first) {
        const double s = (t - a[k].first) / (a[k + 1].first - a[k].first);
        const double w = 0.5 - 0.5 * std::cos(std::numbers::pi * s);
        return a[k].second + w * (a[k + 1].second - a[k].second);
      }
    }
    return a.back().second;
  };
  std::vector<ViaPoint> via;
  for (double t : merged) via.push_back({Vec3(value_at(0, t), value_at(1, t), value_at(2, t)), t});
  return via;
}

std::vector<ViaPoint> drawing(double duration_s) {
  UniformNoise u(0.5, 0x5eed'd7'02);
  std::vector<ViaPoint> via;
  via.push_back({Vec3::Zero(), 0.0});
  double t = 0.5;
  double phase = 0.0;
  while (t < duration_s + 1.0) {
    const double r = draw(u, 35.0, 60.0);
    via.push_back({Vec3(r * std::cos(phase), r * std::sin(phase), draw(u, -8.0, 8.0)), t});
    phase += draw(u, 0.5, 0.9);
    t += draw(u, 0.55, 0.85);
  }
  via.push_back({Vec3::Zero(), t + 0.5});
  return via;
}

}  // namespace

std::span<const TrajectoryPresetInfo> trajectory_presets() noexcept { return kPresets; }

MinimumJerkTrajectory make_preset_trajectory(std::string_view name, double duration_s) {
  if (!std::isfinite(duration_s) || duration_s <= 0.0)
    throw std::invalid_argument("trajectory preset: duration must be finite and > 0 s, got " + std::to_string(duration_s));
  if (name == "hand3d") return MinimumJerkTrajectory(hand3d(duration_s));
  if (name == "drawing") return MinimumJerkTrajectory(drawing(duration_s));
  std::string known;
  for (const auto& p : kPresets) known += (known.empty() ? "" : ", ") + std::string(p.name);
  throw std::invalid_argument("unknown trajectory preset '" + std::string(name) + "' (known: " + known + ")");
}

}  // namespace telementor::predictor
