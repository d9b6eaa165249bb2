#include "cml/statistics.h"

#include <gtest/gtest.h>

#include <random>

#include "cml/error.h"
#include "test_util.h"

namespace cml {
namespace {

using ::cml::testing::MatrixNear;

// Rows with a large common offset: raw sums of squares would lose every digit of the spread.
void MakeData(int rows, Eigen::MatrixXd& X, Eigen::MatrixXd& Y) {
  std::mt19937 rng(5);
  std::normal_distribution<double> normal;
  X = Eigen::MatrixXd::NullaryExpr(rows, 6, [&] { return normal(rng); });
  X.array() += 1e6;
  Y = X.leftCols(2) * 0.5;
  Y.array() += Eigen::ArrayXXd::NullaryExpr(rows, 2, [&] { return normal(rng); });
}

TEST(SufficientStatistics, StreamingEqualsBatch) {
  Eigen::MatrixXd X, Y;
  MakeData(1000, X, Y);
  SufficientStatistics streamed(6, 2);
  for (int start = 0; start < 1000; start += 97) {
    const int rows = std::min(97, 1000 - start);
    streamed.AddRows(X.middleRows(start, rows), Y.middleRows(start, rows));
  }
  // Batch: centre with the exact means, then multiply.
  const Eigen::RowVectorXd mx = X.colwise().mean(), my = Y.colwise().mean();
  const Eigen::MatrixXd Xc = X.rowwise() - mx, Yc = Y.rowwise() - my;
  EXPECT_EQ(streamed.count(), 1000);
  EXPECT_TRUE(MatrixNear(streamed.mean_x(), mx.transpose(), 1e-9));
  // Entries are O(1000); the pairwise update keeps them to about 1e-9 relative.
  EXPECT_TRUE(MatrixNear(streamed.sxx(), Xc.transpose() * Xc, 1e-6));
  EXPECT_TRUE(MatrixNear(streamed.sxy(), Xc.transpose() * Yc, 1e-6));
  EXPECT_TRUE(MatrixNear(streamed.syy(), Yc.transpose() * Yc, 1e-6));
  EXPECT_TRUE(MatrixNear(streamed.sxx(), streamed.sxx().transpose(), 0.0));
}

TEST(SufficientStatistics, MergeOfShardsEqualsOnePass) {
  Eigen::MatrixXd X, Y;
  MakeData(500, X, Y);
  SufficientStatistics whole(6, 2), a(6, 2), b(6, 2);
  whole.AddRows(X, Y);
  a.AddRows(X.topRows(123), Y.topRows(123));
  b.AddRows(X.bottomRows(377), Y.bottomRows(377));
  a.Merge(b);
  EXPECT_EQ(a.count(), 500);
  EXPECT_TRUE(MatrixNear(a.mean_y(), whole.mean_y(), 1e-9));
  EXPECT_TRUE(MatrixNear(a.sxx(), whole.sxx(), 1e-6));
  EXPECT_TRUE(MatrixNear(a.sxy(), whole.sxy(), 1e-6));
}

// From 256 features on the rank-k update takes the blocks (BLAS dsyrk when built with it),
// with the pairwise correction as one more row: the same statistics as a two-pass batch,
// weighted or not, streamed or merged.
TEST(SufficientStatistics, LargeBlocksEqualBatch) {
  constexpr int kFeatures = 300, kRows = 700;
  std::mt19937 rng(11);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd X = Eigen::MatrixXd::NullaryExpr(kRows, kFeatures, [&] { return normal(rng); });
  X.array() += 1e3;
  const Eigen::MatrixXd Y =
      X.leftCols(3) * 0.5 + Eigen::MatrixXd::NullaryExpr(kRows, 3, [&] { return normal(rng); });
  Eigen::VectorXd w = Eigen::VectorXd::NullaryExpr(kRows, [&] { return std::abs(normal(rng)); });
  w.head(10).setZero();
  for (const bool weighted : {false, true}) {
    SufficientStatistics streamed(kFeatures, 3), a(kFeatures, 3), b(kFeatures, 3);
    for (int start = 0; start < kRows; start += 250) {
      const int rows = std::min(250, kRows - start);
      if (weighted) {
        streamed.AddRows(X.middleRows(start, rows), Y.middleRows(start, rows),
                         w.segment(start, rows));
      } else {
        streamed.AddRows(X.middleRows(start, rows), Y.middleRows(start, rows));
      }
    }
    const Eigen::VectorXd weights = weighted ? w : Eigen::VectorXd::Ones(kRows);
    if (weighted) {
      a.AddRows(X.topRows(300), Y.topRows(300), w.head(300));
      b.AddRows(X.bottomRows(400), Y.bottomRows(400), w.tail(400));
    } else {
      a.AddRows(X.topRows(300), Y.topRows(300));
      b.AddRows(X.bottomRows(400), Y.bottomRows(400));
    }
    a.Merge(b);
    // Batch: the exact weighted means, then the weighted centred products.
    const double total = weights.sum();
    const Eigen::RowVectorXd mx = (weights.transpose() * X) / total;
    const Eigen::RowVectorXd my = (weights.transpose() * Y) / total;
    const Eigen::MatrixXd Xc = (X.rowwise() - mx).array().colwise() * weights.array().sqrt();
    const Eigen::MatrixXd Yc = (Y.rowwise() - my).array().colwise() * weights.array().sqrt();
    for (const SufficientStatistics* s : {&streamed, &a}) {
      EXPECT_EQ(s->count(), weighted ? kRows - 10 : kRows);
      EXPECT_NEAR(s->weight(), total, 1e-9 * total);
      EXPECT_TRUE(MatrixNear(s->mean_x(), mx.transpose(), 1e-9));
      // Entries are O(700); rounding of about 1e-12 relative.
      EXPECT_TRUE(MatrixNear(s->sxx(), Xc.transpose() * Xc, 1e-7));
      EXPECT_TRUE(MatrixNear(s->sxy(), Xc.transpose() * Yc, 1e-7));
      EXPECT_TRUE(MatrixNear(s->syy(), Yc.transpose() * Yc, 1e-7));
    }
    // Mirrored after every block: exactly symmetric (a merge adds w d d^T, symmetric to
    // rounding only).
    EXPECT_TRUE(streamed.sxx() == streamed.sxx().transpose());
  }
  EXPECT_EQ(SufficientStatistics(kFeatures, 3).block_rows(), (4 << 20) / (8 * kFeatures));
  EXPECT_EQ(SufficientStatistics(4185, 3).block_rows(), 512);
  EXPECT_EQ(SufficientStatistics(90, 3).block_rows(), 91);
}

TEST(SufficientStatistics, RejectsMismatchedBlocks) {
  SufficientStatistics s(3, 1);
  EXPECT_THROW(s.AddRows(Eigen::MatrixXd::Zero(4, 2), Eigen::MatrixXd::Zero(4, 1)), Error);
  EXPECT_THROW(s.AddRows(Eigen::MatrixXd::Zero(4, 3), Eigen::MatrixXd::Zero(3, 1)), Error);
  EXPECT_THROW(s.Merge(SufficientStatistics(2, 1)), Error);
}

}  // namespace
}  // namespace cml
