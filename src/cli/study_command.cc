// cml study: a study file's tasks from one learned model per seed (docs/wholebody.md).
// Explore and fit per seed, every task under each controller, one CSV per task, controller
// and seed, figures, videos, summary.json and summary.md, published together.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "cli_util.h"
#include "cml/error.h"
#include "cml/io/atomic_file.h"
#include "cml/io/model_json.h"
#include "cml/sim/contexts.h"
#include "cml/sim/oracle.h"
#include "cml/sim/paper_plant.h"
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
  // cml study contexts only (its defaults: ContextStudyOptions'): which contexts and
  // controllers, and shorter runs for tests.
  std::string contexts, controllers;
  double explore_seconds = 0.0, seconds = 0.0, change_at = 0.0, curve_seconds = 0.0;
  // humanoid_push's ladder of pushes (its defaults: HumanoidPushOptions').
  double push_step = 0.0, push_max = 0.0;
  std::string humanoid_plant = std::string(CML_PLANTS_DIR) + "/humanoid.json";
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
  if (!o.contexts.empty() || !o.controllers.empty() || o.explore_seconds != 0.0 ||
      o.push_step != 0.0 || o.push_max != 0.0 || o.seconds != 0.0 || o.change_at != 0.0 ||
      o.curve_seconds != 0.0) {
    throw Error(
        "--contexts, --controllers, --explore-seconds, --seconds, --change-at, "
        "--curve-seconds, --push-step, --push-max: apply to cml study contexts only");
  }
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
  const auto say = ProgressPrinter(o.quiet);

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

// --- cml study contexts (docs/contexts.md) ---

constexpr const char* kContextsStudy = "contexts";
// The learning curve's levels, multiples of the batch reference's held-out error.
constexpr double kCurveLevels[] = {2.0, 1.25};

std::string ContextCsvName(const std::string& context, std::string_view arms, int seed) {
  return context + "_" + std::string(arms) + "_seed" + std::to_string(seed) + ".csv";
}

// The names of a comma-separated list, each one of `known` (all of them when empty).
std::vector<std::string> PickNames(const std::string& text, const std::vector<std::string>& known,
                                   const std::string& flag) {
  if (text.empty()) return known;
  std::vector<std::string> names;
  std::size_t begin = 0;
  while (begin <= text.size()) {
    const std::size_t end = std::min(text.find(',', begin), text.size());
    const std::string name = text.substr(begin, end - begin);
    if (std::find(known.begin(), known.end(), name) == known.end()) {
      throw Error(flag + ": expected names among " + JoinNames(known) + ", got " + Quoted(name));
    }
    if (std::find(names.begin(), names.end(), name) == names.end()) names.push_back(name);
    begin = end + 1;
  }
  return names;
}

// Mean of a series over the rows with t in [from, to) (NaN values skipped; NaN when none).
double MeanOver(const sim::RampSeries& s, const std::vector<double>& v, double from, double to) {
  double sum = 0.0;
  int count = 0;
  for (std::size_t i = 0; i < v.size() && i < s.size(); ++i) {
    if (s.t[i] >= from - 1e-9 && s.t[i] < to - 1e-9 && std::isfinite(v[i])) {
      sum += v[i];
      ++count;
    }
  }
  return count > 0 ? sum / count : std::nan("");
}

double Median(std::vector<double> v) {
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return !std::isfinite(x); }), v.end());
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

