// cml fit's flags and its fit from statistics, shared by `cml fit`, `cml stats` and the MPI
// driver `cml-mpi fit` (src/mpi), so that the three read the same flags the same way.
#pragma once

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "cml/basis_growth.h"
#include "cml/fit.h"
#include "cml/io/statistics_file.h"
#include "cml/io/transitions.h"

namespace cml::cli {

struct FitCommandOptions {
  std::vector<std::string> data;   // logs (glob patterns expanded by ExpandLogs)
  std::vector<std::string> stats;  // statistics files (cml fit --stats)
  std::string out;
  io::TransitionSpec spec;
  std::string method = "lasso";
  int degree = 2;
  std::string basis;  // the library's specification; empty: poly:<degree>
  bool grow = false;
  GrowthOptions growth;
  std::string criterion = "bic";
  std::string path_stop = "auto";
  int threads = 0;
  std::vector<std::string> lwpr;  // name=value items
  std::uint64_t seed = 1;
  bool no_standardize = false;
  bool keep_constant_inputs = false;
  std::string target_mode = "next";
  std::vector<std::string> action_kinds = {"velocity"};
  std::string save_stats;  // the statistics file to write beside the model; empty: none
  bool quiet = false;
  // The options given on the command line, for the checks that depend on --method.
  std::vector<std::pair<std::string, const CLI::Option*>> given;
};

// The method name of LWPR (cml fit --method lwpr), which fits from rows, not statistics.
inline constexpr const char* kLwprMethod = "lwpr";

// Throws cml::Error for flags that do not go together (a flag of another --method, --basis
// with --degree).
void CheckFlagsOfMethod(const FitCommandOptions& o);

// Registers cml fit's flags on cmd (--stats only when with_stats).
void AddFitFlags(CLI::App* cmd, FitCommandOptions& o, bool with_stats);

// The arguments of --data with glob patterns ("logs/*.csv", quoted so that the shell leaves
// them) expanded, in sorted order; a name without a pattern character stays as it is. Throws
// cml::Error for a pattern that matches no file.
std::vector<std::string> ExpandLogs(const std::vector<std::string>& args);

// The builder's options of the flags (--method lasso or ridge), checked; action kinds for
// num_actions actions.
FitOptions FitOptionsOf(const FitCommandOptions& o, std::size_t num_actions);

// What was read to make the statistics, for the summary.
struct ReadTotals {
  std::string label;  // "log.csv", "3 logs", "2 statistics files"
  io::TransitionStats read;
  FitTiming timing;  // read, features, gram
};

// Fits from statistics (merged from logs or files) and writes the model (and --save-stats:
// the model's own inputs and outputs); prints the summary unless --quiet. restrict: take the
// --state, --action, --targets given out of the statistics (cml fit --stats).
void FitFromStatistics(const FitCommandOptions& o, io::StatisticsFile statistics,
                       const ReadTotals& totals, bool restrict,
                       std::chrono::steady_clock::time_point start);

}  // namespace cml::cli
