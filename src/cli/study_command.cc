// cml study: a study file's tasks from one learned model per seed (docs/wholebody.md).
// Explore and fit per seed, every task under each controller, one CSV per task, controller
// and seed, figures, videos, summary.json and summary.md, published together.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "cli_util.h"
#include "cml/error.h"
#include "cml/io/atomic_file.h"
#include "cml/io/model_json.h"
#include "cml/sim/oracle.h"
#include "cml/sim/plant.h"
#include "cml/sim/render.h"
#include "cml/sim/study.h"
#include "commands.h"
#include "plot_script.h"
#include "ramp_report.h"
#include "sim_commands.h"
#include "task_json.h"

namespace cml::cli {
namespace {

using Json = nlohmann::ordered_json;

// The controllers a study runs: the Controller on the learned model, and on the oracle (the
// simulator's own one-step dynamics, docs/control.md "Oracle") with the same options.
constexpr const char* kControllers[] = {"learned", "oracle"};

struct StudyCommandOptions {
  std::string study, out;
  int seeds = 5;
  std::string python = "/usr/bin/python3";
  bool force = false;
  bool video = false;
  bool quiet = false;
};

std::string CsvName(const std::string& task, const std::string& controller, int seed) {
  return task + "_" + controller + "_seed" + std::to_string(seed) + ".csv";
}
std::string ModelName(int seed) { return "model_seed" + std::to_string(seed) + ".json"; }

// Everything the study writes into its folder.
std::vector<std::string> ResultFiles(const sim::StudySpec& spec, int seeds) {
  std::vector<std::string> files = {"summary.json", "summary.md"};
  for (int seed = 1; seed <= seeds; ++seed) files.push_back(ModelName(seed));
  for (const sim::StudyTask& task : spec.tasks) {
    files.push_back(task.name + ".png");
    for (const char* controller : kControllers) {
      files.push_back(task.name + "_" + controller + ".mp4");
      for (int seed = 1; seed <= seeds; ++seed)
        files.push_back(CsvName(task.name, controller, seed));
    }
  }
  return files;
}

Json Number(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

Json RunToJson(const sim::TaskResult& r, int seed, const std::string& csv) {
  Json run = {{"seed", seed}};
  run.update(sim::TaskRunJson(r));
  run["csv"] = csv;
  return run;
}

Json SummaryToJson(const sim::TaskSummary& s) {
  return {{"runs", s.runs},
          {"successes", s.successes},
          {"success_rate", s.success_rate},
          {"falls", s.falls},
          {"mean_final_error", Number(s.mean_final_error)},
          {"median_final_error", Number(s.median_final_error)},
          {"max_final_error", Number(s.max_final_error)},
          {"median_settle_time_s", Number(s.median_settle_time_s)}};
}

Json TaskToJson(const sim::StudyTask& task) {
  Json metrics = Json::array();
  for (const sim::TaskMetric& m : task.metrics) {
    metrics.push_back({{"name", m.name},
                       {"error", ToString(m.error)},
                       {"tolerance", m.tolerance},
                       {"require", sim::ToString(m.require)}});
  }
  Json knobs = Json::object();
  for (const auto& [name, value] : task.knobs) knobs[name] = value;
  return {{"description", task.description},
          {"seconds", task.seconds},
          {"objective", ToString(task.objective)},
          {"effectors", task.effectors},
          {"knobs", knobs},
          {"metrics", metrics}};
}

std::string Fixed(double value, int digits) {
  if (!std::isfinite(value)) return "-";
  char text[64];
  std::snprintf(text, sizeof text, "%.*f", digits, value);
  return text;
}

std::string SummaryMarkdown(const Json& summary, const sim::StudySpec& spec,
                            const std::vector<std::string>& figures, const std::string& note) {
  std::string md = "# cml study " + spec.name + ": results\n\n";
  md += "Command: `" + summary["command"].get<std::string>() + "`\n\n";
  const Json& model = summary["model"];
  md += "Model: degree " + std::to_string(model["degree"].get<int>()) + " over " +
        std::to_string(model["state"].size()) + " states and " +
        std::to_string(model["action"].size()) + " actions, " +
        std::to_string(model["features"].get<int>()) +
        " features, lasso + BIC, fitted once per seed on " +
        Fixed(summary["exploration"]["seconds"].get<double>(), 0) + " s of exploration; fit " +
        Fixed(model["fit_s"]["mean"].get<double>(), 1) + " s (mean over seeds).\n\n";
  md +=
      "| task | controller | success | final error (median, max) | settle time (median) | falls "
      "|\n";
  md += "|---|---|---|---|---|---|\n";
  for (const sim::StudyTask& task : spec.tasks) {
    const Json& t = summary["tasks"][task.name];
    for (const char* controller : kControllers) {
      const Json& s = t[controller]["summary"];
      const auto num = [](const Json& j) { return j.is_null() ? std::nan("") : j.get<double>(); };
      md +=
          "| " + task.name + " | " + controller + " | " +
          std::to_string(s["successes"].get<int>()) + "/" + std::to_string(s["runs"].get<int>()) +
          " | " + Fixed(num(s["median_final_error"]), 3) + ", " +
          Fixed(num(s["max_final_error"]), 3) + " | " +
          (s["median_settle_time_s"].is_null() ? std::string("never")
                                               : Fixed(num(s["median_settle_time_s"]), 2) + " s") +
          " | " + std::to_string(s["falls"].get<int>()) + " |\n";
    }
  }
  md +=
      "\nFinal error: the task's first metric, e = sqrt(sum w (s - r)^2) over plant states at the "
      "last row; settled: e within the metric's tolerance from then to the end.\n\n";
  for (const sim::StudyTask& task : spec.tasks) {
    md += "- `" + task.name + "`: " + task.description + " Objective `" + ToString(task.objective) +
          "`; metrics:";
    for (const sim::TaskMetric& m : task.metrics) {
      md += " " + m.name + " (`" + ToString(m.error) + "`, " + sim::ToString(m.require) +
            " within " + Fixed(m.tolerance, 3) + ")";
    }
    md += ".\n";
  }
  md += "\n";
  if (figures.empty()) {
    md += "Figures skipped: " + note + ".\n";
  } else {
    for (const auto& name : figures)
      md.append("![").append(name).append("](").append(name).append(")\n\n");
  }
  return md;
}

// One task's video: the renderer made at the first frame (the task makes its own run).
class TaskVideo {
 public:
  explicit TaskVideo(std::string path) : path_(std::move(path)) {}
  sim::EpisodeStepCallback Callback() {
    return [this](const sim::PlantRun& run) {
      if (!renderer_) {
        sim::RenderOptions render;
        render.camera_elevation_deg = -20.0;
        renderer_ = std::make_unique<sim::Renderer>(run, render);
        writer_ = std::make_unique<sim::VideoWriter>(path_, renderer_->width(), renderer_->height(),
                                                     run.plant().spec().action_rate_hz);
      }
      writer_->AddFrame(renderer_->Render(run));
    };
  }
  void Close() {
    if (writer_) writer_->Close();
  }

 private:
  std::string path_;
  std::unique_ptr<sim::Renderer> renderer_;
  std::unique_ptr<sim::VideoWriter> writer_;
};

void RunStudy(const StudyCommandOptions& o, const std::string& command_line) {
  const auto start = std::chrono::steady_clock::now();
  // Every check before the folder is touched: flags, the study file, the plant, the names.
  if (o.seeds < 1 || o.seeds > 1000) {
    throw Error("--seeds: expected a number of seeds from 1 to 1000, got " +
                std::to_string(o.seeds));
  }
  const std::string study_file = FindStudy(o.study);
  const sim::StudySpec spec = sim::ReadStudySpec(study_file);
  const sim::Plant plant(spec.plant);
  sim::CheckStudy(plant, spec);
  const std::vector<std::string> files = ResultFiles(spec, o.seeds);
  CheckOutputFolder(o.out, files, o.force, {study_file, spec.plant, o.python});
  if (o.video && !sim::VideoAvailable()) {
    throw Error(
        "--video: this cml was built without EGL; install libegl-dev and reconfigure "
        "with -DCML_SIM_VIDEO=ON");
  }
  CreateOutputFolder(o.out);
  io::StagedFolder staged(o.out);
  const std::string& folder = staged.path();
  auto say = [&](const char* format, auto... args) {
    if (o.quiet) return;
    std::printf(format, args...);
    std::fflush(stdout);
  };

  // Per seed: explore, fit once, every task under every controller.
  std::map<std::string, std::vector<sim::TaskResult>> results;  // by task and controller
  Json exploration_runs = Json::array(), fit_runs = Json::array();
  Json runs = Json::object();
  std::vector<std::string> videos;
  int features = 0;
  double fit_sum = 0.0, fit_max = 0.0, tasks_s = 0.0;
  for (int seed = 1; seed <= o.seeds; ++seed) {
    say("cml study %s: seed %d: exploring %g s, fitting...\n", spec.name.c_str(), seed,
        spec.explore_seconds);
    const sim::StudyModel model = sim::ExploreAndFit(plant, spec, static_cast<std::uint64_t>(seed));
    io::SaveModel(*model.model, InFolder(folder, ModelName(seed)), &model.fit);
    features = model.model->num_features();
    fit_sum += model.fit_s;
    fit_max = std::max(fit_max, model.fit_s);
    exploration_runs.push_back({{"seed", seed},
                                {"samples", model.log.rows()},
                                {"episodes", model.log.episodes},
                                {"falls", model.log.falls},
                                {"safety_steps", model.log.safety_steps},
                                {"wall_s", model.explore_s}});
    Json selected = Json::object();
    for (const auto& out : model.model->data().outputs) selected[out.target] = out.selected.size();
    fit_runs.push_back({{"seed", seed},
                        {"samples", model.fit.samples},
                        {"fit_s", model.fit_s},
                        {"selected", selected}});
    say("  %d features, fit %.1f s; tasks:", features, model.fit_s);
    const auto tasks_start = std::chrono::steady_clock::now();
    for (const sim::StudyTask& task : spec.tasks) {
      for (const char* controller : kControllers) {
        std::unique_ptr<TaskVideo> video;
        if (o.video && seed == 1) {
          video =
              std::make_unique<TaskVideo>(InFolder(folder, task.name + "_" + controller + ".mp4"));
        }
        sim::TaskResult r =
            std::string(controller) == "learned"
                ? sim::RunTask(plant, task, *model.model, spec.controller, {},
                               video ? video->Callback() : sim::EpisodeStepCallback{})
                : sim::RunOracleTask(plant, task, *model.model, spec.controller,
                                     video ? video->Callback() : sim::EpisodeStepCallback{});
        if (video) {
          video->Close();
          videos.push_back(task.name + "_" + controller + ".mp4");
        }
        const std::string csv = CsvName(task.name, controller, seed);
        io::WriteFileAtomically(InFolder(folder, csv), sim::FormatEpisodeCsv(r.episode));
        runs[task.name][controller].push_back(RunToJson(r, seed, csv));
        say(" %s %s", task.name.c_str(), r.fell ? "fell" : r.success ? "ok" : "missed");
        r.episode.record = {};  // the CSV has it
        results[task.name + "/" + controller].push_back(std::move(r));
      }
    }
    tasks_s += SecondsSince(tasks_start);
    say("%s", "\n");
  }

  // The summary, JSON then Markdown; the figures read the JSON.
  Json tasks = Json::object();
  for (const sim::StudyTask& task : spec.tasks) {
    Json t = TaskToJson(task);
    for (const char* controller : kControllers) {
      t[controller] = {
          {"runs", runs[task.name][controller]},
          {"summary", SummaryToJson(sim::Summarize(results[task.name + "/" + controller]))}};
    }
    tasks[task.name] = t;
  }
  const std::vector<std::string> action = spec.action.empty() ? plant.action_names() : spec.action;
  Json summary = {
      {"format", sim::kStudyFormat},
      {"version", sim::kStudyVersion},
      {"command", command_line},
      {"study", spec.name},
      {"study_file", study_file},
      {"plant", spec.plant},
      {"seeds", o.seeds},
      {"controllers", kControllers},
      {"oracle",
       {{"horizon", std::max(1, spec.controller.horizon)},
        {"relative_step", sim::OracleModel::kDefaultRelativeStep},
        {"controller_horizon", 1},
        {"estimate_disturbance", false}}},
      {"exploration", {{"seconds", spec.explore_seconds}, {"runs", exploration_runs}}},
      {"model",
       {{"degree", spec.degree},
        {"state", spec.state},
        {"action", action},
        {"criterion", "bic"},
        {"features", features},
        {"controller", {{"horizon", spec.controller.horizon}, {"gain", spec.controller.gain}}},
        {"fit_s", {{"mean", fit_sum / o.seeds}, {"max", fit_max}}},
        {"runs", fit_runs}}},
      {"tasks", tasks},
      {"videos", videos},
  };
  io::WriteFileAtomically(InFolder(folder, "summary.json"), summary.dump(2) + "\n");
  auto t0 = std::chrono::steady_clock::now();
  const std::string note = RunPlotScript(o.python, "plot_study.py", folder);
  std::vector<std::string> figures;
  for (const sim::StudyTask& task : spec.tasks) {
    if (note.empty() && IsFile(InFolder(folder, task.name + ".png")))
      figures.push_back(task.name + ".png");
  }
  summary["figures"] = figures;
  if (!note.empty()) summary["figures_skipped"] = note;
  summary["timing_s"] = {{"fit", fit_sum},
                         {"tasks", tasks_s},
                         {"figures", SecondsSince(t0)},
                         {"total", SecondsSince(start)}};
  io::WriteFileAtomically(InFolder(folder, "summary.json"), summary.dump(2) + "\n");
  io::WriteFileAtomically(InFolder(folder, "summary.md"),
                          SummaryMarkdown(summary, spec, figures, note));
  staged.Commit(files);
  if (!note.empty()) say("figures skipped: %s\n", note.c_str());
  if (!o.quiet) std::printf("%s", SummaryMarkdown(summary, spec, figures, note).c_str());
  say("wrote %s in %.1f s\n", InFolder(o.out, "summary.md").c_str(), SecondsSince(start));
}

}  // namespace

std::string FindStudy(const std::string& name) {
  if (IsFile(name)) return name;
  std::string source = std::string(CML_STUDIES_DIR) + "/" + name + ".json";
  if (IsFile(source)) return source;
  throw Error("study " + Quoted(name) + ": neither a file nor a study in " + CML_STUDIES_DIR +
              " (wholebody)");
}

void AddStudyCommand(CLI::App& app) {
  auto o = std::make_shared<StudyCommandOptions>();
  CLI::App* cmd = app.add_subcommand("study", std::string(SimCommandDescription("study")));
  cmd->add_option("study", o->study, "A study file, or the name of one in studies/ (wholebody)")
      ->required();
  cmd->add_option("--out", o->out, "Output folder (created if missing; its parent must exist)")
      ->required();
  cmd->add_option("--seeds", o->seeds, "Seeds 1..N: one exploration and fit each")
      ->capture_default_str();
  cmd->add_option("--python", o->python, "Python with matplotlib for the figures")
      ->capture_default_str();
  cmd->add_flag("--force", o->force, "Replace the results of an earlier run in --out");
  cmd->add_flag("--video", o->video, "Also write one mp4 per task (seed 1; needs EGL)");
  cmd->add_flag("--quiet,-q", o->quiet, "Print nothing on success");
  cmd->callback([o, cmd] {
    std::string command_line = "cml study " + o->study;
    for (const auto* opt : cmd->get_options()) {
      if (opt->count() == 0 || opt->get_name() == "--help" || opt->get_name() == "study") continue;
      command_line += " " + opt->get_name();
      if (opt->get_expected_max() == 0) continue;
      for (const auto& value : opt->results()) command_line += " " + value;
    }
    RunStudy(*o, command_line);
  });
}

}  // namespace cml::cli
