#include "telementor/error.hpp"
#include "telementor/hrtc/hand.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <map>
#include <stdexcept>

namespace telementor::hrtc {

namespace {

// Wraps a time into one pass of a repeating path (or clamps it into [0, d]).
double wrap_time(double t_s, double duration_s, bool repeat) noexcept {
  if (!(t_s > 0.0) || !(duration_s > 0.0)) return 0.0;
  if (!repeat) return std::min(t_s, duration_s);
  return std::fmod(t_s, duration_s);
}

}  // namespace

predictor::MinimumJerkTrajectory StrokePath::make(const std::vector<Vec3>& points_mm,
                                                  const std::vector<double>& durations_s) {
  if (points_mm.size() < 2) throw InvalidArgument("stroke path: needs at least 2 points");
  if (durations_s.size() + 1 != points_mm.size())
    throw InvalidArgument("stroke path: needs one duration per segment");
  std::vector<predictor::ViaPoint> via;
  via.reserve(points_mm.size());
  double t = 0.0;
  for (std::size_t i = 0; i < points_mm.size(); ++i) {
    if (i > 0) {
      if (!(durations_s[i - 1] > 0.0) || !std::isfinite(durations_s[i - 1]))
        throw InvalidArgument("stroke path: segment " + std::to_string(i - 1) + " duration must be > 0 s");
      t += durations_s[i - 1];
    }
    via.push_back({points_mm[i], t});
  }
  return predictor::MinimumJerkTrajectory(via);
}

StrokePath::StrokePath(std::vector<Vec3> points_mm, std::vector<double> durations_s, bool repeat)
    : trajectory_(make(points_mm, durations_s)), repeat_(repeat) {}

StrokePath StrokePath::from_speed(std::vector<Vec3> points_mm, double mean_speed_mm_s, double min_segment_s,
                                  bool repeat) {
  if (!(mean_speed_mm_s > 0.0)) throw InvalidArgument("stroke path: speed must be > 0 mm/s");
  std::vector<double> durations;
  for (std::size_t i = 1; i < points_mm.size(); ++i)
    durations.push_back(std::max(min_segment_s, (points_mm[i] - points_mm[i - 1]).norm() / mean_speed_mm_s));
  return StrokePath(std::move(points_mm), std::move(durations), repeat);
}

PathPoint StrokePath::at(double t_s) const noexcept {
  const predictor::MotionState s = trajectory_.evaluate(wrap_time(t_s, duration_s(), repeat_));
  return {s.position_mm, s.velocity_mm_s};
}

SampledPath::SampledPath(predictor::PositionTrack track, bool repeat) : track_(std::move(track)), repeat_(repeat) {
  if (track_.size() < 2 || track_.position_mm.size() != track_.size())
    throw InvalidArgument("sampled path: needs at least 2 samples with one position per time");
  for (std::size_t i = 1; i < track_.size(); ++i)
    if (!(track_.t_s[i] > track_.t_s[i - 1]))
      throw InvalidArgument("sampled path: time does not increase at sample " + std::to_string(i));
}

double SampledPath::duration_s() const noexcept { return track_.t_s.back() - track_.t_s.front(); }

PathPoint SampledPath::at(double t_s) const noexcept {
  const std::vector<double>& ts = track_.t_s;
  const double t = ts.front() + wrap_time(t_s, duration_s(), repeat_);
  const auto it = std::upper_bound(ts.begin(), ts.end(), t);
  if (it == ts.end()) return {track_.position_mm.back(), Vec3::Zero()};
  if (it == ts.begin()) return {track_.position_mm.front(), Vec3::Zero()};
  const auto i = static_cast<std::size_t>(it - ts.begin());
  const Vec3& a = track_.position_mm[i - 1];
  const Vec3& b = track_.position_mm[i];
  const double dt = ts[i] - ts[i - 1];
  const double w = (t - ts[i - 1]) / dt;
  return {a + w * (b - a), (b - a) / dt};
}

TransformedPath::TransformedPath(std::shared_ptr<const ReferencePath> base, Vec3 offset_mm, double scale,
                                 double lag_s, Vec3 pivot_mm)
    : base_(std::move(base)), offset_mm_(offset_mm), scale_(scale), lag_s_(lag_s), pivot_mm_(pivot_mm) {
  if (!base_) throw InvalidArgument("transformed path: no base path");
  if (!std::isfinite(scale) || !std::isfinite(lag_s) || !offset_mm.allFinite())
    throw InvalidArgument("transformed path: offset, scale and lag must be finite");
}

PathPoint TransformedPath::at(double t_s) const noexcept {
  const PathPoint p = base_->at(t_s - lag_s_);
  return {pivot_mm_ + scale_ * (p.position_mm - pivot_mm_) + offset_mm_, scale_ * p.velocity_mm_s};
}

namespace {

using Stroke = std::vector<std::pair<double, double>>;  // (x, y) in letter units: width 0.6, height 1

const std::map<char, std::vector<Stroke>>& letter_strokes() {
  static const std::map<char, std::vector<Stroke>> table = {
      {'C', {{{0.6, 0.85}, {0.4, 1.0}, {0.15, 0.95}, {0.0, 0.7}, {0.0, 0.3}, {0.15, 0.05}, {0.4, 0.0}, {0.6, 0.15}}}},
      {'E', {{{0.6, 1.0}, {0.0, 1.0}, {0.0, 0.0}, {0.6, 0.0}}, {{0.0, 0.5}, {0.45, 0.5}}}},
      {'F', {{{0.6, 1.0}, {0.0, 1.0}, {0.0, 0.0}}, {{0.0, 0.5}, {0.45, 0.5}}}},
      {'H', {{{0.0, 1.0}, {0.0, 0.0}}, {{0.6, 1.0}, {0.6, 0.0}}, {{0.0, 0.5}, {0.6, 0.5}}}},
      {'I', {{{0.3, 1.0}, {0.3, 0.0}}}},
      {'L', {{{0.0, 1.0}, {0.0, 0.0}, {0.6, 0.0}}}},
      {'M', {{{0.0, 0.0}, {0.0, 1.0}, {0.3, 0.4}, {0.6, 1.0}, {0.6, 0.0}}}},
      {'N', {{{0.0, 0.0}, {0.0, 1.0}, {0.6, 0.0}, {0.6, 1.0}}}},
      {'T', {{{0.0, 1.0}, {0.6, 1.0}}, {{0.3, 1.0}, {0.3, 0.0}}}},
      {'V', {{{0.0, 1.0}, {0.3, 0.0}, {0.6, 1.0}}}},
      {'W', {{{0.0, 1.0}, {0.15, 0.0}, {0.3, 0.6}, {0.45, 0.0}, {0.6, 1.0}}}},
      {'Z', {{{0.0, 1.0}, {0.6, 1.0}, {0.0, 0.0}, {0.6, 0.0}}}},
  };
  return table;
}

}  // namespace

StrokePath letters_script(const std::string& text, double height_mm, double speed_mm_s, double lift_mm,
                          Vec3 centre_mm) {
  if (!(height_mm > 0.0)) throw InvalidArgument("letters script: height must be > 0 mm");
  const double advance = 0.85;  // letter pitch in letter-height units
  std::vector<Vec3> pts;
  const double width_units = advance * static_cast<double>(text.size()) - (advance - 0.6);
  const Vec3 origin = centre_mm - Vec3(0.5 * width_units * height_mm, 0.5 * height_mm, 0.0);
  const Vec3 up(0.0, 0.0, lift_mm);
  double pen_x = 0.0;
  for (char raw : text) {
    const char c = static_cast<char>(std::toupper(static_cast<unsigned char>(raw)));
    if (c != ' ') {
      const auto it = letter_strokes().find(c);
      if (it == letter_strokes().end())
        throw InvalidArgument(std::string("letters script: cannot write '") + raw +
                                    "' (known: CEFHILMNTVWZ and space)");
      for (const Stroke& stroke : it->second) {
        bool first = true;
        for (const auto& [x, y] : stroke) {
          const Vec3 p = origin + height_mm * Vec3(pen_x + x, y, 0.0);
          if (first) {
            pts.push_back(p + up);  // travel with the pen lifted, then put it down
            first = false;
          }
          pts.push_back(p);
        }
        pts.push_back(pts.back() + up);
      }
    }
    pen_x += advance;
  }
  if (pts.empty()) throw InvalidArgument("letters script: nothing to write");
  // Start and end lifted above the first stroke so the script repeats seamlessly.
  pts.insert(pts.begin(), pts.front());
  pts.push_back(pts.front());
  // Drop zero-length segments (repeated points) that would only add pauses of min length.
  std::vector<Vec3> cleaned;
  for (const Vec3& p : pts)
    if (cleaned.empty() || (p - cleaned.back()).norm() > 1e-9) cleaned.push_back(p);
  if (cleaned.size() < 2) cleaned.push_back(cleaned.front() + up);
  return StrokePath::from_speed(std::move(cleaned), speed_mm_s);
}

Hand::Hand(std::shared_ptr<const ReferencePath> path, HandImpedance impedance)
    : path_(std::move(path)), impedance_(impedance) {
  if (!path_) throw InvalidArgument("hand: no path");
  if (!(impedance.stiffness_n_mm >= 0.0) || !(impedance.damping_n_s_mm >= 0.0) || !(impedance.max_force_n >= 0.0))
    throw InvalidArgument("hand: stiffness, damping and max force must be >= 0");
}

PathPoint Hand::reference(double t_s) const noexcept { return path_->at(started_ ? t_s - start_s_ : 0.0); }

Vec3 Hand::force_n(double t_s, const Vec3& position_mm, const Vec3& velocity_mm_s) noexcept {
  if (!started_) start(t_s);
  const PathPoint ref = reference(t_s);
  const Vec3 f = impedance_.stiffness_n_mm * (ref.position_mm - position_mm) +
                 impedance_.damping_n_s_mm * (ref.velocity_mm_s - velocity_mm_s);
  return clamp_force(f, impedance_.max_force_n);
}

}  // namespace telementor::hrtc
