// One episode of any plant (plant.h), optionally under a Controller through its learned
// model: records named channels, computes metrics, calls back every step (for video).
//
// Each action period k (t_k = t_0 + k / action rate, t_0 the run's time at the start):
//   the controller, if any, maps the plant's state to the model's state inputs by name
//   (VariableMap), steps from (s_k, a_{k-1} applied) and its actions are written into the
//   plant's action vector by name (plant actions the model does not have keep the values
//   they had at the start); row k is recorded (t_k, every state, every action as the plant
//   applies it from t_k on after its limits, the channels, the controller's status); the
//   plant steps. The last row is the state the episode ended in (after the last step or at a
//   failure), its actions and status repeating the step before.
//
// Metrics (docs/plants.md, "Episodes"): the objective phi (a sum of weighted squares over
// plant states, objective.h) is evaluated on the plant's measured state at every row.
// Settled: phi <= threshold = max(settle_tolerance, settle_fraction x phi at the start);
// settle_time_s is the first row time from which phi stays at or below the threshold to the
// end, NaN ("never") when the last row is above it or the plant failed. final_error is phi
// at the last row.
#pragma once

#include <Eigen/Dense>
#include <functional>
#include <string>
#include <string_view>
#include <tuple>
#include <utility>
#include <vector>

#include "cml/controller.h"
#include "cml/objective.h"
#include "cml/online_learner.h"
#include "cml/sim/plant.h"

namespace cml::sim {

inline constexpr const char* kRunFormat = "cml-run";
inline constexpr int kRunVersion = 1;

// An extra channel an experiment records: its name and how to read it from the run.
struct EpisodeChannel {
  std::string name;
  std::function<double(const PlantRun& run)> read;
};

struct EpisodeOptions {
  double seconds = 10.0;  // simulated time, (0, 1e6] s
  // The objective of the metrics, over plant states; empty: the controller's, when there is
  // one (its variables must then be plant states), else no objective metrics (NaN).
  ObjectiveSpec objective;
  // The settle threshold on phi: max(settle_tolerance, settle_fraction x phi(start)).
  double settle_tolerance = 0.0;  // >= 0, in phi's units
  double settle_fraction = 0.01;  // >= 0; 0.01 is a tenth of a quadratic's start error
  std::vector<EpisodeChannel> channels;
  // Called at the start of every action period k, before the controller steps: a task's
  // script (a push on the trunk, a moving target) or an oracle taking the plant's state.
  std::function<void(PlantRun& run, long k)> before_step;
  // Learning while acting (docs/contexts.md). Each period k >= 1, before the controller
  // steps, the learner takes the sample z = [s_{k-1}; a_{k-1}] (the controller's model inputs,
  // the actions as applied) with y = its outputs' plant values at k, then its newest model is
  // installed into the controller (OnlineLearner::Install). Needs a controller whose model has
  // the learner's shape; not owned. The record gains the column `model_version` (the
  // learner's version() when the row's step was taken; 0: the controller's first model).
  OnlineLearner* learner = nullptr;
  // Records the column `prediction_error`: at row k >= 1 the RMS, over the objective's
  // variables that are model outputs (every output when none is), of s_k - f(s_{k-1}, a_{k-1})
  // by the model the controller stepped with at k - 1; NaN at row 0. Needs a controller.
  bool record_prediction_error = false;

  // Throws cml::Error naming the first bad field.
  void Validate() const;
};

// The recorded rows, row-major: t, every state, every action (plant orders), the channels.
struct EpisodeRecord {
  std::vector<std::string> columns;
  std::vector<double> values;  // rows() x columns.size()
  // Per row, the controller's status; empty without a controller.
  std::vector<ControlStatus> status;

