#include "telementor/error.hpp"
#include "telementor/sweep/experiment.hpp"

#include <algorithm>
#include <atomic>
#include <fstream>
#include <cmath>
#include <memory>
#include <mutex>
#include <numeric>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "telementor/hrtc/hand.hpp"
#include "telementor/hrtc/site.hpp"
#include "telementor/predictor/presets.hpp"
#include "telementor/predictor/sensor.hpp"
#include "telementor/predictor/trajectory.hpp"
#include "telementor/sweep/pipeline.hpp"

namespace telementor::sweep {

namespace tp = telementor::predictor;

Vec3 Trajectory::at(double t_s) const noexcept {
  if (position_mm.empty()) return Vec3::Zero();
  const double x = std::clamp(t_s * rate_hz, 0.0, static_cast<double>(position_mm.size() - 1));
  const auto i = static_cast<std::size_t>(x);
  if (i + 1 >= position_mm.size()) return position_mm.back();
  const double f = x - static_cast<double>(i);
  return (1.0 - f) * position_mm[i] + f * position_mm[i + 1];
}

std::vector<std::string> trajectory_preset_names() {
  std::vector<std::string> names;
  for (const auto& p : tp::trajectory_presets()) names.emplace_back(p.name);
  names.emplace_back("handwriting");
  return names;
}

Trajectory load_trajectory(const std::string& spec, double rate_hz, double duration_s) {
  if (!std::isfinite(rate_hz) || rate_hz <= 0.0) throw InvalidArgument("trajectory: rate must be > 0 Hz");
  if (!std::isfinite(duration_s) || duration_s < 0.0) throw InvalidArgument("trajectory: duration must be >= 0 s");
  Trajectory out;
  out.name = spec;
  out.rate_hz = rate_hz;
  const double preset_s = duration_s > 0.0 ? duration_s : 20.0;
  const auto samples = [&](double d) { return static_cast<std::size_t>(std::floor(d * rate_hz + 1e-9)) + 1; };
  const auto names = trajectory_preset_names();
  if (spec == "handwriting") {
    // hrtc's letters script (the servo's simulated hand writes the same strokes), repeating.
    const hrtc::StrokePath path = hrtc::letters_script("TIME LINE", 30.0, 150.0, 8.0);
    const std::size_t n = samples(preset_s);
    for (std::size_t k = 0; k < n; ++k) out.position_mm.push_back(path.at(static_cast<double>(k) / rate_hz).position_mm);
    return out;
  }
  if (std::find(names.begin(), names.end(), spec) != names.end()) {
    const tp::StrokeTrajectory traj = tp::make_preset_trajectory(spec, preset_s);
    const std::size_t n = samples(preset_s);
    for (std::size_t k = 0; k < n; ++k) out.position_mm.push_back(traj.evaluate(static_cast<double>(k) / rate_hz).position_mm);
    return out;
  }
  if (!std::filesystem::exists(spec)) {
    std::string known;
    for (const auto& n : names) known += (known.empty() ? "" : ", ") + n;
    throw InvalidArgument("trajectory '" + spec + "': neither a preset (" + known + ") nor an existing CSV file");
  }
  tp::PositionTrack track = tp::read_position_csv(spec);
  if (track.size() < 2) throw InvalidArgument("trajectory '" + spec + "': needs at least 2 samples");
  const double t0 = track.t_s.front();
  for (double& t : track.t_s) t -= t0;
  tp::PositionTrack uniform = tp::resample(track, rate_hz, tp::Interpolation::cubic);
  std::size_t n = uniform.size();
  if (duration_s > 0.0) n = std::min(n, samples(duration_s));
  out.position_mm.assign(uniform.position_mm.begin(), uniform.position_mm.begin() + static_cast<std::ptrdiff_t>(n));
  return out;
}

MethodSpec parse_method_spec(const std::string& name) {
  if (const auto m = tp::parse_method(name)) return {name, *m};
  throw InvalidArgument("unknown method '" + name + "' (known: none, first-order, kf4, adaptive, auto)");
}

void SweepConfig::validate() const {
  const auto fail = [](const std::string& what) { throw InvalidArgument("sweep: " + what); };
  if (delays_ms.empty()) fail("no delays");
  for (double d : delays_ms)
    if (!std::isfinite(d) || d < 0.0 || d > 900.0) fail("delay " + std::to_string(d) + " ms is not in [0, 900] ms");
  if (!std::isfinite(jitter_ms) || jitter_ms < 0.0) fail("jitter must be >= 0 ms");
  if (!std::isfinite(loss_percent) || loss_percent < 0.0 || loss_percent > 100.0) fail("loss must be in [0, 100] %");
  if (methods.empty()) fail("no methods");
  for (const auto& m : methods) (void)parse_method_spec(m);
  if (runs < 1) fail("runs must be >= 1");
  if (!std::isfinite(sample_rate_hz) || sample_rate_hz < 10.0 || sample_rate_hz > 10000.0)
    fail("sample rate must be in [10, 10000] Hz");
  if (!std::isfinite(noise_mm) || noise_mm < 0.0) fail("noise must be >= 0 mm");
  if (!std::isfinite(margin_ms) || margin_ms < 0.0) fail("margin must be >= 0 ms");
  if (!std::isfinite(warmup_s) || warmup_s < 0.0) fail("warmup must be >= 0 s");
  if (!std::isfinite(turn_prominence_mm) || turn_prominence_mm < 0.0) fail("turn prominence must be >= 0 mm");
  if (threads < 0) fail("threads must be >= 0");
  if (!std::isfinite(max_late_ms) || max_late_ms < 0.0) fail("max_late_ms must be >= 0 ms (0: keep every run)");
  if (attempts < 1 || attempts > 20) fail("attempts must be in [1, 20]");
  if (!std::isfinite(max_refused_percent) || max_refused_percent < 0.0 || max_refused_percent > 100.0)
    fail("max_refused_percent must be in [0, 100] %");
  tp::validate(predictor);
}

std::string netem_profile(const SweepConfig& c, double delay_ms) {
  std::ostringstream s;
  s << "delay " << delay_ms << "ms";
  if (c.jitter_ms > 0.0) s << ' ' << c.jitter_ms << "ms";
  if (c.loss_percent > 0.0) s << " loss random " << c.loss_percent << '%';
  if (!c.netem_extra.empty()) s << ' ' << c.netem_extra;
  return s.str();
}

namespace {

// Turning points of one axis of the true trajectory (velocity sign changes, sign 0 carried),
// kept when their extreme stands out by the prominence from both neighbours.
struct Turn {
  std::size_t index;
  bool maximum;
};

std::vector<Turn> turning_points(const std::vector<Vec3>& p, int axis, double prominence_mm) {
  std::vector<Turn> raw;
  int last_sign = 0;
  std::size_t last_change = 0;
  for (std::size_t k = 1; k < p.size(); ++k) {
    const double d = p[k](axis) - p[k - 1](axis);
    const int sign = d > 0.0 ? 1 : (d < 0.0 ? -1 : 0);
    if (sign == 0) continue;
    if (last_sign != 0 && sign != last_sign) raw.push_back({last_change, last_sign > 0});
    if (sign != last_sign) last_change = k;
    last_change = k;
    last_sign = sign;
  }
  // Prominence: keep a turn if it differs by ≥ prominence from the previous kept turn and the
  // next raw one (a simple zig-zag filter: small wiggles are merged away).
  std::vector<Turn> kept;
  for (const Turn& t : raw) {
    if (!kept.empty() && kept.back().maximum == t.maximum) {
      // Same kind in a row after a dropped opposite: keep the more extreme one.
      const double a = p[kept.back().index](axis), b = p[t.index](axis);
      if (t.maximum ? b > a : b < a) kept.back() = t;
      continue;
    }
    if (!kept.empty() && std::abs(p[t.index](axis) - p[kept.back().index](axis)) < prominence_mm) {
      // Too small a swing: drop this one and the previous (they cancel) unless it is the first.
      if (kept.size() > 1) kept.pop_back();
      continue;
    }
    kept.push_back(t);
  }
  return kept;
}

}  // namespace

AxisMetrics score_axis(const std::vector<Vec3>& truth, const ReceiverOutput& rx, std::size_t first, int axis,
                       double prominence_mm, std::uint64_t* scored) {
  const std::vector<Vec3>& predicted = rx.predicted_mm;
  const std::vector<std::uint8_t>& have = rx.have;
  AxisMetrics m;
  double sum = 0.0;
  std::uint64_t n = 0;
  for (std::size_t k = first; k < truth.size(); ++k) {
    if (!have[k]) continue;
    const double e = predicted[k](axis) - rx.truth_mm[k](axis);
    sum += e * e;
    m.max_error_mm = std::max(m.max_error_mm, std::abs(e));
    ++n;
  }
  m.rmse_mm = n > 0 ? std::sqrt(sum / static_cast<double>(n)) : 0.0;
  if (scored != nullptr) *scored = n;
  const std::vector<Turn> turns = turning_points(truth, axis, prominence_mm);
  for (std::size_t i = 0; i < turns.size(); ++i) {
    const std::size_t c = turns[i].index;
    if (c < first) continue;
    const std::size_t lo = i > 0 ? (turns[i - 1].index + c) / 2 : first;
    const std::size_t hi = i + 1 < turns.size() ? (c + turns[i + 1].index) / 2 : truth.size() - 1;
    const double extreme = truth[c](axis);
    for (std::size_t k = std::max(lo, first); k <= hi; ++k) {
      if (!have[k]) continue;
      const double past = turns[i].maximum ? predicted[k](axis) - extreme : extreme - predicted[k](axis);
      m.overshoot_mm = std::max(m.overshoot_mm, past);
    }
  }
  return m;
}

std::vector<RunResult> run_point(const Trajectory& trajectory, const SweepConfig& config, double delay_ms,
                                 const std::vector<MethodSpec>& methods, int run) {
  PipelineSetup setup;
  setup.trajectory = &trajectory;
  setup.config = &config;
  setup.delay_ms = delay_ms;
  setup.methods = methods;
  setup.seed = config.seed + static_cast<std::uint64_t>(run);
  PipelineOutput out;
  int attempts = 1;
  if (config.mode == Mode::offline) {
    out = run_offline(setup);
  } else {
    const auto stalled = [&config](const PipelineOutput& o) {
      return config.max_late_ms > 0.0 &&
             (o.sender_late_max_ms > config.max_late_ms || o.receiver_late_max_ms > config.max_late_ms);
    };
    for (;; ++attempts) {
      out = run_loopback(setup);
      if (!stalled(out)) break;
      if (attempts == config.attempts) {
        std::ostringstream s;
        s << "sweep: the host stalled every loopback run at delay " << delay_ms << " ms, run " << run << " ("
          << attempts << " attempts; the last: sender " << out.sender_late_max_ms << " ms, receiver "
          << out.receiver_late_max_ms << " ms late, limit " << config.max_late_ms
          << " ms): its figures would measure the host, not the link. Run it with less load beside it, or raise "
             "--max-late";
        throw RunError(s.str());
      }
    }
  }
  if (static_cast<double>(out.refused) > 0.01 * config.max_refused_percent * static_cast<double>(out.sent)) {
    // The receiver never played what it refused: the scores would be over the rest alone.
    std::ostringstream s;
    s << "sweep: trajectory '" << trajectory.name << "': the receiving link refused " << out.refused << " of "
      << out.sent << " samples at delay " << delay_ms << " ms, run " << run << " (" << out.refused_why
      << "), more than the " << config.max_refused_percent
      << " % allowed (--max-refused): the path or its estimates leave the link's plausibility bounds, so its "
         "figures would describe concealment, not prediction. Move or scale it inside them";
    throw RunError(s.str());
  }
  const auto first = static_cast<std::size_t>(std::ceil(config.warmup_s * trajectory.rate_hz));
  std::vector<RunResult> results;
  for (std::size_t m = 0; m < methods.size(); ++m) {
    RunResult r;
    r.delay_ms = delay_ms;
    r.method = methods[m].name;
    r.run = run;
    const ReceiverOutput& rx = out.receivers[m];
    for (int i = 0; i < 3; ++i)
      r.axes[static_cast<std::size_t>(i)] = score_axis(trajectory.position_mm, rx, first, i, config.turn_prominence_mm,
                                                       &r.frames_scored);
    r.sent = out.sent;
    r.played = rx.played;
    r.concealed = rx.concealed;
    r.late = rx.late;
    r.lost = rx.lost;
    r.refused = out.refused;
    r.max_delay_ms = out.max_delay_ms;
    r.sender_late_max_ms = out.sender_late_max_ms;
    r.sender_bunched = out.sender_bunched;
    r.receiver_late_max_ms = out.receiver_late_max_ms;
    r.attempts = attempts;
    results.push_back(std::move(r));
  }
  return results;
}

RunResult run_once(const Trajectory& trajectory, const SweepConfig& config, double delay_ms, const MethodSpec& method,
                   int run) {
  config.validate();
  return run_point(trajectory, config, delay_ms, {method}, run).front();
}

Stat SweepResult::stat(std::size_t delay_index, const std::string& method, int axis, int field) const {
  std::vector<double> v;
  const double d = config.delays_ms.at(delay_index);
  for (const RunResult& r : runs) {
    if (r.delay_ms != d || r.method != method) continue;
    const AxisMetrics& a = r.axes[static_cast<std::size_t>(axis)];
    v.push_back(field == 0 ? a.rmse_mm : (field == 1 ? a.max_error_mm : a.overshoot_mm));
  }
  Stat s;
  if (v.empty()) return s;
  s.mean = std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
  if (v.size() > 1) {
    double ss = 0.0;
    for (double x : v) ss += (x - s.mean) * (x - s.mean);
    s.std = std::sqrt(ss / static_cast<double>(v.size() - 1));
  }
  return s;
}

std::vector<std::string> SweepResult::best_by_delay(int axis, bool include_auto) const {
  std::vector<std::string> best;
  for (std::size_t d = 0; d < config.delays_ms.size(); ++d) {
    std::string name;
    double lowest = INFINITY;
    for (const auto& m : config.methods) {
      if (m == "auto" && !include_auto) continue;
      const double v = stat(d, m, axis).mean;
      if (v < lowest) {
        lowest = v;
        name = m;
      }
    }
    best.push_back(name);
  }
  return best;
}

SweepResult run_sweep(const Trajectory& trajectory, const SweepConfig& config, const Progress& progress) {
  config.validate();
  if (trajectory.position_mm.size() < 2) throw InvalidArgument("sweep: the trajectory is empty");
  std::vector<MethodSpec> methods;
  for (const auto& m : config.methods) methods.push_back(parse_method_spec(m));
  struct Job {
    std::size_t delay;
    int run;
  };
  std::vector<Job> jobs;
  for (std::size_t d = 0; d < config.delays_ms.size(); ++d)
    for (int r = 0; r < config.runs; ++r) jobs.push_back({d, r});
  std::vector<std::vector<RunResult>> slots(jobs.size());
  const std::size_t total = jobs.size() * methods.size();
  std::atomic<std::size_t> next{0}, done{0};
  std::mutex report;
  std::exception_ptr failure;
  auto worker = [&] {
    for (;;) {
      const std::size_t j = next.fetch_add(1);
      if (j >= jobs.size()) return;
      try {
        slots[j] = run_point(trajectory, config, config.delays_ms[jobs[j].delay], methods, jobs[j].run);
      } catch (...) {
        const std::lock_guard lock(report);
        if (!failure) failure = std::current_exception();
        next = jobs.size();
        return;
      }
      const std::size_t now_done = done.fetch_add(methods.size()) + methods.size();
      if (progress) {
        const std::lock_guard lock(report);
        progress(now_done, total);
      }
    }
  };
  unsigned threads = 1;
  if (config.mode == Mode::offline) {
    threads = config.threads > 0 ? static_cast<unsigned>(config.threads) : std::max(1u, std::thread::hardware_concurrency());
    threads = std::min<unsigned>(threads, static_cast<unsigned>(jobs.size()));
  }
  std::vector<std::thread> pool;
  for (unsigned i = 1; i < threads; ++i) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);

