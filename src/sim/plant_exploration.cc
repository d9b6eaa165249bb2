// Exploration of any plant: seeded random held references per action (plant_exploration.h).
#include "cml/sim/plant_exploration.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <memory>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "cml/error.h"
#include "cml/online_learner.h"
#include "cml/sim/exploration_strategy.h"
#include "draws.h"

namespace cml::sim {
namespace {

std::string Text(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.17g", value);
  return buffer;
}

}  // namespace

std::vector<ExploredAction> ExplorationPlan(const Plant& plant) {
  const ExplorationSpec& spec = plant.spec().exploration;
  std::vector<ExploredAction> plan;
  for (int i = 0; i < static_cast<int>(plant.action_names().size()); ++i) {
    ExploredAction a;
    a.action = i;
    a.min = plant.action_min()[i];
    a.max = plant.action_max()[i];
    a.max_rate = plant.spec().actions[i].max_rate;
    if (spec.enabled) {
      // Only the listed actions, with their bounds and hold times.
      const auto it = std::find_if(
          spec.actions.begin(), spec.actions.end(),
          [&](const ExplorationActionSpec& e) { return e.action == plant.action_names()[i]; });
      if (it == spec.actions.end()) continue;
      a.min = it->min;
      a.max = it->max;
      a.min_hold_steps = it->min_hold_steps;
      a.max_hold_steps = it->max_hold_steps;
      if (!it->position_state.empty()) {
        a.position = plant.state_index(it->position_state);
        a.position_min = it->position_min;
        a.position_max = it->position_max;
      }
    }
    plan.push_back(a);
  }
  return plan;
}

double BrakingSpeed(double room, double period, double max_rate) {
  if (room <= 0.0 || !std::isfinite(max_rate)) return room / period;
  // Braking from m steps' speed, m step, covers period step m (m + 1) / 2: the largest m whose
  // distance fits, in units of period x step (the closed form, then corrected for rounding).
  const double step = max_rate * period;
  const double units = room / (period * step);
  double m = std::floor(0.5 * (std::sqrt(1.0 + 8.0 * units) - 1.0));
  while (m > 0.0 && 0.5 * m * (m + 1.0) > units) m -= 1.0;
  while (0.5 * (m + 1.0) * (m + 2.0) <= units) m += 1.0;
  // In [m step, (m + 1) step) the distance period ((m + 1) v - step m (m + 1) / 2) is room at:
  return room / (period * (m + 1.0)) + 0.5 * step * m;
}

void PlantExplorationOptions::Validate() const {
  if (!(std::isfinite(seconds) && seconds > 0.0 && seconds <= 1e6)) {
    throw Error("PlantExplorationOptions.seconds: expected a duration in (0, 1e6] s, got " +
                std::to_string(seconds));
  }
  const std::vector<std::string> names = ExplorationStrategyNames();
  if (std::find(names.begin(), names.end(), strategy) == names.end()) {
    throw Error("PlantExplorationOptions.strategy: expected one of " + JoinNames(names) + ", got " +
                Quoted(strategy));
  }
  strategy_options.active.Validate();
  strategy_options.developmental.Validate();
  filter.Validate();
  if (!(fallback_scale > 0.0 && fallback_scale <= 1.0)) {
    throw Error("PlantExplorationOptions.fallback_scale: expected a fraction in (0, 1], got " +
                Text(fallback_scale));
  }
  if (model.degree < 1 || model.degree > 3) {
    throw Error("PlantExplorationOptions.model.degree: expected 1 to 3, got " +
                std::to_string(model.degree));
  }
  if (!(std::isfinite(model.refit_hz) && model.refit_hz > 0.0)) {
    throw Error("PlantExplorationOptions.model.refit_hz: expected a positive rate in Hz, got " +
                Text(model.refit_hz));
  }
}

std::vector<SafeBound> ExplorationSafeSet(const Plant& plant, const std::vector<UserBound>& user) {
  const PlantSpec& spec = plant.spec();
  std::vector<SafeBound> bounds;
  for (int i = 0; i < static_cast<int>(spec.states.size()); ++i) {
    const StateSpec& st = spec.states[i];
    // The failure bounds of the plant file.
    if (spec.failure.safe_bounds && (std::isfinite(st.safe_min) || std::isfinite(st.safe_max))) {
      bounds.push_back({i, st.safe_min, st.safe_max, st.name, "safe"});
    }
    // The tilt bound, on the tilt states of its body.
    if (spec.failure.tilt.max_rad > 0.0 && st.type == StateType::kTilt &&
        st.body == spec.failure.tilt.body) {
      bounds.push_back({i, -spec.failure.tilt.max_rad, spec.failure.tilt.max_rad, st.name, "tilt"});
    }
  }
  // The safety monitor's threshold: beyond it the plant file's guard takes over.
  const ExplorationSafetySpec& safety = spec.exploration.safety;
  if (!safety.state.empty()) {
    bounds.push_back({plant.state_index(safety.state), -safety.max_abs, safety.max_abs,
                      safety.state, "safety monitor"});
  }
  for (const UserBound& b : user) {
    int index = -1;
    try {
      index = plant.state_index(b.state);
    } catch (const Error& e) {
      throw Error("bound on '" + b.state + "': " + e.what());
    }
    if (!(b.min <= b.max) || (std::isinf(b.min) && std::isinf(b.max))) {
      throw Error("bound on '" + b.state + "': expected min <= max with a finite end, got [" +
                  Text(b.min) + ", " + Text(b.max) + "]");
    }
    bounds.push_back({index, b.min, b.max, b.state, "user"});
  }
  return bounds;
}

namespace {

// The fallback's amplitudes: another stream than the strategy's for the same seed.
constexpr std::uint64_t kFallbackStream = 0x6a09e667f3bcc909ULL;

// The filter column's indices (kFilterColumnValues).
constexpr std::uint8_t kFilterOff = 0;
constexpr std::uint8_t kFilterFallback = 7;
constexpr std::uint8_t kFilterMonitor = 8;
std::uint8_t FilterColumn(FilterOutcome outcome) { return static_cast<std::uint8_t>(outcome) + 1; }

// The plant file's guards (the header's scheme) on an action at state s: the safety monitor,
// else the position boxes. With log and strategy (the applied action) they count and end
// holds; without (a candidate's preview) they only edit. Returns whether the monitor took over.
struct Guards {
  const std::vector<ExploredAction>* plan = nullptr;
  const ExplorationSafetySpec* safety = nullptr;
  int safety_state = -1;
  const Eigen::VectorXd* hold_values = nullptr;
  double period = 0.0;

