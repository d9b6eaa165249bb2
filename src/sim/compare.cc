#include "cml/sim/compare.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <utility>

#include "cml/criterion.h"
#include "cml/error.h"
#include "cml/io/model_json.h"
#include "task_json.h"

namespace cml::sim {
namespace {

using Json = nlohmann::ordered_json;

Json Number(double value) { return std::isfinite(value) ? Json(value) : Json(nullptr); }

std::string Format(const char* format, double value) {
  char text[64];
  std::snprintf(text, sizeof text, format, value);
  return text;
}

// What every fitted model drives: nothing (no plant), the ramp, or the study's tasks.
struct Control {
  const Plant* plant = nullptr;
  const StudySpec* study = nullptr;
};

// One seed: split, fit every class, measure; with a plant, drive it with every model.
void CompareSeed(const TransitionSet& set, const CompareOptions& options, std::uint64_t seed,
                 const Control& control, CompareResult& result, const CompareProgress& progress,
                 const CompareModelCallback& on_model) {
  SeedInfo info;
  info.seed = seed;
  info.rows = set.rows();
  const TimeSplit split = SplitByTime(set, options.train_fraction);
  const TransitionSet train = WithoutConstantInputs(split.train, split.train,
                                                    FitOptions{}.constant_tolerance, &info.dropped);
  const TransitionSet test =
      WithoutConstantInputs(split.test, split.train, FitOptions{}.constant_tolerance, nullptr);
  const TransitionSet all =
      control.plant ? WithoutConstantInputs(set, set, FitOptions{}.constant_tolerance, nullptr)
                    : TransitionSet{};
  info.train_rows = train.rows();
  info.test_rows = test.rows();
  if (RolloutStarts(test, options.horizon, options.rollout_stride).empty()) {
    throw Error("compare: the " + std::to_string(test.rows()) + " test rows hold no " +
                std::to_string(options.horizon) + " consecutive transitions for a rollout");
  }
  if (result.state.empty()) {
    result.state = train.state;
    result.action = train.action;
  }
  for (std::size_t c = 0; c < options.classes.size(); ++c) {
    const ModelClass& model_class = options.classes[c];
    const FittedClass fitted = FitModelClass(model_class, train, seed);
    const ForwardModel& model = *fitted.model;
    ClassRun run;
    run.seed = seed;
    run.outputs = model.output_names();
    run.fit_seconds = fitted.fit_seconds;
    run.updates = fitted.updates;
    run.parameters = fitted.parameters;
    const ModelColumns columns = FindModelColumns(model, test);
    run.one_step_nmse =
        NormalizedMse(PredictOneStep(model, test), test.Y(Eigen::all, columns.output));
    const Rollouts rollouts = PredictRollouts(model, test, options.horizon, options.rollout_stride);
    run.rollout_windows = static_cast<long>(rollouts.starts.size());
    run.rollout_nmse = NormalizedMse(rollouts.predicted, rollouts.target);
    run.times = MeasureCallTimes(model, test, options.timing_calls);
    run.model_bytes = io::ModelToJson(model).size();
    // The plant is driven by the class fitted on every transition of the seed, as cml
    // reproduce and cml study fit theirs (lasso-bic's is then their model).
    std::unique_ptr<ForwardModel> controller_model;
    if (control.plant) controller_model = FitModelClass(model_class, all, seed).model;
    if (control.study) {
      for (const StudyTask& task : control.study->tasks) {
        TaskResult r = RunTask(*control.plant, task, *controller_model, control.study->controller);
        r.episode.record = {};
        run.tasks.push_back(std::move(r));
      }
    } else if (control.plant) {
      const RampResult ramp = RunRampExperiment(*control.plant, *controller_model, options.ramp);
      run.ramp_run = true;
      run.ramp = ramp.run(RampCondition::kLearnedArms).metrics;
      if (!info.ramp_run) {
        info.ramp_run = true;
        info.default_lqr = ramp.run(RampCondition::kDefaultLqr).metrics;
        info.position_lqr = ramp.run(RampCondition::kPositionLqr).metrics;
      }
    }
    if (on_model) on_model(model_class, seed, model);
    if (progress) {
      const auto mean = [](const Eigen::VectorXd& v) {
        return std::isfinite(v.mean()) ? Format("%.3g", v.mean()) : std::string("diverged");
      };
      std::string line = "seed " + std::to_string(seed) + ": " + model_class.name + " fitted in " +
                         Format("%.3g", run.fit_seconds) + " s, one-step nMSE (mean) " +
                         mean(run.one_step_nmse) + ", rollout " + mean(run.rollout_nmse);
      if (run.ramp_run) {
        line += ", ramp rolled " + Format("%.3f", run.ramp.rolled_m) + " m" +
                (run.ramp.fell ? ", fell" : "");
      }
      if (!run.tasks.empty()) {
        const auto succeeded = std::count_if(run.tasks.begin(), run.tasks.end(),
                                             [](const TaskResult& r) { return r.success; });
        line += ", tasks succeeded " + std::to_string(succeeded) + " / " +
                std::to_string(run.tasks.size());
      }
      progress(line);
    }
    result.classes[c].runs.push_back(std::move(run));
  }
  result.seeds.push_back(std::move(info));
}

CompareResult EmptyResult(const std::string& source, const CompareOptions& options) {
  CompareResult result;
  result.source = source;
  for (const auto& model_class : options.classes) result.classes.push_back({model_class, {}});
  return result;
}

Json MetricsJson(const RampMetrics& m) {
  Json counts = Json::object();
  for (const auto& [name, count] : m.controller_status_counts) counts[name] = count;
  return {{"rolled_m", Number(m.rolled_m)},
          {"max_rolled_m", Number(m.max_rolled_m)},
          {"settle_time_s", m.settle_time_s < 0 ? Json(nullptr) : Number(m.settle_time_s)},
          {"fell", m.fell},
          {"final_speed_mps", Number(m.final_speed_mps)},
          {"end_status", m.end_status},
          {"final_shoulder_rad",
           {Number(m.final_shoulder_left_rad), Number(m.final_shoulder_right_rad)}},
          {"controller_status_steps", counts}};
}

Json TasksJson(const std::vector<TaskResult>& tasks) {
  Json out = Json::object();
  for (const TaskResult& r : tasks) out[r.task] = TaskRunJson(r);
  return out;
}

Json ControllerJson(const ControllerOptions& c) {
  return {{"scheme", ToString(c.scheme)},
          {"evaluate_at", ToString(c.evaluate_at)},
          {"gain", c.gain},
          {"horizon", c.horizon},
          {"check_domain", c.check_domain},
          {"domain_margin", c.domain_margin}};
}

Json PerOutput(const std::vector<std::string>& outputs, const Eigen::VectorXd& values) {
  Json out = Json::object();
  for (std::size_t j = 0; j < outputs.size(); ++j) {
    out[outputs[j]] = Number(values[static_cast<Eigen::Index>(j)]);
  }
  return out;
}

Json ClassJson(const ModelClass& c) {
  Json j = {{"name", c.name}};
  if (c.learner == ModelClass::Learner::kFeatures) {
    j["learner"] = "features";
    j["method"] = ToString(c.fit.method);
    j["degree"] = c.fit.degree;
    j["criterion"] = c.fit.method == FitMethod::kRidge ? "gcv" : ToString(c.fit.criterion);
  } else {
    j["learner"] = "lwpr";
    j["init_D"] = c.lwpr.init_D(0, 0);
    j["init_alpha"] = c.lwpr.init_alpha(0, 0);
    j["w_gen"] = c.lwpr.w_gen;
    j["w_prune"] = c.lwpr.w_prune;
    j["update_D"] = c.lwpr.update_D;
    j["diag_only"] = c.lwpr.diag_only;
    j["meta"] = c.lwpr.meta;
    j["epochs"] = c.lwpr_epochs;
    j["norm_in"] = "training range";
  }
  return j;
}

}  // namespace

std::vector<ModelClass> DefaultModelClasses(const std::vector<double>& lwpr_init_D,
                                            int lwpr_epochs) {
  std::vector<ModelClass> classes(4);
  classes[0].name = "lasso-bic";
  classes[1].name = "ols";
  classes[1].fit.criterion = Criterion::kOls;
  classes[2].name = "linear";
  classes[2].fit.degree = 1;
  classes[3].name = "ridge-gcv";
  classes[3].fit.method = FitMethod::kRidge;
  for (double d : lwpr_init_D) {
    ModelClass lwpr;
    lwpr.name = "lwpr-D" + Format("%g", d);
    lwpr.learner = ModelClass::Learner::kLwpr;
    lwpr.lwpr.init_D = Eigen::MatrixXd::Constant(1, 1, d);
    lwpr.lwpr_epochs = lwpr_epochs;
    classes.push_back(std::move(lwpr));
  }
  return classes;
}

void CompareOptions::Validate() const {
  auto require = [](bool ok, const std::string& what) {
    if (!ok) throw Error("CompareOptions." + what);
  };
  require(!classes.empty(), "classes: expected at least one model class");
  std::set<std::string> names;
  for (const auto& c : classes) {
    require(!c.name.empty() && names.insert(c.name).second,
            "classes: expected distinct, non-empty names, got '" + c.name + "' twice or empty");
    if (c.learner == ModelClass::Learner::kFeatures) {
      c.fit.Validate();
    } else {
      require(c.lwpr_epochs >= 1, "lwpr_epochs: expected >= 1 in class " + c.name);
      // Sizes are those of the data; the scalar parameters are checked here already.
      c.lwpr.Validate(std::max<int>(1, static_cast<int>(c.lwpr.init_D.rows())), 1);
    }
  }
  require(train_fraction > 0.0 && train_fraction < 1.0,
          "train_fraction: expected a number in (0, 1), got " + Format("%g", train_fraction));
  require(horizon >= 1, "horizon: expected >= 1, got " + std::to_string(horizon));
  require(rollout_stride >= 1,
          "rollout_stride: expected >= 1, got " + std::to_string(rollout_stride));
  require(timing_calls >= 1, "timing_calls: expected >= 1, got " + std::to_string(timing_calls));
  require(seeds >= 1, "seeds: expected >= 1, got " + std::to_string(seeds));
  require(!study || state.empty(), "state: expected none with a study (the study names them)");
  exploration.Validate();
  if (control && !study) ramp.Validate();
}

CompareResult CompareOnTransitions(const TransitionSet& set, const std::string& source,
                                   const CompareOptions& options, std::uint64_t seed,
                                   const CompareProgress& progress,
                                   const CompareModelCallback& on_model) {
  options.Validate();
  set.Validate();
  CompareResult result = EmptyResult(source, options);
  result.control_skipped = "a log has no plant to drive";
  CompareSeed(set, options, seed, Control{}, result, progress, on_model);
  return result;
}

CompareResult CompareOnPlant(const Plant& plant, const CompareOptions& options,
                             const CompareProgress& progress,
                             const CompareModelCallback& on_model) {
  options.Validate();
  const StudySpec* study = options.study ? &*options.study : nullptr;
  std::vector<std::string> state = plant.state_names(), action = plant.action_names();
  if (study) {
    CheckStudy(plant, *study);
    state = study->state;
    if (!study->action.empty()) action = study->action;
  } else if (!options.state.empty()) {
    state = options.state;
  }
  for (const auto& name : state) {
    if (std::find(plant.state_names().begin(), plant.state_names().end(), name) ==
        plant.state_names().end()) {
      throw Error("CompareOptions.state: '" + name + "' is not a state of " + plant.source() +
                  " (its states: " + JoinNames(plant.state_names()) + ")");
    }
  }
  CompareResult result = EmptyResult(plant.source(), options);
  result.explored = true;
  Control control;
  if (!options.control) {
    result.control_skipped = "control turned off";
  } else if (study) {
    control = {&plant, study};
  } else {
    try {
      CheckRampPlant(plant, options.ramp);
      control.plant = &plant;
    } catch (const Error& e) {
      result.control_skipped = std::string("the plant does not suit the ramp: ") + e.what();
    }
  }
  for (int k = 0; k < options.seeds; ++k) {
    PlantExplorationOptions exploration = options.exploration;
    exploration.seed = options.exploration.seed + static_cast<std::uint64_t>(k);
    if (progress) {
      progress("seed " + std::to_string(exploration.seed) + ": exploring " +
               Format("%g", exploration.seconds) + " s");
    }
    PlantRun run(plant);
    const ExplorationLog log = ExplorePlant(run, exploration);
    CompareSeed(LogTransitions(log, plant, state, action), options, exploration.seed, control,
                result, progress, on_model);
    result.seeds.back().episodes = log.episodes;
    result.seeds.back().falls = log.falls;
  }
  return result;
}

std::string FormatCompareJson(const CompareResult& result, const CompareOptions& options,
                              const std::string& command) {
  Json seeds = Json::array();
  for (const SeedInfo& s : result.seeds) {
    Json entry = {{"seed", s.seed},
                  {"rows", s.rows},
                  {"train_rows", s.train_rows},
                  {"test_rows", s.test_rows},
                  {"dropped", s.dropped}};
    if (result.explored) {
      entry["episodes"] = s.episodes;
      entry["falls"] = s.falls;
    }
    if (s.ramp_run) {
      entry["default_lqr"] = MetricsJson(s.default_lqr);
      entry["position_lqr"] = MetricsJson(s.position_lqr);
    }
    seeds.push_back(entry);
  }
  Json classes = Json::array();
  for (const ClassResult& c : result.classes) {
    Json runs = Json::array();
    for (const ClassRun& r : c.runs) {
      Json run = {{"seed", r.seed},
                  {"one_step_nmse", PerOutput(r.outputs, r.one_step_nmse)},
                  {"rollout_nmse", PerOutput(r.outputs, r.rollout_nmse)},
                  {"rollout_windows", r.rollout_windows},
                  {"fit_s", Number(r.fit_seconds)},
                  {"updates", r.updates},
                  {"predict_us", Number(r.times.predict_us)},
                  {"predict_jacobian_us", Number(r.times.predict_jacobian_us)},
                  {"parameters", r.parameters},
                  {"model_bytes", r.model_bytes},
                  {"control", r.ramp_run ? MetricsJson(r.ramp) : Json(nullptr)}};
      if (!r.tasks.empty()) run["control"] = TasksJson(r.tasks);
      runs.push_back(run);
    }
    Json entry = ClassJson(c.model_class);
    entry["runs"] = runs;
    classes.push_back(entry);
  }
  Json source = {{"kind", result.explored ? "plant" : "log"}, {"path", result.source}};
  if (result.explored) {
    source["explore_seconds"] = options.exploration.seconds;
    source["first_seed"] = options.exploration.seed;
    source["seeds"] = options.seeds;
  }
  Json control = nullptr;
  if (result.control_skipped.empty() && options.study) {
    const StudySpec& study = *options.study;
    Json tasks = Json::array();
    for (const StudyTask& task : study.tasks) tasks.push_back(task.name);
    control = {{"experiment", "study tasks"},
               {"study", study.name},
               {"study_file", study.source},
               {"tasks", tasks},
               {"controller", ControllerJson(study.controller)}};
  } else if (result.control_skipped.empty()) {
    control = {{"experiment", "ramp, learned_arms condition"},
               {"slope_deg", options.ramp.slope_deg},
               {"seconds", options.ramp.seconds},
               {"objective", ToString(options.ramp.objective)},
               {"controller", ControllerJson(options.ramp.controller)},
               {"settle_speed_mps", options.ramp.settle_speed_mps}};
  }
  const Json json = {
      {"format", kCompareFormat},
      {"version", kCompareVersion},
      {"command", command},
      {"source", source},
      {"state", result.state},
      {"action", result.action},
      {"split",
       {{"scheme",
         "time: the first train_fraction of each seed's transitions train, the rest test"},
        {"train_fraction", options.train_fraction}}},
      {"rollout",
       {{"horizon", options.horizon},
        {"stride", options.rollout_stride},
        {"actions", "logged"},
        {"error", "of the horizon's prediction"}}},
      {"nmse", "MSE / population variance of the target over the test rows (or windows)"},
      {"timing_calls", options.timing_calls},
      {"seeds", seeds},
      {"control", control},
      {"control_skipped",
       result.control_skipped.empty() ? Json(nullptr) : Json(result.control_skipped)},
      {"classes", classes},
  };
  return json.dump(2) + "\n";
}

}  // namespace cml::sim
