// The command table: the one place that lists the `fringe` subcommands, in help order.
#include "command.h"

namespace fringe::cli {

std::vector<std::unique_ptr<Command>> MakeCommands() {
  std::vector<std::unique_ptr<Command>> commands;
  commands.push_back(MakePatternsCommand());
  commands.push_back(MakeSimulateCommand());
  commands.push_back(MakeReconstructCommand());
  commands.push_back(MakeMeshCommand());
  commands.push_back(MakeRegisterCommand());
  commands.push_back(MakeMergeCommand());
  commands.push_back(MakeScan360Command());
  commands.push_back(MakeIosCommand());
  commands.push_back(MakeEvaluateCommand());
  commands.push_back(MakeAcceptanceCommand());
  commands.push_back(MakeCalibrateCommand());
  commands.push_back(MakeCalibrateGammaCommand());
  commands.push_back(MakeCalibrateReferencePlaneCommand());
  commands.push_back(MakeDemoCommand());
  commands.push_back(MakeMethodsCommand());
  return commands;
}

}  // namespace fringe::cli
