// telementor estimate-family: the default estimator (and any others named) against the
// hindsight-best fixed-σ_j 4-state KF on every member of a generated family of motions it was
// never tuned on, and the distribution of the ratios (median, worst and which member).
#include <algorithm>
#include <cstdio>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "command.hpp"
#include "telementor/error.hpp"
#include "telementor/predictor/estimation.hpp"

namespace telementor::cli {

namespace {

namespace tp = telementor::predictor;

struct Options {
  std::size_t members = 48;
  std::uint64_t seed = 2026;
  std::vector<std::string> methods;
  std::optional<double> vibration_split_hz;
  bool json = false;
  bool quiet = false;
};

// Bounds of issue 13's "done": velocity ≤ 1.1×, acceleration ≤ 1.25× the oracle's RMSE.
constexpr double kVelocityBound = 1.10;
constexpr double kAccelerationBound = 1.25;

struct Summary {
  double median = 0.0;
  double worst = 0.0;
  std::string worst_member;
  std::size_t over = 0;
};

Summary summarize(const tp::EstimateFamilyResult& r, std::size_t method, bool velocity, double bound) {
  std::vector<double> v;
  Summary s;
  for (const auto& m : r.members) {
    const double x = velocity ? m.velocity_ratio[method] : m.acceleration_ratio[method];
    v.push_back(x);
    if (x > s.worst) {
      s.worst = x;
      s.worst_member = m.name;
    }
    if (x > bound) ++s.over;
  }
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  s.median = n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
  return s;
}

int run(const Options& o) {
  tp::EstimateFamilyConfig cfg;
  cfg.members = o.members;
  cfg.seed = o.seed;
  for (const auto& name : o.methods) {
    const auto m = tp::parse_estimator_method(name);
    if (!m) throw telementor::UsageError("--method: unknown method '" + name + "'");
    tp::EstimatorOptions opt;
    opt.method = *m;
    cfg.methods.push_back(opt);
  }
  if (o.vibration_split_hz) {
    if (cfg.methods.empty()) cfg.methods = tp::default_family_methods();
    for (auto& m : cfg.methods)
      if (m.method == tp::EstimatorMethod::imm) m.vibration_split_hz = o.vibration_split_hz;
  }
  tp::EstimateFamilyResult r;
  try {
    r = tp::run_estimate_family(cfg);
  } catch (const telementor::InvalidArgument& e) {
    throw telementor::UsageError(e.what());
  }
  if (o.json) {
    nlohmann::json members = nlohmann::json::array();
    for (const auto& m : r.members) {
      members.push_back({{"name", m.name},
                         {"rate_hz", m.rate_hz},
                         {"noise_mm", m.noise_mm},
                         {"peak_speed_mm_s", m.peak_speed_mm_s},
                         {"duration_s", m.duration_s},
                         {"vibration_hz", m.vibration_hz},
                         {"oracle_velocity_rmse", m.oracle_velocity_rmse},
                         {"oracle_velocity_sigma", m.oracle_velocity_sigma},
                         {"oracle_acceleration_rmse", m.oracle_acceleration_rmse},
                         {"oracle_acceleration_sigma", m.oracle_acceleration_sigma},
                         {"velocity_ratio", m.velocity_ratio},
                         {"acceleration_ratio", m.acceleration_ratio}});
    }
    std::cout << nlohmann::json{{"methods", r.methods}, {"seed", cfg.seed}, {"members", members}}.dump(2) << "\n";
    return 0;
  }
  std::printf("estimate-family: %zu members (seed %llu): 3-D minimum-jerk paths, 100 Hz-1 kHz, +-0.01-0.1 mm,\n",
              r.members.size(), static_cast<unsigned long long>(cfg.seed));
  std::printf("peak 50-2500 mm/s, odd members with decaying 20-80 Hz vibration. Ratio = RMSE / RMSE of the\n");
  std::printf("hindsight-best fixed-sigma_j kf4 (grid 10^%.2f..10^%.2f mm/s^3, best per quantity), all axes,\n",
              cfg.oracle_log10_sigma_lo, cfg.oracle_log10_sigma_hi);
  std::printf("samples after the first %.0f ms.\n\n", cfg.warmup_s * 1e3);
  if (!o.quiet) {
    std::printf("%-4s %7s %6s %7s %5s %5s | %9s %8s | %9s %8s |", "name", "rate", "noise", "peak", "dur", "vib",
                "oracle v", "sigma_v", "oracle a", "sigma_a");
    for (const auto& name : r.methods) std::printf(" %-12s v/a |", name.c_str());
    std::printf("\n");
    for (const auto& m : r.members) {
      std::printf("%-4s %7.1f %6.3f %7.0f %5.2f %5.1f | %9.3f %8.2g | %9.1f %8.2g |", m.name.c_str(), m.rate_hz,
                  m.noise_mm, m.peak_speed_mm_s, m.duration_s, m.vibration_hz, m.oracle_velocity_rmse,
                  m.oracle_velocity_sigma, m.oracle_acceleration_rmse, m.oracle_acceleration_sigma);
      for (std::size_t i = 0; i < r.methods.size(); ++i)
        std::printf("   %6.3f %6.3f |", m.velocity_ratio[i], m.acceleration_ratio[i]);
      std::printf("\n");
    }
    std::printf("\n");
  }
  for (std::size_t i = 0; i < r.methods.size(); ++i) {
    const Summary v = summarize(r, i, true, kVelocityBound);
    const Summary a = summarize(r, i, false, kAccelerationBound);
    std::printf("%-14s velocity ratio: median %.3f, worst %.3f (%s), %zu over %.2f | acceleration ratio: median "
                "%.3f, worst %.3f (%s), %zu over %.2f\n",
                r.methods[i].c_str(), v.median, v.worst, v.worst_member.c_str(), v.over, kVelocityBound, a.median,
                a.worst, a.worst_member.c_str(), a.over, kAccelerationBound);
  }
  return 0;
}

const bool registered = register_command(
    {"estimate-family", "Score estimators against the hindsight-best fixed-sigma KF on a generated family of motions",
     [](CLI::App& sub) -> Runner {
       auto o = std::make_shared<Options>();
       sub.add_option("--members", o->members, "family size (odd members vibrate)")->capture_default_str();
       sub.add_option("--seed", o->seed, "family seed")->capture_default_str();
       sub.add_option("--method", o->methods, "methods to score (repeatable; default imm and kf4-adaptive)");
       sub.add_option("--vibration-split-hz", o->vibration_split_hz,
                      "imm: the shadow model for vibration splits at this, Hz (default 15; 0 = no shadow; predictor/imm.hpp)");
       sub.add_flag("--json", o->json, "print the members and ratios as JSON");
       sub.add_flag("--quiet", o->quiet, "print the distribution only");
       return [o] { return run(*o); };
     }});

}  // namespace

}  // namespace telementor::cli
