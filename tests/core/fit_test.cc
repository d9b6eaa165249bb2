#include "cml/fit.h"

#include <gtest/gtest.h>

#include <random>

#include "cml/error.h"
#include "test_util.h"

namespace cml {
namespace {

using ::cml::testing::MatrixNear;

// A planted sparse quadratic system: states x0..x3, action u, two outputs.
//   y0 = 0.5 + 1.5 x0 - 2 x1 x2 + 0.8 u^2 + e,   y1 = -1 + 3 x3 + 0.9 x0 u + e,   e ~ N(0, sd^2).
struct Planted {
  Eigen::MatrixXd Z, Y;
  double noise_sd;
};

Planted MakePlanted(int rows, double noise_sd, unsigned seed = 1) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal;
  Planted p{Eigen::MatrixXd::NullaryExpr(rows, 5, [&] { return normal(rng); }),
            Eigen::MatrixXd(rows, 2), noise_sd};
  for (int r = 0; r < rows; ++r) {
    const auto z = p.Z.row(r);
    p.Y(r, 0) = 0.5 + 1.5 * z[0] - 2 * z[1] * z[2] + 0.8 * z[4] * z[4] + noise_sd * normal(rng);
    p.Y(r, 1) = -1 + 3 * z[3] + 0.9 * z[0] * z[4] + noise_sd * normal(rng);
  }
  return p;
}

ModelBuilder Builder(const FitOptions& options = {}) {
  return ModelBuilder({"x0", "x1", "x2", "x3"}, {"u"}, {"y0", "y1"}, options);
}

std::vector<std::string> SelectedNames(const FeatureModel& model, int output) {
  const auto names = model.basis().feature_names();
  std::vector<std::string> selected;
  for (int m : model.data().outputs[output].selected) selected.push_back(names[m]);
  return selected;
}

TEST(Fit, RecoversPlantedSparseModel) {
  // Lasso + BIC is consistent: with enough samples the support is exact (with 4000, a few
  // noise-sized terms still enter, see below).
  const Planted p = MakePlanted(40000, 0.05);
  ModelBuilder builder = Builder();
  builder.AddRows(p.Z, p.Y);
  FitSummary fit;
  const FeatureModel model = builder.Fit(&fit);
  ASSERT_EQ(model.num_features(), 20);
  EXPECT_EQ(SelectedNames(model, 0), (std::vector<std::string>{"x0", "x1*x2", "u^2"}));
  EXPECT_EQ(SelectedNames(model, 1), (std::vector<std::string>{"x3", "x0*u"}));
  // Lasso coefficients at the chosen knot are shrunk by about N alpha / ||x||^2; with this
  // noise level the shrinkage and the estimation error both stay well below 0.02.
  const auto& w0 = model.data().outputs[0].coefficients;
  EXPECT_NEAR(w0[0], 1.5, 0.02);
  EXPECT_NEAR(w0[model.basis().FindFeature(Eigen::Vector<int, 5>(0, 1, 1, 0, 0))], -2.0, 0.02);
  EXPECT_NEAR(model.data().outputs[1].intercept, -1.0, 0.02);
  // The noise covariance is close to sd^2 I.
  EXPECT_TRUE(
      MatrixNear(model.data().noise_covariance, 0.0025 * Eigen::Matrix2d::Identity(), 5e-4));
  EXPECT_GT(fit.outputs[0].r2, 0.99);
}

TEST(Fit, SmallSamplesKeepTheSupportAndAddOnlyNoiseSizedTerms) {
  const Planted p = MakePlanted(4000, 0.5);
  ModelBuilder builder = Builder();
  builder.AddRows(p.Z, p.Y);
  const FeatureModel model = builder.Fit();
  const std::vector<std::pair<int, Eigen::Vector<int, 5>>> truth = {{0, {1, 0, 0, 0, 0}},
                                                                    {0, {0, 1, 1, 0, 0}},
                                                                    {0, {0, 0, 0, 0, 2}},
                                                                    {1, {0, 0, 0, 1, 0}},
                                                                    {1, {1, 0, 0, 0, 1}}};
  Eigen::MatrixXd spurious = model.W();
  for (const auto& [output, exponents] : truth) {
    const int m = model.basis().FindFeature(exponents);
    EXPECT_NE(model.W()(output, m), 0.0);
    spurious(output, m) = 0.0;
  }
  // A noise-fitted term has size about sd / sqrt(N) = 0.008 per unit-variance feature.
  EXPECT_LT(spurious.cwiseAbs().maxCoeff(), 5 * 0.5 / std::sqrt(4000.0));
}

TEST(Fit, BlocksAndOneBlockGiveTheSameModel) {
  const Planted p = MakePlanted(3000, 0.1, 4);
  ModelBuilder whole = Builder(), blocks = Builder();
  whole.AddRows(p.Z, p.Y);
  for (int r = 0; r < 3000; r += 256) {
    const int rows = std::min(256, 3000 - r);
    blocks.AddRows(p.Z.middleRows(r, rows), p.Y.middleRows(r, rows));
  }
  const FeatureModel a = whole.Fit(), b = blocks.Fit();
  EXPECT_EQ(a.data().outputs[0].selected, b.data().outputs[0].selected);
  EXPECT_TRUE(MatrixNear(a.W(), b.W(), 1e-9));
}

TEST(Fit, OlsMatchesDirectLeastSquares) {
  const Planted p = MakePlanted(500, 0.3, 9);
  FitOptions options;
  options.criterion = Criterion::kOls;
  ModelBuilder builder = Builder(options);
  builder.AddRows(p.Z, p.Y);
  const FeatureModel model = builder.Fit();
  // Direct least squares on [1, Psi] by QR.
  Eigen::MatrixXd design(500, 21);
  design.col(0).setOnes();
  model.basis().EvaluateRows(p.Z, design.rightCols(20));
  const Eigen::MatrixXd coef = design.colPivHouseholderQr().solve(p.Y);
  EXPECT_TRUE(MatrixNear(model.W(), coef.bottomRows(20).transpose(), 1e-9));
  EXPECT_TRUE(MatrixNear(model.b(), coef.row(0).transpose(), 1e-9));
  // The noise covariance equals the residuals' (1/N) R^T R.
  const Eigen::MatrixXd residual = p.Y - design * coef;
  EXPECT_TRUE(
      MatrixNear(model.data().noise_covariance, residual.transpose() * residual / 500.0, 1e-10));
}

TEST(Fit, ChangeOfUnitsScalesCoefficientsOnly) {
  const Planted p = MakePlanted(2000, 0.1, 6);
  ModelBuilder base = Builder(), scaled = Builder();
  base.AddRows(p.Z, p.Y);
  Eigen::MatrixXd Z = p.Z;
  Z.col(1) *= 1000.0;  // x1 in other units
  scaled.AddRows(Z, p.Y);
  const FeatureModel a = base.Fit(), b = scaled.Fit();
  for (int i = 0; i < 2; ++i) EXPECT_EQ(a.data().outputs[i].selected, b.data().outputs[i].selected);
  const int x1x2 = a.basis().FindFeature(Eigen::Vector<int, 5>(0, 1, 1, 0, 0));
  EXPECT_NEAR(b.W()(0, x1x2) * 1000.0, a.W()(0, x1x2), 1e-9);
}

TEST(Fit, ConstantInputsAreSetAside) {
  Planted p = MakePlanted(1000, 0.1, 8);
  p.Z.col(2).setConstant(4.25);  // x2 never moves
  ModelBuilder builder({"x0", "x1", "x2", "x3"}, {"u"}, {"y0", "x2"}, {});
  Eigen::MatrixXd Y(1000, 2);
  Y << p.Y.col(0), p.Z.col(2);
  builder.AddRows(p.Z, Y);
  FitSummary fit;
  const FeatureModel model = builder.Fit(&fit);
  ASSERT_EQ(fit.dropped.size(), 1u);
  EXPECT_EQ(fit.dropped[0].name, "x2");
  EXPECT_EQ(model.data().state, (std::vector<std::string>{"x0", "x1", "x3"}));
  EXPECT_EQ(model.num_features(), 14);
  // x2 is a constant state, so its next value is not modelled either.
  EXPECT_EQ(model.output_names(), std::vector<std::string>{"y0"});
}

TEST(Fit, KeptConstantInputsGetZeroCoefficientsAndTheSamePredictions) {
  Planted p = MakePlanted(1000, 0.1, 8);
  p.Z.col(2).setConstant(4.25);  // x2 never moves
  Eigen::MatrixXd Y(1000, 2);
  Y << p.Y.col(0), p.Z.col(2);
  const std::vector<std::string> state = {"x0", "x1", "x2", "x3"}, targets = {"y0", "x2"};
  ModelBuilder dropping(state, {"u"}, targets, {});
  FitOptions keep;
  keep.keep_constant_inputs = true;
  ModelBuilder keeping(state, {"u"}, targets, keep);
  dropping.AddRows(p.Z, Y);
  keeping.AddRows(p.Z, Y);
  const FeatureModel small = dropping.Fit();
  FitSummary fit;
  const FeatureModel model = keeping.Fit(&fit);
  // Every input and target as given, nothing set aside.
  EXPECT_TRUE(fit.dropped.empty());
  EXPECT_EQ(model.data().state, state);
  EXPECT_EQ(model.output_names(), targets);
  EXPECT_EQ(model.num_features(), 20);
  // Every feature of x2 has a zero coefficient: x2, x2^2, and its products.
  const int x2 = model.StateIndex("x2");
  for (int m = 0; m < model.num_features(); ++m) {
    if (model.basis().powers()(m, x2) > 0) {
      EXPECT_EQ(model.W().col(m).cwiseAbs().maxCoeff(), 0.0) << model.basis().feature_names()[m];
    }
  }
  // y0 is the same model; the constant state's next value is its constant.
  EXPECT_EQ(model.data().outputs[0].selected.size(), small.data().outputs[0].selected.size());
  auto ws = model.MakeWorkspace();
  auto small_ws = small.MakeWorkspace();
  Eigen::VectorXd y(2), small_y(1);
  for (int r = 0; r < 20; ++r) {
    const Eigen::VectorXd z = p.Z.row(r).transpose();
    model.Predict(z.head(4), z.tail(1), y, *ws);
    small.Predict(Eigen::Vector3d(z[0], z[1], z[3]), z.tail(1), small_y, *small_ws);
    EXPECT_NEAR(y[0], small_y[0], 1e-9 * (1.0 + std::abs(small_y[0]))) << "row " << r;
    EXPECT_DOUBLE_EQ(y[1], 4.25) << "row " << r;
  }
  // The sample count needed is that of the features that can enter: 15 for 14.
  ModelBuilder few(state, {"u"}, targets, keep);
  few.AddRows(p.Z.topRows(15), Y.topRows(15));
  EXPECT_NO_THROW(few.Fit());
}

TEST(Fit, TooFewSamplesSaysHowManyAreNeeded) {
  const Planted p = MakePlanted(15, 0.1);
  ModelBuilder builder = Builder();
  builder.AddRows(p.Z, p.Y);
  try {
    builder.Fit();
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("at least 21"), std::string::npos) << e.what();
  }
}

