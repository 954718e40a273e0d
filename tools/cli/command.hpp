#pragma once
// The telementor CLI's subcommand registry. Each cli/<name>.cpp registers itself with
//   static const bool registered = telementor::cli::register_command({"name", "what it does", setup});
// where setup(CLI::App& sub) declares the subcommand's options and returns the function
// that runs it (returning the process exit code).

#include <CLI/CLI.hpp>

#include "telementor/error.hpp"

#include <cstdio>
#include <filesystem>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

namespace telementor::cli {

using Runner = std::function<int()>;

struct Command {
  std::string name;
  std::string description;
  std::function<Runner(CLI::App& sub)> setup;
};

/// Adds a subcommand; call from a static initializer. Returns true.
bool register_command(Command command);

/// All registered subcommands, in name order.
const std::vector<Command>& commands();

/// `v` with `prec` decimals (printf's %.*f), as the subcommands print their figures.
[[nodiscard]] inline std::string fixed(double v, int prec) {
  char b[32];
  std::snprintf(b, sizeof b, "%.*f", prec, v);
  return b;
}

/// The configs directory (mentor.yaml, trainee.yaml, netem/): `given`, else
/// $TELEMENTOR_CONFIGS, else ./configs or the build/install tree's. Throws UsageError.
[[nodiscard]] std::filesystem::path find_configs(const std::string& given);

}  // namespace telementor::cli
