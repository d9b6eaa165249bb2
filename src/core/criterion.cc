// Information criteria over the knots of a lasso path (see include/cml/criterion.h).
#include "cml/criterion.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>
#include <string>

#include "cml/error.h"

namespace cml {

namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();

// RSS from sufficient statistics carries a rounding error of a few k eps yty (about
// 2e-14 yty for k = 90); below this fraction of yty an RSS is treated as an exact fit,
// so that every exact fit scores the same RSS and the smallest one wins on df.
constexpr double kRssFloorFraction = 1e-12;

struct CriterionName {
  Criterion criterion;
  const char* name;
};

constexpr CriterionName kCriterionNames[] = {
    {Criterion::kBic, "bic"}, {Criterion::kBicFixedVariance, "bic-fixed-variance"},
    {Criterion::kAic, "aic"}, {Criterion::kAicFixedVariance, "aic-fixed-variance"},
    {Criterion::kOls, "ols"},
};

}  // namespace

const char* ToString(Criterion c) {
  for (const auto& entry : kCriterionNames) {
    if (entry.criterion == c) return entry.name;
  }
  return "unknown";
}

Criterion ParseCriterion(std::string_view name) {
  for (const auto& entry : kCriterionNames) {
    if (name == entry.name) return entry.criterion;
  }
  std::string accepted;
  for (const auto& entry : kCriterionNames) {
    accepted += accepted.empty() ? "" : ", ";
    accepted += entry.name;
  }
  throw Error("unknown criterion '" + std::string(name) + "': expected one of " + accepted);
}

Selection SelectKnot(const LarsPath& path, Criterion criterion, long num_samples, double yty,
                     double ols_rss, int rank) {
  if (criterion == Criterion::kOls) {
    throw Error("SelectKnot: criterion 'ols' selects no knot; fit least squares on all features");
  }
  if (num_samples < 1) {
    throw Error("SelectKnot: expected num_samples >= 1, got " + std::to_string(num_samples));
  }
  if (path.knots.empty()) throw Error("SelectKnot: the path has no knots");
  if (!std::isfinite(yty) || yty < 0.0) {
    throw Error("SelectKnot: expected a finite y^T y >= 0, got " + std::to_string(yty));
  }

  const double n = static_cast<double>(num_samples);
  const double rss_floor = std::max(kRssFloorFraction * yty, std::numeric_limits<double>::min());
  const bool bic = criterion == Criterion::kBic || criterion == Criterion::kBicFixedVariance;
  const double penalty = bic ? std::log(n) : 2.0;
  const bool fixed_variance =
      criterion == Criterion::kBicFixedVariance || criterion == Criterion::kAicFixedVariance;

  Selection selection;
  // Fixed variance: s2 from the full least-squares fit with an intercept, as scikit-learn's
  // LassoLarsIC (there N - n_features - 1; here the rank, equal to it for a full-rank Gram).
  if (fixed_variance) {
    const long residual_dof = num_samples - rank - 1;
    if (residual_dof <= 0 || rank < 0) {
      std::ostringstream os;
      os << "criterion '" << ToString(criterion) << "' estimates the noise variance from the "
         << "least-squares fit and needs N > rank + 1, got N = " << num_samples
         << " and rank = " << rank << "; use 'bic' or 'aic', or collect more samples";
      throw Error(os.str());
    }
    if (!std::isfinite(ols_rss) || ols_rss < 0.0) {
      throw Error("SelectKnot: expected a finite least-squares RSS >= 0, got " +
                  std::to_string(ols_rss));
    }
    selection.noise_variance = std::max(ols_rss, rss_floor) / static_cast<double>(residual_dof);
  }

  // Criterion at every knot; +inf where the model leaves no residual degree of freedom.
  selection.values.reserve(path.knots.size());
  for (const LarsKnot& knot : path.knots) {
    const double rss = std::max(knot.rss, rss_floor);
    double value = kInfinity;
    if (knot.df < num_samples - 1) {
      if (fixed_variance) {
        const double s2 = selection.noise_variance;
        value = n * std::log(2.0 * std::numbers::pi * s2) + rss / s2 + penalty * knot.df;
      } else {
        value = n * std::log(rss / n) + penalty * knot.df;
      }
    }
    selection.values.push_back(value);
  }

  // First minimum: on ties the larger alpha (the earlier, smaller model) wins.
  selection.knot =
      static_cast<int>(std::min_element(selection.values.begin(), selection.values.end()) -
                       selection.values.begin());
  return selection;
}

}  // namespace cml
