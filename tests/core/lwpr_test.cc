// LWPR: the algorithm's own benchmark (the 2-D cross, the reference library's protocol
// test_lwpr_2D.m), the analytic Jacobian and the confidence bound, bad input.
#include "cml/lwpr.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "cml/error.h"
#include "test_util.h"

namespace cml {
namespace {

using ::cml::testing::ErrorOf;
using ::cml::testing::MatrixNear;
using Eigen::MatrixXd;
using Eigen::VectorXd;

double Cross(double x1, double x2) {
  return std::max({std::exp(-10 * x1 * x1), std::exp(-50 * x2 * x2),
                   1.25 * std::exp(-5 * (x1 * x1 + x2 * x2))});
}

// 500 uniform points in [-1, 1]^2, noise N(0, 0.1^2).
void CrossData(std::uint64_t seed, MatrixXd& X, MatrixXd& Y) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  std::normal_distribution<double> noise(0.0, 0.1);
  X.resize(500, 2);
  Y.resize(500, 1);
  for (int t = 0; t < 500; ++t) {
    X(t, 0) = uniform(rng);
    X(t, 1) = uniform(rng);
    Y(t, 0) = Cross(X(t, 0), X(t, 1)) + noise(rng);
  }
}

// The reference protocol: full metric with meta learning, init_D = 25 I, init_alpha 250,
// w_gen 0.2, meta_rate 250, and pruning as in the reference code's default (off).
LwprOptions CrossOptions() {
  LwprOptions o;
  o.init_D = MatrixXd::Constant(1, 1, 25.0);
  o.init_alpha = MatrixXd::Constant(1, 1, 250.0);
  o.w_gen = 0.2;
  o.w_prune = 1.0;
  o.diag_only = false;
  o.meta = true;
  o.meta_rate = 250;
  return o;
}

LwprModel CrossModel(const Lwpr& lwpr) {
  return LwprModel({{"x1", "x2"}, {}, {}, {"y"}, {}, {}, {}}, lwpr);
}

// nMSE on the noise-free 41 x 41 grid (step 0.05).
double GridNmse(const LwprModel& model) {
  const auto ws = model.MakeWorkspace();
  VectorXd y(1);
  std::vector<double> truth, pred;
  for (int i = 0; i <= 40; ++i) {
    for (int j = 0; j <= 40; ++j) {
      const double x1 = -1 + 0.05 * i, x2 = -1 + 0.05 * j;
      model.Predict(Eigen::Vector2d(x1, x2), VectorXd(0), y, *ws);
      truth.push_back(Cross(x1, x2));
      pred.push_back(y[0]);
    }
  }
  double mean = 0, var = 0, mse = 0;
  for (double v : truth) mean += v / truth.size();
  for (size_t t = 0; t < truth.size(); ++t) {
    var += (truth[t] - mean) * (truth[t] - mean) / truth.size();
    mse += (truth[t] - pred[t]) * (truth[t] - pred[t]) / truth.size();
  }
  return mse / var;
}

// The reference library reaches test nMSE 0.037 to 0.039 with 41 to 44 fields on this
// protocol (3 seeds, measured on this machine, ../shared/lwpr-notes.md): within 25 %.
TEST(Lwpr, CrossMatchesTheReferenceLibrary) {
  for (const std::uint64_t seed : {1, 2, 3}) {
    MatrixXd X, Y;
    CrossData(seed, X, Y);
    Lwpr lwpr(2, 1, CrossOptions());
    const LwprFitSummary summary = lwpr.Fit(X, Y, 20, seed);
    const double nmse = GridNmse(CrossModel(lwpr));
    EXPECT_GT(nmse, 0.75 * 0.037) << seed;
    EXPECT_LT(nmse, 1.25 * 0.039) << seed;
    EXPECT_GE(summary.fields[0], 0.75 * 41) << seed;
    EXPECT_LE(summary.fields[0], 1.25 * 44) << seed;
    EXPECT_EQ(summary.pruned[0], 0) << seed;  // w_prune 1: never
    EXPECT_EQ(summary.updates, 20 * 500);
    ASSERT_EQ(summary.train_nmse.size(), 20u);
    // Learning: the error made while learning falls from the first epoch to the last.
    EXPECT_LT(summary.train_nmse.back(), 0.5 * summary.train_nmse.front()) << seed;
  }
}

// Every part of two learners' states, exactly.
bool SameState(const Lwpr& a, const Lwpr& b) {
  if (a.num_outputs() != b.num_outputs()) return false;
  for (int i = 0; i < a.num_outputs(); ++i) {
    if (a.fields(i).size() != b.fields(i).size()) return false;
    for (size_t k = 0; k < a.fields(i).size(); ++k) {
      const LwprReceptiveField &f = a.fields(i)[k], &g = b.fields(i)[k];
      const auto same = [](const MatrixXd& x, const MatrixXd& y) {
        return x.rows() == y.rows() && x.cols() == y.cols() && (x.array() == y.array()).all();
      };
      if (!(same(f.c, g.c) && same(f.M, g.M) && same(f.D, g.D) && same(f.alpha, g.alpha) &&
            same(f.b, g.b) && same(f.h, g.h) && same(f.mean_x, g.mean_x) && same(f.U, g.U) &&
            same(f.P, g.P) && same(f.beta, g.beta) && same(f.SXresYres, g.SXresYres) &&
            same(f.SSs2, g.SSs2) && same(f.SSYres, g.SSYres) && same(f.SSXres, g.SSXres) &&
            same(f.H, g.H) && same(f.r, g.r) && same(f.sum_w, g.sum_w) &&
            same(f.sum_e_cv2, g.sum_e_cv2) && same(f.n_data, g.n_data) &&
            same(f.lambda, g.lambda) && f.beta0 == g.beta0 && f.sum_e2 == g.sum_e2 &&
            f.SSp == g.SSp && f.trustworthy == g.trustworthy)) {
        return false;
      }
    }
  }
  return true;
}

// The cross learned with inputs and outputs scaled by powers of two and norm_in, norm_out
// undoing the scales: the learner sees the same numbers, bit for bit.
TEST(Lwpr, NormalizationMakesScaledDataTheSameProblem) {
  MatrixXd X, Y;
  CrossData(4, X, Y);
  Lwpr plain(2, 1, CrossOptions());
  plain.Fit(X, Y, 5, 9);
  LwprOptions o = CrossOptions();
  o.norm_in = Eigen::Vector2d(2.0, 0.5);
  o.norm_out = VectorXd::Constant(1, 4.0);
  Lwpr scaled(2, 1, o);
  const MatrixXd Xs = X * Eigen::Vector2d(2.0, 0.5).asDiagonal();
  scaled.Fit(Xs, 4.0 * Y, 5, 9);
  EXPECT_TRUE(SameState(plain, scaled));
  // The scaled model predicts 4 y and its Jacobian is 4 dy/dx / norm_in.
  const LwprModel a({{"x1"}, {"x2"}, {}, {"y"}, {}, {}, {}}, plain);
  const LwprModel b({{"x1"}, {"x2"}, {}, {"y"}, {}, {}, {}}, scaled);
  const auto wa = a.MakeWorkspace(), wb = b.MakeWorkspace();
  VectorXd ya(1), yb(1);
  MatrixXd ja(1, 1), jb(1, 1);
  const VectorXd s = VectorXd::Constant(1, 0.3), act = VectorXd::Constant(1, -0.2);
  a.Predict(s, act, ya, *wa);
  b.Predict(2.0 * s, 0.5 * act, yb, *wb);
  EXPECT_EQ(yb[0], 4.0 * ya[0]);
  a.JacobianAction(s, act, ja, *wa);
  b.JacobianAction(2.0 * s, 0.5 * act, jb, *wb);
  EXPECT_NEAR(jb(0, 0), 4.0 * ja(0, 0) / 0.5, 1e-12 * std::abs(jb(0, 0)));
}

// The mixture's Jacobian (the activations' derivatives included) against central
// differences on a 9 x 9 grid of the learned cross, in the state and in the action.
TEST(Lwpr, JacobianOfTheMixtureMatchesCentralDifferences) {
  MatrixXd X, Y;
  CrossData(1, X, Y);
  Lwpr lwpr(2, 1, CrossOptions());
  lwpr.Fit(X, Y, 20, 1);
  const LwprModel model({{"x1"}, {"x2"}, {}, {"y"}, {}, {}, {}}, lwpr);
  const auto ws = model.MakeWorkspace();
  // Fields of width ~0.1 make the third derivative ~1e3: the O(h^2) error is ~1e-7.
  const double h = 1e-5, tol = 1e-6;
  VectorXd yp(1), ym(1);
  MatrixXd js(1, 1), ja(1, 1);
  for (int i = 0; i <= 8; ++i) {
    for (int j = 0; j <= 8; ++j) {
      const VectorXd s = VectorXd::Constant(1, -0.9 + 0.225 * i);
      const VectorXd a = VectorXd::Constant(1, -0.9 + 0.225 * j);
      model.JacobianState(s, a, js, *ws);
      model.JacobianAction(s, a, ja, *ws);
      model.Predict(s.array() + h, a, yp, *ws);
      model.Predict(s.array() - h, a, ym, *ws);
      EXPECT_NEAR(js(0, 0), (yp[0] - ym[0]) / (2 * h), tol * (1 + std::abs(js(0, 0))));
      model.Predict(s, a.array() + h, yp, *ws);
      model.Predict(s, a.array() - h, ym, *ws);
      EXPECT_NEAR(ja(0, 0), (yp[0] - ym[0]) / (2 * h), tol * (1 + std::abs(ja(0, 0))));
    }
  }
}

// The bound is about the noise where the data are, and infinite where no field reaches;
// the trust test and the activations agree with it.
TEST(Lwpr, ConfidenceBoundAndTrust) {
  MatrixXd X, Y;
  CrossData(2, X, Y);
  Lwpr lwpr(2, 1, CrossOptions());
  lwpr.Fit(X, Y, 20, 2);
  const LwprModel model =
      MakeLwprModel({{"x1"}, {"x2"}, {}, {"y"}, {}, {}, {}}, lwpr, X.leftCols(2), Y);
  const auto ws = model.MakeWorkspace();
  VectorXd bound(1), w(1);
  std::vector<double> inside;
  for (int i = 0; i <= 10; ++i) {
    for (int j = 0; j <= 10; ++j) {
      model.Confidence(VectorXd::Constant(1, -0.8 + 0.16 * i),
                       VectorXd::Constant(1, -0.8 + 0.16 * j), bound, *ws);
      inside.push_back(bound[0]);
    }
  }
  std::sort(inside.begin(), inside.end());
  EXPECT_GT(inside[inside.size() / 2], 0.02);
  EXPECT_LT(inside[inside.size() / 2], 0.2);
  EXPECT_LT(inside.back(), 1.0);
  const VectorXd far = VectorXd::Constant(1, 5.0);
  model.Confidence(far, far, bound, *ws);
  EXPECT_EQ(bound[0], std::numeric_limits<double>::infinity());
  model.MaxActivation(far, far, w, *ws);
  EXPECT_LT(w[0], 1e-6);
  // Inside the box: covered; the box comes from the data, the noise from the residuals
  // (the noise variance 0.01 plus the fit's error).
  const VectorXd zero = VectorXd::Zero(1);
  model.MaxActivation(zero, zero, w, *ws);
  EXPECT_GT(w[0], CrossOptions().w_gen);
  EXPECT_TRUE(model.Trusts(zero, zero, 0.0, *ws));
  EXPECT_FALSE(model.Trusts(far, zero, 10.0, *ws));  // in the widened box, but no field
  EXPECT_EQ(model.input_min()[0], X.col(0).minCoeff());
  EXPECT_GT(model.noise_covariance()(0, 0), 0.008);
  EXPECT_LT(model.noise_covariance()(0, 0), 0.015);
  // The extra queries check their arguments as the interface's do.
  EXPECT_THROW(model.Confidence(VectorXd::Zero(2), zero, bound, *ws), Error);
  VectorXd two(2);
  EXPECT_THROW(model.MaxActivation(zero, zero, two, *ws), Error);
  const LwprModel other = model;
  const auto foreign = other.MakeWorkspace();
  EXPECT_NE(ErrorOf([&] { model.Confidence(zero, zero, bound, *foreign); }).find("another model"),
            std::string::npos);
}

// One input (one projection per field) with the default parameters but init_D (25 gives
// three fields over the period and nMSE 0.04): diagonal metrics, no meta learning, pruning.
TEST(Lwpr, LearnsOneInputWithTheDefaults) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, 0.05);
  MatrixXd X(1000, 1), Y(1000, 1);
  for (int t = 0; t < 1000; ++t) {
    X(t, 0) = uniform(rng);
    Y(t, 0) = std::sin(2 * M_PI * X(t, 0)) + noise(rng);
  }
  LwprOptions o;
  o.init_D = MatrixXd::Constant(1, 1, 200.0);
  Lwpr lwpr(1, 1, o);
  lwpr.Fit(X, Y, 10, 5);
  const LwprModel model({{"x"}, {}, {}, {"y"}, {}, {}, {}}, lwpr);
  const auto ws = model.MakeWorkspace();
  double mse = 0;
  VectorXd y(1);
  for (int i = 0; i <= 100; ++i) {
    model.Predict(VectorXd::Constant(1, 0.01 * i), VectorXd(0), y, *ws);
    mse += std::pow(y[0] - std::sin(2 * M_PI * 0.01 * i), 2) / 101;
  }
  EXPECT_LT(mse / 0.5, 0.01);  // nMSE: the variance of sin over a period is 1/2
  for (const LwprReceptiveField& rf : lwpr.fields(0)) EXPECT_EQ(rf.num_projections(), 1);
}

