// Bindings of the MuJoCo simulation (cml::sim) as the submodule _cml.sim: plants (a plant file
// loaded once, or the built-in paper uBot; runs of it), their exploration and episodes under the
// learned-model controller, in the command line's file formats; the oracle, and the study's
// tasks (cml study). Built only with CML_BUILD_SIM.
// The pure-Python part (run_episode's arguments) is cml/sim.py.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <iterator>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "arrays.h"
#include "bindings.h"
#include "cml/controller.h"
#include "cml/error.h"
#include "cml/feature_model.h"
#include "cml/forward_model.h"
#include "cml/io/model_json.h"
#include "cml/io/statistics_file.h"
#include "cml/objective.h"
#include "cml/online_learner.h"
#include "cml/sim/oracle.h"
#include "cml/sim/paper_plant.h"
#include "cml/sim/plant.h"
#include "cml/sim/plant_exploration.h"
#include "cml/sim/plant_tools.h"
#include "cml/sim/runner.h"
#include "cml/sim/study.h"

namespace cml::python {
namespace {

namespace py = pybind11;
using namespace pybind11::literals;

using NamedValues = std::vector<std::pair<std::string, double>>;

// What run.json names a model given as an object rather than a file.
constexpr const char* kModelInMemory = "<python>";

// The log as a dict: columns, values (rows x columns), and the run's counters.
py::dict LogDict(const sim::ExplorationLog& log) {
  const auto rows = static_cast<py::ssize_t>(log.rows());
  const auto cols = static_cast<py::ssize_t>(log.columns.size());
  py::array_t<double> values({rows, cols});
  std::copy(log.values.begin(), log.values.end(), values.mutable_data());
  // Per row, who chose the action and what the safety filter did (the CSV's last two columns).
  std::vector<std::string> strategy, filter;
  if (log.row_chooser.size() == log.rows() && log.row_filter.size() == log.rows()) {
    for (std::size_t r = 0; r < log.rows(); ++r) {
      strategy.push_back(log.choosers[log.row_chooser[r]]);
      filter.push_back(sim::kFilterColumnValues[log.row_filter[r]]);
    }
  }
  return py::dict("columns"_a = log.columns, "values"_a = values, "episodes"_a = log.episodes,
                  "falls"_a = log.falls, "safety_steps"_a = log.safety_steps,
                  "limit_steps"_a = log.limit_steps, "episode_endings"_a = log.episode_endings,
                  "safety_state_max_abs"_a = log.safety_state_max_abs, "strategy"_a = strategy,
                  "filter"_a = filter);
}

// A log dict (columns and values) back as the C++ log, for its CSV.
sim::ExplorationLog LogFromDict(const py::dict& dict) {
  const std::string what = "format_log_csv";
  if (!dict.contains("columns") || !dict.contains("values")) {
    throw Error(what +
                ": expected a log dict with 'columns' and 'values' (as explore_plant "
                "returns)");
  }
  sim::ExplorationLog log;
  log.columns = dict["columns"].cast<std::vector<std::string>>();
  const auto array = dict["values"].cast<DoubleArray>();
  const StridedMatrix values = MatrixView(array, what + ": values");
  RequireColumns(values, static_cast<Eigen::Index>(log.columns.size()), what + ": values",
                 "one per name in columns");
  log.values.reserve(static_cast<std::size_t>(values.size()));
  for (Eigen::Index row = 0; row < values.rows(); ++row) {
    for (Eigen::Index c = 0; c < values.cols(); ++c) log.values.push_back(values(row, c));
  }
  // The strategy and filter columns, when the dict has them (one name per row each).
  if (dict.contains("strategy") && dict.contains("filter")) {
    const auto strategy = dict["strategy"].cast<std::vector<std::string>>();
    const auto filter = dict["filter"].cast<std::vector<std::string>>();
    if (!strategy.empty() || !filter.empty()) {
      if (strategy.size() != log.rows() || filter.size() != log.rows()) {
        throw Error(what + ": expected 'strategy' and 'filter' of one name per row (" +
                    std::to_string(log.rows()) + "), got " + std::to_string(strategy.size()) +
                    " and " + std::to_string(filter.size()));
      }
      log.choosers = sim::ExplorationStrategyNames();
      const std::vector<std::string> values_of_filter(std::begin(sim::kFilterColumnValues),
                                                      std::end(sim::kFilterColumnValues));
      for (std::size_t r = 0; r < log.rows(); ++r) {
        const auto c = std::find(log.choosers.begin(), log.choosers.end(), strategy[r]);
        const auto f = std::find(values_of_filter.begin(), values_of_filter.end(), filter[r]);
        if (c == log.choosers.end() || f == values_of_filter.end()) {
          throw Error(what + ": row " + std::to_string(r) + ": expected a strategy of " +
                      JoinNames(log.choosers) + " and a filter value of " +
                      JoinNames(values_of_filter) + ", got " + Quoted(strategy[r]) + ", " +
                      Quoted(filter[r]));
        }
        log.row_chooser.push_back(static_cast<std::uint8_t>(c - log.choosers.begin()));
        log.row_filter.push_back(static_cast<std::uint8_t>(f - values_of_filter.begin()));
      }
    }
  }
  return log;
}

// Joint values or knobs: the command line's "name=value,..." text (sim::ParseNamedValues), or a
// mapping of names to finite numbers, in its order; None gives none. what names the argument.
NamedValues NamedValuesFrom(const py::object& values, const std::string& what) {
  if (values.is_none()) return {};
  if (py::isinstance<py::str>(values)) {
    return sim::ParseNamedValues(values.cast<std::string>(), what);
  }
  if (!py::hasattr(values, "items")) {
    throw Error(what + ": expected a dict of name: value (or 'name=value,...'), got " +
                std::string(py::str(py::type::of(values).attr("__name__"))));
  }
  NamedValues out;
  for (const py::handle item : values.attr("items")()) {
    const auto pair = item.cast<py::tuple>();
    if (!py::isinstance<py::str>(pair[0])) {
      throw Error(what + ": expected names (str) as keys, got " + std::string(py::repr(pair[0])));
    }
    auto name = pair[0].cast<std::string>();
    double value = 0.0;
    try {
      value = pair[1].cast<double>();
    } catch (const py::cast_error&) {
      throw Error(what + ": expected a number for " + Quoted(name) + ", got " +
                  std::string(py::repr(pair[1])));
    }
    if (!std::isfinite(value)) {
      throw Error(what + ": expected a finite number for " + Quoted(name) + ", got " +
                  std::to_string(value));
    }
    out.emplace_back(std::move(name), value);
  }
  return out;
}

std::vector<std::string> VariantNames(const sim::Plant& plant) {
  std::vector<std::string> names;
  names.reserve(plant.inner_loop().size());
  for (const sim::InnerLoopDesign& design : plant.inner_loop()) names.push_back(design.name);
  return names;
}

// A PlantRun with what run.json records of how it was prepared, as `cml run --set --start`:
// the knobs set through it (each once, at its last value, in the order first set) and the
// joint values of its last reset.
struct BoundRun {
  explicit BoundRun(const sim::Plant& plant) : run(plant) {}

