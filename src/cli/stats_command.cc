// cml stats: the sufficient statistics of logs, written as a statistics file
// (docs/file-formats.md) for a later `cml fit --stats`: every input kept, so that logs in
// which different inputs are constant merge, and the fit of the merged files sets aside
// what is constant over all of them.
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "cli_util.h"
#include "cml/error.h"
#include "cml/fit.h"
#include "cml/io/atomic_file.h"
#include "cml/io/statistics_file.h"
#include "cml/io/transitions.h"
#include "commands.h"
#include "fit_command.h"

namespace cml::cli {
namespace {

struct StatsCommandOptions {
  std::vector<std::string> data;
  io::TransitionSpec spec;
  int degree = 2;
  std::string basis;
  std::string target_mode = "next";
  std::string out;
  bool text = false;
  bool quiet = false;
  const CLI::Option* degree_option = nullptr;
  const CLI::Option* basis_option = nullptr;
};

void RunStats(const StatsCommandOptions& o) {
  const auto start = std::chrono::steady_clock::now();
  if (o.degree_option->count() > 0 && o.basis_option->count() > 0) {
    throw Error("--basis and --degree: give one of them (--degree D is --basis poly:D)");
  }
  const std::vector<std::string> logs = ExpandLogs(o.data);
  io::CheckOutputPath(o.out, logs);
  FitOptions options;
  options.degree = o.degree;
  options.basis = o.basis;
  options.target_mode = ParseTargetMode(o.target_mode);
  options.Validate();

  // Each log's statistics, merged in the order given.
  io::StatisticsFile merged;
  io::TransitionStats read;
  for (std::size_t i = 0; i < logs.size(); ++i) {
    ReadProgress progress(logs[i], !o.quiet);
    io::LogStatistics part = io::ReadLogStatistics(
        logs[i], o.spec, options,
        [&](std::uint64_t bytes, std::uint64_t total) { progress.Update(bytes, total); });
    read.rows += part.read.rows;
    read.transitions += part.read.transitions;
    if (i == 0) {
      merged = std::move(part.file);
    } else {
      io::MergeStatistics(merged, logs.front(), part.file, logs[i]);
    }
  }
  const double seconds = SecondsSince(start);
  const auto write_start = std::chrono::steady_clock::now();
  io::SaveStatistics(merged, o.out,
                     o.text ? io::StatisticsEncoding::kJson : io::StatisticsEncoding::kBinary);
  if (o.quiet) return;
  // The inputs constant in these rows: kept, for the fit of merged files to decide.
  std::vector<std::string> inputs = merged.state, constant;
  inputs.insert(inputs.end(), merged.action.begin(), merged.action.end());
  for (std::size_t j = 0; j < inputs.size(); ++j) {
    const auto e = static_cast<Eigen::Index>(j);
    if (merged.input_min[e] == merged.input_max[e]) constant.push_back(inputs[j]);
  }
  const std::string label =
      logs.size() == 1 ? logs.front() : Plural(static_cast<long>(logs.size()), "log");
  std::printf("cml stats: %s: %s, %s\n", label.c_str(), Plural(read.rows, "row").c_str(),
              Plural(read.transitions, "transition").c_str());
  std::printf(
      "inputs: %zu state, %zu action (constant here, kept: %s); library %s: %zu features; "
      "%zu targets, target %s\n",
      merged.state.size(), merged.action.size(), JoinNames(constant).c_str(), merged.basis.c_str(),
      merged.features.size(), merged.targets.size(), ToString(merged.target_mode));
  std::printf("timing (s): read and statistics %.4f, write %.4f\n", seconds,
              SecondsSince(write_start));
  std::printf("wrote %s (statistics version %d)\n", o.out.c_str(),
              o.text ? io::kStatisticsVersion : io::kStatisticsBinaryVersion);
}

}  // namespace

void AddStatsCommand(CLI::App& app) {
  auto o = std::make_shared<StatsCommandOptions>();
  CLI::App* cmd = app.add_subcommand(
      "stats",
      "Write the sufficient statistics of CSV logs (every input, constant ones included) as a "
      "statistics file, for cml fit --stats A.stats B.stats ...");
  cmd->add_option("--data", o->data,
                  "Log CSV files, or glob patterns in quotes; several are merged into one file")
      ->required();
  cmd->add_option("--state", o->spec.state, "State columns, comma separated")
      ->required()
      ->delimiter(',')
      ->transform(TrimmedItems());
  cmd->add_option("--action", o->spec.action, "Action columns, comma separated")
      ->delimiter(',')
      ->transform(TrimmedItems());
  cmd->add_option("--targets", o->spec.targets,
                  "Output columns of the same row (default: the next values of the state)")
      ->delimiter(',')
      ->transform(TrimmedItems());
  o->degree_option = cmd->add_option("--degree", o->degree, "Polynomial degree of the features")
                         ->capture_default_str()
                         ->check(CLI::PositiveNumber);
  o->basis_option = cmd->add_option("--basis", o->basis,
                                    "Feature library, as cml fit --basis; default poly:D with D "
                                    "from --degree");
  cmd->add_option("--target-mode", o->target_mode,
                  "next: statistics of s_{t+1}; delta: of s_{t+1} - s_t")
      ->capture_default_str()
      ->check(CLI::IsMember(TargetModeNames()));
  cmd->add_option("--gap-ratio", o->spec.gap_ratio,
                  "A step of t longer than this times the nominal step splits the episode "
                  "(as cml fit); 0: no split")
      ->capture_default_str();
  cmd->add_option("--out", o->out, "Statistics file to write")->required();
  cmd->add_flag("--text", o->text,
                "Write version 1 (all JSON text) instead of version 2 (a JSON header line and "
                "little-endian doubles: a third of the size, bit for bit)");
  cmd->add_flag("--quiet,-q", o->quiet, "Print nothing on success");
  cmd->callback([o] { RunStats(*o); });
}

}  // namespace cml::cli