  SweepResult result;
  result.config = config;
  result.trajectory = trajectory.name;
  result.trajectory_duration_s = trajectory.duration_s();
  // Order: delay, method (config order), run.
  for (std::size_t d = 0; d < config.delays_ms.size(); ++d)
    for (std::size_t m = 0; m < methods.size(); ++m)
      for (int r = 0; r < config.runs; ++r) result.runs.push_back(slots[d * static_cast<std::size_t>(config.runs) + static_cast<std::size_t>(r)][m]);
  return result;
}

std::vector<Crossover> crossovers(const SweepResult& result, bool include_auto) {
  std::vector<Crossover> out;
  const auto& delays = result.config.delays_ms;
  for (int axis = 0; axis < 3; ++axis) {
    const std::vector<std::string> best = result.best_by_delay(axis, include_auto);
    for (std::size_t d = 0; d + 1 < best.size(); ++d) {
      if (best[d] == best[d + 1]) continue;
      // Where (rmse_to − rmse_from) changes sign between the two grid points.
      const double a0 = result.stat(d, best[d], axis).mean, a1 = result.stat(d + 1, best[d], axis).mean;
      const double b0 = result.stat(d, best[d + 1], axis).mean, b1 = result.stat(d + 1, best[d + 1], axis).mean;
      const double g0 = b0 - a0, g1 = b1 - a1;  // g0 ≥ 0, g1 ≤ 0
      const double f = (g0 - g1) != 0.0 ? std::clamp(g0 / (g0 - g1), 0.0, 1.0) : 0.5;
      out.push_back({axis, best[d], best[d + 1], delays[d] + f * (delays[d + 1] - delays[d])});
    }
  }
  return out;
}

