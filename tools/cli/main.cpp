// telementor: the command-line front end. Subcommands live in cli/<name>.cpp.
#include <algorithm>
#include <exception>
#include <iostream>
#include <map>
#include <optional>
#include <string>

#include "command.hpp"
#include "telementor/core/command_line.hpp"

namespace telementor::cli {

namespace {
std::vector<Command>& registry() {
  static std::vector<Command> r;
  return r;
}
}  // namespace

bool register_command(Command command) {
  registry().push_back(std::move(command));
  std::sort(registry().begin(), registry().end(),
            [](const Command& a, const Command& b) { return a.name < b.name; });
  return true;
}

const std::vector<Command>& commands() { return registry(); }

}  // namespace telementor::cli

namespace {

// "telementor <sub>: " once: a message that already starts with the subcommand's own name
// (a library's "sweep: ...") loses it.
std::string without_prefix(std::string text, const std::string& name) {
  for (const std::string& prefix : {name + ": ", std::string("error: ")})
    if (text.rfind(prefix, 0) == 0) text.erase(0, prefix.size());
  return text;
}

}  // namespace

// Exit codes, one table for every subcommand (README, "Exit codes"): 0 ok; 1 the run failed
// (a process died, a link never came up, a file could not be written); 2 bad usage or input
// (an unknown flag, a bad value, a malformed file). CLI11's own codes (105, 106, 109, ...)
// are all usage errors and come out as 2.
int main(int argc, char** argv) {
  using namespace telementor::cli;
  CLI::App app{"telementor: haptic-enabled telementoring over real networks (predictors, link, experiments)",
               "telementor"};
  app.require_subcommand(1);
  app.fallthrough(false);
  app.option_defaults()->always_capture_default();  // every --help shows each default
  app.footer("Run 'telementor SUBCOMMAND --help' for its options, defaults and an example.\n"
             "Exit codes: 0 ok, 1 run-time failure, 2 bad usage or input.");
  std::map<std::string, Runner> runners;
  for (const Command& c : commands()) {
    CLI::App* sub = app.add_subcommand(c.name, c.description);
    runners[c.name] = c.setup(*sub);
  }
  if (const std::optional<int> done = telementor::core::parse_command_line(app, argc, argv, "telementor")) return *done;
  const std::string name = app.get_subcommands().front()->get_name();
  try {
    return runners.at(name)();
  } catch (const std::exception& e) {
    // Usage and input errors say what to change; anything else failed while running.
    std::cerr << "telementor " << name << ": " << without_prefix(e.what(), name) << "\n";
    return telementor::exit_code(e);
  }
}
