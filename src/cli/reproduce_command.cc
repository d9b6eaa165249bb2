// cml reproduce: the paper's whole study from nothing. Explore on flat ground, fit the
// sparse model (degree 2, lasso + BIC), run the ramp experiment with it, then write a
// summary (JSON and a Markdown table beside the paper's numbers) and the figures.
#include <chrono>
#include <cstdio>
#include <iterator>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cli_util.h"
#include "cml/error.h"
#include "cml/fit.h"
#include "cml/io/atomic_file.h"
#include "cml/io/model_json.h"
#include "cml/io/transitions.h"
#include "cml/sim/plant.h"
#include "cml/sim/plant_exploration.h"
#include "cml/sim/ramp.h"
#include "commands.h"
#include "plot_script.h"
#include "ramp_report.h"
#include "sim_commands.h"

namespace cml::cli {
namespace {

// The paper's numbers ("Control model learning for whole-body mobile manipulation"): state
// and action sizes, features, selected features per wheel model.
constexpr int kPaperState = 10, kPaperAction = 2, kPaperFeatures = 90;
constexpr int kPaperSelectedLeft = 62, kPaperSelectedRight = 59;
constexpr double kPaperRolledM = 0.25;

struct ReproduceCommandOptions {
  std::string out;
  sim::PlantExplorationOptions exploration;
  RampFlags flags;
  std::string python = "/usr/bin/python3";
  bool force = false;
  bool video = false;
  bool quiet = false;
};

// The figures scripts/plot_results.py writes.
constexpr const char* kFigures[] = {"wheel_velocities.png", "distance_rolled.png",
                                    "arm_angles.png"};

// Everything reproduce writes into its folder.
std::vector<std::string> ResultFiles() {
  std::vector<std::string> files = {"summary.json", "summary.md", "log.csv", "model.json",
                                    "control_model.json"};
  for (const auto& name : RampResultFiles()) files.push_back(name);
  files.insert(files.end(), std::begin(kFigures), std::end(kFigures));
  return files;
}

// The sensed state, optionally without the absolute wheel angles.
std::vector<std::string> SensedState(const sim::Plant& plant, bool with_wheel_positions) {
  std::vector<std::string> names;
  for (const std::string& name : plant.state_names()) {
    if (!with_wheel_positions && (name == "wheel_left_pos" || name == "wheel_right_pos")) continue;
    names.emplace_back(name);
  }
  return names;
}

// Fits a model from the log: the given state (constants get dropped), action = the two
// shoulder velocity references, targets = the next state; degree 2, lasso + BIC.
struct FittedModel {
  FeatureModel model;
  FitSummary fit;
};

FittedModel FitModel(const std::string& log_path, std::vector<std::string> state,
                     std::vector<std::string> action, double& seconds) {
  const auto start = std::chrono::steady_clock::now();
  io::TransitionSpec spec;
  spec.state = std::move(state);
  spec.action = std::move(action);
  FitOptions options;
  options.degree = 2;
  options.criterion = Criterion::kBic;
  ModelBuilder builder(spec.state, spec.action, spec.TargetNames(), options);
  io::AddTransitions(log_path, spec, builder);
  FitSummary fit;
  FeatureModel model = builder.Fit(&fit);
  seconds = SecondsSince(start);
  return {std::move(model), std::move(fit)};
}

nlohmann::json ModelSummary(const FittedModel& fitted) {
  const FeatureModel& model = fitted.model;
  const FeatureModelData& d = model.data();
  const std::vector<std::string> features = model.basis().feature_names();
  nlohmann::json selected = nlohmann::json::object();
  nlohmann::json selected_features = nlohmann::json::object();
  for (const auto& out : d.outputs) {
    selected[out.target] = out.selected.size();
    nlohmann::json names = nlohmann::json::array();
    for (int j : out.selected) names.push_back(features[j]);
    selected_features[out.target] = names;
  }
  nlohmann::json dropped = nlohmann::json::array();
  for (const auto& in : fitted.fit.dropped)
    dropped.push_back({{"name", in.name}, {"reason", in.reason}});
  return {{"features", model.num_features()},
          {"degree", d.degree},
          {"criterion", ToString(fitted.fit.criterion)},
          {"state", d.state},
          {"action", d.action},
          {"dropped", dropped},
          {"samples", fitted.fit.samples},
          {"selected", selected},
          {"selected_features", selected_features}};
}

std::string Fixed(double value, int digits) {
  char text[64];
  std::snprintf(text, sizeof text, "%.*f", digits, value);
  return text;
}

std::string SettleText(const sim::RampMetrics& m) {
  return m.settle_time_s < 0 ? "never" : Fixed(m.settle_time_s, 2) + " s";
}

// The results table in Markdown, our numbers beside the paper's.
std::string SummaryMarkdown(const nlohmann::json& summary, const FittedModel& fitted,
                            const sim::RampResult& ramp, const std::vector<std::string>& figures,
                            const std::string& figures_note) {
  const FeatureModel& model = fitted.model;
  const auto& e = summary["exploration"];
  const auto& sel = summary["model"]["selected"];
  const auto& d = ramp.run(sim::RampCondition::kDefaultLqr).metrics;
  const auto& l = ramp.run(sim::RampCondition::kLearnedArms).metrics;
  const auto& p = ramp.run(sim::RampCondition::kPositionLqr).metrics;
  std::string md = "# cml reproduce: results\n\n";
  md += "Command: `" + summary["command"].get<std::string>() + "`\n\n";
  md += "| | paper | ours |\n|---|---|---|\n";
  md += "| exploration | 4 min at 25 Hz, random shoulder actions, LQR balancing | " +
        Fixed(e["seconds"].get<double>(), 0) + " s at " + Fixed(e["rate_hz"].get<double>(), 0) +
        " Hz, " + std::to_string(e["samples"].get<long>()) + " samples, seed " +
        std::to_string(e["seed"].get<std::uint64_t>()) + " |\n";
  md += "| state / action dimensions | " + std::to_string(kPaperState) + " / " +
        std::to_string(kPaperAction) + " | " + std::to_string(model.num_state()) + " / " +
        std::to_string(model.num_action()) + " |\n";
  md += "| basis functions (degree 1 and 2) | " + std::to_string(kPaperFeatures) + " | " +
        std::to_string(model.num_features()) + " |\n";
  md += "| selected, left wheel velocity model | " + std::to_string(kPaperSelectedLeft) + " | " +
        std::to_string(sel.value("wheel_left_vel", 0)) + " |\n";
  md += "| selected, right wheel velocity model | " + std::to_string(kPaperSelectedRight) + " | " +
        std::to_string(sel.value("wheel_right_vel", 0)) + " |\n";
  char slope[32];
  std::snprintf(slope, sizeof slope, "%g", ramp.slope_deg);
  md += "| ramp | 10 deg | " + std::string(slope) + " deg, " + Fixed(ramp.seconds, 0) +
        " s per condition |\n";
  md += "| default LQR | drifts down, eventually at a constant speed | final speed " +
        Fixed(d.final_speed_mps, 3) + " m/s, rolled " + Fixed(d.rolled_m, 2) + " m, settles " +
        SettleText(d) + (d.fell ? ", fell" : ", did not fall") + " |\n";
  md += "| learned arm controller | arms extend, steady after rolling back about " +
        Fixed(kPaperRolledM * 100, 0) + " cm | rolled " + Fixed(l.rolled_m * 100, 1) +
        " cm, settled " + SettleText(l) + ", final speed " + Fixed(l.final_speed_mps * 1000, 2) +
        " mm/s, arms at " + Fixed(l.final_shoulder_left_rad, 2) + " / " +
        Fixed(l.final_shoulder_right_rad, 2) + " rad" + (l.fell ? ", fell" : "") + " |\n";
  md += "| position-holding LQR | keeps its position | moved at most " +
        Fixed(p.max_rolled_m * 100, 1) + " cm, ends " + Fixed(p.rolled_m * 100, 1) +
        " cm from the start" + (p.fell ? ", fell" : "") + " |\n\n";
  md += "Selected features per output (of " + std::to_string(model.num_features()) + "):\n\n";
  md += "| output | selected | R^2 |\n|---|---|---|\n";
  for (int i = 0; i < model.num_outputs(); ++i) {
    md += "| " + fitted.fit.outputs[i].target + " | " +
          std::to_string(model.data().outputs[i].selected.size()) + " | " +
          Fixed(fitted.fit.outputs[i].r2, 6) + " |\n";
  }
  md +=
      "\nThe learned arm controller uses control_model.json: the same log and fit without the "
      "absolute wheel angles (" +
      std::to_string(summary["control_model"]["features"].get<int>()) +
      " features; wheel_left_vel " +
      std::to_string(summary["control_model"]["selected"].value("wheel_left_vel", 0)) +
      ", wheel_right_vel " +
      std::to_string(summary["control_model"]["selected"].value("wheel_right_vel", 0)) +
      " selected); see docs/reproduction.md.\n";
  md += "\nDropped inputs (constant): ";
  std::vector<std::string> dropped;
  for (const auto& in : fitted.fit.dropped) dropped.push_back(in.name);
  md += JoinNames(dropped) + ".\n\n";
  md += "Metrics: final speed = mean |ground speed| over the last " +
        Fixed(summary["ramp"]["final_window_s"].get<double>(), 0) +
        " s; rolled = net distance down the ramp; settled = first time after which |ground speed| "
        "stays below " +
        Fixed(summary["ramp"]["settle_speed_mps"].get<double>() * 100, 0) +
        " cm/s to the end (at least the final window).\n\n";
  if (figures.empty()) {
    md += "Figures skipped: " + figures_note + ".\n";
  } else {
    for (const auto& name : figures) {
      md.append("![").append(name).append("](").append(name).append(")\n\n");
    }
  }
  return md;
}

void RunReproduce(const ReproduceCommandOptions& o, const std::string& command_line) {
  const auto start = std::chrono::steady_clock::now();
  // Every check before the folder is touched: options, the plant, then the folder.
  const sim::RampOptions ramp_options = o.flags.Resolve();
  const sim::PlantExplorationOptions& exploration = o.exploration;
  exploration.Validate();
  // One plant for both parts: --robot applies to the exploration too.
  const sim::Plant plant = o.flags.LoadPlant(ramp_options);
  const double rate_hz = plant.spec().action_rate_hz;
  // The objective may name only variables the control model can predict.
  const Objective checked(ramp_options.objective, SensedState(plant, false));
  CheckOutputFolder(o.out, ResultFiles(), o.force, {o.flags.robot, o.python});
  std::optional<RampVideo> video;
  if (o.video) video.emplace();
  // Every file goes to a staging folder inside --out and is published at the very end,
  // so a run that fails part way leaves an earlier run's results as they were.
  CreateOutputFolder(o.out);
  io::StagedFolder staged(o.out);
  const std::string& folder = staged.path();
  const auto say = ProgressPrinter(o.quiet);

  // 1. Explore on flat ground under the default LQR (the plant file's exploration scheme).
  say("cml reproduce: exploring %g s at %g Hz (seed %llu)...\n", exploration.seconds, rate_hz,
      static_cast<unsigned long long>(exploration.seed));
  auto t0 = std::chrono::steady_clock::now();
  sim::PlantRun explorer(plant);
  const sim::ExplorationLog log = sim::ExplorePlant(explorer, exploration);
  const std::string log_path = InFolder(folder, "log.csv");
  io::WriteFileAtomically(log_path, sim::FormatCsv(log));
  const double explore_s = SecondsSince(t0);

  // 2. Fit the paper's model (the whole sensed state) and report the selected features per
  // output; the controller's model leaves out the absolute wheel angles (docs/reproduction.md).
  double fit_s = 0.0, control_fit_s = 0.0;
  const FittedModel fitted =
      FitModel(log_path, SensedState(plant, true), plant.action_names(), fit_s);
  const FeatureModel& model = fitted.model;
  io::SaveModel(model, InFolder(folder, "model.json"), &fitted.fit);
  const FittedModel control =
      FitModel(log_path, SensedState(plant, false), plant.action_names(), control_fit_s);
  io::SaveModel(control.model, InFolder(folder, "control_model.json"), &control.fit);
  fit_s += control_fit_s;
  say("fitted %d features over %d state and %d action inputs (dropped %zu constant inputs)\n",
      model.num_features(), model.num_state(), model.num_action(), fitted.fit.dropped.size());
  for (int i = 0; i < model.num_outputs(); ++i) {
    say("  %-20s %3zu / %d selected, R^2 %.6f\n", model.output_names()[i].c_str(),
        model.data().outputs[i].selected.size(), model.num_features(), fitted.fit.outputs[i].r2);
  }

  // 3. The ramp experiment with the learned controller model.
  t0 = std::chrono::steady_clock::now();
  const sim::RampResult ramp =
      sim::RunRampExperiment(plant, control.model, ramp_options,
                             video ? video->Callback(folder) : sim::RampStepCallback{});
  if (video) video->Close();
  WriteRampFiles(ramp, ramp_options, folder);
  const double ramp_s = SecondsSince(t0);
  if (!o.quiet) PrintRampTable(ramp);

  // 4. Figures through matplotlib; their absence is reported, not an error.
  t0 = std::chrono::steady_clock::now();
  const std::string figures_note = RunPlotScript(o.python, "plot_results.py", folder);
  std::vector<std::string> figures;
  for (const char* name : kFigures) {
    if (figures_note.empty() && IsFile(InFolder(folder, name))) figures.push_back(name);
  }
  const double figures_s = SecondsSince(t0);

  // 5. The summary, JSON and Markdown.
  nlohmann::json summary = {
      {"format", "cml-reproduce-summary"},
      {"version", 1},
      {"command", command_line},
      {"exploration",
       {{"seconds", exploration.seconds},
        {"rate_hz", rate_hz},
        {"samples", log.rows()},
        {"seed", exploration.seed},
        {"episodes", log.episodes},
        {"falls", log.falls}}},
      {"model", ModelSummary(fitted)},
      {"control_model", ModelSummary(control)},
      {"ramp", RampToJson(ramp, ramp_options)},
      {"paper",
       {{"state", kPaperState},
        {"action", kPaperAction},
        {"features", kPaperFeatures},
        {"selected",
         {{"wheel_left_vel", kPaperSelectedLeft}, {"wheel_right_vel", kPaperSelectedRight}}},
        {"learned_arms_rolled_m", kPaperRolledM}}},
      {"figures", figures},
      {"videos", video ? video->files() : std::vector<std::string>{}},
  };
  if (!figures_note.empty()) summary["figures_skipped"] = figures_note;
  summary["timing_s"] = {{"explore", explore_s},
                         {"fit", fit_s},
                         {"ramp", ramp_s},
                         {"figures", figures_s},
                         {"total", SecondsSince(start)}};
  io::WriteFileAtomically(InFolder(folder, "summary.json"), summary.dump(2) + "\n");
  io::WriteFileAtomically(InFolder(folder, "summary.md"),
                          SummaryMarkdown(summary, fitted, ramp, figures, figures_note));
  staged.Commit(ResultFiles());
  if (!figures_note.empty()) say("figures skipped: %s\n", figures_note.c_str());
  say("wrote %s: summary.md, summary.json, %s%s in %.2f s\n", InFolder(o.out, "").c_str(),
      figures.empty() ? "" : "*.png, ", "log.csv, model.json, *.csv", SecondsSince(start));
}

}  // namespace

void AddReproduceCommand(CLI::App& app) {
  auto o = std::make_shared<ReproduceCommandOptions>();
  o->exploration.seconds = 240.0;  // the paper's 4 minutes
  o->flags.ramp.seconds = 30.0;
  CLI::App* cmd = app.add_subcommand("reproduce", std::string(SimCommandDescription("reproduce")));
  cmd->add_option("--out", o->out, "Output folder (created if missing; its parent must exist)")
      ->required();
  cmd->add_option("--seed", o->exploration.seed, "Exploration random seed")->capture_default_str();
  cmd->add_option("--explore-seconds", o->exploration.seconds, "Exploration time in s")
      ->capture_default_str();
  o->flags.Register(*cmd, "--ramp-seconds");
  cmd->add_option("--python", o->python, "Python with matplotlib for the figures")
      ->capture_default_str();
  cmd->add_flag("--force", o->force, "Replace the results of an earlier run in --out");
  cmd->add_flag("--video", o->video, "Also write one mp4 per ramp condition (needs EGL)");
  cmd->add_flag("--quiet,-q", o->quiet, "Print nothing on success");
  cmd->callback([o, cmd] {
    std::string command_line = "cml reproduce";
    for (const auto* opt : cmd->get_options()) {
      if (opt->count() == 0 || opt->get_name() == "--help") continue;
      command_line += " " + opt->get_name();
      if (opt->get_expected_max() == 0) continue;  // a flag: its name says it all
      for (const auto& value : opt->results()) command_line += " " + value;
    }
    FlagNames names = o->flags.Names();
    names.insert(names.begin(), {"PlantExplorationOptions.seconds", "--explore-seconds"});
    RunInFlagNames(names, [&] { RunReproduce(*o, command_line); });
  });
}

}  // namespace cml::cli
