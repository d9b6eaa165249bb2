// The exploration strategies: random walk, active, developmental (exploration_strategy.h).
#include "cml/sim/exploration_strategy.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "cml/error.h"
#include "cml/sim/plant_exploration.h"
#include "draws.h"

namespace cml::sim {
namespace {

std::string Text(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.17g", value);
  return buffer;
}

// The paper's walk: per explored action a value uniform in its range, held a uniform number of
// steps (the draws ExplorePlant has always made, in the same order from the same engine).
class RandomWalk {
 public:
  RandomWalk(const std::vector<ExploredAction>& plan, std::uint64_t seed)
      : plan_(plan), rng_(seed), drawn_(plan.size(), 0.0), steps_left_(plan.size(), 0) {}

  void Restart() { std::fill(steps_left_.begin(), steps_left_.end(), 0); }
  void EndHold(std::size_t k) { steps_left_[k] = 0; }

  // Draws new references where the hold has run out: the middle of the range plus a uniform
  // offset, so a range symmetric about 0 draws exactly half-width x (2u - 1).
  void Draw(Eigen::VectorXd& action) {
    for (std::size_t k = 0; k < plan_.size(); ++k) {
      const ExploredAction& a = plan_[k];
      if (steps_left_[k] == 0) {
        drawn_[k] = 0.5 * (a.min + a.max) + 0.5 * (a.max - a.min) * (2.0 * Uniform(rng_) - 1.0);
        steps_left_[k] = UniformInt(rng_, a.min_hold_steps, a.max_hold_steps);
      }
      --steps_left_[k];
      action[a.action] = drawn_[k];
    }
  }

 private:
  std::vector<ExploredAction> plan_;
  std::mt19937_64 rng_;
  std::vector<double> drawn_;
  std::vector<int> steps_left_;
};

class RandomStrategy final : public ExplorationStrategy {
 public:
  RandomStrategy(const std::vector<ExploredAction>& plan, std::uint64_t seed) : walk_(plan, seed) {}
  std::string_view name() const override { return "random"; }
  void Restart() override { walk_.Restart(); }
  std::string_view Propose(const ExplorationStep& /*step*/, Eigen::VectorXd& action) override {
    walk_.Draw(action);
    return "random";
  }
  void EndHold(std::size_t k) override { walk_.EndHold(k); }

 private:
  RandomWalk walk_;
};

// The candidates' own engine: another stream than the walk's for the same seed.
constexpr std::uint64_t kActiveStream = 0x9e3779b97f4a7c15ULL;

class ActiveStrategy final : public ExplorationStrategy {
 public:
  ActiveStrategy(const std::vector<ExploredAction>& plan, std::uint64_t seed,
                 const ActiveOptions& options)
      : plan_(plan), walk_(plan, seed), rng_(seed ^ kActiveStream), options_(options) {
    // One hold for the whole vector: the plan's shortest hold range.
    hold_min_ = std::numeric_limits<int>::max();
    hold_max_ = std::numeric_limits<int>::max();
    for (const ExploredAction& a : plan) {
      hold_min_ = std::min(hold_min_, a.min_hold_steps);
      hold_max_ = std::min(hold_max_, a.max_hold_steps);
    }
    if (plan.empty()) hold_min_ = hold_max_ = 1;
    hold_max_ = std::max(hold_max_, hold_min_);
    chosen_ = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(plan.size()));
  }
  std::string_view name() const override { return "active"; }
  void Restart() override {
    walk_.Restart();
    steps_left_ = 0;
  }
  void EndHold(std::size_t k) override {
    walk_.EndHold(k);
    steps_left_ = 0;
  }

  std::string_view Propose(const ExplorationStep& step, Eigen::VectorXd& action) override {
    // The random walk until the model's statistics exist.
    if (step.model == nullptr || step.variance == nullptr || !step.variance->ready()) {
      walk_.Draw(action);
      return "random";
    }
    if (steps_left_ == 0) {
      Choose(step, action);
      steps_left_ = UniformInt(rng_, hold_min_, hold_max_);
    }
    --steps_left_;
    for (std::size_t k = 0; k < plan_.size(); ++k) {
      action[plan_[k].action] = chosen_[static_cast<Eigen::Index>(k)];
    }
    return "active";
  }