// Of two fields that a sample activates more than w_prune, the one with the larger metric
// goes (the publications' and documentation's rule), or the wider one with prune_wider.
TEST(Lwpr, PruningRemovesTheSmallerOfTwoOverlappingFields) {
  LwprOptions o;
  o.update_D = false;
  o.init_D = MatrixXd::Constant(1, 1, 1.0);
  Lwpr seed(1, 1, o);
  seed.Update(VectorXd::Zero(1), VectorXd::Zero(1));
  LwprReceptiveField narrow = seed.fields(0)[0], wide = narrow;
  narrow.M(0, 0) = 5.0;
  wide.M(0, 0) = 3.0;
  wide.c[0] = 0.01;
  for (const bool wider : {false, true}) {
    o.prune_wider = wider;
    Lwpr lwpr(1, o, {{narrow, wide}});
    lwpr.Update(VectorXd::Constant(1, 0.005), VectorXd::Zero(1));
    ASSERT_EQ(lwpr.fields(0).size(), 1u);
    EXPECT_EQ(lwpr.fields(0)[0].M(0, 0), wider ? 5.0 : 3.0);
  }
}

// max_fields bounds the fields of all outputs together: at the bound, a sample that would
// make one is counted instead; a bound that is not reached changes nothing.
TEST(Lwpr, MaxFieldsBoundsTheFieldsOfAllOutputs) {
  MatrixXd X, Y;
  CrossData(3, X, Y);
  const MatrixXd Y2 = (MatrixXd(500, 2) << Y, -Y).finished();
  Lwpr free(2, 2, CrossOptions());
  const LwprFitSummary unbounded = free.Fit(X, Y2, 1, 3);
  ASSERT_GT(free.num_fields(), 20);
  EXPECT_EQ(unbounded.refused, std::vector<long>({0, 0}));

  LwprOptions o = CrossOptions();
  o.max_fields = 20;
  Lwpr bounded(2, 2, o);
  const LwprFitSummary summary = bounded.Fit(X, Y2, 1, 3);
  EXPECT_EQ(bounded.num_fields(), 20);
  EXPECT_GT(summary.refused[0] + summary.refused[1], 0);
  EXPECT_EQ(summary.refused[0], bounded.refused(0));
  EXPECT_EQ(summary.fields[0] + summary.fields[1], 20);

  o.max_fields = free.num_fields();
  Lwpr at_bound(2, 2, o);
  at_bound.Fit(X, Y2, 1, 3);
  EXPECT_TRUE(SameState(at_bound, free));
}

