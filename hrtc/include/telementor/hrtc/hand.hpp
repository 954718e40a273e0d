#pragma once
// Simulated hands holding a simulated stylus: a reference path (what the person means to
// do) and an impedance (how stiffly they hold the stylus to it). The guiding force of
// the telementoring controller pushes the stylus against this impedance, so a stiff
// mentor's hand mostly ignores the trainee and a soft, passive trainee's hand follows.
//
// Units: mm, mm/s, s; stiffness N/mm, damping N·s/mm; device frame.

#include <memory>
#include <string>
#include <vector>

#include "telementor/hrtc/device.hpp"
#include "telementor/predictor/trajectory.hpp"

namespace telementor::hrtc {

/// A point of a reference path: position mm and velocity mm/s at one time.
struct PathPoint {
  Vec3 position_mm = Vec3::Zero();
  Vec3 velocity_mm_s = Vec3::Zero();
};

/// A time-parametrised reference path. at() is real-time safe (noexcept, no allocation).
class ReferencePath {
 public:
  virtual ~ReferencePath() = default;
  /// The path at t_s seconds since the path started (t < 0 → the start point).
  [[nodiscard]] virtual PathPoint at(double t_s) const noexcept = 0;
  /// One pass of the path, s (the path repeats or holds its end after this).
  [[nodiscard]] virtual double duration_s() const noexcept = 0;
};

/// A minimum-jerk path through timed via points (predictor::MinimumJerkTrajectory, Flash
/// & Hogan, Eq. 3.29–3.30): at rest at its first and last point, smooth through the others;
/// repeating after its last point when asked (make the last point the first for a loop).
class StrokePath final : public ReferencePath {
 public:
  /// points.size() ≥ 2; durations_s.size() == points.size() − 1, each > 0. Throws
  /// std::invalid_argument otherwise.
  StrokePath(std::vector<Vec3> points_mm, std::vector<double> durations_s, bool repeat = true);
  /// Durations from a mean speed: each segment takes max(min_segment_s, length/speed).
  static StrokePath from_speed(std::vector<Vec3> points_mm, double mean_speed_mm_s, double min_segment_s = 0.12,
                               bool repeat = true);

  [[nodiscard]] PathPoint at(double t_s) const noexcept override;
  [[nodiscard]] double duration_s() const noexcept override { return trajectory_.end_time_s(); }
  [[nodiscard]] const predictor::MinimumJerkTrajectory& trajectory() const noexcept { return trajectory_; }

 private:
  static predictor::MinimumJerkTrajectory make(const std::vector<Vec3>& points_mm,
                                               const std::vector<double>& durations_s);
  predictor::MinimumJerkTrajectory trajectory_;
  bool repeat_;
};

/// A recorded path (e.g. an fmkit-leap t,x,y,z trajectory), linearly interpolated,
/// velocity from the segment slope; time starts at the first sample.
class SampledPath final : public ReferencePath {
 public:
  /// ≥ 2 samples in strictly increasing time (std::invalid_argument otherwise).
  explicit SampledPath(predictor::PositionTrack track, bool repeat = true);
  [[nodiscard]] PathPoint at(double t_s) const noexcept override;
  [[nodiscard]] double duration_s() const noexcept override;

 private:
  predictor::PositionTrack track_;
  bool repeat_;
};

/// Another path scaled about `pivot_mm`, shifted by `offset_mm` and delayed by `lag_s`:
/// the active trainee's "slightly wrong" version of the mentor's script.
class TransformedPath final : public ReferencePath {
 public:
  TransformedPath(std::shared_ptr<const ReferencePath> base, Vec3 offset_mm, double scale, double lag_s = 0.0,
                  Vec3 pivot_mm = Vec3::Zero());
  [[nodiscard]] PathPoint at(double t_s) const noexcept override;
  [[nodiscard]] double duration_s() const noexcept override { return base_->duration_s(); }

 private:
  std::shared_ptr<const ReferencePath> base_;
  Vec3 offset_mm_;
  double scale_;
  double lag_s_;
  Vec3 pivot_mm_;
};

/// A path that stays at one point (a hand at rest).
class RestPath final : public ReferencePath {
 public:
  explicit RestPath(Vec3 point_mm = Vec3::Zero()) noexcept : point_mm_(point_mm) {}
  [[nodiscard]] PathPoint at(double) const noexcept override { return {point_mm_, Vec3::Zero()}; }
  [[nodiscard]] double duration_s() const noexcept override { return 0.0; }

 private:
  Vec3 point_mm_;
};

/// The handwriting script: the given letters (A–Z subset: "CEFHILMNTVWZ" and space) as
/// pen strokes in the x–y plane, letter height `height_mm`, the pen lifted `lift_mm` in
/// +z between strokes, written at `speed_mm_s`, centred on `centre_mm`, repeating.
/// Throws std::invalid_argument for a letter it cannot write.
[[nodiscard]] StrokePath letters_script(const std::string& text = "HI", double height_mm = 40.0,
                                        double speed_mm_s = 80.0, double lift_mm = 10.0,
                                        Vec3 centre_mm = Vec3::Zero());

/// How a hand holds the stylus.
struct HandImpedance {
  double stiffness_n_mm = 0.5;    ///< N/mm
  double damping_n_s_mm = 0.004;  ///< N·s/mm
  double max_force_n = 15.0;      ///< what the hand can push at most, N
};

/// A hand following `path` through `impedance`: F = K(x_ref − x) + B(v_ref − v),
/// saturated at max_force_n. The path's clock starts at the first call (or at the time
/// given to start()). Real-time safe.
class Hand final : public ExternalForce {
 public:
  Hand(std::shared_ptr<const ReferencePath> path, HandImpedance impedance);
  /// Sets the time (s, servo clock) at which the path starts; otherwise the first call.
  void start(double t_s) noexcept {
    start_s_ = t_s;
    started_ = true;
  }
  [[nodiscard]] Vec3 force_n(double t_s, const Vec3& position_mm, const Vec3& velocity_mm_s) noexcept override;
  /// Where the hand means the stylus to be at servo time t_s.
  [[nodiscard]] PathPoint reference(double t_s) const noexcept;
  [[nodiscard]] const HandImpedance& impedance() const noexcept { return impedance_; }

 private:
  std::shared_ptr<const ReferencePath> path_;
  HandImpedance impedance_;
  double start_s_ = 0.0;
  bool started_ = false;
};

}  // namespace telementor::hrtc
