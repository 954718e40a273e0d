#include "telementor/error.hpp"
#include "telementor/hrtc/report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>

namespace telementor::hrtc {

namespace {

// Figures for the text report: %.6g, "null" for a non-finite one (as the JSON shows it).
std::string num(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

// Key order kept as written (ordered_json): `telementor pair` and people read these files.
using Json = nlohmann::ordered_json;

// Not-a-number (no figure) as null, as JSON has no NaN.
Json number(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

// servo.period_us.excess_over_host and friends: a minus b at each quantile, µs.
Json difference_us(const core::DurationSummary& a, const core::DurationSummary& b) {
  return {{"p50", core::to_us(a.p50 - b.p50)}, {"p99", core::to_us(a.p99 - b.p99)}, {"p999", core::to_us(a.p999 - b.p999)}};
}

// servo.period_us.excess_over_host (the JSON and the text say the same): the servo's
// periods in the baseline's own windows against the baseline's. The same stretches of time,
// so a hypervisor stall or a burst of load is on both sides of the difference; against the
// whole run, the half the baseline never saw moved the p99.9 by hundreds of µs between runs
// on a VM (docs/realtime.md).
Json excess_over_host_us(const HostReport& h) { return difference_us(h.servo_with, h.period); }

}  // namespace

nlohmann::ordered_json latency_us(const core::DurationSummary& s) {
  return {{"p50", core::to_us(s.p50)}, {"p99", core::to_us(s.p99)}, {"p999", core::to_us(s.p999)},
          {"max", core::to_us(s.max)}, {"mean", core::to_us(s.mean)}, {"count", s.count}};
}

void add_passivity(SiteReport& r, const PassivityController& passivity, const OscillationDetector& oscillation) {
  r.passivity = to_string(passivity.mode());
  r.energy = passivity.books();
  r.oscillation = oscillation.summary();
  r.oscillation_threshold_n = oscillation.config().threshold_n;
}

std::string to_json(const SiteReport& r) {
  Json servo = {{"rate_hz", number(r.rate_hz)},
                {"duration_s", number(r.duration_s)},
                {"realtime", r.realtime},
                {"period_us", latency_us(r.period)},
                {"compute_us", latency_us(r.compute)},
                {"lateness_us", latency_us(r.lateness)},
                {"ticks", r.ticks},
                {"overruns", r.overruns},
                {"missed", r.missed},
                {"faults", {{"bad_position", r.faults.bad_position}, {"bad_estimate", r.faults.bad_estimate}}}};
  if (r.host.measured) {
    const HostReport& h = r.host;
    servo["period_us"]["excess_over_host"] = excess_over_host_us(h);
    servo["host_baseline_us"] = latency_us(h.period);
    servo["host"] = {{"holds_rate", h.holds}, {"verdict", h.verdict}, {"realtime", h.realtime},
                     {"window_s", h.window_s}, {"lateness_us", latency_us(h.lateness)}};
    Json perturbation = {{"period_with_baseline_us", latency_us(h.servo_with)},
                         {"period_without_baseline_us", latency_us(h.servo_without)}};
    perturbation["with_minus_without_us"] = difference_us(h.servo_with, h.servo_without);
    servo["baseline_perturbation_us"] = std::move(perturbation);
  }
  Json device = {{"name", r.device},
                 {"force_limit_n", number(r.force_limit_n)},
                 {"writes", r.device_counters.writes},
                 {"clamped", r.device_counters.clamped},
                 {"non_finite", r.device_counters.non_finite},
                 {"max_commanded_n", number(r.device_counters.max_commanded_n)},
                 {"max_sent_n", number(r.device_counters.max_sent_n)}};
  Json link = {{"status", r.link_status},   {"delay_ms", number(r.delay_ms)},   {"sent", r.link.sent},
               {"received", r.link.received}, {"lost", r.link.lost},            {"late", r.link.late},
               {"duplicates", r.link.duplicates}, {"held", r.link.held}, {"peer_starving_ticks", r.peer_starving_ticks}};
  if (!r.link_json.is_null()) link["detail"] = r.link_json;
  const EnergyBooks& e = r.energy;
  Json passivity = {{"mode", r.passivity},
                    {"in_mj", number(e.in_mj.sum())},
                    {"out_mj", number(e.out_mj.sum())},
                    {"dissipated_mj", number(e.dissipated_mj.sum())},
                    {"remote_in_mj", number(e.remote_in_mj.sum())},
                    {"observer_mj", number(e.observer_mj.minCoeff())},
                    {"observer_min_mj", number(e.observer_min_mj)},
                    {"damped_ticks", e.active_ticks},
                    {"capped_ticks", e.capped_ticks},
                    {"remote_samples", e.remote_samples},
                    {"unguarded_ticks", e.unguarded_ticks}};
  const OscillationSummary& os = r.oscillation;
  Json oscillation = {{"force_rms_n", number(os.force_rms_n)},
                      {"band_rms_n", number(os.band_rms_n)},
                      {"dominant_hz", number(os.dominant_hz)},
                      {"threshold_n", number(r.oscillation_threshold_n)},
                      {"blocks", os.blocks},
                      {"blocks_over", os.blocks_over},
                      {"longest_run", os.longest_run},
                      {"detected", os.detected}};
  Json j = {{"role", r.role},
            {"name", r.name},
            {"predictor", r.predictor},
            {"servo", std::move(servo)},
            {"device", std::move(device)},
            {"link", std::move(link)},
            {"passivity", std::move(passivity)},
            {"oscillation", std::move(oscillation)},
            {"log", {{"written", r.log_written}, {"dropped", r.log_dropped}}}};
  // Invalid UTF-8 in a name or a device string is replaced, not thrown at the end of a run.
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

std::string to_text(const SiteReport& r) {
  std::ostringstream o;
  auto lat = [&](const char* what, const core::DurationSummary& s) {
    o << "  " << what << " p50 " << num(core::to_us(s.p50)) << " us, p99 " << num(core::to_us(s.p99)) << ", p99.9 "
      << num(core::to_us(s.p999)) << ", max " << num(core::to_us(s.max)) << "\n";
  };
  o << r.name << " (" << r.role << "): " << r.ticks << " ticks in " << num(r.duration_s) << " s at "
    << num(r.rate_hz) << " Hz, " << r.overruns << " overruns, " << r.missed << " missed deadlines\n";
  lat("period ", r.period);
  lat("compute", r.compute);
  lat("late   ", r.lateness);
  if (r.host.measured) {
    const HostReport& h = r.host;
    lat("host   ", h.period);
    const Json excess = excess_over_host_us(h);
    o << "  servo excess over host (same windows): p99 " << num(excess["p99"].get<double>()) << " us, p99.9 "
      << num(excess["p999"].get<double>()) << "; servo period p99 with the baseline running "
      << num(core::to_us(h.servo_with.p99)) << " us, without " << num(core::to_us(h.servo_without.p99)) << "\n";
    o << "  " << h.verdict << "\n";
  }
  o << "  device " << r.device << ": max force sent " << num(r.device_counters.max_sent_n) << " N (limit "
    << num(r.force_limit_n) << "), " << r.device_counters.clamped << " clamped, " << r.device_counters.non_finite
    << " non-finite\n";
  o << "  link " << r.link_status << ", delay " << num(r.delay_ms) << " ms, predictor " << r.predictor << ": sent "
    << r.link.sent << ", received " << r.link.received << ", lost " << r.link.lost << ", late " << r.link.late
    << ", duplicates " << r.link.duplicates << ", held " << r.link.held << "\n";
  o << "  " << stability_line(nlohmann::json::parse(to_json(r))) << "\n";
  return o.str();
}

std::string stability_line(const nlohmann::json& j) {
  const auto at = [&j](const char* section, const char* key) -> const nlohmann::json& {
    static const nlohmann::json none;
    if (!j.is_object() || !j.contains(section) || !j[section].is_object() || !j[section].contains(key)) return none;
    return j[section][key];
  };
  const auto fig = [](const nlohmann::json& v) { return v.is_number() ? num(v.get<double>()) : std::string("-"); };
  const auto count = [](const nlohmann::json& v) { return v.is_number() ? v.dump() : std::string("-"); };
  std::string line = j.is_object() && j.contains("name") && j["name"].is_string() ? j["name"].get<std::string>() : "?";
  line.append(": ").append(count(at("device", "clamped"))).append(" clamped ticks; ");
  const nlohmann::json& detected = at("oscillation", "detected");
  line.append(detected.is_boolean() ? (detected.get<bool>() ? "OSCILLATION" : "no oscillation") : "oscillation -");
  line.append(" (force RMS ").append(fig(at("oscillation", "force_rms_n")));
  line.append(" N; above ").append(fig(at("oscillation", "threshold_n")));
  line.append(" N in ").append(count(at("oscillation", "blocks_over")));
  line.append(" s, peak ").append(fig(at("oscillation", "band_rms_n")));
  line.append(" N at ").append(fig(at("oscillation", "dominant_hz")));
  line.append(" Hz); passivity ");
  const nlohmann::json& mode = at("passivity", "mode");
  line.append(mode.is_string() ? mode.get<std::string>() : "-");
  line.append(": in ").append(fig(at("passivity", "in_mj")));
  line.append(" mJ, out ").append(fig(at("passivity", "out_mj")));
  line.append(", dissipated ").append(fig(at("passivity", "dissipated_mj")));
  line.append(", remote in ").append(fig(at("passivity", "remote_in_mj")));
  line.append(", observer min ").append(fig(at("passivity", "observer_min_mj")));
  line.append(" mJ, ").append(count(at("passivity", "damped_ticks"))).append(" damped ticks");
  return line;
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