// Bad samples and bad parameters: a clear error, the learner unchanged.
TEST(Lwpr, BadInputIsAClearErrorAndChangesNothing) {
  MatrixXd X, Y;
  CrossData(3, X, Y);
  Lwpr lwpr(2, 1, CrossOptions());
  lwpr.Fit(X, Y, 2, 3);
  const Lwpr before = lwpr;
  EXPECT_EQ(ErrorOf([&] { lwpr.Update(VectorXd::Zero(3), VectorXd::Zero(1)); }),
            "lwpr update: expected 2 inputs and 1 targets, got 3 and 1");
  EXPECT_EQ(ErrorOf([&] { lwpr.Update(Eigen::Vector2d(0, std::nan("")), VectorXd::Zero(1)); }),
            "lwpr update: inputs and targets must be finite");
  MatrixXd bad = X;
  bad(499, 1) = std::numeric_limits<double>::infinity();
  EXPECT_EQ(ErrorOf([&] { lwpr.Fit(bad, Y, 1, 1); }),
            "lwpr fit: inputs and targets must be finite");
  EXPECT_NE(ErrorOf([&] { lwpr.Fit(X, Y.topRows(10), 1, 1); }).find("expected N x 2"),
            std::string::npos);
  EXPECT_EQ(ErrorOf([&] { lwpr.Fit(X, Y, 0, 1); }), "epochs: expected at least 1, got 0");
  EXPECT_TRUE(SameState(lwpr, before));

  // Parameters out of range.
  const auto error = [](auto change, int n = 2) {
    LwprOptions o;
    change(o);
    return ErrorOf([&] { Lwpr(n, 1, o); });
  };
  EXPECT_EQ(error([](LwprOptions& o) { o.w_gen = 1.5; }),
            "w_gen: expected a number in (0, 1), got 1.5");
  EXPECT_EQ(error([](LwprOptions& o) { o.w_gen = 0; }),
            "w_gen: expected a number in (0, 1), got 0");
  EXPECT_EQ(error([](LwprOptions& o) { o.w_prune = 0.05; }),
            "w_prune (above w_gen): expected a number in (0.1, 1], got 0.05");
  EXPECT_EQ(error([](LwprOptions& o) {
              o.diag_only = false;
              o.init_D = (MatrixXd(2, 2) << 1, 2, 2, 1).finished();
            }),
            "init_D: expected a positive definite matrix");
  EXPECT_EQ(error([](LwprOptions& o) { o.init_D = MatrixXd::Constant(1, 1, -1.0); }),
            "init_D: expected a positive definite matrix");
  EXPECT_EQ(error([](LwprOptions& o) { o.init_D = (MatrixXd(2, 2) << 2, 1, 1, 2).finished(); }),
            "init_D: expected a diagonal matrix with diag_only (or set diag_only=0)");
  EXPECT_EQ(error([](LwprOptions& o) { o.init_D = MatrixXd::Identity(3, 3); }),
            "init_D: expected 1x1 or 2x2, got 3x3");
  EXPECT_EQ(error([](LwprOptions& o) { o.init_alpha = MatrixXd::Constant(1, 1, 0.0); }),
            "init_alpha: expected positive numbers on and above the diagonal");
  EXPECT_EQ(error([](LwprOptions& o) { o.norm_in = VectorXd::Ones(3); }),
            "norm_in: expected 2 numbers, got 3");
  EXPECT_EQ(error([](LwprOptions& o) { o.norm_in = Eigen::Vector2d(1, 0); }),
            "norm_in: expected positive numbers");
  EXPECT_EQ(error([](LwprOptions& o) { o.penalty = std::nan(""); }),
            "penalty: expected a number >= 0, got nan");
  EXPECT_EQ(error([](LwprOptions& o) { o.cutoff = 1; }),
            "cutoff: expected a number in [0, 1), got 1");
  EXPECT_EQ(error([](LwprOptions& o) { o.init_lambda = 1.2; }),
            "init_lambda: expected a number in (0, 1], got 1.2");
  EXPECT_EQ(error([](LwprOptions& o) { o.max_fields = 0; }),
            "max_fields: expected at least 1, got 0");
  EXPECT_EQ(error([](LwprOptions&) {}, 0),
            "lwpr: expected at least one input and one output, got 0 and 1");
}

