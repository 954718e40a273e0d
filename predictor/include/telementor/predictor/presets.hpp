#pragma once
// Reference hand trajectories for the delay-sweep experiment (§3.6.2) and demos.
//
// Each preset is a StrokeTrajectory: per Cartesian axis, a sequence of rest-to-rest
// minimum-jerk strokes (Flash & Hogan's point-to-point solution, Eq. 3.29 with two points:
// p = a + (b − a)(10s³ − 15s⁴ + 6s⁵)) between alternating extremes, each axis on its own
// tempo. An axis is at rest (v = a = 0) where it reverses, so the hand slows into every
// turn as the two-thirds power law says (§3.4), while the other axes keep moving: a 3-D
// path with sharp turns whose speed and amplitude differ per direction (the reason the
// thesis reports RMSE per axis, Fig. 3.14d).
//  * "hand3d"  — fast hand motion like Fig. 3.13a: x ±70–110 mm strokes of 0.28–0.42 s,
//                y ±35–70 mm of 0.30–0.50 s, z ±15–30 mm of 0.45–0.80 s; peak speed > 800 mm/s;
//  * "drawing" — slow drawing: ±25–50 mm strokes of 0.9–1.6 s (x, y) and small slow depth
//                changes; peak speed ~100–150 mm/s, with short pauses.
// (The handwriting script is hrtc's letters_script(): the sweep library names it
// "handwriting", so the stroke table exists once.)
//
// Deterministic: the strokes come from a fixed internal seed, so a preset is the same
// everywhere. Positions in mm around the origin (device frame), times in s from 0.
// Construction allocates and throws (setup); evaluate() is noexcept and allocation-free.

#include <array>
#include <span>
#include <string_view>
#include <vector>

#include "telementor/predictor/motion_state.hpp"

namespace telementor::predictor {

/// Per-axis rest-to-rest minimum-jerk strokes (see the file comment).
class StrokeTrajectory {
 public:
  /// One stroke of one axis: from from_mm at t0_s to to_mm at t1_s, at rest at both ends.
  struct Stroke {
    double t0_s = 0.0, t1_s = 0.0;
    double from_mm = 0.0, to_mm = 0.0;
  };
  /// Per axis, strokes in time order, t1 > t0, each starting at or after the previous one's
  /// end and where it ended (gaps are pauses). Throws std::invalid_argument naming the axis
  /// and stroke otherwise (or for an empty axis).
  explicit StrokeTrajectory(std::array<std::vector<Stroke>, 3> axes);

  /// p, v, a, j at t_s; before the first / after the last stroke the axis rests there.
  [[nodiscard]] MotionState evaluate(double t_s) const noexcept;
  /// The end of the last stroke over all axes, s.
  [[nodiscard]] double end_time_s() const noexcept { return end_s_; }
  [[nodiscard]] const std::array<std::vector<Stroke>, 3>& axes() const noexcept { return axes_; }

 private:
  std::array<std::vector<Stroke>, 3> axes_;
  double end_s_ = 0.0;
};

/// One preset's name and a one-line description.
struct TrajectoryPresetInfo {
  std::string_view name;
  std::string_view description;
};

/// The presets this header builds, in a fixed order.
[[nodiscard]] std::span<const TrajectoryPresetInfo> trajectory_presets() noexcept;

/// Builds the named preset lasting at least duration_s (> 0, finite). Throws
/// std::invalid_argument for an unknown name (listing the known ones) or a bad duration.
[[nodiscard]] StrokeTrajectory make_preset_trajectory(std::string_view name, double duration_s = 20.0);

}  // namespace telementor::predictor
