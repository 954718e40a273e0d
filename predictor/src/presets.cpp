#include "telementor/error.hpp"
#include "telementor/predictor/presets.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "telementor/predictor/sensor.hpp"

namespace telementor::predictor {

namespace {

constexpr std::array<TrajectoryPresetInfo, 2> kPresets{{
    {"hand3d", "3-D hand motion with fast sharp turns (peak > 800 mm/s, like Fig. 3.13a)"},
    {"drawing", "slow drawing: 25-50 mm strokes of 0.9-1.6 s with pauses (~100-150 mm/s)"},
}};

// Uniform draw in [lo, hi) from the portable generator of sensor.hpp.
double draw(UniformNoise& u, double lo, double hi) { return lo + (hi - lo) * (u() + 0.5); }

struct AxisTempo {
  double amp_lo_mm, amp_hi_mm;  // extreme's distance from the centre
  double dur_lo_s, dur_hi_s;    // stroke duration
  double pause_lo_s, pause_hi_s;
  double start_s;               // first stroke starts here (from rest at 0)
};

std::vector<StrokeTrajectory::Stroke> strokes(UniformNoise& u, const AxisTempo& a, double sign, double duration_s) {
  std::vector<StrokeTrajectory::Stroke> out;
  double t = a.start_s;
  double at = 0.0;
  while (t < duration_s + 0.5) {
    const double to = sign * draw(u, a.amp_lo_mm, a.amp_hi_mm);
    const double d = draw(u, a.dur_lo_s, a.dur_hi_s);
    out.push_back({t, t + d, at, to});
    at = to;
    sign = -sign;
    t += d + draw(u, a.pause_lo_s, a.pause_hi_s);
  }
  return out;
}

StrokeTrajectory hand3d(double duration_s) {
  UniformNoise u(0.5, 0x5eed'3d'01);
  std::array<std::vector<StrokeTrajectory::Stroke>, 3> axes;
  axes[0] = strokes(u, {70.0, 110.0, 0.28, 0.42, 0.0, 0.03, 0.20}, 1.0, duration_s);
  axes[1] = strokes(u, {35.0, 70.0, 0.30, 0.50, 0.0, 0.05, 0.27}, -1.0, duration_s);
  axes[2] = strokes(u, {15.0, 30.0, 0.45, 0.80, 0.0, 0.10, 0.35}, 1.0, duration_s);
  return StrokeTrajectory(std::move(axes));
}

StrokeTrajectory drawing(double duration_s) {
  UniformNoise u(0.5, 0x5eed'd7'02);
  std::array<std::vector<StrokeTrajectory::Stroke>, 3> axes;
  axes[0] = strokes(u, {25.0, 50.0, 0.9, 1.6, 0.0, 0.3, 0.3}, 1.0, duration_s);
  axes[1] = strokes(u, {25.0, 50.0, 0.9, 1.6, 0.0, 0.3, 0.7}, 1.0, duration_s);
  axes[2] = strokes(u, {3.0, 8.0, 1.5, 2.5, 0.2, 0.8, 0.5}, -1.0, duration_s);
  return StrokeTrajectory(std::move(axes));
}

}  // namespace

StrokeTrajectory::StrokeTrajectory(std::array<std::vector<Stroke>, 3> axes) : axes_(std::move(axes)) {
  for (int i = 0; i < 3; ++i) {
    const auto& a = axes_[static_cast<std::size_t>(i)];
    const auto fail = [&](std::size_t k, const std::string& what) {
      throw InvalidArgument("stroke trajectory: axis " + std::to_string(i) + " stroke " + std::to_string(k) +
                                  ": " + what);
    };
    if (a.empty()) fail(0, "no strokes");
    for (std::size_t k = 0; k < a.size(); ++k) {
      const Stroke& s = a[k];
      if (!std::isfinite(s.t0_s) || !std::isfinite(s.t1_s) || !std::isfinite(s.from_mm) || !std::isfinite(s.to_mm))
        fail(k, "not finite");
      if (!(s.t1_s > s.t0_s)) fail(k, "needs t1 > t0");
      if (k > 0 && s.t0_s < a[k - 1].t1_s) fail(k, "starts before the previous stroke ends");
      if (k > 0 && std::abs(s.from_mm - a[k - 1].to_mm) > 1e-9) fail(k, "does not start where the previous ended");
    }
    end_s_ = std::max(end_s_, a.back().t1_s);
  }
}

MotionState StrokeTrajectory::evaluate(double t_s) const noexcept {
  MotionState out;
  for (int i = 0; i < 3; ++i) {
    const auto& a = axes_[static_cast<std::size_t>(i)];
    // The last stroke starting at or before t.
    const auto it = std::upper_bound(a.begin(), a.end(), t_s, [](double t, const Stroke& s) { return t < s.t0_s; });
    if (it == a.begin()) {
      out.position_mm(i) = a.front().from_mm;
      continue;
    }
    const Stroke& s = *(it - 1);
    if (t_s >= s.t1_s) {
      out.position_mm(i) = s.to_mm;
      continue;
    }
    const double d = s.t1_s - s.t0_s;
    const double u = (t_s - s.t0_s) / d;
    const double l = s.to_mm - s.from_mm;
    const double u2 = u * u, u3 = u2 * u;
    out.position_mm(i) = s.from_mm + l * u3 * (10.0 - 15.0 * u + 6.0 * u2);
    out.velocity_mm_s(i) = l / d * 30.0 * u2 * (1.0 - 2.0 * u + u2);
    out.acceleration_mm_s2(i) = l / (d * d) * 60.0 * u * (1.0 - 3.0 * u + 2.0 * u2);
    out.jerk_mm_s3(i) = l / (d * d * d) * 60.0 * (1.0 - 6.0 * u + 6.0 * u2);
  }
  return out;
}

std::span<const TrajectoryPresetInfo> trajectory_presets() noexcept { return kPresets; }

StrokeTrajectory make_preset_trajectory(std::string_view name, double duration_s) {
  if (!std::isfinite(duration_s) || duration_s <= 0.0)
    throw InvalidArgument("trajectory preset: duration must be finite and > 0 s, got " + std::to_string(duration_s));
  if (name == "hand3d") return hand3d(duration_s);
  if (name == "drawing") return drawing(duration_s);
  std::string known;
  for (const auto& p : kPresets) known += (known.empty() ? "" : ", ") + std::string(p.name);
  throw InvalidArgument("unknown trajectory preset '" + std::string(name) + "' (known: " + known + ")");
}

}  // namespace telementor::predictor
