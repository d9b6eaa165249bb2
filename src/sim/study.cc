// Study files, the study's model and its tasks' episodes (study.h).
#include "cml/sim/study.h"

#include <mujoco/mujoco.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <optional>

#include "cml/error.h"
#include "cml/io/model_json.h"
#include "cml/io/statistics_file.h"
#include "cml/names.h"
#include "cml/sim/oracle.h"
#include "json_reader.h"

namespace cml::sim {
namespace {

using io::Json;
using io::JsonReader;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

constexpr Named<MetricRequirement> kRequirements[] = {
    {MetricRequirement::kSettle, "settle"},
    {MetricRequirement::kAlways, "always"},
    {MetricRequirement::kReport, "report"},
};

double Seconds(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// A task or metric name becomes part of file names: letters, digits, '_' and '-'.
std::string FileName(const JsonReader& r, const Json& j, const std::string& path) {
  std::string name = r.String(j, path);
  const bool ok = std::all_of(name.begin(), name.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-';
  });
  if (!ok) r.Fail(path, "expected letters, digits, '_' and '-' only, got " + Quoted(name));
  return name;
}

ObjectiveSpec Spec(const JsonReader& r, const Json& j, const std::string& path) {
  const std::string text = r.String(j, path);
  try {
    return ParseObjectiveSpec(text);
  } catch (const Error& e) {
    r.Fail(path, e.what());
  }
}

// {"name": value, ...} in the file's order.
std::vector<std::pair<std::string, double>> NamedNumbers(const JsonReader& r, const Json& j,
                                                         const std::string& path) {
  if (!j.is_object())
    r.Fail(path, std::string("expected an object, got ") + JsonReader::TypeName(j));
  std::vector<std::pair<std::string, double>> values;
  for (const auto& [key, value] : j.items()) {
    values.emplace_back(key, r.Number(value, JsonReader::Child(path, key)));
  }
  return values;
}

TaskMetric ParseMetric(const JsonReader& r, const Json& j, const std::string& path) {
  r.Object(j, path, {"name", "error", "tolerance", "require"});
  TaskMetric m;
  m.name = FileName(r, r.Required(j, path, "name"), JsonReader::Child(path, "name"));
  const std::string error = JsonReader::Child(path, "error");
  m.error = Spec(r, r.Required(j, path, "error"), error);
  if (std::any_of(m.error.terms.begin(), m.error.terms.end(),
                  [](const ObjectiveTerm& t) { return t.level > 0; })) {
    r.Fail(error, "expected one level (no ';'): a metric is one distance");
  }
  const std::string tolerance = JsonReader::Child(path, "tolerance");
  m.tolerance = r.Number(r.Required(j, path, "tolerance"), tolerance);
  if (m.tolerance < 0.0)
    r.Fail(tolerance, "expected a number >= 0, got " + JsonReader::Text(m.tolerance));
  if (const Json* q = r.Optional(j, "require")) {
    m.require = ParseIn(kRequirements, r.String(*q, JsonReader::Child(path, "require")),
                        JsonReader::Child(path, "require"));
  }
  return m;
}

TaskPush ParsePush(const JsonReader& r, const Json& j, const std::string& path) {
  r.Object(j, path, {"body", "force_n", "start_s", "duration_s"});
  TaskPush p;
  p.body = r.String(r.Required(j, path, "body"), JsonReader::Child(path, "body"));
  p.force_n = r.Numbers(r.Required(j, path, "force_n"), JsonReader::Child(path, "force_n"), 3);
  const std::string start = JsonReader::Child(path, "start_s");
  p.start_s = r.Number(r.Required(j, path, "start_s"), start);
  if (p.start_s < 0.0) r.Fail(start, "expected a time >= 0 s, got " + JsonReader::Text(p.start_s));
  p.duration_s =
      r.Positive(r.Required(j, path, "duration_s"), JsonReader::Child(path, "duration_s"));
  return p;
}

StudyTask ParseTask(const JsonReader& r, const Json& j, const std::string& path) {
  r.Object(j, path,
           {"name", "description", "seconds", "knobs", "start", "targets", "objective", "effectors",
            "pushes", "metrics"});
  StudyTask t;
  t.name = FileName(r, r.Required(j, path, "name"), JsonReader::Child(path, "name"));
  if (const Json* d = r.Optional(j, "description")) {
    t.description = r.String(*d, JsonReader::Child(path, "description"));
  }
  const std::string seconds = JsonReader::Child(path, "seconds");
  t.seconds = r.Positive(r.Required(j, path, "seconds"), seconds);
  if (t.seconds > 1e6)
    r.Fail(seconds, "expected at most 1e6 s, got " + JsonReader::Text(t.seconds));
  if (const Json* k = r.Optional(j, "knobs"))
    t.knobs = NamedNumbers(r, *k, JsonReader::Child(path, "knobs"));
  if (const Json* s = r.Optional(j, "start"))
    t.start = NamedNumbers(r, *s, JsonReader::Child(path, "start"));
  if (const Json* g = r.Optional(j, "targets")) {
    const std::string targets = JsonReader::Child(path, "targets");
    if (!g->is_object())
      r.Fail(targets, std::string("expected an object, got ") + JsonReader::TypeName(*g));
    for (const auto& [name, position] : g->items()) {
      t.targets.emplace_back(name, r.Numbers(position, JsonReader::Child(targets, name), 3));
    }
  }
  t.objective = Spec(r, r.Required(j, path, "objective"), JsonReader::Child(path, "objective"));
  if (const Json* e = r.Optional(j, "effectors")) {
    t.effectors = r.Strings(*e, JsonReader::Child(path, "effectors"));
  }
  if (const Json* p = r.Optional(j, "pushes")) {
    const std::string pushes = JsonReader::Child(path, "pushes");
    const Json& list = r.Array(*p, pushes);
    for (std::size_t i = 0; i < list.size(); ++i) {
      t.pushes.push_back(ParsePush(r, list[i], JsonReader::Item(pushes, i)));
    }
  }
  const std::string metrics = JsonReader::Child(path, "metrics");
  const Json& list = r.Array(r.Required(j, path, "metrics"), metrics);
  if (list.empty()) r.Fail(metrics, "expected at least one metric");
  for (std::size_t i = 0; i < list.size(); ++i) {
    t.metrics.push_back(ParseMetric(r, list[i], JsonReader::Item(metrics, i)));
    for (std::size_t k = 0; k < i; ++k) {
      if (t.metrics[k].name == t.metrics[i].name) {
        r.Fail(JsonReader::Child(JsonReader::Item(metrics, i), "name"),
               "metric " + Quoted(t.metrics[i].name) + " is named twice");
      }
    }
  }
  return t;
}

// Throws "<study>: tasks[i] (name): <what>".
[[noreturn]] void FailTask(const StudySpec& spec, std::size_t i, const std::string& what) {
  throw Error(spec.source + ": tasks[" + std::to_string(i) + "] (" + spec.tasks[i].name + ")." +
              what);
}

int BodyId(const mjModel* m, const std::string& name) {
  return mj_name2id(m, mjOBJ_BODY, name.c_str());
}

// The pushes of a task resolved to body ids, applied at the start of each action period.
class PushScript {
 public:
  PushScript(const PlantRun& run, const std::vector<TaskPush>& pushes) : pushes_(pushes) {
    for (const TaskPush& p : pushes) {
      const int id = BodyId(run.model(), p.body);
      if (id < 0) throw Error("pushes: no body " + Quoted(p.body) + " in the plant's model");
      bodies_.push_back(id);
      if (std::find(pushed_.begin(), pushed_.end(), id) == pushed_.end()) pushed_.push_back(id);
    }
    period_ = run.plant().action_period_s();
  }

