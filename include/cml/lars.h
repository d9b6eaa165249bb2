// The lasso path by least angle regression (LARS) with the lasso modification:
// B. Efron, T. Hastie, I. Johnstone, R. Tibshirani, "Least angle regression",
// Annals of Statistics 32(2), 2004: eq. 2.13 for the step, section 3.1 for the drop rule.
//
// Works on sufficient statistics only: the Gram matrix G = X^T X (k x k) of centred
// feature columns (standardized or not, as the caller chose), X^T y (k) and y^T y of the
// centred target, and the number of samples N. The path is piecewise linear in the
// penalty; every knot is recorded. The active Gram is kept as a Cholesky factor with
// rank-one up- and downdates.
#pragma once

#include <Eigen/Dense>
#include <string>
#include <vector>

namespace cml {

struct LarsOptions {
  // Upper bound on the number of LARS steps (adds plus drops); 0 means 8 * k.
  int max_steps = 0;
  // A feature is set aside as collinear when the squared norm of its component
  // orthogonal to the active features falls below this, relative to its own G_jj.
  double collinearity_tolerance = 1e-10;
  // Correlations within this of the maximum, relative to the initial maximum,
  // count as tied (they enter together, one per step, without stalling the path).
  double tie_tolerance = 1e-12;

  // Throws cml::Error when an option is out of range.
  void Validate() const;
};

// One knot of the path: the solution at the penalty where the active set changes.
struct LarsKnot {
  double alpha = 0.0;           // max_j |c_j| / N (scikit-learn's scale)
  std::vector<int> active;      // active features, in entry order
  Eigen::VectorXd coefficients; // (k), in the caller's feature scale, 0 off the active set
  double rss = 0.0;             // residual sum of squares at this knot
  int df = 0;                   // number of nonzero coefficients
};

struct LarsEvent {
  enum class Kind { kAdd, kDrop };
  int knot = 0;  // index of the knot at which the event takes effect
  Kind kind = Kind::kAdd;
  int feature = 0;
};

// A feature that never entered the path, and why.
struct SetAsideFeature {
  int feature = 0;
  std::string reason;  // "constant", "collinear with active features"
};

enum class LarsTermination {
  kAllEntered,         // every usable feature is active: the least-squares fit
  kSampleLimit,        // |A| = N - 1: no more features can be fitted from N centred samples
  kZeroCorrelation,    // residual uncorrelated with every inactive feature (exact fit)
  kMaxSteps,           // LarsOptions::max_steps reached
};

const char* ToString(LarsTermination t);

struct LarsPath {
  std::vector<LarsKnot> knots;  // knots[0] is the empty model (alpha = alpha_max)
  std::vector<LarsEvent> events;
  std::vector<SetAsideFeature> set_aside;
  LarsTermination termination = LarsTermination::kAllEntered;
};

// The lasso path of one output. gram (k x k) symmetric positive semidefinite, xty (k),
// yty >= 0, num_samples >= 1. Throws cml::Error on inconsistent sizes or non-finite input.
LarsPath LassoPath(const Eigen::Ref<const Eigen::MatrixXd>& gram,
                   const Eigen::Ref<const Eigen::VectorXd>& xty, double yty, long num_samples,
                   const LarsOptions& options = {});

}  // namespace cml