// A learner rebuilt from its state (as a model file holds it) learns on exactly as the
// original; the same seed gives the same learner, another seed another.
TEST(Lwpr, StateHoldsEverythingLearningNeeds) {
  MatrixXd X, Y;
  CrossData(5, X, Y);
  Lwpr a(2, 1, CrossOptions());
  a.Fit(X, Y, 3, 1);
  std::vector<std::vector<LwprReceptiveField>> fields = {a.fields(0)};
  Lwpr b(2, a.options(), fields);
  EXPECT_TRUE(SameState(a, b));
  a.Fit(X, Y, 3, 2);
  b.Fit(X, Y, 3, 2);
  EXPECT_TRUE(SameState(a, b));
  Lwpr c(2, 1, CrossOptions());
  c.Fit(X, Y, 3, 1);
  Lwpr d(2, 1, CrossOptions());
  d.Fit(X, Y, 3, 7);
  EXPECT_FALSE(SameState(c, d));

  // An inconsistent state is refused with the path of the part.
  fields[0][1].M(1, 0) = 0.5;
  EXPECT_EQ(ErrorOf([&] { Lwpr(2, a.options(), fields); }),
            "outputs[0].receptive_fields[1].M: expected an upper triangular matrix");
  fields = {a.fields(0)};
  fields[0][2].SSs2.resize(3);
  EXPECT_NE(ErrorOf([&] {
              Lwpr(2, a.options(), fields);
            }).find("outputs[0].receptive_fields[2].SSs2: expected"),
            std::string::npos);
  fields = {a.fields(0)};
  LwprOptions diag = a.options();
  diag.diag_only = true;
  diag.init_D = MatrixXd::Constant(1, 1, 25.0);
  EXPECT_EQ(ErrorOf([&] { Lwpr(2, diag, fields); }),
            "outputs[0].receptive_fields[0].M: expected a diagonal matrix with diag_only");
}

}  // namespace
}  // namespace cml
