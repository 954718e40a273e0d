#include "telementor/error.hpp"
#include "telementor/hrtc/report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>

namespace telementor::hrtc {

namespace {

std::string num(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

std::string str(const std::string& s) {
  std::string out = "\"";
  for (const char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", c);
      out += buf;
    } else {
      out += c;
    }
  }
  return out + "\"";
}

std::string latency(const LatencySummary& s) {
  return "{\"p50\":" + num(s.p50_us) + ",\"p99\":" + num(s.p99_us) + ",\"p999\":" + num(s.p999_us) +
         ",\"max\":" + num(s.max_us) + ",\"mean\":" + num(s.mean_us) + ",\"count\":" + std::to_string(s.count) + "}";
}

}  // namespace

std::string to_json(const SiteReport& r) {
  std::ostringstream o;
  o << "{\"role\":" << str(r.role) << ",\"name\":" << str(r.name) << ",\"predictor\":" << str(r.predictor)
    << ",\"servo\":{\"rate_hz\":" << num(r.rate_hz) << ",\"duration_s\":" << num(r.duration_s)
    << ",\"realtime\":" << str(r.realtime) << ",\"period_us\":" << latency(r.period)
    << ",\"compute_us\":" << latency(r.compute) << ",\"lateness_us\":" << latency(r.lateness)
    << ",\"ticks\":" << r.ticks << ",\"overruns\":" << r.overruns << ",\"missed\":" << r.missed
    << ",\"faults\":{\"bad_position\":" << r.faults.bad_position << ",\"bad_estimate\":" << r.faults.bad_estimate
    << "}},\"device\":{\"name\":" << str(r.device) << ",\"force_limit_n\":" << num(r.force_limit_n)
    << ",\"writes\":" << r.device_counters.writes << ",\"clamped\":" << r.device_counters.clamped
    << ",\"non_finite\":" << r.device_counters.non_finite
    << ",\"max_commanded_n\":" << num(r.device_counters.max_commanded_n)
    << ",\"max_sent_n\":" << num(r.device_counters.max_sent_n) << "},\"link\":{\"status\":" << str(r.link_status)
    << ",\"delay_ms\":" << num(r.delay_ms) << ",\"sent\":" << r.link.sent << ",\"received\":" << r.link.received
    << ",\"lost\":" << r.link.lost << ",\"late\":" << r.link.late << ",\"duplicates\":" << r.link.duplicates
    << ",\"held\":" << r.link.held;
  if (!r.link_json.empty()) o << ",\"detail\":" << r.link_json;
  o << "},\"log\":{\"written\":" << r.log_written << ",\"dropped\":" << r.log_dropped << "}}";
  return o.str();
}

std::string to_text(const SiteReport& r) {
  std::ostringstream o;
  auto lat = [&](const char* what, const LatencySummary& s) {
    o << "  " << what << " p50 " << num(s.p50_us) << " us, p99 " << num(s.p99_us) << ", p99.9 " << num(s.p999_us)
      << ", max " << num(s.max_us) << "\n";
  };
  o << r.name << " (" << r.role << "): " << r.ticks << " ticks in " << num(r.duration_s) << " s at "
    << num(r.rate_hz) << " Hz, " << r.overruns << " overruns, " << r.missed << " missed deadlines\n";
  lat("period ", r.period);
  lat("compute", r.compute);
  lat("late   ", r.lateness);
  o << "  device " << r.device << ": max force sent " << num(r.device_counters.max_sent_n) << " N (limit "
    << num(r.force_limit_n) << "), " << r.device_counters.clamped << " clamped, " << r.device_counters.non_finite
    << " non-finite\n";
  o << "  link " << r.link_status << ", delay " << num(r.delay_ms) << " ms, predictor " << r.predictor << ": sent "
    << r.link.sent << ", received " << r.link.received << ", lost " << r.link.lost << ", late " << r.link.late
    << ", duplicates " << r.link.duplicates << ", held " << r.link.held << "\n";
  return o.str();
}

TrackingResult tracking_rmse(const predictor::PositionTrack& reference, const predictor::PositionTrack& follower,
                             double skip_s) {
  if (reference.size() < 2 || follower.size() < 2) throw InvalidArgument("tracking: a log has < 2 samples");
  TrackingResult r;
  r.from_s = std::max(reference.t_s.front(), follower.t_s.front()) + skip_s;
  r.to_s = std::min(reference.t_s.back(), follower.t_s.back());
  if (!(r.to_s > r.from_s))
    throw InvalidArgument("tracking: the logs do not overlap by more than " + num(skip_s) + " s");
  Vec3 sum = Vec3::Zero();
  std::size_t j = 0;
  for (std::size_t i = 0; i < reference.size(); ++i) {
    const double t = reference.t_s[i];
    if (t < r.from_s || t > r.to_s) continue;
    while (j + 2 < follower.size() && follower.t_s[j + 1] < t) ++j;
    const double t0 = follower.t_s[j], t1 = follower.t_s[j + 1];
    const double w = std::clamp((t - t0) / (t1 - t0), 0.0, 1.0);
    const Vec3 f = follower.position_mm[j] + w * (follower.position_mm[j + 1] - follower.position_mm[j]);
    sum += (reference.position_mm[i] - f).cwiseAbs2();
    ++r.samples;
  }
  if (r.samples == 0) throw InvalidArgument("tracking: no reference samples on the common timeline");
  r.rmse_mm = (sum / static_cast<double>(r.samples)).cwiseSqrt();
  return r;
}

}  // namespace telementor::hrtc
