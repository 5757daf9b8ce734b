// The `fringe` command line: one binary, one subcommand per job (see docs/cli.md), each in its
// own *_command.cc behind the command table (commands.cc). main() adds the commands, parses,
// and runs the chosen one; errors become one line on stderr and exit code 2.
#include "fringe/core/error.h"
#include "fringe/core/progress.h"

#include <CLI/CLI.hpp>

#include <cstdio>
#include <exception>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "command.h"

int main(int argc, char** argv) {
  CLI::App app{
      "fringe — fringe projection profilometry: patterns, virtual scanner, reconstruction, "
      "evaluation"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("fringe 0.1.0"));
  bool quiet = false;
  app.add_flag("-q,--quiet", quiet, "no progress bar");

  const std::vector<std::unique_ptr<fringe::cli::Command>> commands = fringe::cli::MakeCommands();
  std::vector<std::pair<fringe::cli::Command*, CLI::App*>> subcommands;
  bool json = false;
  for (const std::unique_ptr<fringe::cli::Command>& command : commands) {
    CLI::App* sub = command->Add(app);
    sub->add_flag("--json", json, "print the full JSON summary");
    subcommands.emplace_back(command.get(), sub);
  }

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }

  fringe::cli::CommandContext context;
  context.progress = quiet ? fringe::ProgressCallback{} : fringe::MakeTerminalProgressBar();
  context.json = json;
  try {
    for (const auto& [command, sub] : subcommands) {
      if (*sub) return command->Run(context);
    }
  } catch (const fringe::Error& e) {
    std::fprintf(stderr, "fringe: error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fringe: internal error: %s\n", e.what());
    return 3;
  }
  return 0;
}