  // xfrc_applied of every pushed body: the sum of the pushes active in period k.
  void Apply(PlantRun& run, long k) const {
    mjData* d = run.data();
    for (int id : pushed_) {
      for (int c = 0; c < 3; ++c) d->xfrc_applied[6 * id + c] = 0.0;
    }
    const double t = static_cast<double>(k) * period_;
    // Periods that start in [start, start + duration), to a millionth of a period.
    const double tiny = 1e-6 * period_;
    for (std::size_t i = 0; i < pushes_.size(); ++i) {
      const TaskPush& p = pushes_[i];
      if (t + tiny < p.start_s || t + tiny >= p.start_s + p.duration_s) continue;
      for (int c = 0; c < 3; ++c) d->xfrc_applied[6 * bodies_[i] + c] += p.force_n[c];
    }
  }

  // The force now on the pushed bodies, world axis c (N).
  double Force(const PlantRun& run, int c) const {
    double sum = 0.0;
    for (int id : pushed_) sum += run.data()->xfrc_applied[6 * id + c];
    return sum;
  }

 private:
  std::vector<TaskPush> pushes_;
  std::vector<int> bodies_;  // per push, its body
  std::vector<int> pushed_;  // each pushed body once
  double period_ = 0.0;
};

void SetUpRun(PlantRun& run, const StudyTask& task) {
  for (const auto& [name, value] : task.knobs) {
    try {
      run.SetKnob(name, value);
    } catch (const Error& e) {
      throw Error("knobs." + name + ": " + e.what());
    }
  }
  for (const auto& [name, position] : task.targets) {
    try {
      run.SetTarget(name, position);
    } catch (const Error& e) {
      throw Error("targets." + name + ": " + e.what());
    }
  }
  try {
    run.Reset(ToPlantPose(task.start));
  } catch (const Error& e) {
    throw Error(std::string("start: ") + e.what());
  }
}

}  // namespace

const char* ToString(MetricRequirement requirement) { return NameIn(kRequirements, requirement); }

StudySpec ParseStudySpec(std::string_view text, const std::string& source) {
  const Json j = io::ParseJsonText(text, source);
  const JsonReader r(source, io::EmptyStrings::kRejected);
  r.Object(j, "",
           {"format", "version", "name", "description", "plant", "exploration", "model",
            "controller", "tasks"});
  const std::string format = r.String(r.Required(j, "", "format"), "format");
  if (format != kStudySpecFormat) {
    r.Fail("format", "expected \"" + std::string(kStudySpecFormat) + "\", got " + Quoted(format) +
                         ": this is not a cml study file");
  }
  const long version = r.Integer(r.Required(j, "", "version"), "version", 0, 1L << 30);
  if (version != kStudySpecVersion) {
    r.Fail("version", "study file version " + std::to_string(version) +
                          " is not supported; this cml reads version " +
                          std::to_string(kStudySpecVersion));
  }
  StudySpec spec;
  spec.source = source;
  spec.name = FileName(r, r.Required(j, "", "name"), "name");
  if (const Json* d = r.Optional(j, "description")) spec.description = r.String(*d, "description");
  // The plant file, relative to the study file's folder.
  const std::filesystem::path plant = r.String(r.Required(j, "", "plant"), "plant");
  spec.plant = plant.is_absolute() ? plant.string()
                                   : (std::filesystem::path(source).parent_path() / plant).string();
  if (const Json* e = r.Optional(j, "exploration")) {
    r.Object(*e, "exploration", {"seconds"});
    spec.explore_seconds =
        r.Positive(r.Required(*e, "exploration", "seconds"), "exploration.seconds");
  }
  const Json& model = r.Required(j, "", "model");
  r.Object(model, "model", {"degree", "state", "action"});
  if (const Json* d = r.Optional(model, "degree")) {
    spec.degree = static_cast<int>(r.Integer(*d, "model.degree", 1, 4));
  }
  spec.state = r.Strings(r.Required(model, "model", "state"), "model.state");
  if (spec.state.empty()) r.Fail("model.state", "expected at least one state input");
  if (const Json* a = r.Optional(model, "action")) spec.action = r.Strings(*a, "model.action");
  if (const Json* c = r.Optional(j, "controller")) {
    r.Object(*c, "controller", {"horizon", "gain"});
    if (const Json* h = r.Optional(*c, "horizon")) {
      spec.controller.horizon =
          static_cast<int>(r.Integer(*h, "controller.horizon", 0, Controller::kMaxAutoHorizon));
    }
    if (const Json* g = r.Optional(*c, "gain")) {
      spec.controller.gain = r.Number(*g, "controller.gain");
      try {
        spec.controller.Validate();
      } catch (const Error& e) {
        r.Fail("controller.gain", e.what());
      }
    }
  }
  const Json& tasks = r.Array(r.Required(j, "", "tasks"), "tasks");
  if (tasks.empty()) r.Fail("tasks", "expected at least one task");
  for (std::size_t i = 0; i < tasks.size(); ++i) {
    spec.tasks.push_back(ParseTask(r, tasks[i], JsonReader::Item("tasks", i)));
    for (std::size_t k = 0; k < i; ++k) {
      if (spec.tasks[k].name == spec.tasks[i].name) {
        r.Fail(JsonReader::Child(JsonReader::Item("tasks", i), "name"),
               "task " + Quoted(spec.tasks[i].name) + " is named twice");
      }
    }
  }
  return spec;
}

StudySpec ReadStudySpec(const std::string& path) {
  return ParseStudySpec(io::ReadTextFile(path), path);
}

void CheckStudy(const Plant& plant, const StudySpec& spec) {
  const auto check_names = [&](const std::vector<std::string>& names,
                               const std::vector<std::string>& known, const std::string& field,
                               const char* what) {
    for (std::size_t i = 0; i < names.size(); ++i) {
      if (std::find(known.begin(), known.end(), names[i]) == known.end()) {
        throw Error(spec.source + ": " + field + "[" + std::to_string(i) +
                    "]: " + Quoted(names[i]) + " is not " + what + "; known: " + JoinNames(known));
      }
    }
  };
  check_names(spec.state, plant.state_names(), "model.state", "a state of the plant");
  check_names(spec.action, plant.action_names(), "model.action", "an action of the plant");
  const std::vector<std::string>& actions =
      spec.action.empty() ? plant.action_names() : spec.action;
  PlantRun run(plant);
  for (std::size_t i = 0; i < spec.tasks.size(); ++i) {
    const StudyTask& task = spec.tasks[i];
    try {
      SetUpRun(run, task);
    } catch (const Error& e) {
      FailTask(spec, i, e.what());
    }
    try {
      const Objective objective(task.objective, spec.state);
    } catch (const Error& e) {
      FailTask(spec, i, std::string("objective: over the model's state inputs: ") + e.what());
    }
    for (std::size_t k = 0; k < task.effectors.size(); ++k) {
      if (std::find(actions.begin(), actions.end(), task.effectors[k]) == actions.end()) {
        FailTask(spec, i,
                 "effectors[" + std::to_string(k) + "]: " + Quoted(task.effectors[k]) +
                     " is not an action of the model; its actions: " + JoinNames(actions));
      }
    }
    for (std::size_t k = 0; k < task.pushes.size(); ++k) {
      if (BodyId(run.model(), task.pushes[k].body) < 0) {
        FailTask(spec, i,
                 "pushes[" + std::to_string(k) + "].body: no body " + Quoted(task.pushes[k].body) +
                     " in the plant's model");
      }
    }
    for (std::size_t k = 0; k < task.metrics.size(); ++k) {
      try {
        const Objective error(task.metrics[k].error, plant.state_names());
      } catch (const Error& e) {
        FailTask(spec, i,
                 "metrics[" + std::to_string(k) + "].error: over the plant's states: " + e.what());
      }
    }
    // The next task starts from the plant's own knobs and targets.
    run = PlantRun(plant);
  }
}

StudyModel ExploreAndFit(const Plant& plant, const StudySpec& spec, std::uint64_t seed) {
  StudyModel result;
  // The plant's own exploration, flat ground, from its start pose.
  auto start = std::chrono::steady_clock::now();
  PlantRun explorer(plant);
  PlantExplorationOptions exploration;
  exploration.seconds = spec.explore_seconds;
  exploration.seed = seed;
  result.log = ExplorePlant(explorer, exploration);
  result.explore_s = Seconds(start);

  // Transitions (s_t, a_t) -> s_{t+1} between consecutive rows of one episode.
  start = std::chrono::steady_clock::now();
  const std::vector<std::string> action = spec.action.empty() ? plant.action_names() : spec.action;
  const TransitionSet set = LogTransitions(result.log, plant, spec.state, action);
  FitOptions options;
  options.degree = spec.degree;
  options.criterion = Criterion::kBic;
  options.action_kinds = set.action_kinds;
  ModelBuilder builder(spec.state, action, spec.state, options);
  builder.AddRows(set.Z, set.Y);
  result.model = std::make_unique<FeatureModel>(builder.Fit(&result.fit));
  result.fit_s = Seconds(start);
  const FeatureModel& m = *result.model;
  io::StatisticsFile statistics =
      io::Restrict(io::StatisticsOf(builder), m.state_names(), m.action_names(), m.output_names());
  result.prior.statistics = std::move(statistics.statistics);
  result.prior.input_min = std::move(statistics.input_min);
  result.prior.input_max = std::move(statistics.input_max);
  return result;
}

TaskResult RunTask(const Plant& plant, const StudyTask& task, const ForwardModel& model,
                   ControllerOptions options, const StepHook& hook,
                   const EpisodeStepCallback& on_step) {
  PlantRun run(plant);
  SetUpRun(run, task);
  options.effectors = task.effectors;
  Controller controller(model, task.objective, options);
  const PushScript pushes(run, task.pushes);

  EpisodeOptions episode;
  episode.seconds = task.seconds;
  // The episode's own metrics on the first metric, its threshold on phi = e^2 / 2.
  episode.objective = task.metrics.front().error;
  episode.settle_fraction = 0.0;
  episode.settle_tolerance = 0.5 * task.metrics.front().tolerance * task.metrics.front().tolerance;
  if (!task.pushes.empty()) {
    const char* names[] = {"push_x", "push_y", "push_z"};
    for (int c = 0; c < 3; ++c) {
      episode.channels.push_back(
          {names[c], [&pushes, c](const PlantRun& r) { return pushes.Force(r, c); }});
    }
  }
  std::vector<Objective> errors;
  errors.reserve(task.metrics.size());
  for (const TaskMetric& m : task.metrics) errors.emplace_back(m.error, plant.state_names());
  for (std::size_t i = 0; i < errors.size(); ++i) {
    const Objective& error = errors[i];
    episode.channels.push_back({"error_" + task.metrics[i].name, [&error](const PlantRun& r) {
                                  return std::sqrt(2.0 * error.Value(r.state()));
                                }});
  }
  episode.before_step = [&](PlantRun& r, long k) {
    pushes.Apply(r, k);
    if (hook) hook(r, k);
  };

  TaskResult result;
  result.task = task.name;
  result.episode = RunEpisode(run, episode, &controller, on_step);
  ComputeTaskMetrics(task, result);
  return result;
}

void ComputeTaskMetrics(const StudyTask& task, TaskResult& result) {
  const EpisodeRecord& record = result.episode.record;
  const std::size_t rows = record.rows();
  result.fell = result.episode.metrics.fell;
  result.metrics.clear();
  bool success = !result.fell && rows > 0;
  for (const TaskMetric& metric : task.metrics) {
    const auto it = std::find(record.columns.begin(), record.columns.end(), "error_" + metric.name);
    if (it == record.columns.end()) throw Error("the episode has no column error_" + metric.name);
    const auto column = static_cast<std::size_t>(it - record.columns.begin());
    MetricResult m;
    m.name = metric.name;
    m.require = metric.require;
    m.tolerance = metric.tolerance;
    m.final_error = rows > 0 ? record.at(rows - 1, column) : kNaN;
    // The largest error; NaN when a row's is not finite.
    m.max_error = 0.0;
    for (std::size_t row = 0; row < rows && !std::isnan(m.max_error); ++row) {
      const double e = record.at(row, column);
      m.max_error = std::isfinite(e) ? std::max(m.max_error, e) : kNaN;
    }
    // The first row after the last one above the tolerance (NaN counts as above).
    std::size_t first = rows;
    while (first > 0 && record.at(first - 1, column) <= metric.tolerance) --first;
    m.settle_time_s = !result.fell && first < rows ? record.at(first, 0) - record.at(0, 0) : kNaN;
    switch (metric.require) {
      case MetricRequirement::kSettle:
        m.success = std::isfinite(m.settle_time_s);
        break;
      case MetricRequirement::kAlways:
        m.success = !result.fell && m.max_error <= metric.tolerance;
        break;
      case MetricRequirement::kReport:
        m.success = true;
        break;
    }
    success = success && m.success;
    result.metrics.push_back(m);
  }
  result.success = success;
  result.final_error = result.metrics.front().final_error;
  result.settle_time_s = result.metrics.front().settle_time_s;
}

TaskSummary Summarize(const std::vector<TaskResult>& runs) {
  TaskSummary s;
  s.runs = static_cast<int>(runs.size());
  std::vector<double> errors, settles;
  for (const TaskResult& r : runs) {
    s.successes += r.success ? 1 : 0;
    s.falls += r.fell ? 1 : 0;
    errors.push_back(r.final_error);
    if (std::isfinite(r.settle_time_s)) settles.push_back(r.settle_time_s);
  }
  const auto median = [](std::vector<double> v) {
    if (v.empty()) return kNaN;
    std::sort(v.begin(), v.end());
    const std::size_t n = v.size();
    return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
  };
  if (s.runs == 0) {
    s.mean_final_error = s.median_final_error = s.max_final_error = s.median_settle_time_s = kNaN;
    return s;
  }
  s.success_rate = static_cast<double>(s.successes) / s.runs;
  double sum = 0.0;
  s.max_final_error = errors.front();
  for (double e : errors) {
    sum += e;
    s.max_final_error = std::isnan(e) ? e : std::max(s.max_final_error, e);
  }
  s.mean_final_error = sum / s.runs;
  s.median_final_error = median(errors);
  s.median_settle_time_s = median(settles);
  return s;
}

// The task under the controller on the oracle: the learned model's names, kinds and action
// box, the oracle's own look-ahead of the learned controller's horizon (at least one period)
// at controller horizon 1, no disturbance estimate (the true dynamics have none), synced at
// every step after the task's script.
TaskResult RunOracleTask(const Plant& plant, const StudyTask& task, const ForwardModel& learned,
                         ControllerOptions options, const EpisodeStepCallback& on_step) {
  OracleModel oracle(plant, learned.description(), OracleModel::kDefaultRelativeStep,
                     std::max(1, options.horizon));
  options.horizon = 1;
  options.estimate_disturbance = false;
  return RunTask(
      plant, task, oracle, options, [&oracle](PlantRun& run, long) { oracle.Sync(run); }, on_step);
}

}  // namespace cml::sim
