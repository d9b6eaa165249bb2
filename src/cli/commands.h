// The cml subcommands. Each Add*Command registers its flags on the app and a callback
// that parses them into the library's options, calls the library and writes the result.
// Errors propagate as exceptions; main() reports them on stderr with a non-zero exit.
#pragma once

#include <CLI/CLI.hpp>

namespace cml::cli {

void AddFitCommand(CLI::App& app);
void AddPathCommand(CLI::App& app);
void AddInspectCommand(CLI::App& app);
void AddPredictCommand(CLI::App& app);
#ifdef CML_WITH_SIM
void AddExploreCommand(CLI::App& app);
void AddRampCommand(CLI::App& app);
void AddReproduceCommand(CLI::App& app);
#endif

}  // namespace cml::cli