// 4 k^2 doubles and the outputs' share: 3 k^2 beside the statistics' (k + n_y)^2 + 2 (k + n_y).
TEST(Fit, AFitOverItsMemoryLimitSaysHowMuchItNeedsBeforeAllocating) {
  EXPECT_EQ(FitBytes(4185, 60), 564569520u);
  EXPECT_EQ(FitBytes(20, 2), 13824u);
  FitOptions options;
  options.memory_limit = 13823;
  const std::string e = testing::ErrorOf([&] { Builder(options); });
  EXPECT_NE(e.find("fit: a fit of 20 features and 2 outputs needs at least 13.8 kB, more than the "
                   "memory limit of 13.8 kB; use a smaller library"),
            std::string::npos)
      << e;
  options.memory_limit = 13824;
  const Planted p = MakePlanted(100, 0.1);
  ModelBuilder builder = Builder(options);
  builder.AddRows(p.Z, p.Y);
  EXPECT_NO_THROW(builder.Fit());
}

TEST(Fit, AllStatesConstantIsAnError) {
  Planted p = MakePlanted(100, 0.1);
  p.Z.leftCols(4).setZero();
  ModelBuilder builder = Builder();
  builder.AddRows(p.Z, p.Y);
  EXPECT_THROW(builder.Fit(), Error);
}

