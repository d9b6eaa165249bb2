// The comparison of model classes (comparison.h) on one log or on a plant, for `cml compare`
// (docs/comparison.md). Per seed and class: fit on the first train_fraction of the transitions
// (in time order), held-out one-step and rollout nMSE on the rest, fit time, call times and
// model size; on a plant, each seed explores first (its own log) and each class, fitted again on
// all of the seed's transitions (as cml reproduce and cml study fit theirs), drives the plant:
// the paper's ramp (RunRampExperiment, learned arms) when the plant is the uBot's, or every task
// of a study (study.h) on the study's plant.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "cml/comparison.h"
#include "cml/sim/plant.h"
#include "cml/sim/plant_exploration.h"
#include "cml/sim/ramp.h"
#include "cml/sim/study.h"

namespace cml::sim {

inline constexpr const char* kCompareFormat = "cml-compare";
inline constexpr int kCompareVersion = 1;

// The classes compared by default: "lasso-bic" (degree 2, the paper's), "ols" (degree 2,
// least squares on all features), "linear" (degree 1, lasso + BIC), "ridge-gcv" (degree 2,
// ridge with its penalty per output by GCV), then "lwpr-D<d>" for each
// init_D = d I in lwpr_init_D (the reference's defaults otherwise: diagonal metrics adapted,
// no meta learning; inputs normalized by their training ranges), each over lwpr_epochs.
std::vector<ModelClass> DefaultModelClasses(const std::vector<double>& lwpr_init_D,
                                            int lwpr_epochs);

struct CompareOptions {
  std::vector<ModelClass> classes;  // at least one, distinct names
  double train_fraction = 0.7;      // (0, 1): the first rows train, the rest test
  int horizon = 25;                 // rollout steps (1 s at 25 Hz), >= 1
  int rollout_stride = 1;           // a rollout starts every stride test rows, >= 1
  int timing_calls = 2000;          // calls timed per model, >= 1
  // A plant only: seeds exploration.seed, + 1, ..., each its own exploration, fits and ramp.
  int seeds = 5;
  PlantExplorationOptions exploration;
  // The plant's states the models take (all of them when empty) and, when control is on,
  // the ramp they are driven on (the paper's controller, PaperRampControllerOptions).
  std::vector<std::string> state;
  bool control = true;
  RampOptions ramp;
  // A study in place of the ramp: the models take its inputs (state above must then be empty),
  // and with control each drives every task under the study's controller. The exploration's
  // seconds stay the caller's (the study's explore_seconds is what `cml compare --study` sets).
  std::optional<StudySpec> study;

  // Throws cml::Error naming the first bad field.
  void Validate() const;
};

// One class on one seed.
struct ClassRun {
  std::uint64_t seed = 0;
  std::vector<std::string> outputs;  // the model's outputs, the order of the nMSE vectors
  Eigen::VectorXd one_step_nmse;     // per output, on every test row
  Eigen::VectorXd rollout_nmse;      // per output, at the horizon's step (NaN: no window)
  long rollout_windows = 0;
  double fit_seconds = 0.0;
  long updates = 0;             // LWPR's samples learned
  int parameters = 0;           // FittedClass::parameters
  std::size_t model_bytes = 0;  // the model file's size (indented JSON)
  CallTimes times;
  bool ramp_run = false;  // whether the model drove the ramp
  RampMetrics ramp;       // the learned-arms condition
  // A study's tasks, in its order (their episodes' rows not kept); empty without control.
  std::vector<TaskResult> tasks;
};

struct ClassResult {
  ModelClass model_class;
  std::vector<ClassRun> runs;  // per seed
};

// What one seed's data was.
struct SeedInfo {
  std::uint64_t seed = 0;
  long rows = 0, train_rows = 0, test_rows = 0;
  std::vector<std::string> dropped;  // inputs constant on the train rows, set aside for all
  int episodes = 0, falls = 0;       // the exploration's (a plant only)
  bool ramp_run = false;
  RampMetrics default_lqr, position_lqr;  // the model-free conditions of the ramp
};

struct CompareResult {
  std::string source;  // the log or the plant file
  bool explored = false;
  std::vector<std::string> state, action;
  std::vector<SeedInfo> seeds;
  std::vector<ClassResult> classes;  // in the options' order
  std::string control_skipped;       // why there is no control (empty when there is)
};

// Progress lines ("seed 1: lasso-bic fitted in 0.12 s").
using CompareProgress = std::function<void(const std::string& line)>;
// Called with every model fitted on a seed's training rows once it is measured (to save it),
// before the next is fitted.
using CompareModelCallback = std::function<void(const ModelClass& model_class, std::uint64_t seed,
                                                const ForwardModel& model)>;

// The comparison on one set of transitions (seed: LWPR's sample order). No control.
// Throws cml::Error for bad options or a set too small for the split and the horizon, before
// fitting anything.
CompareResult CompareOnTransitions(const TransitionSet& set, const std::string& source,
                                   const CompareOptions& options, std::uint64_t seed,
                                   const CompareProgress& progress = {},
                                   const CompareModelCallback& on_model = {});

// The comparison on a plant: per seed, explore, then compare; with control, the ramp or the
// study's tasks too. Without a study, control runs when options.control and the plant suits
// the ramp (CheckRampPlant), else control_skipped says why. Throws cml::Error for bad options,
// state names or a study that does not fit the plant (CheckStudy), before simulating.
CompareResult CompareOnPlant(const Plant& plant, const CompareOptions& options,
                             const CompareProgress& progress = {},
                             const CompareModelCallback& on_model = {});

// compare.json (docs/file-formats.md, "Compare JSON"); non-finite numbers as null. Indented,
// ending in a newline.
std::string FormatCompareJson(const CompareResult& result, const CompareOptions& options,
                              const std::string& command);

}  // namespace cml::sim
