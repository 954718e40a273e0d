#pragma once
// Runs tools/plot_sweep.py (matplotlib) on a sweep.csv. The interpreter is $TELEMENTOR_PYTHON,
// else /usr/bin/python3 (Debian's, which has python3-matplotlib; a `python3` on PATH may be
// a pyenv without it), else python3 on PATH; the script is $TELEMENTOR_PLOT_SWEEP, else the
// one in this source tree.

#include <filesystem>
#include <string>
#include <vector>

namespace telementor::sweep {

/// Makes `png` from `csv`. Never throws: returns what happened, for the user ("wrote
/// rmse.png", or why not and the command to run by hand).
/// Runs a matplotlib `script` with `args` under the interpreter chosen as above. Never throws:
/// returns "wrote <wrote>" or why not and the command to run by hand.
[[nodiscard]] std::string run_plot_script(const std::filesystem::path& script, const std::vector<std::string>& args,
                                          const std::string& wrote);
[[nodiscard]] std::string plot_rmse(const std::filesystem::path& csv, const std::filesystem::path& png);

}  // namespace telementor::sweep