TEST(Fit, RowCountsThatDisagreeAreNamed) {
  const Planted p = MakePlanted(10, 0.1);
  ModelBuilder builder = Builder();
  const std::string e = testing::ErrorOf([&] { builder.AddRows(p.Z, p.Y.topRows(9)); });
  EXPECT_NE(e.find("as many rows of targets as of inputs, got 9 and 10"), std::string::npos) << e;
}

TEST(Fit, NonFiniteRowsAreRejected) {
  Planted p = MakePlanted(10, 0.1);
  p.Z(3, 1) = std::nan("");
  ModelBuilder builder = Builder();
  EXPECT_THROW(builder.AddRows(p.Z, p.Y), Error);
}

TEST(Fit, DeltaModeFitsTheChange) {
  // s_{t+1} = s_t + 0.1 u: the delta model is 0.1 u alone, the next model s + 0.1 u.
  std::mt19937 rng(12);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd Z = Eigen::MatrixXd::NullaryExpr(800, 2, [&] { return normal(rng); });
  Eigen::MatrixXd Y = Z.col(0) + 0.1 * Z.col(1) +
                      0.001 * Eigen::VectorXd::NullaryExpr(800, [&] { return normal(rng); });
  FitOptions options;
  options.target_mode = TargetMode::kDelta;
  ModelBuilder builder({"s"}, {"u"}, {"s"}, options);
  builder.AddRows(Z, Y);
  const FeatureModel model = builder.Fit();
  EXPECT_EQ(model.data().outputs[0].selected, std::vector<int>{1});
  auto ws = model.MakeWorkspace();
  Eigen::VectorXd y(1);
  model.Predict(Eigen::VectorXd::Constant(1, 2.0), Eigen::VectorXd::Constant(1, 1.0), y, *ws);
  EXPECT_NEAR(y[0], 2.1, 0.01);
  EXPECT_THROW(ModelBuilder({"s"}, {"u"}, {"other"}, options), Error);
}

