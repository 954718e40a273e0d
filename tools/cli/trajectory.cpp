// telementor trajectory: a minimum-jerk path through timed via points, sampled at a fixed rate
// with seeded uniform measurement noise, written as t,x,y,z (and optionally the noiseless truth
// with its derivatives), for benches and experiments that need a known reference.
#include <array>
#include <charconv>
#include <cmath>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "command.hpp"
#include "files.hpp"
#include "telementor/predictor/csv.hpp"
#include "telementor/predictor/sensor.hpp"
#include "telementor/predictor/trajectory.hpp"

namespace telementor::cli {

namespace {

namespace tp = telementor::predictor;

struct Options {
  std::string via;
  double rate_hz = 1000.0;
  double noise_mm = 0.03;
  std::uint64_t seed = 1;
  std::string output;
  std::string truth;
};

// A number as a user would type it ("0.5", not "0.500000").
std::string show(double v) {
  std::ostringstream out;
  out << v;
  return out.str();
}

double parse_number(std::string_view text, std::string_view point, std::string_view what) {
  while (!text.empty() && text.front() == ' ') text.remove_prefix(1);
  while (!text.empty() && text.back() == ' ') text.remove_suffix(1);
  std::string_view digits = text;
  if (!digits.empty() && digits.front() == '+') digits.remove_prefix(1);
  double value = 0.0;
  const auto [ptr, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), value);
  if (digits.empty() || ec != std::errc{} || ptr != digits.data() + digits.size() || !std::isfinite(value))
    throw telementor::UsageError("--via: in '" + std::string(point) + "', " + std::string(what) + " '" + std::string(text) +
                     "' is not a finite number (expected x,y,z@t)");
  return value;
}

std::vector<tp::ViaPoint> parse_via(std::string_view text) {
  std::vector<tp::ViaPoint> via;
  std::size_t start = 0;
  while (start <= text.size()) {
    std::size_t end = text.find(';', start);
    if (end == std::string_view::npos) end = text.size();
    const std::string_view point = text.substr(start, end - start);
    start = end + 1;
    if (point.find_first_not_of(' ') == std::string_view::npos) {
      if (end == text.size() && !via.empty()) break;  // a trailing ';' is fine
      throw telementor::UsageError("--via: empty point " + std::to_string(via.size() + 1) + " in '" + std::string(text) +
                       "' (expected \"x,y,z@t;x,y,z@t;...\", mm and s)");
    }
    const std::size_t at = point.find('@');
    if (at == std::string_view::npos || point.find('@', at + 1) != std::string_view::npos)
      throw telementor::UsageError("--via: point '" + std::string(point) + "' needs exactly one '@' (expected x,y,z@t)");
    const std::string_view xyz = point.substr(0, at);
    std::array<std::string_view, 3> parts{};
    std::size_t from = 0;
    for (int i = 0; i < 3; ++i) {
      const std::size_t comma = xyz.find(',', from);
      const bool last = i == 2;
      if (last != (comma == std::string_view::npos))
        throw telementor::UsageError("--via: point '" + std::string(point) + "' needs 3 coordinates x,y,z before '@'");
      parts[static_cast<std::size_t>(i)] = xyz.substr(from, last ? std::string_view::npos : comma - from);
      from = comma + 1;
    }
    tp::ViaPoint v;
    v.position_mm = {parse_number(parts[0], point, "x"), parse_number(parts[1], point, "y"),
                     parse_number(parts[2], point, "z")};
    v.t_s = parse_number(point.substr(at + 1), point, "time");
    if (!via.empty() && !(v.t_s > via.back().t_s))
      throw telementor::UsageError("--via: point " + std::to_string(via.size() + 1) + " '" + std::string(point) +
                       "': time must be after the previous point's " + show(via.back().t_s) + " s");
    via.push_back(v);
  }
  if (via.size() < 2) throw telementor::UsageError("--via: needs at least 2 points, got " + std::to_string(via.size()) + " in '" +
                                       std::string(text) + "'");
  return via;
}

int run(const Options& o) {
  if (!std::isfinite(o.rate_hz) || o.rate_hz <= 0.0)
    throw telementor::UsageError("--rate: must be a finite number > 0 Hz, got " + show(o.rate_hz));
  if (!std::isfinite(o.noise_mm) || o.noise_mm < 0.0)
    throw telementor::UsageError("--noise-mm: must be a finite number >= 0 mm, got " + show(o.noise_mm));
  const std::vector<tp::ViaPoint> via = parse_via(o.via);
  const tp::MinimumJerkTrajectory traj(via);
  const double span = traj.end_time_s() - traj.start_time_s();
  if (span * o.rate_hz > 1e8)
    throw telementor::UsageError("--rate: " + show(o.rate_hz) + " Hz over " + show(span) +
                     " s would write more than 1e8 samples");
  const auto samples = static_cast<std::size_t>(std::floor(span * o.rate_hz * (1.0 + 1e-12) + 1e-9)) + 1;

  if (!o.truth.empty() && same_file(o.output, o.truth))
    throw telementor::UsageError("--truth: " + o.truth + " is the -o file too; name another file");
  tp::UniformNoise noise(o.noise_mm, o.seed);
  tp::CsvWriter out(o.output, {"t", "x", "y", "z"});
  std::unique_ptr<tp::CsvWriter> truth;
  if (!o.truth.empty())
    truth = std::make_unique<tp::CsvWriter>(
        o.truth, std::vector<std::string>{"t", "x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az", "jx", "jy", "jz"});
  double peak_speed = 0.0;
  for (std::size_t k = 0; k < samples; ++k) {
    const double t = std::min(traj.start_time_s() + static_cast<double>(k) / o.rate_hz, traj.end_time_s());
    const tp::MotionState s = traj.evaluate(t);
    peak_speed = std::max(peak_speed, s.velocity_mm_s.norm());
    const tp::Vec3 measured = s.position_mm + noise.vector();
    const std::array<double, 4> row{t, measured.x(), measured.y(), measured.z()};
    out.row(row);
    if (truth) {
      const std::array<double, 13> full{t,
                                        s.position_mm.x(),
                                        s.position_mm.y(),
                                        s.position_mm.z(),
                                        s.velocity_mm_s.x(),
                                        s.velocity_mm_s.y(),
                                        s.velocity_mm_s.z(),
                                        s.acceleration_mm_s2.x(),
                                        s.acceleration_mm_s2.y(),
                                        s.acceleration_mm_s2.z(),
                                        s.jerk_mm_s3.x(),
                                        s.jerk_mm_s3.y(),
                                        s.jerk_mm_s3.z()};
      truth->row(full);
    }
  }
  out.close();
  if (truth) truth->close();
  std::cout << "trajectory: " << samples << " samples at " << o.rate_hz << " Hz over " << span << " s through "
            << via.size() << " via points, peak speed " << peak_speed << " mm/s, noise +-" << o.noise_mm
            << " mm (seed " << o.seed << ") -> " << o.output << (truth ? " (truth: " + o.truth + ")" : "") << "\n";
  return 0;
}

const bool registered = register_command(
    {"trajectory", "Minimum-jerk path through timed via points, sampled with uniform noise (t,x,y,z CSV)",
     [](CLI::App& sub) -> Runner {
       auto o = std::make_shared<Options>();
       sub.add_option("--via", o->via, "via points \"x,y,z@t;x,y,z@t;...\" (mm, s; times increasing)")->required();
       sub.add_option("--rate", o->rate_hz, "sampling rate, Hz")->capture_default_str();
       sub.add_option("--noise-mm", o->noise_mm, "uniform noise half-width per axis, mm")->capture_default_str();
       sub.add_option("--seed", o->seed, "noise seed")->capture_default_str();
       sub.add_option("-o,--output", o->output, "noisy t,x,y,z CSV to write")->required();
       sub.add_option("--truth", o->truth, "also write the noiseless t,x,y,z,vx..jz CSV here");
       sub.footer("Example:\n  telementor trajectory --via \"0,0,0@0;40,20,0@0.8;0,40,10@1.6\" --noise-mm 0.03 -o /tmp/via.csv --truth /tmp/via_truth.csv");
       return [o] { return run(*o); };
     }});

}  // namespace

}  // namespace telementor::cli