Json ContextRunToJson(const sim::RampRun& r, const sim::ContextStudyOptions& options, int seed,
                      const std::string& csv) {
  const sim::RampMetrics& m = r.metrics;
  const sim::RampSeries& s = r.series;
  long failed = 0;
  for (const sim::EpisodeRefit& refit : r.refits) failed += refit.record.ok ? 0 : 1;
  Json run = {{"seed", seed},
              {"rolled_m", Number(m.rolled_after_change_m)},
              {"recovery_s", Number(m.recovery_s)},
              {"fell", m.fell},
              {"end_status", m.end_status},
              {"rolled_total_m", m.rolled_m},
              {"max_rolled_m", m.max_rolled_m},
              {"max_slip_mps", m.max_slip_mps},
              {"max_slip_after_change_mps", Number(m.max_slip_after_change_mps)}};
  const double change = m.change_s, end = s.size() > 0 ? s.t.back() + 1.0 : 0.0;
  run["prediction_error"] =
      s.prediction_error.empty()
          ? Json(nullptr)
          : Json{
                {"before", Number(MeanOver(s, s.prediction_error, 0.0, change))},
                {"first_second_after", Number(MeanOver(s, s.prediction_error, change, change + 1))},
                {"last_window", Number(MeanOver(s, s.prediction_error,
                                                end - 1.0 - options.ramp.final_window_s, end))}};
  run["refits"] = r.refits.size();
  run["failed_refits"] = failed;
  Json statuses = Json::object();
  for (const auto& [status, count] : m.controller_status_counts) statuses[status] = count;
  run["controller_status_steps"] = statuses;
  run["csv"] = csv;
  return run;
}

Json ContextSummaryToJson(const std::vector<sim::RampRun>& runs) {
  std::vector<double> rolled, recovery;
  int falls = 0, recovered = 0;
  double worst = 0.0;
  for (const sim::RampRun& r : runs) {
    rolled.push_back(r.metrics.rolled_after_change_m);
    worst = std::max(worst, std::abs(r.metrics.rolled_after_change_m));
    falls += r.metrics.fell ? 1 : 0;
    if (std::isfinite(r.metrics.recovery_s)) {
      ++recovered;
      recovery.push_back(r.metrics.recovery_s);
    }
  }
  return {{"runs", runs.size()},       {"falls", falls},
          {"recovered", recovered},    {"median_rolled_m", Number(Median(rolled))},
          {"max_abs_rolled_m", worst}, {"median_recovery_s", Number(Median(recovery))}};
}

Json CurveToJson(const sim::LearningCurve& c, int seed) {
  Json levels = Json::array();
  for (double level : kCurveLevels) {
    const double error = level * c.reference_error;
    const auto samples = [&](const std::vector<double>& e) {
      const long n = sim::SamplesToReach(c.samples, e, error);
      return n < 0 ? Json(nullptr) : Json(n);
    };
    levels.push_back({{"times_reference", level},
                      {"error", error},
                      {"scratch_samples", samples(c.scratch)},
                      {"bootstrapped_samples", samples(c.bootstrapped)}});
  }
  Json scratch = Json::array(), bootstrapped = Json::array();
  for (std::size_t i = 0; i < c.samples.size(); ++i) {
    scratch.push_back(Number(c.scratch[i]));
    bootstrapped.push_back(Number(c.bootstrapped[i]));
  }
  return {{"seed", seed},
          {"stream_samples", c.stream_samples},
          {"heldout_samples", c.heldout_samples},
          {"stream_falls", c.stream_falls},
          {"heldout_falls", c.heldout_falls},
          {"stream_dropped_rows", c.stream_dropped_rows},
          {"heldout_dropped_rows", c.heldout_dropped_rows},
          {"reference_error", c.reference_error},
          {"frozen_error", c.frozen_error},
          {"levels", levels},
          {"samples", c.samples},
          {"scratch_error", scratch},
          {"bootstrapped_error", bootstrapped}};
}

Json CurveSummaryToJson(const Json& runs) {
  Json levels = Json::array();
  for (std::size_t l = 0; l < std::size(kCurveLevels); ++l) {
    std::vector<double> scratch, bootstrapped;
    int scratch_never = 0, bootstrapped_never = 0;
    for (const Json& run : runs) {
      const Json& level = run["levels"][l];
      if (level["scratch_samples"].is_null()) {
        ++scratch_never;
      } else {
        scratch.push_back(level["scratch_samples"].get<double>());
      }
      if (level["bootstrapped_samples"].is_null()) {
        ++bootstrapped_never;
      } else {
        bootstrapped.push_back(level["bootstrapped_samples"].get<double>());
      }
    }
    levels.push_back({{"times_reference", kCurveLevels[l]},
                      {"median_scratch_samples", Number(Median(scratch))},
                      {"median_bootstrapped_samples", Number(Median(bootstrapped))},
                      {"scratch_never", scratch_never},
                      {"bootstrapped_never", bootstrapped_never}});
  }
  return {{"levels", levels}};
}

