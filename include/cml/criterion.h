// Choosing one model on the lasso path by an information criterion. For a lasso fit the
// degrees of freedom are the number of nonzero coefficients (Zou, Hastie, Tibshirani,
// "On the degrees of freedom of the lasso", Annals of Statistics 35(5), 2007), and any
// criterion f(RSS) + c * df is minimized at a knot, so evaluating the knots is exact.
#pragma once

#include <Eigen/Dense>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "cml/lars.h"

namespace cml {

enum class Criterion {
  kBic,               // the paper's: N log(RSS_k / N) + df_k log N (each model's own ML variance)
  kBicFixedVariance,  // scikit-learn >= 1.1: N log(2 pi s2) + RSS_k / s2 + df_k log N
  kAic,               // N log(RSS_k / N) + 2 df_k
  kAicFixedVariance,  // N log(2 pi s2) + RSS_k / s2 + 2 df_k
  kOls,               // no selection: least squares on all features
};

// "bic", "bic-fixed-variance", "aic", "aic-fixed-variance", "ols".
const char* ToString(Criterion c);
// Throws cml::Error naming the accepted values.
Criterion ParseCriterion(std::string_view name);
// Every criterion's name, in the order above: the accepted values of a parser or a flag.
std::vector<std::string> CriterionNames();

struct Selection {
  int knot = 0;                 // chosen knot (first minimum: the larger alpha on ties)
  std::vector<double> values;   // criterion at every knot (+inf where undefined)
  double noise_variance = 0.0;  // s2 used by the fixed-variance criteria (0 otherwise)
};

// What the criterion assumes of the model beyond its knots.
struct KnotCriterionOptions {
  // Whether the model has an intercept, which takes one of the N degrees of freedom (the
  // moments are then centred). Without one: s2 = ols_rss / (N - rank), +inf at df >= N.
  bool intercept = true;
  // The noise variance s2 of the fixed-variance criteria when known (> 0); unset: estimated
  // from the least-squares fit. Ignored by the others.
  std::optional<double> noise_variance;
  // The rounding error of ols_rss (>= 0; +inf: unknown), which LowerBound subtracts: about
  // cond(G) eps y^T y for a least-squares fit from the Gram G.
  double ols_rss_error = 0.0;
};

// The criterion of one output's knots. ols_rss is the residual sum of squares of the
// full least-squares fit on rank features (for s2 = ols_rss / (N - rank - 1)). Guards:
// RSS floored at a tiny fraction of yty (exact fits); knots with df >= N - 1 get +inf
// under the maximum-likelihood variance (kBic, kAic), whose log RSS is then undefined.
// Not for kOls. Throws cml::Error on arguments out of range.
class KnotCriterion {
 public:
  // num_samples: N, the number of rows, or the sum of their weights for weighted rows
  // (frequency weights: a row of weight 2 counts twice), so not always a whole number.
  KnotCriterion(Criterion criterion, double num_samples, double yty, double ols_rss, int rank,
                const KnotCriterionOptions& options = {});
  double operator()(const LarsKnot& knot) const;
  double noise_variance() const { return noise_variance_; }  // s2 (0 unless fixed variance)
  // A lower bound on the value of any lasso knot with df nonzero coefficients, whatever its
  // RSS: no knot of the path fits better than least squares, so its RSS is at least ols_rss
  // less its rounding (1e-10 yty and options.ols_rss_error), and at least the RSS floor.
  double LowerBound(int df) const;
  double penalty() const { return penalty_; }          // per degree of freedom: log N or 2
  double num_samples() const { return num_samples_; }  // N

 private:
  double Value(double rss, int df) const;

  double num_samples_;
  double max_df_;   // knots with df >= this score +inf (ML variance only)
  double penalty_;  // per degree of freedom: log N or 2
  bool fixed_variance_;
  double rss_floor_;
  double rss_lower_bound_;  // of every knot: max(ols_rss - 1e-10 yty, rss_floor_)
  double noise_variance_ = 0.0;
};

// Where a lasso path may end when a criterion chooses its knot (KnotChooser::Ends;
// docs/learning.md, section 5, "Where the path stops").
enum class PathStop {
  // The fit's default (FitOptions::path_stop): kFull below 256 features (dense.h's
  // kLargeFeatures: the paper's models stay exactly those of whole paths), kCapped from 256
  // on. KnotChooser::Ends, which does not know k, takes it as kCapped.
  kAuto,
  // kBound, or, for the BICs (a penalty log N >= 4), the first knot with at
  // least 2 df* + 10 and at most N / 10 nonzero coefficients, df* those of the best knot so
  // far (the cap: a later choice would be a model more than twice the size of the best one
  // so far, and ten, far from interpolating the data).
  kCapped,
  // At the first knot after which a knot can beat the best so far only with fewer nonzero
  // coefficients than it has (KnotChooser::Settled): the same choice as the whole path's
  // unless the path later sheds features again until it has fewer.
  kBound,
  kFull,  // at the path's own end (least squares, the sample limit): every knot evaluated
};

const char* ToString(PathStop s);               // "capped", "bound", "full"
PathStop ParsePathStop(std::string_view name);  // throws cml::Error naming the rules

// The knot a criterion chooses, knot by knot as a path reaches them: the first of least
// value, so that on ties the larger alpha (the earlier, smaller model) wins.
class KnotChooser {
 public:
  explicit KnotChooser(const KnotCriterion& criterion) : criterion_(criterion) {}
  // Scores the next knot; true when it is the best so far.
  bool Consider(const LarsKnot& knot);
  int knot() const { return best_; }       // index of the chosen knot (-1 before any)
  double value() const { return value_; }  // its criterion value
  int count() const { return count_; }     // knots considered
  double last() const { return last_; }    // the last knot's value
  // Whether neither `knot` nor any later knot with at least its df nonzero coefficients can
  // beat the best so far: KnotCriterion::LowerBound(knot.df) >= value(). A path that never
  // again falls below knot.df nonzero coefficients can end here without changing the choice.
  bool Settled(const LarsKnot& knot) const;
  // Whether the path may end at `knot` (just considered) under `rule`.
  bool Ends(const LarsKnot& knot, PathStop rule) const;

 private:
  const KnotCriterion& criterion_;
  int best_ = -1, count_ = 0, best_df_ = 0;
  double value_ = 0.0, last_ = 0.0;
};

// Evaluate the criterion at every knot of path and pick the minimum.
Selection SelectKnot(const LarsPath& path, Criterion criterion, double num_samples, double yty,
                     double ols_rss, int rank, const KnotCriterionOptions& options = {});

}  // namespace cml
