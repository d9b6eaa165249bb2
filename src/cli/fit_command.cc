// cml fit: learn a forward model from logs, or from statistics files (cml stats), and write
// it as JSON: the sparse polynomial model of the lasso (the paper's, the default), ridge on
// the same features, or LWPR (one log).
#include "fit_command.h"

#include <glob.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "cli_util.h"
#include "cml/basis_growth.h"
#include "cml/error.h"
#include "cml/fit.h"
#include "cml/io/atomic_file.h"
#include "cml/io/model_json.h"
#include "cml/io/statistics_file.h"
#include "cml/io/transitions.h"
#include "cml/lwpr.h"
#include "commands.h"

namespace cml::cli {
namespace {

// The method names `cml fit` accepts: the builder's, then LWPR.
std::vector<std::string> MethodNames() {
  std::vector<std::string> names = FitMethodNames();
  names.emplace_back(kLwprMethod);
  return names;
}

}  // namespace

// Which flags apply to which methods: a flag given with another method is an error that
// names both.
void CheckFlagsOfMethod(const FitCommandOptions& o) {
  const bool lwpr = o.method == kLwprMethod;
  const auto given = [&](const char* name) {
    for (const auto& [flag, option] : o.given) {
      if (flag == name && option->count() > 0) return true;
    }
    return false;
  };
  if (given("--basis") && given("--degree")) {
    throw Error("--basis and --degree: give one of them (--degree D is --basis poly:D)");
  }
  for (const auto& [flag, option] : o.given) {
    if (option->count() == 0) continue;
    const char* applies_to = nullptr;
    if ((flag == "--criterion" || flag == "--grow") && o.method != "lasso") {
      applies_to = "--method lasso";
    }
    if ((flag == "--grow-rounds" || flag == "--grow-per-round" || flag == "--grow-max-features") &&
        !o.grow) {
      applies_to = "--grow";
    }
    if ((flag == "--lwpr" || flag == "--seed") && !lwpr) applies_to = "--method lwpr";
    if (flag == "--save-stats" && (lwpr || o.grow)) {
      applies_to = "--method lasso and ridge without --grow";
    }
    if ((flag == "--degree" || flag == "--basis" || flag == "--no-standardize" ||
         flag == "--keep-constant-inputs" || flag == "--target-mode") &&
        lwpr) {
      applies_to = "--method lasso and ridge";
    }
    if (applies_to != nullptr) {
      throw Error(flag + " applies to " + applies_to + " only, not to --method " + o.method);
    }
  }
}

namespace {

// LWPR's parameters as --lwpr gives them, and the fit's own: epochs, and norm_in either
// each input's range in the log (the reference's advice: the expected range) or one number.
struct LwprSettings {
  LwprOptions options;
  int epochs = 1;
  bool norm_in_range = true;
  double norm_in = 1.0;
};

// One --lwpr name and how its value is set (booleans take 0 or 1).
struct LwprParameter {
  const char* name;
  std::function<void(LwprSettings&, double)> set;
  bool boolean = false;
};
const std::vector<LwprParameter>& LwprParameters() {
  static const std::vector<LwprParameter> parameters = {
      {"init_D", [](LwprSettings& s, double v) { s.options.init_D.setConstant(1, 1, v); }},
      {"init_alpha", [](LwprSettings& s, double v) { s.options.init_alpha.setConstant(1, 1, v); }},
      {"penalty", [](LwprSettings& s, double v) { s.options.penalty = v; }},
      {"w_gen", [](LwprSettings& s, double v) { s.options.w_gen = v; }},
      {"w_prune", [](LwprSettings& s, double v) { s.options.w_prune = v; }},
      {"prune_wider", [](LwprSettings& s, double v) { s.options.prune_wider = v != 0.0; }, true},
      {"init_lambda", [](LwprSettings& s, double v) { s.options.init_lambda = v; }},
      {"final_lambda", [](LwprSettings& s, double v) { s.options.final_lambda = v; }},
      {"tau_lambda", [](LwprSettings& s, double v) { s.options.tau_lambda = v; }},
      {"init_S2", [](LwprSettings& s, double v) { s.options.init_S2 = v; }},
      {"add_threshold", [](LwprSettings& s, double v) { s.options.add_threshold = v; }},
      {"update_D", [](LwprSettings& s, double v) { s.options.update_D = v != 0.0; }, true},
      {"diag_only", [](LwprSettings& s, double v) { s.options.diag_only = v != 0.0; }, true},
      {"meta", [](LwprSettings& s, double v) { s.options.meta = v != 0.0; }, true},
      {"meta_rate", [](LwprSettings& s, double v) { s.options.meta_rate = v; }},
      {"cutoff", [](LwprSettings& s, double v) { s.options.cutoff = v; }},
      {"max_fields", [](LwprSettings& s, double v) { s.options.max_fields = static_cast<int>(v); }},
      {"norm_in",
       [](LwprSettings& s, double v) {
         s.norm_in_range = false;
         s.norm_in = v;
       }},
      {"epochs", [](LwprSettings& s, double v) { s.epochs = static_cast<int>(v); }},
  };
  return parameters;
}

std::vector<std::string> LwprParameterNames() {
  std::vector<std::string> names;
  for (const LwprParameter& p : LwprParameters()) names.emplace_back(p.name);
  return names;
}

// The settings of name=value items. Throws cml::Error for an item that is not name=value,
// an unknown name (listing the known ones), a value that is not a number, a boolean other
// than 0 or 1, epochs or max_fields that are not a whole number >= 1; the learner checks the
// ranges.
LwprSettings ParseLwprSettings(const std::vector<std::string>& items) {
  LwprSettings settings;
  for (const std::string& item : items) {
    const std::size_t eq = item.find('=');
    if (eq == std::string::npos || eq == 0) {
      throw Error("--lwpr: expected name=value, got " + Quoted(item));
    }
    const std::string name = item.substr(0, eq), text = item.substr(eq + 1);
    const auto& parameters = LwprParameters();
    const auto it = std::find_if(parameters.begin(), parameters.end(),
                                 [&](const LwprParameter& p) { return name == p.name; });
    if (it == parameters.end()) {
      throw Error("--lwpr: unknown parameter " + Quoted(name) +
                  "; known: " + JoinNames(LwprParameterNames()));
    }
    if (name == "norm_in" && text == "range") {
      settings.norm_in_range = true;
      continue;
    }
    char* end = nullptr;
    const double value = std::strtod(text.c_str(), &end);
    if (text.empty() || *end != '\0' || !std::isfinite(value)) {
      throw Error("--lwpr: " + name + ": expected a number, got " + Quoted(text));
    }
    if (it->boolean && value != 0.0 && value != 1.0) {
      throw Error("--lwpr: " + name + ": expected 0 or 1, got " + Quoted(text));
    }
    const bool whole = name == "epochs" || name == "max_fields";
    if (whole && !(value >= 1.0 && value == std::floor(value) && value <= 1e9)) {
      throw Error("--lwpr: " + name + ": expected a whole number >= 1, got " + Quoted(text));
    }
    if (name == "norm_in" && !(value > 0.0)) {
      throw Error("--lwpr: norm_in: expected range or a number > 0, got " + Quoted(text));
    }
    it->set(settings, value);
  }
  return settings;
}

// One kind per action column, or one for all of them.
std::vector<ActionKind> ActionKinds(const FitCommandOptions& o, std::size_t n) {
  if (o.action_kinds.size() != 1 && o.action_kinds.size() != n) {
    throw Error("--action-kinds: expected one kind, or one per --action column (" +
                std::to_string(n) + "), got " + std::to_string(o.action_kinds.size()));
  }
  std::vector<ActionKind> kinds;
  try {
    for (std::size_t i = 0; i < n; ++i) {
      kinds.push_back(ParseActionKind(o.action_kinds[o.action_kinds.size() == 1 ? 0 : i]));
    }
  } catch (const Error& e) {
    throw Error(std::string("--action-kinds: ") + e.what());
  }
  return kinds;
}

void PrintSummary(const FitCommandOptions& o, const std::string& label,
                  const io::TransitionStats& stats, const FeatureModel& model,
                  const FitSummary& fit) {
  const FeatureModelData& d = model.data();
  // Statistics files hold transitions, not rows.
  if (stats.rows > 0) {
    std::printf("cml fit: %s: %s, %s", label.c_str(), Plural(stats.rows, "row").c_str(),
                Plural(stats.transitions, "transition").c_str());
  } else {
    std::printf("cml fit: %s: %s", label.c_str(), Plural(stats.transitions, "transition").c_str());
  }
  if (stats.episodes > 0) std::printf(" in %s", Plural(stats.episodes, "episode").c_str());
  std::printf("\n");
  const io::TimeSteps& time = stats.time;
  if (time.measured) {
    std::printf("time step %.6g s (%.6g to %.6g, sd %.2g)", time.nominal, time.min, time.max,
                time.sd);
  }
  if (time.gaps > 0) {
    std::printf(
        "%sgaps in t: %ld, each splits its episode (longest %.6g s, the first ends on "
        "line %ld)",
        time.measured ? "; " : "", time.gaps, time.longest_gap, time.first_gap_line);
  }
  if (time.measured || time.gaps > 0) std::printf("\n");
  const bool ridge = fit.method == FitMethod::kRidge;
  const std::string chosen_by = ridge ? std::string("ridge, penalty by GCV")
                                      : std::string("criterion ") + ToString(fit.criterion);
  const std::string library =
      d.degree > 0 ? "degree " + std::to_string(d.degree) : "basis " + Quoted(d.basis);
  std::printf("inputs: %d state, %d action; %s: %d features; %s%s; target %s\n", model.num_state(),
              model.num_action(), library.c_str(), model.num_features(), chosen_by.c_str(),
              fit.standardize ? "" : " (not standardized)", ToString(d.target_mode));
  std::vector<std::string> dropped;
  for (const auto& in : fit.dropped) dropped.push_back(in.name + " (" + in.reason + ")");
  std::printf("dropped inputs: %s\n", JoinNames(dropped).c_str());

  // One line per output: selected features, criterion at the chosen knot, R^2; for ridge
  // the penalty, its degrees of freedom and GCV value.
  if (ridge) {
    std::printf("%-24s %12s %12s %18s %12s\n", "output", "alpha", "df", "GCV", "R^2");
    for (const OutputFit& out : fit.outputs) {
      std::printf("%-24s %12.4g %12.4g %18.6g %12.6f\n", out.target.c_str(), out.alpha, out.df,
                  out.criterion_value, out.r2);
    }
  } else {
    std::printf("%-24s %12s %18s %12s\n", "output", "selected", "criterion", "R^2");
  }
  for (int i = 0; i < (ridge ? 0 : model.num_outputs()); ++i) {
    const OutputFit& out = fit.outputs[i];
    const std::string selected =
        std::to_string(d.outputs[i].selected.size()) + " / " + std::to_string(model.num_features());
    std::printf("%-24s %12s %18.6g %12.6f\n", out.target.c_str(), selected.c_str(),
                out.criterion_value, out.r2);
  }
  const FitTiming& t = fit.timing;
  if (!fit.growth.empty()) {
    std::printf("grown in %zu rounds (stopped: %s):\n", fit.growth.size() - 1,
                fit.growth_stop.c_str());
    std::printf("%6s %9s %11s %6s %18s %5s %9s\n", "round", "features", "candidates", "added",
                "criterion", "kept", "time (s)");
    for (std::size_t r = 0; r < fit.growth.size(); ++r) {
      const GrowthRound& g = fit.growth[r];
      std::printf("%6zu %9d %11d %6d %18.6g %5s %9.4f\n", r, g.features, g.candidates, g.added,
                  g.criterion, g.accepted ? "yes" : "no", g.seconds);
    }
  }
  std::printf("timing (s): read %.4f, features %.4f, gram %.4f, paths %.4f, total %.4f\n", t.read,
              t.features, t.gram, t.paths, t.total);
  std::printf("wrote %s\n", o.out.c_str());
}

// The fit; its errors (too few samples, every input constant) name the log they came from.
FeatureModel FitNamingTheLog(const ModelBuilder& builder, const std::string& log, FitSummary& fit) {
  try {
    return builder.Fit(&fit);
  } catch (const Error& e) {
    throw Error(Where(log) + ": " + e.what());
  }
}

// The machine's physical memory (0 where unknown): a fit may not need more.
std::uint64_t PhysicalMemory() {
  const long pages = sysconf(_SC_PHYS_PAGES), page_size = sysconf(_SC_PAGESIZE);
  if (pages <= 0 || page_size <= 0) return 0;
  return static_cast<std::uint64_t>(pages) * static_cast<std::uint64_t>(page_size);
}

// Every transition of the log, in blocks appended to Z and Y (sized to the inputs and
// targets, no rows), with the read's progress unless quiet.
io::TransitionStats ReadAllTransitions(const FitCommandOptions& o, const std::string& log,
                                       Eigen::MatrixXd& Z, Eigen::MatrixXd& Y) {
  ReadProgress progress(log, !o.quiet);
  io::TransitionStats stats = io::ReadTransitions(
      log, o.spec,
      [&](const Eigen::Ref<const Eigen::MatrixXd>& z, const Eigen::Ref<const Eigen::MatrixXd>& y) {
        const Eigen::Index rows = Z.rows();
        Z.conservativeResize(rows + z.rows(), Eigen::NoChange);
        Y.conservativeResize(rows + y.rows(), Eigen::NoChange);
        Z.bottomRows(z.rows()) = z;
        Y.bottomRows(y.rows()) = y;
      },
      [&](std::uint64_t bytes, std::uint64_t total) { progress.Update(bytes, total); });
  progress.Finish();
  return stats;
}

// LWPR on the log's transitions, kept in memory (LWPR learns from samples, not moments).
void RunLwprFit(const FitCommandOptions& o, std::chrono::steady_clock::time_point start) {
  const LwprSettings settings = ParseLwprSettings(o.lwpr);
  const std::vector<ActionKind> kinds = ActionKinds(o, o.spec.action.size());
  const std::vector<std::string> targets = o.spec.TargetNames();
  const int n_z = static_cast<int>(o.spec.state.size() + o.spec.action.size());
  const int n_y = static_cast<int>(targets.size());
  LwprOptions options = settings.options;
  // The parameters' ranges before reading anything.
  try {
    options.Validate(n_z, n_y);
  } catch (const Error& e) {
    throw Error(std::string("--lwpr: ") + e.what());
  }

  const std::string& log = o.data.front();
  Eigen::MatrixXd Z(0, n_z), Y(0, n_y);
  const io::TransitionStats stats = ReadAllTransitions(o, log, Z, Y);

  // Inputs normalized by their range in the log (1 where an input is constant), or one scale.
  const Eigen::VectorXd range = Z.colwise().maxCoeff() - Z.colwise().minCoeff();
  options.norm_in = settings.norm_in_range
                        ? Eigen::VectorXd((range.array() > 0.0).select(range, 1.0))
                        : Eigen::VectorXd::Constant(n_z, settings.norm_in);
  const auto fit_start = std::chrono::steady_clock::now();
  Lwpr lwpr(n_z, n_y, options);
  const LwprFitSummary fit = lwpr.Fit(Z, Y, settings.epochs, o.seed);
  const double fit_seconds = SecondsSince(fit_start);
  const LwprModel model = MakeLwprModel({o.spec.state, o.spec.action, kinds, targets, {}, {}, {}},
                                        std::move(lwpr), Z, Y);
  io::SaveModel(model, o.out);
  if (o.quiet) return;
  std::printf("cml fit: %s: %s, %s\n", log.c_str(), Plural(stats.rows, "row").c_str(),
              Plural(stats.transitions, "transition").c_str());
  std::printf("lwpr: %d inputs, %d outputs; %s (seed %llu), %ld updates; training nMSE %.4g\n", n_z,
              n_y, Plural(settings.epochs, "epoch").c_str(),
              static_cast<unsigned long long>(o.seed), fit.updates,
              fit.train_nmse.empty() ? 0.0 : fit.train_nmse.back());
  std::printf("%-24s %18s\n", "output", "receptive fields");
  for (int i = 0; i < n_y; ++i) std::printf("%-24s %18d\n", targets[i].c_str(), fit.fields[i]);
  std::printf("timing (s): fit %.4f, total %.4f\n", fit_seconds, SecondsSince(start));
  std::printf("wrote %s\n", o.out.c_str());
}

// Growing the library (basis_growth.h) on the log's transitions, kept in memory: each round
// reads the rows again.
void RunGrowFit(const FitCommandOptions& o, const FitOptions& options,
                std::chrono::steady_clock::time_point start) {
  const std::vector<std::string> targets = o.spec.TargetNames();
  const int n_z = static_cast<int>(o.spec.state.size() + o.spec.action.size());
  const std::string& log = o.data.front();
  Eigen::MatrixXd Z(0, n_z), Y(0, static_cast<Eigen::Index>(targets.size()));
  const io::TransitionStats stats = ReadAllTransitions(o, log, Z, Y);
  const double read = SecondsSince(start);
  GrowthResult grown = [&] {
    try {
      return GrowBasis(o.spec.state, o.spec.action, targets, Z, Y, options, o.growth);
    } catch (const BasisError&) {
      throw;
    } catch (const Error& e) {
      throw Error(Where(log) + ": " + e.what());
    }
  }();
  FitSummary& fit = grown.summary;
  fit.timing.read = read;
  fit.timing.total = SecondsSince(start);
  io::SaveModel(grown.model, o.out, &fit);
  if (!o.quiet) PrintSummary(o, log, stats, grown.model, fit);
}

// The one-log fit as it always ran: the log streamed into one builder.
void RunOneLogFit(const FitCommandOptions& o, const FitOptions& options,
                  std::chrono::steady_clock::time_point start) {
  const std::string& log = o.data.front();
  // Stream the log into the builder's sufficient statistics.
  ModelBuilder builder(o.spec.state, o.spec.action, o.spec.TargetNames(), options);
  ReadProgress progress(log, !o.quiet);
  const io::TransitionStats stats = io::AddTransitions(
      log, o.spec, builder,
      [&](std::uint64_t bytes, std::uint64_t total) { progress.Update(bytes, total); });
  progress.Finish();
  const double read_and_stats = SecondsSince(start);

  // Fit; reading time is the pass over the file less the builder's own work in it.
  FitSummary fit;
  const FeatureModel model = FitNamingTheLog(builder, log, fit);
  fit.timing.read = std::max(0.0, read_and_stats - fit.timing.features - fit.timing.gram);
  fit.timing.total = SecondsSince(start);
  io::SaveModel(model, o.out, &fit);
  // The statistics of the model's own inputs and outputs (constant inputs set aside).
  if (!o.save_stats.empty()) {
    io::SaveStatistics(io::Restrict(io::StatisticsOf(builder, log), model.state_names(),
                                    model.action_names(), model.output_names()),
                       o.save_stats);
  }
  if (!o.quiet) {
    PrintSummary(o, log, stats, model, fit);
    if (!o.save_stats.empty()) std::printf("wrote %s\n", o.save_stats.c_str());
  }
}

// Several logs: each log's statistics on its own, merged in the order given (as cml-mpi
// merges them, so that both give the same model bit for bit).
void RunLogsFit(const FitCommandOptions& o, const FitOptions& options,
                std::chrono::steady_clock::time_point start) {
  io::StatisticsFile merged;
  ReadTotals totals;
  totals.label = Plural(static_cast<long>(o.data.size()), "log");
  for (std::size_t i = 0; i < o.data.size(); ++i) {
    ReadProgress progress(o.data[i], !o.quiet);
    io::LogStatistics part = io::ReadLogStatistics(
        o.data[i], o.spec, options,
        [&](std::uint64_t bytes, std::uint64_t total) { progress.Update(bytes, total); });
    totals.read.rows += part.read.rows;
    totals.read.transitions += part.read.transitions;
    totals.read.episodes += part.read.episodes;
    totals.timing.read += part.timing.read;
    totals.timing.features += part.timing.features;
    totals.timing.gram += part.timing.gram;
    if (i == 0) {
      merged = std::move(part.file);
    } else {
      io::MergeStatistics(merged, o.data.front(), part.file, o.data[i]);
    }
  }
  FitFromStatistics(o, std::move(merged), totals, false, start);
}

// Statistics files, merged in the order given.
void RunStatsFit(const FitCommandOptions& o, std::chrono::steady_clock::time_point start) {
  io::StatisticsFile merged;
  ReadTotals totals;
  totals.label = Plural(static_cast<long>(o.stats.size()), "statistics file");
  if (o.stats.size() == 1) totals.label = o.stats.front();
  for (std::size_t i = 0; i < o.stats.size(); ++i) {
    io::StatisticsFile part = io::LoadStatistics(o.stats[i]);
    if (i == 0) {
      merged = std::move(part);
    } else {
      io::MergeStatistics(merged, o.stats.front(), part, o.stats[i]);
    }
  }
  totals.read.transitions = static_cast<long>(merged.statistics.count());
  totals.timing.read = SecondsSince(start);
  FitFromStatistics(o, std::move(merged), totals, true, start);
}

// Where the rows come from: logs (--data) or statistics files (--stats), one of them, and
// which flags go with which.
void CheckSources(const FitCommandOptions& o) {
  const bool logs = !o.data.empty(), files = !o.stats.empty();
  if (logs == files) {
    throw Error(logs ? "--data and --stats: give one of them (logs, or their statistics)"
                     : "--data or --stats: expected logs or statistics files to fit, got neither");
  }
  if (logs && o.spec.state.empty()) throw Error("--state: expected the state columns of --data");
  if ((o.method == kLwprMethod || o.grow) && (files || o.data.size() > 1)) {
    throw Error(std::string(o.grow ? "--grow" : "--method lwpr") +
                " fits one log: expected one --data file, got " +
                (files ? std::string("--stats") : std::to_string(o.data.size()) + " logs"));
  }
  if (files) {
    for (const auto& [flag, option] : o.given) {
      if (option->count() > 0 &&
          (flag == "--degree" || flag == "--basis" || flag == "--target-mode")) {
        throw Error(flag +
                    " does not apply to --stats: the library and target mode are the "
                    "statistics files' own");
      }
    }
  }
}

void RunFit(FitCommandOptions o) {
  const auto start = std::chrono::steady_clock::now();
  CheckFlagsOfMethod(o);
  o.data = ExpandLogs(o.data);
  CheckSources(o);
  // Fail on an unwritable output, or one that is an input, before reading anything.
  std::vector<std::string> inputs = o.data;
  inputs.insert(inputs.end(), o.stats.begin(), o.stats.end());
  io::CheckOutputPath(o.out, inputs);
  if (!o.save_stats.empty()) {
    if (o.save_stats == o.out) throw Error("--save-stats: expected a file other than --out");
    io::CheckOutputPath(o.save_stats, inputs);
  }
  if (o.method == kLwprMethod) {
    RunLwprFit(o, start);
    return;
  }
  if (!o.stats.empty()) {
    RunStatsFit(o, start);
    return;
  }
  const FitOptions options = FitOptionsOf(o, o.spec.action.size());
  if (o.grow) {
    o.growth.Validate();
    RunGrowFit(o, options, start);
  } else if (o.data.size() == 1) {
    RunOneLogFit(o, options, start);
  } else {
    RunLogsFit(o, options, start);
  }
}

}  // namespace

std::vector<std::string> ExpandLogs(const std::vector<std::string>& args) {
  std::vector<std::string> logs;
  for (const std::string& arg : args) {
    if (arg.find_first_of("*?[") == std::string::npos) {
      logs.push_back(arg);
      continue;
    }
    glob_t matches{};
    const int rc = ::glob(arg.c_str(), 0, nullptr, &matches);
    if (rc != 0) {
      ::globfree(&matches);
      throw Error("--data: no file matches " + Quoted(arg));
    }
    // glob sorts the names it finds.
    for (std::size_t i = 0; i < matches.gl_pathc; ++i) logs.emplace_back(matches.gl_pathv[i]);
    ::globfree(&matches);
  }
  return logs;
}

FitOptions FitOptionsOf(const FitCommandOptions& o, std::size_t num_actions) {
  FitOptions options;
  options.method = ParseFitMethod(o.method);
  options.degree = o.degree;
  options.basis = o.basis;
  options.criterion = ParseCriterion(o.criterion);
  options.path_stop = ParsePathStop(o.path_stop);
  options.threads = o.threads;
  options.standardize = !o.no_standardize;
  options.keep_constant_inputs = o.keep_constant_inputs;
  options.target_mode = ParseTargetMode(o.target_mode);
  options.action_kinds = ActionKinds(o, num_actions);
  options.memory_limit = PhysicalMemory();
  options.Validate();
  return options;
}

void FitFromStatistics(const FitCommandOptions& o, io::StatisticsFile statistics,
                       const ReadTotals& totals, bool restrict,
                       std::chrono::steady_clock::time_point start) {
  // Some of the files' inputs: the --state and --action given, their targets (--targets, or
  // the next values of the kept state).
  if (restrict && !o.spec.state.empty()) {
    std::vector<std::string> targets = o.spec.targets;
    if (targets.empty()) {
      for (const std::string& t : statistics.targets) {
        if (std::find(o.spec.state.begin(), o.spec.state.end(), t) != o.spec.state.end()) {
          targets.push_back(t);
        }
      }
    }
    try {
      statistics = io::Restrict(statistics, o.spec.state, o.spec.action, targets);
    } catch (const Error& e) {
      throw Error(Where(totals.label) + ": " + e.what());
    }
  }
  const FitOptions options = FitOptionsOf(o, statistics.action.size());
  const ModelBuilder builder = io::BuilderOf(statistics, options);
  FitSummary fit;
  const FeatureModel model = FitNamingTheLog(builder, totals.label, fit);
  fit.timing.read = totals.timing.read;
  fit.timing.features = totals.timing.features;
  fit.timing.gram = totals.timing.gram;
  fit.timing.total = SecondsSince(start);
  io::SaveModel(model, o.out, &fit);
  if (!o.save_stats.empty()) {
    io::SaveStatistics(
        io::Restrict(statistics, model.state_names(), model.action_names(), model.output_names()),
        o.save_stats);
  }
  if (!o.quiet) {
    PrintSummary(o, totals.label, totals.read, model, fit);
    if (!o.save_stats.empty()) std::printf("wrote %s\n", o.save_stats.c_str());
  }
}

void AddFitFlags(CLI::App* cmd, FitCommandOptions& o_ref, bool with_stats) {
  FitCommandOptions* o = &o_ref;
  cmd->add_option("--data", o->data,
                  "Log CSV files (header of column names), or glob patterns in quotes "
                  "('logs/*.csv'): several are fitted as one (their statistics merged)");
  if (with_stats) {
    cmd->add_option("--stats", o->stats,
                    "Statistics files (cml stats, docs/file-formats.md) to fit from, instead of "
                    "--data: merged, they fit as the logs they came from");
  }
  cmd->add_option("--state", o->spec.state,
                  "State columns, comma separated (with --stats: fit only these of the files' "
                  "inputs)")
      ->delimiter(',')
      ->transform(TrimmedItems());
  cmd->add_option("--action", o->spec.action, "Action columns, comma separated")
      ->delimiter(',')
      ->transform(TrimmedItems());
  cmd->add_option("--action-kinds", o->action_kinds,
                  "What the actions are to the plant, one for all or one per --action column: "
                  "velocity (a reference the plant integrates) or torque (a torque, force or "
                  "any level the plant settles under)")
      ->delimiter(',')
      ->transform(TrimmedItems())
      ->capture_default_str();
  cmd->add_option("--targets", o->spec.targets,
                  "Output columns of the same row (default: the next values of the state, "
                  "from <name>_next columns or the next row of the episode)")
      ->delimiter(',')
      ->transform(TrimmedItems());
  cmd->add_option("--method", o->method,
                  "lasso: the LARS-lasso path, a knot chosen by --criterion (the paper's); "
                  "ridge: every feature, shrunk by a penalty chosen by GCV; lwpr: locally "
                  "weighted projection regression (--lwpr)")
      ->capture_default_str()
      ->check(CLI::IsMember(MethodNames()));
  const CLI::Option* degree =
      cmd->add_option("--degree", o->degree, "Polynomial degree of the features (lasso, ridge)")
          ->capture_default_str()
          ->check(CLI::PositiveNumber);
  const CLI::Option* basis =
      cmd->add_option("--basis", o->basis,
                      "Feature library (lasso, ridge), e.g. \"poly:2 + trig(pitch):1 * poly:1\": "
                      "poly:D, poly(v1,v2):D, trig(v1,v2):K (sin, cos of k v, k = 1..K), "
                      "a variable, sin(v), cos(2*v), A + B (union), A * B (products), "
                      "parentheses (docs/cli.md); default poly:D with D from --degree");
  const CLI::Option* criterion =
      cmd->add_option("--criterion", o->criterion, "Model selection criterion (lasso)")
          ->capture_default_str()
          ->check(CLI::IsMember(CriterionNames()));
  cmd->add_option("--path-stop", o->path_stop,
                  "Where each lasso path ends: auto (full below 256 features, capped from 256), "
                  "capped (the bound, or 2 df + 10 nonzero coefficients for the BICs, df those of "
                  "the best knot so far), bound, full (docs/learning.md)")
      ->capture_default_str()
      ->check(CLI::IsMember({"auto", "capped", "bound", "full"}));
  cmd->add_option(
         "--threads", o->threads,
         "Outputs fitted at once, one thread each (lasso, ridge); 0: one per core from 256 "
         "features on, one below")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  const CLI::Option* lwpr =
      cmd->add_option(
             "--lwpr", o->lwpr,
             "LWPR's parameters, name=value comma separated: " + JoinNames(LwprParameterNames()) +
                 " (booleans 0 or 1; norm_in: range, each input's range in the log "
                 "(default), or one number; epochs: passes over the log, default 1)")
          ->delimiter(',')
          ->transform(TrimmedItems());
  const CLI::Option* seed =
      cmd->add_option("--seed", o->seed, "Seed of LWPR's sample order in each epoch")
          ->capture_default_str();
  const CLI::Option* no_standardize =
      cmd->add_flag("--no-standardize", o->no_standardize,
                    "Do not standardize the feature columns before the fit (lasso, ridge)");
  cmd->add_option("--gap-ratio", o->spec.gap_ratio,
                  "A step of the log's t column longer than this times its nominal step "
                  "(the median of the first 32) splits the episode; 0: no split")
      ->capture_default_str()
      ->check(CLI::Validator(
          [](std::string& text) {
            char* end = nullptr;
            const double v = std::strtod(text.c_str(), &end);
            const bool number = end != text.c_str() && *end == '\0';
            return number && (v == 0.0 || v > 1.0) ? std::string()
                                                   : "expected 0 or a number > 1, got " + text;
          },
          "0 or > 1"));
  const CLI::Option* keep =
      cmd->add_flag("--keep-constant-inputs", o->keep_constant_inputs,
                    "Keep constant inputs (and their next values) in the model, with zero "
                    "coefficients, instead of setting them aside (lasso, ridge)");
  const CLI::Option* target_mode =
      cmd->add_option("--target-mode", o->target_mode,
                      "next: predict s_{t+1}; delta: predict s_{t+1} - s_t (lasso, ridge)")
          ->capture_default_str()
          ->check(CLI::IsMember(TargetModeNames()));
  const CLI::Option* grow = cmd->add_flag(
      "--grow", o->grow,
      "Grow the library from --basis (or poly:D) by products of the selected features, round "
      "by round, while the criterion improves (lasso; docs/learning.md)");
  const CLI::Option* grow_rounds =
      cmd->add_option("--grow-rounds", o->growth.max_rounds, "Rounds of growing at most")
          ->capture_default_str();
  const CLI::Option* grow_per_round =
      cmd->add_option("--grow-per-round", o->growth.features_per_round,
                      "Features added per round at most (0: 4 per output, at least 8)")
          ->capture_default_str();
  const CLI::Option* grow_max = cmd->add_option("--grow-max-features", o->growth.max_features,
                                                "The grown library's size at most")
                                    ->capture_default_str();
  const CLI::Option* save_stats = cmd->add_option(
      "--save-stats", o->save_stats,
      "Also write the fit's sufficient statistics (a statistics file, docs/file-formats.md) to "
      "this file: the prior of a later online learner (cml run --adapt --prior)");
  o->given = {{"--degree", degree},
              {"--save-stats", save_stats},
              {"--basis", basis},
              {"--grow", grow},
              {"--grow-rounds", grow_rounds},
              {"--grow-per-round", grow_per_round},
              {"--grow-max-features", grow_max},
              {"--criterion", criterion},
              {"--lwpr", lwpr},
              {"--seed", seed},
              {"--no-standardize", no_standardize},
              {"--keep-constant-inputs", keep},
              {"--target-mode", target_mode}};
  cmd->add_option("--out", o->out, "Model JSON file to write")->required();
  cmd->add_flag("--quiet,-q", o->quiet, "Print nothing on success");
}

void AddFitCommand(CLI::App& app) {
  auto o = std::make_shared<FitCommandOptions>();
  CLI::App* cmd = app.add_subcommand(
      "fit",
      "Learn a forward model from CSV logs or their statistics files: s_{t+1} = W psi(s_t, "
      "a_t) + b by the lasso (the paper's) or ridge, or LWPR");
  AddFitFlags(cmd, *o, true);
  cmd->callback([o] { RunFit(*o); });
}

}  // namespace cml::cli
