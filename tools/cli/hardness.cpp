// telementor hardness: the study of §4.5 in simulation (Table 4.4 and Fig. 4.10): simulated
// users tap the stick on the ball in Case I and Case II at each stiffness level for each
// method; the ratings A-E come from the rate-hardness of the wrench at the holding point.
// Writes trials.csv, taps.csv, summary.json, hardness.png and taps.png under --out.
#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "command.hpp"
#include "files.hpp"
#include "stick_on_ball_config.hpp"
#include "telementor/rendering/study.hpp"
#include "telementor/sweep/plot.hpp"

namespace telementor::cli {

namespace {

namespace r = telementor::rendering;

struct Options {
  std::string config;
  std::vector<std::string> sets;
  std::string methods;
  std::string out = "out/hardness";
  bool json = false;
  bool no_plot = false;
};

const char* const kRatings = "ABCDE";

nlohmann::json summary(const r::StudyConfig& c, const r::StudyResult& res, double seconds) {
  nlohmann::json j;
  for (std::size_t mi = 0; mi < c.methods.size(); ++mi) {
    const std::string name(r::to_string(c.methods[mi]));
    for (int i = 0; i < 5; ++i) j["ratings"][name][std::string(1, kRatings[i])] = res.counts[mi][static_cast<std::size_t>(i)];
    j["mean_rating"][name] = res.mean_score[mi];
  }
  const auto thesis = r::thesis_table_4_4();
  for (r::Method m : r::kMethods) {
    const std::string name(r::to_string(m));
    for (int i = 0; i < 5; ++i) j["thesis_ratings"][name][std::string(1, kRatings[i])] = thesis[static_cast<std::size_t>(m)][static_cast<std::size_t>(i)];
  }
  for (double k : c.stiffness_n_m) j["stiffness_n_mm"].push_back(k / 1e3);
  j["users"] = c.population.users;
  j["taps_per_case"] = c.population.taps_per_case;
  j["seed"] = c.seed;
  j["seconds"] = seconds;
  j["trials"] = nlohmann::json::array();
  for (const r::Trial& t : res.trials) {
    j["trials"].push_back({{"user", t.user},
                           {"stiffness_n_mm", t.stiffness_n_m / 1e3},
                           {"method", std::string(r::to_string(t.method))},
                           {"rating", std::string(1, r::letter(t.rating))},
                           {"z", t.z},
                           {"z_force", t.z_force},
                           {"z_torque", t.z_torque},
                           {"holding_mm", t.holding_m * 1e3},
                           {"force_hardness_n_m", t.force_hardness_n_m},
                           {"torque_hardness_n_m", t.torque_hardness_n_m},
                           {"incoming_m_s", t.incoming_m_s},
                           {"k_clamps", t.k_clamps}});
  }
  return j;
}

std::string table(const r::StudyConfig& c, const r::StudyResult& res) {
  std::ostringstream s;
  const auto thesis = r::thesis_table_4_4();
  char b[256];
  s << "Ratings (Table 4.4 layout; simulated, thesis in brackets), " << c.population.users << " users x "
    << c.stiffness_n_m.size() << " levels per column\n";
  s << "Rating";
  for (r::Method m : c.methods) {
    std::snprintf(b, sizeof b, " %20s", std::string(r::to_string(m)).c_str());
    s << b;
  }
  s << "\n";
  for (int i = 0; i < 5; ++i) {
    s << "  " << kRatings[i] << "   ";
    for (std::size_t mi = 0; mi < c.methods.size(); ++mi) {
      std::snprintf(b, sizeof b, " %13d (%3d)", res.counts[mi][static_cast<std::size_t>(i)],
                    thesis[static_cast<std::size_t>(c.methods[mi])][static_cast<std::size_t>(i)]);
      s << b;
    }
    s << "\n";
  }
  s << "\nMean rating (Fig. 4.10; A = E = 1, B = D = 2, C = 3)\nN/mm  ";
  for (r::Method m : c.methods) {
    std::snprintf(b, sizeof b, " %20s", std::string(r::to_string(m)).c_str());
    s << b;
  }
  s << "\n";
  for (std::size_t li = 0; li < c.stiffness_n_m.size(); ++li) {
    std::snprintf(b, sizeof b, "%4.2f  ", c.stiffness_n_m[li] / 1e3);
    s << b;
    for (std::size_t mi = 0; mi < c.methods.size(); ++mi) {
      std::snprintf(b, sizeof b, " %20.2f", res.mean_score[mi][li]);
      s << b;
    }
    s << "\n";
  }
  // The cues behind the ratings, per method: Case II against Case I in JNDs.
  s << "\nMean Case II vs Case I, in JNDs (< 0: Case II softer): force cue, torque cue\n";
  for (std::size_t mi = 0; mi < c.methods.size(); ++mi) {
    double zf = 0, zt = 0;
    int n = 0;
    std::uint64_t clamps = 0;
    for (const r::Trial& t : res.trials)
      if (t.method == c.methods[mi]) {
        zf += t.z_force;
        zt += t.z_torque;
        clamps += t.k_clamps;
        ++n;
      }
    std::snprintf(b, sizeof b, "  %-20s %8.2f %8.2f   (k_max bound hit on %llu contact ticks)\n",
                  std::string(r::to_string(c.methods[mi])).c_str(), zf / n, zt / n, static_cast<unsigned long long>(clamps));
    s << b;
  }
  return s.str();
}

void write_text(const std::filesystem::path& path, const std::string& text) {
  std::ofstream f(path);
  f << text;
  f.close();
  if (!f) throw IoError("cannot write " + path.string(), std::make_error_code(std::errc::io_error));
}

int run(Options o, CLI::App& sub) {
  if (!o.config.empty()) {
    const std::filesystem::path dir = o.out;
    refuse_overwriting_inputs({o.config},
                              {dir / "trials.csv", dir / "taps.csv", dir / "summary.json", dir / "hardness.png",
                               dir / "taps.png"},
                              "--out");
  }
  std::vector<hrtc::ConfigOverride> sets = hrtc::parse_overrides(o.sets);
  StickOnBallConfig cfg = load_stick_on_ball(o.config, sets);
  r::StudyConfig& c = cfg.study;
  if (sub.count("--methods") > 0) {
    c.methods.clear();
    std::stringstream list(o.methods);
    std::string name;
    while (std::getline(list, name, ',')) {
      const auto m = r::parse_method(name);
      if (!m) throw UsageError("--methods: unknown method '" + name + "' (expected " + r::method_list() + ")");
      c.methods.push_back(*m);
    }
    if (c.methods.empty()) throw UsageError("--methods: empty list");
  }
  const auto t0 = std::chrono::steady_clock::now();
  const r::StudyResult res = r::run_study(c);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const nlohmann::json j = summary(c, res, seconds);

  // One Case I and one Case II tap per method, for the figure of the felt wrench.
  std::ostringstream taps;
  taps << "method,case,t_s,force_n,torque_nm,contact_force_n\n";
  const double level = c.stiffness_n_m[c.stiffness_n_m.size() / 2];
  for (r::Method m : c.methods)
    for (r::TapCase tc : {r::TapCase::one, r::TapCase::two}) {
      r::TapSpec s;
      s.tap_case = tc;
      s.holding_m = 0.5 * (c.population.holding_lo_m + c.population.holding_hi_m);
      s.collision_m = tc == r::TapCase::one ? s.holding_m + 0.5 * (c.population.case1_offset_lo_m + c.population.case1_offset_hi_m)
                                            : 0.5 * s.holding_m;
      s.velocity_m_s = std::sqrt(c.population.velocity_lo_m_s * c.population.velocity_hi_m_s);
      s.acceleration_m_s2 = std::sqrt(c.population.acceleration_lo_m_s2 * c.population.acceleration_hi_m_s2);
      r::TapTrace trace;
      (void)r::simulate_tap(c, m, level, s, &trace, 0.05);
      for (std::size_t i = 0; i < trace.t_s.size(); ++i) {
        char b[200];
        std::snprintf(b, sizeof b, "%s,%d,%.6g,%.9g,%.9g,%.9g\n", std::string(r::to_string(m)).c_str(), tc == r::TapCase::one ? 1 : 2,
                      trace.t_s[i], trace.force_n[i], trace.torque_nm[i], trace.contact_force_n[i]);
        taps << b;
      }
    }
  std::ostringstream trials;
  trials << "user,stiffness_n_mm,method,rating,z,z_force,z_torque,holding_mm,force_hardness_I_n_m,force_hardness_II_n_m,"
            "torque_hardness_I_n_m,torque_hardness_II_n_m,incoming_I_m_s,incoming_II_m_s,k_clamps\n";
  for (const r::Trial& t : res.trials) {
    char b[400];
    std::snprintf(b, sizeof b, "%d,%.3g,%s,%c,%.6g,%.6g,%.6g,%.4g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%llu\n", t.user, t.stiffness_n_m / 1e3,
                  std::string(r::to_string(t.method)).c_str(), r::letter(t.rating), t.z, t.z_force, t.z_torque, t.holding_m * 1e3,
                  t.force_hardness_n_m[0], t.force_hardness_n_m[1], t.torque_hardness_n_m[0], t.torque_hardness_n_m[1],
                  t.incoming_m_s[0], t.incoming_m_s[1], static_cast<unsigned long long>(t.k_clamps));
    trials << b;
  }
  const std::filesystem::path dir = o.out;
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw IoError("--out: cannot create " + dir.string(), ec);
  write_text(dir / "trials.csv", trials.str());
  write_text(dir / "taps.csv", taps.str());
  write_text(dir / "summary.json", j.dump(2) + "\n");
  std::string plot_note = "plots skipped (--no-plot)";
  if (!o.no_plot)
    plot_note = sweep::run_plot(sweep::find_plot_script("plot_hardness.py", "TELEMENTOR_PLOT_HARDNESS"),
                                {(dir / "summary.json").string(), (dir / "taps.csv").string(), dir.string()},
                                (dir / "hardness.png").string() + " and " + (dir / "taps.png").string());
  if (o.json) {
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  std::cout << table(c, res);
  std::printf("\n%zu trials in %.1f s; wrote %s/{trials.csv,taps.csv,summary.json}; %s\n", res.trials.size(), seconds, dir.c_str(),
              plot_note.c_str());
  return 0;
}

const bool registered = register_command(
    {"hardness", "the uniform-hardness study of Chapter 4 in simulation (Table 4.4, Fig. 4.10)", [](CLI::App& sub) -> Runner {
       auto o = std::make_shared<Options>();
       sub.add_option("--config", o->config, "configs/stick_on_ball.yaml (default: the built-in thesis values)");
       sub.add_option("--set", o->sets, "override a key: --set users.count=20 (repeatable)");
       sub.add_option("--methods", o->methods, "comma-separated subset of " + r::method_list());
       sub.add_option("--out", o->out, "directory for trials.csv, taps.csv, summary.json and the plots");
       sub.add_flag("--json", o->json, "print summary.json to stdout instead of the tables");
       sub.add_flag("--no-plot", o->no_plot, "do not run tools/plot_hardness.py");
       return [o, &sub] { return run(*o, sub); };
     }});

}  // namespace

}  // namespace telementor::cli