  bool Apply(const Eigen::VectorXd& s, Eigen::VectorXd& action, ExplorationLog* log,
             ExplorationStrategy* strategy) const {
    const bool unsafe = safety_state >= 0 && std::abs(s[safety_state]) > safety->max_abs;
    if (unsafe && log) ++log->safety_steps;
    for (std::size_t k = 0; k < plan->size(); ++k) {
      const ExploredAction& a = (*plan)[k];
      if (unsafe) {
        action[a.action] =
            a.position < 0
                ? (*hold_values)[a.action]
                : std::clamp(safety->return_gain *
                                 (0.5 * (a.position_min + a.position_max) - s[a.position]),
                             a.min, a.max);
        continue;
      }
      if (a.position < 0) continue;
      const double position = s[a.position];
      if (!std::isfinite(a.max_rate)) {
        // No rate limit: the velocity may stop at once, so one period may reach the edge.
        const double next = position + action[a.action] * period;
        if (next > a.position_max || next < a.position_min) {
          if (log) ++log->limit_steps;
          action[a.action] = (std::clamp(next, a.position_min, a.position_max) - position) / period;
          if (strategy) strategy->EndHold(k);
        }
        continue;
      }
      // Rate-limited: the velocity must leave room to brake before either edge.
      const double high = BrakingSpeed(a.position_max - position, period, a.max_rate);
      const double low = -BrakingSpeed(position - a.position_min, period, a.max_rate);
      if (action[a.action] > high || action[a.action] < low) {
        if (log) ++log->limit_steps;
        action[a.action] = std::clamp(action[a.action], low, high);
        if (strategy) strategy->EndHold(k);
      }
    }
    return unsafe;
  }
};

// The exploration's own model: a learner over every state and action, its newest model, the
// filter and the predictive variance built on it.
struct ExplorationModel {
  ExplorationModel(const Plant& plant, const PlantExplorationOptions& options)
      : learner(plant.state_names(), plant.action_names(), plant.state_names(),
                [&] {
                  MemoryOptions memory;
                  memory.kind = MemoryKind::kAll;
                  memory.sample_period = plant.action_period_s();
                  OnlineLearnerOptions o;
                  o.fit.degree = options.model.degree;
                  o.fit.action_kinds = plant.action_kinds();
                  o.fit.threads = 1;
                  o.memory = memory;
                  o.refit_hz = std::min(options.model.refit_hz, plant.spec().action_rate_hz);
                  o.threaded = false;
                  return o;
                }()),
        bounds(ExplorationSafeSet(plant, options.bounds)),
        filter_options(options.filter),
        statistics(learner.num_features(), learner.num_targets()) {
    const int n_s = static_cast<int>(plant.state_names().size());
    const int n_a = static_cast<int>(plant.action_names().size());
    z.resize(n_s + n_a);
    predicted.resize(n_s);
    error.resize(n_s);
  }