void write_sweep_csv(const std::filesystem::path& path, const SweepResult& result) {
  // Written by hand, not CsvWriter: the method column is text.
  std::ostringstream s;
  s.precision(17);
  s << "delay_ms,method,axis,run,rmse_mm,max_error_mm,overshoot_mm\n";
  constexpr const char* kAxes[] = {"x", "y", "z"};
  for (const RunResult& r : result.runs)
    for (int i = 0; i < 3; ++i) {
      const AxisMetrics& a = r.axes[static_cast<std::size_t>(i)];
      s << r.delay_ms << ',' << r.method << ',' << kAxes[i] << ',' << r.run << ',' << a.rmse_mm << ','
        << a.max_error_mm << ',' << a.overshoot_mm << '\n';
    }
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) throw IoError("cannot write " + path.string());
  f << s.str();
  f.close();
  if (!f) throw IoError("error writing " + path.string());
}

namespace {
constexpr const char* kAxisNames[] = {"x", "y", "z"};
}

nlohmann::json result_json(const SweepResult& result) {
  nlohmann::json j;
  j["delays_ms"] = result.config.delays_ms;
  nlohmann::json methods = nlohmann::json::object();
  for (const auto& m : result.config.methods) {
    nlohmann::json rm, rs;
    for (int i = 0; i < 3; ++i) {
      std::vector<double> mean, sd;
      for (std::size_t d = 0; d < result.config.delays_ms.size(); ++d) {
        const Stat s = result.stat(d, m, i);
        mean.push_back(s.mean);
        sd.push_back(s.std);
      }
      rm[kAxisNames[i]] = mean;
      rs[kAxisNames[i]] = sd;
    }
    methods[m] = {{"rmse_mm", rm}, {"rmse_std_mm", rs}};
  }
  j["methods"] = methods;
  nlohmann::json cross = {{"x", nlohmann::json::array()}, {"y", nlohmann::json::array()}, {"z", nlohmann::json::array()}};
  for (const Crossover& c : crossovers(result))
    cross[kAxisNames[c.axis]].push_back({{"from", c.from}, {"to", c.to}, {"delay_ms", c.delay_ms}});
  j["crossovers_ms"] = cross;
  if (result.config.mode == Mode::loopback) j["host_timing"] = host_timing_json(result);
  return j;
}

