// Exploration of any plant: seeded random held references per action (plant_exploration.h).
#include "cml/sim/plant_exploration.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "cml/error.h"
#include "draws.h"

namespace cml::sim {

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
}

ExplorationLog ExplorePlant(PlantRun& run, const PlantExplorationOptions& options,
                            const ProgressCallback& progress, const PlantStepCallback& on_step) {
  options.Validate();
  const Plant& plant = run.plant();
  const std::vector<ExploredAction> plan = ExplorationPlan(plant);
  run.Reset(options.start);
  const double rate = plant.spec().action_rate_hz;
  const auto total_rows = static_cast<std::size_t>(std::llround(options.seconds * rate));

  ExplorationLog log;
  log.columns = {"t", "episode"};
  log.columns.insert(log.columns.end(), plant.state_names().begin(), plant.state_names().end());
  log.columns.insert(log.columns.end(), plant.action_names().begin(), plant.action_names().end());
  log.values.reserve(total_rows * log.columns.size());

  std::mt19937_64 rng(options.seed);
  // Actions left out of the plan stay at the values the reset gave them.
  Eigen::VectorXd action = run.action();
  const Eigen::VectorXd hold_values = action;
  std::vector<double> drawn(plan.size(), 0.0);
  std::vector<int> steps_left(plan.size(), 0);
  const ExplorationSafetySpec& safety = plant.spec().exploration.safety;
  const int safety_state = safety.state.empty() ? -1 : plant.state_index(safety.state);
  const double period = plant.action_period_s();
  int episode = 0;
  std::size_t next_progress = 0;
  if (on_step) on_step(run);
  for (std::size_t row = 0; row < total_rows; ++row) {
    const Eigen::VectorXd& s = run.state();
    // Draw new references where the hold has run out: the middle of the range plus a uniform
    // offset, so a range symmetric about 0 draws exactly half-width x (2u - 1).
    for (std::size_t k = 0; k < plan.size(); ++k) {
      const ExploredAction& a = plan[k];
      if (steps_left[k] == 0) {
        drawn[k] = 0.5 * (a.min + a.max) + 0.5 * (a.max - a.min) * (2.0 * Uniform(rng) - 1.0);
        steps_left[k] = UniformInt(rng, a.min_hold_steps, a.max_hold_steps);
      }
      --steps_left[k];
      action[a.action] = drawn[k];
    }
    // The guards: the safety monitor, else the position boxes.
    const bool unsafe = safety_state >= 0 && std::abs(s[safety_state]) > safety.max_abs;
    if (unsafe) ++log.safety_steps;
    for (std::size_t k = 0; k < plan.size(); ++k) {
      const ExploredAction& a = plan[k];
      if (unsafe) {
        action[a.action] =
            a.position < 0
                ? hold_values[a.action]
                : std::clamp(safety.return_gain *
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
          ++log.limit_steps;
          action[a.action] = (std::clamp(next, a.position_min, a.position_max) - position) / period;
          steps_left[k] = 0;
        }
        continue;
      }
      // Rate-limited: the velocity must leave room to brake before either edge.
      const double high = BrakingSpeed(a.position_max - position, period, a.max_rate);
      const double low = -BrakingSpeed(position - a.position_min, period, a.max_rate);
      if (action[a.action] > high || action[a.action] < low) {
        ++log.limit_steps;
        action[a.action] = std::clamp(action[a.action], low, high);
        steps_left[k] = 0;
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
    const PlantStatus status = run.Step(action);
    const Eigen::VectorXd& applied = run.action();
    log.values.insert(log.values.end(), applied.data(), applied.data() + applied.size());
    // A failed episode is recorded and the next one starts from the start pose.
    if (status != PlantStatus::kOk) {
      ++log.falls;
      log.episode_endings.push_back(std::string(StatusName(run.status())) + ": " +
                                    run.status_message());
      run.Reset(options.start);
      action = hold_values;
      std::fill(steps_left.begin(), steps_left.end(), 0);
      ++episode;
      ++log.episodes;
    }
    if (on_step) on_step(run);
    if (progress && row >= next_progress) {
      progress(static_cast<double>(row + 1) / static_cast<double>(total_rows));
      next_progress = row + std::max<std::size_t>(1, total_rows / 100);
    }
  }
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
