// telementor identify: the Freedom6S' joint parameters by the describing-function method
// (Eq. 4.15-4.20) over Table 4.1's excitations, Joint 0's gravity (Eq. 4.14) from a stepped
// rotation, and the translational parameters at the distal-stage centre (Table 4.3), from a
// simulated joint (seeded) or from recorded CSV files (t, torque, angle), printed beside the
// thesis' tables.
#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdio>
#include <iostream>
#include <map>
#include <string>
#include <vector>

#include "command.hpp"
#include "stick_on_ball_config.hpp"
#include "telementor/rendering/identification.hpp"

namespace telementor::cli {

namespace {

namespace r = telementor::rendering;

struct Options {
  std::string config;
  std::vector<std::string> sets;
  std::vector<std::string> csv;  ///< "J:FILE"
  std::string gravity_csv;
  bool json = false;
};

nlohmann::json to_json(const r::JointParams& p) {
  return {{"J", p.inertia_kg_m2}, {"B_r", p.damping_nm_s}, {"K_r", p.stiffness_nm_rad}, {"sigma_r", p.coulomb_nm}};
}

std::string row(const char* name, const r::JointParams& p) {
  char b[160];
  std::snprintf(b, sizeof b, "  %-22s %9.5f %9.5f %9.4f %9.5f\n", name, p.inertia_kg_m2, p.damping_nm_s, p.stiffness_nm_rad, p.coulomb_nm);
  return b;
}

int run(const Options& o) {
  const StickOnBallConfig cfg = load_stick_on_ball(o.config, hrtc::parse_overrides(o.sets));
  const IdentifyConfig& ic = cfg.identify;
  // Recorded excitations per joint, if any.
  std::map<int, std::vector<std::string>> recorded;
  for (const std::string& s : o.csv) {
    const std::size_t colon = s.find(':');
    if (colon == std::string::npos || (s.substr(0, colon) != "1" && s.substr(0, colon) != "2") || colon + 1 == s.size())
      throw UsageError("--csv " + s + ": expected JOINT:FILE with JOINT 1 or 2");
    recorded[std::stoi(s.substr(0, colon))].push_back(s.substr(colon + 1));
  }
  // Everything is read and fitted before anything is printed.
  nlohmann::json out;
  out["joints"] = nlohmann::json::array();
  std::map<int, r::JointParams> fitted;
  std::map<int, std::size_t> excitations;
  std::uint64_t seed = ic.seed;
  for (int joint : {1, 2}) {
    std::vector<r::Response> responses;
    const bool simulated = recorded.empty();
    if (simulated) {
      r::JointSimulation sim = ic.joint;
      sim.truth = joint == 1 ? ic.joint1 : ic.joint2;
      for (const r::Excitation& e : r::table_4_1_grid())
        responses.push_back(r::analyse_excitation(r::simulate_excitation(sim, e, seed++), e.frequency_hz, ic.settle_s));
    } else {
      for (const std::string& file : recorded[joint])
        responses.push_back(r::analyse_excitation(r::read_excitation_csv(file), 0.0, ic.settle_s));
      if (responses.empty()) continue;
    }
    const r::JointParams p = r::fit_describing_function(responses);
    fitted[joint] = p;
    excitations[joint] = responses.size();
    nlohmann::json j = to_json(p);
    j["joint"] = joint;
    j["excitations"] = responses.size();
    j["thesis"] = to_json(r::table_4_2_joint(joint));
    j["truth"] = simulated ? to_json(joint == 1 ? ic.joint1 : ic.joint2) : nlohmann::json(nullptr);
    out["joints"].push_back(j);
  }
  const bool gravity_simulated = o.gravity_csv.empty();
  const double g0 = r::fit_gravity(gravity_simulated ? r::simulate_gravity_steps(ic.gravity, seed++) : r::read_gravity_csv(o.gravity_csv));
  out["G0"] = g0;
  out["G0_truth"] = gravity_simulated ? nlohmann::json(ic.gravity.g0_nm) : nlohmann::json(nullptr);
  out["G0_thesis"] = 0.3855;
  out["arm_m"] = ic.arm_m;
  // Table 4.3 as printed: x_w from Joint 1, y_w from Joint 2.
  const std::map<int, const char*> axis{{1, "x"}, {2, "y"}};
  const std::map<std::string, std::array<double, 4>> thesis_43{{"x", {0.2575, 0.255, 0.02, 0.0072}}, {"y", {0.1825, 0.190, 0.035, 0.0085}}};
  for (const auto& [joint, p] : fitted) {
    const r::TranslationalParams t = r::to_translational(p, ic.arm_m);
    const auto& th = thesis_43.at(axis.at(joint));
    out["translational"][axis.at(joint)] = {{"joint", joint},
                                            {"m", t.mass_kg},
                                            {"b", t.damping_n_s_m},
                                            {"sigma", t.coulomb_n},
                                            {"k_t_n_mm", t.stiffness_n_m / 1e3},
                                            {"thesis", {{"m", th[0]}, {"b", th[1]}, {"sigma", th[2]}, {"k_t_n_mm", th[3]}}}};
  }
  if (o.json) {
    std::cout << out.dump(2) << "\n";
    return 0;
  }
  std::cout << "Joint parameters (Eq. 4.20, least squares over " << (recorded.empty() ? "Table 4.1's simulated excitations" : "the recorded excitations")
            << "), beside Table 4.2\n"
            << "                          J kg·m²   B_r N·m·s  K_r N·m/rad sigma_r N·m\n";
  for (const auto& [joint, p] : fitted) {
    std::cout << "joint " << joint << " (" << excitations[joint] << " excitations)\n" << row("identified", p);
    if (recorded.empty()) std::cout << row("truth (simulated)", joint == 1 ? ic.joint1 : ic.joint2);
    std::cout << row("thesis Table 4.2", r::table_4_2_joint(joint));
  }
  std::printf("\nJoint 0 gravity (Eq. 4.14): G0 = %.4f N·m%s; thesis 0.3855 N·m\n", g0,
              gravity_simulated ? (" (truth " + std::to_string(ic.gravity.g0_nm).substr(0, 6) + ")").c_str() : "");
  std::printf("\nTranslational parameters at the distal-stage centre (arm %.0f mm), beside Table 4.3\n", ic.arm_m * 1e3);
  std::printf("  axis  m kg      b N·s/m   sigma N   k_t N/mm | thesis m, b, sigma, k_t\n");
  for (const auto& [joint, p] : fitted) {
    const r::TranslationalParams t = r::to_translational(p, ic.arm_m);
    const auto& th = thesis_43.at(axis.at(joint));
    std::printf("  %s_w   %.4f   %.4f    %.4f    %.4f   | %.4f %.3f %.3f %.4f\n", axis.at(joint), t.mass_kg, t.damping_n_s_m,
                t.coulomb_n, t.stiffness_n_m / 1e3, th[0], th[1], th[2], th[3]);
  }
  std::cout << "  (sigma = sigma_r / r; the thesis prints sigma_r / r^2, and its k_t column has the two joints swapped:"
               " see docs/hardness.md)\n";
  return 0;
}

const bool registered = register_command(
    {"identify", "identify the Freedom6S' joint, gravity and translational parameters (Eq. 4.14-4.20, Tables 4.1-4.3)",
     [](CLI::App& sub) -> Runner {
       auto o = std::make_shared<Options>();
       sub.add_option("--config", o->config, "configs/stick_on_ball.yaml (default: the built-in thesis values)");
       sub.add_option("--set", o->sets, "override a key: --set identify.seed=7 (repeatable)");
       sub.add_option("--csv", o->csv,
                      "a recorded excitation JOINT:FILE (columns t, torque, angle in s, N·m, rad; repeatable); "
                      "without any, the joints are simulated");
       sub.add_option("--gravity-csv", o->gravity_csv, "recorded held steps of Joint 0 (columns angle, torque)");
       sub.add_flag("--json", o->json, "print the result as JSON");
       return [o] { return run(*o); };
     }});

}  // namespace

}  // namespace telementor::cli
