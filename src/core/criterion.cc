// Information criteria over the knots of a lasso path (see include/cml/criterion.h).
#include "cml/criterion.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>
#include <string>

#include "cml/error.h"
#include "cml/names.h"

namespace cml {

namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();

// RSS from sufficient statistics carries a rounding error of a few k eps yty (about
// 2e-14 yty for k = 90); below this fraction of yty an RSS is treated as an exact fit,
// so that every exact fit scores the same RSS and the smallest one wins on df.
constexpr double kRssFloorFraction = 1e-12;
// Allowance for the rounding of a knot's RSS and of the least-squares RSS, both from
// sufficient statistics (a few k eps yty each; 1e-12 yty at k = 4185), in the lower bound
// on the RSS of every knot.
constexpr double kRssRoundingFraction = 1e-10;
// PathStop::kCapped: a path ends at kCapFactor df* + kCapMargin nonzero coefficients, df*
// the best knot's so far, where a feature that fits noise costs the criterion at least
// about 3 (penalty - N / (N - df) with a penalty of at least kCapMinPenalty: the BICs from
// N = 55 on) and such knots are far from interpolating (df <= kCapMaxSampleFraction N).
constexpr int kCapFactor = 2;
constexpr int kCapMargin = 10;
constexpr double kCapMinPenalty = 4.0;
constexpr double kCapMaxSampleFraction = 0.1;

constexpr Named<Criterion> kCriterionNames[] = {
    {Criterion::kBic, "bic"}, {Criterion::kBicFixedVariance, "bic-fixed-variance"},
    {Criterion::kAic, "aic"}, {Criterion::kAicFixedVariance, "aic-fixed-variance"},
    {Criterion::kOls, "ols"},
};

constexpr Named<PathStop> kPathStopNames[] = {
    {PathStop::kAuto, "auto"},
    {PathStop::kCapped, "capped"},
    {PathStop::kBound, "bound"},
    {PathStop::kFull, "full"},
};

}  // namespace

const char* ToString(PathStop s) { return NameIn(kPathStopNames, s); }
PathStop ParsePathStop(std::string_view name) { return ParseIn(kPathStopNames, name, "path stop"); }

const char* ToString(Criterion c) { return NameIn(kCriterionNames, c); }
Criterion ParseCriterion(std::string_view name) {
  return ParseIn(kCriterionNames, name, "criterion");
}
std::vector<std::string> CriterionNames() { return NamesIn(kCriterionNames); }

