// telementor report: a session's figures and pictures from its logs, after the fact: a
// `pair --out DIR`, or two hrtc processes run by hand with --position-log (and, for the
// servo and link tables, --stats-json beside each log with the same stem).
//
//   telementor report /tmp/session                     # mentor.csv, trainee.csv (+ .json) in it
//   telementor report mentor.csv trainee.csv --out /tmp/report
//
// The figures are pair's own (session.hpp): the same logs give the same RMSE.

#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "command.hpp"
#include "flags.hpp"
#include "files.hpp"
#include "session.hpp"
#include "telementor/core/duration.hpp"
#include "telementor/error.hpp"

namespace telementor::cli {
namespace {

namespace fs = std::filesystem;

struct Options {
  std::vector<std::string> inputs;
  std::string skip = "2s";
  std::string out;
  bool json = false;
  bool no_plot = false;
};

// The stats beside a log (mentor.csv → mentor.json), when there.
std::optional<nlohmann::json> stats_beside(const fs::path& csv) {
  fs::path json = csv;
  json.replace_extension(".json");
  std::ifstream in(json);
  if (!in) return std::nullopt;
  try {
    return nlohmann::json::parse(in);
  } catch (const std::exception& e) {
    throw InputError(json.string() + ": not JSON: " + e.what(), json.string(), 0, 0, "");
  }
}

int run(const Options& o) {
  const core::Nanos skip = duration_flag("--skip", o.skip, {.allow_zero = true});
  SiteLogs mentor{"mentor", {}, {}}, trainee{"trainee", {}, {}};
  fs::path out;
  if (o.inputs.size() == 1) {
    const fs::path dir = o.inputs[0];
    if (!fs::is_directory(dir))
      throw UsageError(dir.string() + ": expected a session directory (with mentor.csv and trainee.csv) or two position logs");
    mentor.csv = dir / "mentor.csv";
    trainee.csv = dir / "trainee.csv";
    out = o.out.empty() ? dir : fs::path(o.out);
  } else if (o.inputs.size() == 2) {
    mentor.csv = o.inputs[0];
    trainee.csv = o.inputs[1];
    out = o.out.empty() ? mentor.csv.parent_path() : fs::path(o.out);
    if (out.empty()) out = ".";
  } else {
    throw UsageError("expected DIR or MENTOR.csv TRAINEE.csv, got " + std::to_string(o.inputs.size()) + " arguments");
  }
  for (const fs::path& p : {mentor.csv, trainee.csv})
    if (!fs::is_regular_file(p)) throw UsageError(p.string() + ": no such position log");
  std::vector<fs::path> outputs{out / "report.md"};
  for (const std::string& pic : report_pictures()) outputs.push_back(out / pic);
  refuse_overwriting_inputs({mentor.csv, trainee.csv}, outputs, "--out");
  mentor.stats = stats_beside(mentor.csv);
  trainee.stats = stats_beside(trainee.csv);

  const SessionFigures f = score_session(mentor, trainee, core::to_seconds(skip));
  const std::string plotted = write_report(out, mentor, trainee, f, {"skip: " + o.skip}, !o.no_plot);
  if (const std::string untrusted = untrusted_because(f); !untrusted.empty())
    throw RunError(untrusted + " (report with pictures: " + (out / "report.md").string() + ")");
  if (o.json) {
    nlohmann::json j = figures_json(f);
    j["report"] = (out / "report.md").string();
    std::cout << j.dump() << std::endl;
    return 0;
  }
  const hrtc::TrackingResult& t = f.tracking;
  std::cout << "tracking RMSE trainee vs mentor (mm, " << t.samples << " samples over " << t.to_s - t.from_s
            << " s): x " << t.rmse_mm.x() << "  y " << t.rmse_mm.y() << "  z " << t.rmse_mm.z() << "\n"
            << "report: " << (out / "report.md").string() << "; " << plotted << "\n";
  return 0;
}

const bool registered = register_command(
    {"report", "figures and pictures of a session from its position logs (a pair --out DIR, or two hrtc run by hand)",
     [](CLI::App& sub) -> Runner {
       auto o = std::make_shared<Options>();
       sub.add_option("inputs", o->inputs, "a session directory (mentor.csv, trainee.csv), or MENTOR.csv TRAINEE.csv")
           ->required()
           ->expected(1, 2);
       sub.add_option("--skip", o->skip, "initial time of the common timeline left out of the RMSE, as pair's --skip")
           ->capture_default_str();
       sub.add_option("--out", o->out, "where report.md and the pictures go (default: the session directory, or the "
                                      "mentor log's directory)");
       sub.add_flag("--json", o->json, "print the figures as one JSON object");
       sub.add_flag("--no-plot", o->no_plot, "write report.md without making the pictures");
       sub.footer("Example:\n  telementor pair --out /tmp/s --duration 10s && telementor report /tmp/s\n"
                  "  telementor report site1/mentor.csv site2/trainee.csv --out /tmp/report\n"
                  "Tracking RMSE and the columns of the logs are defined in report.md and the README (\"Log files\").");
       return [o] { return run(*o); };
     }});

}  // namespace
}  // namespace telementor::cli
