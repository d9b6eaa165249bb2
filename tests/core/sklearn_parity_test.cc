// Parity with scikit-learn 1.2.1's lars_path(method="lasso") and LassoLarsIC, from the
// reference files that scripts/make_sklearn_reference.py writes into tests/data/sklearn.
// Where scikit-learn is known to be wrong (ties, its absolute alpha cut, early stops),
// the test shows that it is (KKT fails, or its path is cut) and checks cml by KKT instead.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "cml/criterion.h"
#include "cml/lars.h"
#include "reference_data.h"
#include "test_util.h"

namespace cml {
namespace {

using nlohmann::json;
using testing::ToVector;

constexpr double kEps = std::numeric_limits<double>::epsilon();
// scikit-learn ends its path once alpha <= float32 epsilon (absolute); knots below that
// are its interpolated stop, not knots of the lasso path.
constexpr double kSklearnAlphaCut = 1.1920929e-07;
// Two implementations of the same path differ by rounding amplified by the conditioning
// of the active Gram: |delta b| <= kSafety eps cond(G_AA) (1 + max |b|), with the largest
// cond(G_AA) over our knots: the first-order perturbation bound eps cond |b| of a
// linear solve, with kSafety for the rounding accumulated over the steps.
constexpr double kSafety = 10.0;
// KKT on correlations: rounding of X^T y - G b relative to C_0 (see lars_test.cc).
constexpr double kKktTolerance = 1e-9;

struct Reference {
  json data;
  Eigen::MatrixXd gram;
  Eigen::VectorXd xty;
  double yty = 0.0;
  long n = 0;
  std::vector<double> alphas;
  std::vector<Eigen::VectorXd> coefs;
  double condition = 1.0;
};

Reference Load(const std::string& name) {
  Reference r;
  r.data = testing::ReadReference("sklearn/" + name + ".json");
  const int k = r.data["n_features"].get<int>();
  r.n = r.data["n_samples"].get<long>();
  r.gram.resize(k, k);
  for (int i = 0; i < k; ++i) r.gram.row(i) = ToVector(r.data["gram"][i]).transpose();
  r.xty = ToVector(r.data["xty"]);
  r.yty = r.data["yty"].get<double>();
  r.alphas = r.data["lars_path"]["alphas"].get<std::vector<double>>();
  for (const json& row : r.data["lars_path"]["coefs"]) r.coefs.push_back(ToVector(row));
  return r;
}

// Our path, and the largest condition number of the active Gram along it.
LarsPath PathOf(Reference& r) {
  LarsPath path = LassoPath(r.gram, r.xty, r.yty, r.n);
  for (const LarsKnot& knot : path.knots) {
    const int m = static_cast<int>(knot.active.size());
    if (m == 0) continue;
    Eigen::MatrixXd active_gram(m, m);
    for (int i = 0; i < m; ++i) {
      for (int j = 0; j < m; ++j) active_gram(i, j) = r.gram(knot.active[i], knot.active[j]);
    }
    const Eigen::VectorXd eig =
        Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(active_gram).eigenvalues();
    r.condition = std::max(r.condition, eig.maxCoeff() / eig.minCoeff());
  }
  return path;
}

// The lasso solution of our path at penalty alpha, linear between the bracketing knots.
Eigen::VectorXd CoefficientsAt(const LarsPath& path, double alpha) {
  const auto& knots = path.knots;
  if (alpha >= knots.front().alpha) return knots.front().coefficients;
  for (size_t t = 1; t < knots.size(); ++t) {
    if (alpha >= knots[t].alpha) {
      const double span = knots[t - 1].alpha - knots[t].alpha;
      const double w = span > 0.0 ? (knots[t - 1].alpha - alpha) / span : 1.0;
      return (1.0 - w) * knots[t - 1].coefficients + w * knots[t].coefficients;
    }
  }
  return knots.back().coefficients;
}

::testing::AssertionResult SatisfiesKkt(const Reference& r, const Eigen::VectorXd& b,
                                        double alpha) {
  const Eigen::VectorXd c = r.xty - r.gram * b;
  const double big_c = alpha * static_cast<double>(r.n);
  const double tol = kKktTolerance * r.xty.cwiseAbs().maxCoeff();
  for (int j = 0; j < b.size(); ++j) {
    if (std::abs(c(j)) > big_c + tol) {
      return ::testing::AssertionFailure()
             << "feature " << j << ": |c_j| = " << std::abs(c(j)) << " > C = " << big_c;
    }
    if (b(j) != 0.0 && std::abs(std::abs(c(j)) - big_c) > tol) {
      return ::testing::AssertionFailure()
             << "nonzero b_" << j << " with |c_j| = " << std::abs(c(j)) << " != C = " << big_c;
    }
    if (b(j) * c(j) < 0.0 && std::abs(c(j)) > tol) {
      return ::testing::AssertionFailure() << "sign of b_" << j << " differs from c_j";
    }
  }
  return ::testing::AssertionSuccess();
}

void ExpectOurKktOnEveryKnot(const Reference& r, const LarsPath& path) {
  for (size_t t = 0; t < path.knots.size(); ++t) {
    EXPECT_TRUE(SatisfiesKkt(r, path.knots[t].coefficients, path.knots[t].alpha)) << "knot " << t;
  }
}

// Largest coefficient difference to scikit-learn at its knots above its cut, evaluated on
// our path at scikit-learn's alphas (robust to zero-length knots on either side).
double MaxCoefficientDifference(const Reference& r, const LarsPath& path) {
  double worst = 0.0;
  for (size_t t = 0; t < r.alphas.size(); ++t) {
    if (r.alphas[t] <= kSklearnAlphaCut) continue;
    worst = std::max(worst, (CoefficientsAt(path, r.alphas[t]) - r.coefs[t]).cwiseAbs().maxCoeff());
  }
  return worst;
}

double CoefficientTolerance(const Reference& r) {
  double largest = 0.0;
  for (const auto& b : r.coefs) largest = std::max(largest, b.cwiseAbs().maxCoeff());
  return kSafety * kEps * r.condition * (1.0 + largest);
}

class TrustedParityTest : public ::testing::TestWithParam<std::string> {};

TEST_P(TrustedParityTest, PathMatchesScikitLearnAtEveryKnot) {
  Reference r = Load(GetParam());
  ASSERT_TRUE(r.data["sklearn_trusted"].get<bool>());
  const LarsPath path = PathOf(r);
  ExpectOurKktOnEveryKnot(r, path);
  // Same knots: every scikit-learn alpha above its cut is one of ours, in the same order.
  std::vector<double> theirs;
  for (double a : r.alphas) {
    if (a > kSklearnAlphaCut) theirs.push_back(a);
  }
  ASSERT_LE(theirs.size(), path.knots.size());
  const double alpha_tol = kSafety * kEps * r.condition * r.alphas[0];
  for (size_t t = 0; t < theirs.size(); ++t) {
    EXPECT_NEAR(path.knots[t].alpha, theirs[t], alpha_tol) << "knot " << t;
  }
  const double diff = MaxCoefficientDifference(r, path);
  EXPECT_LE(diff, CoefficientTolerance(r));
  RecordProperty("max_coefficient_difference", std::to_string(diff));
  std::cout << GetParam() << ": " << theirs.size() << " knots, max |delta alpha| " <<
      [&] {
        double m = 0.0;
        for (size_t t = 0; t < theirs.size(); ++t) {
          m = std::max(m, std::abs(path.knots[t].alpha - theirs[t]));
        }
        return m;
      }() << ", max |delta b| "
            << diff << " (tolerance " << CoefficientTolerance(r) << ", cond(G) " << r.condition
            << ")\n";
}

// LassoLarsIC(criterion=bic/aic) is our bic-/aic-fixed-variance with scikit-learn's
// variance denominator N - n_features - 1 (rank = n_features here).
TEST_P(TrustedParityTest, LassoLarsIcMatchesFixedVarianceCriteria) {
  Reference r = Load(GetParam());
  if (!r.data.contains("lasso_lars_ic")) GTEST_SKIP() << "N <= k + 1: no LassoLarsIC reference";
  const LarsPath path = PathOf(r);
  const int k = r.data["n_features"].get<int>();
  for (const auto& [name, criterion] :
       {std::pair{"bic", Criterion::kBicFixedVariance}, {"aic", Criterion::kAicFixedVariance}}) {
    SCOPED_TRACE(name);
    const json& ic = r.data["lasso_lars_ic"][name];
    const Selection s = SelectKnot(path, criterion, r.n, r.yty, r.data["ols_rss"].get<double>(), k);
    EXPECT_NEAR(s.noise_variance, ic["noise_variance"].get<double>(), 1e-9 * s.noise_variance);
    const auto values = ic["criterion"].get<std::vector<double>>();
    const auto alphas = ic["alphas"].get<std::vector<double>>();
    // scikit-learn may end its path at its alpha cut: compare the knots it has.
    ASSERT_LE(values.size(), s.values.size());
    for (size_t t = 0; t < values.size(); ++t) {
      // Criterion = N log(2 pi s2) + RSS / s2 + penalty df: RSS from the statistics vs
      // from the residuals differs by rounding of yty.
      EXPECT_NEAR(s.values[t], values[t], 1e-7 * std::abs(values[t]) + 1e-6) << "knot " << t;
    }
    const auto their_knot = std::min_element(values.begin(), values.end()) - values.begin();
    EXPECT_EQ(s.knot, their_knot);
    EXPECT_NEAR(path.knots[s.knot].alpha, ic["alpha"].get<double>(),
                kSafety * kEps * r.condition * alphas[0]);
    EXPECT_TRUE(testing::MatrixNear(path.knots[s.knot].coefficients, ToVector(ic["coef"]),
                                    CoefficientTolerance(r)));
  }
}

INSTANTIATE_TEST_SUITE_P(Datasets, TrustedParityTest,
                         ::testing::Values("random", "random_centred", "ill_conditioned", "wide",
                                           "planted_poly"));

// Two identical blocks: scikit-learn adds one of two tied features per step and its path
// goes wrong (its last knot is not the least-squares fit: KKT fails); ours keeps the two
// halves equal and passes KKT at every knot.
TEST(UntrustedParityTest, TiedBlocksScikitLearnFailsKktWeDoNot) {
  Reference r = Load("tied_blocks");
  const LarsPath path = PathOf(r);
  ExpectOurKktOnEveryKnot(r, path);
  for (const LarsKnot& knot : path.knots) {
    EXPECT_TRUE(testing::MatrixNear(knot.coefficients.head(4), knot.coefficients.tail(4),
                                    1e-10 * (1.0 + knot.coefficients.norm())));
  }
  int their_failures = 0;
  for (size_t t = 0; t < r.alphas.size(); ++t) {
    their_failures += !SatisfiesKkt(r, r.coefs[t], r.alphas[t]);
  }
  EXPECT_GT(their_failures, 0);
  EXPECT_FALSE(SatisfiesKkt(r, r.coefs.back(), r.alphas.back()));
  std::cout << "tied_blocks: scikit-learn fails KKT at " << their_failures << " of "
            << r.alphas.size() << " knots; cml at none of " << path.knots.size() << "\n";
}

// A duplicated column and a tied pair: scikit-learn warns about degenerate regressors and
// stops early once its alpha increases; ours sets the duplicate aside, adds the tied pair
// together, and reaches the least-squares fit on the remaining columns.
TEST(UntrustedParityTest, TiedDuplicateScikitLearnStopsEarlyWeFinish) {
  Reference r = Load("tied_duplicate");
  const LarsPath path = PathOf(r);
  ExpectOurKktOnEveryKnot(r, path);
  bool their_alpha_increases = false;
  for (size_t t = 1; t < r.alphas.size(); ++t) {
    their_alpha_increases = their_alpha_increases || r.alphas[t] > r.alphas[t - 1];
  }
  EXPECT_TRUE(their_alpha_increases);
  ASSERT_EQ(path.set_aside.size(), 1u);
  EXPECT_EQ(path.set_aside[0].reason, "collinear with active features");
  EXPECT_EQ(path.termination, LarsTermination::kAllEntered);
  EXPECT_LT(path.knots.back().alpha, 1e-12 * path.knots.front().alpha);
  // Features 2 and 3 enter at the same knot and keep equal coefficients.
  for (const LarsKnot& knot : path.knots) {
    EXPECT_NEAR(knot.coefficients(2), knot.coefficients(3), 1e-10);
  }
  // Up to the knot before its first warning-free deviation, scikit-learn agrees with us.
  EXPECT_NEAR(path.knots[1].alpha, r.alphas[1], 1e-12 * r.alphas[0]);
}

// y scaled by 1e-6: scikit-learn's absolute cut (alpha <= 1.19e-7) ends its path early,
// so its last knots and its LassoLarsIC choice are missing; ours is the 'random' path
// scaled by 1e-6, knot for knot, down to the least-squares fit.
TEST(UntrustedParityTest, SmallScaleScikitLearnCutsThePathWeDoNot) {
  Reference small = Load("small_scale");
  Reference unit = Load("random");
  const LarsPath path = PathOf(small);
  const LarsPath unit_path = PathOf(unit);
  ExpectOurKktOnEveryKnot(small, path);
  ASSERT_EQ(path.knots.size(), unit_path.knots.size());
  for (size_t t = 0; t < path.knots.size(); ++t) {
    EXPECT_EQ(path.knots[t].active, unit_path.knots[t].active) << t;
    EXPECT_TRUE(testing::MatrixNear(path.knots[t].coefficients,
                                    1e-6 * unit_path.knots[t].coefficients, 1e-15));
  }
  EXPECT_EQ(path.knots.back().df, 10);
  EXPECT_LT(small.alphas.size(), path.knots.size());
  EXPECT_LT(small.alphas.size(), unit.alphas.size());
  // Above the cut, scikit-learn's knots are ours.
  EXPECT_LE(MaxCoefficientDifference(small, path), 1e-6 * CoefficientTolerance(unit));
  std::cout << "small_scale: scikit-learn " << small.alphas.size() << " knots, cml "
            << path.knots.size() << " (unscaled: " << unit.alphas.size() << ")\n";
}

}  // namespace
}  // namespace cml