// --- humanoid_push (docs/contexts.md) ---

constexpr const char* kHumanoidPush = "humanoid_push";
// Its controllers, in this order: the arms held, then the ramp contexts' four.
constexpr sim::ContextArms kPushArms[] = {
    sim::ContextArms::kNone, sim::ContextArms::kFrozen, sim::ContextArms::kOnline,
    sim::ContextArms::kBootstrapped, sim::ContextArms::kOracle};

std::string HumanoidModelName(int seed) {
  return "humanoid_model_seed" + std::to_string(seed) + ".json";
}

Json PushEpisodeToJson(const sim::PushEpisode& e) {
  return {{"impulse_ns", e.impulse_ns},      {"fell", e.fell},
          {"end_status", e.end_status},      {"seconds", e.seconds},
          {"max_tilt_rad", e.max_tilt_rad},  {"refits", e.refits},
          {"failed_refits", e.failed_refits}};
}

Json PushRunToJson(const sim::HumanoidPushResult& r, int seed) {
  Json ladder = Json::array();
  for (const sim::PushEpisode& e : r.episodes) ladder.push_back(PushEpisodeToJson(e));
  return {{"seed", seed},
          {"largest_push_survived_ns",
           r.largest_push_survived_ns < 0.0 ? Json(nullptr) : Json(r.largest_push_survived_ns)},
          {"first_fall_ns", Number(r.first_fall_ns)},
          {"fell", r.fell},
          {"nominal", PushEpisodeToJson(r.nominal)},
          {"ladder", ladder}};
}

Json PushSummaryToJson(const std::vector<sim::HumanoidPushResult>& runs) {
  std::vector<double> survived;
  int falls = 0;
  double low = std::numeric_limits<double>::infinity(), high = -low;
  for (const sim::HumanoidPushResult& r : runs) {
    falls += r.fell ? 1 : 0;
    survived.push_back(r.largest_push_survived_ns);
    low = std::min(low, r.largest_push_survived_ns);
    high = std::max(high, r.largest_push_survived_ns);
  }
  const auto pushed = [](double v) {
    return !std::isfinite(v) || v < 0.0 ? Json(nullptr) : Json(v);
  };
  return {{"runs", runs.size()},
          {"falls", falls},
          {"median_largest_push_survived_ns", pushed(Median(survived))},
          {"min_largest_push_survived_ns", pushed(low)},
          {"max_largest_push_survived_ns", pushed(high)}};
}

std::string PushMarkdown(const Json& push) {
  const auto cell = [](const Json& j) {
    return j.is_null() ? std::string("none") : Fixed(j.get<double>(), 1);
  };
  std::string md =
      "## humanoid_push\n\n" + push["description"].get<std::string>() +
      " Largest push survived: the largest impulse of the ladder (" +
      Fixed(push["push_step_ns"].get<double>(), 1) + " N s steps up to " +
      Fixed(push["push_max_ns"].get<double>(), 1) +
      " N s) before the first fall (none: fell without a push); falls: seeds that fell under the "
      "nominal push of " +
      Fixed(push["push_ns"].get<double>(), 1) +
      " N s.\n\n| controller | largest push survived (median, min, max; N s) | falls |\n"
      "|---|---|---|\n";
  for (const auto& controller : push["controllers"]) {
    const Json& s = push[controller.get<std::string>()]["summary"];
    md += "| " + controller.get<std::string>() + " | " +
          cell(s["median_largest_push_survived_ns"]) + ", " +
          cell(s["min_largest_push_survived_ns"]) + ", " + cell(s["max_largest_push_survived_ns"]) +
          " | " + std::to_string(s["falls"].get<int>()) + "/" +
          std::to_string(s["runs"].get<int>()) + " |\n";
  }
  return md + "\n";
}

