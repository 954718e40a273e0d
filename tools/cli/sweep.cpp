// telementor sweep: the delay-sweep RMSE experiment of §3.6.2 / Fig. 3.14d through the HRTC's
// own haptic path (sender estimator, wire codec, emulator, jitter buffer, predictors), offline
// in simulated time or in real time over UDP on 127.0.0.1. Thin: the experiment is
// telementor::sweep (tools/sweep/), this file parses options and writes the outputs.
#include <unistd.h>

#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "command.hpp"
#include "flags.hpp"
#include "files.hpp"
#include "telementor/core/duration.hpp"
#include "telementor/error.hpp"
#include "telementor/hrtc/config.hpp"
#include "telementor/sweep/experiment.hpp"
#include "telementor/sweep/plot.hpp"

namespace telementor::cli {

namespace {

namespace sw = telementor::sweep;

struct Options {
  std::string delays = "10ms:100ms:10ms";
  std::string jitter = "0ms";
  std::string loss = "0%";
  std::string netem;
  std::string methods = "none,first-order,kf4,adaptive,auto";
  std::string trajectory = "hand3d";
  int runs = 0;  // 0: 5 offline, 1 loopback
  std::uint64_t seed = 1;
  std::string mode = "offline";
  std::string out;
  bool json = false;
  std::string duration = "0s";  // 0s: 20 s offline (whole file for a CSV), 5 s loopback
  double noise_mm = 0.03;
  std::string margin = "1ms";
  int threads = 0;
  bool no_plot = false;
  bool log_rmse = false;
  bool no_auth = false;
  // The library's defaults, so --help cannot drift from what a SweepConfig does.
  std::string max_late = core::format_duration(
      std::chrono::duration_cast<core::Nanos>(std::chrono::duration<double, std::milli>(sw::SweepConfig{}.max_late_ms)));
  int attempts = sw::SweepConfig{}.attempts;
  std::string max_refused = (std::ostringstream{} << sw::SweepConfig{}.max_refused_percent << '%').str();
  std::vector<std::string> sets;
};

double number(std::string_view text, std::string_view option, std::string_view unit) {
  std::string_view t = text;
  while (!t.empty() && t.front() == ' ') t.remove_prefix(1);
  while (!t.empty() && t.back() == ' ') t.remove_suffix(1);
  if (!unit.empty() && t.size() >= unit.size() && t.substr(t.size() - unit.size()) == unit) t.remove_suffix(unit.size());
  double v = 0.0;
  const auto [ptr, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  if (t.empty() || ec != std::errc{} || ptr != t.data() + t.size() || !std::isfinite(v))
    throw telementor::UsageError(std::string(option) + ": '" + std::string(text) + "' is not a number" +
                     (unit.empty() ? "" : " (optionally followed by " + std::string(unit) + ")"));
  return v;
}

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string item;
  while (std::getline(in, item, sep)) out.push_back(item);
  return out;
}

// A duration flag by the one rule (core/duration.hpp: a unit is required), in ms.
double duration_ms(std::string_view text, std::string_view option, core::DurationRule rule = {}) {
  return static_cast<double>(duration_flag(option, text, rule).count()) / 1e6;  // exact for whole ms: 10ms is 10.0, not 10.000000000000002
}

// "10ms:100ms:10ms" (start:stop:step, stop included) or "10ms,20ms,50ms".
std::vector<double> parse_delays(const std::string& text) {
  std::vector<double> out;
  if (text.find(':') != std::string::npos) {
    const auto parts = split(text, ':');
    if (parts.size() != 3) throw telementor::UsageError("--delays: expected start:stop:step such as 10ms:100ms:10ms, got '" + text + "'");
    const double a = duration_ms(parts[0], "--delays start"), b = duration_ms(parts[1], "--delays stop"),
                 step = duration_ms(parts[2], "--delays step", {.allow_zero = false});
    if (b < a) throw telementor::UsageError("--delays: need stop >= start, got '" + text + "'");
    const int n = static_cast<int>(std::floor((b - a) / step + 1e-9));
    if (n > 1000) throw telementor::UsageError("--delays: more than 1000 grid points");
    for (int i = 0; i <= n; ++i) out.push_back(a + i * step);
  } else {
    for (const auto& p : split(text, ',')) out.push_back(duration_ms(p, "--delays"));
  }
  if (out.empty()) throw telementor::UsageError("--delays: no delay given");
  return out;
}

std::string axis_table(const sw::SweepResult& r) {
  std::ostringstream s;
  constexpr const char* axes[] = {"x", "y", "z"};
  s << std::fixed << std::setprecision(3);
  for (int i = 0; i < 3; ++i) {
    s << "RMSE " << axes[i] << " (mm, mean ± std over " << r.config.runs << " run" << (r.config.runs > 1 ? "s" : "")
      << ")\n" << std::setw(9) << "delay_ms";
    for (const auto& m : r.config.methods) s << std::setw(20) << m;
    s << std::setw(14) << "best\n";
    const auto best = r.best_by_delay(i);
    for (std::size_t d = 0; d < r.config.delays_ms.size(); ++d) {
      s << std::setw(9) << std::setprecision(0) << r.config.delays_ms[d] << std::setprecision(3);
      for (const auto& m : r.config.methods) {
        const sw::Stat st = r.stat(d, m, i);
        std::ostringstream cell;
        cell << std::fixed << std::setprecision(3) << st.mean << " ± " << st.std;
        s << std::setw(20) << cell.str();
      }
      s << "  " << best[d] << "\n";
    }
  }
  const auto cross = sw::crossovers(r);
  s << "crossovers (best fixed method changes):";
  if (cross.empty()) s << " none";
  s << "\n";
  for (const auto& c : cross)
    s << "  " << axes[c.axis] << ": " << c.from << " -> " << c.to << " at " << std::setprecision(1) << c.delay_ms
      << " ms\n";
  const auto ratios = sw::auto_ratios(r);
  if (!ratios.empty()) {
    double worst = 0.0;
    std::size_t wd = 0;
    int wa = 0;
    for (std::size_t d = 0; d < ratios.size(); ++d)
      for (int i = 0; i < 3; ++i)
        if (ratios[d][static_cast<std::size_t>(i)] > worst) {
          worst = ratios[d][static_cast<std::size_t>(i)];
          wd = d;
          wa = i;
        }
    s << std::setprecision(3) << "auto / best fixed RMSE: worst " << worst << " (" << axes[wa] << " at "
      << std::setprecision(0) << r.config.delays_ms[wd] << " ms)\n";
  }
  if (r.config.mode == sw::Mode::loopback) {
    // Whether the real-time figures can be trusted: how late the host ran the threads.
    const sw::HostTiming t = sw::host_timing(r);
    s << std::setprecision(2) << "host timing: sender at most " << t.sender_late_max_ms << " ms late ("
      << t.sender_bunched_max << " samples bunched at most), receiver at most " << t.receiver_late_max_ms
      << " ms late; " << t.runs_repeated << " of " << t.runs + t.runs_repeated << " runs repeated for a stall";
    if (r.config.max_late_ms > 0.0) s << " over " << r.config.max_late_ms << " ms";
    s << "\n";
  }
  return s.str();
}

// The receive-side predictor's settings by the site config's own keys and checks
// (`--set predictor.auto.settle_s=0.1`, as in configs/*.yaml), over the built-in defaults. Keys
// the sweep does not model are refused, not ignored: a figure must not claim a setting it ran
// without.
predictor::RemotePredictorConfig predictor_settings(const std::vector<std::string>& sets) {
  const std::vector<hrtc::ConfigOverride> overrides = hrtc::parse_overrides(sets);
  for (const hrtc::ConfigOverride& s : overrides) {
    const std::string what = "--set " + s.key + "=" + s.value + ": ";
    if (s.key.rfind("predictor.", 0) != 0)
      throw telementor::UsageError(what + "the sweep takes predictor.* keys only (it models the receive side)");
    if (s.key == "predictor.method") throw telementor::UsageError(what + "the sweep runs the --methods given");
    if (s.key.rfind("predictor.bandwidth", 0) == 0)
      throw telementor::UsageError(what + "the sweep has no band limit (it scores the raw prediction)");
  }
  return hrtc::parse_config("", "(sweep defaults)", {}, overrides).predictor.config;
}

int run(const Options& o) {
  sw::SweepConfig c;
  c.predictor = predictor_settings(o.sets);
  c.delays_ms = parse_delays(o.delays);
  c.jitter_ms = duration_ms(o.jitter, "--jitter");
  c.loss_percent = number(o.loss, "--loss", "%");
  c.netem_extra = o.netem;
  c.methods = split(o.methods, ',');
  if (o.mode == "offline") {
    c.mode = sw::Mode::offline;
  } else if (o.mode == "loopback") {
    c.mode = sw::Mode::loopback;
  } else {
    throw telementor::UsageError("--mode: expected offline or loopback, got '" + o.mode + "'");
  }
  c.runs = o.runs > 0 ? o.runs : (c.mode == sw::Mode::offline ? 5 : 1);
  c.seed = o.seed;
  c.noise_mm = o.noise_mm;
  c.margin_ms = duration_ms(o.margin, "--margin");
  c.threads = o.threads;
  c.authenticate = !o.no_auth;
  c.max_late_ms = duration_ms(o.max_late, "--max-late");
  c.attempts = o.attempts;
  c.max_refused_percent = number(o.max_refused, "--max-refused", "%");
  try {
    c.validate();
    for (double d : c.delays_ms) (void)sw::netem_profile(c, d);
  } catch (const telementor::InvalidArgument& e) {
    throw telementor::UsageError(e.what());
  }
  const double duration_s = duration_ms(o.duration, "--duration") / 1e3;
  const double duration = duration_s > 0.0 ? duration_s : (c.mode == sw::Mode::loopback ? 5.0 : 0.0);
  if (!o.out.empty()) {
    const std::filesystem::path dir(o.out);
    refuse_overwriting_inputs({o.trajectory}, {dir / "sweep.csv", dir / "summary.json", dir / "rmse.png"}, "--out");
  }
  sw::Trajectory traj;
  try {
    traj = sw::load_trajectory(o.trajectory, c.sample_rate_hz, duration);
  } catch (const telementor::InvalidArgument& e) {
    throw telementor::UsageError(std::string("--trajectory: ") + e.what());
  }
  if (c.mode == sw::Mode::loopback) {
    const double wall = static_cast<double>(c.delays_ms.size() * static_cast<std::size_t>(c.runs)) *
                        (traj.duration_s() + 0.15);
    std::cerr << "sweep: loopback runs in real time, about " << std::lround(wall) << " s\n";
  }

  const bool tty = isatty(STDERR_FILENO) != 0;
  std::size_t last_line = 0;
  const auto progress = [&](std::size_t done, std::size_t total) {
    if (tty) {
      const int width = 40;
      const int filled = static_cast<int>(width * done / total);
      std::cerr << "\rsweep [" << std::string(static_cast<std::size_t>(filled), '#')
                << std::string(static_cast<std::size_t>(width - filled), '.') << "] " << done << "/" << total
                << " runs" << std::flush;
      if (done == total) std::cerr << "\n";
    } else if (done == total || done >= last_line + std::max<std::size_t>(1, total / 10)) {
      last_line = done;
      std::cerr << "sweep: " << done << "/" << total << " runs\n";
    }
  };
  const sw::SweepResult result = sw::run_sweep(traj, c, progress);

  if (!o.out.empty()) {
    const std::filesystem::path dir(o.out);
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (ec) throw telementor::IoError("--out: cannot create " + dir.string(), ec);
    sw::write_sweep_csv(dir / "sweep.csv", result);
    {
      std::ofstream f(dir / "summary.json");
      f << sw::summary_json(result).dump(2) << "\n";
      if (!f) throw telementor::IoError("cannot write " + (dir / "summary.json").string());
    }
    std::string plot_note;
    if (o.no_plot) {
      plot_note = "plot skipped (--no-plot)";
    } else {
      plot_note = sw::plot_rmse(dir / "sweep.csv", dir / "rmse.png",
                                o.log_rmse ? std::vector<std::string>{"--log-rmse"} : std::vector<std::string>{});
    }
    std::cerr << "sweep: wrote " << (dir / "sweep.csv").string() << ", " << (dir / "summary.json").string() << "; "
              << plot_note << "\n";
  }
  if (o.json) {
    std::cout << sw::result_json(result).dump() << "\n";
  } else {
    std::cout << "trajectory " << result.trajectory << " (" << std::fixed << std::setprecision(1)
              << result.trajectory_duration_s << " s), " << (c.mode == sw::Mode::offline ? "offline" : "loopback")
              << ", netem '" << sw::netem_profile(c, c.delays_ms.front()) << "' ..., T_d^max = delay + jitter + "
              << c.margin_ms << " ms, " << (c.authenticate ? "authenticated" : "NOT authenticated (--no-auth)")
              << "\n"
              << axis_table(result);
  }
  return 0;
}

const bool registered = register_command(
    {"sweep", "Delay-sweep RMSE experiment of the receive-side predictors (Fig. 3.14d), offline or over loopback UDP",
     [](CLI::App& sub) -> Runner {
       auto o = std::make_shared<Options>();
       sub.add_option("--delays", o->delays, "one-way delays: start:stop:step or a,b,c, each with its unit")
           ->capture_default_str();
       sub.add_option("--jitter", o->jitter, "netem uniform jitter (half-width), e.g. 5ms")->capture_default_str();
       sub.add_option("--loss", o->loss, "netem random loss, e.g. 1%")->capture_default_str();
       sub.add_option("--netem", o->netem, "more tc-netem options appended to 'delay D J loss L', e.g. 'duplicate 1%'");
       sub.add_option("--methods", o->methods, "comma list of none,first-order,kf4,adaptive,auto")
           ->capture_default_str();
       sub.add_option("--trajectory", o->trajectory, "preset (hand3d, drawing, handwriting) or a t,x,y,z CSV")
           ->capture_default_str();
       sub.add_option("--runs", o->runs, "runs per point, seeds seed..seed+runs-1 (default 5 offline, 1 loopback)");
       sub.add_option("--seed", o->seed, "first seed (sensor noise and emulator)")->capture_default_str();
       sub.add_option("--mode", o->mode, "offline (simulated time) or loopback (UDP on 127.0.0.1, real time)")
           ->capture_default_str();
       sub.add_option("--out", o->out, "directory for sweep.csv, summary.json and rmse.png");
       sub.add_flag("--json", o->json, "print the RMSE curves and crossovers as JSON on stdout");
       sub.add_option("--set", o->sets,
                      "a receive-side predictor setting by its site-config key, e.g. predictor.auto.settle_s=0.1 "
                      "(repeatable)");
       sub.add_option("--duration", o->duration,
                      "trajectory length, e.g. 4s (0s: 20 s presets / whole CSV offline, 5 s loopback)")
           ->capture_default_str();
       sub.add_option("--noise-mm", o->noise_mm, "sensor noise, uniform +-mm per axis")->capture_default_str();
       sub.add_option("--margin", o->margin, "T_d^max = delay + jitter + margin, e.g. 1ms")->capture_default_str();
       sub.add_option("--threads", o->threads, "offline worker threads (0 = all cores)")->capture_default_str();
       sub.add_flag("--no-plot", o->no_plot, "do not run tools/plot_sweep.py");
       sub.add_flag("--log-rmse", o->log_rmse, "plot the RMSE on a log axis (when one method climbs far above the rest)");
       sub.add_option("--max-late", o->max_late,
                      "loopback: run again a run whose sender or receiver woke later than this (a host stall), "
                      "and fail when every attempt stalls; 0ms keeps every run")
           ->capture_default_str();
       sub.add_option("--attempts", o->attempts, "loopback: runs per point at most, to get one under --max-late")
           ->capture_default_str();
       sub.add_option("--max-refused", o->max_refused,
                      "fail when the receiving link refuses more than this share of the samples (the path or its "
                      "estimates outside its plausibility bounds), e.g. 1%")
           ->capture_default_str();
       sub.add_flag("--no-auth", o->no_auth,
                    "leave the datagram authentication out of the link stack (the hrtc authenticates by default)");
       sub.footer("Example:\n  telementor sweep --trajectory handwriting --delays 10ms:100ms:10ms --jitter 5ms --runs 5 --out /tmp/sweep --log-rmse");
       return [o] { return run(*o); };
     }});

}  // namespace

}  // namespace telementor::cli
