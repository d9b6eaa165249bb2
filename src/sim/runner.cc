// One episode of a plant, optionally under a learned-model controller (runner.h).
#include "cml/sim/runner.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>

#include "cml/error.h"

namespace cml::sim {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Appends the shortest text that reads back to the same double (negative zero as 0).
void AppendNumber(std::string& out, double value) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, value == 0.0 ? 0.0 : value);
  out.append(buffer, result.ptr);
}

// A number for JSON: null where it is not finite.
nlohmann::ordered_json Number(double value) {
  return std::isfinite(value) ? nlohmann::ordered_json(value) : nlohmann::ordered_json(nullptr);
}

// The names of model variables that the plant does not have, for a message.
std::string Missing(const std::vector<std::string>& wanted, const std::vector<std::string>& have) {
  std::vector<std::string> missing;
  for (const std::string& name : wanted) {
    if (std::find(have.begin(), have.end(), name) == have.end()) missing.push_back(name);
  }
  return JoinNames(missing);
}

// What the controller needs of the plant: its inputs by name, its kinds the plant's.
void CheckControllerFits(const Plant& plant, const Controller& controller) {
  const ForwardModel& model = controller.model();
  const std::string states = Missing(model.state_names(), plant.state_names());
  if (states != "none") {
    throw Error("model state inputs that are not states of the plant " + Quoted(plant.source()) +
                ": " + states + "; its states are " + JoinNames(plant.state_names()));
  }
  const std::string actions = Missing(model.action_names(), plant.action_names());
  if (actions != "none") {
    throw Error("model actions that are not actions of the plant " + Quoted(plant.source()) + ": " +
                actions + "; its actions are " + JoinNames(plant.action_names()));
  }
  const std::vector<ActionKind>& kinds = controller.options().action_kinds.empty()
                                             ? model.action_kinds()
                                             : controller.options().action_kinds;
  for (int i = 0; i < model.num_action(); ++i) {
    const ActionKind plant_kind = plant.action_kinds()[plant.action_index(model.action_names()[i])];
    if (kinds[i] != plant_kind) {
      throw Error("action " + Quoted(model.action_names()[i]) + " is of kind " +
                  ToString(kinds[i]) + " to the controller and of kind " + ToString(plant_kind) +
                  " to the plant; fit the model with the plant's action kinds (cml fit "
                  "--action-kinds)");
    }
  }
}

// One more step of status in counts (first-seen order).
template <class Status>
void Count(std::vector<std::pair<Status, int>>& counts, Status status) {
  auto it = std::find_if(counts.begin(), counts.end(),
                         [&](const auto& entry) { return entry.first == status; });
  if (it == counts.end()) {
    counts.emplace_back(status, 1);
  } else {
    ++it->second;
  }
}

// The RMS over the chosen outputs of measured less predicted.
double PredictionError(const Eigen::VectorXd& measured, const Eigen::VectorXd& predicted,
                       const std::vector<int>& outputs) {
  double sum = 0.0;
  for (int i : outputs) sum += (measured[i] - predicted[i]) * (measured[i] - predicted[i]);
  return std::sqrt(sum / static_cast<double>(outputs.size()));
}

}  // namespace

void EpisodeOptions::Validate() const {
  const auto require = [](bool ok, const std::string& message) {
    if (!ok) throw Error("EpisodeOptions." + message);
  };
  require(std::isfinite(seconds) && seconds > 0.0 && seconds <= 1e6,
          "seconds: expected a duration in (0, 1e6] s, got " + std::to_string(seconds));
  require(std::isfinite(settle_tolerance) && settle_tolerance >= 0.0,
          "settle_tolerance: expected a number >= 0, got " + std::to_string(settle_tolerance));
  require(std::isfinite(settle_fraction) && settle_fraction >= 0.0,
          "settle_fraction: expected a number >= 0, got " + std::to_string(settle_fraction));
  for (const EpisodeChannel& c : channels) {
    require(!c.name.empty() && c.read != nullptr,
            "channels: expected a name and a read function for every channel");
  }
}