std::string ContextsMarkdown(const Json& summary, const std::vector<std::string>& figures,
                             const std::string& note) {
  const auto num = [](const Json& j) { return j.is_null() ? std::nan("") : j.get<double>(); };
  std::string md = "# cml study contexts: results\n\nCommand: `" +
                   summary["command"].get<std::string>() + "`\n\n";
  // The ramp's contexts, when any ran.
  bool ramp = false;
  for (const auto& [name, context] : summary["contexts"].items())
    ramp = ramp || name != kHumanoidPush;
  if (ramp) {
    md += "The paper's uBot on the " + Fixed(summary["ramp"]["slope_deg"].get<double>(), 0) +
          " deg ramp under its learned arm controller, a context's knobs changed at " +
          Fixed(summary["change_s"].get<double>(), 1) + " s of " +
          Fixed(summary["ramp"]["seconds"].get<double>(), 0) + " s; " +
          std::to_string(summary["seeds"].get<int>()) +
          " seeds (one exploration and fit each). rolled: down the ramp from the change to the "
          "end (m, > 0 downhill, the root's position); recovery: the time after the change from "
          "which |ground speed| < " +
          Fixed(summary["ramp"]["settle_speed_mps"].get<double>() * 100, 0) +
          " cm/s to the end (never: not within the run).\n\n";
    md +=
        "| context | controller | rolled (median, max abs) | recovery (median) | recovered | falls "
        "|\n|---|---|---|---|---|---|\n";
    for (const auto& [name, context] : summary["contexts"].items()) {
      if (name == kHumanoidPush) continue;
      for (const auto& controller : summary["controllers"]) {
        const Json& s = context[controller.get<std::string>()]["summary"];
        md += "| " + name + " | " + controller.get<std::string>() + " | " +
              Fixed(num(s["median_rolled_m"]), 3) + ", " + Fixed(num(s["max_abs_rolled_m"]), 3) +
              " | " +
              (s["median_recovery_s"].is_null() ? std::string("never")
                                                : Fixed(num(s["median_recovery_s"]), 2) + " s") +
              " | " + std::to_string(s["recovered"].get<int>()) + "/" +
              std::to_string(s["runs"].get<int>()) + " | " + std::to_string(s["falls"].get<int>()) +
              " |\n";
      }
    }
    md +=
        "\nSamples of the new context to reach a held-out one-step error (wheel velocities, "
        "RMS) of a multiple of a batch fit's on the whole stream (median over seeds; never: "
        "seeds that did not):\n\n| context | level | scratch | bootstrapped |\n|---|---|---|---|\n";
    for (const auto& [name, context] : summary["contexts"].items()) {
      if (!context.contains("learning_curve")) continue;
      for (const Json& level : context["learning_curve"]["summary"]["levels"]) {
        const auto cell = [&](const char* median, const char* never) {
          return Fixed(num(level[median]), 0) + " (never " +
                 std::to_string(level[never].get<int>()) + ")";
        };
        md += "| " + name + " | " + Fixed(level["times_reference"].get<double>(), 2) + " x | " +
              cell("median_scratch_samples", "scratch_never") + " | " +
              cell("median_bootstrapped_samples", "bootstrapped_never") + " |\n";
      }
    }
    md += "\n";
  }
  if (summary["contexts"].contains(kHumanoidPush)) {
    md += PushMarkdown(summary["contexts"][kHumanoidPush]);
  }
  if (figures.empty()) {
    md += "Figures skipped: " + note + ".\n";
  } else {
    for (const auto& name : figures)
      md.append("![").append(name).append("](").append(name).append(")\n\n");
  }
  return md;
}

