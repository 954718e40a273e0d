// telementor: the command-line front end. Subcommands live in cli/<name>.cpp.
#include <algorithm>
#include <exception>
#include <iostream>
#include <map>

#include "command.hpp"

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

int main(int argc, char** argv) {
  using namespace telementor::cli;
  CLI::App app{"telementor: haptic-enabled telementoring over real networks (predictors, link, experiments)",
               "telementor"};
  app.require_subcommand(1);
  app.fallthrough(false);
  std::map<std::string, Runner> runners;
  for (const Command& c : commands()) {
    CLI::App* sub = app.add_subcommand(c.name, c.description);
    runners[c.name] = c.setup(*sub);
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  const std::string name = app.get_subcommands().front()->get_name();
  try {
    return runners.at(name)();
  } catch (const std::exception& e) {
    // Usage and input errors say what to change; anything else failed while running.
    const int code = telementor::exit_code(e);
    std::cerr << "telementor " << name << ": " << (code == 2 ? "" : "error: ") << e.what() << "\n";
    return code;
  }
}