std::vector<std::array<double, 3>> auto_ratios(const SweepResult& result) {
  std::vector<std::array<double, 3>> out;
  const auto& ms = result.config.methods;
  if (std::find(ms.begin(), ms.end(), "auto") == ms.end()) return out;
  for (std::size_t d = 0; d < result.config.delays_ms.size(); ++d) {
    std::array<double, 3> r{};
    bool any = false;
    for (int i = 0; i < 3; ++i) {
      double best = INFINITY;
      for (const auto& m : ms)
        if (m != "auto") best = std::min(best, result.stat(d, m, i).mean);
      if (!std::isfinite(best)) continue;
      any = true;
      r[static_cast<std::size_t>(i)] = best > 0.0 ? result.stat(d, "auto", i).mean / best : 1.0;
    }
    if (!any) return {};
    out.push_back(r);
  }
  return out;
}

HostTiming host_timing(const SweepResult& result) {
  HostTiming t;
  const SweepConfig& c = result.config;
  for (const RunResult& r : result.runs) {
    if (r.method != c.methods.front()) continue;  // one sender and one receiving side per run
    t.sender_late_max_ms = std::max(t.sender_late_max_ms, r.sender_late_max_ms);
    t.receiver_late_max_ms = std::max(t.receiver_late_max_ms, r.receiver_late_max_ms);
    t.sender_bunched_max = std::max(t.sender_bunched_max, r.sender_bunched);
    t.runs_repeated += static_cast<std::uint64_t>(r.attempts - 1);
    ++t.runs;
  }
  return t;
}

