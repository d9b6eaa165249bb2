// Ridge regression from sufficient statistics, its penalty chosen per output by
// generalized cross-validation (GCV; Golub, Heath and Wahba, "Generalized cross-validation
// as a method for choosing a good ridge parameter", Technometrics 21(2), 1979).
//
// For centred (standardized) features X (N x k), G = X^T X = V diag(d) V^T, c = X^T y and
// yty = y^T y of the centred target, the ridge coefficients of a penalty lambda >= 0,
//   beta(lambda) = argmin ||y - X beta||^2 + lambda ||beta||^2 = V diag(1 / (d + lambda)) q,
// with q = V^T c (lambda is scikit-learn's Ridge alpha), and with them, for every lambda,
//   RSS(lambda) = RSS_0 + sum_j lambda^2 q_j^2 / (d_j (d_j + lambda)^2)
//   df(lambda)  = sum_j d_j / (d_j + lambda)                 (the features' trace of H)
//   GCV(lambda) = N RSS(lambda) / (N - 1 - df(lambda))^2     (the intercept takes one)
// where RSS_0 is the least-squares RSS. One eigendecomposition of the shared Gram gives
// every output's GCV curve for all penalties at once, each point in O(rank).
#pragma once

#include <Eigen/Dense>
#include <vector>

namespace cml {

struct RidgeOptions {
  // The penalties searched: lambda from d_min 10^min_exponent to d_max 10^max_exponent
  // (the smallest and largest eigenvalues kept) on a grid of grid_per_decade points a
  // decade, then refined by golden section between the neighbours of the best grid point.
  // Below d_min 10^-6 every direction is kept whole to 1e-6 (least squares); above
  // d_max 10^4 every feature is shrunk to 1e-4 of its least-squares part (the intercept).
  double min_exponent = -6.0;
  double max_exponent = 4.0;
  int grid_per_decade = 50;
  // Eigenvalues at most this times d_max count as zero: directions the data does not span.
  // 0: k eps for k usable features, the rounding level of the eigenvalues of a k x k Gram
  // (below it an eigenvalue is indistinguishable from zero; above it the penalty, not a
  // cut, decides how much of its direction enters).
  double rank_tolerance = 0.0;

  void Validate() const;  // throws cml::Error
};

// One output's ridge fit at one penalty, on the (scaled) problem the Gram describes.
struct RidgeSolution {
  double alpha = 0.0;            // lambda
  double df = 0.0;               // effective degrees of freedom of the features
  double gcv = 0.0;              // GCV(lambda)
  double rss = 0.0;              // residual sum of squares
  Eigen::VectorXd coefficients;  // beta (k); exactly 0 for features with a zero Gram column
};

// The eigendecomposition of one Gram, shared by every output.
class RidgeGcv {
 public:
  // gram: the (k x k) centred, scaled Gram of N samples; features with a zero diagonal
  // (set aside as constant) keep zero coefficients. Throws cml::Error for N < 2, a gram that
  // is not square, symmetric and finite, or invalid options. Weighted rows (frequency
  // weights): N is the sum of the weights, and num_rows the rows of weight > 0, which bound
  // the rank (least squares interpolates at rank num_rows - 1); 0: N rows.
  RidgeGcv(const Eigen::MatrixXd& gram, double num_samples, const RidgeOptions& options = {},
           long num_rows = 0);

  int num_features() const { return num_features_; }
  int rank() const { return rank_; }                         // eigenvalues above the tolerance
  const Eigen::VectorXd& eigenvalues() const { return d_; }  // of the usable features' Gram

  // The fit at penalty alpha (> 0, or 0 when the rank leaves a residual degree of freedom:
  // N - 1 - rank > 0) of the output with cross products xty (k) and centred yty.
  // Throws cml::Error for a penalty out of range or inputs of the wrong size.
  RidgeSolution Solve(const Eigen::Ref<const Eigen::VectorXd>& xty, double yty, double alpha) const;
  // GCV(alpha) alone, O(rank).
  double Gcv(const Eigen::Ref<const Eigen::VectorXd>& xty, double yty, double alpha) const;
  // The penalty of least GCV on the search range (ties: the larger penalty) and its fit.
  // Without a usable feature (rank 0): the intercept alone, alpha 0, df 0.
  RidgeSolution Choose(const Eigen::Ref<const Eigen::VectorXd>& xty, double yty) const;

 private:
  struct Curve;  // q and RSS_0 of one output
  Curve CurveOf(const Eigen::Ref<const Eigen::VectorXd>& xty, double yty) const;
  double GcvOf(const Curve& curve, double alpha) const;
  double RssOf(const Curve& curve, double alpha) const;
  double DfOf(double alpha) const;

  RidgeOptions options_;
  double n_ = 0;   // N
  long rows_ = 0;  // rows
  int num_features_ = 0, rank_ = 0;
  std::vector<int> usable_;  // features with a nonzero Gram diagonal
  Eigen::VectorXd d_;        // eigenvalues of the usable features' Gram, above the tolerance
  Eigen::MatrixXd V_;        // their eigenvectors (usable x rank)
};

}  // namespace cml
