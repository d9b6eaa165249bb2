// The comparison's definitions against hand computations: nMSE, the continuation of rows, the
// time split, rollout windows and the rollout itself on a model small enough to roll by hand.
#include "cml/comparison.h"

#include <gtest/gtest.h>

#include <cmath>

#include "test_util.h"

namespace cml {
namespace {

using testing::ErrorOf;
using testing::MatrixNear;

// x_{t+1} = 0.5 x_t + u_t: one state, one action, degree 1.
FeatureModel HalfPlusAction() {
  FeatureModelData d;
  d.state = {"x"};
  d.action = {"u"};
  d.degree = 1;
  OutputModel out;
  out.target = "x";
  out.coefficients = Eigen::Vector2d(0.5, 1.0);
  d.outputs = {out};
  return FeatureModel(d);
}

// Three logged transitions that follow each other (each row's state is the last one's
// target), then one that starts elsewhere.
TransitionSet FourRows() {
  Eigen::MatrixXd Z(4, 2), Y(4, 1);
  Z << 1.0, 1.0,  //
      1.0, 0.0,   //
      0.0, 2.0,   //
      7.0, 0.0;
  Y << 1.0, 0.0, 3.0, 4.0;
  return MakeTransitionSet({"x"}, {"u"}, Z, Y);
}

TEST(Comparison, NormalizedMseIsMseOverThePopulationVariance) {
  Eigen::MatrixXd target(3, 3), predicted(3, 3);
  target << 1, 1, 5,  //
      2, 2, 5,        //
      3, 3, 5;
  predicted << 1, 2, 5,  //
      3, 4, 5,           //
      5, 6, 6;
  // Column 0: errors 0, 1, 2, MSE 5/3, variance 2/3; column 1: errors 1, 2, 3, MSE 14/3.
  const Eigen::VectorXd nmse = NormalizedMse(predicted, target);
  EXPECT_DOUBLE_EQ(nmse[0], 2.5);
  EXPECT_DOUBLE_EQ(nmse[1], 7.0);
  EXPECT_TRUE(std::isnan(nmse[2]));  // a constant target
  EXPECT_NE(ErrorOf([&] { NormalizedMse(predicted.leftCols(2), target); }), "");
  EXPECT_NE(ErrorOf([&] { NormalizedMse(Eigen::MatrixXd(0, 1), Eigen::MatrixXd(0, 1)); }), "");
}

TEST(Comparison, RowsContinueWhereTheStateIsTheLastTarget) {
  const TransitionSet set = FourRows();
  EXPECT_EQ(set.continues, (std::vector<char>{1, 1, 0, 0}));
  EXPECT_EQ(RolloutStarts(set, 3), (std::vector<long>{0}));
  EXPECT_EQ(RolloutStarts(set, 2), (std::vector<long>{0, 1}));
  EXPECT_EQ(RolloutStarts(set, 1), (std::vector<long>{0, 1, 2, 3}));
  EXPECT_EQ(RolloutStarts(set, 1, 2), (std::vector<long>{0, 2}));
  EXPECT_TRUE(RolloutStarts(set, 4).empty());
  EXPECT_NE(ErrorOf([&] { RolloutStarts(set, 0); }), "");
}

TEST(Comparison, SplitByTimeKeepsTheOrderAndCutsTheContinuation) {
  const TimeSplit split = SplitByTime(FourRows(), 0.6);  // floor(2.4) = 2 train rows
  ASSERT_EQ(split.train.rows(), 2);
  ASSERT_EQ(split.test.rows(), 2);
  EXPECT_EQ(split.train.continues, (std::vector<char>{1, 0}));
  EXPECT_EQ(split.test.Z(0, 0), 0.0);
  EXPECT_NE(ErrorOf([] { SplitByTime(FourRows(), 1.0); }), "");
  EXPECT_NE(ErrorOf([] { SplitByTime(FourRows(), 0.1); }), "");  // no train row
}

TEST(Comparison, OneStepAndRolloutsByHand) {
  const FeatureModel model = HalfPlusAction();
  const TransitionSet set = FourRows();
  Eigen::MatrixXd one_step(4, 1);
  one_step << 1.5, 0.5, 2.0, 3.5;
  EXPECT_TRUE(MatrixNear(PredictOneStep(model, set), one_step, 1e-15));
  // From row 0: 1 -> 0.5 + 1 = 1.5 -> 0.75 + 0 = 0.75 -> 0.375 + 2 = 2.375, against 3.
  const Rollouts three = PredictRollouts(model, set, 3);
  EXPECT_EQ(three.starts, (std::vector<long>{0}));
  EXPECT_TRUE(MatrixNear(three.predicted, Eigen::MatrixXd::Constant(1, 1, 2.375), 1e-15));
  EXPECT_TRUE(MatrixNear(three.target, Eigen::MatrixXd::Constant(1, 1, 3.0), 0.0));
  // Two steps from rows 0 and 1: 0.75 against 0; 1 -> 0.5 -> 2.25 against 3.
  const Rollouts two = PredictRollouts(model, set, 2);
  EXPECT_TRUE(MatrixNear(two.predicted, Eigen::Vector2d(0.75, 2.25), 1e-15));
  EXPECT_TRUE(MatrixNear(two.target, Eigen::Vector2d(0.0, 3.0), 0.0));
  // Errors 0.75 and -0.75 over targets 0 and 3 (variance 2.25).
  EXPECT_DOUBLE_EQ(NormalizedMse(two.predicted, two.target)[0], 0.5625 / 2.25);
}

TEST(Comparison, ColumnsAreFoundByName) {
  const FeatureModel model = HalfPlusAction();
  const TransitionSet other =
      MakeTransitionSet({"y"}, {"u"}, Eigen::MatrixXd::Zero(2, 2), Eigen::MatrixXd::Ones(2, 1));
  EXPECT_NE(ErrorOf([&] { PredictOneStep(model, other); }).find("'x'"), std::string::npos);
}

TEST(Comparison, ConstantInputsGoWithTheirTargets) {
  Eigen::MatrixXd Z(3, 3), Y(3, 2);
  Z << 1, 5, 0.1,  //
      2, 5, 0.2,   //
      3, 5, 0.3;
  Y << 2, 5,  //
      3, 5,   //
      4, 5;
  const TransitionSet set = MakeTransitionSet({"a", "c"}, {"u"}, Z, Y);
  std::vector<std::string> dropped;
  const TransitionSet kept = WithoutConstantInputs(set, set, 1e-9, &dropped);
  EXPECT_EQ(dropped, (std::vector<std::string>{"c"}));
  EXPECT_EQ(kept.state, (std::vector<std::string>{"a"}));
  EXPECT_EQ(kept.Z.cols(), 2);
  EXPECT_TRUE(MatrixNear(kept.Y, Eigen::Vector3d(2, 3, 4), 0.0));
}

TEST(Comparison, ClassesFitAndReportTheirCost) {
  // x_{t+1} = 0.5 x_t + u_t exactly, u alternating: degree 1 recovers it.
  const int n = 120;
  Eigen::MatrixXd Z(n, 2), Y(n, 1);
  double x = 0.3;
  for (int i = 0; i < n; ++i) {
    const double u = std::sin(0.7 * i);
    Z.row(i) << x, u;
    x = 0.5 * x + u;
    Y(i, 0) = x;
  }
  const TransitionSet set = MakeTransitionSet({"x"}, {"u"}, Z, Y);
  ModelClass linear;
  linear.name = "linear";
  linear.fit.degree = 1;
  linear.fit.criterion = Criterion::kOls;
  const FittedClass fitted = FitModelClass(linear, set, 1);
  EXPECT_LT(NormalizedMse(PredictOneStep(*fitted.model, set), set.Y)[0], 1e-20);
  EXPECT_EQ(fitted.parameters, 3);  // two coefficients and the intercept
  EXPECT_EQ(fitted.updates, 0);
  ModelClass lwpr;
  lwpr.name = "lwpr";
  lwpr.learner = ModelClass::Learner::kLwpr;
  lwpr.lwpr_epochs = 2;
  const FittedClass local = FitModelClass(lwpr, set, 1);
  EXPECT_EQ(local.updates, 2 * n);
  EXPECT_GE(local.parameters, 1);
  EXPECT_STREQ(local.model->kind(), "lwpr");
  const CallTimes times = MeasureCallTimes(*local.model, set, 10);
  EXPECT_GT(times.predict_jacobian_us, 0.0);
  lwpr.lwpr_epochs = 0;
  EXPECT_NE(ErrorOf([&] { FitModelClass(lwpr, set, 1); }), "");
}

}  // namespace
}  // namespace cml
