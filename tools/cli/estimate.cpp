// telementor estimate: velocity and acceleration of a recorded t,x,y,z track by any of the
// Chapter 3 estimators (Kalman filters, least squares, adaptive window, differences).
#include <array>
#include <cmath>
#include <iostream>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>

#include "command.hpp"
#include "files.hpp"
#include "telementor/error.hpp"
#include "telementor/predictor/csv.hpp"
#include "telementor/predictor/estimation.hpp"

namespace telementor::cli {

namespace {

namespace tp = telementor::predictor;

// Filter parameters: set only when given, so the method's tuned defaults stay in force.
struct Parameter {
  double value = 0.0;
  CLI::Option* option = nullptr;
  [[nodiscard]] std::optional<double> get() const {
    if (option == nullptr || option->count() == 0) return std::nullopt;
    return value;
  }
};

struct Options {
  std::string method = "imm";
  std::size_t window = 30;
  CLI::Option* window_option = nullptr;
  double noise_mm = 0.03;
  std::string fit = "end";
  CLI::Option* fit_option = nullptr;
  Parameter alpha, sigma, sigma_min, sigma_max, sigma_step, threshold_mm, vibration_split_hz;
  std::string input;
  std::string output;
};

std::string method_list() {
  std::string s;
  for (auto m : tp::all_estimator_methods()) s += (s.empty() ? "" : "|") + std::string(tp::to_string(m));
  return s;
}

int run(const Options& o) {
  const auto method = tp::parse_estimator_method(o.method);
  if (!method) throw telementor::UsageError("--method: unknown method '" + o.method + "' (expected " + method_list() + ")");
  tp::EstimatorOptions options;
  options.method = *method;
  options.noise_mm = o.noise_mm;
  options.window = o.window;
  if (o.window_option->count() > 0 && *method != tp::EstimatorMethod::ls && *method != tp::EstimatorMethod::ls_adaptive)
    throw telementor::UsageError("--window applies to ls and ls-adaptive, not " + o.method);
  if (o.fit_option->count() > 0 && *method != tp::EstimatorMethod::ls_adaptive)
    throw telementor::UsageError("--fit applies to ls-adaptive, not " + o.method);
  options.fit = o.fit == "best" ? tp::WindowFit::best_fit : tp::WindowFit::end_fit;
  options.alpha_per_s = o.alpha.get();
  options.sigma = o.sigma.get();
  options.sigma_min = o.sigma_min.get();
  options.sigma_max = o.sigma_max.get();
  options.sigma_step = o.sigma_step.get();
  options.threshold_mm = o.threshold_mm.get();
  options.vibration_split_hz = o.vibration_split_hz.get();

  refuse_overwriting_inputs({o.input}, {o.output}, "-o");
  tp::PositionTrack track;
  try {
    track = tp::read_position_csv(o.input);
  } catch (const telementor::CsvError& e) {
    throw telementor::UsageError(e.what());
  }
  tp::EstimatedTrack est;
  try {
    est = tp::estimate_track(track, options);
  } catch (const telementor::InvalidArgument& e) {
    throw telementor::UsageError(e.what());
  }
  tp::CsvWriter out(o.output, {"t", "x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az"});
  for (std::size_t k = 0; k < est.states.size(); ++k) {
    const tp::MotionState& s = est.states[k];
    const std::array<double, 10> row{est.t_s[k],
                                     s.position_mm.x(),
                                     s.position_mm.y(),
                                     s.position_mm.z(),
                                     s.velocity_mm_s.x(),
                                     s.velocity_mm_s.y(),
                                     s.velocity_mm_s.z(),
                                     s.acceleration_mm_s2.x(),
                                     s.acceleration_mm_s2.y(),
                                     s.acceleration_mm_s2.z()};
    out.row(row);
  }
  out.close();
  std::cerr << "estimate: " << est.states.size() << " samples by " << o.method << " (noise +-" << o.noise_mm
            << " mm) " << o.input << " -> " << o.output << "\n";
  return 0;
}

void add_parameter(CLI::App& sub, Parameter& p, const std::string& flag, const std::string& help) {
  // No captured default: unset means the estimator's own default (named in the help), not the
  // 0 that `value` holds until the flag is given.
  p.option = sub.add_option(flag, p.value, help)->default_str("");
}

const bool registered = register_command(
    {"estimate", "Velocity and acceleration of a t,x,y,z track (imm|kf4|kf4-adaptive|kf3|kf3-adaptive|ls|ls-adaptive|diff)",
     [](CLI::App& sub) -> Runner {
       auto o = std::make_shared<Options>();
       sub.add_option("--method", o->method, "estimator: " + method_list())->capture_default_str();
       o->window_option =
           sub.add_option("--window", o->window, "M, samples in the least-squares fit (ls; FOAW's n, the cap, for ls-adaptive)")
               ->capture_default_str();
       o->fit_option = sub.add_option("--fit", o->fit, "ls-adaptive (FOAW): end (end-fit) or best (best-fit)")
                           ->check(CLI::IsMember({"end", "best"}))
                           ->capture_default_str();
       sub.add_option("--noise-mm", o->noise_mm, "sensor resolution: uniform +-noise per axis, mm (sets R = noise^2/3)")
           ->capture_default_str();
       add_parameter(sub, o->alpha, "--alpha", "imm/KF maneuver rate alpha, 1/s (default 1)");
       add_parameter(sub, o->vibration_split_hz, "--vibration-split-hz",
                     "imm: acceleration and velocity lean on a shadow model while the bank's acceleration has most of its difference from it above this, Hz (default 15; 0 = no shadow; predictor/imm.hpp)");
       add_parameter(sub, o->sigma, "--sigma", "kf4/kf3 fixed sigma: jerk mm/s^3 or acceleration mm/s^2");
       add_parameter(sub, o->sigma_min, "--sigma-min", "adaptive KF: lower sigma bound and start value");
       add_parameter(sub, o->sigma_max, "--sigma-max", "adaptive KF: upper sigma bound");
       add_parameter(sub, o->sigma_step, "--sigma-step", "adaptive KF: sigma change per sample");
       add_parameter(sub, o->threshold_mm, "--threshold-mm", "adaptive KF: residual threshold, mm (default: --noise-mm)");
       sub.add_option("-i,--input", o->input, "t,x,y,z CSV (s, mm; other columns ignored; t increasing)")->required();
       sub.add_option("-o,--output", o->output, "t,x,y,z,vx,vy,vz,ax,ay,az CSV to write")->required();
       sub.footer("Example:\n  telementor estimate --method kf4-adaptive -i tests/data/fmkit-leap/fmkit_leap_luduo_luduo_01.csv -o /tmp/kf4.csv");
       return [o] { return run(*o); };
     }});

}  // namespace

}  // namespace telementor::cli