  // Takes a new model, if the learner made one: the filter and the variance on it.
  void Update() {
    if (!learner.Update()) return;
    model = learner.model();
    workspace = model->MakeWorkspace();
    filter = std::make_unique<SafetyFilter>(*model, bounds, filter_options);
    learner.Statistics(statistics, input_min, input_max);
    if (!variance) variance = std::make_unique<PredictiveVariance>(model->basis());
    variance->Update(statistics);
  }

  OnlineLearner learner;
  std::vector<SafeBound> bounds;
  SafetyFilterOptions filter_options;
  std::shared_ptr<const FeatureModel> model;
  std::unique_ptr<ModelWorkspace> workspace;
  std::unique_ptr<SafetyFilter> filter;
  std::unique_ptr<PredictiveVariance> variance;
  SufficientStatistics statistics;
  Eigen::VectorXd input_min, input_max, z, predicted, error;
};

}  // namespace

ExplorationLog ExplorePlant(PlantRun& run, const PlantExplorationOptions& options,
                            const ProgressCallback& progress, const PlantStepCallback& on_step) {
  options.Validate();
  const Plant& plant = run.plant();
  const std::vector<ExploredAction> plan = ExplorationPlan(plant);
  // The safe set is checked before anything runs (an unknown state of the user's).
  if (!options.bounds.empty()) ExplorationSafeSet(plant, options.bounds);
  run.Reset(options.start);
  const double rate = plant.spec().action_rate_hz;
  const auto total_rows = static_cast<std::size_t>(std::llround(options.seconds * rate));

  ExplorationLog log;
  log.columns = {"t", "episode"};
  log.columns.insert(log.columns.end(), plant.state_names().begin(), plant.state_names().end());
  log.columns.insert(log.columns.end(), plant.action_names().begin(), plant.action_names().end());
  log.values.reserve(total_rows * log.columns.size());
  log.choosers = ExplorationStrategyNames();
  log.row_chooser.reserve(total_rows);
  log.row_filter.reserve(total_rows);

  // Actions left out of the plan stay at the values the reset gave them.
  Eigen::VectorXd action = run.action();
  const Eigen::VectorXd hold_values = action;
  const double period = plant.action_period_s();
  const std::unique_ptr<ExplorationStrategy> strategy = MakeExplorationStrategy(
      options.strategy, plan, hold_values, period, options.seed, options.strategy_options);
  const ExplorationSafetySpec& safety = plant.spec().exploration.safety;
  const int safety_state = safety.state.empty() ? -1 : plant.state_index(safety.state);
  const Guards guards{&plan, &safety, safety_state, &hold_values, period};
  // The model, when the filter or the strategy uses one.
  std::unique_ptr<ExplorationModel> learned;
  if (options.safety_filter || options.strategy != "random") {
    learned = std::make_unique<ExplorationModel>(plant, options);
  }
  Eigen::VectorXd previous_state, filtered = action;
  Eigen::VectorXd fallback_offset = Eigen::VectorXd::Zero(action.size());
  bool fallback_second = false;
  std::mt19937_64 fallback_rng(options.seed ^ kFallbackStream);
  // The fallback: a fraction of the proposed offset from the hold values, then its opposite, so
  // that whatever the plant integrates (a velocity reference's position, a force's velocity)
  // comes back every two steps; a fresh amplitude per doublet (of its own stream), so that states
  // and actions are not collinear in the first model's data.
  auto doublet = [&](Eigen::VectorXd& a) {
    if (!fallback_second) {
      const double amplitude = options.fallback_scale * Uniform(fallback_rng);
      for (const ExploredAction& e : plan) {
        fallback_offset[e.action] = amplitude * (a[e.action] - hold_values[e.action]);
      }
    }
    for (const ExploredAction& e : plan) {
      a[e.action] =
          hold_values[e.action] + (fallback_second ? -1.0 : 1.0) * fallback_offset[e.action];
    }
    fallback_second = !fallback_second;
  };
  // The filter's box: the explored ranges; the other actions stay at their hold values.
  Eigen::VectorXd box_min = hold_values, box_max = hold_values;
  for (const ExploredAction& a : plan) {
    box_min[a.action] = a.min;
    box_max[a.action] = a.max;
  }
  ExplorationStep step;
  step.prepare = [&](Eigen::VectorXd& candidate) {
    const bool unsafe = guards.Apply(*step.state, candidate, nullptr, nullptr);
    if (unsafe || !options.safety_filter || !learned || !learned->filter) return true;
    return learned->filter->Safe(*step.state, candidate, hold_values);
  };
  int episode = 0;
  std::size_t next_progress = 0;
  if (on_step) on_step(run);
  for (std::size_t row = 0; row < total_rows; ++row) {
    const Eigen::VectorXd& s = run.state();
    step.state = &s;
    step.model = learned ? learned->model.get() : nullptr;
    step.variance = learned ? learned->variance.get() : nullptr;
    // The strategy's references.
    const std::string_view chooser = strategy->Propose(step, action);
    std::uint8_t filter_column = kFilterOff;
    const bool has_model = learned && learned->filter;
    // Before a first model, the filter's fallback: small doublets about the hold values.
    if (options.safety_filter && !has_model) {
      doublet(action);
      filter_column = kFilterFallback;
      ++log.fallback_steps;
    }
    // The guards: the safety monitor, else the position boxes.
    const bool unsafe = guards.Apply(s, action, &log, strategy.get());
    // The filter, on what the guards left (not on the monitor's return action).
    if (options.safety_filter && has_model) {
      if (unsafe) {
        filter_column = kFilterMonitor;
      } else {
        const FilterOutcome outcome =
            learned->filter->Filter(s, action, hold_values, box_min, box_max, filtered);
        filter_column = FilterColumn(outcome);
        if (outcome != FilterOutcome::kKept) {
          ++log.filter_changes;
          if (outcome == FilterOutcome::kUncertified || outcome == FilterOutcome::kLeastUnsafe) {
            ++log.least_unsafe;
          }
          if (outcome == FilterOutcome::kUncertified) {
            // The model certifies nothing here yet: the fallback's doublets, which keep the data
            // coming without drift (holding still would teach the model nothing).
            doublet(action);
            guards.Apply(s, action, nullptr, nullptr);
          } else {
            action = filtered;
          }
        }
      }
    }
    if (safety_state >= 0) {
      log.safety_state_max_abs = std::max(log.safety_state_max_abs, std::abs(s[safety_state]));
    }
    // Log the row: time, episode, state, then step and log the action as the plant applied
    // it (after its range and rate limits) from now to the next row.
    log.values.push_back(static_cast<double>(row) / rate);
    log.values.push_back(episode);
    log.values.insert(log.values.end(), s.data(), s.data() + s.size());
    log.row_chooser.push_back(static_cast<std::uint8_t>(
        std::find(log.choosers.begin(), log.choosers.end(), chooser) - log.choosers.begin()));
    log.row_filter.push_back(filter_column);
    if (learned) previous_state = s;
    const PlantStatus status = run.Step(action);
    const Eigen::VectorXd& applied = run.action();
    log.values.insert(log.values.end(), applied.data(), applied.data() + applied.size());
    // The model learns the transition (never one across a failure).
    if (learned && status == PlantStatus::kOk) {
      ExplorationModel& m = *learned;
      const auto n_s = previous_state.size();
      m.z.head(n_s) = previous_state;
      m.z.tail(applied.size()) = applied;
      if (m.model) {
        m.model->Predict(previous_state, applied, m.predicted, *m.workspace);
        m.error = (m.predicted - run.state()).cwiseAbs2();
        if (m.error.allFinite()) strategy->Observe(m.error, row);
      }
      m.learner.AddSample(m.z, run.state());
      m.Update();
    }
    // A failed episode is recorded and the next one starts from the start pose.
    if (status != PlantStatus::kOk) {
      ++log.falls;
      log.episode_endings.push_back(std::string(StatusName(run.status())) + ": " +
                                    run.status_message());
      run.Reset(options.start);
      action = hold_values;
      strategy->Restart();
      fallback_second = false;
      ++episode;
      ++log.episodes;
    }
    if (on_step) on_step(run);
    if (progress && row >= next_progress) {
      progress(static_cast<double>(row + 1) / static_cast<double>(total_rows));
      next_progress = row + std::max<std::size_t>(1, total_rows / 100);
    }
  }
  if (learned) log.model_refits = learned->learner.version();
  log.stage_starts = strategy->stage_starts();
  if (progress) progress(1.0);
  return log;
}

std::string FormatCsv(const ExplorationLog& log) {
  std::string out;
  const std::size_t columns = log.columns.size();
  out.reserve(64 + log.values.size() * 22);
  // Header.
  for (std::size_t c = 0; c < columns; ++c) {
    if (c) out += ',';
    out += log.columns[c];
  }
  // Who chose each row's action and what the filter did, when the log says.
  const bool choices = !log.row_chooser.empty() && log.row_chooser.size() == log.rows() &&
                       log.row_filter.size() == log.rows();
  if (choices) out += ",strategy,filter";
  out += '\n';
  // Rows, shortest round-trip numbers; column 1 is the integer episode.
  char buffer[32];
  for (std::size_t row = 0; row < log.rows(); ++row) {
    for (std::size_t c = 0; c < columns; ++c) {
      if (c) out += ',';
      // Negative zero prints as 0.
      const double value = log.at(row, c) == 0.0 ? 0.0 : log.at(row, c);
      const auto result =
          c == 1 ? std::to_chars(buffer, buffer + sizeof(buffer), static_cast<long long>(value))
                 : std::to_chars(buffer, buffer + sizeof(buffer), value);
      out.append(buffer, result.ptr);
    }
    if (choices) {
      out += ',';
      out += log.row_chooser[row] < log.choosers.size() ? log.choosers[log.row_chooser[row]] : "?";
      out += ',';
      out += kFilterColumnValues[std::min<std::size_t>(log.row_filter[row],
                                                       std::size(kFilterColumnValues) - 1)];
    }
    out += '\n';
  }
  return out;
}

TransitionSet LogTransitions(const ExplorationLog& log, const Plant& plant,
                             const std::vector<std::string>& state,
                             const std::vector<std::string>& action) {
  auto column = [&](const std::string& name) {
    const auto it = std::find(log.columns.begin(), log.columns.end(), name);
    if (it == log.columns.end()) throw Error("the exploration log has no column '" + name + "'");
    return static_cast<std::size_t>(it - log.columns.begin());
  };
  std::vector<std::size_t> inputs;
  inputs.reserve(state.size() + action.size());
  for (const auto& name : state) inputs.push_back(column(name));
  for (const auto& name : action) inputs.push_back(column(name));
  const std::size_t episode = column("episode");
  std::vector<std::size_t> rows;
  for (std::size_t r = 0; r + 1 < log.rows(); ++r) {
    if (log.at(r, episode) == log.at(r + 1, episode)) rows.push_back(r);
  }
  Eigen::MatrixXd Z(static_cast<Eigen::Index>(rows.size()),
                    static_cast<Eigen::Index>(inputs.size()));
  Eigen::MatrixXd Y(Z.rows(), static_cast<Eigen::Index>(state.size()));
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const auto r = static_cast<Eigen::Index>(i);
    for (std::size_t j = 0; j < inputs.size(); ++j) {
      Z(r, static_cast<Eigen::Index>(j)) = log.at(rows[i], inputs[j]);
    }
    for (std::size_t j = 0; j < state.size(); ++j) {
      Y(r, static_cast<Eigen::Index>(j)) = log.at(rows[i] + 1, inputs[j]);
    }
  }
  TransitionSet set = MakeTransitionSet(state, action, std::move(Z), std::move(Y));
  for (const auto& name : action) {
    set.action_kinds.push_back(plant.action_kinds()[plant.action_index(name)]);
  }
  return set;
}

}  // namespace cml::sim
