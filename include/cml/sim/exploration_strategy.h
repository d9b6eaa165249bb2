// Exploration strategies (docs/exploration.md): what chooses the explored actions' references
// at each action step of ExplorePlant (plant_exploration.h), selected by name.
//
//   random         the paper's seeded random walk: each explored action draws a value uniform in
//                  its range and holds it a uniform number of steps (plant_exploration.h), bit for
//                  bit the walk ExplorePlant always made;
//   active         every hold, among `candidates` uniform draws in the ranges (each through the
//                  plant file's guards, and the safety filter when on), the one of largest
//                  predictive variance h(z) of the current model's statistics (exploration.h,
//                  PredictiveVariance); the random walk until a first model exists;
//   developmental  the random walk over a growing set of the explored actions, introduced in
//                  `stages` groups in the plan's order, the others held; the next group comes when
//                  the current model's one-step error per output on recent samples stops falling
//                  (DevelopmentalOptions). One model over every action throughout: the samples of
//                  the earlier stages stay in its statistics.
//
// A strategy writes the explored actions' entries of the action vector (plant order) and leaves
// the others (their hold values). It draws from its own std::mt19937_64 seeded with the
// exploration's seed, mapped by bit operations (draws.h), so a seed gives the same log on every
// platform.
#pragma once

#include <Eigen/Dense>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "cml/exploration.h"
#include "cml/forward_model.h"

namespace cml::sim {

struct ExploredAction;

// The strategies' names, in the order above; the first is the default.
std::vector<std::string> ExplorationStrategyNames();

struct ActiveOptions {
  int candidates = 16;  // uniform draws scored per choice (1 to 4096)
  void Validate() const;
};

// The schedule of `developmental`: a stage lasts at least min_stage_s and at most max_stage_s
// of exploration; in between, every window_s the median over outputs of
//   r_i = mean squared one-step error of output i in the last window / in the window before
// is compared with 1 - tolerance, and the next group comes when it is above (the typical
// output's error fell by less than `tolerance` over one window: the model has learned what
// the current actions show). Outputs with no error in the window before do not count.
struct DevelopmentalOptions {
  int stages = 3;  // groups of ceil(n / stages) explored actions, in the plan's order (>= 1)
  double window_s = 5.0;
  double tolerance = 0.05;  // in [0, 1)
  double min_stage_s = 10.0, max_stage_s = 60.0;
  void Validate() const;
};

// What a strategy sees at one action step.
struct ExplorationStep {
  const Eigen::VectorXd* state = nullptr;        // s_t (plant order)
  const ForwardModel* model = nullptr;           // the current model, nullptr before the first
  const PredictiveVariance* variance = nullptr;  // its statistics' (ready), or nullptr
  // Makes a candidate action what would be applied (the plant file's guards, without
  // counting) and says whether the safety filter predicts it safe (true with the filter off
  // or before a model). Set by ExplorePlant.
  std::function<bool(Eigen::VectorXd& action)> prepare;
};

class ExplorationStrategy {
 public:
  virtual ~ExplorationStrategy() = default;
  virtual std::string_view name() const = 0;
  // A new episode (the start, then after each failure): holds restart.
  virtual void Restart() = 0;
  // Writes the explored actions' references into action (plant order). Returns who chose
  // them: the strategy's name, or "random" where it fell back on the random walk.
  virtual std::string_view Propose(const ExplorationStep& step, Eigen::VectorXd& action) = 0;
  // A guard cut explored action k (the plan's index): its hold ends now.
  virtual void EndHold(std::size_t k) = 0;
  // After a step, when a model existed: the squared one-step error of each output (the
  // model's prediction of the new state) and the step's row.
  virtual void Observe(const Eigen::VectorXd& squared_error, std::size_t row) {
    static_cast<void>(squared_error);
    static_cast<void>(row);
  }
  // The rows where each stage began (developmental; empty otherwise).
  virtual std::vector<std::size_t> stage_starts() const { return {}; }
};

struct StrategyOptions {
  ActiveOptions active;
  DevelopmentalOptions developmental;
};

// The strategy of this name over the plan, with the hold values (plant order) of the actions
// it holds, the action period in s and the seed. Throws cml::Error naming the strategies for an
// unknown name, or for bad options.
std::unique_ptr<ExplorationStrategy> MakeExplorationStrategy(
    std::string_view name, const std::vector<ExploredAction>& plan,
    const Eigen::VectorXd& hold_values, double period_s, std::uint64_t seed,
    const StrategyOptions& options = {});

// The developmental stages' groups: plan indices, stages groups of ceil(n / stages) in order
// (fewer groups when n < stages).
std::vector<std::vector<std::size_t>> DevelopmentalGroups(std::size_t explored, int stages);

}  // namespace cml::sim
