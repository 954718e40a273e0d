#pragma once
// Runs the matplotlib scripts of tools/ (plot_sweep.py, plot_session.py). The interpreter is
// $TELEMENTOR_PYTHON, else /usr/bin/python3 (Debian's, which has python3-matplotlib; a
// `python3` on PATH may be a pyenv without it), else python3 on PATH. A script is found as
// $TELEMENTOR_PLOT_SWEEP / $TELEMENTOR_PLOT_SESSION when set, else installed beside the
// binary (../share/telementor/), else in this source tree.

#include <filesystem>
#include <string>
#include <vector>

namespace telementor::sweep {

/// Where the script `name` (e.g. "plot_session.py") is, by the order above; empty if nowhere.
/// `env` names the variable that overrides it.
[[nodiscard]] std::filesystem::path find_plot_script(const std::string& name, const char* env);

/// Runs `script` with `args`. Never throws: returns what happened, for the user ("wrote
/// <what>", or why not and the command to run by hand).
[[nodiscard]] std::string run_plot(const std::filesystem::path& script, const std::vector<std::string>& args,
                                   const std::string& what);

/// Makes `png` from `csv` (plot_sweep.py); `extra` are more of its flags (--title, --log-rmse).
[[nodiscard]] std::string plot_rmse(const std::filesystem::path& csv, const std::filesystem::path& png,
                                    const std::vector<std::string>& extra = {});

}  // namespace telementor::sweep
