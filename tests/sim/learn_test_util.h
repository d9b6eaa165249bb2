// A model of a plant learned from its exploration log, as `cml fit` learns it from the CSV:
// the named states and actions (default: all) as inputs, their next values as targets, the
// plant's action kinds.
#pragma once

#include <Eigen/Dense>
#include <algorithm>
#include <string>
#include <vector>

#include "cml/fit.h"
#include "cml/sim/plant.h"
#include "cml/sim/plant_exploration.h"

namespace cml::sim::fixtures {

inline FeatureModel FitOnLog(const Plant& plant, const ExplorationLog& log,
                             std::vector<std::string> states = {},
                             std::vector<std::string> actions = {}) {
  if (states.empty()) states = plant.state_names();
  if (actions.empty()) actions = plant.action_names();
  // The log's columns of the inputs: states, then actions.
  std::vector<std::size_t> columns;
  for (const auto* names : {&states, &actions}) {
    for (const std::string& name : *names) {
      columns.push_back(static_cast<std::size_t>(
          std::find(log.columns.begin(), log.columns.end(), name) - log.columns.begin()));
    }
  }
  FitOptions fit;
  for (const std::string& a : actions) {
    fit.action_kinds.push_back(plant.action_kinds()[plant.action_index(a)]);
  }
  ModelBuilder builder(states, actions, states, fit);
  // Transitions: consecutive rows of one episode; z = [s; a] of a row, y = s of the next.
  const int ns = static_cast<int>(states.size());
  const int nz = static_cast<int>(columns.size());
  Eigen::MatrixXd z(1, nz), y(1, ns);
  for (std::size_t row = 0; row + 1 < log.rows(); ++row) {
    if (log.at(row, 1) != log.at(row + 1, 1)) continue;
    for (int c = 0; c < nz; ++c) z(0, c) = log.at(row, columns[c]);
    for (int c = 0; c < ns; ++c) y(0, c) = log.at(row + 1, columns[c]);
    builder.AddRows(z, y);
  }
  return builder.Fit();
}

}  // namespace cml::sim::fixtures
