// The interface of a `fringe` subcommand and the command table (commands.cc): main.cc adds
// every command to the CLI and runs the one the user chose.
#pragma once

#include "fringe/core/progress.h"

#include <CLI/CLI.hpp>

#include <memory>
#include <vector>

namespace fringe::cli {

/// What every command gets from main.cc besides its own flags.
struct CommandContext {
  ProgressCallback progress;  ///< empty with -q/--quiet.
  bool json = false;          ///< --json: print the full JSON summary.
};

/// One subcommand: its flags bind to members of the command, Run turns them into a job.
class Command {
 public:
  virtual ~Command() = default;
  /// The subcommand's name on the command line ("reconstruct").
  virtual const char* name() const = 0;
  /// Adds the subcommand and its flags to `app` (flags bind to members of the command).
  virtual CLI::App* Add(CLI::App& app) = 0;
  /// Runs after parsing when this subcommand was chosen; returns the exit code. Errors throw
  /// fringe::Error.
  virtual int Run(const CommandContext& context) = 0;
};

std::unique_ptr<Command> MakePatternsCommand();
std::unique_ptr<Command> MakeSimulateCommand();
std::unique_ptr<Command> MakeReconstructCommand();
std::unique_ptr<Command> MakeMeshCommand();
std::unique_ptr<Command> MakeRegisterCommand();
std::unique_ptr<Command> MakeMergeCommand();
std::unique_ptr<Command> MakeScan360Command();
std::unique_ptr<Command> MakeIosCommand();
std::unique_ptr<Command> MakeEvaluateCommand();
std::unique_ptr<Command> MakeAcceptanceCommand();
std::unique_ptr<Command> MakeCalibrateCommand();
std::unique_ptr<Command> MakeCalibrateGammaCommand();
std::unique_ptr<Command> MakeCalibrateReferencePlaneCommand();
std::unique_ptr<Command> MakeDemoCommand();
std::unique_ptr<Command> MakeMethodsCommand();

/// The command table, in help order.
std::vector<std::unique_ptr<Command>> MakeCommands();

}  // namespace fringe::cli
