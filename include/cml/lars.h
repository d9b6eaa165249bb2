// The lasso path by least angle regression (LARS) with the lasso modification:
// B. Efron, T. Hastie, I. Johnstone, R. Tibshirani, "Least angle regression",
// Annals of Statistics 32(2), 2004: eq. 2.13 for the step, section 3.1 for the drop rule.
//
// Works on sufficient statistics only: the Gram matrix G = X^T X (k x k) of the feature
// columns (centred for a model with an intercept, standardized or not, as the caller
// chose), X^T y (k) and y^T y of the target, and the number of samples N. The path is
// piecewise linear in the penalty; every knot is recorded. The active Gram is kept as a
// Cholesky factor with rank-one up- and downdates.
//
// When k reaches the rank of the design (N - 1 after centring, N without), the active set
// grows to that rank and no further: a feature can then enter only where the residual is
// zero. The path goes on through drops and re-entries to the least-squares fit of its
// last active set, which interpolates the data (RSS 0), as R's lars and scikit-learn's
// lars_path do.
#pragma once

#include <Eigen/Dense>
#include <functional>
#include <string>
#include <vector>

namespace cml {

struct LarsOptions {
  // Whether G, X^T y and y^T y are of centred columns and target (a model with an
  // intercept, which takes one of the N degrees of freedom): then at most N - 1 features
  // are active, otherwise (the raw columns, no intercept) at most N.
  bool centred = true;
  // Upper bound on the number of LARS steps (segments between knots); 0 means 8 * k.
  int max_steps = 0;
  // A feature is set aside as collinear when the squared norm of its component
  // orthogonal to the active features falls below this, relative to its own G_jj.
  double collinearity_tolerance = 1e-12;
  // A feature is set aside as constant when its G_jj is at most this times the
  // largest diagonal entry of the Gram (or when every diagonal entry is 0).
  double constant_tolerance = 1e-20;
  // Correlations within this of the maximum, relative to the initial maximum,
  // count as tied: they enter together at the same knot, without a zero-length step.
  double tie_tolerance = 1e-12;
  // The path ends with kZeroCorrelation once max_j |c_j| falls to this times a bound
  // on the rounding scale of the correlations, C_0 + max_j G_jj ||b||_1.
  double zero_correlation_tolerance = 1e-11;

  // Throws cml::Error when an option is out of range.
  void Validate() const;
};

// One knot of the path: the solution at the penalty where the active set changes.
// With c = X^T y - G b the correlations at the knot, the lasso optimality (KKT)
// conditions hold: |c_j| = N alpha on `active`, |c_j| <= N alpha elsewhere, and
// sign(b_j) = sign(c_j) where b_j != 0.
struct LarsKnot {
  double alpha = 0.0;  // max_j |c_j| / N (scikit-learn's scale)
  // Features active on the segment that starts at this knot (after this knot's adds
  // and drops), in entry order. A feature that enters here is active with b_j = 0, so
  // knots[0].active holds the first entrant(s) of the empty model.
  std::vector<int> active;
  Eigen::VectorXd coefficients;  // (k), in the caller's feature scale, 0 off the active set
  double rss = 0.0;              // yty - 2 b^T X^T y + b^T G b, clamped at >= 0
  int df = 0;                    // number of nonzero coefficients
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
  kAllEntered,       // every usable feature is active: the least-squares fit
  kSampleLimit,      // |A| = N - 1 (centred) or N: the active features fit the data exactly
  kZeroCorrelation,  // residual uncorrelated with every inactive feature (exact fit)
  kMaxSteps,         // LarsOptions::max_steps reached
  kStopped,          // the knot visitor asked to stop (a criterion's stopping rule, fit.h)
};

const char* ToString(LarsTermination t);

struct LarsPath {
  std::vector<LarsKnot> knots;  // knots[0] is the empty model (alpha = alpha_max)
  std::vector<LarsEvent> events;
  std::vector<SetAsideFeature> set_aside;
  LarsTermination termination = LarsTermination::kAllEntered;
  int steps = 0;  // LARS steps taken (each ends at one knot after knots[0])
};

// The lasso path of one output. gram (k x k) symmetric positive semidefinite, xty (k),
// yty >= 0, num_samples >= 1. Throws cml::Error on inconsistent sizes or non-finite input.
// Stopping rules are relative to the data's scale: multiplying y by s multiplies every
// alpha and coefficient by s and leaves the active sets unchanged. Cost per step:
// O(|A|^2 + (k - |A|) |A|) (no refactorization), and O(k |A|) more for a drop.
LarsPath LassoPath(const Eigen::Ref<const Eigen::MatrixXd>& gram,
                   const Eigen::Ref<const Eigen::VectorXd>& xty, double yty, long num_samples,
                   const LarsOptions& options = {});

// The same path without storing it: each knot goes to `visit` once complete, in order
// (the reference holds only during the call), and the path returned has no knots. For a
// selection that keeps what it chooses: a stored path of a few hundred knots of k
// coefficients each costs more memory traffic than some of its steps. `visit` returns
// false to end the path at that knot (termination kStopped; a knot handed over after the
// last step, at the end of the path, ends it anyway).
// Working memory: O(k m) for a path whose active sets reach m features (not O(k^2)).
using LarsKnotVisitor = std::function<bool(const LarsKnot&)>;
LarsPath LassoPath(const Eigen::Ref<const Eigen::MatrixXd>& gram,
                   const Eigen::Ref<const Eigen::VectorXd>& xty, double yty, long num_samples,
                   const LarsOptions& options, const LarsKnotVisitor& visit);

}  // namespace cml
