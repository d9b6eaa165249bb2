// cml compare: model classes side by side on one log or on a plant (sim/compare.h): held-out
// one-step and rollout nMSE, fit and call times, model size and, on the uBot, the ramp with
// each model driving the paper's controller, or with --study every task of a study; compare.json,
// compare.md and figures in a folder.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cli_util.h"
#include "cml/error.h"
#include "cml/io/atomic_file.h"
#include "cml/io/model_json.h"
#include "cml/io/transitions.h"
#include "cml/sim/compare.h"
#include "cml/sim/paper_plant.h"
#include "cml/sim/plant.h"
#include "commands.h"
#include "plot_script.h"
#include "ramp_report.h"
#include "sim_commands.h"

namespace cml::cli {
namespace {

struct CompareCommandOptions {
  std::string out;
  std::string data;   // a log: prediction only
  std::string plant;  // a plant file; empty (and no log): the built-in uBot
  std::string study;  // a study file or name: its plant, inputs and tasks
  bool explore_seconds_given = false;
  io::TransitionSpec spec;  // the log's columns; with a plant, the state only
  std::vector<double> lwpr_init_D = {1, 5, 25, 100};
  int lwpr_epochs = 1;
  sim::CompareOptions compare;
  double ramp_seconds = 30.0;
  bool no_control = false;
  bool save_models = false;
  std::string python = "/usr/bin/python3";
  bool force = false;
  bool quiet = false;
};

constexpr const char* kFigures[] = {"nmse.png", "ramp.png", "tasks.png"};

// model-<class>-seed<k>.json, with --save-models.
std::string ModelFile(const std::string& model_class, std::uint64_t seed) {
  return "model-" + model_class + "-seed" + std::to_string(seed) + ".json";
}

std::vector<std::string> ResultFiles(const CompareCommandOptions& o) {
  std::vector<std::string> files = {"compare.json", "compare.md"};
  files.insert(files.end(), std::begin(kFigures), std::end(kFigures));
  if (!o.save_models) return files;
  const int seeds = o.data.empty() ? o.compare.seeds : 1;
  for (const auto& c : o.compare.classes) {
    for (int k = 0; k < seeds; ++k) {
      files.push_back(
          ModelFile(c.name, o.compare.exploration.seed + static_cast<std::uint64_t>(k)));
    }
  }
  return files;
}

// The plant's states without the absolute wheel angles, as reproduce's control model.
std::vector<std::string> ControlState(const sim::Plant& plant) {
  std::vector<std::string> names;
  for (const std::string& name : plant.state_names()) {
    if (name != "wheel_left_pos" && name != "wheel_right_pos") names.push_back(name);
  }
  return names;
}

std::string Number(double value, const char* format = "%.3g") {
  if (!std::isfinite(value)) return "diverged";
  char text[64];
  std::snprintf(text, sizeof text, format, value);
  return text;
}

double Mean(const std::vector<double>& values) {
  double sum = 0.0;
  for (double v : values) sum += v;
  return values.empty() ? std::nan("") : sum / static_cast<double>(values.size());
}

// Per output, the nMSE of a class averaged over its seeds.
double MeanOver(const sim::ClassResult& c, const std::string& output, bool rollout) {
  std::vector<double> values;
  for (const auto& run : c.runs) {
    const auto it = std::find(run.outputs.begin(), run.outputs.end(), output);
    if (it == run.outputs.end()) continue;
    const auto j = static_cast<Eigen::Index>(it - run.outputs.begin());
    values.push_back(rollout ? run.rollout_nmse[j] : run.one_step_nmse[j]);
  }
  return Mean(values);
}

std::string NmseTable(const sim::CompareResult& r, bool rollout) {
  std::string md = "| class |";
  for (const auto& name : r.state) md += " " + name + " |";
  md += "\n|---|";
  for (std::size_t j = 0; j < r.state.size(); ++j) md += "---|";
  md += "\n";
  for (const auto& c : r.classes) {
    md += "| " + c.model_class.name + " |";
    for (const auto& name : r.state) md += " " + Number(MeanOver(c, name, rollout)) + " |";
    md += "\n";
  }
  return md;
}

std::string CostTable(const sim::CompareResult& r) {
  std::string md =
      "| class | fit s | us per update | predict us | predict + J us | parameters | model KB |\n"
      "|---|---|---|---|---|---|---|\n";
  for (const auto& c : r.classes) {
    std::vector<double> fit, update, predict, jacobian, parameters, bytes;
    for (const auto& run : c.runs) {
      fit.push_back(run.fit_seconds);
      if (run.updates > 0)
        update.push_back(1e6 * run.fit_seconds / static_cast<double>(run.updates));
      predict.push_back(run.times.predict_us);
      jacobian.push_back(run.times.predict_jacobian_us);
      parameters.push_back(run.parameters);
      bytes.push_back(static_cast<double>(run.model_bytes) / 1024.0);
    }
    md += "| " + c.model_class.name + " | " + Number(Mean(fit)) + " | " +
          (update.empty() ? "-" : Number(Mean(update))) + " | " + Number(Mean(predict)) + " | " +
          Number(Mean(jacobian)) + " | " + Number(Mean(parameters), "%.0f") + " | " +
          Number(Mean(bytes), "%.1f") + " |\n";
  }
  return md;
}

std::string Settle(const sim::RampMetrics& m) {
  return m.settle_time_s < 0 ? "never" : Number(m.settle_time_s, "%.2f");
}

std::string ControlTable(const sim::CompareResult& r) {
  std::string md = "Rolled m / settle s per seed (F: fell):\n\n| class |";
  for (const auto& s : r.seeds) md += " seed " + std::to_string(s.seed) + " |";
  md += " settled | falls |\n|---|";
  for (std::size_t k = 0; k < r.seeds.size() + 2; ++k) md += "---|";
  md += "\n";
  auto cell = [](const sim::RampMetrics& m) {
    return Number(m.rolled_m, "%.3f") + " / " + Settle(m) + (m.fell ? " F" : "");
  };
  for (const auto& c : r.classes) {
    int settled = 0, falls = 0;
    md += "| " + c.model_class.name + " |";
    for (const auto& run : c.runs) {
      md += " " + cell(run.ramp) + " |";
      settled += run.ramp.settle_time_s >= 0 ? 1 : 0;
      falls += run.ramp.fell ? 1 : 0;
    }
    md += " " + std::to_string(settled) + " / " + std::to_string(c.runs.size()) + " | " +
          std::to_string(falls) + " |\n";
  }
  md += "| (default LQR, no model) |";
  for (const auto& s : r.seeds) md += " " + cell(s.default_lqr) + " |";
  md += " | |\n| (position-holding LQR, no model) |";
  for (const auto& s : r.seeds) md += " " + cell(s.position_lqr) + " |";
  md += " | |\n";
  return md;
}

// Per task and class: runs that succeeded, falls, the median final error and settle time.
std::string TaskTable(const sim::CompareResult& r, const sim::StudySpec& study) {
  std::string md =
      "Runs that succeeded / seeds (falls), median final error of the task's first metric, "
      "median settle time of the settled runs:\n\n| class |";
  for (const auto& task : study.tasks) md += " " + task.name + " |";
  md += "\n|---|";
  for (std::size_t k = 0; k < study.tasks.size(); ++k) md += "---|";
  md += "\n";
  for (const auto& c : r.classes) {
    md += "| " + c.model_class.name + " |";
    for (std::size_t t = 0; t < study.tasks.size(); ++t) {
      std::vector<sim::TaskResult> runs;
      for (const auto& run : c.runs) runs.push_back(run.tasks[t]);
      const sim::TaskSummary s = sim::Summarize(runs);
      md += " " + std::to_string(s.successes) + " / " + std::to_string(s.runs) +
            (s.falls > 0 ? " (" + std::to_string(s.falls) + " F)" : "") + ", " +
            Number(s.median_final_error) + ", " +
            (std::isfinite(s.median_settle_time_s) ? Number(s.median_settle_time_s, "%.2f") + " s"
                                                   : "never") +
            " |";
    }
    md += "\n";
  }
  return md;
}

std::string CompareMarkdown(const sim::CompareResult& r, const sim::CompareOptions& o,
                            const std::string& command, const std::vector<std::string>& figures,
                            const std::string& figures_note) {
  std::string md = "# cml compare: results\n\nCommand: `" + command + "`\n\n";
  md += "Source: " + r.source + (r.explored ? " (explored per seed)" : "") + "; state " +
        JoinNames(r.state) + "; action " + JoinNames(r.action) + ".\n";
  std::string seeds;
  for (const auto& s : r.seeds) {
    seeds += (seeds.empty() ? "" : ", ") + std::to_string(s.seed) + " (" +
             std::to_string(s.train_rows) + " train / " + std::to_string(s.test_rows) + " test" +
             (s.dropped.empty() ? "" : ", constant: " + JoinNames(s.dropped)) + ")";
  }
  md += "Split by time: the first " + Number(100 * o.train_fraction, "%g") +
        " % of each seed's transitions train, the rest test. Seeds: " + seeds + ".\n\n";
  md += "## One-step nMSE (held out, mean over seeds)\n\n" + NmseTable(r, false);
  md += "\n## " + std::to_string(o.horizon) +
        "-step rollout nMSE (logged actions replayed, predictions fed back; error of the last "
        "step; mean over seeds)\n\n" +
        NmseTable(r, true);
  md += "\n## Cost (mean over seeds; call times over " + std::to_string(o.timing_calls) +
        " calls)\n\n" + CostTable(r);
  if (o.study) {
    md += "\n## Control: the tasks of study " + o.study->name + "\n\n";
  } else {
    md += "\n## Control: the paper's ramp, learned-arms condition\n\n";
  }
  if (!r.control_skipped.empty()) {
    md += "Skipped: " + r.control_skipped + ".\n";
  } else {
    md += o.study ? TaskTable(r, *o.study) : ControlTable(r);
  }
  md += "\n";
  if (figures.empty()) {
    md += "Figures skipped: " + figures_note + ".\n";
  } else {
    for (const auto& name : figures)
      md.append("![").append(name).append("](").append(name).append(")\n\n");
  }
  return md;
}

void RunCompare(CompareCommandOptions o, const std::string& command) {
  // Every check before any work: flags, classes, the source, the folder.
  if (!o.data.empty() + !o.plant.empty() + !o.study.empty() > 1) {
    throw Error("--data, --plant and --study: give one of them");
  }
  if (!o.study.empty() && !o.spec.state.empty()) {
    throw Error("--state: not with --study (the study names the model's inputs)");
  }
  if (!o.data.empty() && o.spec.state.empty()) throw Error("--data: needs --state");
  if (o.data.empty() && !o.spec.action.empty()) throw Error("--action: only with --data");
  for (double d : o.lwpr_init_D) {
    if (!(std::isfinite(d) && d > 0.0)) {
      throw Error("--lwpr-init-d: expected positive numbers, got " + Number(d, "%g"));
    }
  }
  o.compare.classes = sim::DefaultModelClasses(o.lwpr_init_D, o.lwpr_epochs);
  o.compare.control = o.data.empty() && !o.no_control;
  o.compare.ramp.seconds = o.ramp_seconds;
  std::unique_ptr<sim::Plant> plant;
  std::vector<std::string> inputs = {o.python};
  if (!o.study.empty()) {
    const std::string study_file = FindStudy(o.study);
    o.compare.study = sim::ReadStudySpec(study_file);
    if (!o.explore_seconds_given) o.compare.exploration.seconds = o.compare.study->explore_seconds;
    plant = std::make_unique<sim::Plant>(o.compare.study->plant);
    inputs.push_back(study_file);
    inputs.push_back(o.compare.study->plant);
  }
  o.compare.Validate();
  if (plant) {
    sim::CheckStudy(*plant, *o.compare.study);
  } else if (o.data.empty()) {
    plant = std::make_unique<sim::Plant>(sim::ReadPlantFileOrPaper(o.plant));
    o.compare.state = o.spec.state.empty() ? ControlState(*plant) : o.spec.state;
    if (!o.plant.empty()) inputs.push_back(o.plant);
  } else {
    if (!IsFile(o.data)) throw Error(o.data + ": no such file");
    inputs.push_back(o.data);
  }
  const std::vector<std::string> result_files = ResultFiles(o);
  CheckOutputFolder(o.out, result_files, o.force, inputs);

  const auto start = std::chrono::steady_clock::now();
  const sim::CompareProgress progress = [&](const std::string& line) {
    if (o.quiet) return;
    std::printf("%s\n", line.c_str());
    std::fflush(stdout);
  };
  // Every file goes to a staging folder, published at the end; made when the first file is
  // written, so that a comparison that fails before its first model leaves nothing.
  std::optional<io::StagedFolder> staged;
  auto stage = [&]() -> const std::string& {
    if (!staged) {
      CreateOutputFolder(o.out);
      staged.emplace(o.out);
    }
    return staged->path();
  };
  sim::CompareModelCallback save;
  if (o.save_models) {
    save = [&](const ModelClass& c, std::uint64_t seed, const ForwardModel& model) {
      io::SaveModel(model, InFolder(stage(), ModelFile(c.name, seed)));
    };
  }
  const sim::CompareResult result =
      plant ? sim::CompareOnPlant(*plant, o.compare, progress, save)
            : sim::CompareOnTransitions(io::ReadTransitionSet(o.data, o.spec), o.data, o.compare,
                                        o.compare.exploration.seed, progress, save);
  const std::string& folder = stage();
  io::WriteFileAtomically(InFolder(folder, "compare.json"),
                          sim::FormatCompareJson(result, o.compare, command));
  const std::string figures_note = RunPlotScript(o.python, "plot_compare.py", folder);
  std::vector<std::string> figures;
  for (const char* name : kFigures) {
    if (figures_note.empty() && IsFile(InFolder(folder, name))) figures.push_back(name);
  }
  io::WriteFileAtomically(InFolder(folder, "compare.md"),
                          CompareMarkdown(result, o.compare, command, figures, figures_note));
  staged->Commit(result_files);
  if (!figures_note.empty() && !o.quiet) std::printf("figures skipped: %s\n", figures_note.c_str());
  if (!o.quiet) {
    std::printf("wrote %s: compare.json, compare.md%s in %.1f s\n", InFolder(o.out, "").c_str(),
                figures.empty() ? "" : ", *.png", SecondsSince(start));
  }
}

}  // namespace

void AddCompareCommand(CLI::App& app) {
  auto o = std::make_shared<CompareCommandOptions>();
  o->compare.exploration.seconds = 240.0;  // the paper's 4 minutes
  CLI::App* cmd = app.add_subcommand("compare", std::string(SimCommandDescription("compare")));
  cmd->add_option("--out", o->out, "Output folder (created if missing; its parent must exist)")
      ->required();
  cmd->add_option("--data", o->data, "A log CSV to compare on (prediction only)");
  cmd->add_option("--plant", o->plant,
                  "A plant file to explore and compare on (default: the built-in uBot)");
  cmd->add_option("--study", o->study,
                  "A study file, or the name of one in studies/ (wholebody): its plant, its "
                  "model inputs and exploration time, and every task driven by every model");
  cmd->add_option("--state", o->spec.state,
                  "State columns, comma separated (with a plant: default its states without "
                  "the absolute wheel angles, as reproduce's control model)")
      ->delimiter(',')
      ->transform(TrimmedItems());
  cmd->add_option("--action", o->spec.action, "Action columns of the log, comma separated")
      ->delimiter(',')
      ->transform(TrimmedItems());
  cmd->add_option("--seeds", o->compare.seeds,
                  "Seeds on a plant, each its own exploration, fits and ramp")
      ->capture_default_str();
  cmd->add_option("--seed", o->compare.exploration.seed,
                  "The first seed (a log: LWPR's sample order)")
      ->capture_default_str();
  cmd->add_option("--explore-seconds", o->compare.exploration.seconds,
                  "Exploration time per seed in s")
      ->capture_default_str();
  cmd->add_option("--train-fraction", o->compare.train_fraction,
                  "The first fraction of the transitions (in time) trains, the rest tests")
      ->capture_default_str();
  cmd->add_option("--horizon", o->compare.horizon, "Rollout steps")->capture_default_str();
  cmd->add_option("--stride", o->compare.rollout_stride, "A rollout starts every this many rows")
      ->capture_default_str();
  cmd->add_option("--timing-calls", o->compare.timing_calls, "Calls timed per model")
      ->capture_default_str();
  cmd->add_option("--lwpr-init-d", o->lwpr_init_D,
                  "LWPR's init_D sweep: one class per value d (init_D = d I on inputs "
                  "normalized by their training ranges)")
      ->delimiter(',')
      ->capture_default_str();
  cmd->add_option("--lwpr-epochs", o->lwpr_epochs, "Passes of LWPR over the training rows")
      ->capture_default_str();
  cmd->add_option("--ramp-seconds", o->ramp_seconds, "Simulated time of the ramp per model")
      ->capture_default_str();
  cmd->add_flag("--no-control", o->no_control, "Prediction only: no ramp");
  cmd->add_flag("--save-models", o->save_models,
                "Also write every fitted model, model-<class>-seed<k>.json");
  cmd->add_option("--python", o->python, "Python with matplotlib for the figures")
      ->capture_default_str();
  cmd->add_flag("--force", o->force, "Replace the results of an earlier run in --out");
  cmd->add_flag("--quiet,-q", o->quiet, "Print nothing on success");
  cmd->callback([o, cmd] {
    o->explore_seconds_given = cmd->get_option("--explore-seconds")->count() > 0;
    std::string command_line = "cml compare";
    for (const auto* opt : cmd->get_options()) {
      if (opt->count() == 0 || opt->get_name() == "--help") continue;
      command_line += " " + opt->get_name();
      if (opt->get_expected_max() == 0) continue;  // a flag: its name says it all
      for (const auto& value : opt->results()) command_line += " " + value;
    }
    const FlagNames names = {{"CompareOptions.train_fraction", "--train-fraction"},
                             {"CompareOptions.horizon", "--horizon"},
                             {"CompareOptions.rollout_stride", "--stride"},
                             {"CompareOptions.timing_calls", "--timing-calls"},
                             {"CompareOptions.seeds", "--seeds"},
                             {"CompareOptions.state", "--state"},
                             {"PlantExplorationOptions.seconds", "--explore-seconds"},
                             {"RampOptions.seconds", "--ramp-seconds"}};
    RunInFlagNames(names, [&] { RunCompare(*o, command_line); });
  });
}

}  // namespace cml::cli