void RunContextsStudy(const StudyCommandOptions& o, const std::string& command_line) {
  const auto start = std::chrono::steady_clock::now();
  // Every check before the folder is touched.
  if (o.seeds < 1 || o.seeds > 1000) {
    throw Error("--seeds: expected a number of seeds from 1 to 1000, got " +
                std::to_string(o.seeds));
  }
  if (o.video) throw Error("--video: cml study contexts writes no videos");
  sim::ContextStudyOptions options;
  if (o.explore_seconds != 0.0) options.explore_seconds = o.explore_seconds;
  if (o.seconds != 0.0) options.ramp.seconds = o.seconds;
  if (o.change_at != 0.0) options.change_s = o.change_at;
  if (o.curve_seconds != 0.0) options.curve_seconds = options.heldout_seconds = o.curve_seconds;
  try {
    options.Validate();
  } catch (const Error& e) {
    throw Error(std::string("--explore-seconds, --seconds, --change-at, --curve-seconds: ") +
                e.what());
  }
  std::vector<sim::RampContext> all = sim::UbotContexts(options.change_s);
  std::vector<std::string> known, known_arms;
  for (const auto& c : all) known.push_back(c.name);
  known.emplace_back(kHumanoidPush);
  for (sim::ContextArms a : sim::kAllContextArms) known_arms.emplace_back(sim::ToString(a));
  known_arms.emplace_back(sim::ToString(sim::ContextArms::kNone));
  const std::vector<std::string> picked = PickNames(o.contexts, known, "--contexts");
  const std::vector<std::string> picked_arms =
      PickNames(o.controllers, known_arms, "--controllers");
  const auto is_picked = [&](std::string_view arm) {
    return std::find(picked_arms.begin(), picked_arms.end(), arm) != picked_arms.end();
  };
  std::vector<sim::RampContext> contexts;
  for (const auto& c : all) {
    if (std::find(picked.begin(), picked.end(), c.name) != picked.end()) contexts.push_back(c);
  }
  // The ramp's contexts take the four controllers ("none" is humanoid_push's alone).
  std::vector<sim::ContextArms> arms;
  std::vector<std::string> arms_names;
  for (sim::ContextArms a : sim::kAllContextArms) {
    if (!is_picked(sim::ToString(a))) continue;
    arms.push_back(a);
    arms_names.emplace_back(sim::ToString(a));
  }
  const sim::Plant plant(sim::PaperPlantSpec());
  sim::CheckContexts(plant, contexts, options);
  const sim::StudySpec spec = sim::PaperModelSpec(plant, options.explore_seconds);
  // humanoid_push: its plant, options and controllers, checked here too.
  const bool push_study = std::find(picked.begin(), picked.end(), kHumanoidPush) != picked.end();
  sim::HumanoidPushOptions push;
  if (o.explore_seconds != 0.0) push.explore_seconds = o.explore_seconds;
  if (o.push_step != 0.0) push.push_step_ns = o.push_step;
  if (o.push_max != 0.0) push.push_max_ns = o.push_max;
  if (o.push_step != 0.0 && o.push_max == 0.0)
    push.push_max_ns = std::max(push.push_max_ns, o.push_step);
  std::vector<sim::ContextArms> push_arms;
  std::unique_ptr<sim::Plant> humanoid;
  if (push_study) {
    try {
      push.Validate();
    } catch (const Error& e) {
      throw Error(std::string("--explore-seconds, --push-step, --push-max: ") + e.what());
    }
    for (sim::ContextArms a : kPushArms) {
      if (is_picked(sim::ToString(a))) push_arms.push_back(a);
    }
    humanoid = std::make_unique<sim::Plant>(o.humanoid_plant);
    sim::CheckHumanoidPush(*humanoid, push);
  }
  const bool push_needs_model =
      std::any_of(push_arms.begin(), push_arms.end(),
                  [](sim::ContextArms a) { return a != sim::ContextArms::kNone; });
  std::vector<std::string> files = {"summary.json", "summary.md", "prediction_error.png",
                                    "learning_curve.png", "humanoid_push.png"};
  for (int seed = 1; seed <= o.seeds; ++seed) {
    if (!contexts.empty()) files.push_back(ModelName(seed));
    if (push_needs_model) files.push_back(HumanoidModelName(seed));
  }
  for (const auto& c : contexts) {
    for (sim::ContextArms a : arms) {
      for (int seed = 1; seed <= o.seeds; ++seed)
        files.push_back(ContextCsvName(c.name, sim::ToString(a), seed));
    }
  }
  CheckOutputFolder(o.out, files, o.force, {o.python});
  CreateOutputFolder(o.out);
  io::StagedFolder staged(o.out);
  const std::string& folder = staged.path();
  const auto say = ProgressPrinter(o.quiet);

  std::map<std::string, std::vector<sim::RampRun>> results;  // by context and controller
  Json runs = Json::object(), curves = Json::object(), fit_runs = Json::array();
  int features = 0;
  double fit_sum = 0.0, contexts_s = 0.0, curves_s = 0.0;
  for (int seed = 1; seed <= o.seeds && !contexts.empty(); ++seed) {
    say("cml study contexts: seed %d: exploring %g s, fitting...\n", seed, options.explore_seconds);
    const sim::StudyModel model = sim::ExploreAndFit(plant, spec, static_cast<std::uint64_t>(seed));
    io::SaveModel(*model.model, InFolder(folder, ModelName(seed)), &model.fit);
    features = model.model->num_features();
    fit_sum += model.fit_s;
    fit_runs.push_back({{"seed", seed},
                        {"samples", model.fit.samples},
                        {"inputs", model.model->num_inputs()},
                        {"fit_s", model.fit_s},
                        {"exploration_falls", model.log.falls}});
    for (const sim::RampContext& context : contexts) {
      say("  %s:", context.name.c_str());
      auto t0 = std::chrono::steady_clock::now();
      for (sim::ContextArms a : arms) {
        sim::RampRun r = sim::RunContext(plant, model, context, a, options);
        const std::string controller(sim::ToString(a));
        const std::string csv = ContextCsvName(context.name, controller, seed);
        io::WriteFileAtomically(InFolder(folder, csv), sim::FormatContextCsv(r.series));
        runs[context.name][controller].push_back(ContextRunToJson(r, options, seed, csv));
        say(" %s %s%.3f m", controller.c_str(), r.metrics.fell ? "fell " : "",
            r.metrics.rolled_after_change_m);
        r.series = {};  // the CSV has it
        results[context.name + "/" + controller].push_back(std::move(r));
      }
      contexts_s += SecondsSince(t0);
      t0 = std::chrono::steady_clock::now();
      const sim::LearningCurve curve = sim::MeasureLearningCurve(plant, model, context, options,
                                                                 static_cast<std::uint64_t>(seed));
      curves[context.name].push_back(CurveToJson(curve, seed));
      curves_s += SecondsSince(t0);
      say("; curve %.1f s\n", SecondsSince(t0));
    }
  }

  // humanoid_push: per seed a model of the arms (when a controller needs one), then the ladder
  // under each controller.
  std::map<std::string, std::vector<sim::HumanoidPushResult>> push_results;
  Json push_runs = Json::object(), push_fits = Json::array();
  double push_s = 0.0;
  for (int seed = 1; seed <= o.seeds && push_study; ++seed) {
    const auto t0 = std::chrono::steady_clock::now();
    std::optional<sim::StudyModel> model;
    if (push_needs_model) {
      say("cml study contexts: humanoid_push: seed %d: exploring %g s, fitting...\n", seed,
          push.explore_seconds);
      model = sim::ExploreAndFit(*humanoid, sim::HumanoidPushModelSpec(*humanoid, push),
                                 static_cast<std::uint64_t>(seed));
      io::SaveModel(*model->model, InFolder(folder, HumanoidModelName(seed)), &model->fit);
      push_fits.push_back({{"seed", seed},
                           {"samples", model->fit.samples},
                           {"inputs", model->model->num_inputs()},
                           {"features", model->model->num_features()},
                           {"fit_s", model->fit_s},
                           {"exploration_falls", model->log.falls}});
    }
    say("%s", "  humanoid_push:");
    for (sim::ContextArms a : push_arms) {
      sim::HumanoidPushResult r =
          sim::RunHumanoidPush(*humanoid, model ? &*model : nullptr, a, push);
      const std::string controller(sim::ToString(a));
      push_runs[controller].push_back(PushRunToJson(r, seed));
      say(" %s %g N s", controller.c_str(), r.largest_push_survived_ns);
      push_results[controller].push_back(std::move(r));
    }
    push_s += SecondsSince(t0);
    say("%s", "\n");
  }

  Json contexts_json = Json::object();
  for (const sim::RampContext& context : contexts) {
    Json changes = Json::array();
    for (const sim::RampChange& c : context.changes)
      changes.push_back({{"knob", c.knob}, {"value", c.value}});
    Json c = {
        {"description", context.description}, {"change_s", options.change_s}, {"changes", changes}};
    for (sim::ContextArms a : arms) {
      const std::string controller(sim::ToString(a));
      c[controller] = {{"runs", runs[context.name][controller]},
                       {"summary", ContextSummaryToJson(results[context.name + "/" + controller])}};
    }
    c["learning_curve"] = {{"runs", curves[context.name]},
                           {"summary", CurveSummaryToJson(curves[context.name])}};
    contexts_json[context.name] = c;
  }
  if (push_study) {
    Json names = Json::array();
    for (sim::ContextArms a : push_arms) names.push_back(sim::ToString(a));
    Json c = {
        {"description", "The humanoid (" + humanoid->source() +
                            ") standing under its LQR; its floor's friction to " +
                            Fixed(push.slippery_friction, 2) + " at " + Fixed(push.change_s, 1) +
                            " s, its torso pushed (" + push.push_knob + ", " +
                            Fixed(humanoid->spec()
                                      .knobs[static_cast<std::size_t>(
                                          std::find(humanoid->knob_names().begin(),
                                                    humanoid->knob_names().end(), push.push_knob) -
                                          humanoid->knob_names().begin())]
                                      .duration_s,
                                  2) +
                            " s) at " + Fixed(push.push_s, 1) + " s, each episode " +
                            Fixed(push.seconds, 1) + " s."},
        {"plant", humanoid->source()},
        {"friction_knob", push.friction_knob},
        {"slippery_friction", push.slippery_friction},
        {"change_s", push.change_s},
        {"push_knob", push.push_knob},
        {"push_s", push.push_s},
        {"seconds", push.seconds},
        {"push_step_ns", push.push_step_ns},
        {"push_max_ns", push.push_max_ns},
        {"push_ns", push.push_ns},
        {"objective", push.objective},
        {"horizon", push.controller.horizon},
        {"model",
         {{"degree", push.degree},
          {"state", push.state},
          {"action", humanoid->action_names()},
          {"explore_seconds", push.explore_seconds},
          {"runs", push_fits}}},
        {"controllers", names}};
    for (sim::ContextArms a : push_arms) {
      const std::string controller(sim::ToString(a));
      c[controller] = {{"runs", push_runs[controller]},
                       {"summary", PushSummaryToJson(push_results[controller])}};
    }
    contexts_json[kHumanoidPush] = c;
  }
  const MemoryOptions memory = [&] {
    MemoryOptions m = options.memory;
    m.sample_period = plant.action_period_s();
    return m;
  }();
  Json summary = {
      {"format", sim::kStudyFormat},
      {"version", sim::kStudyVersion},
      {"command", command_line},
      {"study", kContextsStudy},
      {"plant", plant.source()},
      {"seeds", o.seeds},
      {"controllers", arms_names},
      {"change_s", options.change_s},
      {"ramp",
       {{"slope_deg", options.ramp.slope_deg},
        {"seconds", options.ramp.seconds},
        {"settle_speed_mps", options.ramp.settle_speed_mps},
        {"final_window_s", options.ramp.final_window_s},
        {"objective", ToString(options.ramp.objective)}}},
      {"model",
       {{"degree", spec.degree},
        {"state", spec.state},
        {"action", spec.action},
        {"criterion", "bic"},
        {"features", features},
        {"explore_seconds", options.explore_seconds},
        {"runs", fit_runs}}},
      {"learner",
       {{"memory", ToString(memory.kind)},
        {"forgetting_s", memory.forgetting_s},
        {"refit_hz", options.refit_hz},
        {"threaded", false},
        {"prior_weight",
         options.prior_weight > 0.0 ? options.prior_weight : memory.SettledWeight()}}},
      {"learning_curve",
       {{"stream_seconds", options.curve_seconds},
        {"heldout_seconds", options.heldout_seconds},
        {"refit_hz", options.curve_refit_hz},
        {"fall_margin_s", options.fall_margin_s},
        {"memory", "all"},
        {"levels_times_reference", kCurveLevels}}},
      {"contexts", contexts_json},
  };
  io::WriteFileAtomically(InFolder(folder, "summary.json"), summary.dump(2) + "\n");
  const auto t0 = std::chrono::steady_clock::now();
  const std::string note = RunPlotScript(o.python, "plot_contexts.py", folder);
  std::vector<std::string> figures;
  for (const char* name : {"prediction_error.png", "learning_curve.png", "humanoid_push.png"}) {
    if (note.empty() && IsFile(InFolder(folder, name))) figures.emplace_back(name);
  }
  summary["figures"] = figures;
  if (!note.empty()) summary["figures_skipped"] = note;
  summary["timing_s"] = {
      {"fit", fit_sum},          {"contexts", contexts_s},      {"learning_curves", curves_s},
      {"humanoid_push", push_s}, {"figures", SecondsSince(t0)}, {"total", SecondsSince(start)}};
  io::WriteFileAtomically(InFolder(folder, "summary.json"), summary.dump(2) + "\n");
  const std::string md = ContextsMarkdown(summary, figures, note);
  io::WriteFileAtomically(InFolder(folder, "summary.md"), md);
  staged.Commit(files);
  if (!note.empty()) say("figures skipped: %s\n", note.c_str());
  if (!o.quiet) std::printf("%s", md.c_str());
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
  cmd->add_option("study", o->study,
                  "A study file, the name of one in studies/ (wholebody), or contexts (the uBot's "
                  "changing contexts, docs/contexts.md)")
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
  cmd->add_option("--contexts", o->contexts,
                  "contexts only: the contexts to run, comma-separated (default: payload, "
                  "slippery, steeper, weak_motor, humanoid_push)");
  cmd->add_option("--controllers", o->controllers,
                  "contexts only: the controllers, comma-separated (default: frozen, online, "
                  "bootstrapped, oracle, none; none: humanoid_push's arms held)");
  cmd->add_option(
      "--explore-seconds", o->explore_seconds,
      "contexts only: exploration per seed in s (default 240 for the uBot, 60 for the humanoid)");
  cmd->add_option("--seconds", o->seconds, "contexts only: each ramp run in s (default 30)");
  cmd->add_option("--change-at", o->change_at,
                  "contexts only: the change's time in s (default 10)");
  cmd->add_option("--curve-seconds", o->curve_seconds,
                  "contexts only: the learning curve's stream and held-out log in s each "
                  "(default 60)");
  cmd->add_option("--push-step", o->push_step,
                  "contexts only: humanoid_push's ladder step in N s (default 0.5)");
  cmd->add_option("--push-max", o->push_max,
                  "contexts only: humanoid_push's largest push in N s (default 30)");
  cmd->callback([o, cmd] {
    std::string command_line = "cml study " + o->study;
    for (const auto* opt : cmd->get_options()) {
      if (opt->count() == 0 || opt->get_name() == "--help" || opt->get_name() == "study") continue;
      command_line += " " + opt->get_name();
      if (opt->get_expected_max() == 0) continue;
      for (const auto& value : opt->results()) command_line += " " + value;
    }
    if (o->study == kContextsStudy && !IsFile(o->study)) {
      RunContextsStudy(*o, command_line);
    } else {
      RunStudy(*o, command_line);
    }
  });
}

}  // namespace cml::cli
