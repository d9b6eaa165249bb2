// Fits over feature libraries (basis.h) through ModelBuilder: systems whose dynamics hold
// sin and cos (systems.h) get their true terms from a library that holds them, and predict
// better than polynomials; inputs set aside take their variables out of the library.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <string>
#include <vector>

#include "cml/error.h"
#include "cml/fit.h"
#include "systems.h"
#include "test_util.h"

namespace cml {
namespace {

using ::cml::testing::ErrorOf;
using ::cml::testing::SystemData;

FeatureModel FitSystem(const SystemData& d, const std::string& spec,
                       FitMethod method = FitMethod::kLasso) {
  FitOptions options;
  options.basis = spec;
  options.method = method;
  ModelBuilder builder(d.state, d.action, d.state, options);
  Eigen::MatrixXd Z(d.S.rows(), d.S.cols() + d.A.cols());
  Z << d.S, d.A;
  builder.AddRows(Z, d.Y);
  return builder.Fit();
}

// One-step predictions of every row.
Eigen::MatrixXd PredictRows(const FeatureModel& model, const SystemData& d) {
  const auto ws = model.MakeWorkspace();
  Eigen::MatrixXd out(d.S.rows(), model.num_outputs());
  Eigen::VectorXd y(model.num_outputs());
  for (Eigen::Index r = 0; r < d.S.rows(); ++r) {
    model.Predict(d.S.row(r).transpose(), d.A.row(r).transpose(), y, *ws);
    out.row(r) = y.transpose();
  }
  return out;
}

// Whether output selects every true term, and every other term it selects changes its
// prediction by less than the noise (1e-4) over the data: |w_m| sd(psi_m) < 1e-4, as lasso
// + BIC adds a few noise-sized terms on a few thousand rows (docs/learning.md, section 5).
::testing::AssertionResult TrueTermsAndNoiseSizedOthers(const FeatureModel& model, int output,
                                                        const std::set<std::string>& truth,
                                                        const SystemData& d) {
  Eigen::MatrixXd Z(d.S.rows(), d.S.cols() + d.A.cols());
  Z << d.S, d.A;
  Eigen::MatrixXd Psi(Z.rows(), model.num_features());
  model.basis().EvaluateRows(Z, Psi);
  std::set<std::string> missing = truth;
  for (const int m : model.data().outputs[output].selected) {
    const std::string name = model.basis().feature_name(m);
    missing.erase(name);
    if (truth.contains(name)) continue;
    const double sd = std::sqrt((Psi.col(m).array() - Psi.col(m).mean()).square().mean());
    if (std::abs(model.W()(output, m)) * sd >= 1e-4) {
      return ::testing::AssertionFailure()
             << model.output_names()[output] << ": " << name << " is no true term and moves it by "
             << std::abs(model.W()(output, m)) * sd;
    }
  }
  if (!missing.empty()) {
    return ::testing::AssertionFailure()
           << model.output_names()[output] << ": true term " << *missing.begin() << " missing";
  }
  return ::testing::AssertionSuccess();
}

double Coefficient(const FeatureModel& model, int output, const char* feature) {
  const int m = model.basis().FindFeature(std::string_view(feature));
  EXPECT_GE(m, 0) << feature;
  return m < 0 ? 0.0 : model.W()(output, m);
}

TEST(BasisFit, PendulumGetsItsTrueTermsFromTheTrigLibrary) {
  const SystemData train = testing::Pendulum(1500, 1), test = testing::Pendulum(500, 2);
  const FeatureModel trig = FitSystem(train, "poly:1 + trig(q):1");
  // w+ = (1 - dt b) w - dt (g/l) sin q + dt inv_ml2 u; q+ = q + dt w+.
  const std::set<std::string> truth_w = {"w", "sin(q)", "u"};
  const std::set<std::string> truth_q = {"q", "w", "sin(q)", "u"};
  EXPECT_TRUE(TrueTermsAndNoiseSizedOthers(trig, 1, truth_w, train));
  EXPECT_TRUE(TrueTermsAndNoiseSizedOthers(trig, 0, truth_q, train));
  const double dt = testing::kDt;
  // Lasso shrinkage and noise of 1e-4 on 1500 rows: a few 1e-4 relative.
  EXPECT_NEAR(Coefficient(trig, 1, "sin(q)"), -dt * 9.81, 2e-3 * dt * 9.81);
  EXPECT_NEAR(Coefficient(trig, 1, "w"), 1 - dt * 0.5, 1e-3);
  EXPECT_NEAR(Coefficient(trig, 1, "u"), dt * 2.0, 2e-3 * dt * 2.0);
  EXPECT_NEAR(Coefficient(trig, 0, "sin(q)"), -dt * dt * 9.81, 2e-2 * dt * dt * 9.81);
  // Degree 2 has no sin: it approximates over |q| < 3.5 and predicts far worse.
  const FeatureModel poly = FitSystem(train, "poly:2");
  const double nmse_trig = testing::Nmse(PredictRows(trig, test), test.Y);
  const double nmse_poly = testing::Nmse(PredictRows(poly, test), test.Y);
  EXPECT_LT(nmse_trig, 1e-5);
  EXPECT_GT(nmse_poly, 20 * nmse_trig);
}

TEST(BasisFit, GearedArmNeedsTheTensorProductOfItsAngles) {
  const SystemData train = testing::GearedArm(2000, 3);
  // cos(q1 + q2) = cos q1 cos q2 - sin q1 sin q2: products of one factor of each angle.
  const FeatureModel model = FitSystem(train, "poly:1 + trig(q1,q2):1 + trig(q1):1 * trig(q2):1");
  const double dt = testing::kDt;
  // w2+ = w2 + dt (u2 - b w2 - c cos q1 cos q2 + c sin q1 sin q2) / I2, c = 3, I2 = 0.8.
  const std::set<std::string> truth_w2 = {"w2", "u2", "cos(q1)*cos(q2)", "sin(q1)*sin(q2)"};
  EXPECT_TRUE(TrueTermsAndNoiseSizedOthers(model, 3, truth_w2, train));
  EXPECT_NEAR(Coefficient(model, 3, "cos(q1)*cos(q2)"), -dt * 3.0 / 0.8, 2e-3);
  EXPECT_NEAR(Coefficient(model, 3, "sin(q1)*sin(q2)"), dt * 3.0 / 0.8, 2e-3);
  // w1+ also has cos q1 (a = 6, I1 = 1.5).
  const std::set<std::string> truth_w1 = {"w1", "u1", "cos(q1)", "cos(q1)*cos(q2)",
                                          "sin(q1)*sin(q2)"};
  EXPECT_TRUE(TrueTermsAndNoiseSizedOthers(model, 2, truth_w1, train));
  // Without the products the same data leaves a residual far above the noise.
  const FeatureModel sums = FitSystem(train, "poly:1 + trig(q1,q2):1");
  const SystemData test = testing::GearedArm(500, 9);
  EXPECT_GT(testing::Nmse(PredictRows(sums, test), test.Y),
            100 * testing::Nmse(PredictRows(model, test), test.Y));
  EXPECT_NEAR(Coefficient(model, 2, "cos(q1)"), -dt * 6.0 / 1.5, 2e-3);
}

TEST(BasisFit, TrueTermsAreFoundInsideALargerLibrary) {
  // The library of docs/learning.md section 12 ("trig"): degree 2, sin and cos of the
  // angles, their products with every input and with each other, so that q^2, q*sin(q),
  // sin(q)*cos(q), cos(q1)*q2, ... compete with the true terms; lasso + BIC still selects
  // every true term and leaves the others at the noise.
  const SystemData pendulum = testing::Pendulum(1500, 1);
  const FeatureModel p =
      FitSystem(pendulum, "poly:2 + trig(q):1 + trig(q):1 * (poly:1 + trig(q):1)");
  EXPECT_EQ(p.num_features(), 20);
  EXPECT_TRUE(TrueTermsAndNoiseSizedOthers(p, 0, {"q", "w", "sin(q)", "u"}, pendulum));
  EXPECT_TRUE(TrueTermsAndNoiseSizedOthers(p, 1, {"w", "sin(q)", "u"}, pendulum));
  const SystemData arm = testing::GearedArm(2000, 3);
  const FeatureModel a =
      FitSystem(arm, "poly:2 + trig(q1,q2):1 + trig(q1,q2):1 * (poly:1 + trig(q1,q2):1)");
  EXPECT_EQ(a.num_features(), 65);
  EXPECT_TRUE(TrueTermsAndNoiseSizedOthers(
      a, 0, {"q1", "w1", "u1", "cos(q1)", "cos(q1)*cos(q2)", "sin(q1)*sin(q2)"}, arm));
  EXPECT_TRUE(TrueTermsAndNoiseSizedOthers(
      a, 1, {"q2", "w2", "u2", "cos(q1)*cos(q2)", "sin(q1)*sin(q2)"}, arm));
  EXPECT_TRUE(TrueTermsAndNoiseSizedOthers(
      a, 2, {"w1", "u1", "cos(q1)", "cos(q1)*cos(q2)", "sin(q1)*sin(q2)"}, arm));
  EXPECT_TRUE(
      TrueTermsAndNoiseSizedOthers(a, 3, {"w2", "u2", "cos(q1)*cos(q2)", "sin(q1)*sin(q2)"}, arm));
}

TEST(BasisFit, DoublePendulumPredictsBetterWithSinAndCos) {
  // Its map is in no finite library; sin and cos of the angles times the inputs, 25
  // features, beat the 20 of degree 2 (0.0011 against 0.0017 when written).
  const SystemData train = testing::DoublePendulum(1500, 4), test = testing::DoublePendulum(500, 5);
  const FeatureModel poly = FitSystem(train, "poly:2");
  const FeatureModel trig = FitSystem(train, "poly:1 + trig(q1,q2):1 * poly:1");
  const double nmse_poly = testing::Nmse(PredictRows(poly, test), test.Y);
  const double nmse_trig = testing::Nmse(PredictRows(trig, test), test.Y);
  EXPECT_LT(nmse_trig, nmse_poly) << nmse_trig << " " << nmse_poly;
}

TEST(BasisFit, RidgeTakesAnyLibrary) {
  const SystemData train = testing::Pendulum(800, 6), test = testing::Pendulum(300, 7);
  const FeatureModel model = FitSystem(train, "poly:1 + trig(q):1", FitMethod::kRidge);
  EXPECT_EQ(model.num_features(), 5);
  EXPECT_EQ(model.data().outputs[1].selected.size(), 5u);  // ridge keeps every feature
  EXPECT_LT(testing::Nmse(PredictRows(model, test), test.Y), 1e-5);
}

TEST(BasisFit, SetAsideInputsLeaveTheLibraryAndAnEmptyLibraryIsAnError) {
  SystemData d = testing::Pendulum(300, 8);
  d.state.push_back("brake");
  d.S.conservativeResize(Eigen::NoChange, 3);
  d.S.col(2).setConstant(1.0);
  d.Y.conservativeResize(Eigen::NoChange, 3);
  d.Y.col(2).setConstant(1.0);
  const FeatureModel model = FitSystem(d, "poly:1 + trig(q,brake):1 * poly(u,brake):1");
  EXPECT_EQ(model.data().basis, "poly:1 + trig(q):1*poly(u):1");
  EXPECT_EQ(model.state_names(), (std::vector<std::string>{"q", "w"}));
  // A library of the constant input only has nothing left.
  const std::string what = ErrorOf([&] { FitSystem(d, "trig(brake):2"); });
  EXPECT_NE(what.find("fit: the library 'trig(brake):2' has no feature over the inputs that are "
                      "not constant (set aside: brake)"),
            std::string::npos)
      << what;
  // Kept constant inputs keep their features, with zero coefficients.
  FitOptions keep;
  keep.basis = "poly:1 + trig(q,brake):1";
  keep.keep_constant_inputs = true;
  ModelBuilder builder(d.state, d.action, d.state, keep);
  Eigen::MatrixXd Z(d.S.rows(), 4);
  Z << d.S, d.A;
  builder.AddRows(Z, d.Y);
  const FeatureModel kept = builder.Fit();
  const int sin_brake = kept.basis().FindFeature(std::string_view("sin(brake)"));
  ASSERT_GE(sin_brake, 0);
  EXPECT_EQ(kept.W().col(sin_brake).cwiseAbs().maxCoeff(), 0.0);
}

TEST(BasisFit, BadLibrariesFailBeforeAnyData) {
  FitOptions options;
  options.basis = "poly:2 + trig(q9):1";
  const std::string unknown = ErrorOf([&] {
    ModelBuilder({"q", "w"}, {"u"}, {"q", "w"}, options);
  });
  EXPECT_NE(unknown.find("column 15: unknown variable 'q9' (the inputs are q, w, u)"),
            std::string::npos)
      << unknown;
  options.basis = "poly:2 +";
  EXPECT_THROW(options.Validate(), BasisError);
  options.basis = "";
  options.degree = 40;
  EXPECT_THROW(ModelBuilder({"q", "w"}, {"u"}, {"q", "w"}, options), BasisError);
}

}  // namespace
}  // namespace cml