  void SetKnob(const std::string& name, double value) {
    run.SetKnob(name, value);
    for (auto& [known, v] : knobs) {
      if (known == name) {
        v = value;
        return;
      }
    }
    knobs.emplace_back(name, value);
  }

  void Reset(NamedValues values) {
    run.Reset(sim::ToPlantPose(values));
    start = std::move(values);
  }

  sim::PlantRun run;
  NamedValues knobs, start;
};

// One episode's result, with its run.json text (formatted while its controller existed).
struct Episode {
  sim::EpisodeResult result;
  std::string objective;  // the objective as text ("" without one)
  int horizon = -1;       // the controller's horizon as resolved; -1 without a controller
  std::string json;
};

// Explores with the run (resetting it to start after setting the knobs), as `cml explore
// --plant --set --start`.
py::dict ExploreRun(BoundRun& r, double seconds, std::uint64_t seed, const py::object& start,
                    const py::object& knobs) {
  sim::PlantExplorationOptions options;
  options.seconds = seconds;
  options.seed = seed;
  options.Validate();
  NamedValues pose = NamedValuesFrom(start, "start");
  options.start = sim::ToPlantPose(pose);
  for (const auto& [name, value] : NamedValuesFrom(knobs, "knobs")) r.SetKnob(name, value);
  sim::ExplorationLog log;
  {
    py::gil_scoped_release release;
    log = sim::ExplorePlant(r.run, options);
  }
  r.start = std::move(pose);
  return LogDict(log);
}

// One episode as `cml run` runs it: the objective parsed, the model loaded (or given), the
// controller made from it, the names checked, the episode run, run.json formatted. A model
// error is prefixed with the model's file (or "<python>"), as the command line does.
std::string ShortNumber(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%.4g", v);
  return text;
}

// With adapt (`cml run --adapt`'s text), a learner refits the model while it acts: its memory,
// refit rate, prior statistics file and weight, and thread as `cml run --adapt --refit-hz
// --prior --prior-weight --adapt-thread` take them, with the same checks and messages (the
// flags' names without "--").
Episode RunBoundEpisode(BoundRun& r, const ForwardModel* model, const std::string& model_file,
                        const std::optional<ObjectiveSpec>& objective, ControllerOptions control,
                        double seconds, double settle_tolerance, double settle_fraction,
                        const std::string& adapt, double refit_hz, const std::string& prior_file,
                        double prior_weight, bool adapt_thread) {
  sim::EpisodeOptions episode;
  episode.seconds = seconds;
  episode.settle_tolerance = settle_tolerance;
  episode.settle_fraction = settle_fraction;
  if (objective) episode.objective = *objective;
  const bool has_model = model != nullptr || !model_file.empty();
  if (has_model && !objective) {
    throw Error(
        "run_episode: objective: the controller needs an objective over the model's "
        "outputs");
  }
  episode.Validate();
  control.Validate();
  if (adapt.empty()) {
    if (!prior_file.empty()) throw Error("prior: applies to adapt only");
    if (prior_weight != 0.0) throw Error("prior_weight: applies to adapt with a prior only");
  } else if (!has_model) {
    throw Error("adapt: expected a model, the one the controller starts with");
  }
  if (prior_file.empty() && prior_weight != 0.0) {
    throw Error("prior_weight: applies to a prior only");
  }
  // The model from its file, as `cml run --model` reads it.
  std::unique_ptr<ForwardModel> loaded;
  if (model == nullptr && !model_file.empty()) {
    loaded = io::LoadModel(model_file);
    model = loaded.get();
  }
  const std::string label = model_file.empty() ? (model ? kModelInMemory : "") : model_file;
  const sim::Plant& plant = r.run.plant();
  // The learner, as cml run --adapt makes it: the model's shape, from the prior's rows if any.
  std::unique_ptr<OnlineLearner> learner;
  double weight = 0.0;
  if (!adapt.empty()) {
    const MemoryOptions memory = sim::ParseMemorySpec(adapt, plant.action_period_s(), "adapt");
    const auto* features = dynamic_cast<const FeatureModel*>(model);
    if (!features) {
      throw Error("adapt: " + Where(label) + ": expected a model of kind \"" + FeatureModel::kKind +
                  "\" (refitted by the lasso), got \"" + model->kind() + "\"");
    }
    OnlineLearnerOptions options = LearnerOptionsFor(*features, memory, refit_hz, adapt_thread);
    try {
      options.Validate();
    } catch (const Error& e) {
      throw Error(std::string(std::string_view(e.what()).starts_with("refit_hz") ? "" : "adapt: ") +
                  e.what());
    }
    std::optional<OnlinePrior> prior;
    if (!prior_file.empty()) {
      if (prior_weight < 0.0 || !std::isfinite(prior_weight)) {
        throw Error("prior_weight: expected a number of samples > 0 (0: the memory's), got " +
                    ShortNumber(prior_weight));
      }
      weight = prior_weight > 0.0 ? prior_weight : memory.SettledWeight();
      if (!std::isfinite(weight)) {
        throw Error("prior_weight: a memory of every sample has no settled weight: give one");
      }
      prior = io::PriorFromStatistics(io::LoadStatistics(prior_file), prior_file,
                                      model->state_names(), model->action_names(),
                                      model->output_names(), options.fit, weight);
    }
    try {
      learner = std::make_unique<OnlineLearner>(model->state_names(), model->action_names(),
                                                model->output_names(), options,
                                                prior ? &*prior : nullptr);
    } catch (const Error& e) {
      throw Error("adapt: " + std::string(e.what()));
    }
    episode.learner = learner.get();
    episode.record_prediction_error = true;
  }
  std::unique_ptr<Controller> controller;
  if (model == nullptr) {
    sim::CheckEpisode(plant, episode);
  } else {
    try {
      controller = std::make_unique<Controller>(*model, episode.objective, std::move(control));
      sim::CheckEpisode(plant, episode, controller.get());
    } catch (const Error& e) {
      throw Error(Where(label) + ": " + e.what());
    }
  }
  Episode out;
  out.result = sim::RunEpisode(r.run, episode, controller.get());
  out.objective = ToString(episode.objective);
  out.horizon = controller ? controller->horizon() : -1;
  sim::RunDescription description;
  description.model = label;
  description.objective = out.objective;
  description.controller = controller.get();
  description.knobs = r.knobs;
  description.start = r.start;
  description.learner = learner.get();
  description.prior = prior_file;
  description.prior_weight = weight;
  out.json = sim::FormatRunJson(out.result, description);
  return out;
}

// 'file' for a repr: the whole name, printable.
std::string QuotedFile(const std::string& file) { return "'" + Printable(file, 0) + "'"; }

void BindPlant(py::module_& s) {
  // Loading settles the start pose and designs the inner loop: without the GIL.
  py::class_<sim::Plant>(s, "Plant",
                         "A plant file and its MJCF model, loaded and checked once (constant; "
                         "docs/plants.md)")
      .def(py::init([](const std::optional<std::filesystem::path>& path) {
             return path ? sim::Plant(path->string()) : sim::Plant(sim::PaperPlantSpec());
           }),
           "path"_a = py::none(), py::call_guard<py::gil_scoped_release>(),
           "Loads the plant file; without one, the paper's uBot built into the library "
           "(plants/ubot5.json on models/ubot5.xml), as the commands without --plant")
      .def_property_readonly("source", &sim::Plant::source,
                             "the plant file as given ('plants/ubot5.json (built in)' for the "
                             "built-in plant)")
      .def_property_readonly(
          "model_path", [](const sim::Plant& p) { return p.spec().model_path; },
          "the MJCF file, resolved against the plant file's folder")
      .def_property_readonly("state_names", &sim::Plant::state_names)
      .def_property_readonly("action_names", &sim::Plant::action_names)
      .def_property_readonly(
          "action_kinds", [](const sim::Plant& p) { return ToStrings(p.action_kinds()); },
          "per action 'velocity' or 'torque' (ACTION_KINDS), as fits and controllers take them")
      .def_property_readonly(
          "action_min", [](const sim::Plant& p) { return Eigen::VectorXd(p.action_min()); },
          "the actions' lower bounds (a copy)")
      .def_property_readonly(
          "action_max", [](const sim::Plant& p) { return Eigen::VectorXd(p.action_max()); },
          "the actions' upper bounds (a copy)")
      .def_property_readonly("knob_names", &sim::Plant::knob_names)
      .def_property_readonly("variants", &VariantNames,
                             "the inner loop's variant names (empty without an inner loop)")
      .def_property_readonly("timestep_s", &sim::Plant::timestep_s)
      .def_property_readonly("action_period_s", &sim::Plant::action_period_s)
      .def_property_readonly("sense_period_s", &sim::Plant::sense_period_s,
                             "the inner-loop period, or the action period without one")
      .def_property_readonly("action_rate_hz",
                             [](const sim::Plant& p) { return p.spec().action_rate_hz; })
      .def(
          "state_index",
          [](const sim::Plant& p, const std::string& name) { return p.state_index(name); },
          "name"_a)
      .def(
          "action_index",
          [](const sim::Plant& p, const std::string& name) { return p.action_index(name); },
          "name"_a)
      .def("describe", &sim::DescribePlant, "What `cml plant` prints about the plant")
      .def("__repr__", [](const sim::Plant& p) {
        return "<cml.sim.Plant " + QuotedFile(p.source()) + ": " +
               std::to_string(p.state_names().size()) + " states, " +
               std::to_string(p.action_names().size()) + " actions at " +
               ShortNumber(p.spec().action_rate_hz) + " Hz>";
      });

  // A run copies the plant (which shares its loaded model); keep_alive keeps the Python
  // object too. A step is one action period (inner loop and physics): without the GIL.
  py::class_<BoundRun>(s, "PlantRun",
                       "One run of a plant: its own model copy (knobs) and data; one per thread")
      .def(py::init<const sim::Plant&>(), "plant"_a, py::keep_alive<1, 2>())
      .def(
          "reset",
          [](BoundRun& r, const py::object& start) { r.Reset(NamedValuesFrom(start, "start")); },
          "start"_a = py::none(),
          "At rest in the start pose with joint values over it: {'joint': v, 'joint.component': "
          "v} or 'joint=v,...'; time 0, status ok; knobs and variant kept")
      .def(
          "step",
          [](BoundRun& r, const DoubleArray& action) {
            const std::vector<std::string>& names = r.run.plant().action_names();
            const auto n = static_cast<py::ssize_t>(names.size());
            if (action.ndim() != 1 || action.shape(0) != n) {
              throw Error("PlantRun.step: expected " + std::to_string(n) +
                          (n == 1 ? " action (" : " actions (") + JoinNames(names) + "), got " +
                          (action.ndim() == 1 ? std::to_string(action.shape(0))
                                              : "a " + std::to_string(action.ndim()) + "-D array"));
            }
            const Eigen::VectorXd a = VectorView(action, "PlantRun.step");
            py::gil_scoped_release release;
            return std::string(sim::StatusName(r.run.Step(a)));
          },
          "action"_a,
          "One action period with the actions in the plant's order (clamped into their ranges "
          "and rate limits); returns the status")
      .def_property_readonly(
          "state", [](const BoundRun& r) { return Eigen::VectorXd(r.run.state()); },
          "the sensed state (a copy), ordered as plant.state_names")
      .def_property_readonly(
          "action", [](const BoundRun& r) { return Eigen::VectorXd(r.run.action()); },
          "the actions applied in the last step, after their limits (a copy)")
      .def_property_readonly(
          "inner_loop_controls",
          [](const BoundRun& r) { return Eigen::VectorXd(r.run.inner_loop_controls()); },
          "the inner loop's last controls, its actuators' order (a copy)")
      .def_property_readonly(
          "status", [](const BoundRun& r) { return std::string(sim::StatusName(r.run.status())); },
          "ok, unsafe_state, tilted, floor_contact or diverged")
      .def_property_readonly("status_message",
                             [](const BoundRun& r) { return r.run.status_message(); })
      .def_property_readonly("time_s", [](const BoundRun& r) { return r.run.time_s(); })
      .def(
          "state_of", [](const BoundRun& r, const std::string& name) { return r.run.state(name); },
          "name"_a)
      .def("set_knob", &BoundRun::SetKnob, "name"_a, "value"_a,
           "Sets an environment knob; it acts from the next physics step and survives resets")
      .def(
          "knob", [](const BoundRun& r, const std::string& name) { return r.run.knob(name); },
          "name"_a)
      .def(
          "set_variant", [](BoundRun& r, const std::string& name) { r.run.SetVariant(name); },
          "name"_a, "Switches the inner-loop variant (references held now, integrals restart)")
      .def_property_readonly("variant", [](const BoundRun& r) { return r.run.variant(); })
      .def_property_readonly(
          "plant", [](const BoundRun& r) { return r.run.plant(); }, "the plant (a copy sharing it)")
      .def("__repr__", [](const BoundRun& r) {
        return "<cml.sim.PlantRun " + QuotedFile(r.run.plant().source()) +
               " at t = " + ShortNumber(r.run.time_s()) +
               " s: " + std::string(sim::StatusName(r.run.status())) + ">";
      });
}

void BindExploration(py::module_& s) {
  const char* doc =
      "Explores a plant as `cml explore --plant` (each explored action a seeded random level "
      "held for random steps; docs/plants.md): knobs set first, then the run reset to start "
      "(joint values) for every episode. A Plant gets a run of its own. Returns the log as a "
      "dict: columns, values (rows x columns), episodes, falls, episode_endings, ...";
  const sim::PlantExplorationOptions defaults;
  s.def("explore_plant", &ExploreRun, "run"_a, "seconds"_a = defaults.seconds,
        "seed"_a = defaults.seed, "start"_a = py::none(), "knobs"_a = py::none(), doc);
  s.def(
      "explore_plant",
      [](const sim::Plant& plant, double seconds, std::uint64_t seed, const py::object& start,
         const py::object& knobs) {
        BoundRun run(plant);
        return ExploreRun(run, seconds, seed, start, knobs);
      },
      "plant"_a, "seconds"_a = defaults.seconds, "seed"_a = defaults.seed, "start"_a = py::none(),
      "knobs"_a = py::none(), doc);
  s.def(
      "explore",
      [](double seconds, std::uint64_t seed, const py::object& start, const py::object& knobs) {
        // Loading settles the start pose and designs the LQR: without the GIL.
        std::optional<sim::Plant> plant;
        {
          py::gil_scoped_release release;
          plant.emplace(sim::PaperPlantSpec());
        }
        BoundRun run(*plant);
        return ExploreRun(run, seconds, seed, start, knobs);
      },
      "seconds"_a = 240.0, "seed"_a = 1, "start"_a = py::none(), "knobs"_a = py::none(),
      "Explores the paper's uBot (the built-in plant) as `cml explore` without --plant: its "
      "shoulders follow seeded random velocity references under the wheel LQR, inside the arm box "
      "and the safety monitor of plants/ubot5.json. Returns the log dict of explore_plant");
  s.def(
      "format_log_csv", [](const py::dict& log) { return sim::FormatCsv(LogFromDict(log)); },
      "log"_a,
      "A log dict (explore_plant, explore) as the log CSV `cml explore` writes (the same "
      "text, byte for byte)");
}

void BindEpisode(py::module_& s) {
  py::class_<Episode>(s, "Episode", "One episode of a plant (run_episode): its rows and metrics")
      .def_property_readonly("plant", [](const Episode& e) { return e.result.plant; })
      .def_property_readonly("state_names", [](const Episode& e) { return e.result.state_names; })
      .def_property_readonly("action_names", [](const Episode& e) { return e.result.action_names; })
      .def_property_readonly(
          "columns", [](const Episode& e) { return e.result.record.columns; },
          "t, every state, every action (plant orders)")
      .def_property_readonly(
          "values",
          [](const Episode& e) {
            const sim::EpisodeRecord& r = e.result.record;
            py::array_t<double> values(
                {static_cast<py::ssize_t>(r.rows()), static_cast<py::ssize_t>(r.columns.size())});
            std::copy(r.values.begin(), r.values.end(), values.mutable_data());
            return values;
          },
          "the rows (rows x columns, a copy): the start, one a step, the end")
      .def_property_readonly(
          "controller_status",
          [](const Episode& e) {
            const sim::EpisodeRecord& r = e.result.record;
            std::vector<std::string> names(r.rows(), "none");
            for (std::size_t i = 0; i < r.status.size(); ++i) names[i] = ToString(r.status[i]);
            return names;
          },
          "the controller's status per row (CONTROL_STATUSES; 'none' without a controller), "
          "run.csv's status column")
      .def_property_readonly(
          "refits",
          [](const Episode& e) {
            py::list refits;
            for (const sim::EpisodeRefit& f : e.result.refits) {
              py::dict d;
              d["attempt"] = f.record.attempt;
              d["version"] = f.record.version;
              d["ok"] = f.record.ok;
              d["reason"] =
                  f.record.ok ? py::object(py::none()) : py::object(py::str(f.record.reason));
              d["t_s"] = f.t_s;
              d["samples"] = f.record.samples;
              d["rows"] = f.record.rows;
              d["weight"] = f.record.weight;
              d["duration_s"] = f.record.duration_s;
              refits.append(d);
            }
            return refits;
          },
          "with adapt: the learner's refits (attempt, version, ok, reason: None when ok, t_s, "
          "samples, rows, weight, duration_s), as run.json's adapt.refits; [] without")
      .def_property_readonly("fell", [](const Episode& e) { return e.result.metrics.fell; })
      .def_property_readonly(
          "status",
          [](const Episode& e) { return std::string(sim::StatusName(e.result.metrics.status)); },
          "the plant's status at the end")
      .def_property_readonly("status_message",
                             [](const Episode& e) { return e.result.metrics.status_message; })
      .def_property_readonly(
          "seconds", [](const Episode& e) { return e.result.metrics.seconds; },
          "simulated time (less than asked after a failure)")
      .def_property_readonly(
          "final",
          [](const Episode& e) {
            py::dict values;
            for (std::size_t i = 0; i < e.result.state_names.size(); ++i) {
              values[py::str(e.result.state_names[i])] =
                  e.result.metrics.final_state[static_cast<Eigen::Index>(i)];
            }
            return values;
          },
          "every state's value at the last row")
      .def_property_readonly("objective", [](const Episode& e) { return e.objective; })
      .def_property_readonly(
          "objective_start", [](const Episode& e) { return e.result.metrics.objective_start; },
          "phi at the first row (NaN without an objective)")
      .def_property_readonly(
          "objective_end", [](const Episode& e) { return e.result.metrics.objective_end; },
          "phi at the last row")
      .def_property_readonly("settle_threshold",
                             [](const Episode& e) { return e.result.metrics.settle_threshold; })
      .def_property_readonly(
          "settle_time_s",
          [](const Episode& e) -> py::object {
            const double t = e.result.metrics.settle_time_s;
            return std::isnan(t) ? py::none() : py::object(py::float_(t));
          },
          "the first row time from which phi stays at or below the threshold; None: never")
      .def_property_readonly("final_error",
                             [](const Episode& e) { return e.result.metrics.final_error; })
      .def_property_readonly(
          "controller_status_steps",
          [](const Episode& e) {
            py::dict steps;
            for (const auto& [status, count] : e.result.metrics.controller_status_steps) {
              steps[ToString(status)] = count;
            }
            return steps;
          },
          "steps per controller status, in first-seen order")
      .def_property_readonly(
          "horizon",
          [](const Episode& e) -> py::object {
            return e.horizon < 0 ? py::none() : py::object(py::int_(e.horizon));
          },
          "the controller's prediction horizon as resolved (None without a controller)")
      .def(
          "to_csv", [](const Episode& e) { return sim::FormatEpisodeCsv(e.result); },
          "run.csv as `cml run` writes it")
      .def(
          "to_json", [](const Episode& e) { return e.json; }, "run.json as `cml run` writes it")
      .def("__repr__", [](const Episode& e) {
        const sim::EpisodeMetrics& m = e.result.metrics;
        std::string text = "<cml.sim.Episode " + QuotedFile(e.result.plant) + ": " +
                           ShortNumber(m.seconds) + " s, " + std::string(sim::StatusName(m.status));
        if (!e.objective.empty()) {
          text +=
              ", objective " + ShortNumber(m.objective_start) + " -> " +
              ShortNumber(m.objective_end) +
              (std::isnan(m.settle_time_s) ? ", never settled"
                                           : ", settled at " + ShortNumber(m.settle_time_s) + " s");
        }
        return text + ">";
      });

  const sim::EpisodeOptions defaults;
  s.attr("_EPISODE_DEFAULTS") =
      py::dict("seconds"_a = defaults.seconds, "settle_tolerance"_a = defaults.settle_tolerance,
               "settle_fraction"_a = defaults.settle_fraction);
  // Everything after the arguments' conversion is C++: the whole call runs without the GIL.
  s.def("_run_episode", &RunBoundEpisode, "run"_a, "model"_a, "model_file"_a, "objective"_a,
        "controller_options"_a, "seconds"_a, "settle_tolerance"_a, "settle_fraction"_a,
        "adapt"_a = "", "refit_hz"_a = 2.0, "prior"_a = "", "prior_weight"_a = 0.0,
        "adapt_thread"_a = false, py::call_guard<py::gil_scoped_release>(),
        "run_episode's C++ part (cml.sim.run_episode converts its arguments)");
}

// A settle time, None for never.
py::object TimeOrNone(double t) { return std::isnan(t) ? py::none() : py::object(py::float_(t)); }

void BindStudy(py::module_& s) {
  py::class_<sim::OracleModel, ForwardModel>(
      s, "OracleModel",
      "The simulator's own dynamics as a model (docs/control.md, 'Oracle'): predictions and "
      "finite-difference action Jacobians of the plant's step from snapshots of a live run")
      .def(py::init([](const sim::Plant& plant, const ForwardModel& like, double relative_step,
                       int horizon) {
             return std::make_unique<sim::OracleModel>(plant, like.description(), relative_step,
                                                       horizon);
           }),
           "plant"_a, "like"_a, "relative_step"_a = sim::OracleModel::kDefaultRelativeStep,
           "horizon"_a = 1,
           "The names, kinds and action box of the model `like` (a learned model of the plant); "
           "horizon: action periods a prediction spans")
      .def(
          "sync", [](sim::OracleModel& o, const BoundRun& r) { o.Sync(r.run); }, "run"_a,
          "Takes a snapshot of the live run; call before each controller step");

  py::class_<sim::StudyTask>(s, "StudyTask", "One task of a study file")
      .def_readonly("name", &sim::StudyTask::name)
      .def_readonly("description", &sim::StudyTask::description)
      .def_readonly("seconds", &sim::StudyTask::seconds)
      .def_property_readonly("objective",
                             [](const sim::StudyTask& t) { return ToString(t.objective); })
      .def_readonly("effectors", &sim::StudyTask::effectors)
      .def_property_readonly("metrics", [](const sim::StudyTask& t) {
        std::vector<std::string> names;
        for (const sim::TaskMetric& metric : t.metrics) names.push_back(metric.name);
        return names;
      });

  py::class_<sim::StudySpec>(s, "StudySpec", "A study file (cml study; docs/file-formats.md)")
      .def_readonly("source", &sim::StudySpec::source)
      .def_readonly("name", &sim::StudySpec::name)
      .def_readonly("plant", &sim::StudySpec::plant)
      .def_readonly("explore_seconds", &sim::StudySpec::explore_seconds)
      .def_readonly("degree", &sim::StudySpec::degree)
      .def_readonly("state", &sim::StudySpec::state)
      .def_readonly("action", &sim::StudySpec::action)
      .def_readonly("controller", &sim::StudySpec::controller)
      .def_readonly("tasks", &sim::StudySpec::tasks)
      .def(
          "task",
          [](const sim::StudySpec& spec, const std::string& name) {
            for (const sim::StudyTask& t : spec.tasks) {
              if (t.name == name) return t;
            }
            std::vector<std::string> names;
            for (const sim::StudyTask& t : spec.tasks) names.push_back(t.name);
            throw Error(spec.source + ": no task " + Quoted(name) + "; tasks: " + JoinNames(names));
          },
          "name"_a);

  s.def("read_study", &sim::ReadStudySpec, "path"_a, "Reads and checks a study file's syntax");
  s.def("parse_study", &sim::ParseStudySpec, "text"_a, "source"_a = "<python>",
        "A study file's text");
  s.def("check_study", &sim::CheckStudy, "plant"_a, "spec"_a,
        "Checks every name of the study against the plant without simulating");
  s.def(
      "explore_and_fit",
      [](const sim::Plant& plant, const sim::StudySpec& spec, std::uint64_t seed) {
        sim::StudyModel m;
        {
          py::gil_scoped_release release;
          m = sim::ExploreAndFit(plant, spec, seed);
        }
        return py::make_tuple(std::move(*m.model), LogDict(m.log), m.explore_s, m.fit_s);
      },
      "plant"_a, "spec"_a, "seed"_a = 1,
      "The study's model of one seed: (model, log dict, explore seconds, fit seconds)");
  s.def(
      "run_task",
      [](const sim::Plant& plant, const sim::StudyTask& task, const ForwardModel& model,
         const std::string& controller, const std::optional<ControllerOptions>& options,
         const sim::StudySpec* spec) {
        if (controller != "learned" && controller != "oracle") {
          throw Error("run_task: controller: expected 'learned' or 'oracle', got " +
                      Quoted(controller));
        }
        const ControllerOptions o = options ? *options
                                    : spec  ? spec->controller
                                            : ControllerOptions{};
        py::gil_scoped_release release;
        return controller == "oracle" ? sim::RunOracleTask(plant, task, model, o)
                                      : sim::RunTask(plant, task, model, o);
      },
      "plant"_a, "task"_a, "model"_a, "controller"_a = "learned", "options"_a = py::none(),
      "spec"_a = py::none(),
      "One task's episode under the controller on the learned model or on the oracle (the "
      "learned model's names); options: the spec's controller section, else the defaults");

  py::class_<sim::TaskResult>(s, "TaskResult", "A task's episode and its metrics")
      .def_readonly("task", &sim::TaskResult::task)
      .def_readonly("fell", &sim::TaskResult::fell)
      .def_readonly("success", &sim::TaskResult::success)
      .def_readonly("final_error", &sim::TaskResult::final_error)
      .def_property_readonly("settle_time_s",
                             [](const sim::TaskResult& r) { return TimeOrNone(r.settle_time_s); })
      .def_property_readonly(
          "metrics",
          [](const sim::TaskResult& r) {
            py::list metrics;
            for (const sim::MetricResult& m : r.metrics) {
              metrics.append(py::dict(
                  "name"_a = m.name, "require"_a = ToString(m.require), "tolerance"_a = m.tolerance,
                  "final_error"_a = m.final_error, "max_error"_a = m.max_error,
                  "settle_time_s"_a = TimeOrNone(m.settle_time_s), "success"_a = m.success));
            }
            return metrics;
          },
          "per metric: name, require, tolerance, final_error, max_error, settle_time_s, success")
      .def_property_readonly("columns",
                             [](const sim::TaskResult& r) { return r.episode.record.columns; })
      .def_property_readonly(
          "values",
          [](const sim::TaskResult& r) {
            const sim::EpisodeRecord& rec = r.episode.record;
            py::array_t<double> values({static_cast<py::ssize_t>(rec.rows()),
                                        static_cast<py::ssize_t>(rec.columns.size())});
            std::copy(rec.values.begin(), rec.values.end(), values.mutable_data());
            return values;
          },
          "the rows (rows x columns, a copy): t, states, actions, push_x/y/z, error_<metric>")
      .def("__repr__", [](const sim::TaskResult& r) {
        return "<cml.sim.TaskResult " + r.task + ": " + (r.success ? "success" : "failure") +
               ", final error " + ShortNumber(r.final_error) + (r.fell ? ", fell" : "") + ">";
      });
}

}  // namespace

void BindSim(py::module_& m) {
  py::module_ s = m.def_submodule(
      "sim",
      "MuJoCo plants (plant files, the built-in paper uBot), their exploration and episodes");
  BindPlant(s);
  BindExploration(s);
  BindEpisode(s);
  BindStudy(s);
}

}  // namespace cml::python
