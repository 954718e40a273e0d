#pragma once
// Reference hand trajectories for the delay-sweep experiment (§3.6.2) and demos, as
// minimum-jerk paths through generated via points (trajectory.hpp):
//  * "hand3d"  — a 3-D hand motion with fast, sharp turns like Fig. 3.13a: per-axis
//                zig-zags of different amplitude and tempo (x wide and fast, y medium,
//                z small and slow); peak speed over 800 mm/s, turns every 0.25–0.45 s;
//  * "drawing" — slow drawing: a wobbly closed loop (radius ~50 mm) traced at
//                ~60–120 mm/s with gentle depth changes.
// (The handwriting script is hrtc's letters_script(): the sweep library names it
// "handwriting", so the stroke table exists once.)
//
// Deterministic: the via points come from a fixed internal seed, so a preset is the same
// everywhere. Positions in mm around the origin (device frame), times in s from 0.
// Construction allocates (setup code); evaluation of the result is real-time safe.

#include <span>
#include <string_view>

#include "telementor/predictor/trajectory.hpp"

namespace telementor::predictor {

/// One preset's name and a one-line description.
struct TrajectoryPresetInfo {
  std::string_view name;
  std::string_view description;
};

/// The presets this header builds, in a fixed order.
[[nodiscard]] std::span<const TrajectoryPresetInfo> trajectory_presets() noexcept;

/// Builds the named preset lasting at least duration_s (> 0, finite; via points are added
/// until it does). Throws std::invalid_argument for an unknown name (listing the known
/// ones) or a bad duration.
[[nodiscard]] MinimumJerkTrajectory make_preset_trajectory(std::string_view name, double duration_s = 20.0);

}  // namespace telementor::predictor
