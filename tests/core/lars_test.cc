// Tests of the LARS-lasso path: lasso optimality (KKT) at every knot, the least-squares
// end point, scale invariance, ties, simultaneous drops, set-aside features, stopping rules.
#include "cml/lars.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <random>
#include <set>
#include <vector>

#include "cml/error.h"
#include "test_util.h"

namespace cml {
namespace {

// Correlations are computed as X^T y - G b; their rounding error is a few k eps times
// C_0 times the conditioning of the active Gram (here below 1e4), so 1e-9 C_0 separates
// rounding from a violated optimality condition by orders of magnitude.
constexpr double kKktTolerance = 1e-9;
// Coefficients of two runs of the same arithmetic up to a scale factor agree to rounding.
constexpr double kRoundingTolerance = 1e-10;

// Sufficient statistics of one regression problem (centred X and y).
struct Problem {
  Eigen::MatrixXd gram;
  Eigen::VectorXd xty;
  double yty = 0.0;
  long num_samples = 0;
};

Problem FromData(Eigen::MatrixXd x, Eigen::VectorXd y, bool standardize = true) {
  x.rowwise() -= x.colwise().mean();
  y.array() -= y.mean();
  if (standardize) {
    for (int j = 0; j < x.cols(); ++j) {
      const double sd = std::sqrt(x.col(j).squaredNorm() / static_cast<double>(x.rows()));
      if (sd > 0.0) x.col(j) /= sd;
    }
  }
  return {x.transpose() * x, x.transpose() * y, y.squaredNorm(), static_cast<long>(x.rows())};
}

// Correlated Gaussian design (pairwise correlation about `mix`), dense random model.
Problem RandomProblem(int n, int k, unsigned seed, double mix = 0.3, double noise = 0.5) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd z(n, k), mixing(k, k);
  for (double& v : z.reshaped()) v = normal(rng);
  for (double& v : mixing.reshaped()) v = mix * normal(rng);
  mixing.diagonal().array() += 1.0;
  const Eigen::MatrixXd x = z * mixing;
  Eigen::VectorXd beta(k), y(n);
  for (double& v : beta) v = 2.0 * normal(rng);
  for (double& v : y) v = noise * normal(rng);
  y += x * beta;
  return FromData(x, y);
}

// Lasso optimality at one solution: with c = X^T y - G b and C = N alpha,
// |c_j| = C on the active set, |c_j| <= C elsewhere, sign(b_j) = sign(c_j) for b_j != 0.
::testing::AssertionResult SatisfiesKkt(const Problem& p, const Eigen::VectorXd& b, double alpha,
                                        const std::vector<int>& active) {
  const Eigen::VectorXd c = p.xty - p.gram * b;
  const double big_c = alpha * static_cast<double>(p.num_samples);
  const double tol = kKktTolerance * p.xty.cwiseAbs().maxCoeff();
  const std::set<int> active_set(active.begin(), active.end());
  for (int j = 0; j < b.size(); ++j) {
    const bool is_active = active_set.contains(j);
    if (is_active && std::abs(std::abs(c(j)) - big_c) > tol) {
      return ::testing::AssertionFailure()
             << "active feature " << j << ": |c_j| = " << std::abs(c(j)) << " != C = " << big_c;
    }
    if (std::abs(c(j)) > big_c + tol) {
      return ::testing::AssertionFailure()
             << "feature " << j << ": |c_j| = " << std::abs(c(j)) << " > C = " << big_c;
    }
    // The sign condition binds only where c_j is distinguishable from zero.
    if (b(j) != 0.0 && (!is_active || (b(j) * c(j) < 0.0 && std::abs(c(j)) > tol))) {
      return ::testing::AssertionFailure()
             << "feature " << j << ": b_j = " << b(j) << " with c_j = " << c(j)
             << (is_active ? "" : " (not active)");
    }
  }
  return ::testing::AssertionSuccess();
}

void ExpectKktOnEveryKnot(const Problem& p, const LarsPath& path) {
  for (size_t t = 0; t < path.knots.size(); ++t) {
    const LarsKnot& knot = path.knots[t];
    EXPECT_TRUE(SatisfiesKkt(p, knot.coefficients, knot.alpha, knot.active)) << "knot " << t;
  }
}

LarsPath PathOf(const Problem& p, const LarsOptions& options = {}) {
  return LassoPath(p.gram, p.xty, p.yty, p.num_samples, options);
}

TEST(LassoPathTest, KktHoldsAtEveryKnotOfRandomProblems) {
  struct Case {
    int n, k;
    unsigned seed;
    double mix;
  };
  for (const Case& c : {Case{100, 8, 1, 0.3}, Case{200, 20, 2, 0.6}, Case{60, 12, 3, 1.0},
                        Case{500, 40, 4, 0.2}, Case{30, 50, 5, 0.3}}) {
    SCOPED_TRACE(::testing::Message() << "n = " << c.n << ", k = " << c.k);
    const Problem p = RandomProblem(c.n, c.k, c.seed, c.mix);
    const LarsPath path = PathOf(p);
    ASSERT_GE(path.knots.size(), 2u);
    ExpectKktOnEveryKnot(p, path);
  }
}

TEST(LassoPathTest, PerturbedSolutionFailsKkt) {
  const Problem p = RandomProblem(100, 10, 7);
  const LarsPath path = PathOf(p);
  const LarsKnot& knot = path.knots[path.knots.size() / 2];
  ASSERT_TRUE(SatisfiesKkt(p, knot.coefficients, knot.alpha, knot.active));
  ASSERT_FALSE(knot.active.empty());
  const int j = knot.active.front();
  // Moving one active coefficient by 1e-3 of its size breaks the equal correlations.
  Eigen::VectorXd moved = knot.coefficients;
  moved(j) *= 1.0 + 1e-3;
  EXPECT_FALSE(SatisfiesKkt(p, moved, knot.alpha, knot.active));
  // So does claiming a smaller penalty for the same coefficients.
  EXPECT_FALSE(SatisfiesKkt(p, knot.coefficients, 0.99 * knot.alpha, knot.active));
  // And giving an inactive feature a coefficient.
  Eigen::VectorXd extra = knot.coefficients;
  for (int i = 0; i < p.xty.size(); ++i) {
    if (std::find(knot.active.begin(), knot.active.end(), i) == knot.active.end()) {
      extra(i) = 1e-3;
      break;
    }
  }
  EXPECT_FALSE(SatisfiesKkt(p, extra, knot.alpha, knot.active));
}

TEST(LassoPathTest, FirstKnotIsEmptyModelAndLastIsLeastSquares) {
  const Problem p = RandomProblem(120, 15, 11, 0.5);
  const LarsPath path = PathOf(p);
  const LarsKnot& first = path.knots.front();
  EXPECT_EQ(first.df, 0);
  EXPECT_DOUBLE_EQ(first.alpha, p.xty.cwiseAbs().maxCoeff() / 120.0);
  EXPECT_DOUBLE_EQ(first.rss, p.yty);
  EXPECT_EQ(path.termination, LarsTermination::kAllEntered);
  const LarsKnot& last = path.knots.back();
  const Eigen::VectorXd least_squares = p.gram.ldlt().solve(p.xty);
  const double tol = kRoundingTolerance * least_squares.cwiseAbs().maxCoeff();
  EXPECT_TRUE(testing::MatrixNear(last.coefficients, least_squares, tol));
  EXPECT_LT(last.alpha, 1e-12 * first.alpha);
  EXPECT_EQ(last.df, 15);
  const double ols_rss = p.yty - least_squares.dot(p.xty);
  EXPECT_NEAR(last.rss, ols_rss, 1e-9 * p.yty);
  // Alphas never increase along the path; RSS never increases either.
  for (size_t t = 1; t < path.knots.size(); ++t) {
    EXPECT_LE(path.knots[t].alpha, path.knots[t - 1].alpha) << "knot " << t;
    EXPECT_LE(path.knots[t].rss, path.knots[t - 1].rss * (1.0 + 1e-12)) << "knot " << t;
  }
}

TEST(LassoPathTest, EventsReplayToTheActiveSets) {
  const Problem p = RandomProblem(80, 25, 13, 1.0);
  const LarsPath path = PathOf(p);
  std::vector<int> active;
  size_t e = 0;
  for (size_t t = 0; t < path.knots.size(); ++t) {
    for (; e < path.events.size() && path.events[e].knot == static_cast<int>(t); ++e) {
      const LarsEvent& event = path.events[e];
      if (event.kind == LarsEvent::Kind::kAdd) {
        active.push_back(event.feature);
      } else {
        active.erase(std::find(active.begin(), active.end(), event.feature));
      }
    }
    EXPECT_EQ(active, path.knots[t].active) << "knot " << t;
    EXPECT_EQ(path.knots[t].df, (path.knots[t].coefficients.array() != 0.0).count());
  }
  EXPECT_EQ(e, path.events.size());
  EXPECT_EQ(path.steps + 1, static_cast<int>(path.knots.size()));
}

TEST(LassoPathTest, VisitedPathHandsOverTheStoredKnotsInOrder) {
  // With drops (mix 1.0), a step limit, and more features than samples.
  LarsOptions limited;
  limited.max_steps = 12;
  for (const auto& [p, options] : {std::pair{RandomProblem(80, 25, 13, 1.0), LarsOptions{}},
                                   std::pair{RandomProblem(80, 25, 13, 1.0), limited},
                                   std::pair{RandomProblem(20, 30, 7), LarsOptions{}}}) {
    const LarsPath stored = PathOf(p, options);
    std::vector<LarsKnot> visited;
    const LarsPath streamed =
        LassoPath(p.gram, p.xty, p.yty, p.num_samples, options, [&](const LarsKnot& knot) {
          visited.push_back(knot);
          return true;
        });
    EXPECT_TRUE(streamed.knots.empty());
    ASSERT_EQ(visited.size(), stored.knots.size());
    for (size_t t = 0; t < visited.size(); ++t) {
      EXPECT_EQ(visited[t].alpha, stored.knots[t].alpha) << "knot " << t;
      EXPECT_EQ(visited[t].active, stored.knots[t].active) << "knot " << t;
      EXPECT_EQ(visited[t].coefficients, stored.knots[t].coefficients) << "knot " << t;
      EXPECT_EQ(visited[t].rss, stored.knots[t].rss) << "knot " << t;
      EXPECT_EQ(visited[t].df, stored.knots[t].df) << "knot " << t;
    }
    EXPECT_EQ(streamed.steps, stored.steps);
    EXPECT_EQ(streamed.events.size(), stored.events.size());
    EXPECT_EQ(streamed.termination, stored.termination);
  }
}

TEST(LassoPathTest, ScalingTheTargetScalesCoefficientsAndKeepsActiveSets) {
  const Problem p = RandomProblem(150, 12, 17, 0.4);
  Problem scaled = p;
  constexpr double kScale = 1e-6;
  scaled.xty *= kScale;
  scaled.yty *= kScale * kScale;
  const LarsPath path = PathOf(p);
  const LarsPath scaled_path = PathOf(scaled);
  ASSERT_EQ(path.knots.size(), scaled_path.knots.size());
  EXPECT_EQ(path.termination, scaled_path.termination);
  for (size_t t = 0; t < path.knots.size(); ++t) {
    const LarsKnot& a = path.knots[t];
    const LarsKnot& b = scaled_path.knots[t];
    EXPECT_EQ(a.active, b.active) << "knot " << t;
    const double tol = kRoundingTolerance * kScale * a.coefficients.cwiseAbs().maxCoeff();
    EXPECT_TRUE(testing::MatrixNear(b.coefficients, kScale * a.coefficients, tol)) << t;
    EXPECT_NEAR(b.alpha, kScale * a.alpha, 1e-9 * kScale * path.knots[0].alpha) << t;
  }
  // Far below scikit-learn's absolute cut (alpha < 1.19e-7), the path still runs to the end.
  EXPECT_LT(scaled_path.knots[scaled_path.knots.size() - 2].alpha, 1.19e-7);
  EXPECT_EQ(scaled_path.knots.back().df, 12);
}

TEST(LassoPathTest, ConstantFeatureIsSetAside) {
  Problem p = RandomProblem(90, 6, 19);
  // Feature 2 becomes constant: a zero column and row of the centred Gram.
  p.gram.row(2).setZero();
  p.gram.col(2).setZero();
  p.xty(2) = 0.0;
  const LarsPath path = PathOf(p);
  ASSERT_EQ(path.set_aside.size(), 1u);
  EXPECT_EQ(path.set_aside[0].feature, 2);
  EXPECT_EQ(path.set_aside[0].reason, "constant");
  for (const LarsKnot& knot : path.knots) {
    EXPECT_EQ(std::count(knot.active.begin(), knot.active.end(), 2), 0);
  }
  EXPECT_EQ(path.termination, LarsTermination::kAllEntered);
  EXPECT_EQ(path.knots.back().df, 5);
  ExpectKktOnEveryKnot(p, path);
}

TEST(LassoPathTest, DuplicatedFeatureIsSetAsideAndPathIsUnchanged) {
  constexpr int kN = 70, kK = 5;
  std::mt19937 rng(23);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd x(kN, kK);
  for (double& v : x.reshaped()) v = normal(rng);
  Eigen::VectorXd y = x * Eigen::VectorXd::LinSpaced(kK, 2.0, -1.0);
  for (double& v : y) v += 0.3 * normal(rng);
  Eigen::MatrixXd x_dup(kN, kK + 1);
  x_dup << x, x.col(0);
  const Problem p = FromData(x, y);
  const Problem p_dup = FromData(x_dup, y);
  const LarsPath path = PathOf(p);
  const LarsPath path_dup = PathOf(p_dup);
  ASSERT_EQ(path_dup.set_aside.size(), 1u);
  EXPECT_EQ(path_dup.set_aside[0].reason, "collinear with active features");
  const int twin = path_dup.set_aside[0].feature;
  EXPECT_TRUE(twin == 0 || twin == kK);
  ASSERT_EQ(path.knots.size(), path_dup.knots.size());
  for (size_t t = 0; t < path.knots.size(); ++t) {
    Eigen::VectorXd b = path_dup.knots[t].coefficients;
    EXPECT_EQ(b(twin), 0.0);
    b(0) += b(kK);
    const double tol = kRoundingTolerance * (1.0 + path.knots[t].coefficients.norm());
    EXPECT_TRUE(testing::MatrixNear(b.head(kK), path.knots[t].coefficients, tol)) << t;
  }
  // Exact duplicates keep equal correlations, so KKT holds for the twin too.
  ExpectKktOnEveryKnot(p_dup, path_dup);
}

TEST(LassoPathTest, NearlyCollinearFeatureIsKept) {
  constexpr int kN = 60;
  std::mt19937 rng(29);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd x(kN, 4);
  for (double& v : x.reshaped()) v = normal(rng);
  for (int i = 0; i < kN; ++i) x(i, 3) = x(i, 0) + 1e-4 * normal(rng);
  Eigen::VectorXd y = x.col(0) - x.col(1) + 0.5 * x.col(3);
  for (double& v : y) v += 0.1 * normal(rng);
  const Problem p = FromData(x, y);
  const LarsPath path = PathOf(p);
  EXPECT_TRUE(path.set_aside.empty());
  EXPECT_EQ(path.knots.back().df, 4);
  ExpectKktOnEveryKnot(p, path);
}

// Two identical independent blocks: every event of the single block happens twice at the
// same knot (tied entries, simultaneous drops), and the two halves stay equal.
TEST(LassoPathTest, TiesAndSimultaneousDropsInDuplicatedBlocks) {
  // Find a seeded 4-feature block whose path has a lasso drop.
  Problem block;
  LarsPath block_path;
  bool found = false;
  for (unsigned seed = 0; seed < 200 && !found; ++seed) {
    std::mt19937 rng(seed);
    std::normal_distribution<double> normal;
    std::uniform_real_distribution<double> uniform(-2.0, 2.0);
    Eigen::MatrixXd x(15, 4);
    for (double& v : x.reshaped()) v = normal(rng);
    x.col(1) += 0.8 * x.col(0);
    x.col(2) += 0.8 * x.col(1);
    Eigen::VectorXd beta(4), y(15);
    for (double& v : beta) v = uniform(rng);
    for (double& v : y) v = 0.3 * normal(rng);
    y += x * beta;
    block = FromData(x, y);
    block_path = PathOf(block);
    for (const LarsEvent& event : block_path.events) {
      found = found || event.kind == LarsEvent::Kind::kDrop;
    }
  }
  ASSERT_TRUE(found) << "no seed gave a lasso drop";

  Problem twin;
  twin.gram = Eigen::MatrixXd::Zero(8, 8);
  twin.gram.topLeftCorner(4, 4) = block.gram;
  twin.gram.bottomRightCorner(4, 4) = block.gram;
  twin.xty.resize(8);
  twin.xty << block.xty, block.xty;
  twin.yty = 2.0 * block.yty;
  twin.num_samples = 2 * block.num_samples;
  const LarsPath path = PathOf(twin);

  // Same knots as the single block, at half the alpha (N doubled), both halves equal.
  ASSERT_EQ(path.knots.size(), block_path.knots.size());
  int double_drops = 0;
  for (size_t t = 0; t < path.knots.size(); ++t) {
    const LarsKnot& knot = path.knots[t];
    const LarsKnot& single = block_path.knots[t];
    EXPECT_NEAR(knot.alpha, 0.5 * single.alpha, 1e-12 * block_path.knots[0].alpha) << t;
    const double tol = kRoundingTolerance * (1.0 + single.coefficients.norm());
    EXPECT_TRUE(testing::MatrixNear(knot.coefficients.head(4), single.coefficients, tol)) << t;
    EXPECT_TRUE(testing::MatrixNear(knot.coefficients.tail(4), single.coefficients, tol)) << t;
    EXPECT_EQ(knot.active.size(), 2 * single.active.size()) << t;
    int drops_here = 0;
    for (const LarsEvent& event : path.events) {
      drops_here += event.knot == static_cast<int>(t) && event.kind == LarsEvent::Kind::kDrop;
    }
    double_drops += drops_here == 2;
  }
  EXPECT_GE(double_drops, 1);
  EXPECT_EQ(path.events.size(), 2 * block_path.events.size());
  ExpectKktOnEveryKnot(twin, path);
}

TEST(LassoPathTest, MoreFeaturesThanSamplesStopsAtSampleLimit) {
  const Problem p = RandomProblem(20, 35, 31);
  const LarsPath path = PathOf(p);
  EXPECT_EQ(path.termination, LarsTermination::kSampleLimit);
  EXPECT_EQ(path.knots.back().active.size(), 19u);
  EXPECT_LT(path.knots.back().rss, 1e-12 * p.yty);
  ExpectKktOnEveryKnot(p, path);
}

// Square and wide designs, p from n - 2 to 5 n, with and without an intercept: the active
// set grows to the rank of the design (n - 1 centred, n raw) and the path ends at the fit
// that interpolates the data, through drops and re-entries, with lasso optimality at every
// knot and alphas that never increase.
TEST(LassoPathTest, WideDesignsReachTheRankWithAndWithoutAnIntercept) {
  std::mt19937 rng(53);
  std::normal_distribution<double> normal;
  int drops = 0, paths = 0;
  for (const int n : {6, 10, 15}) {
    for (const int k : {n - 2, n - 1, n, n + 1, 2 * n, 5 * n}) {
      for (const bool centred : {true, false}) {
        SCOPED_TRACE(::testing::Message() << n << " x " << k << (centred ? ", centred" : ", raw"));
        Eigen::MatrixXd x(n, k);
        Eigen::VectorXd y(n);
        for (double& v : x.reshaped()) v = normal(rng);
        for (double& v : y) v = normal(rng);
        if (centred) {
          x.rowwise() -= x.colwise().mean();
          y.array() -= y.mean();
        }
        const Problem p{x.transpose() * x, x.transpose() * y, y.squaredNorm(), n};
        LarsOptions options;
        options.centred = centred;
        const LarsPath path = PathOf(p, options);
        ExpectKktOnEveryKnot(p, path);
        const long rank = centred ? n - 1 : n;
        for (size_t t = 1; t < path.knots.size(); ++t) {
          EXPECT_LE(path.knots[t].alpha, path.knots[t - 1].alpha) << "knot " << t;
          EXPECT_LE(static_cast<long>(path.knots[t].active.size()), rank) << "knot " << t;
        }
        const LarsKnot& last = path.knots.back();
        if (k >= rank) {
          EXPECT_EQ(path.termination,
                    k == rank ? LarsTermination::kAllEntered : LarsTermination::kSampleLimit);
          EXPECT_EQ(static_cast<long>(last.active.size()), rank);
          EXPECT_LT(last.rss, 1e-12 * p.yty);
        } else {
          EXPECT_EQ(path.termination, LarsTermination::kAllEntered);
          const Eigen::VectorXd least_squares = p.gram.ldlt().solve(p.xty);
          EXPECT_NEAR(last.rss, p.yty - least_squares.dot(p.xty), 1e-9 * p.yty);
        }
        for (const LarsEvent& event : path.events) drops += event.kind == LarsEvent::Kind::kDrop;
        ++paths;
      }
    }
  }
  // The designs exercise the lasso modification, not only pure LARS steps.
  EXPECT_GE(drops, paths / 4);
}

// A centred problem handed over as raw moments (LarsOptions::centred false, as an
// unknown Gram is) reaches the same path: the rank, not the stated limit, stops it.
TEST(LassoPathTest, CentredMomentsGiveTheSamePathWhenNotDeclared) {
  for (const auto& [n, k] : {std::pair{10, 30}, std::pair{15, 15}, std::pair{8, 40}}) {
    SCOPED_TRACE(::testing::Message() << n << " x " << k);
    const Problem p = RandomProblem(n, k, 59 + n);
    LarsOptions raw;
    raw.centred = false;
    const LarsPath declared = PathOf(p);
    const LarsPath undeclared = PathOf(p, raw);
    ASSERT_EQ(undeclared.knots.size(), declared.knots.size());
    for (size_t t = 0; t < declared.knots.size(); ++t) {
      EXPECT_EQ(undeclared.knots[t].active, declared.knots[t].active) << "knot " << t;
      const double tol = kRoundingTolerance * (1.0 + declared.knots[t].coefficients.norm());
      EXPECT_TRUE(testing::MatrixNear(undeclared.knots[t].coefficients,
                                      declared.knots[t].coefficients, tol))
          << "knot " << t;
    }
  }
}

TEST(LassoPathTest, ExactFitEndsWithZeroCorrelation) {
  constexpr int kN = 50, kK = 8;
  std::mt19937 rng(37);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd x(kN, kK);
  for (double& v : x.reshaped()) v = normal(rng);
  x.rowwise() -= x.colwise().mean();
  Eigen::VectorXd beta = Eigen::VectorXd::Zero(kK);
  beta(1) = 3.0;
  beta(4) = -2.0;
  beta(6) = 1.0;
  const Problem p = FromData(x, x * beta, false);
  const LarsPath path = PathOf(p);
  EXPECT_EQ(path.termination, LarsTermination::kZeroCorrelation);
  const LarsKnot& last = path.knots.back();
  EXPECT_EQ(last.df, 3);
  EXPECT_TRUE(testing::MatrixNear(last.coefficients, beta, 1e-10));
  EXPECT_LT(last.rss, 1e-20 * p.yty);
}

TEST(LassoPathTest, ZeroTargetGivesOnlyTheEmptyModel) {
  Problem p = RandomProblem(40, 5, 41);
  p.xty.setZero();
  p.yty = 0.0;
  const LarsPath path = PathOf(p);
  ASSERT_EQ(path.knots.size(), 1u);
  EXPECT_EQ(path.knots[0].alpha, 0.0);
  EXPECT_EQ(path.termination, LarsTermination::kZeroCorrelation);
}

TEST(LassoPathTest, MaxStepsStopsThePath) {
  const Problem p = RandomProblem(100, 10, 43);
  LarsOptions options;
  options.max_steps = 3;
  const LarsPath path = PathOf(p, options);
  EXPECT_EQ(path.termination, LarsTermination::kMaxSteps);
  EXPECT_EQ(path.steps, 3);
  EXPECT_EQ(path.knots.size(), 4u);
}

TEST(LassoPathTest, RejectsInconsistentInput) {
  const Problem p = RandomProblem(30, 4, 47);
  EXPECT_THROW(LassoPath(p.gram.leftCols(3), p.xty, p.yty, 30), Error);
  EXPECT_THROW(LassoPath(p.gram, p.xty.head(3), p.yty, 30), Error);
  EXPECT_THROW(LassoPath(p.gram, p.xty, -1.0, 30), Error);
  EXPECT_THROW(LassoPath(p.gram, p.xty, p.yty, 0), Error);
  Eigen::MatrixXd bad = p.gram;
  bad(1, 2) = NAN;
  EXPECT_THROW(LassoPath(bad, p.xty, p.yty, 30), Error);
  bad = p.gram;
  bad(1, 2) += 1.0;
  try {
    LassoPath(bad, p.xty, p.yty, 30);
    ADD_FAILURE() << "asymmetric Gram accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("symmetric"), std::string::npos) << e.what();
  }
  LarsOptions options;
  options.tie_tolerance = -1.0;
  EXPECT_THROW(LassoPath(p.gram, p.xty, p.yty, 30, options), Error);
  options = {};
  options.max_steps = -2;
  EXPECT_THROW(options.Validate(), Error);
}

TEST(LassoPathTest, TerminationNames) {
  EXPECT_STREQ(ToString(LarsTermination::kAllEntered), "all-entered");
  EXPECT_STREQ(ToString(LarsTermination::kSampleLimit), "sample-limit");
  EXPECT_STREQ(ToString(LarsTermination::kZeroCorrelation), "zero-correlation");
  EXPECT_STREQ(ToString(LarsTermination::kMaxSteps), "max-steps");
}

}  // namespace
}  // namespace cml
