// The exploration strategies and ExplorePlant's strategy, filter and log columns
// (exploration_strategy.h, plant_exploration.h): active picks the candidate of largest
// predictive variance among the safe ones; developmental's groups and schedule; random through
// the interface is the walk of before, bit for bit; the filter on a frictionless sled whose
// random pushes otherwise fall; the refusals of bad input before any work.
#include "cml/sim/exploration_strategy.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "cml/feature_model.h"
#include "cml/sim/plant_exploration.h"
#include "plant_test_util.h"
#include "test_util.h"

namespace cml::sim {
namespace {

using fixtures::PlantFolder;
using fixtures::Replace;
using testing::ErrorOf;

// Two explored actions of a plant with two states and two actions.
std::vector<ExploredAction> TwoActions() {
  ExploredAction a;
  a.action = 0;
  a.min = -1.0;
  a.max = 1.0;
  ExploredAction b = a;
  b.action = 1;
  b.min = -2.0;
  b.max = 2.0;
  return {a, b};
}

// Any model of the right shape (the strategies only ask whether one exists).
FeatureModel AnyModel() {
  FeatureModelData data;
  data.state = {"p", "q"};
  data.action = {"u", "w"};
  data.degree = 1;
  for (const char* target : {"p", "q"}) {
    OutputModel o;
    o.target = target;
    o.coefficients = Eigen::VectorXd::Zero(4);
    data.outputs.push_back(o);
  }
  return FeatureModel(data);
}

// The variance of statistics whose actions were all near 0 (the states anywhere).
PredictiveVariance NarrowVariance() {
  const Basis basis({"p", "q", "u", "w"}, 1);
  std::mt19937_64 rng(2);
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::MatrixXd psi(100, 4), y = Eigen::MatrixXd::Zero(100, 1);
  for (int r = 0; r < 100; ++r) {
    psi.row(r) << normal(rng), normal(rng), 0.05 * normal(rng), 0.2 * normal(rng);
  }
  SufficientStatistics stats(4, 1);
  stats.AddRows(psi, y);
  PredictiveVariance variance(basis);
  variance.Update(stats);
  return variance;
}

TEST(ActiveStrategy, PicksTheCandidateOfLargestPredictiveVariance) {
  const FeatureModel model = AnyModel();
  const PredictiveVariance variance = NarrowVariance();
  const Eigen::VectorXd hold = Eigen::VectorXd::Zero(2);
  ActiveOptions active;
  active.candidates = 12;
  const auto strategy =
      MakeExplorationStrategy("active", TwoActions(), hold, 0.04, 7, {active, {}});
  const Eigen::VectorXd s = Eigen::Vector2d(0.3, -0.2);
  // Every candidate the strategy scores, seen through prepare.
  std::vector<Eigen::VectorXd> seen;
  ExplorationStep step;
  step.state = &s;
  step.model = &model;
  step.variance = &variance;
  step.prepare = [&](Eigen::VectorXd& a) {
    seen.push_back(a);
    return true;
  };
  Eigen::VectorXd action = hold;
  EXPECT_EQ(strategy->Propose(step, action), "active");
  ASSERT_EQ(seen.size(), 12u);
  auto leverage = [&](const Eigen::VectorXd& a) {
    Eigen::VectorXd z(4);
    z << s, a;
    return variance.Leverage(z);
  };
  const auto best = std::max_element(seen.begin(), seen.end(), [&](const auto& x, const auto& y) {
    return leverage(x) < leverage(y);
  });
  EXPECT_EQ(action, *best);
  for (const Eigen::VectorXd& a : seen) {
    EXPECT_LE(std::abs(a[0]), 1.0);
    EXPECT_LE(std::abs(a[1]), 2.0);
  }
  // Held for its hold: the next step repeats it without scoring.
  const Eigen::VectorXd first = action;
  seen.clear();
  strategy->Propose(step, action);
  EXPECT_TRUE(seen.empty());
  EXPECT_EQ(action, first);
}

TEST(ActiveStrategy, PrefersCandidatesTheFilterPassesAndWalksBeforeAModel) {
  const FeatureModel model = AnyModel();
  const PredictiveVariance variance = NarrowVariance();
  const Eigen::VectorXd hold = Eigen::VectorXd::Zero(2);
  const auto strategy = MakeExplorationStrategy("active", TwoActions(), hold, 0.04, 9);
  const Eigen::VectorXd s = Eigen::Vector2d::Zero();
  // The filter passes only candidates with |u| < 0.3: the most uncertain of those wins.
  std::vector<Eigen::VectorXd> passed;
  ExplorationStep step;
  step.state = &s;
  step.prepare = [&](Eigen::VectorXd& a) {
    if (std::abs(a[0]) >= 0.3) return false;
    passed.push_back(a);
    return true;
  };
  // No model yet: the random walk, and the candidates are not scored.
  Eigen::VectorXd action = hold;
  EXPECT_EQ(strategy->Propose(step, action), "random");
  EXPECT_TRUE(passed.empty());
  step.model = &model;
  step.variance = &variance;
  strategy->EndHold(0);
  EXPECT_EQ(strategy->Propose(step, action), "active");
  ASSERT_FALSE(passed.empty());
  EXPECT_LT(std::abs(action[0]), 0.3);
  for (const Eigen::VectorXd& a : passed) {
    Eigen::VectorXd za(4), zb(4);
    za << s, a;
    zb << s, action;
    EXPECT_LE(variance.Leverage(za), variance.Leverage(zb));
  }
}

TEST(DevelopmentalStrategy, GroupsThePlanInOrder) {
  using Groups = std::vector<std::vector<std::size_t>>;
  EXPECT_EQ(DevelopmentalGroups(9, 3), (Groups{{0, 1, 2}, {3, 4, 5}, {6, 7, 8}}));
  EXPECT_EQ(DevelopmentalGroups(2, 3), (Groups{{0}, {1}}));
  EXPECT_EQ(DevelopmentalGroups(7, 3), (Groups{{0, 1, 2}, {3, 4, 5}, {6}}));
  EXPECT_EQ(DevelopmentalGroups(4, 1), (Groups{{0, 1, 2, 3}}));
  EXPECT_TRUE(DevelopmentalGroups(0, 3).empty());
}

// The schedule on errors fed by hand: 1 s windows of 10 samples (period 0.1 s).
TEST(DevelopmentalStrategy, AddsTheNextGroupWhenTheErrorStopsFalling) {
  DevelopmentalOptions d;
  d.stages = 2;
  d.window_s = 1.0;
  d.tolerance = 0.05;
  d.min_stage_s = 2.0;
  d.max_stage_s = 6.0;
  const Eigen::VectorXd hold = Eigen::Vector2d(0.5, -0.25);
  const auto strategy =
      MakeExplorationStrategy("developmental", TwoActions(), hold, 0.1, 3, {{}, d});
  ExplorationStep step;
  Eigen::VectorXd action = hold;
  // Stage 0: the first action moves, the second stays at its hold value.
  bool moved = false;
  for (int i = 0; i < 20; ++i) {
    EXPECT_EQ(strategy->Propose(step, action), "developmental");
    EXPECT_EQ(action[1], -0.25);
    moved = moved || action[0] != 0.5;
  }
  EXPECT_TRUE(moved);
  // Errors halving every window: still falling, no new stage.
  std::size_t row = 0;
  double error = 1.0;
  for (int window = 0; window < 4; ++window, error *= 0.5) {
    for (int i = 0; i < 10; ++i) strategy->Observe(Eigen::Vector2d(error, 2.0 * error), row++);
  }
  EXPECT_EQ(strategy->stage_starts(), std::vector<std::size_t>{0});
  // Flat: the first flat window still fell (from the last halving), the second did not, and
  // the second group joins after it.
  for (int window = 0; window < 2; ++window) {
    for (int i = 0; i < 10; ++i) strategy->Observe(Eigen::Vector2d(error, 2.0 * error), row++);
  }
  EXPECT_EQ(strategy->stage_starts(), (std::vector<std::size_t>{0, 60}));
  moved = false;
  for (int i = 0; i < 40; ++i) {
    strategy->Propose(step, action);
    moved = moved || action[1] != -0.25;
  }
  EXPECT_TRUE(moved);

  // Falling for ever: max_stage_s (6 s, 60 samples) ends the stage.
  const auto forced = MakeExplorationStrategy("developmental", TwoActions(), hold, 0.1, 3, {{}, d});
  error = 1.0;
  for (std::size_t r = 0; r < 100; ++r) {
    if (r % 10 == 0) error *= 0.5;
    forced->Observe(Eigen::Vector2d(error, error), r);
  }
  EXPECT_EQ(forced->stage_starts(), (std::vector<std::size_t>{0, 60}));
  // Flat from the start: not before min_stage_s (2 s).
  const auto early = MakeExplorationStrategy("developmental", TwoActions(), hold, 0.1, 3, {{}, d});
  for (std::size_t r = 0; r < 30; ++r) early->Observe(Eigen::Vector2d(1.0, 1.0), r);
  EXPECT_EQ(early->stage_starts(), (std::vector<std::size_t>{0, 20}));
}

TEST(ExplorationStrategy, RefusesUnknownNamesAndBadOptions) {
  const Eigen::VectorXd hold = Eigen::VectorXd::Zero(2);
  EXPECT_EQ(ErrorOf([&] { MakeExplorationStrategy("greedy", TwoActions(), hold, 0.04, 1); }),
            "strategy: expected one of random, active, developmental, got 'greedy'");
  PlantExplorationOptions options;
  options.strategy = "Random";
  EXPECT_EQ(ErrorOf([&] { options.Validate(); }),
            "PlantExplorationOptions.strategy: expected one of random, active, developmental, got "
            "'Random'");
  options.strategy = "active";
  options.filter.k_sd = -2.0;
  EXPECT_NE(ErrorOf([&] { options.Validate(); }).find("safety_filter.k_sd: expected"),
            std::string::npos);
  options.filter.k_sd = 2.0;
  options.strategy_options.active.candidates = 0;
  EXPECT_NE(ErrorOf([&] { options.Validate(); }).find("active.candidates"), std::string::npos);
  options.strategy_options.active.candidates = 16;
  options.fallback_scale = 0.0;
  EXPECT_NE(ErrorOf([&] { options.Validate(); }).find("fallback_scale"), std::string::npos);
  options.fallback_scale = 0.25;
  options.strategy_options.developmental.tolerance = 1.0;
  EXPECT_NE(ErrorOf([&] { options.Validate(); }).find("developmental.tolerance"),
            std::string::npos);
}

Plant LoadPlant(const PlantFolder& folder, const std::string& name, const char* xml,
                const std::string& json) {
  folder.Write(name + ".xml", xml);
  return Plant(folder.Write(name + ".json", json));
}

// The sled on ice with a safe bound of 0.3 m on its position (random pushes soon break it).
Plant IceSled(const PlantFolder& folder) {
  return LoadPlant(
      folder, "sled", fixtures::kSledXml,
      Replace(fixtures::kSledJson,
              R"({"name": "x", "type": "joint_position", "joint": "root", "component": "x"})",
              R"({"name": "x", "type": "joint_position", "joint": "root", "component": "x",
                            "safe": [-0.3, 0.3]})"));
}

PlantExplorationOptions Seconds(double seconds, std::uint64_t seed) {
  PlantExplorationOptions options;
  options.seconds = seconds;
  options.seed = seed;
  return options;
}

// Random through the interface, filter off, is the walk of before: the paper plant's committed
// log (UbotReference.GuardsExplorationIsTheCommittedOne) checks it to the last digit; here the
// default and the explicit choice agree, and the log says who chose and that no filter ran.
TEST(PlantExplorationStrategy, RandomIsTheDefaultAndLogsItsChoices) {
  PlantFolder folder;
  const Plant plant = IceSled(folder);
  PlantRun run(plant);
  run.SetKnob("floor_friction", 0.0);
  const ExplorationLog by_default = ExplorePlant(run, Seconds(10.0, 5));
  PlantExplorationOptions random = Seconds(10.0, 5);
  random.strategy = "random";
  const ExplorationLog chosen = ExplorePlant(run, random);
  EXPECT_EQ(by_default.values, chosen.values);
  EXPECT_EQ(by_default.falls, chosen.falls);
  ASSERT_EQ(by_default.row_chooser.size(), by_default.rows());
  const std::string csv = FormatCsv(by_default);
  EXPECT_EQ(csv.substr(0, csv.find('\n')), "t,episode,x,vx,force,strategy,filter");
  EXPECT_NE(csv.find(",random,off\n"), std::string::npos);
  EXPECT_EQ(by_default.model_refits, 0);
}

TEST(PlantExplorationStrategy, TheFilterKeepsTheSledOnItsTrack) {
  PlantFolder folder;
  const Plant plant = IceSled(folder);
  PlantRun run(plant);
  run.SetKnob("floor_friction", 0.0);
  const ExplorationLog unfiltered = ExplorePlant(run, Seconds(30.0, 5));
  ASSERT_GE(unfiltered.falls, 2);
  for (const char* strategy : {"random", "active", "developmental"}) {
    PlantExplorationOptions options = Seconds(30.0, 5);
    options.strategy = strategy;
    options.safety_filter = true;
    options.filter.horizon = 10;
    const ExplorationLog log = ExplorePlant(run, options);
    EXPECT_EQ(log.falls, 0) << strategy;
    EXPECT_GT(log.filter_changes, 0) << strategy;
    EXPECT_GT(log.fallback_steps, 0) << strategy;
    EXPECT_GT(log.model_refits, 0) << strategy;
    // Every row says what the filter did; the fallback rows come first.
    std::size_t fallback = 0;
    while (fallback < log.rows() && log.row_filter[fallback] == 7) ++fallback;
    EXPECT_EQ(fallback, static_cast<std::size_t>(log.fallback_steps)) << strategy;
    for (std::size_t r = fallback; r < log.rows(); ++r) {
      EXPECT_GE(log.row_filter[r], 1) << strategy;
      EXPECT_LE(log.row_filter[r], 6) << strategy;
    }
  }
}

TEST(PlantExplorationStrategy, RefusesABoundOnAnUnknownState) {
  PlantFolder folder;
  const Plant plant = IceSled(folder);
  PlantRun run(plant);
  PlantExplorationOptions options = Seconds(1.0, 1);
  options.safety_filter = true;
  options.bounds = {{"y", -1.0, 1.0}};
  EXPECT_NE(ErrorOf([&] { ExplorePlant(run, options); }).find("bound on 'y': "), std::string::npos);
  options.bounds = {{"x", 1.0, -1.0}};
  EXPECT_NE(ErrorOf([&] { ExplorePlant(run, options); }).find("expected min <= max"),
            std::string::npos);
}

}  // namespace
}  // namespace cml::sim