  std::size_t rows() const { return columns.empty() ? 0 : values.size() / columns.size(); }
  double at(std::size_t row, std::size_t column) const {
    return values[row * columns.size() + column];
  }
};

struct EpisodeMetrics {
  bool fell = false;  // the plant's status at the end is not ok
  PlantStatus status = PlantStatus::kOk;
  std::string status_message;
  double seconds = 0.0;                               // simulated (less than asked after a failure)
  Eigen::VectorXd final_state;                        // the last row's state, plant order
  double objective_start = 0.0, objective_end = 0.0;  // phi at the first and last row
  double settle_threshold = 0.0;
  double settle_time_s = 0.0;  // since t_0; NaN: never
  double final_error = 0.0;    // phi at the last row
  // Steps per controller status, in first-seen order (empty without a controller).
  std::vector<std::pair<ControlStatus, int>> controller_status_steps;
  // Per objective level of the controller: its steps per level status (first-seen order) and
  // phi_k as the controller evaluated it in the last step (NaN when not evaluated).
  struct Level {
    std::vector<std::pair<LevelStatus, int>> status_steps;
    double last_objective = 0.0;
  };
  std::vector<Level> levels;
};

// A refit of the episode's learner and when it happened in the episode: its snapshot's
// samples counted from the episode's start, at t_0 + samples / action rate.
struct EpisodeRefit {
  RefitRecord record;
  double t_s = 0.0;  // since t_0; the model it made is used from this row on
};

struct EpisodeResult {
  std::string plant;  // the plant file (Plant::source)
  std::vector<std::string> state_names, action_names;
  EpisodeRecord record;
  EpisodeMetrics metrics;
  std::vector<EpisodeRefit> refits;  // with a learner: its refits during the episode
};

// Called after the start and after every step (for video frames).
using EpisodeStepCallback = std::function<void(const PlantRun& run)>;

// Checks what RunEpisode checks before it simulates: the options, the controller's names and
// action kinds against the plant, the objective's variables. Throws cml::Error.
void CheckEpisode(const Plant& plant, const EpisodeOptions& options,
                  const Controller* controller = nullptr);

// Runs one episode from run's current state (the caller resets it, sets its knobs and
// variant), with a controller made for it (a controller keeps a history of its steps). With a
// controller: the model's state inputs and actions must be plant states and actions (by name), and
// the action kinds the controller uses must be the plant's. Throws cml::Error for bad options or
// names (before simulating); a failure of the plant is a result (metrics.fell), not an error.
EpisodeResult RunEpisode(PlantRun& run, const EpisodeOptions& options,
                         Controller* controller = nullptr, const EpisodeStepCallback& on_step = {});

// Metrics from phi at every row (exposed for tests): the rows' times, phi, and whether the
// plant failed.
void ComputeObjectiveMetrics(const std::vector<double>& t, const std::vector<double>& phi,
                             bool failed, const EpisodeOptions& options, EpisodeMetrics& metrics);

// The record as CSV: its columns, then `status` (the controller's status name per row, or
// "none" without a controller); numbers in the shortest form that reads back to the same
// double.
std::string FormatEpisodeCsv(const EpisodeResult& result);

// What a run summary names beside the metrics.
struct RunDescription {
  std::string model;                       // the model file ("" without a controller)
  std::string objective;                   // the objective as text (ToString(ObjectiveSpec))
  const Controller* controller = nullptr;  // its options and resolved horizon, when there is one
  std::vector<std::pair<std::string, double>> knobs;             // set before the run
  std::vector<std::pair<std::string, Eigen::Vector3d>> targets;  // set before the run
  std::vector<std::pair<std::string, double>> start;             // joint values of the start pose
  // Knobs set during the run: (time since t_0 in s, knob, value), in time order.
  std::vector<std::tuple<double, std::string, double>> changes;
  // Learning while acting: the learner (null: none), its prior's file ("" none) and weight.
  const OnlineLearner* learner = nullptr;
  std::string prior;
  double prior_weight = 0.0;
};

// The refits of an episode as JSON text of an array, one object each: attempt, version, ok,
// reason (null when ok), t_s, samples, samples_held, rows, weight, duration_s.
std::string FormatRefitsJson(const std::vector<EpisodeRefit>& refits);

// run.json (docs/file-formats.md, "Run JSON"): format "cml-run", version, plant, model
// (null without one), controller (scheme, evaluate_at, gain, horizon as resolved,
// check_domain, domain_margin; null without one), seconds, fell, status, status_message, final
// {state: value}, objective {spec, start, end}, settle_threshold, settle_time_s (null: never),
// final_error, controller_status_steps, levels (per level: spec, status_steps,
// last_objective; [] without a controller), knobs, targets {name: [x, y, z]}, start, changes
// ([{t_s, knob, value}]), adapt (null without a learner; else memory, seconds, window_blocks,
// refit_hz, threaded, prior, prior_weight, refits as FormatRefitsJson, failed_refits);
// non-finite numbers as null. Indented, ending
// in a newline.
std::string FormatRunJson(const EpisodeResult& result, const RunDescription& description);

// Parses "name=value,name=value" (spaces around tokens ignored; an empty text gives none).
// Throws cml::Error "what: ..." naming the 1-based column of the first bad character.
std::vector<std::pair<std::string, double>> ParseNamedValues(std::string_view text,
                                                             std::string_view what);
// Knob changes as `cml run --set-at` takes them: each text "SECONDS:knob=value,..." with
// SECONDS in [0, seconds), as (SECONDS, knob, value) in time order (stable). Throws cml::Error
// "what 'text': expected ..." naming the text. The knobs themselves are not checked here.
std::vector<std::tuple<double, std::string, double>> ParseKnobChanges(
    const std::vector<std::string>& texts, double seconds, std::string_view what);
// A learner's memory as `cml run --adapt` takes it: "forgetting=SECONDS" or
// "window=SECONDS[,blocks=B]", with the sample period (the plant's action period). Throws
// cml::Error "what ...: expected ..." for another form or a memory out of range.
MemoryOptions ParseMemorySpec(std::string_view text, double sample_period, std::string_view what);
// Point targets "name=x,y,z" separated by ';' (spaces around tokens ignored; an empty text
// gives none). Throws cml::Error "what: ..." naming the 1-based column of the first bad
// character.
std::vector<std::pair<std::string, Eigen::Vector3d>> ParseTargets(std::string_view text,
                                                                  std::string_view what);

// What to warn of before an episode under the controller, one line each (empty: nothing):
// an objective target outside the training range of its variable (widened by the
// controller's domain_margin on each side), and model inputs that the run's current state
// puts outside that box (the controller then holds its safe action from the first step).
std::vector<std::string> DomainWarnings(const PlantRun& run, const Controller& controller);

// Joint values "joint=value" or "joint.component=value" (split at the last '.') as a pose.
PlantPose ToPlantPose(const std::vector<std::pair<std::string, double>>& values);

}  // namespace cml::sim
