// telementor passivity-grid: the simulated pair (run_simulated_pair: the hrtc's own Site,
// link stack, codec, jitter buffer, predictors and emulator, in simulated time) over
// delays × jitter × loss × predictors, with time-domain passivity on and/or off, and one
// row per run: tracking RMSE, clamped ticks, a detected oscillation, the observer's minimum.
//
//   telementor passivity-grid                        # the issue's grid, TDPA on, 20 s each
//   telementor passivity-grid --passivity both --delays 150ms --predictors adaptive
//   telementor passivity-grid --set controller.damping_cap_n_s_mm=0.05 --json
//
// A run passes when the link was up on >= 90 % of the scored ticks (a loop that never closed
// proves nothing), no tick was clamped at either site, no sustained oscillation was detected
// and neither observer went below --observer-bound. Exit 0 when every TDPA row
// passes, 1 otherwise (rows with passivity off are for comparison and never fail the grid).

#include <nlohmann/json.hpp>

#include <cstdio>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "command.hpp"
#include "flags.hpp"
#include "telementor/core/duration.hpp"
#include "telementor/hrtc/config.hpp"
#include "telementor/hrtc/simulated_pair.hpp"

namespace telementor::cli {
namespace {

struct Options {
  std::vector<std::string> delays{"0ms", "50ms", "100ms", "150ms", "250ms", "500ms"};
  std::vector<std::string> jitters{"0ms", "20ms"};
  std::vector<std::string> losses{"0%", "5%"};
  std::vector<std::string> predictors{"none", "first-order", "kf4", "adaptive", "auto"};
  std::string passivity = "tdpa";  // tdpa | off | both
  std::string duration = "20s", skip = "2s";
  std::vector<std::string> sets;
  std::string configs;
  double observer_bound_mj = -1.0;
  bool json = false;
};

double seconds_of(const std::string& text, const char* flag) { return core::to_seconds(duration_flag(flag, text)); }

double percent_of(const std::string& text) {
  std::size_t used = 0;
  double v = -1.0;
  try {
    v = std::stod(text, &used);
  } catch (...) {
  }
  if (!(v >= 0.0 && v <= 100.0) || !(text.substr(used).empty() || text.substr(used) == "%"))
    throw UsageError("--losses: expected percentages in [0, 100] like 5%, got '" + text + "'");
  return v;
}

struct Row {
  double delay_ms, jitter_ms, loss_pct;
  std::string predictor, mode;
  hrtc::SimulatedPairResult r;
  [[nodiscard]] bool ok(double bound) const {
    for (const hrtc::SimulatedSiteResult* s : {&r.mentor, &r.trainee})
      if (s->up_fraction < 0.9 || s->clamped > 0 || s->report.oscillation.detected || s->report.energy.observer_min_mj < bound) return false;
    return true;
  }
};

std::string netem_of(double delay_ms, double jitter_ms, double loss_pct) {
  std::string n;
  if (delay_ms > 0.0 || jitter_ms > 0.0) {
    n = "delay " + fixed(delay_ms, 3) + "ms";
    if (jitter_ms > 0.0) n.append(" ").append(fixed(jitter_ms, 3)).append("ms");
  }
  if (loss_pct > 0.0) n.append(n.empty() ? "" : " ").append("loss random ").append(fixed(loss_pct, 3)).append("%");
  return n;
}

std::string oscillation_cell(const hrtc::SimulatedSiteResult& s) {
  const hrtc::OscillationSummary& o = s.report.oscillation;
  return (o.detected ? "YES " : "") + fixed(o.band_rms_n, 2) + "@" + fixed(o.dominant_hz, 1);
}

int run(const Options& o) {
  if (o.passivity != "tdpa" && o.passivity != "off" && o.passivity != "both")
    throw UsageError("--passivity: expected tdpa, off or both, got '" + o.passivity + "'");
  hrtc::SimulatedPairOptions po;
  po.duration_s = seconds_of(o.duration, "--duration");
  po.skip_s = seconds_of(o.skip, "--skip");
  const std::filesystem::path dir = find_configs(o.configs);
  const std::vector<hrtc::ConfigOverride> base = hrtc::parse_overrides(o.sets);
  std::vector<std::string> modes;
  if (o.passivity != "off") modes.push_back("tdpa");
  if (o.passivity != "tdpa") modes.push_back("off");

  std::vector<Row> rows;
  bool all_ok = true;
  if (!o.json) {
    std::cout << "simulated pair, " << o.duration << " each (" << o.skip << " skipped), configs " << dir.string()
              << "\n| delay ms | jitter ms | loss % | predictor | passivity | RMSE x / y / z (mm) | clamped m / t | "
                 "oscillation m / t (band RMS N @ Hz) | observer min m / t (mJ) | dissipated m / t (mJ) | ok |\n"
                 "|---|---|---|---|---|---|---|---|---|---|---|\n"
              << std::flush;
  }
  for (const std::string& d : o.delays)
    for (const std::string& j : o.jitters)
      for (const std::string& l : o.losses)
        for (const std::string& p : o.predictors)
          for (const std::string& m : modes) {
            Row row{seconds_of(d, "--delays") * 1e3, seconds_of(j, "--jitters") * 1e3, percent_of(l), p, m, {}};
            std::vector<hrtc::ConfigOverride> ov = base;
            ov.push_back({"emulator.netem", "\"" + netem_of(row.delay_ms, row.jitter_ms, row.loss_pct) + "\""});
            ov.push_back({"predictor.method", p});
            ov.push_back({"controller.passivity", m});
            const hrtc::HrtcConfig mc = hrtc::load_config(dir / "mentor.yaml", ov);
            const hrtc::HrtcConfig tc = hrtc::load_config(dir / "trainee.yaml", ov);
            row.r = hrtc::run_simulated_pair(mc, tc, po);
            const bool ok = row.ok(o.observer_bound_mj);
            if (m == "tdpa") all_ok = all_ok && ok;
            if (!o.json) {
              const auto& e = row.r.tracking_rmse_mm;
              std::cout << "| " << fixed(row.delay_ms, 0) << " | " << fixed(row.jitter_ms, 0) << " | " << fixed(row.loss_pct, 0)
                        << " | " << p << " | " << m << " | " << fixed(e.x(), 2) << " / " << fixed(e.y(), 2) << " / " << fixed(e.z(), 2)
                        << " | " << row.r.mentor.clamped << " / " << row.r.trainee.clamped << " | "
                        << oscillation_cell(row.r.mentor) << " / " << oscillation_cell(row.r.trainee) << " | "
                        << fixed(row.r.mentor.report.energy.observer_min_mj, 3) << " / "
                        << fixed(row.r.trainee.report.energy.observer_min_mj, 3) << " | "
                        << fixed(row.r.mentor.report.energy.dissipated_mj.sum(), 1) << " / "
                        << fixed(row.r.trainee.report.energy.dissipated_mj.sum(), 1) << " | " << (ok ? "yes" : "NO")
                        << " |\n"
                        << std::flush;
            }
            rows.push_back(std::move(row));
          }
  if (o.json) {
    nlohmann::json out = nlohmann::json::array();
    for (const Row& row : rows) {
      const auto site = [](const hrtc::SimulatedSiteResult& s) {
        return nlohmann::json{{"clamped", s.clamped},
                              {"max_force_n", s.max_force_n},
                              {"up_fraction", s.up_fraction},
                              {"stats", nlohmann::json::parse(hrtc::to_json(s.report))}};
      };
      const auto& e = row.r.tracking_rmse_mm;
      out.push_back({{"delay_ms", row.delay_ms},
                     {"jitter_ms", row.jitter_ms},
                     {"loss_pct", row.loss_pct},
                     {"predictor", row.predictor},
                     {"passivity", row.mode},
                     {"tracking_rmse_mm", {e.x(), e.y(), e.z()}},
                     {"ok", row.ok(o.observer_bound_mj)},
                     {"mentor", site(row.r.mentor)},
                     {"trainee", site(row.r.trainee)}});
    }
    std::cout << out.dump() << std::endl;
  } else {
    std::cout << (all_ok ? "every TDPA run: no clamped tick, no sustained oscillation, observer >= "
                         : "FAILED: a TDPA run clamped, oscillated or took its observer below ")
              << fixed(o.observer_bound_mj, 3) << " mJ\n";
  }
  return all_ok ? 0 : 1;
}

const bool registered = register_command(
    {"passivity-grid", "the simulated pair over delays x jitter x loss x predictors, TDPA on/off: clamps, oscillation, energy",
     [](CLI::App& sub) -> Runner {
       auto o = std::make_shared<Options>();
       sub.add_option("--delays", o->delays, "one-way delays added on each site's egress")->delimiter(',');
       sub.add_option("--jitters", o->jitters, "delay jitters (normal)")->delimiter(',');
       sub.add_option("--losses", o->losses, "random loss per direction, e.g. 0%,5%")->delimiter(',');
       sub.add_option("--predictors", o->predictors, "none, first-order, kf4, adaptive, auto")->delimiter(',');
       sub.add_option("--passivity", o->passivity, "tdpa | off | both");
       sub.add_option("--duration", o->duration, "simulated session length per run");
       sub.add_option("--skip", o->skip, "initial time left out of the RMSE");
       sub.add_option("--set", o->sets, "extra key=value for both sites' configs (repeatable)");
       sub.add_option("--configs", o->configs, "directory with mentor.yaml and trainee.yaml");
       sub.add_option("--observer-bound", o->observer_bound_mj, "lowest observer energy a run may reach, mJ");
       sub.add_flag("--json", o->json, "one JSON array of runs instead of the table");
       return [o] { return run(*o); };
     }});

}  // namespace
}  // namespace telementor::cli
