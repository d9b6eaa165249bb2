// Moments of arrays X and Y for a path: the Gram, X^T Y and Y^T Y, centred or raw, in one
// pass over bounded blocks of the caller's arrays (shared by lars_path and LassoLarsIC).
#pragma once

#include <Eigen/Dense>

#include "arrays.h"
#include "cml/statistics.h"

namespace cml::python {

// Rows per block copied from the caller's arrays into the moments: small, so that the
// scratch is reused from the heap. With 4096 rows (2.9 MB at 90 columns) a fit right after
// a scikit-learn fit took 17-47 ms instead of 5 ms here, in fresh pages (fewer with 256).
constexpr Eigen::Index kMomentBlockRows = 256;

// Moments of X (n x k) and Y (n x m): centred about the means (a model with an intercept)
// or raw (without one, means 0).
struct Moments {
  Eigen::MatrixXd gram;  // (k x k)
  Eigen::MatrixXd xty;   // (k x m)
  Eigen::VectorXd yty;   // (m)
  Eigen::VectorXd mean_x, mean_y;
};

inline Moments MomentsOf(const StridedMatrix& x, const StridedMatrix& y, bool centred) {
  Moments m;
  if (centred) {
    // The streaming statistics' pairwise merge stays accurate where raw sums would cancel.
    SufficientStatistics stats(static_cast<int>(x.cols()), static_cast<int>(y.cols()));
    ForEachRowBlock(x, y, kMomentBlockRows,
                    [&](const auto& xb, const auto& yb) { stats.AddRows(xb, yb); });
    m.gram = stats.sxx();
    m.xty = stats.sxy();
    m.yty = stats.syy().diagonal();
    m.mean_x = stats.mean_x();
    m.mean_y = stats.mean_y();
    return m;
  }
  m.gram = Eigen::MatrixXd::Zero(x.cols(), x.cols());
  m.xty = Eigen::MatrixXd::Zero(x.cols(), y.cols());
  m.yty = Eigen::VectorXd::Zero(y.cols());
  ForEachRowBlock(x, y, kMomentBlockRows, [&](const auto& xb, const auto& yb) {
    m.gram.selfadjointView<Eigen::Lower>().rankUpdate(xb.transpose());
    m.xty.noalias() += xb.transpose() * yb;
    m.yty += yb.colwise().squaredNorm().transpose();
  });
  m.gram = m.gram.selfadjointView<Eigen::Lower>();
  m.mean_x = Eigen::VectorXd::Zero(x.cols());
  m.mean_y = Eigen::VectorXd::Zero(y.cols());
  return m;
}

}  // namespace cml::python
