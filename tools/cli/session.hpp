#pragma once
// One telementoring session's figures from its logs: the two sites' position logs (the
// `--position-log` CSVs, columns in README "Log files"), and, when there, their `--stats-json`.
// `telementor pair` and `telementor report` both go through here, so a report computed later
// from the logs gives the very figures pair printed. Not real-time code.

#include <nlohmann/json.hpp>

#include <algorithm>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "telementor/hrtc/report.hpp"

namespace telementor::cli {

/// A session is scored only when the link was up (status 2) for at least this share of the
/// scored window at both sites; below it the tracking error says more about the link than
/// about the predictor, and pair/report fail instead of printing it.
inline constexpr double kMinLinkUpShare = 0.9;

/// One site's logs.
struct SiteLogs {
  std::string name;                      ///< "mentor" / "trainee"
  std::filesystem::path csv;             ///< position log
  std::optional<nlohmann::json> stats;   ///< its --stats-json, when there
};

/// What the logs say.
struct SessionFigures {
  hrtc::TrackingResult tracking;   ///< trainee against mentor, Eq. 3.51, on the common timeline
  double skip_s = 0.0;             ///< left out at the start of the common timeline
  double mentor_up_share = 0.0;    ///< log rows in the scored window with the link up, 0…1
  double trainee_up_share = 0.0;
  [[nodiscard]] double min_up_share() const { return std::min(mentor_up_share, trainee_up_share); }
};

/// Reads both position logs (CsvError on a malformed one) and scores the trainee against the
/// mentor after skip_s. InputError when the logs do not overlap by more than skip_s.
[[nodiscard]] SessionFigures score_session(const SiteLogs& mentor, const SiteLogs& trainee, double skip_s);

/// Empty when the session can be trusted, else why not (the link never came up, or was up
/// for less than kMinLinkUpShare of the scored time), in one sentence.
[[nodiscard]] std::string untrusted_because(const SessionFigures& f);

/// {"tracking_rmse_mm":{x,y,z},"samples","window_s","skip_s","link_up_share":{mentor,trainee}}.
[[nodiscard]] nlohmann::json figures_json(const SessionFigures& f);

/// Writes the pictures (tools/plot_session.py: tracking.png, path.png, forces.png, link.png,
/// servo_period.png) and report.md into `out`; `settings` are the run's settings as
/// "name: value" lines (may be empty); `plot` false leaves the pictures out. Returns what the
/// plotting did, for the user. IoError when report.md cannot be written.
std::string write_report(const std::filesystem::path& out, const SiteLogs& mentor, const SiteLogs& trainee,
                         const SessionFigures& f, const std::vector<std::string>& settings, bool plot = true);

/// The pictures write_report makes, file names only.
[[nodiscard]] const std::vector<std::string>& report_pictures();

}  // namespace telementor::cli