void ComputeObjectiveMetrics(const std::vector<double>& t, const std::vector<double>& phi,
                             bool failed, const EpisodeOptions& options, EpisodeMetrics& metrics) {
  metrics.objective_start = phi.empty() ? kNaN : phi.front();
  metrics.objective_end = phi.empty() ? kNaN : phi.back();
  metrics.final_error = metrics.objective_end;
  metrics.settle_threshold =
      std::max(options.settle_tolerance, options.settle_fraction * metrics.objective_start);
  metrics.settle_time_s = kNaN;
  if (failed || phi.empty() || !std::isfinite(metrics.settle_threshold)) return;
  // The first row after the last one above the threshold (NaN counts as above).
  std::size_t first = phi.size();
  while (first > 0 && phi[first - 1] <= metrics.settle_threshold) --first;
  if (first < phi.size()) metrics.settle_time_s = t[first] - t.front();
}

namespace {

// The objective of the metrics (the options' or the controller's) over the plant's states.
std::optional<Objective> MetricsObjective(const Plant& plant, const EpisodeOptions& options,
                                          const Controller* controller) {
  const ObjectiveSpec& spec = !options.objective.terms.empty() || !controller
                                  ? options.objective
                                  : controller->objective().spec();
  if (spec.terms.empty()) return std::nullopt;
  try {
    return Objective(spec, plant.state_names());
  } catch (const Error& e) {
    throw Error(std::string("the objective is measured on the plant's states: ") + e.what());
  }
}

}  // namespace

void CheckEpisode(const Plant& plant, const EpisodeOptions& options, const Controller* controller) {
  options.Validate();
  if (controller) CheckControllerFits(plant, *controller);
  if ((options.learner || options.record_prediction_error) && !controller) {
    throw Error(std::string("EpisodeOptions.") +
                (options.learner ? "learner" : "record_prediction_error") +
                ": expected a controller (a model to learn or to measure), got none");
  }
  if (options.learner && controller) {
    const ForwardModel& model = controller->model();
    const OnlineLearner& l = *options.learner;
    if (l.num_inputs() != model.num_inputs() || l.num_targets() != model.num_outputs()) {
      throw Error("EpisodeOptions.learner: expected a learner of the controller's model (" +
                  std::to_string(model.num_inputs()) + " inputs, " +
                  std::to_string(model.num_outputs()) + " outputs), got " +
                  std::to_string(l.num_inputs()) + " inputs, " + std::to_string(l.num_targets()) +
                  " outputs");
    }
    const std::string outputs = Missing(model.output_names(), plant.state_names());
    if (outputs != "none") {
      throw Error(
          "EpisodeOptions.learner: the model's outputs are learned from the plant's "
          "states; not states of the plant: " +
          outputs);
    }
  }
  MetricsObjective(plant, options, controller);
}