nlohmann::json host_timing_json(const SweepResult& result) {
  const HostTiming t = host_timing(result);
  return {{"sender_late_max_ms", t.sender_late_max_ms},
          {"receiver_late_max_ms", t.receiver_late_max_ms},
          {"sender_bunched_max", t.sender_bunched_max},
          {"runs", t.runs},
          {"runs_repeated_for_a_stall", t.runs_repeated},
          {"max_late_ms", result.config.max_late_ms}};
}

nlohmann::json summary_json(const SweepResult& result) {
  nlohmann::json j = result_json(result);
  const SweepConfig& c = result.config;
  j["config"] = {{"trajectory", result.trajectory},
                 {"trajectory_duration_s", result.trajectory_duration_s},
                 {"mode", c.mode == Mode::offline ? "offline" : "loopback"},
                 {"runs", c.runs},
                 {"seed", c.seed},
                 {"jitter_ms", c.jitter_ms},
                 {"loss_percent", c.loss_percent},
                 {"netem_extra", c.netem_extra},
                 {"authenticated", c.authenticate},
                 {"netem_profiles", [&] {
                    std::vector<std::string> p;
                    for (double d : c.delays_ms) p.push_back(netem_profile(c, d));
                    return p;
                  }()},
                 {"sample_rate_hz", c.sample_rate_hz},
                 {"noise_mm", c.noise_mm},
                 {"margin_ms", c.margin_ms},
                 {"warmup_s", c.warmup_s},
                 {"turn_prominence_mm", c.turn_prominence_mm}};
  for (const auto& m : c.methods) {
    for (const auto& [field, key] : {std::pair{1, "max_error_mm"}, std::pair{2, "overshoot_mm"}}) {
      nlohmann::json f;
      for (int i = 0; i < 3; ++i) {
        std::vector<double> mean;
        for (std::size_t d = 0; d < c.delays_ms.size(); ++d) mean.push_back(result.stat(d, m, i, field).mean);
        f[kAxisNames[i]] = mean;
      }
      j["methods"][m][key] = f;
    }
  }
  nlohmann::json best;
  for (int i = 0; i < 3; ++i) best[kAxisNames[i]] = result.best_by_delay(i);
  j["best_fixed_method"] = best;
  const auto ratios = auto_ratios(result);
  if (!ratios.empty()) {
    nlohmann::json r;
    double worst = 0.0;
    for (int i = 0; i < 3; ++i) {
      std::vector<double> v;
      for (const auto& row : ratios) {
        v.push_back(row[static_cast<std::size_t>(i)]);
        worst = std::max(worst, row[static_cast<std::size_t>(i)]);
      }
      r[kAxisNames[i]] = v;
    }
    j["auto_vs_best_fixed"] = {{"ratio", r}, {"worst", worst}};
  }
  std::uint64_t sent = 0, played = 0, concealed = 0, late = 0, lost = 0, refused = 0;
  for (const RunResult& r : result.runs) {
    if (r.method != c.methods.front()) continue;  // one sender feeds every method's receiver
    sent += r.sent;
    played += r.played;
    concealed += r.concealed;
    late += r.late;
    lost += r.lost;
    refused += r.refused;
  }
  j["link"] = {{"samples_sent", sent}, {"played", played}, {"concealed", concealed},
               {"late", late},         {"lost", lost},     {"refused", refused}};
  return j;
}

}  // namespace telementor::sweep
