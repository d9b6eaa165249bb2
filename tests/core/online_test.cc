// Weighted statistics and fits, statistics that forget, and the online learner on one thread
// (the threaded hand-over: online_thread_test.cc).
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "allocation_counter.h"
#include "cml/controller.h"
#include "cml/error.h"
#include "cml/fit.h"
#include "cml/online_learner.h"
#include "cml/online_statistics.h"
#include "cml/statistics.h"
#include "online_test_util.h"
#include "test_util.h"

namespace cml {

// What the tests need of the learner's insides: its statistics' lock (to stand in for the
// worker's snapshot) and its queue.
class OnlineLearnerTestPeer {
 public:
  static std::mutex& StatisticsLock(OnlineLearner& l) { return l.stats_mutex_; }
  static int Queued(const OnlineLearner& l) { return l.queued_; }
};

namespace {

using ::cml::testing::ErrorOf;
using ::cml::testing::kOnlineAction;
using ::cml::testing::kOnlineState;
using ::cml::testing::kOnlineTargets;
using ::cml::testing::MatrixNear;
using ::cml::testing::PlantedRows;
using Eigen::MatrixXd;
using Eigen::VectorXd;

// Statistics built by different routes (blocks against rows, a merge of blocks) agree to a
// few rounding errors of their largest entries; O(1) data here.
constexpr double kRoundOff = 1e-11;
// Fits from such statistics: the lasso path multiplies their rounding by the conditioning
// of the active Gram (about 10 for these designs) at every knot.
constexpr double kFitRoundOff = 1e-9;

// ||a - b|| small relative to the entries of a.
::testing::AssertionResult Close(const MatrixXd& a, const MatrixXd& b, double relative) {
  const double scale = std::max(1.0, a.cwiseAbs().maxCoeff());
  return MatrixNear(a, b, relative * scale);
}

::testing::AssertionResult SameStatistics(const SufficientStatistics& a,
                                          const SufficientStatistics& b, double relative) {
  if (a.count() != b.count()) {
    return ::testing::AssertionFailure() << "rows " << a.count() << " vs " << b.count();
  }
  if (std::abs(a.weight() - b.weight()) > relative * std::max(1.0, a.weight())) {
    return ::testing::AssertionFailure() << "weight " << a.weight() << " vs " << b.weight();
  }
  for (const auto& [x, y] : {std::pair{&a.mean_x(), &b.mean_x()}, {&a.mean_y(), &b.mean_y()}}) {
    if (auto r = Close(*x, *y, relative); !r) return r;
  }
  for (const auto& [x, y] :
       {std::pair{&a.sxx(), &b.sxx()}, {&a.sxy(), &b.sxy()}, {&a.syy(), &b.syy()}}) {
    if (auto r = Close(*x, *y, relative); !r) return r;
  }
  return ::testing::AssertionSuccess();
}

// Two models with the same support and, to round-off, the same numbers.
void ExpectSameModel(const FeatureModel& a, const FeatureModel& b, double relative) {
  ASSERT_EQ(a.data().outputs.size(), b.data().outputs.size());
  for (size_t i = 0; i < a.data().outputs.size(); ++i) {
    const OutputModel& x = a.data().outputs[i];
    const OutputModel& y = b.data().outputs[i];
    EXPECT_EQ(x.selected, y.selected) << x.target;
    EXPECT_TRUE(Close(x.coefficients, y.coefficients, relative)) << x.target;
    EXPECT_NEAR(x.intercept, y.intercept, relative * std::max(1.0, std::abs(x.intercept)));
  }
  EXPECT_TRUE(Close(a.data().noise_covariance, b.data().noise_covariance, relative));
  EXPECT_TRUE(Close(a.data().input_min, b.data().input_min, 0.0));
  EXPECT_TRUE(Close(a.data().input_max, b.data().input_max, 0.0));
}

FitOptions OnlineFit() { return OnlineLearnerOptions{}.fit; }

int FeatureIndex(const FeatureModel& model, const std::string& name) {
  const std::vector<std::string> names = model.basis().feature_names();
  return static_cast<int>(std::find(names.begin(), names.end(), name) - names.begin());
}

// Features of the rows as the learner computes them: psi(z) and y (next mode).
void Features(const ModelBuilder& builder, const MatrixXd& Z, const MatrixXd& Y, MatrixXd& X,
              MatrixXd& T) {
  X.resize(Z.rows(), builder.num_features());
  T.resize(Y.rows(), Y.cols());
  VectorXd psi(builder.num_features()), t(Y.cols());
  for (Eigen::Index r = 0; r < Z.rows(); ++r) {
    builder.Transform(Z.row(r).transpose(), Y.row(r).transpose(), psi, t);
    X.row(r) = psi.transpose();
    T.row(r) = t.transpose();
  }
}

// --- Weighted statistics ---------------------------------------------------------------

TEST(WeightedStatistics, IntegerWeightsEqualRepeatedRows) {
  std::mt19937 rng(1);
  MatrixXd Z, Y;
  PlantedRows(40, rng, 0.5, Z, Y);
  VectorXd w(40);
  MatrixXd Zr(0, 3), Yr(0, 2);
  for (int i = 0; i < 40; ++i) {
    w[i] = i % 4;  // 0, 1, 2, 3: a row of weight 0 is no row
    for (int c = 0; c < w[i]; ++c) {
      Zr.conservativeResize(Zr.rows() + 1, 3);
      Yr.conservativeResize(Yr.rows() + 1, 2);
      Zr.bottomRows(1) = Z.row(i);
      Yr.bottomRows(1) = Y.row(i);
    }
  }
  SufficientStatistics weighted(3, 2), repeated(3, 2);
  weighted.AddRows(Z.topRows(17), Y.topRows(17), w.head(17));
  weighted.AddRows(Z.bottomRows(23), Y.bottomRows(23), w.tail(23));
  repeated.AddRows(Zr, Yr);
  EXPECT_EQ(weighted.count(), 30);  // the rows of weight > 0
  EXPECT_EQ(weighted.weight(), 60.0);
  EXPECT_EQ(repeated.weight(), 60.0);
  EXPECT_TRUE(Close(weighted.mean_x(), repeated.mean_x(), kRoundOff));
  EXPECT_TRUE(Close(weighted.sxx(), repeated.sxx(), kRoundOff));
  EXPECT_TRUE(Close(weighted.sxy(), repeated.sxy(), kRoundOff));
  EXPECT_TRUE(Close(weighted.syy(), repeated.syy(), kRoundOff));
  EXPECT_TRUE(MatrixNear(weighted.sxx(), weighted.sxx().transpose(), 0.0));
}

TEST(WeightedStatistics, RowsOneByOneEqualBlocksAndScaleScalesTheWeights) {
  std::mt19937 rng(2);
  MatrixXd Z, Y;
  PlantedRows(50, rng, 0.5, Z, Y);
  Z.array() += 1e4;  // an offset that raw sums of squares would lose digits to
  VectorXd w = VectorXd::LinSpaced(50, 0.1, 2.0);
  SufficientStatistics rows(3, 2), block(3, 2);
  for (int i = 0; i < 50; ++i) rows.AddRow(Z.row(i).transpose(), Y.row(i).transpose(), w[i]);
  block.AddRows(Z, Y, w);
  EXPECT_TRUE(SameStatistics(rows, block, kRoundOff));
  // Scaling every weight by c: the means stay, the weight and products scale by c.
  SufficientStatistics scaled = rows;
  scaled.Scale(0.25);
  EXPECT_EQ(scaled.count(), rows.count());
  EXPECT_DOUBLE_EQ(scaled.weight(), 0.25 * rows.weight());
  EXPECT_TRUE(MatrixNear(scaled.mean_x(), rows.mean_x(), 0.0));
  EXPECT_TRUE(Close(scaled.sxx(), 0.25 * rows.sxx(), 1e-15));
  // ... which is what weights w / 4 give
  SufficientStatistics quarter(3, 2);
  quarter.AddRows(Z, Y, w / 4.0);
  EXPECT_TRUE(SameStatistics(scaled, quarter, kRoundOff));
  // Clear: no rows, sizes kept
  scaled.Clear();
  EXPECT_EQ(scaled.count(), 0);
  EXPECT_EQ(scaled.weight(), 0.0);
  EXPECT_EQ(scaled.sxx().rows(), 3);
  EXPECT_EQ(scaled.sxx().norm(), 0.0);
}

TEST(WeightedStatistics, BadWeightsAreRefused) {
  SufficientStatistics s(2, 1);
  const MatrixXd X = MatrixXd::Ones(3, 2), Y = MatrixXd::Ones(3, 1);
  EXPECT_NE(ErrorOf([&] { s.AddRows(X, Y, VectorXd::Ones(2)); }).find("one weight per row"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { s.AddRows(X, Y, VectorXd::Constant(3, -1.0)); }).find("weights >= 0"),
            std::string::npos);
  VectorXd nan = VectorXd::Ones(3);
  nan[1] = std::nan("");
  EXPECT_THROW(s.AddRows(X, Y, nan), Error);
  s.AddRows(X, Y, VectorXd::Zero(3));  // all weight 0: nothing
  EXPECT_EQ(s.count(), 0);
}

// --- Weighted fits: N is the sum of the weights ----------------------------------------

TEST(WeightedFit, IntegerWeightsFitAsRepeatedRows) {
  std::mt19937 rng(3);
  MatrixXd Z, Y;
  PlantedRows(120, rng, 0.5, Z, Y);
  VectorXd w(120);
  std::vector<int> order;
  for (int i = 0; i < 120; ++i) {
    w[i] = 1 + i % 3;
    for (int c = 0; c < w[i]; ++c) order.push_back(i);
  }
  MatrixXd Zr(static_cast<Eigen::Index>(order.size()), 3), Yr(Zr.rows(), 2);
  for (size_t r = 0; r < order.size(); ++r) {
    Zr.row(static_cast<Eigen::Index>(r)) = Z.row(order[r]);
    Yr.row(static_cast<Eigen::Index>(r)) = Y.row(order[r]);
  }
  for (const Criterion criterion : {Criterion::kBic, Criterion::kAicFixedVariance}) {
    FitOptions options;
    options.criterion = criterion;
    ModelBuilder weighted(kOnlineState, kOnlineAction, kOnlineTargets, options);
    ModelBuilder repeated(kOnlineState, kOnlineAction, kOnlineTargets, options);
    weighted.AddRows(Z, Y, w);
    repeated.AddRows(Zr, Yr);
    FitSummary sw, sr;
    const FeatureModel mw = weighted.Fit(&sw);
    const FeatureModel mr = repeated.Fit(&sr);
    ExpectSameModel(mw, mr, kFitRoundOff);
    EXPECT_EQ(sw.samples, 120);  // rows
    EXPECT_EQ(sr.samples, 240);
    for (size_t i = 0; i < sw.outputs.size(); ++i) {
      // The criterion with N = 240, the sum of the weights, and the lasso's alpha on N
      EXPECT_NEAR(sw.outputs[i].criterion_value, sr.outputs[i].criterion_value,
                  kFitRoundOff * std::abs(sr.outputs[i].criterion_value));
      EXPECT_NEAR(sw.outputs[i].alpha, sr.outputs[i].alpha, kFitRoundOff);
      EXPECT_NEAR(sw.outputs[i].rss, sr.outputs[i].rss, kFitRoundOff * sr.outputs[i].rss);
      EXPECT_EQ(sw.outputs[i].knots, sr.outputs[i].knots);
    }
  }
  // Ridge: GCV's N is the sum of the weights too
  FitOptions ridge;
  ridge.method = FitMethod::kRidge;
  ModelBuilder weighted(kOnlineState, kOnlineAction, kOnlineTargets, ridge);
  ModelBuilder repeated(kOnlineState, kOnlineAction, kOnlineTargets, ridge);
  weighted.AddRows(Z, Y, w);
  repeated.AddRows(Zr, Yr);
  FitSummary sw, sr;
  ExpectSameModel(weighted.Fit(&sw), repeated.Fit(&sr), 1e-7);
  for (size_t i = 0; i < sw.outputs.size(); ++i) {
    // GCV at its minimum to round-off; the penalty there, flat as the curve is, to 1e-4
    EXPECT_NEAR(sw.outputs[i].criterion_value, sr.outputs[i].criterion_value,
                1e-9 * sr.outputs[i].criterion_value);
    EXPECT_NEAR(sw.outputs[i].alpha, sr.outputs[i].alpha, 1e-4 * sr.outputs[i].alpha);
  }
}

TEST(WeightedFit, TheCriterionsNIsTheSumOfTheWeights) {
  std::mt19937 rng(4);
  MatrixXd Z, Y;
  PlantedRows(150, rng, 0.5, Z, Y);
  std::uniform_real_distribution<double> spread(0.2, 1.5);
  VectorXd w(150);
  for (int i = 0; i < 150; ++i) w[i] = spread(rng);
  const double n = w.sum();
  ModelBuilder builder(kOnlineState, kOnlineAction, kOnlineTargets);
  builder.AddRows(Z, Y, w);
  FitSummary summary;
  const FeatureModel model = builder.Fit(&summary);
  for (size_t i = 0; i < summary.outputs.size(); ++i) {
    const OutputFit& out = summary.outputs[i];
    const auto df = static_cast<double>(model.data().outputs[i].selected.size());
    const double bic = n * std::log(out.rss / n) + df * std::log(n);
    EXPECT_NEAR(out.criterion_value, bic, 1e-9 * std::abs(bic)) << out.target;
    // ... and not the row count's
    const double rows = 150.0;
    EXPECT_GT(
        std::abs(out.criterion_value - (rows * std::log(out.rss / rows) + df * std::log(rows))),
        1.0);
  }
  // Noise covariance: the weighted mean of the squared residuals, RSS / N
  EXPECT_NEAR(model.data().noise_covariance(1, 1), summary.outputs[1].rss / n,
              1e-12 + 1e-9 * summary.outputs[1].rss / n);
}

TEST(WeightedFit, WeightsSummingBelowTheFeatureCountAreTooFew) {
  std::mt19937 rng(5);
  MatrixXd Z, Y;
  PlantedRows(40, rng, 0.5, Z, Y);
  ModelBuilder builder(kOnlineState, kOnlineAction, kOnlineTargets);
  builder.AddRows(Z, Y, VectorXd::Constant(40, 0.2));  // 40 rows, N = 8 < 10
  const std::string error = ErrorOf([&] { builder.Fit(); });
  EXPECT_NE(error.find("sum to 8"), std::string::npos) << error;
  EXPECT_NE(error.find("at least 10"), std::string::npos) << error;
  EXPECT_NE(ErrorOf([&] { builder.AddRows(Z, Y, VectorXd::Ones(3)); }).find("one weight per row"),
            std::string::npos);
}

// --- Statistics that forget ------------------------------------------------------------

MemoryOptions Forgetting(double seconds, double dt = 0.04) {
  MemoryOptions m;
  m.kind = MemoryKind::kForgetting;
  m.sample_period = dt;
  m.forgetting_s = seconds;
  return m;
}

MemoryOptions Window(double seconds, int blocks, double dt = 0.04) {
  MemoryOptions m;
  m.kind = MemoryKind::kWindow;
  m.sample_period = dt;
  m.window_s = seconds;
  m.window_blocks = blocks;
  return m;
}

TEST(OnlineStatistics, ForgettingEqualsTheBatchOfExponentiallyWeightedRows) {
  std::mt19937 rng(6);
  MatrixXd Z, Y;
  PlantedRows(300, rng, 0.5, Z, Y);
  const MemoryOptions memory = Forgetting(2.0);  // 50 samples at 25 Hz
  const double lambda = std::exp(-0.04 / 2.0);
  EXPECT_DOUBLE_EQ(memory.forgetting_factor(), lambda);
  EXPECT_NEAR(memory.SettledWeight(), 2.0 / 0.04 + 0.5, 0.01);  // T / dt + 1/2
  ModelBuilder builder(kOnlineState, kOnlineAction, kOnlineTargets, OnlineFit());
  MatrixXd X, T;
  Features(builder, Z, Y, X, T);
  OnlineStatistics online(3, builder.num_features(), 2, memory);
  SufficientStatistics snapshot(0, 0);
  VectorXd lo, hi;
  for (int t = 1; t <= 300; ++t) {
    online.Add(Z.row(t - 1).transpose(), X.row(t - 1).transpose(), T.row(t - 1).transpose());
    if (t % 37 != 0 && t != 300) continue;
    // Row i of t weighs lambda^(t - 1 - i)
    VectorXd w(t);
    for (int i = 0; i < t; ++i) w[i] = std::pow(lambda, t - 1 - i);
    SufficientStatistics batch(builder.num_features(), 2);
    batch.AddRows(X.topRows(t), T.topRows(t), w);
    online.Snapshot(snapshot, lo, hi);
    EXPECT_TRUE(SameStatistics(snapshot, batch, kRoundOff)) << t;
    EXPECT_EQ(online.samples_held(), t);
    EXPECT_TRUE(MatrixNear(lo, Z.topRows(t).colwise().minCoeff().transpose(), 0.0));
    EXPECT_TRUE(MatrixNear(hi, Z.topRows(t).colwise().maxCoeff().transpose(), 0.0));
  }
  // The weight: (1 - lambda^300) / (1 - lambda), near its settled 1 / (1 - lambda)
  EXPECT_NEAR(snapshot.weight(), (1.0 - std::pow(lambda, 300)) / (1.0 - lambda), 1e-9);
  EXPECT_NEAR(snapshot.weight(), memory.SettledWeight(), 0.2);
}

TEST(OnlineStatistics, TheWindowHoldsTheNewestRowsAndEqualsTheirBatch) {
  std::mt19937 rng(7);
  MatrixXd Z, Y;
  PlantedRows(60, rng, 0.5, Z, Y);
  // 4 blocks of 3 samples: 0.48 s at 25 Hz
  const MemoryOptions memory = Window(0.48, 4);
  EXPECT_EQ(memory.block_rows(), 3);
  EXPECT_EQ(memory.SettledWeight(), 10.0);
  ModelBuilder builder(kOnlineState, kOnlineAction, kOnlineTargets, OnlineFit());
  MatrixXd X, T;
  Features(builder, Z, Y, X, T);
  OnlineStatistics online(3, builder.num_features(), 2, memory);
  SufficientStatistics snapshot(0, 0);
  VectorXd lo, hi;
  for (int t = 1; t <= 60; ++t) {
    online.Add(Z.row(t - 1).transpose(), X.row(t - 1).transpose(), T.row(t - 1).transpose());
    // Every sample up to 12, then the 3 full blocks before the one being filled and its
    // 1 to 3 samples: 10, 11, 12, 10, 11, 12, ...
    const int held = t <= 12 ? t : 10 + (t - 1) % 3;
    ASSERT_EQ(online.samples_held(), held) << t;
    SufficientStatistics batch(builder.num_features(), 2);
    batch.AddRows(X.middleRows(t - held, held), T.middleRows(t - held, held));
    online.Snapshot(snapshot, lo, hi);
    EXPECT_TRUE(SameStatistics(snapshot, batch, kRoundOff)) << t;
    EXPECT_TRUE(MatrixNear(lo, Z.middleRows(t - held, held).colwise().minCoeff().transpose(), 0.0));
    EXPECT_TRUE(MatrixNear(hi, Z.middleRows(t - held, held).colwise().maxCoeff().transpose(), 0.0));
  }
}

TEST(OnlineStatistics, APriorIsRowsBeforeTheFirstSample) {
  std::mt19937 rng(8);
  MatrixXd Zp, Yp, Z, Y;
  PlantedRows(80, rng, 0.2, Zp, Yp);
  PlantedRows(40, rng, 0.5, Z, Y);
  ModelBuilder builder(kOnlineState, kOnlineAction, kOnlineTargets, OnlineFit());
  MatrixXd Xp, Tp, X, T;
  Features(builder, Zp, Yp, Xp, Tp);
  Features(builder, Z, Y, X, T);
  const int k = builder.num_features();
  OnlinePrior prior;
  prior.statistics = SufficientStatistics(k, 2);
  prior.statistics.AddRows(Xp, Tp);
  prior.input_min = Zp.colwise().minCoeff().transpose();
  prior.input_max = Zp.colwise().maxCoeff().transpose();
  prior.weight = 20.0;  // 80 rows worth 20 samples: each 1/4

  // Forgetting: the prior fades like the oldest rows
  const MemoryOptions memory = Forgetting(1.0);
  const double lambda = memory.forgetting_factor();
  OnlineStatistics forgetting(3, k, 2, memory, &prior);
  for (int t = 0; t < 40; ++t)
    forgetting.Add(Z.row(t).transpose(), X.row(t).transpose(), T.row(t).transpose());
  SufficientStatistics batch(k, 2), snapshot(0, 0);
  batch.AddRows(Xp, Tp, VectorXd::Constant(80, 0.25 * std::pow(lambda, 40)));
  VectorXd w(40);
  for (int i = 0; i < 40; ++i) w[i] = std::pow(lambda, 39 - i);
  batch.AddRows(X, T, w);
  VectorXd lo, hi;
  forgetting.Snapshot(snapshot, lo, hi);
  EXPECT_TRUE(SameStatistics(snapshot, batch, kRoundOff));
  EXPECT_TRUE(MatrixNear(lo, prior.input_min.cwiseMin(Z.colwise().minCoeff().transpose()), 0.0));

  // A window: the prior stays until the window first drops a block
  OnlineStatistics window(3, k, 2, Window(0.48, 4), &prior);
  for (int t = 1; t <= 13; ++t) {
    window.Add(Z.row(t - 1).transpose(), X.row(t - 1).transpose(), T.row(t - 1).transpose());
    window.Snapshot(snapshot, lo, hi);
    if (t <= 12) {
      EXPECT_EQ(snapshot.count(), 80 + t) << t;
      EXPECT_NEAR(snapshot.weight(), 20.0 + t, 1e-12);
      EXPECT_TRUE(MatrixNear(
          lo, prior.input_min.cwiseMin(Z.topRows(t).colwise().minCoeff().transpose()), 0.0));
    } else {
      EXPECT_EQ(snapshot.count(), 10);  // rows 4 to 13
      EXPECT_EQ(snapshot.weight(), 10.0);
      EXPECT_TRUE(MatrixNear(lo, Z.middleRows(3, 10).colwise().minCoeff().transpose(), 0.0));
    }
  }
}

TEST(OnlineStatistics, BadOptionsAndPriorsNameTheField) {
  const auto error = [](const MemoryOptions& m, const OnlinePrior* prior = nullptr) {
    return ErrorOf([&] { const OnlineStatistics statistics(3, 9, 2, m, prior); });
  };
  const auto names = [](const std::string& message, const std::string& field) {
    return message.rfind(field, 0) == 0;
  };
  for (const double bad : {0.0, -1.0, std::nan(""), HUGE_VAL}) {
    EXPECT_TRUE(names(error(Forgetting(bad)), "memory.forgetting_s: ")) << bad;
    EXPECT_TRUE(names(error(Window(bad, 4)), "memory.window_s: ")) << bad;
  }
  // A memory so short that lambda underflows, or so long that it rounds to 1
  EXPECT_NE(error(Forgetting(1e-5)).find("shorter than a sample"), std::string::npos);
  EXPECT_NE(error(Forgetting(1e17)).find("too long to forget"), std::string::npos);
  EXPECT_TRUE(names(error(Window(1.0, 1)), "memory.window_blocks: "));
  EXPECT_TRUE(names(error(Window(0.1, 4)), "memory.window_s: "));  // 2.5 samples, 4 blocks
  MemoryOptions dt = Forgetting(1.0, 0.0);
  EXPECT_TRUE(names(error(dt), "memory.sample_period: "));
  EXPECT_EQ(ErrorOf([] { ParseMemoryKind("forget"); }),
            "memory kind: expected one of all, forgetting, window, got 'forget'");

  OnlinePrior prior;
  prior.statistics = SufficientStatistics(8, 2);
  prior.input_min = prior.input_max = VectorXd::Zero(3);
  EXPECT_TRUE(names(error(Forgetting(1.0), &prior), "prior.statistics: expected statistics of 9"));
  prior.statistics = SufficientStatistics(9, 2);
  prior.input_min = VectorXd::Zero(2);
  EXPECT_TRUE(names(error(Forgetting(1.0), &prior), "prior.input_min, prior.input_max: "));
  prior.input_min = VectorXd::Zero(3);
  prior.weight = -1.0;
  EXPECT_TRUE(names(error(Forgetting(1.0), &prior), "prior.weight: "));
  prior.weight = 5.0;  // but no rows to weigh
  EXPECT_TRUE(names(error(Forgetting(1.0), &prior), "prior.weight: "));
}

// --- The learner on one thread ---------------------------------------------------------

OnlineLearnerOptions Inline(const MemoryOptions& memory, double refit_hz) {
  OnlineLearnerOptions o;
  o.memory = memory;
  o.refit_hz = refit_hz;
  o.threaded = false;
  return o;
}

TEST(OnlineLearner, ARefitEqualsTheBatchFitOnTheSameWeightedRows) {
  std::mt19937 rng(9);
  MatrixXd Z, Y;
  PlantedRows(400, rng, 0.5, Z, Y);
  // Forgetting: the batch fit of every row with weight lambda^age
  {
    OnlineLearner learner(kOnlineState, kOnlineAction, kOnlineTargets,
                          Inline(Forgetting(4.0), 1.0));
    for (int t = 0; t < 400; ++t) learner.AddSample(Z.row(t).transpose(), Y.row(t).transpose());
    const RefitRecord r = learner.RefitNow();
    ASSERT_TRUE(r.ok) << r.reason;
    ASSERT_TRUE(learner.Update());
    const double lambda = std::exp(-0.04 / 4.0);
    VectorXd w(400);
    for (int i = 0; i < 400; ++i) w[i] = std::pow(lambda, 399 - i);
    ModelBuilder batch(kOnlineState, kOnlineAction, kOnlineTargets, OnlineFit());
    batch.AddRows(Z, Y, w);
    ExpectSameModel(*learner.model(), batch.Fit(), kFitRoundOff);
    EXPECT_EQ(r.rows, 400);
    EXPECT_NEAR(r.weight, w.sum(), 1e-9);
    EXPECT_EQ(r.version, learner.version());
  }
  // A window: the batch fit of the rows it holds
  {
    OnlineLearner learner(kOnlineState, kOnlineAction, kOnlineTargets, Inline(Window(4.0, 5), 1.0));
    for (int t = 0; t < 377; ++t) learner.AddSample(Z.row(t).transpose(), Y.row(t).transpose());
    const RefitRecord r = learner.RefitNow();
    ASSERT_TRUE(r.ok) << r.reason;
    learner.Update();
    // 5 blocks of 20: 80 + 1 + 376 mod 20 = 97 rows
    EXPECT_EQ(r.samples_held, 97);
    ModelBuilder batch(kOnlineState, kOnlineAction, kOnlineTargets, OnlineFit());
    batch.AddRows(Z.middleRows(377 - 97, 97), Y.middleRows(377 - 97, 97));
    ExpectSameModel(*learner.model(), batch.Fit(), kFitRoundOff);
  }
}

TEST(OnlineLearner, RefitsAreDueEveryPeriodOfSampleTime) {
  std::mt19937 rng(10);
  MatrixXd Z, Y;
  PlantedRows(100, rng, 0.5, Z, Y);
  OnlineLearner learner(kOnlineState, kOnlineAction, kOnlineTargets, Inline(Forgetting(8.0), 5.0));
  EXPECT_EQ(learner.refit_period_samples(), 5);  // 25 Hz / 5 Hz
  for (int t = 0; t < 100; ++t) learner.AddSample(Z.row(t).transpose(), Y.row(t).transpose());
  const std::vector<RefitRecord> log = learner.Log();
  ASSERT_EQ(log.size(), 20u);
  long version = 0;
  for (size_t i = 0; i < log.size(); ++i) {
    EXPECT_EQ(log[i].attempt, static_cast<long>(i) + 1);
    EXPECT_EQ(log[i].samples, 5 * static_cast<long>(i + 1));
    EXPECT_LE(log[i].snapshot_s, log[i].started_s);
    EXPECT_LE(log[i].started_s, log[i].finished_s);
    EXPECT_DOUBLE_EQ(log[i].duration_s, log[i].finished_s - log[i].started_s);
    // The first refit (5 samples for 9 features) fails, and says why; the versions count the rest
    if (log[i].ok) {
      EXPECT_EQ(log[i].version, ++version);
    } else {
      EXPECT_EQ(log[i].version, 0);
      EXPECT_NE(log[i].reason.find("too few"), std::string::npos) << log[i].reason;
    }
  }
  EXPECT_FALSE(log[0].ok);
  EXPECT_TRUE(log.back().ok);
  EXPECT_TRUE(learner.Update());
  EXPECT_EQ(learner.version(), version);
}

TEST(OnlineLearner, AFailedRefitKeepsTheModelAndSaysWhy) {
  std::mt19937 rng(11);
  MatrixXd Z, Y;
  PlantedRows(200, rng, 0.5, Z, Y);
  // Refits only when asked (due every 250 samples)
  OnlineLearner learner(kOnlineState, kOnlineAction, kOnlineTargets, Inline(Window(2.0, 4), 0.1));
  for (int t = 0; t < 60; ++t) learner.AddSample(Z.row(t).transpose(), Y.row(t).transpose());
  ASSERT_TRUE(learner.RefitNow().ok);
  ASSERT_TRUE(learner.Update());
  const auto good = learner.model();
  // Rows that overflow the statistics (finite, but psi^2 is not): the refits fail while the
  // window holds them, and the model stays
  VectorXd z = Z.row(60).transpose();
  z[0] = 1e150;
  EXPECT_TRUE(learner.AddSample(z, Y.row(60).transpose()));
  const RefitRecord failed = learner.RefitNow();
  EXPECT_FALSE(failed.ok);
  EXPECT_EQ(failed.version, 0);
  EXPECT_FALSE(failed.reason.empty());
  EXPECT_FALSE(learner.Update());
  EXPECT_EQ(learner.model(), good);
  EXPECT_EQ(learner.version(), 1);
  // Once the window has moved past it, refits succeed again
  for (int t = 61; t < 200; ++t) learner.AddSample(Z.row(t).transpose(), Y.row(t).transpose());
  const RefitRecord again = learner.RefitNow();
  EXPECT_TRUE(again.ok) << again.reason;
  EXPECT_EQ(again.version, 2);
}

TEST(OnlineLearner, NonFiniteSamplesAreRejectedAndOnlyTheirTimePasses) {
  std::mt19937 rng(12);
  MatrixXd Z, Y;
  PlantedRows(200, rng, 0.5, Z, Y);
  const MemoryOptions memory = Forgetting(4.0);
  OnlineLearner learner(kOnlineState, kOnlineAction, kOnlineTargets, Inline(memory, 1.0));
  VectorXd w(200);
  const double lambda = memory.forgetting_factor();
  for (int t = 0; t < 200; ++t) {
    VectorXd z = Z.row(t).transpose();
    if (t % 10 == 3) z[1] = std::nan("");
    if (t % 10 == 7) z[2] = HUGE_VAL;
    const bool ok = t % 10 != 3 && t % 10 != 7;
    EXPECT_EQ(learner.AddSample(z, Y.row(t).transpose()), ok);
    w[t] = ok ? std::pow(lambda, 199 - t) : 0.0;
  }
  EXPECT_EQ(learner.samples(), 200);
  EXPECT_EQ(learner.rejected(), 40);
  const RefitRecord r = learner.RefitNow();
  ASSERT_TRUE(r.ok);
  EXPECT_EQ(r.rows, 160);
  learner.Update();
  // The fit of the finite rows, each weighted by its age counted in every sample
  ModelBuilder batch(kOnlineState, kOnlineAction, kOnlineTargets, OnlineFit());
  batch.AddRows(Z, Y, w);
  ExpectSameModel(*learner.model(), batch.Fit(), kFitRoundOff);
  // Sizes and weights are the caller's errors
  EXPECT_NE(ErrorOf([&] {
              learner.AddSample(VectorXd::Zero(2), VectorXd::Zero(2));
            }).find("expected a sample of 3 inputs and 2 targets"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              learner.AddSample(VectorXd::Zero(3), VectorXd::Zero(2), -1.0);
            }).find("weight"),
            std::string::npos);
}

TEST(OnlineLearner, AConstantInputKeepsItsPlaceWithZeroCoefficients) {
  std::mt19937 rng(13);
  MatrixXd Z, Y;
  PlantedRows(300, rng, 0.5, Z, Y);
  // u held at 0.2 for the first 100 samples (its effect in the targets too)
  for (int t = 0; t < 100; ++t) {
    const double x1 = Z(t, 0), x2 = Z(t, 1);
    Z(t, 2) = 0.2;
    Y(t, 0) = 0.9 * x1 + 0.1 * x2 + 0.05 * 0.2;
    Y(t, 1) = -0.2 * x1 + 0.8 * x2 + 0.5 * 0.2 + 0.3 * x1 * 0.2;
  }
  OnlineLearner learner(kOnlineState, kOnlineAction, kOnlineTargets, Inline(Forgetting(40.0), 1.0));
  for (int t = 0; t < 100; ++t) learner.AddSample(Z.row(t).transpose(), Y.row(t).transpose());
  ASSERT_TRUE(learner.RefitNow().ok);
  learner.Update();
  const auto before = learner.model();
  EXPECT_EQ(before->action_names(), kOnlineAction);
  EXPECT_EQ(before->num_features(), 9);
  // Every feature of u (u, x1 u, x2 u, u^2) has coefficient 0
  const std::vector<std::string> names = before->basis().feature_names();
  for (const OutputModel& out : before->data().outputs) {
    for (int m = 0; m < 9; ++m) {
      if (names[m].find('u') != std::string::npos) {
        EXPECT_EQ(out.coefficients[m], 0.0) << names[m];
      }
    }
  }
  EXPECT_EQ(before->input_min()[2], 0.2);
  EXPECT_EQ(before->input_max()[2], 0.2);
  // A controller on the model, then u moves: the next model has u's terms, same shape
  Controller controller(*before, ParseObjectiveSpec("x2=0"), ControllerOptions{});
  for (int t = 100; t < 300; ++t) learner.AddSample(Z.row(t).transpose(), Y.row(t).transpose());
  ASSERT_TRUE(learner.RefitNow().ok);
  EXPECT_TRUE(learner.Install(controller));
  const OutputModel& x2 = learner.model()->data().outputs[1];
  const int u = FeatureIndex(*before, "u");
  EXPECT_NEAR(x2.coefficients[u], 0.5, 0.05);
  EXPECT_EQ(&controller.model(), learner.model().get());
}

TEST(OnlineLearner, ForgettingFollowsAChangeOfContextThatTheWholeLogAverages) {
  std::mt19937 rng(14);
  MatrixXd Z1, Y1, Z2, Y2;
  PlantedRows(600, rng, 0.5, Z1, Y1);
  PlantedRows(600, rng, 0.25, Z2, Y2);  // the action's gain halves
  MemoryOptions all;
  all.kind = MemoryKind::kAll;
  OnlineLearner forgetting(kOnlineState, kOnlineAction, kOnlineTargets,
                           Inline(Forgetting(4.0), 1.0));
  OnlineLearner everything(kOnlineState, kOnlineAction, kOnlineTargets, Inline(all, 1.0));
  for (OnlineLearner* l : {&forgetting, &everything}) {
    for (int t = 0; t < 600; ++t) l->AddSample(Z1.row(t).transpose(), Y1.row(t).transpose());
    for (int t = 0; t < 600; ++t) l->AddSample(Z2.row(t).transpose(), Y2.row(t).transpose());
    ASSERT_TRUE(l->RefitNow().ok);
    l->Update();
  }
  const int u = FeatureIndex(*forgetting.model(), "u");
  // 600 samples are 6 time constants: the old context weighs exp(-6) = 0.25 %
  EXPECT_NEAR(forgetting.model()->data().outputs[1].coefficients[u], 0.25, 0.02);
  EXPECT_NEAR(everything.model()->data().outputs[1].coefficients[u], 0.375, 0.03);
}

TEST(OnlineLearner, InstallHandsTheNewestModelToTheControllerOnce) {
  std::mt19937 rng(15);
  MatrixXd Z, Y;
  PlantedRows(300, rng, 0.5, Z, Y);
  OnlineLearnerOptions options = Inline(Forgetting(8.0), 0.1);  // due every 250 samples
  OnlineLearner learner(kOnlineState, kOnlineAction, kOnlineTargets, options);
  EXPECT_FALSE(learner.Update());
  EXPECT_EQ(learner.model(), nullptr);
  EXPECT_EQ(learner.version(), 0);
  for (int t = 0; t < 100; ++t) learner.AddSample(Z.row(t).transpose(), Y.row(t).transpose());
  ASSERT_TRUE(learner.RefitNow().ok);
  ASSERT_TRUE(learner.Update());
  Controller controller(*learner.model(), ParseObjectiveSpec("x2=0"), ControllerOptions{});
  EXPECT_FALSE(learner.Install(controller));  // it has that model already
  // Two refits before the next tick: the controller gets the newer
  for (int t = 100; t < 200; ++t) learner.AddSample(Z.row(t).transpose(), Y.row(t).transpose());
  ASSERT_TRUE(learner.RefitNow().ok);
  for (int t = 200; t < 240; ++t) learner.AddSample(Z.row(t).transpose(), Y.row(t).transpose());
  ASSERT_TRUE(learner.RefitNow().ok);
  EXPECT_TRUE(learner.Install(controller));
  EXPECT_EQ(learner.version(), 3);
  EXPECT_EQ(&controller.model(), learner.model().get());
  EXPECT_FALSE(learner.Install(controller));
  // The models it replaced are freed by later publications; the controller's stays alive
  for (int r = 0; r < 4; ++r) ASSERT_TRUE(learner.RefitNow().ok);
  VectorXd s = Z.row(0).head(2).transpose(), a = Z.row(0).tail(1).transpose();
  EXPECT_TRUE(controller.Step(s, a).action.allFinite());
  EXPECT_TRUE(learner.Install(controller));
  EXPECT_EQ(learner.version(), 7);
  EXPECT_TRUE(controller.Step(s, a).action.allFinite());
}

TEST(OnlineLearner, AddSampleAndInstallAllocateNothing) {
  std::mt19937 rng(16);
  MatrixXd Z, Y;
  PlantedRows(400, rng, 0.5, Z, Y);
  // The paper's polynomial library, and one with trigonometric factors (their sines and
  // cosines go to the learner's own scratch).
  for (const char* basis : {"poly:2", "poly:2 + trig(x1,u):1 * poly:1"})
    for (const MemoryKind kind : {MemoryKind::kForgetting, MemoryKind::kWindow}) {
      OnlineLearnerOptions options;
      options.fit.basis = basis;
      options.memory = kind == MemoryKind::kWindow ? Window(4.0, 4) : Forgetting(4.0);
      options.refit_hz = 0.1;  // due every 250 samples: none while counting
      OnlineLearner learner(kOnlineState, kOnlineAction, kOnlineTargets, options);
      for (int t = 0; t < 100; ++t) learner.AddSample(Z.row(t).transpose(), Y.row(t).transpose());
      ASSERT_TRUE(learner.RefitNow().ok);
      ASSERT_TRUE(learner.Update());
      Controller controller(*learner.model(), ParseObjectiveSpec("x2=0"), ControllerOptions{});
      for (int t = 100; t < 200; ++t) learner.AddSample(Z.row(t).transpose(), Y.row(t).transpose());
      ASSERT_TRUE(learner.RefitNow().ok);
      const VectorXd s = Z.row(0).head(2).transpose(), a = Z.row(0).tail(1).transpose();
      VectorXd z = Z.row(200).transpose(), y = Y.row(200).transpose();
      g_allocations = 0;
      g_counting = true;
      bool installed = false;
      for (int t = 200; t < 240; ++t) {
        z = Z.row(t).transpose();
        y = Y.row(t).transpose();
        learner.AddSample(z, y);
        installed = learner.Install(controller) || installed;
        controller.Step(s, a);
      }
      g_counting = false;
      EXPECT_TRUE(installed);
      EXPECT_EQ(g_allocations, 0) << basis << " " << ToString(kind);
    }
}

TEST(OnlineLearner, SamplesArrivingDuringASnapshotAreQueuedAndAddedInOrder) {
  std::mt19937 rng(17);
  MatrixXd Z, Y;
  PlantedRows(120, rng, 0.5, Z, Y);
  OnlineLearnerOptions options = Inline(Forgetting(2.0), 0.1);
  options.pending_capacity = 3;
  OnlineLearner held(kOnlineState, kOnlineAction, kOnlineTargets, options);
  OnlineLearner free(kOnlineState, kOnlineAction, kOnlineTargets, options);
  for (int t = 0; t < 100; ++t) {
    held.AddSample(Z.row(t).transpose(), Y.row(t).transpose());
    free.AddSample(Z.row(t).transpose(), Y.row(t).transpose());
  }
  {
    // While another thread holds the statistics (as the worker does for its snapshot) the
    // samples queue; the fourth finds the queue full and is dropped
    std::atomic<int> stage{0};
    std::thread holder([&] {
      const std::lock_guard<std::mutex> lock(OnlineLearnerTestPeer::StatisticsLock(held));
      stage.store(1);
      while (stage.load() != 2) std::this_thread::yield();
    });
    while (stage.load() != 1) std::this_thread::yield();
    for (int t = 100; t < 104; ++t) held.AddSample(Z.row(t).transpose(), Y.row(t).transpose());
    EXPECT_EQ(OnlineLearnerTestPeer::Queued(held), 3);
    EXPECT_EQ(held.dropped(), 1);
    stage.store(2);
    holder.join();
  }
  for (int t = 100; t < 103; ++t) free.AddSample(Z.row(t).transpose(), Y.row(t).transpose());
  // The next sample adds the queued ones before itself: bit for bit the same statistics
  held.AddSample(Z.row(104).transpose(), Y.row(104).transpose());
  free.AddSample(Z.row(104).transpose(), Y.row(104).transpose());
  EXPECT_EQ(OnlineLearnerTestPeer::Queued(held), 0);
  SufficientStatistics a(0, 0), b(0, 0);
  VectorXd lo_a, hi_a, lo_b, hi_b;
  held.Statistics(a, lo_a, hi_a);
  free.Statistics(b, lo_b, hi_b);
  EXPECT_TRUE(SameStatistics(a, b, 0.0));
  EXPECT_EQ(held.samples(), 105);
}

TEST(OnlineLearner, BadOptionsAreRefusedBeforeAnythingRuns) {
  const auto error = [](const OnlineLearnerOptions& o) {
    return ErrorOf(
        [&] { const OnlineLearner learner(kOnlineState, kOnlineAction, kOnlineTargets, o); });
  };
  const auto starts = [](const std::string& message, const std::string& field) {
    return ::testing::AssertionResult(message.rfind(field, 0) == 0) << message;
  };
  OnlineLearnerOptions o;
  o.refit_hz = 0.0;
  EXPECT_TRUE(starts(error(o), "refit_hz: expected a rate in (0, 25] Hz"));
  o.refit_hz = 30.0;
  EXPECT_TRUE(starts(error(o), "refit_hz: "));
  o.refit_hz = std::nan("");
  EXPECT_TRUE(starts(error(o), "refit_hz: "));
  o = OnlineLearnerOptions{};
  o.fit.keep_constant_inputs = false;
  EXPECT_TRUE(starts(error(o), "fit.keep_constant_inputs: "));
  o = OnlineLearnerOptions{};
  o.pending_capacity = 0;
  EXPECT_TRUE(starts(error(o), "pending_capacity: "));
  o = OnlineLearnerOptions{};
  o.memory = Forgetting(-2.0);
  EXPECT_TRUE(starts(error(o), "memory.forgetting_s: "));
  // A memory that never holds the lasso's k + 1 = 10 samples: 0.2 s is 5.5 at 25 Hz
  o.memory = Forgetting(0.2);
  const std::string short_memory = error(o);
  EXPECT_TRUE(starts(short_memory, "memory.forgetting_s: a memory of 0.2 s"));
  EXPECT_NE(short_memory.find("fewer than the 10"), std::string::npos) << short_memory;
  // -dt / log(1 - 1 / 10) s
  EXPECT_NE(short_memory.find("at least 0.379649 s"), std::string::npos) << short_memory;
  o.memory = Forgetting(0.4);  // 10.5 samples: enough
  EXPECT_EQ(error(o), "");
  o.memory = Window(0.32, 4);  // 4 blocks of 2: as few as 7 samples
  const std::string short_window = error(o);
  EXPECT_TRUE(starts(short_window, "memory.window_s: a window of 0.32 s holds as few as 7"));
  EXPECT_NE(short_window.find("at least 0.48 s"), std::string::npos) << short_window;  // 3 a block
  o.memory = Window(0.32, 3);  // 3 blocks of 3: 7 samples; 9 features need blocks of 5: 0.6 s
  EXPECT_NE(error(o).find("at least 0.6 s"), std::string::npos) << error(o);
  o.memory = Window(0.48, 4);  // 3 blocks of 3 + 1 = 10
  EXPECT_EQ(error(o), "");
  // Names are the builder's errors
  EXPECT_NE(ErrorOf([] {
              const OnlineLearner learner({"x1", "x1"}, kOnlineAction, kOnlineTargets,
                                          OnlineLearnerOptions{});
            }),
            "");
}

}  // namespace
}  // namespace cml
