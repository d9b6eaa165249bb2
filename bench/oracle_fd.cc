// The oracle's finite-difference step on the whole-body plant (docs/control.md, "Oracle"):
// the action Jacobian of one action period by central differences at relative steps from
// 1e-1 to 1e-8 of each action's range, at three states of the plant (at rest; arms swinging;
// the base driving and turning with the arms moving), each against the Richardson
// extrapolation (4 J(h / 2) - J(h)) / 3 at h = 1e-3. One line per step (markdown): per
// state the largest relative column error max_j |J_j(h) - J_j*| / |J_j*|.
//
//   oracle_fd [plant.json]    default: plants/ubot5_wholebody.json of the source tree
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "cml/sim/oracle.h"
#include "cml/sim/plant.h"

namespace {

using cml::sim::OracleModel;
using cml::sim::Plant;
using cml::sim::PlantRun;

// Every plant state and action.
cml::ModelDescription Everything(const Plant& plant) {
  cml::ModelDescription d;
  d.state = plant.state_names();
  d.action = plant.action_names();
  d.outputs = plant.state_names();
  return d;
}

// J at the run's state and its applied action, with the given relative step.
Eigen::MatrixXd Jacobian(const Plant& plant, const PlantRun& run, double relative_step) {
  OracleModel oracle(plant, Everything(plant), relative_step);
  oracle.Sync(run);
  auto ws = oracle.MakeWorkspace();
  Eigen::MatrixXd J(oracle.num_outputs(), oracle.num_action());
  oracle.JacobianAction(run.state(), run.action(), J, *ws);
  return J;
}

double WorstColumnError(const Eigen::MatrixXd& J, const Eigen::MatrixXd& reference) {
  double worst = 0.0;
  for (Eigen::Index j = 0; j < J.cols(); ++j) {
    worst = std::max(worst, (J.col(j) - reference.col(j)).norm() / reference.col(j).norm());
  }
  return worst;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const std::string file =
        argc > 1 ? argv[1] : std::string(CML_SOURCE_DIR) + "/plants/ubot5_wholebody.json";
    const Plant plant(file);
    const Eigen::Index n_a = static_cast<Eigen::Index>(plant.action_names().size());
    // Three runs: at rest, arms swinging (1 s), driving and turning with the arms swinging (2 s)
    std::vector<PlantRun> runs;
    for (int r = 0; r < 3; ++r) {
      runs.emplace_back(plant);
      const int steps = static_cast<int>(r * 1.0 / plant.action_period_s());
      for (int k = 0; k < steps; ++k) {
        Eigen::VectorXd a = Eigen::VectorXd::Zero(n_a);
        for (Eigen::Index j = 0; j < 6; ++j)
          a[j] = 0.8 * std::sin(0.3 * k + 1.1 * static_cast<double>(j));
        if (r == 2) {
          a[7] = 0.3;
          a[8] = 0.5;
        }
        runs.back().Step(a);
      }
      if (runs.back().status() != cml::sim::PlantStatus::kOk) {
        std::fprintf(stderr, "oracle_fd: run %d failed: %s\n", r,
                     runs.back().status_message().c_str());
        return 1;
      }
    }
    std::vector<Eigen::MatrixXd> reference;
    reference.reserve(runs.size());
    for (const PlantRun& run : runs) {
      reference.push_back((4.0 * Jacobian(plant, run, 5e-4) - Jacobian(plant, run, 1e-3)) / 3.0);
    }
    std::printf("| relative step | at rest | arms swinging | driving, turning, arms |\n");
    std::printf("|---|---|---|---|\n");
    for (const double step :
         {1e-1, 3e-2, 1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 1e-6, 1e-7, 1e-8}) {
      std::printf("| %g |", step);
      for (std::size_t r = 0; r < runs.size(); ++r) {
        std::printf(" %.2g |", WorstColumnError(Jacobian(plant, runs[r], step), reference[r]));
      }
      std::printf("\n");
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "oracle_fd: %s\n", e.what());
    return 1;
  }
}
