// telementor estimate-bench: re-runs the §3.6.1 comparison (Table 3.4) and prints each
// method's velocity and acceleration error statistics beside the thesis' figures.
#include <cstdio>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <numeric>
#include <string>
#include <vector>

#include "command.hpp"
#include "telementor/predictor/estimation.hpp"

namespace telementor::cli {

namespace {

namespace tp = telementor::predictor;

struct Options {
  bool json = false;
  std::size_t seeds = 10;
};

nlohmann::json stats_json(const tp::ErrorStats& s) {
  return {{"mean", s.mean}, {"std", s.std}, {"rmse", s.rmse}, {"samples", s.samples}};
}

// FOAW's own test signal (radarsat1/FOAW): each method's score, mean over the seeds, beside
// the published FOAW (end-fit, n = 16) figures quoted in issue 13.
struct FoawRow {
  std::string name;
  std::vector<double> score;  // per case
};
struct FoawCase {
  double rate_hz;
  bool exact;
  double foaw_reference;
};
constexpr FoawCase kFoawCases[] = {{500.0, true, 1.04}, {1000.0, true, 0.77}, {2000.0, true, 0.90}, {1000.0, false, 0.097}};

std::vector<FoawRow> run_foaw(std::size_t seeds) {
  std::vector<tp::EstimatorOptions> methods;
  for (auto m : {tp::EstimatorMethod::imm, tp::EstimatorMethod::kf4_adaptive, tp::EstimatorMethod::diff}) {
    tp::EstimatorOptions o;
    o.method = m;
    methods.push_back(o);
  }
  for (auto fit : {tp::WindowFit::end_fit, tp::WindowFit::best_fit}) {
    tp::EstimatorOptions o;
    o.method = tp::EstimatorMethod::ls_adaptive;
    o.window = 16;
    o.fit = fit;
    methods.push_back(o);
  }
  std::vector<FoawRow> rows;
  for (auto o : methods) {
    FoawRow row;
    row.name = std::string(tp::to_string(o.method));
    if (o.method == tp::EstimatorMethod::ls_adaptive) row.name += o.fit == tp::WindowFit::end_fit ? " end n=16" : " best n=16";
    for (const auto& c : kFoawCases) {
      double sum = 0.0;
      for (std::size_t seed = 1; seed <= seeds; ++seed) {
        const tp::FoawSignal signal = tp::foaw_signal(c.rate_hz, c.exact, seed);
        o.noise_mm = signal.noise_mm;
        sum += tp::foaw_score(signal, tp::estimate_track(signal.samples, o));
      }
      row.score.push_back(sum / static_cast<double>(seeds));
    }
    rows.push_back(row);
  }
  return rows;
}

int run(const Options& o) {
  if (o.seeds == 0 || o.seeds > 1000) throw telementor::UsageError("--seeds must be between 1 and 1000");
  tp::EstimateBenchConfig cfg;
  cfg.seeds.resize(o.seeds);
  std::iota(cfg.seeds.begin(), cfg.seeds.end(), std::uint64_t{1});
  const tp::EstimateBenchResult r = tp::run_estimate_bench(cfg);

  if (o.json) {
    nlohmann::json methods = nlohmann::json::array();
    for (const auto& m : r.methods) {
      nlohmann::json j = {{"name", m.name}, {"velocity", stats_json(m.velocity)}, {"acceleration", stats_json(m.acceleration)}};
      if (m.thesis)
        j["thesis"] = {{"velocity", {{"mean", m.thesis->velocity_mean}, {"std", m.thesis->velocity_std}}},
                       {"acceleration", {{"mean", m.thesis->acceleration_mean}, {"std", m.thesis->acceleration_std}}}};
      methods.push_back(j);
    }
    nlohmann::json foaw = nlohmann::json::array();
    for (const auto& row : run_foaw(o.seeds)) {
      nlohmann::json cases = nlohmann::json::array();
      for (std::size_t i = 0; i < row.score.size(); ++i)
        cases.push_back({{"rate_hz", kFoawCases[i].rate_hz},
                         {"exact", kFoawCases[i].exact},
                         {"score_m_s", row.score[i]},
                         {"foaw_reference_m_s", kFoawCases[i].foaw_reference}});
      foaw.push_back({{"name", row.name}, {"cases", cases}});
    }
    nlohmann::json out = {{"methods", methods},
                          {"foaw_signal", foaw},
                          {"rate_hz", cfg.rate_hz},
                          {"noise_mm", cfg.noise_mm},
                          {"seeds", cfg.seeds.size()},
                          {"warmup_s", cfg.warmup_s},
                          {"samples_per_run", r.samples_per_run},
                          {"peak_speed_mm_s", r.peak_speed_mm_s},
                          {"peak_acceleration_mm_s2", r.peak_acceleration_mm_s2}};
    std::cout << out.dump(2) << "\n";
    return 0;
  }
  std::printf("§3.6.1: 2-D minimum-jerk path through 2 via points, %.0f Hz, %.1f s, uniform noise +-%.2f mm,\n",
              cfg.rate_hz, cfg.via.back().t_s - cfg.via.front().t_s, cfg.noise_mm);
  std::printf("%zu seeds; peak speed %.0f mm/s, peak |a| %.0f mm/s^2. Errors = estimate - truth on x and y,\n",
              cfg.seeds.size(), r.peak_speed_mm_s, r.peak_acceleration_mm_s2);
  std::printf("every sample except the first %.0f ms of each run (warm-up).\n\n", cfg.warmup_s * 1e3);
  std::printf("%-18s | %-26s | %-15s | %-29s | %-17s\n", "method", "velocity mm/s: mean std rmse", "thesis mean std",
              "accel mm/s^2: mean std rmse", "thesis mean std");
  for (const auto& m : r.methods) {
    char thesis_v[32] = "-";
    char thesis_a[32] = "-";
    if (m.thesis) {
      std::snprintf(thesis_v, sizeof thesis_v, "%.3f %.3f", m.thesis->velocity_mean, m.thesis->velocity_std);
      std::snprintf(thesis_a, sizeof thesis_a, "%.3f %.1f", m.thesis->acceleration_mean, m.thesis->acceleration_std);
    }
    std::printf("%-18s | %8.3f %8.3f %8.3f | %-15s | %9.3f %9.1f %9.1f | %-17s\n", m.name.c_str(), m.velocity.mean,
                m.velocity.std, m.velocity.rmse, thesis_v, m.acceleration.mean, m.acceleration.std, m.acceleration.rmse,
                thesis_a);
  }
  std::printf("\nFOAW's test signal (radarsat1/FOAW): v = (0.5 + sin 50t 2^-t) + (0.2 + 0.2 sin 500t 2^-t) m/s, 1 s,\n");
  std::printf("x1000 into mm, uniform noise [0, 0.01) mm; score sqrt(sum err^2) over the last 80%%, m/s, mean of %zu seeds.\n",
              cfg.seeds.size());
  std::printf("%-21s |", "method");
  for (const auto& c : kFoawCases) std::printf(" %4.0f Hz %-5s |", c.rate_hz, c.exact ? "exact" : "rect");
  std::printf("\n");
  for (const auto& row : run_foaw(cfg.seeds.size())) {
    std::printf("%-21s |", row.name.c_str());
    for (double v : row.score) std::printf(" %13.3f |", v);
    std::printf("\n");
  }
  std::printf("%-21s |", "FOAW (theirs)");
  for (const auto& c : kFoawCases) std::printf(" %13.3f |", c.foaw_reference);
  std::printf("\n");
  return 0;
}

const bool registered = register_command(
    {"estimate-bench", "Re-run the thesis' §3.6.1 estimator comparison (Table 3.4)", [](CLI::App& sub) -> Runner {
       auto o = std::make_shared<Options>();
       sub.add_flag("--json", o->json, "print {\"methods\":[{\"name\",\"velocity\",\"acceleration\"},...]} as JSON");
       sub.add_option("--seeds", o->seeds, "noise seeds (runs) to pool")->capture_default_str();
       sub.footer("Example:\n  telementor estimate-bench --seeds 20");
       return [o] { return run(*o); };
     }});

}  // namespace

}  // namespace telementor::cli
