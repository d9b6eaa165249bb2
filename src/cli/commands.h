// The cml subcommands. Each Add*Command registers its flags on the app and a callback
// that parses them into the library's options, calls the library and writes the result.
// Errors propagate as exceptions; Run() reports them on stderr with a non-zero exit.
#pragma once

#include <CLI/CLI.hpp>
#include <string>

namespace cml::cli {

// Parses argv and runs the chosen command: exit code 0, 1 for bad input (a cml::Error),
// 2 for usage errors, 3 for internal errors.
int Run(CLI::App& app, int argc, char** argv);

// For main's catch-all around the set-up of the app (before Run): reports the exception in
// flight as an internal error and returns its exit code, 3.
int ReportUncaught() noexcept;

// What --version prints, in cml and cml-sim alike.
inline constexpr const char* kVersion = "cml 0.1.0";

void AddFitCommand(CLI::App& app);
void AddStatsCommand(CLI::App& app);
void AddPathCommand(CLI::App& app);
void AddInspectCommand(CLI::App& app);
void AddPredictCommand(CLI::App& app);
// The simulation commands, in cml-sim (sim_commands.h).
void AddExploreCommand(CLI::App& app);
void AddRunCommand(CLI::App& app);
void AddPlantCommand(CLI::App& app);
void AddRampCommand(CLI::App& app);
void AddReproduceCommand(CLI::App& app);
void AddStudyCommand(CLI::App& app);
// A study file, or the name of one in the source tree's studies/ (cml study, cml compare).
std::string FindStudy(const std::string& name);
void AddCompareCommand(CLI::App& app);

}  // namespace cml::cli