EpisodeResult RunEpisode(PlantRun& run, const EpisodeOptions& options, Controller* controller,
                         const EpisodeStepCallback& on_step) {
  // Everything that can be wrong is checked before simulating.
  const Plant& plant = run.plant();
  CheckEpisode(plant, options, controller);
  const std::optional<Objective> objective = MetricsObjective(plant, options, controller);
  std::optional<VariableMap> state_map, action_map;
  if (controller) {
    state_map.emplace(plant.state_names(), controller->model().state_names(), "state");
    action_map.emplace(plant.action_names(), controller->model().action_names(), "action");
  }

  EpisodeResult result;
  result.plant = plant.source();
  result.state_names = plant.state_names();
  result.action_names = plant.action_names();
  EpisodeRecord& record = result.record;
  record.columns = {"t"};
  record.columns.insert(record.columns.end(), plant.state_names().begin(),
                        plant.state_names().end());
  record.columns.insert(record.columns.end(), plant.action_names().begin(),
                        plant.action_names().end());
  for (const EpisodeChannel& c : options.channels) record.columns.push_back(c.name);
  OnlineLearner* learner = controller ? options.learner : nullptr;
  const bool predict = controller && options.record_prediction_error;
  if (learner) record.columns.emplace_back("model_version");
  if (predict) record.columns.emplace_back("prediction_error");

  const double rate = plant.spec().action_rate_hz;
  const long steps = std::lround(options.seconds * rate);
  const double t0 = run.time_s();
  std::vector<double> times, phi;
  Eigen::VectorXd action = run.action();
  Eigen::VectorXd s_model, a_model;
  if (controller) {
    s_model.resize(controller->model().num_state());
    a_model.resize(controller->model().num_action());
  }
  // Learning and prediction error: the previous period's model inputs, the outputs' plant
  // values, the prediction made then, and which outputs the error is measured on.
  Eigen::VectorXd z_prev, y_now, y_predicted;
  std::optional<VariableMap> output_map;
  std::vector<int> error_outputs;
  std::unique_ptr<ModelWorkspace> predict_ws;
  const ForwardModel* predicted_by = nullptr;
  const long samples_at_start = learner ? learner->samples() : 0;
  if (learner || predict) {
    const ForwardModel& model = controller->model();
    z_prev.resize(model.num_inputs());
    y_now.resize(model.num_outputs());
    y_predicted.resize(model.num_outputs());
    output_map.emplace(plant.state_names(), model.output_names(), "model output");
    if (objective) {
      for (int t = 0; t < objective->num_terms(); ++t) {
        const int i = model.OutputIndex(objective->variables()[objective->term_index(t)]);
        if (i >= 0 &&
            std::find(error_outputs.begin(), error_outputs.end(), i) == error_outputs.end()) {
          error_outputs.push_back(i);
        }
      }
    }
    if (error_outputs.empty()) {
      for (int i = 0; i < model.num_outputs(); ++i) error_outputs.push_back(i);
    }
  }
  double row_version = 0.0, row_error = kNaN;
  ControlStatus status = ControlStatus::kOk;
  if (controller) result.metrics.levels.resize(static_cast<std::size_t>(controller->num_levels()));
  Eigen::VectorXd row_state(run.state().size());
  std::vector<double> row_channels(options.channels.size());
  // The row's time, state and channels, read before the step that follows them.
  const auto read_row = [&] {
    row_state = run.state();
    for (std::size_t c = 0; c < options.channels.size(); ++c) {
      row_channels[c] = options.channels[c].read(run);
    }
  };
  // Then the action as the plant applied it from the row on, and the controller's status.
  const auto add_row = [&](double t) {
    const Eigen::VectorXd& applied = run.action();
    record.values.push_back(t);
    record.values.insert(record.values.end(), row_state.data(),
                         row_state.data() + row_state.size());
    record.values.insert(record.values.end(), applied.data(), applied.data() + applied.size());
    record.values.insert(record.values.end(), row_channels.begin(), row_channels.end());
    if (learner) record.values.push_back(row_version);
    if (predict) record.values.push_back(row_error);
    if (controller) record.status.push_back(status);
    times.push_back(t - t0);
    phi.push_back(objective ? objective->Value(row_state) : kNaN);
  };

  if (on_step) on_step(run);
  long k = 0;
  for (; k < steps && run.status() == PlantStatus::kOk; ++k) {
    if (options.before_step) options.before_step(run, k);
    // The controller maps the measured state to the model's actions.
    if (controller) {
      state_map->Gather(run.state(), s_model);
      action_map->Gather(run.action(), a_model);
      // What the last period's model predicted, and what the learner learns from it
      if (k > 0 && (learner || predict)) {
        output_map->Gather(run.state(), y_now);
        if (predict) row_error = PredictionError(y_now, y_predicted, error_outputs);
        if (learner) {
          learner->AddSample(z_prev, y_now);
          learner->Install(*controller);
        }
      }
      if (learner) row_version = static_cast<double>(learner->version());
      if (learner || predict) {
        z_prev << s_model, a_model;
      }
      if (predict) {
        if (predicted_by != &controller->model()) {
          predicted_by = &controller->model();
          predict_ws = predicted_by->MakeWorkspace();
        }
        predicted_by->Predict(s_model, a_model, y_predicted, *predict_ws);
      }
      const ControlOutput& out = controller->Step(s_model, a_model);
      action_map->Scatter(out.action, action);
      status = out.status;
      for (std::size_t l = 0; l < out.levels.size(); ++l) {
        Count(result.metrics.levels[l].status_steps, out.levels[l].status);
        result.metrics.levels[l].last_objective = out.levels[l].objective;
      }
    }
    read_row();
    run.Step(action);
    add_row(t0 + static_cast<double>(k) / rate);
    if (on_step) on_step(run);
  }
  // The end state (at the failure's time after a failure), its action and status repeated;
  // its prediction error that of the last step.
  read_row();
  if (predict && k > 0 && run.status() == PlantStatus::kOk) {
    output_map->Gather(run.state(), y_now);
    row_error = PredictionError(y_now, y_predicted, error_outputs);
  }
  const bool failed = run.status() != PlantStatus::kOk;
  add_row(failed ? run.time_s() : t0 + static_cast<double>(k) / rate);

  EpisodeMetrics& m = result.metrics;
  m.fell = failed;
  m.status = run.status();
  m.status_message = run.status_message();
  m.seconds = times.back();
  m.final_state = row_state;
  ComputeObjectiveMetrics(times, phi, failed, options, m);
  if (learner) {
    for (const RefitRecord& r : learner->Log()) {
      if (r.samples < samples_at_start) continue;
      result.refits.push_back({r, static_cast<double>(r.samples - samples_at_start) / rate});
    }
  }
  if (controller) {
    // Statuses of the steps (the end row repeats the last one), in first-seen order.
    for (std::size_t i = 0; i + 1 < record.status.size(); ++i) {
      Count(m.controller_status_steps, record.status[i]);
    }
  }
  return result;
}

