#include "session.hpp"

#include <cstdio>
#include <fstream>
#include <string_view>

#include "command.hpp"
#include "telementor/core/link_state.hpp"
#include "telementor/error.hpp"
#include "telementor/predictor/csv.hpp"
#include "telementor/sweep/plot.hpp"

namespace telementor::cli {

namespace fs = std::filesystem;

namespace {

// Share of a log's rows in [from_s, to_s] whose link status is up.
double up_share(const fs::path& csv, double from_s, double to_s) {
  static constexpr std::string_view kColumns[] = {"t", "status"};
  const predictor::CsvColumns c = predictor::read_csv_columns(csv, kColumns);
  std::size_t in_window = 0, up = 0;
  for (std::size_t r = 0; r < c.rows(); ++r) {
    const double t = c.columns[0][r];
    if (t < from_s || t > to_s) continue;
    ++in_window;
    if (c.columns[1][r] == static_cast<double>(core::LinkState::up)) ++up;
  }
  return in_window == 0 ? 0.0 : static_cast<double>(up) / static_cast<double>(in_window);
}

std::string percent(double share) { return fixed(100.0 * share, 1) + "%"; }

// A stats figure as text ("?" when the stats or the key are missing).
std::string stat(const SiteLogs& s, std::initializer_list<const char*> path) {
  if (!s.stats) return "?";
  const nlohmann::json* j = &*s.stats;
  for (const char* k : path) {
    if (!j->is_object() || !j->contains(k)) return "?";
    j = &(*j)[k];
  }
  if (j->is_number_float()) return fixed(j->get<double>(), 1);
  return j->is_string() ? j->get<std::string>() : j->dump();
}

}  // namespace

SessionFigures score_session(const SiteLogs& mentor, const SiteLogs& trainee, double skip_s) {
  SessionFigures f;
  f.skip_s = skip_s;
  try {
    f.tracking = hrtc::tracking_rmse(predictor::read_position_csv(mentor.csv), predictor::read_position_csv(trainee.csv),
                                     skip_s);
  } catch (const InvalidArgument& e) {
    throw InputError(mentor.csv.string() + ", " + trainee.csv.string() + ": " + e.what(), trainee.csv.string(), 0, 0, "");
  }
  f.mentor_up_share = up_share(mentor.csv, f.tracking.from_s, f.tracking.to_s);
  f.trainee_up_share = up_share(trainee.csv, f.tracking.from_s, f.tracking.to_s);
  return f;
}

std::string untrusted_because(const SessionFigures& f) {
  const std::string shares = "mentor " + percent(f.mentor_up_share) + ", trainee " + percent(f.trainee_up_share);
  if (f.mentor_up_share == 0.0 && f.trainee_up_share == 0.0)
    return "the haptic link never came up in the scored " + fixed(f.tracking.to_s - f.tracking.from_s, 1) +
           " s (both sites' status stayed down or handshaking): the tracking error would measure the missing link, "
           "not the session; check the peer addresses, the key and the delay (a delay without its unit is refused)";
  if (f.min_up_share() < kMinLinkUpShare)
    return "the haptic link was up for only " + shares + " of the scored " + fixed(f.tracking.to_s - f.tracking.from_s, 1) +
           " s (at least " + percent(kMinLinkUpShare) + " needed at both sites): the tracking error would mix link outages into "
           "the figures; see link.png for when it was down";
  return {};
}

nlohmann::json figures_json(const SessionFigures& f) {
  const hrtc::TrackingResult& t = f.tracking;
  return {{"tracking_rmse_mm", {{"x", t.rmse_mm.x()}, {"y", t.rmse_mm.y()}, {"z", t.rmse_mm.z()}}},
          {"samples", t.samples},
          {"window_s", t.to_s - t.from_s},
          {"skip_s", f.skip_s},
          {"link_up_share", {{"mentor", f.mentor_up_share}, {"trainee", f.trainee_up_share}}}};
}

const std::vector<std::string>& report_pictures() {
  static const std::vector<std::string> names{"tracking.png", "path.png", "forces.png", "link.png", "servo_period.png"};
  return names;
}

std::string write_report(const fs::path& out, const SiteLogs& mentor, const SiteLogs& trainee, const SessionFigures& f,
                         const std::vector<std::string>& settings, bool plot) {
  fs::create_directories(out);
  std::vector<std::string> args{"--mentor", mentor.csv.string(), "--trainee", trainee.csv.string(), "--out", out.string(),
                                "--skip-from", fixed(f.tracking.from_s, 6)};
  for (const SiteLogs* s : {&mentor, &trainee})
    if (const std::string limit = stat(*s, {"device", "force_limit_n"}); limit != "?")
      args.insert(args.end(), {"--" + s->name + "-force-limit", limit});
  const std::string plotted = !plot ? std::string("pictures skipped (--no-plot)") : sweep::run_plot(sweep::find_plot_script("plot_session.py", "TELEMENTOR_PLOT_SESSION"), args,
                                              "the pictures in " + out.string());

  const hrtc::TrackingResult& t = f.tracking;
  const std::string why = untrusted_because(f);
  std::string md = "# telementor session report\n\n";
  if (!why.empty()) md += "**Not scored: " + why + ".**\n\n";
  md += "## Settings\n\n";
  md += "- mentor log: `" + mentor.csv.string() + "`\n- trainee log: `" + trainee.csv.string() + "`\n";
  for (const std::string& s : settings) md += "- " + s + "\n";
  md += "\n## Figures\n\n| figure | x | y | z |\n|---|---|---|---|\n";
  md += "| tracking RMSE, trainee vs mentor (mm) | " + fixed(t.rmse_mm.x(), 3) + " | " + fixed(t.rmse_mm.y(), 3) + " | " +
        fixed(t.rmse_mm.z(), 3) + " |\n\n";
  md += std::to_string(t.samples) + " mentor samples over " + fixed(t.to_s - t.from_s, 2) + " s (the first " +
        fixed(f.skip_s, 2) + " s of the common timeline left out); link up " + percent(f.mentor_up_share) + " (mentor), " +
        percent(f.trainee_up_share) + " (trainee) of that time.\n\n";
  md += "| site | servo period p50 / p99 / max (us) | overruns | received | lost | late | max force sent / limit (N) | clamped |\n"
        "|---|---|---|---|---|---|---|---|\n";
  for (const SiteLogs* s : {&mentor, &trainee})
    md += "| " + s->name + " | " + stat(*s, {"servo", "period_us", "p50"}) + " / " + stat(*s, {"servo", "period_us", "p99"}) +
          " / " + stat(*s, {"servo", "period_us", "max"}) + " | " + stat(*s, {"servo", "overruns"}) + " | " +
          stat(*s, {"link", "received"}) + " | " + stat(*s, {"link", "lost"}) + " | " + stat(*s, {"link", "late"}) + " | " +
          stat(*s, {"device", "max_sent_n"}) + " / " + stat(*s, {"device", "force_limit_n"}) + " | " +
          stat(*s, {"device", "clamped"}) + " |\n";
  md += "\n(\"?\": no `--stats-json` beside the log.)\n\n";
  md += "## How the tracking RMSE is defined\n\n"
        "Per axis (Eq. 3.51 of the thesis, never combined): on the common timeline of the two position logs (the later "
        "start plus the skip, to the earlier end), every mentor sample is compared with the trainee's position at the "
        "same host time, linearly interpolated between the trainee's two nearest samples; the RMSE is the root of the "
        "mean squared difference. It measures the closed loop: the trainee's hand, pulled by the guiding force that "
        "follows the predicted mentor, against the mentor's hand. The sweep's RMSE (`telementor sweep`) is different: "
        "it is the open-loop prediction error, the receiver's predicted position of the sender against the sender's "
        "true one, with no hand and no force in the loop.\n\n";
  md += "## Pictures\n\n";
  for (const auto& [file, caption] : std::vector<std::pair<std::string, std::string>>{
           {"tracking.png", "mentor and trainee per axis over time"},
           {"path.png", "the 2-D (x, y) path of both"},
           {"forces.png", "the force sent at each site, with its clamp"},
           {"link.png", "one-way delay, T_d^max (playout delay) and the intervals the link was down"},
           {"servo_period.png", "the servo period histogram (from the log's time stamps)"}})
    md += "### " + caption + "\n\n![" + caption + "](" + file + ")\n\n";
  md += "_" + plotted + "_\n";
  const fs::path report = out / "report.md";
  std::ofstream o(report);
  o << md;
  o.close();
  if (!o) throw IoError("cannot write " + report.string());
  return plotted;
}

}  // namespace telementor::cli
