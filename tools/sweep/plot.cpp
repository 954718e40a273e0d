#include "telementor/sweep/plot.hpp"

#include <cstdlib>
#include <string>
#include <system_error>
#include <vector>

namespace telementor::sweep {

namespace fs = std::filesystem;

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

fs::path find_plot_script(const std::string& name, const char* env) {
  if (const char* s = std::getenv(env); s != nullptr && *s != '\0') return s;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path installed = exe.parent_path() / ".." / "share" / "telementor" / name;
    if (fs::exists(installed, ec)) return installed.lexically_normal();
  }
  const fs::path source = fs::path(TELEMENTOR_TOOLS_SOURCE_DIR) / name;
  if (fs::exists(source, ec)) return source;
  return {};
}

std::string run_plot(const fs::path& script, const std::vector<std::string>& args, const std::string& what) {
  if (script.empty()) return "no plot: the plot script was not found (installed under share/telementor/ or in tools/)";
  std::string quoted_args;
  for (const std::string& a : args) quoted_args.append(" ").append(shell_quote(a));
  const std::string by_hand = "/usr/bin/python3 " + shell_quote(script.string()) + quoted_args;
  std::error_code ec;
  if (!fs::exists(script, ec)) return "no plot: " + script.string() + " not found";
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
  return "wrote " + what;
}

std::string plot_rmse(const fs::path& csv, const fs::path& png, const std::vector<std::string>& extra) {
  std::vector<std::string> args{csv.string(), png.string()};
  args.insert(args.end(), extra.begin(), extra.end());
  return run_plot(find_plot_script("plot_sweep.py", "TELEMENTOR_PLOT_SWEEP"), args, png.string());
}

}  // namespace telementor::sweep