std::string FormatEpisodeCsv(const EpisodeResult& result) {
  const EpisodeRecord& r = result.record;
  std::string out;
  out.reserve(64 + r.values.size() * 22);
  for (const std::string& name : r.columns) out += name + ',';
  out += "status\n";
  for (std::size_t row = 0; row < r.rows(); ++row) {
    for (std::size_t c = 0; c < r.columns.size(); ++c) {
      AppendNumber(out, r.at(row, c));
      out += ',';
    }
    out += r.status.empty() ? "none" : ToString(r.status[row]);
    out += '\n';
  }
  return out;
}

std::string FormatRunJson(const EpisodeResult& result, const RunDescription& description) {
  using Json = nlohmann::ordered_json;
  const EpisodeMetrics& m = result.metrics;
  Json final_values = Json::object();
  for (std::size_t i = 0; i < result.state_names.size(); ++i) {
    final_values[result.state_names[i]] = Number(m.final_state[static_cast<Eigen::Index>(i)]);
  }
  Json steps = Json::object();
  for (const auto& [status, count] : m.controller_status_steps) steps[ToString(status)] = count;
  const auto pairs = [](const std::vector<std::pair<std::string, double>>& values) {
    Json object = Json::object();
    for (const auto& [name, value] : values) object[name] = Number(value);
    return object;
  };
  Json targets = Json::object();
  for (const auto& [name, p] : description.targets) targets[name] = {p.x(), p.y(), p.z()};
  Json levels = Json::array();
  if (const Controller* c = description.controller) {
    const ObjectiveSpec& spec = c->objective().spec();
    for (std::size_t l = 0; l < m.levels.size(); ++l) {
      ObjectiveSpec level;
      for (const ObjectiveTerm& term : spec.terms) {
        if (term.level == static_cast<int>(l))
          level.terms.push_back({term.variable, term.target, term.weight, 0});
      }
      Json level_steps = Json::object();
      for (const auto& [status, count] : m.levels[l].status_steps)
        level_steps[ToString(status)] = count;
      levels.push_back({{"spec", ToString(level)},
                        {"status_steps", level_steps},
                        {"last_objective", Number(m.levels[l].last_objective)}});
    }
  }
  Json controller = nullptr;
  if (const Controller* c = description.controller) {
    const ControllerOptions& o = c->options();
    controller = {{"scheme", ToString(o.scheme)},
                  {"evaluate_at", ToString(o.evaluate_at)},
                  {"gain", o.gain},
                  {"horizon", c->horizon()},
                  {"check_domain", o.check_domain},
                  {"domain_margin", o.domain_margin}};
  }
  Json json = {
      {"format", kRunFormat},
      {"version", kRunVersion},
      {"plant", result.plant},
      {"model", description.model.empty() ? Json(nullptr) : Json(description.model)},
      {"controller", controller},
      {"seconds", Number(m.seconds)},
      {"fell", m.fell},
      {"status", std::string(StatusName(m.status))},
      {"status_message", m.status_message},
      {"final", final_values},
      {"objective",
       {{"spec", description.objective},
        {"start", Number(m.objective_start)},
        {"end", Number(m.objective_end)}}},
      {"settle_threshold", Number(m.settle_threshold)},
      {"settle_time_s", Number(m.settle_time_s)},
      {"final_error", Number(m.final_error)},
      {"controller_status_steps", steps},
      {"levels", levels},
      {"knobs", pairs(description.knobs)},
      {"targets", targets},
      {"start", pairs(description.start)},
  };
  Json changes = Json::array();
  for (const auto& [t, knob, value] : description.changes) {
    changes.push_back({{"t_s", t}, {"knob", knob}, {"value", value}});
  }
  json["changes"] = changes;
  if (const OnlineLearner* l = description.learner) {
    const MemoryOptions& memory = l->options().memory;
    long failed = 0;
    for (const EpisodeRefit& r : result.refits) failed += r.record.ok ? 0 : 1;
    json["adapt"] = {
        {"memory", ToString(memory.kind)},
        {"seconds", memory.kind == MemoryKind::kWindow ? memory.window_s : memory.forgetting_s},
        {"window_blocks",
         memory.kind == MemoryKind::kWindow ? Json(memory.window_blocks) : Json(nullptr)},
        {"refit_hz", l->options().refit_hz},
        {"threaded", l->options().threaded},
        {"prior", description.prior.empty() ? Json(nullptr) : Json(description.prior)},
        {"prior_weight",
         description.prior.empty() ? Json(nullptr) : Json(description.prior_weight)},
        {"refits", Json::parse(FormatRefitsJson(result.refits))},
        {"failed_refits", failed},
    };
  } else {
    json["adapt"] = nullptr;
  }
  return json.dump(2) + "\n";
}

