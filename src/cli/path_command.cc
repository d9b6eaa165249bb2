// cml path: the whole LARS-lasso path of one output, written as JSON.
#include <algorithm>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "cli_util.h"
#include "cml/error.h"
#include "cml/fit.h"
#include "cml/io/atomic_file.h"
#include "cml/io/path_json.h"
#include "cml/io/transitions.h"
#include "commands.h"

namespace cml::cli {
namespace {

struct PathCommandOptions {
  std::string data;
  std::string out;
  std::vector<std::string> features;
  std::string target;
  int degree = 2;
  std::string basis;  // the library's specification; empty: poly:<degree>
  bool no_standardize = false;
  bool quiet = false;
};

void RunPath(const PathCommandOptions& o) {
  // Fail on an unwritable output, or one that is the data, before reading anything.
  io::CheckOutputPath(o.out, {o.data});
  FitOptions options;
  options.degree = o.degree;
  options.basis = o.basis;
  options.standardize = !o.no_standardize;
  options.Validate();

  // The raw feature columns are the inputs; the target is a column of the same row.
  io::TransitionSpec spec;
  spec.state = o.features;
  spec.targets = {o.target};
  ModelBuilder builder(spec.state, {}, spec.targets, options);
  ReadProgress progress(o.data, !o.quiet);
  const io::TransitionStats stats = io::AddTransitions(
      o.data, spec, builder,
      [&](std::uint64_t bytes, std::uint64_t total) { progress.Update(bytes, total); });
  progress.Finish();
  // Its errors (too few samples, every input constant) name the file they came from.
  const OutputPath path = [&] {
    try {
      return builder.Path(0);
    } catch (const Error& e) {
      throw Error(Where(o.data) + ": " + e.what());
    }
  }();

  io::SavePath(path, o.out);
  if (o.quiet) return;

  // Summary: size of the path, how it ended, the set-aside inputs and features.
  const std::string library =
      o.basis.empty() ? "degree " + std::to_string(o.degree) : "basis " + Quoted(o.basis);
  std::printf("cml path: %s: %s; target %s; %s: %s\n", o.data.c_str(),
              Plural(stats.rows, "row").c_str(), o.target.c_str(), library.c_str(),
              Plural(static_cast<long>(path.features.size()), "feature").c_str());
  std::vector<std::string> names;
  for (const auto& in : path.dropped) names.push_back(in.name + " (" + in.reason + ")");
  std::printf("dropped inputs: %s\n", JoinNames(names).c_str());
  names.clear();
  for (const auto& s : path.path.set_aside)
    names.push_back(path.features[s.feature] + " (" + s.reason + ")");
  std::printf("set-aside features: %s\n", JoinNames(names).c_str());
  const LarsKnot& last = path.path.knots.back();
  std::printf("%zu knots, %zu events, ended: %s; last knot: alpha %.6g, %d nonzero, rss %.6g\n",
              path.path.knots.size(), path.path.events.size(), ToString(path.path.termination),
              last.alpha, last.df, last.rss);
  std::printf("wrote %s\n", o.out.c_str());
}

}  // namespace

void AddPathCommand(CLI::App& app) {
  auto o = std::make_shared<PathCommandOptions>();
  CLI::App* cmd = app.add_subcommand(
      "path", "Write the whole LARS-lasso path of one target column regressed on features");
  cmd->add_option("--data", o->data, "CSV file (header of column names)")->required();
  cmd->add_option(
         "--features", o->features,
         "Input columns, comma separated; expanded by the polynomial basis of --degree or the "
         "library of --basis")
      ->required()
      ->delimiter(',')
      ->transform(TrimmedItems());
  cmd->add_option("--target", o->target, "Target column (same row)")->required();
  CLI::Option* degree =
      cmd->add_option("--degree", o->degree, "Polynomial degree (1: the columns themselves)")
          ->capture_default_str()
          ->check(CLI::PositiveNumber);
  cmd->add_option("--basis", o->basis,
                  "Feature library, as cml fit --basis (default poly:D with D from --degree)")
      ->excludes(degree);
  cmd->add_flag("--no-standardize", o->no_standardize,
                "Do not standardize the feature columns before LARS");
  cmd->add_option("--out", o->out, "Path JSON file to write")->required();
  cmd->add_flag("--quiet,-q", o->quiet, "Print nothing on success");
  cmd->callback([o] { RunPath(*o); });
}

}  // namespace cml::cli
