// milltwin: the command-line entry point. Every subcommand is a Command (command.hpp),
// registered once below; the work is in the libraries.
#include <CLI/CLI.hpp>

#include "command.hpp"
#include "commands.hpp"

int main(int argc, char** argv) {
  using namespace milltwin::cli;
  CLI::App app{"milltwin: milling-progress indicators and physics twin of a ball mill's drive signals.\n"
               "Documentation: man milltwin; cli.md, config.md, csv-format.md and schema.md in\n"
               "/usr/share/doc/milltwin (the package)."};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("milltwin ") + MILLTWIN_VERSION);

  Commands commands(app);
  add_replay_commands(commands);
  add_simulate_command(commands);
  add_dem_commands(commands);
  add_scaleup_command(commands);
  add_calibrate_commands(commands);
  add_hopper_commands(commands);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? kExitOk : kExitUsage;
  }
  return commands.run_parsed().value_or(kExitUsage);
}
