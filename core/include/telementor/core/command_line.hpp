#pragma once
// How every program of ours ends its command-line parse, so the exit-code table (README "Exit
// codes": 0 ok, 1 run-time failure, 2 bad usage or input) holds for all of them: --help exits
// 0, and every CLI11 parse error (CLI11's own codes are 105, 106, 109, ...) is bad usage: one
// line naming the program (and its subcommand) once, a pointer to --help, exit 2.
// Setup time only (throws nothing itself; writes to stderr).

#include <CLI/CLI.hpp>

#include <iostream>
#include <optional>
#include <string>

namespace telementor::core {

/// Parses `argv` into `app`. nullopt: parsed, go on; else the exit code to return now (0 after
/// --help or --help-all, 2 on any parse error). `program` is the name the user typed
/// ("telementor", "hrtc"); the subcommand parsed so far is appended to it in the message.
[[nodiscard]] inline std::optional<int> parse_command_line(CLI::App& app, int argc, char** argv,
                                                           const std::string& program) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::string who = program;
    for (const CLI::App* sub : app.get_subcommands()) who.append(" ").append(sub->get_name());
    std::cerr << who << ": " << e.what() << "\n(see '" << who << " --help')\n";
    return 2;
  }
  return std::nullopt;
}

}  // namespace telementor::core
