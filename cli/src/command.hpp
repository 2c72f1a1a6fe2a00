// The one pattern of `milltwin`'s subcommands: a struct per subcommand whose members are
// its flags. declare() binds them to the CLI11 subcommand; run() does the work after the
// parse and returns the exit status. Commands are registered one way, Commands::add, and
// owned by the Commands object in main (no function-static state).
#pragma once

#include <CLI/CLI.hpp>

#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace milltwin::cli {

class Command {
 public:
  virtual ~Command() = default;
  virtual void declare(CLI::App& cmd) = 0;  // options, flags, positionals
  virtual int run() = 0;                    // called when this subcommand was given
};

class Commands {
 public:
  explicit Commands(CLI::App& app) : app_(app) {}
  CLI::App& app() { return app_; }

  // A group of subcommands (`dem`, `calibrate`): one of them must be given.
  CLI::App& group(CLI::App& parent, const std::string& name, const std::string& description) {
    CLI::App* g = parent.add_subcommand(name, description);
    g->require_subcommand(1);
    return *g;
  }

  // Registers C (constructed from args) as subcommand `name` of parent.
  template <class C, class... Args>
  C& add(CLI::App& parent, const std::string& name, const std::string& description, Args&&... args) {
    auto command = std::make_unique<C>(std::forward<Args>(args)...);
    C& ref = *command;
    CLI::App* sub = parent.add_subcommand(name, description);
    ref.declare(*sub);
    entries_.push_back({sub, std::move(command)});
    return ref;
  }

  // After app.parse(): the exit status of the subcommand that was given; nullopt when none.
  std::optional<int> run_parsed() {
    for (auto& e : entries_)
      if (e.app->parsed()) return e.command->run();
    return std::nullopt;
  }

 private:
  struct Entry {
    CLI::App* app;
    std::unique_ptr<Command> command;
  };
  CLI::App& app_;
  std::vector<Entry> entries_;
};

// Each file's subcommands, registered on commands.app() (main calls each once).
void add_replay_commands(Commands& commands);     // replay, trend
void add_simulate_command(Commands& commands);    // simulate
void add_dem_commands(Commands& commands);        // dem verify|run|compare
void add_scaleup_command(Commands& commands);     // scaleup
void add_calibrate_commands(Commands& commands);  // calibrate rolling-ball|drive|hopper
void add_hopper_commands(Commands& commands);     // hopper run (hopper_cmd.cpp)
// calibrate hopper (calibrate_hopper_cmd.cpp), added to the calibrate group by add_calibrate_commands
void add_calibrate_hopper(Commands& commands, CLI::App& calibrate);

}  // namespace milltwin::cli
