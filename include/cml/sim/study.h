// A study: several tasks on one plant, all from one learned model (docs/wholebody.md).
// A study file (format "cml-study-spec", docs/file-formats.md "Study files") names the
// plant, the exploration, the model's inputs and the tasks; each task is a scripted episode
// (knobs, start pose, targets, an optional push on a body) under the Controller with its
// objective levels and effectors, measured by its metrics over the plant's states.
//
// Per task and controller, a metric's error at a row is the weighted distance of the plant's
// state from the metric's targets, e(s) = sqrt(sum_i w_i (s_i - r_i)^2) = sqrt(2 phi(s)),
// in the units of its variables (m for a hand's offsets). Its settle time is the first row
// time from which e <= tolerance to the end (NaN: never, or the plant failed); its final
// error e at the last row. A task succeeds when the plant did not fail and every metric
// meets its requirement.
#pragma once

#include <Eigen/Dense>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "cml/controller.h"
#include "cml/feature_model.h"
#include "cml/fit.h"
#include "cml/forward_model.h"
#include "cml/objective.h"
#include "cml/online_statistics.h"
#include "cml/sim/plant.h"
#include "cml/sim/plant_exploration.h"
#include "cml/sim/runner.h"

namespace cml::sim {

inline constexpr const char* kStudySpecFormat = "cml-study-spec";
inline constexpr int kStudySpecVersion = 1;
inline constexpr const char* kStudyFormat = "cml-study";  // the summary a study writes
inline constexpr int kStudyVersion = 1;

// What a metric must do for its task to succeed.
enum class MetricRequirement {
  kSettle,  // settle: e <= tolerance from some row to the end
  kAlways,  // e <= tolerance at every row
  kReport,  // measured and reported only
};
const char* ToString(MetricRequirement requirement);  // "settle", "always", "report"

struct TaskMetric {
  std::string name;
  ObjectiveSpec error;  // one level over plant states: e = sqrt(2 phi)
  double tolerance = 0.0;
  MetricRequirement require = MetricRequirement::kSettle;
};

// A constant force on a body, in world axes, for whole action periods: from the first
// period starting at or after start_s while the period starts before start_s + duration_s.
struct TaskPush {
  std::string body;
  Eigen::Vector3d force_n = Eigen::Vector3d::Zero();
  double start_s = 0.0, duration_s = 0.0;
};

struct StudyTask {
  std::string name, description;
  double seconds = 10.0;
  std::vector<std::pair<std::string, double>> knobs;             // set before the reset
  std::vector<std::pair<std::string, double>> start;             // joint values over the start pose
  std::vector<std::pair<std::string, Eigen::Vector3d>> targets;  // world points (m)
  ObjectiveSpec objective;             // the controller's levels, over model outputs
  std::vector<std::string> effectors;  // actions the controller moves; empty: all
  std::vector<TaskPush> pushes;
  std::vector<TaskMetric> metrics;  // the first is the task's final error
};

struct StudySpec {
  std::string source;  // the study file
  std::string name;
  std::string description;
  std::string plant;  // the plant file, resolved against the study file's folder
  double explore_seconds = 240.0;
  int degree = 2;
  std::vector<std::string> state, action;  // the model's inputs; action empty: the plant's
  // The controller of every task: the defaults, with the file's "controller" fields
  // (horizon, gain) over them.
  ControllerOptions controller;
  std::vector<StudyTask> tasks;
};

// Parses a study file's text; source names it in messages. Throws cml::Error naming the
// source, the line and column of a syntax error, or the JSON path of a bad field
// ("wholebody.json: tasks[2].metrics[0].tolerance: expected a number, got a string").
StudySpec ParseStudySpec(std::string_view text, const std::string& source);
StudySpec ReadStudySpec(const std::string& path);

// Checks every name of the spec against the plant (model inputs, knobs, joints, targets,
// effectors, pushed bodies, metric variables) without simulating; objective variables must
// be model outputs (the state inputs). Throws cml::Error naming the task and its field.
void CheckStudy(const Plant& plant, const StudySpec& spec);

// The model of a study: fitted once on one exploration log, then used by every task.
struct StudyModel {
  std::unique_ptr<FeatureModel> model;
  FitSummary fit;
  // The fit's sufficient statistics over the model's own inputs and outputs (the inputs set
  // aside left out, as cml fit --save-stats writes them), its weight unset: the prior of a
  // later learner (docs/contexts.md).
  OnlinePrior prior;
  ExplorationLog log;
  double explore_s = 0.0, fit_s = 0.0;  // wall time
};

// Explores the plant on its own scheme (flat ground, the start pose) for the spec's seconds
// with the seed, then fits degree `degree` over the spec's inputs, lasso + BIC, the
// targets the next state inputs, the action kinds the plant's.
StudyModel ExploreAndFit(const Plant& plant, const StudySpec& spec, std::uint64_t seed);

struct MetricResult {
  std::string name;
  MetricRequirement require = MetricRequirement::kSettle;
  double tolerance = 0.0;
  double final_error = 0.0;    // e at the last row
  double max_error = 0.0;      // the largest e over the rows
  double settle_time_s = 0.0;  // NaN: never
  bool success = false;        // its requirement met (kReport: true)
};

struct TaskResult {
  std::string task;
  bool fell = false;
  bool success = false;
  double final_error = 0.0;    // of the first metric
  double settle_time_s = 0.0;  // of the first metric; NaN: never
  std::vector<MetricResult> metrics;
  EpisodeResult episode;  // columns: t, states, actions, push_x/y/z (N), error_<metric>
};

// Called at the start of every action period, after the task's script: an oracle's Sync.
using StepHook = std::function<void(PlantRun& run, long k)>;

// The episode of one task: a run with the task's knobs and targets, reset to its start,
// the pushes applied through EpisodeOptions::before_step (then hook), under a Controller on
// `model` with `options` (the task's effectors replace options.effectors). The model must
// have the states and actions CheckStudy checked. Throws cml::Error for bad names.
TaskResult RunTask(const Plant& plant, const StudyTask& task, const ForwardModel& model,
                   ControllerOptions options, const StepHook& hook = {},
                   const EpisodeStepCallback& on_step = {});

// The task under the controller on the oracle (oracle.h) in place of the learned model: its
// names, kinds and action box, the oracle's own look-ahead of options.horizon periods (at least
// one) at controller horizon 1, no disturbance estimate (the true dynamics have none), synced
// at every step after the task's script; the options otherwise the learned controller's.
TaskResult RunOracleTask(const Plant& plant, const StudyTask& task, const ForwardModel& learned,
                         ControllerOptions options, const EpisodeStepCallback& on_step = {});

// The metrics of a finished episode (exposed for tests): per metric, its error channel.
void ComputeTaskMetrics(const StudyTask& task, TaskResult& result);

// Summary over seeds of one task and controller.
struct TaskSummary {
  int runs = 0, successes = 0, falls = 0;
  double success_rate = 0.0;
  double mean_final_error = 0.0, median_final_error = 0.0, max_final_error = 0.0;
  double median_settle_time_s = 0.0;  // of the settled runs; NaN when none settled
};
TaskSummary Summarize(const std::vector<TaskResult>& runs);

}  // namespace cml::sim
