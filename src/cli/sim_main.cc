// cml-sim: the simulation commands of cml (sim_commands.h), which `cml <command>` runs.
#include "commands.h"

int main(int argc, char** argv) try {
  CLI::App app{"cml: the simulation commands (run them as cml <command>)", "cml"};
  app.require_subcommand(1);
  app.set_version_flag("--version", cml::cli::kVersion);
  cml::cli::AddExploreCommand(app);
  cml::cli::AddRunCommand(app);
  cml::cli::AddPlantCommand(app);
  cml::cli::AddRampCommand(app);
  cml::cli::AddReproduceCommand(app);
  cml::cli::AddStudyCommand(app);
  cml::cli::AddCompareCommand(app);
  return cml::cli::Run(app, argc, argv);
} catch (...) {
  return cml::cli::ReportUncaught();
}