TEST(Fit, PathEndsAtLeastSquaresInOriginalUnits) {
  const Planted p = MakePlanted(600, 0.2, 10);
  ModelBuilder builder = Builder();
  builder.AddRows(p.Z, p.Y);
  const OutputPath path = builder.Path(0);
  ASSERT_GE(path.path.knots.size(), 2u);
  EXPECT_EQ(path.features.size(), 20u);
  EXPECT_EQ(path.path.knots.front().df, 0);
  FitOptions ols;
  ols.criterion = Criterion::kOls;
  ModelBuilder reference = Builder(ols);
  reference.AddRows(p.Z, p.Y);
  const FeatureModel full = reference.Fit();
  ASSERT_EQ(path.path.termination, LarsTermination::kAllEntered);
  EXPECT_TRUE(MatrixNear(path.path.knots.back().coefficients, full.W().row(0).transpose(), 1e-8));
  EXPECT_NEAR(path.intercepts.back(), full.b()[0], 1e-8);
}

// Path() and Paths() evaluate the criterion as Fit() does: the chosen knot is the fitted model, for
// every criterion; "ols" chooses no knot. A step limit cuts the path short of the
// least-squares end, where a criterion taken from the last knot would differ.
TEST(Fit, PathChoosesTheKnotTheFitSelects) {
  const Planted p = MakePlanted(600, 0.2, 10);
  for (Criterion criterion : {Criterion::kBic, Criterion::kBicFixedVariance, Criterion::kAic,
                              Criterion::kAicFixedVariance}) {
    for (int max_steps : {0, 6}) {
      FitOptions options;
      options.criterion = criterion;
      options.lars.max_steps = max_steps;
      ModelBuilder builder = Builder(options);
      builder.AddRows(p.Z, p.Y);
      FitSummary fit;
      const FeatureModel model = builder.Fit(&fit);
      const std::vector<OutputPath> paths = builder.Paths();  // one preparation for all
      ASSERT_EQ(paths.size(), 2u);
      for (int output = 0; output < 2; ++output) {
        const OutputPath& path = paths[output];
        EXPECT_EQ(path.target, model.data().outputs[output].target);
        EXPECT_EQ(path.criterion, builder.Path(output).criterion);
        ASSERT_EQ(path.criterion.size(), path.path.knots.size());
        ASSERT_GE(path.chosen, 0);
        EXPECT_TRUE(MatrixNear(path.path.knots[path.chosen].coefficients,
                               model.W().row(output).transpose(), 1e-12))
            << ToString(criterion) << " max_steps " << max_steps << " output " << output;
        EXPECT_EQ(path.criterion[path.chosen], fit.outputs[output].criterion_value);
        EXPECT_EQ(static_cast<int>(path.path.knots.size()), fit.outputs[output].knots);
      }
      // Keeping the paths changes nothing in the model: the same LARS runs, stored.
      std::vector<OutputPath> kept;
      const FeatureModel with_paths = builder.Fit(nullptr, &kept);
      EXPECT_EQ(with_paths.W(), model.W());
      EXPECT_EQ(with_paths.data().noise_covariance, model.data().noise_covariance);
      ASSERT_EQ(kept.size(), paths.size());
      for (size_t output = 0; output < kept.size(); ++output) {
        EXPECT_EQ(kept[output].criterion, paths[output].criterion);
        EXPECT_EQ(kept[output].chosen, paths[output].chosen);
      }
    }
  }
  FitOptions ols;
  ols.criterion = Criterion::kOls;
  ModelBuilder builder = Builder(ols);
  builder.AddRows(p.Z, p.Y);
  EXPECT_TRUE(builder.Path(0).criterion.empty());
  EXPECT_EQ(builder.Path(0).chosen, -1);
}

}  // namespace
}  // namespace cml
