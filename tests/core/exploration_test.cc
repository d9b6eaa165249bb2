// The safety filter and the predictive variance (exploration.h) on planted models: a known
// linear model whose every accepted action is checked by an independent rollout and by the
// true linear plant under bounded noise; the segment and the box ends; the options' refusals;
// h(z) against the regression formula on the design matrix.
#include "cml/exploration.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "cml/error.h"
#include "cml/feature_model.h"
#include "cml/statistics.h"
#include "test_util.h"

namespace cml {
namespace {

using testing::ErrorOf;

// A cart at 25 Hz: x' = x + 0.04 v, v' = 0.9 v + 0.1 u (+ 0.01 offset on v), noise sd 0.01 on
// both: the planted truth and the model.
constexpr double kDt = 0.04;
const Eigen::Matrix2d kA = (Eigen::Matrix2d() << 1.0, kDt, 0.0, 0.9).finished();
const Eigen::Vector2d kB(0.0, 0.1);
const Eigen::Vector2d kC(0.0, 0.01);
constexpr double kSd = 0.01;

FeatureModel CartModel(double sd = kSd) {
  FeatureModelData data;
  data.state = {"x", "v"};
  data.action = {"u"};
  data.degree = 1;
  // Features of poly:1 over [x, v, u]: x, v, u.
  for (int i = 0; i < 2; ++i) {
    OutputModel o;
    o.target = data.state[i];
    o.intercept = kC[i];
    o.coefficients = Eigen::Vector3d(kA(i, 0), kA(i, 1), kB[i]);
    data.outputs.push_back(o);
  }
  data.noise_covariance = sd * sd * Eigen::Matrix2d::Identity();
  return FeatureModel(data);
}

std::vector<SafeBound> CartBounds() {
  return {{0, -1.0, 1.0, "x", "test"}, {1, -2.0, 2.0, "v", "test"}};
}

// The test's own prediction: u for the first step, then the safe action 0; the band |A|^j
// carried, k sd added per step.
bool PredictedSafe(const Eigen::Vector2d& s0, double u, double k, int horizon) {
  Eigen::Vector2d s = s0, band = Eigen::Vector2d::Zero();
  for (int j = 0; j < horizon; ++j) {
    s = kA * s + kB * (j == 0 ? u : 0.0) + kC;
    band = kA.cwiseAbs() * band + Eigen::Vector2d::Constant(k * kSd);
    if (s[0] - band[0] < -1.0 || s[0] + band[0] > 1.0) return false;
    if (s[1] - band[1] < -2.0 || s[1] + band[1] > 2.0) return false;
  }
  return true;
}

TEST(SafetyFilter, NeverPassesAPredictedUnsafeActionOnAKnownLinearModel) {
  const FeatureModel model = CartModel();
  SafetyFilterOptions options;
  options.band = FilterBand::kInterval;  // the hard guarantee under bounded noise
  options.k_sd = 2.0;
  options.horizon = 5;
  const SafetyFilter filter(model, CartBounds(), options);
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  const Eigen::VectorXd safe = Eigen::VectorXd::Zero(1);
  const Eigen::VectorXd low = Eigen::VectorXd::Constant(1, -20.0);
  const Eigen::VectorXd high = Eigen::VectorXd::Constant(1, 20.0);
  Eigen::VectorXd out(1);
  int changed = 0, accepted = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    const Eigen::Vector2d s(0.99 * unit(rng), 1.9 * unit(rng));
    const Eigen::VectorXd proposed = Eigen::VectorXd::Constant(1, 20.0 * unit(rng));
    const FilterOutcome outcome = filter.Filter(s, proposed, safe, low, high, out);
    if (outcome == FilterOutcome::kUncertified || outcome == FilterOutcome::kLeastUnsafe) {
      // From inside the safe set the safe action, else the best recovery.
      const bool inside = std::abs(s[0]) <= 1.0 && std::abs(s[1]) <= 2.0;
      EXPECT_EQ(outcome == FilterOutcome::kUncertified, inside);
      if (inside) {
        EXPECT_EQ(out[0], 0.0);
      }
      // Nothing tried was safe: neither the proposal, the hold nor the steps toward the range's
      // ends.
      EXPECT_FALSE(PredictedSafe(s, proposed[0], 2.0, 5));
      for (const double u : {0.0, -5.0, -10.0, -15.0, -20.0, 5.0, 10.0, 15.0, 20.0}) {
        EXPECT_FALSE(PredictedSafe(s, u, 2.0, 5)) << u;
      }
      continue;
    }
    // Whatever the filter passes, the independent rollout predicts safe.
    ASSERT_TRUE(PredictedSafe(s, out[0], 2.0, 5)) << s.transpose() << " u " << out[0];
    EXPECT_EQ(filter.Safe(s, out, safe), true);
    ++accepted;
    if (outcome != FilterOutcome::kKept) ++changed;
    if (outcome == FilterOutcome::kKept) {
      EXPECT_EQ(out[0], proposed[0]);
    }
    // The true plant, its noise bounded by k sd per step, stays inside for the horizon.
    for (int run = 0; run < 5; ++run) {
      Eigen::Vector2d x = s;
      for (int j = 0; j < 5; ++j) {
        x = kA * x + kB * (j == 0 ? out[0] : 0.0) + kC +
            2.0 * kSd * Eigen::Vector2d(unit(rng), unit(rng));
        ASSERT_LE(std::abs(x[0]), 1.0);
        ASSERT_LE(std::abs(x[1]), 2.0);
      }
    }
  }
  // The draws exercise both sides.
  EXPECT_GT(changed, 100);
  EXPECT_GT(accepted, 1000);
}

// The Gaussian band (the default): k standard deviations of the predicted state, the
// covariance carried as A P A' + Sigma; every action passed is predicted safe by the test's own
// covariance rollout, and with it the band is narrower than the interval band.
TEST(SafetyFilter, GaussianBandIsKStandardDeviationsOfThePrediction) {
  const FeatureModel model = CartModel();
  SafetyFilterOptions options;
  options.horizon = 5;
  ASSERT_EQ(options.band, FilterBand::kGaussian);
  const SafetyFilter filter(model, CartBounds(), options);
  auto safe_by_covariance = [&](const Eigen::Vector2d& s0, double u) {
    Eigen::Vector2d s = s0;
    Eigen::Matrix2d p = Eigen::Matrix2d::Zero();
    for (int j = 0; j < 5; ++j) {
      s = kA * s + kB * (j == 0 ? u : 0.0) + kC;
      p = kA * p * kA.transpose() + kSd * kSd * Eigen::Matrix2d::Identity();
      const Eigen::Vector2d band = 2.0 * p.diagonal().cwiseSqrt();
      if (s[0] - band[0] < -1.0 || s[0] + band[0] > 1.0) return false;
      if (s[1] - band[1] < -2.0 || s[1] + band[1] > 2.0) return false;
    }
    return true;
  };
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  const Eigen::VectorXd safe = Eigen::VectorXd::Zero(1);
  const Eigen::VectorXd low = Eigen::VectorXd::Constant(1, -20.0);
  const Eigen::VectorXd high = Eigen::VectorXd::Constant(1, 20.0);
  Eigen::VectorXd out(1);
  int wider = 0;
  for (int trial = 0; trial < 1000; ++trial) {
    const Eigen::Vector2d s(0.99 * unit(rng), 1.9 * unit(rng));
    const FilterOutcome outcome =
        filter.Filter(s, Eigen::VectorXd::Constant(1, 20.0 * unit(rng)), safe, low, high, out);
    if (outcome == FilterOutcome::kUncertified) continue;
    ASSERT_TRUE(safe_by_covariance(s, out[0])) << s.transpose() << " u " << out[0];
    if (!PredictedSafe(s, out[0], 2.0, 5)) ++wider;
  }
  // Some actions the interval band refuses pass the Gaussian one.
  EXPECT_GT(wider, 0);
  EXPECT_EQ(ParseFilterBand("interval"), FilterBand::kInterval);
  EXPECT_EQ(ErrorOf([] { ParseFilterBand("box"); }),
            "safety_filter.band: expected gaussian or interval, got 'box'");
}

TEST(SafetyFilter, ShrinksAlongTheSegmentThenUsesTheRangesEnds) {
  const FeatureModel model = CartModel(0.0);
  SafetyFilterOptions options;
  options.k_sd = 0.0;
  options.horizon = 1;
  options.segment_points = 4;
  // One step: v' = 0.9 v + 0.1 u + 0.01 <= 2 at v = 0 needs u <= 19.9.
  const SafetyFilter filter(model, CartBounds(), options);
  const Eigen::VectorXd safe = Eigen::VectorXd::Zero(1);
  const Eigen::VectorXd low = Eigen::VectorXd::Constant(1, -40.0);
  const Eigen::VectorXd high = Eigen::VectorXd::Constant(1, 40.0);
  Eigen::VectorXd out(1);
  // 30 is unsafe, 22.5 too, 15 is the first safe point (lambda = 0.5).
  EXPECT_EQ(filter.Filter(Eigen::Vector2d(0, 0), Eigen::VectorXd::Constant(1, 30.0), safe, low,
                          high, out),
            FilterOutcome::kShrunk);
  EXPECT_DOUBLE_EQ(out[0], 15.0);
  // At v = 2.2 (already over) holding leaves v' = 1.99: the safe action.
  EXPECT_EQ(filter.Filter(Eigen::Vector2d(0, 2.2), Eigen::VectorXd::Constant(1, 10.0), safe, low,
                          high, out),
            FilterOutcome::kSafeAction);
  EXPECT_EQ(out[0], 0.0);
  // At v = 2.3 only braking brings it back: toward the range's lower end, -10 the safe step
  // nearest the proposal.
  EXPECT_EQ(filter.Filter(Eigen::Vector2d(0, 2.3), Eigen::VectorXd::Constant(1, 10.0), safe, low,
                          high, out),
            FilterOutcome::kBoxEnd);
  EXPECT_EQ(out[0], -10.0);
  // Inside the bounds but uncertifiable (v = 1.99 at x = 0.999: x leaves whatever u): the
  // safe action.
  EXPECT_EQ(filter.Filter(Eigen::Vector2d(0.999, 1.99), Eigen::VectorXd::Constant(1, 10.0), safe,
                          low, high, out),
            FilterOutcome::kUncertified);
  EXPECT_EQ(out[0], 0.0);
  // At v = 8 nothing can: the least unsafe of what was tried (the lower end).
  EXPECT_EQ(filter.Filter(Eigen::Vector2d(0, 8.0), Eigen::VectorXd::Constant(1, 10.0), safe, low,
                          high, out),
            FilterOutcome::kLeastUnsafe);
  EXPECT_EQ(out[0], -40.0);
  EXPECT_STREQ(ToString(FilterOutcome::kBoxEnd), "box_end");
}

TEST(SafetyFilter, RefusesBadOptionsAndBounds) {
  const FeatureModel model = CartModel();
  SafetyFilterOptions bad;
  bad.k_sd = -1.0;
  EXPECT_NE(
      ErrorOf([&] { const SafetyFilter f(model, CartBounds(), bad); }).find("safety_filter.k_sd"),
      std::string::npos);
  bad.k_sd = std::nan("");
  EXPECT_NE(ErrorOf([&] { bad.Validate(); }).find("safety_filter.k_sd: expected"),
            std::string::npos);
  bad = {};
  bad.action_steps = 6;
  EXPECT_NE(ErrorOf([&] { bad.Validate(); }).find("safety_filter.action_steps: expected 1 to"),
            std::string::npos);
  bad = {};
  bad.horizon = 0;
  EXPECT_NE(ErrorOf([&] { bad.Validate(); }).find("safety_filter.horizon: expected 1 to 50"),
            std::string::npos);
  std::vector<SafeBound> bounds = CartBounds();
  bounds[0].state = 2;
  EXPECT_NE(ErrorOf([&] { const SafetyFilter f(model, bounds, {}); }).find("bound on 'x'"),
            std::string::npos);
  bounds = CartBounds();
  bounds[1].min = 3.0;
  EXPECT_NE(ErrorOf([&] { const SafetyFilter f(model, bounds, {}); }).find("expected min <= max"),
            std::string::npos);
}

TEST(SafetyFilter, RefusesAModelWhoseOutputsAreNotItsStates) {
  FeatureModelData data;
  data.state = {"x", "v"};
  data.action = {"u"};
  data.degree = 1;
  OutputModel o;
  o.target = "x";
  o.coefficients = Eigen::Vector3d(1, 0, 0);
  data.outputs = {o};
  const FeatureModel model(data);
  EXPECT_NE(ErrorOf([&] {
              const SafetyFilter f(model, CartBounds(), {});
            }).find("expected a model whose outputs are its states"),
            std::string::npos);
}

// h(z) = 1/N + (psi - mean)' Sxx^-1 (psi - mean), from the design matrix directly.
TEST(PredictiveVariance, IsTheLeverageOfTheRegressionWithIntercept) {
  const Basis basis({"a", "b"}, 2);  // a, b, a^2, a*b, b^2
  std::mt19937_64 rng(3);
  std::normal_distribution<double> normal(0.0, 1.0);
  const int n = 200;
  Eigen::MatrixXd psi(n, basis.num_features());
  Eigen::MatrixXd y(n, 1);
  for (int r = 0; r < n; ++r) {
    const Eigen::Vector2d z(normal(rng), 0.5 * normal(rng));
    Eigen::VectorXd row(basis.num_features());
    basis.Evaluate(z, row);
    psi.row(r) = row.transpose();
    y(r, 0) = normal(rng);
  }
  SufficientStatistics stats(basis.num_features(), 1);
  stats.AddRows(psi, y);
  PredictiveVariance variance(basis);
  EXPECT_TRUE(std::isinf(variance.Leverage(Eigen::Vector2d(0, 0))));
  variance.Update(stats);
  ASSERT_TRUE(variance.ready());
  const Eigen::RowVectorXd mean = psi.colwise().mean();
  const Eigen::MatrixXd centred = psi.rowwise() - mean;
  const Eigen::MatrixXd gram = centred.transpose() * centred;
  for (const Eigen::Vector2d& z :
       {Eigen::Vector2d(0, 0), Eigen::Vector2d(1, -1), Eigen::Vector2d(3, 2)}) {
    Eigen::VectorXd row(basis.num_features());
    basis.Evaluate(z, row);
    const Eigen::VectorXd u = row - mean.transpose();
    const double expected = 1.0 / n + u.dot(gram.ldlt().solve(u));
    // The ridge of 1e-8 on unit-diagonal columns changes h by about that relative amount.
    EXPECT_NEAR(variance.Leverage(z), expected, 1e-6 * expected) << z.transpose();
  }
  // Far from the data is more uncertain than at its centre.
  EXPECT_GT(variance.Leverage(Eigen::Vector2d(3, 2)), variance.Leverage(Eigen::Vector2d(0, 0)));
  SufficientStatistics other(3, 1);
  EXPECT_NE(ErrorOf([&] { variance.Update(other); }).find("expected statistics of 5 features"),
            std::string::npos);
}

}  // namespace
}  // namespace cml