 private:
  // The candidate of largest h(z) among those the filter passes (any, when none does).
  void Choose(const ExplorationStep& step, const Eigen::VectorXd& action) {
    const Eigen::VectorXd& s = *step.state;
    z_.resize(s.size() + action.size());
    z_.head(s.size()) = s;
    bool best_safe = false;
    double best_score = -std::numeric_limits<double>::infinity();
    for (int c = 0; c < options_.candidates; ++c) {
      draw_ = action;
      for (const ExploredAction& a : plan_) {
        draw_[a.action] =
            0.5 * (a.min + a.max) + 0.5 * (a.max - a.min) * (2.0 * Uniform(rng_) - 1.0);
      }
      candidate_ = draw_;
      const bool safe = step.prepare ? step.prepare(candidate_) : true;
      z_.tail(action.size()) = candidate_;
      const double score = step.variance->Leverage(z_);
      if ((safe && !best_safe) || (safe == best_safe && score > best_score)) {
        best_safe = safe;
        best_score = score;
        for (std::size_t k = 0; k < plan_.size(); ++k) {
          chosen_[static_cast<Eigen::Index>(k)] = draw_[plan_[k].action];
        }
      }
    }
  }

  std::vector<ExploredAction> plan_;
  RandomWalk walk_;
  std::mt19937_64 rng_;
  ActiveOptions options_;
  int hold_min_ = 1, hold_max_ = 1;
  int steps_left_ = 0;
  Eigen::VectorXd chosen_, draw_, candidate_, z_;
};

class DevelopmentalStrategy final : public ExplorationStrategy {
 public:
  DevelopmentalStrategy(const std::vector<ExploredAction>& plan, const Eigen::VectorXd& hold_values,
                        double period_s, std::uint64_t seed, const DevelopmentalOptions& options)
      : plan_(plan),
        hold_values_(hold_values),
        walk_(plan, seed),
        groups_(DevelopmentalGroups(plan.size(), options.stages)),
        options_(options) {
    window_ = std::max(1L, std::lround(options.window_s / period_s));
    min_stage_ = std::lround(options.min_stage_s / period_s);
    max_stage_ = std::lround(options.max_stage_s / period_s);
    enabled_.assign(plan.size(), false);
    if (!groups_.empty()) {
      for (std::size_t k : groups_[0]) enabled_[k] = true;
    }
    starts_.push_back(0);
  }
  std::string_view name() const override { return "developmental"; }
  void Restart() override { walk_.Restart(); }
  void EndHold(std::size_t k) override { walk_.EndHold(k); }
  std::vector<std::size_t> stage_starts() const override { return starts_; }

  // The walk's draws for the introduced actions; the others at their hold values.
  std::string_view Propose(const ExplorationStep& /*step*/, Eigen::VectorXd& action) override {
    walk_.Draw(action);
    for (std::size_t k = 0; k < plan_.size(); ++k) {
      if (!enabled_[k]) action[plan_[k].action] = hold_values_[plan_[k].action];
    }
    return "developmental";
  }

