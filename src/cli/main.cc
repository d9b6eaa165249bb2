// cml: control model learning from the command line. The learning commands run here; the
// simulation commands in the helper program cml-sim (sim_commands.h), which this one runs
// in its place with the same arguments.
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <string>

#include "commands.h"
#include "sim_commands.h"

namespace {

#ifdef CML_WITH_SIM
// cml-sim beside this program (a build tree), else where it is installed relative to it.
std::filesystem::path SimHelper() {
  std::error_code error;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", error);
  std::filesystem::path beside = self.parent_path() / "cml-sim";
  if (std::filesystem::exists(beside, error)) return beside;
  return (self.parent_path() / CML_SIM_HELPER_INSTALLED).lexically_normal();
}

// Replaces this process by cml-sim with the same arguments; returns only on failure.
int RunSimHelper(char** argv) {
  const std::filesystem::path helper = SimHelper();
  ::execv(helper.c_str(), argv);
  std::cerr << "cml: error: cannot run the simulation commands: " << helper.string() << ": "
            << std::strerror(errno) << "\n";
  return 1;
}
#endif

}  // namespace

int main(int argc, char** argv) try {
#ifdef CML_WITH_SIM
  if (argc > 1 && !cml::cli::SimCommandDescription(argv[1]).empty()) return RunSimHelper(argv);
#endif
  CLI::App app{"cml: learn sparse forward models of a robot's dynamics and control with them"};
  app.require_subcommand(1);
  app.set_version_flag("--version", cml::cli::kVersion);
  cml::cli::AddFitCommand(app);
  cml::cli::AddStatsCommand(app);
  cml::cli::AddPathCommand(app);
  cml::cli::AddInspectCommand(app);
  cml::cli::AddPredictCommand(app);
#ifdef CML_WITH_SIM
  // Listed in --help; never parsed here.
  for (const auto& command : cml::cli::kSimCommands) {
    app.add_subcommand(std::string(command.name), std::string(command.description));
  }
#endif
  return cml::cli::Run(app, argc, argv);
} catch (...) {
  return cml::cli::ReportUncaught();
}
