#include "telementor/sweep/plot.hpp"

#include <cstdlib>
#include <string>
#include <system_error>
#include <vector>

namespace telementor::sweep {

namespace {

std::string shell_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

bool works(const std::string& python) {
  const std::string cmd = shell_quote(python) + " -c 'import matplotlib' >/dev/null 2>&1";
  return std::system(cmd.c_str()) == 0;
}

}  // namespace

std::string run_plot_script(const std::filesystem::path& script, const std::vector<std::string>& args, const std::string& wrote) {
  std::string quoted_args;
  for (const std::string& a : args) quoted_args += " " + shell_quote(a);
  const std::string by_hand = "/usr/bin/python3 " + shell_quote(script.string()) + quoted_args;
  std::error_code ec;
  if (!std::filesystem::exists(script, ec)) return "no plot: " + script.string() + " not found";
  std::string python;
  for (const char* candidate : {static_cast<const char*>(std::getenv("TELEMENTOR_PYTHON")), "/usr/bin/python3", "python3"}) {
    if (candidate != nullptr && *candidate != '\0' && works(candidate)) {
      python = candidate;
      break;
    }
  }
  if (python.empty())
    return "no plot: no python3 with matplotlib (apt-get install python3-matplotlib), then run: " + by_hand;
  const std::string cmd = shell_quote(python) + " " + shell_quote(script.string()) + quoted_args + " >/dev/null";
  if (std::system(cmd.c_str()) != 0) return "plot failed; run by hand: " + by_hand;
  return "wrote " + wrote;
}

std::string plot_rmse(const std::filesystem::path& csv, const std::filesystem::path& png) {
  std::filesystem::path script = TELEMENTOR_SWEEP_PLOT_SCRIPT;
  if (const char* s = std::getenv("TELEMENTOR_PLOT_SWEEP"); s != nullptr && *s != '\0') script = s;
  std::error_code ec;
  if (!std::filesystem::exists(script, ec)) return "no plot: " + script.string() + " not found (set TELEMENTOR_PLOT_SWEEP)";
  return run_plot_script(script, {csv.string(), png.string()}, png.string());
}

}  // namespace telementor::sweep