  void Observe(const Eigen::VectorXd& squared_error, std::size_t row) override {
    if (sum_.size() != squared_error.size()) {
      sum_ = Eigen::VectorXd::Zero(squared_error.size());
      previous_ = sum_;
    }
    sum_ += squared_error;
    if (++in_window_ < window_) return;
    // A window is complete: has the typical output's error stopped falling?
    const Eigen::VectorXd mean = sum_ / static_cast<double>(window_);
    const long elapsed = static_cast<long>(row + 1) - static_cast<long>(starts_.back());
    bool plateau = false;
    if (has_previous_) {
      std::vector<double> ratios;
      for (Eigen::Index i = 0; i < mean.size(); ++i) {
        if (previous_[i] > 0.0) ratios.push_back(mean[i] / previous_[i]);
      }
      if (ratios.empty()) {
        plateau = true;
      } else {
        std::nth_element(ratios.begin(), ratios.begin() + static_cast<long>(ratios.size() / 2),
                         ratios.end());
        plateau = ratios[ratios.size() / 2] > 1.0 - options_.tolerance;
      }
    }
    const bool more = stage_ + 1 < groups_.size();
    if (more && elapsed >= min_stage_ && (plateau || elapsed >= max_stage_)) {
      // The next group joins; the windows restart (the new actions change the error).
      ++stage_;
      for (std::size_t k : groups_[stage_]) enabled_[k] = true;
      starts_.push_back(row + 1);
      has_previous_ = false;
    } else {
      previous_ = mean;
      has_previous_ = true;
    }
    sum_.setZero();
    in_window_ = 0;
  }

 private:
  std::vector<ExploredAction> plan_;
  Eigen::VectorXd hold_values_;
  RandomWalk walk_;
  std::vector<std::vector<std::size_t>> groups_;
  DevelopmentalOptions options_;
  long window_ = 1, min_stage_ = 0, max_stage_ = 0;
  std::vector<bool> enabled_;
  std::size_t stage_ = 0;
  std::vector<std::size_t> starts_;
  Eigen::VectorXd sum_, previous_;
  long in_window_ = 0;
  bool has_previous_ = false;
};

}  // namespace

std::vector<std::string> ExplorationStrategyNames() {
  return {"random", "active", "developmental"};
}

void ActiveOptions::Validate() const {
  if (candidates < 1 || candidates > 4096) {
    throw Error("active.candidates: expected 1 to 4096, got " + std::to_string(candidates));
  }
}

void DevelopmentalOptions::Validate() const {
  if (stages < 1) throw Error("developmental.stages: expected >= 1, got " + std::to_string(stages));
  if (!(std::isfinite(window_s) && window_s > 0.0)) {
    throw Error("developmental.window_s: expected a positive duration in s, got " + Text(window_s));
  }
  if (!(tolerance >= 0.0 && tolerance < 1.0)) {
    throw Error("developmental.tolerance: expected a number in [0, 1), got " + Text(tolerance));
  }
  if (!(std::isfinite(min_stage_s) && min_stage_s >= 0.0 && std::isfinite(max_stage_s) &&
        max_stage_s >= min_stage_s)) {
    throw Error("developmental.min_stage_s, max_stage_s: expected 0 <= min <= max, got " +
                Text(min_stage_s) + ", " + Text(max_stage_s));
  }
}

std::vector<std::vector<std::size_t>> DevelopmentalGroups(std::size_t explored, int stages) {
  std::vector<std::vector<std::size_t>> groups;
  if (explored == 0 || stages < 1) return groups;
  const std::size_t size =
      (explored + static_cast<std::size_t>(stages) - 1) / static_cast<std::size_t>(stages);
  for (std::size_t k = 0; k < explored; ++k) {
    if (k % size == 0) groups.emplace_back();
    groups.back().push_back(k);
  }
  return groups;
}

std::unique_ptr<ExplorationStrategy> MakeExplorationStrategy(
    std::string_view name, const std::vector<ExploredAction>& plan,
    const Eigen::VectorXd& hold_values, double period_s, std::uint64_t seed,
    const StrategyOptions& options) {
  if (name == "random") return std::make_unique<RandomStrategy>(plan, seed);
  if (name == "active") {
    options.active.Validate();
    return std::make_unique<ActiveStrategy>(plan, seed, options.active);
  }
  if (name == "developmental") {
    options.developmental.Validate();
    return std::make_unique<DevelopmentalStrategy>(plan, hold_values, period_s, seed,
                                                   options.developmental);
  }
  throw Error("strategy: expected one of " + JoinNames(ExplorationStrategyNames()) + ", got " +
              Quoted(name));
}

}  // namespace cml::sim