std::string FormatRefitsJson(const std::vector<EpisodeRefit>& refits) {
  using Json = nlohmann::ordered_json;
  Json list = Json::array();
  for (const EpisodeRefit& r : refits) {
    list.push_back({{"attempt", r.record.attempt},
                    {"version", r.record.version},
                    {"ok", r.record.ok},
                    {"reason", r.record.ok ? Json(nullptr) : Json(r.record.reason)},
                    {"t_s", r.t_s},
                    {"samples", r.record.samples},
                    {"samples_held", r.record.samples_held},
                    {"rows", r.record.rows},
                    {"weight", Number(r.record.weight)},
                    {"duration_s", r.record.duration_s}});
  }
  return list.dump();
}

// "SECONDS:knob=value,...": the knobs set at the first action period at or after SECONDS.
std::vector<std::tuple<double, std::string, double>> ParseKnobChanges(
    const std::vector<std::string>& texts, double seconds, std::string_view what) {
  const std::string flag(what);
  std::vector<std::tuple<double, std::string, double>> changes;
  for (const std::string& text : texts) {
    const auto colon = text.find(':');
    double at = std::nan("");
    if (colon != std::string::npos) {
      try {
        std::size_t used = 0;
        at = std::stod(text.substr(0, colon), &used);
        if (used != colon) at = std::nan("");
      } catch (const std::exception&) {
        at = std::nan("");
      }
    }
    if (!std::isfinite(at) || at < 0.0 || at >= seconds) {
      char limit[32];
      std::snprintf(limit, sizeof limit, "%.4g", seconds);
      throw Error(flag + " " + Quoted(text) +
                  ": expected SECONDS:knob=value,... with SECONDS in [0, --seconds " + limit + ")");
    }
    for (const auto& [knob, value] : ParseNamedValues(text.substr(colon + 1), flag)) {
      changes.emplace_back(at, knob, value);
    }
  }
  std::stable_sort(changes.begin(), changes.end(),
                   [](const auto& a, const auto& b) { return std::get<0>(a) < std::get<0>(b); });
  return changes;
}