KnotCriterion::KnotCriterion(Criterion criterion, double num_samples, double yty, double ols_rss,
                             int rank, const KnotCriterionOptions& options)
    : num_samples_(num_samples), max_df_(num_samples - (options.intercept ? 1 : 0)) {
  if (criterion == Criterion::kOls) {
    throw Error("criterion: 'ols' selects no knot; fit least squares on all features");
  }
  if (!(std::isfinite(num_samples) && num_samples >= 1)) {
    std::ostringstream os;
    os << "criterion: expected num_samples >= 1, got " << num_samples;
    throw Error(os.str());
  }
  if (!std::isfinite(yty) || yty < 0.0) {
    throw Error("criterion: expected a finite y^T y >= 0, got " + std::to_string(yty));
  }
  const bool bic = criterion == Criterion::kBic || criterion == Criterion::kBicFixedVariance;
  penalty_ = bic ? std::log(num_samples) : 2.0;
  fixed_variance_ =
      criterion == Criterion::kBicFixedVariance || criterion == Criterion::kAicFixedVariance;
  rss_floor_ = std::max(kRssFloorFraction * yty, std::numeric_limits<double>::min());
  if (!(options.ols_rss_error >= 0.0)) {
    throw Error("criterion: expected a least-squares RSS error >= 0, got " +
                std::to_string(options.ols_rss_error));
  }
  const double rounding = kRssRoundingFraction * yty + options.ols_rss_error;
  rss_lower_bound_ = std::isfinite(ols_rss) && std::isfinite(rounding)
                         ? std::max(ols_rss - rounding, rss_floor_)
                         : rss_floor_;

  // Fixed variance: s2 as given, or from the full least-squares fit, as scikit-learn's
  // LassoLarsIC (there N - n_features - fit_intercept; here the rank, equal to it for a
  // full-rank Gram).
  if (fixed_variance_ && options.noise_variance) {
    const double s2 = *options.noise_variance;
    if (!std::isfinite(s2) || s2 <= 0.0) {
      throw Error("criterion: expected a finite noise variance > 0, got " + std::to_string(s2));
    }
    noise_variance_ = s2;
  } else if (fixed_variance_) {
    const int intercept = options.intercept ? 1 : 0;
    const double residual_dof = num_samples - rank - intercept;
    if (residual_dof <= 0 || rank < 0) {
      std::ostringstream os;
      os << "criterion '" << ToString(criterion) << "' estimates the noise variance from the "
         << "least-squares fit and needs N > rank" << (intercept ? " + 1" : "")
         << ", got N = " << num_samples << " and rank = " << rank
         << "; use 'bic' or 'aic', or collect more samples";
      throw Error(os.str());
    }
    if (!std::isfinite(ols_rss) || ols_rss < 0.0) {
      throw Error("criterion: expected a finite least-squares RSS >= 0, got " +
                  std::to_string(ols_rss));
    }
    noise_variance_ = std::max(ols_rss, rss_floor_) / residual_dof;
  }
}

double KnotCriterion::operator()(const LarsKnot& knot) const { return Value(knot.rss, knot.df); }

double KnotCriterion::LowerBound(int df) const { return Value(rss_lower_bound_, df); }

double KnotCriterion::Value(double rss_in, int df) const {
  const double n = num_samples_;
  const double rss = std::max(rss_in, rss_floor_);
  if (fixed_variance_) {
    const double s2 = noise_variance_;
    return n * std::log(2.0 * std::numbers::pi * s2) + rss / s2 + penalty_ * df;
  }
  // +inf where the model leaves no residual degree of freedom for its own variance.
  if (df >= max_df_) return kInfinity;
  return n * std::log(rss / n) + penalty_ * df;
}

bool KnotChooser::Consider(const LarsKnot& knot) {
  last_ = criterion_(knot);
  const bool best = best_ < 0 || last_ < value_;
  if (best) {
    best_ = count_;
    best_df_ = knot.df;
    value_ = last_;
  }
  ++count_;
  return best;
}

bool KnotChooser::Settled(const LarsKnot& knot) const {
  return best_ >= 0 && criterion_.LowerBound(knot.df) >= value_;
}

bool KnotChooser::Ends(const LarsKnot& knot, PathStop rule) const {
  switch (rule) {
    case PathStop::kFull:
      return false;
    case PathStop::kBound:
      return Settled(knot);
    case PathStop::kAuto:
    case PathStop::kCapped:
      return Settled(knot) || (criterion_.penalty() >= kCapMinPenalty &&
                               knot.df <= kCapMaxSampleFraction * criterion_.num_samples() &&
                               knot.df >= kCapFactor * best_df_ + kCapMargin);
  }
  return false;
}

Selection SelectKnot(const LarsPath& path, Criterion criterion, double num_samples, double yty,
                     double ols_rss, int rank, const KnotCriterionOptions& options) {
  const KnotCriterion score(criterion, num_samples, yty, ols_rss, rank, options);
  if (path.knots.empty()) throw Error("SelectKnot: the path has no knots");
  Selection selection;
  selection.noise_variance = score.noise_variance();
  selection.values.reserve(path.knots.size());
  KnotChooser chooser(score);
  for (const LarsKnot& knot : path.knots) {
    chooser.Consider(knot);
    selection.values.push_back(chooser.last());
  }
  selection.knot = chooser.knot();
  return selection;
}

}  // namespace cml
