// Ridge regression with GCV (ridge.h) against the closed form on the rows, against the
// reference files of scripts/make_ridge_reference.py (scikit-learn's Ridge at the GCV
// penalty of an SVD of the rows), and the ridge fit of ModelBuilder on degenerate data.
#include "cml/ridge.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <random>
#include <string>

#include "cml/error.h"
#include "cml/fit.h"
#include "reference_data.h"
#include "test_util.h"

namespace cml {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

// Rows of a correlated Gaussian design and a dense target with noise, seeded.
struct Rows {
  MatrixXd X;  // centred
  VectorXd y;  // centred
};
Rows MakeRows(int n, int k, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal;
  Rows r;
  r.X = MatrixXd::NullaryExpr(n, k, [&] { return normal(rng); });
  r.X.col(k - 1) += 0.9 * r.X.col(0);
  r.y = r.X * VectorXd::LinSpaced(k, -1.0, 1.0) +
        0.5 * VectorXd::NullaryExpr(n, [&] { return normal(rng); });
  r.X.rowwise() -= r.X.colwise().mean();
  r.y.array() -= r.y.mean();
  return r;
}

// GCV from the rows: H = 1 1^T / N + X (G + alpha I)^-1 X^T, N ||(I - H) y||^2 / tr(I - H)^2.
struct ClosedForm {
  VectorXd beta;
  double rss, df, gcv;
};
ClosedForm Direct(const Rows& r, double alpha) {
  const int n = static_cast<int>(r.X.rows());
  const int k = static_cast<int>(r.X.cols());
  const MatrixXd A = r.X.transpose() * r.X + alpha * MatrixXd::Identity(k, k);
  ClosedForm c;
  c.beta = A.ldlt().solve(r.X.transpose() * r.y);
  const MatrixXd H = r.X * A.ldlt().solve(r.X.transpose());
  c.rss = (r.y - r.X * c.beta).squaredNorm();
  c.df = H.trace();
  c.gcv = n * c.rss / std::pow(n - 1.0 - c.df, 2);
  return c;
}

// The closed form and the eigendecomposition differ by rounding amplified by the
// condition of G + alpha I (below 1e4 for these designs and penalties).
constexpr double kClosedFormTolerance = 1e-10;

TEST(RidgeGcv, MatchesTheClosedFormOnTheRowsAtEveryPenalty) {
  for (const auto& [n, k] : {std::pair{30, 6}, std::pair{6, 12}}) {
    const Rows r = MakeRows(n, k, 11);
    const MatrixXd G = r.X.transpose() * r.X;
    const VectorXd c = r.X.transpose() * r.y;
    const RidgeGcv gcv(G, n);
    for (double alpha : {1e-2, 0.3, 1.0, 10.0, 1e3}) {
      SCOPED_TRACE(std::to_string(n) + " x " + std::to_string(k) + ", alpha " +
                   std::to_string(alpha));
      const ClosedForm want = Direct(r, alpha);
      const RidgeSolution got = gcv.Solve(c, r.y.squaredNorm(), alpha);
      EXPECT_LT((got.coefficients - want.beta).norm(), kClosedFormTolerance * want.beta.norm());
      EXPECT_NEAR(got.rss, want.rss, kClosedFormTolerance * r.y.squaredNorm());
      EXPECT_NEAR(got.df, want.df, kClosedFormTolerance * k);
      EXPECT_NEAR(got.gcv, want.gcv, kClosedFormTolerance * want.gcv);
      EXPECT_EQ(gcv.Gcv(c, r.y.squaredNorm(), alpha), got.gcv);
    }
  }
}

TEST(RidgeGcv, ChoosesALocalMinimumBelowEveryPointOfAnotherGrid) {
  const Rows r = MakeRows(40, 8, 12);
  const MatrixXd G = r.X.transpose() * r.X;
  const VectorXd c = r.X.transpose() * r.y;
  const double yty = r.y.squaredNorm();
  const RidgeGcv gcv(G, 40);
  const RidgeSolution best = gcv.Choose(c, yty);
  ASSERT_GT(best.alpha, 0.0);
  EXPECT_EQ(best.gcv, gcv.Gcv(c, yty, best.alpha));
  EXPECT_LE(best.gcv, gcv.Gcv(c, yty, best.alpha * 1.001));
  EXPECT_LE(best.gcv, gcv.Gcv(c, yty, best.alpha / 1.001));
  // An offset grid of 7 points a decade never finds a smaller value.
  for (double u = -8.0; u < 3.0; u += 1.0 / 7.0) {
    EXPECT_LE(best.gcv, gcv.Gcv(c, yty, std::pow(10.0, u) * gcv.eigenvalues()[0]));
  }
  // And the planted noise makes it shrink: neither least squares nor the empty model.
  EXPECT_GT(best.df, 0.5);
  EXPECT_LT(best.df, 8.0 - 1e-3);
}

TEST(RidgeGcv, FewerRowsThanFeaturesHaveRankNMinusOneAndAFiniteChoice) {
  const Rows r = MakeRows(6, 12, 13);
  const MatrixXd G = r.X.transpose() * r.X;
  const VectorXd c = r.X.transpose() * r.y;
  const RidgeGcv gcv(G, 6);
  EXPECT_EQ(gcv.rank(), 5);
  const RidgeSolution best = gcv.Choose(c, r.y.squaredNorm());
  EXPECT_TRUE(std::isfinite(best.gcv));
  EXPECT_TRUE(best.coefficients.allFinite());
  EXPECT_LT(best.df, 5.0);
  const ClosedForm want = Direct(r, best.alpha);
  EXPECT_LT((best.coefficients - want.beta).norm(), 1e-8 * want.beta.norm());
}

TEST(RidgeGcv, ZeroColumnsKeepExactZerosAndDuplicatesShareTheCoefficient) {
  Rows r = MakeRows(30, 4, 14);
  MatrixXd X(30, 6);
  X << r.X, r.X.col(1), VectorXd::Zero(30);  // column 4 repeats column 1, column 5 is zero
  const MatrixXd G = X.transpose() * X;
  const VectorXd c = X.transpose() * r.y;
  const RidgeGcv gcv(G, 30);
  EXPECT_EQ(gcv.rank(), 4);
  const RidgeSolution s = gcv.Choose(c, r.y.squaredNorm());
  EXPECT_EQ(s.coefficients[5], 0.0);
  EXPECT_NEAR(s.coefficients[1], s.coefficients[4], 1e-12 * std::abs(s.coefficients[1]));
}

TEST(RidgeGcv, ConstantTargetAndNoFeatureGiveTheEmptyModel) {
  const Rows r = MakeRows(20, 3, 15);
  const MatrixXd G = r.X.transpose() * r.X;
  const RidgeSolution flat = RidgeGcv(G, 20).Choose(VectorXd::Zero(3), 0.0);
  EXPECT_EQ(flat.coefficients, VectorXd::Zero(3));
  EXPECT_EQ(flat.rss, 0.0);
  EXPECT_EQ(flat.gcv, 0.0);
  const RidgeSolution none = RidgeGcv(MatrixXd::Zero(2, 2), 20).Choose(VectorXd::Zero(2), 4.0);
  EXPECT_EQ(none.alpha, 0.0);
  EXPECT_EQ(none.df, 0.0);
  EXPECT_EQ(none.rss, 4.0);
  EXPECT_DOUBLE_EQ(none.gcv, 20.0 * 4.0 / (19.0 * 19.0));
}

TEST(RidgeGcv, BadInputIsAClearError) {
  const MatrixXd G = MatrixXd::Identity(2, 2);
  EXPECT_EQ(testing::ErrorOf([&] { RidgeGcv(G, 1); }),
            "ridge: 1 samples are too few: at least 2 are needed (one goes to the intercept)");
  EXPECT_EQ(testing::ErrorOf([&] { RidgeGcv(MatrixXd::Zero(2, 3), 5); }),
            "ridge: expected a square Gram matrix, got 2x3");
  MatrixXd bad = G;
  bad(0, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(testing::ErrorOf([&] { RidgeGcv(bad, 5); }), "ridge: the Gram matrix must be finite");
  bad(0, 1) = 0.5;
  EXPECT_EQ(testing::ErrorOf([&] { RidgeGcv(bad, 5); }),
            "ridge: the Gram matrix must be symmetric");
  const RidgeGcv gcv(G, 5);
  EXPECT_EQ(testing::ErrorOf([&] { gcv.Solve(VectorXd::Ones(2), 1.0, -1.0); }),
            "ridge: expected a finite penalty >= 0, got -1.000000");
  EXPECT_EQ(testing::ErrorOf([&] { gcv.Choose(VectorXd::Ones(3), 1.0); }),
            "ridge: expected 2 cross products, got 3");
  EXPECT_EQ(testing::ErrorOf([&] { gcv.Choose(VectorXd::Ones(2), -1.0); }),
            "ridge: expected finite cross products and a finite yty >= 0");
  RidgeOptions o;
  o.grid_per_decade = 0;
  EXPECT_EQ(testing::ErrorOf([&] { RidgeGcv(G, 5, o); }),
            "ridge: expected grid_per_decade >= 1, got 0");
}

// The reference's rows through ModelBuilder, as cml fit sees a log.
FeatureModel FitReference(const nlohmann::json& ref, FitSummary& summary) {
  const MatrixXd Z = testing::ToMatrix(ref["Z"]);
  const MatrixXd Y = testing::ToMatrix(ref["Y"]);
  std::vector<std::string> state, targets;
  for (Eigen::Index j = 0; j < Z.cols(); ++j) state.push_back("z" + std::to_string(j));
  for (Eigen::Index j = 0; j < Y.cols(); ++j) targets.push_back("y" + std::to_string(j));
  FitOptions options;
  options.method = FitMethod::kRidge;
  options.degree = ref["degree"].get<int>();
  ModelBuilder builder(state, {}, targets, options);
  builder.AddRows(Z, Y);
  return builder.Fit(&summary);
}

// Both sides minimize the same smooth curve to within rounding; where the minimum is sharp
// (alpha_determined) the argmins agree to about sqrt(eps) relative, the coefficients to
// their sensitivity to alpha times that.
constexpr double kAlphaTolerance = 1e-5;
constexpr double kCoefficientTolerance = 1e-6;

TEST(RidgeFit, MatchesTheReferenceOnTheRows) {
  for (const char* name : {"ridge_planted", "ridge_wide", "ridge_collinear"}) {
    SCOPED_TRACE(name);
    const nlohmann::json ref = testing::ReadReference(std::string("sklearn/") + name + ".json");
    FitSummary summary;
    const FeatureModel model = FitReference(ref, summary);
    EXPECT_EQ(summary.method, FitMethod::kRidge);
    for (std::size_t i = 0; i < ref["outputs"].size(); ++i) {
      const nlohmann::json& want = ref["outputs"][i];
      const OutputFit& got = summary.outputs[i];
      const VectorXd coefficients = testing::ToVector(want["coefficients"]);
      const double scale = coefficients.cwiseAbs().maxCoeff();
      if (want["alpha_determined"].get<bool>()) {
        EXPECT_NEAR(got.alpha, want["alpha"].get<double>(),
                    kAlphaTolerance * want["alpha"].get<double>());
      }
      EXPECT_NEAR(got.criterion_value, want["gcv"].get<double>(), 1e-9 * want["gcv"].get<double>());
      EXPECT_NEAR(got.df, want["df"].get<double>(), 1e-6);
      const OutputModel& out = model.data().outputs[i];
      EXPECT_LT((out.coefficients - coefficients).cwiseAbs().maxCoeff(),
                kCoefficientTolerance * scale)
          << "cml:  " << out.coefficients.transpose() << "\nref:  " << coefficients.transpose();
      EXPECT_NEAR(out.intercept, want["intercept"].get<double>(), kCoefficientTolerance * scale);
    }
  }
}

// A log of 3 inputs: x' = 0.5 x + u + noise, v' = v (a constant state), seeded.
void AddLog(ModelBuilder& builder, int rows, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  MatrixXd Z(rows, 3), Y(rows, 2);
  for (int t = 0; t < rows; ++t) {
    Z.row(t) << uniform(rng), 2.0, uniform(rng);
    Y.row(t) << 0.5 * Z(t, 0) + Z(t, 2) + 0.01 * uniform(rng), 2.0;
  }
  builder.AddRows(Z, Y);
}

FitOptions Ridge() {
  FitOptions o;
  o.method = FitMethod::kRidge;
  return o;
}

TEST(RidgeFit, ConstantInputsAreSetAsideAsTheLassoDoes) {
  ModelBuilder builder({"x", "v"}, {"u"}, {"x", "v"}, Ridge());
  AddLog(builder, 200, 21);
  FitSummary summary;
  const FeatureModel model = builder.Fit(&summary);
  ASSERT_EQ(summary.dropped.size(), 1u);
  EXPECT_EQ(summary.dropped[0].name, "v");
  EXPECT_EQ(model.num_outputs(), 1);
  EXPECT_EQ(model.num_features(), 5);  // x, u, x^2, x u, u^2
  // Every feature enters, shrunk; the planted terms dominate.
  EXPECT_EQ(model.data().outputs[0].selected.size(), 5u);
  EXPECT_NEAR(model.W()(0, 0), 0.5, 0.01);
  EXPECT_NEAR(model.W()(0, 1), 1.0, 0.01);
  EXPECT_GT(summary.outputs[0].alpha, 0.0);
  EXPECT_LT(summary.outputs[0].df, 5.0);

  // Kept: the constant's features get exact zeros, its target its constant.
  FitOptions keep = Ridge();
  keep.keep_constant_inputs = true;
  ModelBuilder kept({"x", "v"}, {"u"}, {"x", "v"}, keep);
  AddLog(kept, 200, 21);
  const FeatureModel all = kept.Fit();
  for (int m = 0; m < all.num_features(); ++m) {
    if (all.basis().powers()(m, 1) > 0) {
      EXPECT_EQ(all.W()(0, m), 0.0) << m;
    }
  }
  EXPECT_EQ(all.W().row(1).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(all.b()[1], 2.0);
}

TEST(RidgeFit, FewerRowsThanFeaturesGiveAFiniteModelAndOneRowAnError) {
  // 6 rows for 9 features (degree 2 of 3 inputs): the lasso refuses, ridge fits.
  ModelBuilder builder({"a", "b", "c"}, {}, {"a"}, Ridge());
  std::mt19937_64 rng(22);
  std::normal_distribution<double> normal;
  const MatrixXd Z = MatrixXd::NullaryExpr(6, 3, [&] { return normal(rng); });
  builder.AddRows(Z, Z.col(0) + 0.1 * Z.col(1));
  FitSummary summary;
  const FeatureModel model = builder.Fit(&summary);
  EXPECT_TRUE(model.W().allFinite());
  EXPECT_LT(summary.outputs[0].df, 5.0);
  EXPECT_TRUE(std::isfinite(summary.outputs[0].criterion_value));
  FitOptions lasso;
  ModelBuilder refused({"a", "b", "c"}, {}, {"a"}, lasso);
  refused.AddRows(Z, Z.col(0));
  EXPECT_NE(testing::ErrorOf([&] { refused.Fit(); }).find("6 samples are too few for 9 features"),
            std::string::npos);

  ModelBuilder one({"a", "b", "c"}, {}, {"a"}, Ridge());
  one.AddRows(Z.topRows(1), Z.topRows(1).col(0));
  EXPECT_EQ(testing::ErrorOf([&] { one.Fit(); }),
            "fit: 1 sample is too few for a ridge fit: at least 2 are needed (one goes to the "
            "intercept)");
  EXPECT_EQ(testing::ErrorOf([&] { builder.Paths(); }),
            "fit: a ridge fit has no lasso path (paths are the lasso's: method lasso)");
}

TEST(RidgeFit, NoiseCovarianceIsThatOfTheResiduals) {
  ModelBuilder builder({"x", "v"}, {"u"}, {"x"}, Ridge());
  std::mt19937_64 rng(23);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  MatrixXd Z(300, 3), Y(300, 1);
  for (int t = 0; t < 300; ++t) {
    Z.row(t) << uniform(rng), uniform(rng), uniform(rng);
    Y(t, 0) = Z(t, 0) * Z(t, 1) + 0.3 * uniform(rng);
  }
  builder.AddRows(Z, Y);
  FitSummary summary;
  const FeatureModel model = builder.Fit(&summary);
  const auto ws = model.MakeWorkspace();
  double rss = 0.0;
  VectorXd y(1);
  for (int t = 0; t < 300; ++t) {
    model.Predict(Z.row(t).head(2).transpose(), Z.row(t).tail(1).transpose(), y, *ws);
    rss += std::pow(Y(t, 0) - y[0], 2);
  }
  EXPECT_NEAR(summary.outputs[0].rss, rss, 1e-9 * rss);
  EXPECT_NEAR(model.noise_covariance()(0, 0), rss / 300.0, 1e-9 * rss);
}

TEST(FitMethod, NamesAndParse) {
  EXPECT_EQ(FitMethodNames(), (std::vector<std::string>{"lasso", "ridge"}));
  EXPECT_EQ(ParseFitMethod("ridge"), FitMethod::kRidge);
  EXPECT_EQ(testing::ErrorOf([] { ParseFitMethod("lwpr"); }),
            "fit method: expected one of lasso, ridge, got 'lwpr'");
}

}  // namespace
}  // namespace cml