MemoryOptions ParseMemorySpec(std::string_view text, double sample_period, std::string_view what) {
  const std::string flag(what);
  const auto values = ParseNamedValues(text, flag);
  MemoryOptions memory;
  memory.sample_period = sample_period;
  const auto fail = [&] {
    throw Error(flag + " " + Quoted(text) +
                ": expected forgetting=SECONDS or window=SECONDS[,blocks=B]");
  };
  if (values.empty() || values.size() > 2) fail();
  if (values[0].first == "forgetting" && values.size() == 1) {
    memory.kind = MemoryKind::kForgetting;
    memory.forgetting_s = values[0].second;
  } else if (values[0].first == "window") {
    memory.kind = MemoryKind::kWindow;
    memory.window_s = values[0].second;
    if (values.size() == 2) {
      if (values[1].first != "blocks" || values[1].second != std::round(values[1].second) ||
          std::abs(values[1].second) > 1e6) {
        fail();
      }
      memory.window_blocks = static_cast<int>(values[1].second);
    }
  } else {
    fail();
  }
  try {
    memory.Validate();
  } catch (const Error& e) {
    throw Error(flag + ": " + std::string(e.what()));
  }
  return memory;
}

std::vector<std::pair<std::string, double>> ParseNamedValues(std::string_view text,
                                                             std::string_view what) {
  std::vector<std::pair<std::string, double>> values;
  const auto fail = [&](std::size_t at, const std::string& message) {
    throw Error(std::string(what) + " " + Quoted(text) + " column " + std::to_string(at + 1) +
                ": " + message + " (expected name=value pairs separated by ',')");
  };
  const auto is_space = [](char c) { return c == ' ' || c == '\t'; };
  std::size_t pos = 0;
  while (pos < text.size() && is_space(text[pos])) ++pos;
  if (pos == text.size()) return values;
  for (;;) {
    // The name: up to '=', trimmed.
    while (pos < text.size() && is_space(text[pos])) ++pos;
    const std::size_t begin = pos;
    while (pos < text.size() && text[pos] != '=' && text[pos] != ',' && !is_space(text[pos])) {
      ++pos;
    }
    const std::string name(text.substr(begin, pos - begin));
    if (name.empty()) fail(pos, "expected a name");
    while (pos < text.size() && is_space(text[pos])) ++pos;
    if (pos == text.size() || text[pos] != '=') fail(pos, "expected '=' after " + Quoted(name));
    ++pos;
    // The value: a finite number.
    while (pos < text.size() && is_space(text[pos])) ++pos;
    const char* first = text.data() + pos;
    const char* last = text.data() + text.size();
    if (first < last && *first == '+') ++first;
    double value = 0.0;
    const auto [end, ec] = std::from_chars(first, last, value);
    if (ec != std::errc() || !std::isfinite(value)) {
      fail(pos, "expected a finite number for " + Quoted(name));
    }
    pos = static_cast<std::size_t>(end - text.data());
    values.emplace_back(name, value);
    while (pos < text.size() && is_space(text[pos])) ++pos;
    if (pos == text.size()) return values;
    if (text[pos] != ',') fail(pos, "expected ',' or the end after a value");
    ++pos;
  }
}

