// The paths' stopping rule (PathStop, criterion.h) does not change the chosen knot: on the
// scikit-learn parity data, on small wide designs (k >= N) and on fits of planted models
// with and without a large library; outputs fitted on several threads give the same model
// as on one. docs/learning.md, section 5, "Where the path stops".
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>
#include <string>
#include <vector>

#include "cml/criterion.h"
#include "cml/fit.h"
#include "cml/lars.h"
#include "reference_data.h"
#include "test_util.h"

namespace cml {
namespace {

using testing::ToVector;

struct Problem {
  std::string name;
  Eigen::MatrixXd gram;
  Eigen::VectorXd xty;
  double yty = 0.0;
  long n = 0;
};

Problem FromReference(const std::string& name) {
  const nlohmann::json data = testing::ReadReference("sklearn/" + name + ".json");
  const int k = data["n_features"].get<int>();
  Problem p{name, Eigen::MatrixXd(k, k), ToVector(data["xty"]), data["yty"].get<double>(),
            data["n_samples"].get<long>()};
  for (int i = 0; i < k; ++i) p.gram.row(i) = ToVector(data["gram"][i]).transpose();
  return p;
}

// Centred, standardized columns of a correlated Gaussian design; y = X beta + noise with
// `support` nonzero coefficients.
Problem RandomProblem(int n, int k, int support, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd x = Eigen::MatrixXd::NullaryExpr(n, k, [&] { return normal(rng); });
  x += 0.5 * x.col(0) * Eigen::RowVectorXd::Ones(k);
  Eigen::VectorXd y = 0.3 * Eigen::VectorXd::NullaryExpr(n, [&] { return normal(rng); });
  for (int j = 0; j < support; ++j) y += (1.0 + j) * x.col((7 * j) % k);
  x.rowwise() -= x.colwise().mean();
  y.array() -= y.mean();
  for (int j = 0; j < k; ++j) x.col(j) /= std::sqrt(x.col(j).squaredNorm() / n);
  return {
      "random " + std::to_string(n) + " x " + std::to_string(k) + " seed " + std::to_string(seed),
      x.transpose() * x, x.transpose() * y, y.squaredNorm(), n};
}

// For every criterion that applies: the knot chosen on the whole path is the one chosen
// on the path ended by each rule, and no knot scores below the lower bound of its df.
void ExpectRulesKeepTheChoice(const Problem& p) {
  const LarsPath path = LassoPath(p.gram, p.xty, p.yty, p.n);
  const Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd> cod(p.gram);
  const Eigen::VectorXd beta = cod.solve(p.xty);
  const double ols_rss = std::max(p.yty - beta.dot(p.xty), 0.0);
  const int rank = static_cast<int>(cod.rank());
  for (const Criterion criterion : {Criterion::kBic, Criterion::kBicFixedVariance, Criterion::kAic,
                                    Criterion::kAicFixedVariance}) {
    const bool fixed =
        criterion == Criterion::kBicFixedVariance || criterion == Criterion::kAicFixedVariance;
    if (fixed && p.n - rank - 1 <= 0) continue;
    const std::string what = p.name + ", " + ToString(criterion);
    const KnotCriterion score(criterion, static_cast<double>(p.n), p.yty, ols_rss, rank);
    KnotChooser whole(score);
    for (const LarsKnot& knot : path.knots) {
      whole.Consider(knot);
      EXPECT_LE(score.LowerBound(knot.df), score(knot)) << what;
    }
    for (const PathStop rule : {PathStop::kCapped, PathStop::kBound}) {
      KnotChooser ended(score);
      size_t knots = 0;
      for (const LarsKnot& knot : path.knots) {
        ended.Consider(knot);
        ++knots;
        if (ended.Ends(knot, rule)) break;
      }
      EXPECT_EQ(ended.knot(), whole.knot())
          << what << ", rule " << static_cast<int>(rule) << ", ended at knot " << knots - 1
          << " of " << path.knots.size();
      EXPECT_EQ(ended.value(), whole.value()) << what;
    }
  }
}

TEST(PathStop, KeepsTheChoiceOnTheSklearnParityData) {
  for (const char* name : {"ill_conditioned", "planted_poly", "random", "random_centred",
                           "small_scale", "tied_blocks", "tied_duplicate", "wide"}) {
    ExpectRulesKeepTheChoice(FromReference(name));
  }
}

TEST(PathStop, KeepsTheChoiceOnWideAndSmallDesigns) {
  for (unsigned seed = 1; seed <= 5; ++seed) {
    for (const auto& [n, k] :
         {std::pair{10, 30}, std::pair{15, 75}, std::pair{30, 30}, std::pair{40, 120},
          std::pair{200, 150}, std::pair{400, 300}, std::pair{1000, 60}, std::pair{2000, 150}}) {
      for (const int support : {2, 8}) ExpectRulesKeepTheChoice(RandomProblem(n, k, support, seed));
    }
  }
}

// z of `inputs` correlated inputs; 4 targets, each sparse in the degree-2 library.
struct Log {
  std::vector<std::string> state, action, targets;
  Eigen::MatrixXd Z, Y;
};

Log MakeLog(int inputs, int rows, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal;
  Log log;
  for (int i = 0; i + 2 < inputs; ++i) log.state.push_back("s" + std::to_string(i));
  log.action = {"a0", "a1"};
  log.targets = {"s0", "s1", "s2", "s3"};
  log.Z = Eigen::MatrixXd::NullaryExpr(rows, inputs, [&] { return normal(rng); });
  log.Z.col(1) += 0.6 * log.Z.col(0);
  log.Y.resize(rows, 4);
  for (int i = 0; i < 4; ++i) {
    log.Y.col(i) =
        0.9 * log.Z.col(i) + 0.3 * log.Z.col(inputs - 1 - i % 2) +
        0.2 * log.Z.col(i + 1).cwiseProduct(log.Z.col(inputs - 1)) +
        (0.02 + 0.1 * i) * Eigen::VectorXd::NullaryExpr(rows, [&] { return normal(rng); });
  }
  return log;
}

FeatureModel FitLog(const Log& log, PathStop rule, int threads, FitSummary* summary = nullptr) {
  FitOptions options;
  options.path_stop = rule;
  options.threads = threads;
  ModelBuilder builder(log.state, log.action, log.targets, options);
  builder.AddRows(log.Z, log.Y);
  return builder.Fit(summary);
}

// 12 inputs (90 features: Eigen's rank update) and 30 (495: the large path's).
TEST(PathStop, FitsChooseTheSameModelsAsWholePathsOnAnyNumberOfThreads) {
  for (const auto& [inputs, rows] : {std::pair{12, 3000}, std::pair{30, 1500}}) {
    const Log log = MakeLog(inputs, rows, 3);
    FitSummary whole_summary, capped_summary;
    const FeatureModel whole = FitLog(log, PathStop::kFull, 1, &whole_summary);
    const FeatureModel capped = FitLog(log, PathStop::kCapped, 1, &capped_summary);
    const FeatureModel bound = FitLog(log, PathStop::kBound, 1);
    const FeatureModel threaded = FitLog(log, PathStop::kCapped, 3);
    // The same knots, computed by the same operations: equal to the bit.
    EXPECT_EQ(capped.W(), whole.W()) << inputs << " inputs";
    EXPECT_EQ(bound.W(), whole.W()) << inputs << " inputs";
    EXPECT_EQ(threaded.W(), capped.W()) << inputs << " inputs";
    EXPECT_EQ(threaded.b(), capped.b()) << inputs << " inputs";
    EXPECT_EQ(threaded.data().noise_covariance, capped.data().noise_covariance)
        << inputs << " inputs";
    int whole_knots = 0, capped_knots = 0;
    for (size_t i = 0; i < whole_summary.outputs.size(); ++i) {
      EXPECT_EQ(capped_summary.outputs[i].criterion_value,
                whole_summary.outputs[i].criterion_value);
      whole_knots += whole_summary.outputs[i].knots;
      capped_knots += capped_summary.outputs[i].knots;
    }
    EXPECT_LT(capped_knots, whole_knots) << inputs << " inputs";
  }
}

}  // namespace
}  // namespace cml