std::vector<std::pair<std::string, Eigen::Vector3d>> ParseTargets(std::string_view text,
                                                                  std::string_view what) {
  std::vector<std::pair<std::string, Eigen::Vector3d>> targets;
  const auto fail = [&](std::size_t at, const std::string& message) {
    throw Error(std::string(what) + " " + Quoted(text) + " column " + std::to_string(at + 1) +
                ": " + message + " (expected name=x,y,z targets separated by ';')");
  };
  const auto is_space = [](char c) { return c == ' ' || c == '\t'; };
  std::size_t pos = 0;
  while (pos < text.size() && is_space(text[pos])) ++pos;
  if (pos == text.size()) return targets;
  for (;;) {
    // The name: up to '=', trimmed.
    while (pos < text.size() && is_space(text[pos])) ++pos;
    const std::size_t begin = pos;
    while (pos < text.size() && text[pos] != '=' && text[pos] != ';' && !is_space(text[pos])) ++pos;
    const std::string name(text.substr(begin, pos - begin));
    if (name.empty()) fail(pos, "expected a target's name");
    while (pos < text.size() && is_space(text[pos])) ++pos;
    if (pos == text.size() || text[pos] != '=') fail(pos, "expected '=' after " + Quoted(name));
    ++pos;
    // Three finite numbers separated by ','.
    Eigen::Vector3d position;
    for (int c = 0; c < 3; ++c) {
      while (pos < text.size() && is_space(text[pos])) ++pos;
      const char* first = text.data() + pos;
      const char* last = text.data() + text.size();
      if (first < last && *first == '+') ++first;
      const auto [end, ec] = std::from_chars(first, last, position[c]);
      if (ec != std::errc() || !std::isfinite(position[c])) {
        fail(pos, "expected a finite number for coordinate " + std::to_string(c + 1) + " of " +
                      Quoted(name));
      }
      pos = static_cast<std::size_t>(end - text.data());
      while (pos < text.size() && is_space(text[pos])) ++pos;
      if (c < 2 && (pos == text.size() || text[pos] != ',')) {
        fail(pos, "expected ',' and coordinate " + std::to_string(c + 2) + " of " + Quoted(name));
      }
      if (c < 2) ++pos;
    }
    targets.emplace_back(name, position);
    if (pos == text.size()) return targets;
    if (text[pos] != ';') fail(pos, "expected ';' or the end after a target's z");
    ++pos;
  }
}

std::vector<std::string> DomainWarnings(const PlantRun& run, const Controller& controller) {
  const ModelDescription& d = controller.model().description();
  std::vector<std::string> warnings;
  if (d.input_min.size() == 0) return warnings;
  const double margin = controller.options().domain_margin;
  const auto low = [&](Eigen::Index i) {
    return d.input_min[i] - margin * (d.input_max[i] - d.input_min[i]);
  };
  const auto high = [&](Eigen::Index i) {
    return d.input_max[i] + margin * (d.input_max[i] - d.input_min[i]);
  };
  const auto text = [](double v) {
    char buffer[32];
    std::snprintf(buffer, sizeof buffer, "%.4g", v);
    return std::string(buffer);
  };
  const auto range = [&](Eigen::Index i) {
    return "[" + text(low(i)) + ", " + text(high(i)) + "]";
  };
  // Objective targets against their variables' boxes (state inputs only have one).
  for (const ObjectiveTerm& term : controller.objective().spec().terms) {
    const auto it = std::find(d.state.begin(), d.state.end(), term.variable);
    if (it == d.state.end()) continue;
    const Eigen::Index i = it - d.state.begin();
    if (term.target < low(i) || term.target > high(i)) {
      warnings.push_back("objective level " + std::to_string(term.level + 1) + ": the target " +
                         text(term.target) + " of " + Quoted(term.variable) +
                         " is outside the model's training domain " + range(i) +
                         ": the controller cannot be trusted to reach it");
    }
  }
  // The start: the model's state inputs and actions as the run has them now.
  std::vector<std::string> outside;
  const Eigen::Index n_s = static_cast<Eigen::Index>(d.state.size());
  for (Eigen::Index i = 0; i < d.input_min.size(); ++i) {
    const std::string& name = i < n_s ? d.state[i] : d.action[i - n_s];
    const double value = i < n_s ? run.state(name) : run.action()[run.plant().action_index(name)];
    if (value < low(i) || value > high(i)) {
      outside.push_back(name + " " + text(value) + " (domain " + range(i) + ")");
    }
  }
  if (!outside.empty()) {
    warnings.push_back("the start is outside the model's training domain in " + JoinNames(outside) +
                       (controller.options().check_domain
                            ? ": the controller holds its safe action (status outside_domain) "
                              "until it is back inside"
                            : ": the model extrapolates there"));
  }
  return warnings;
}

PlantPose ToPlantPose(const std::vector<std::pair<std::string, double>>& values) {
  PlantPose pose;
  for (const auto& [name, value] : values) {
    const std::size_t dot = name.rfind('.');
    if (dot == std::string::npos) {
      pose.Set(name, value);
    } else {
      pose.Set(name.substr(0, dot), name.substr(dot + 1), value);
    }
  }
  return pose;
}

}  // namespace cml::sim
