// Growing the feature library from the data, the "automatic discovery of basis functions" the
// paper points at (docs/learning.md, "Growing the library"). From a small library (the fit
// options' basis):
//
//   round 0   fit it (lasso + the criterion), every output over the same library;
//   round r   propose the products of the features some output selected, with each other,
//             with each input and with each starting feature; score each proposal, for each
//             output, by the criterion's estimated gain from adding its part orthogonal to the
//             selected features to that output's model (-N log(1 - f) - log N under BIC, f
//             the fraction of the residual's sum of squares it explains); add the best,
//             taking each output's best in turn (round robin over outputs, so that no output
//             starves), up to features_per_round; refit on the enlarged library; keep the
//             round when the criterion summed over the outputs fell by more than
//             min_improvement, else stop with the round before.
//
// Deterministic (no random draw; ties go to the earlier proposal, in the order the products
// are made; the scored rows are evenly spaced). Bounded: max_rounds rounds, a library of at
// most max_features features, at most max_candidates proposals scored per round, on at most
// score_rows rows. Each round costs one pass over those rows for the proposals' cross
// products (in blocks) and one fit on every row; the library stays small, which is what makes
// growing cheaper than fitting a whole higher-degree library of many inputs.
#pragma once

#include <Eigen/Dense>
#include <string>
#include <vector>

#include "cml/feature_model.h"
#include "cml/fit.h"

namespace cml {

struct GrowthOptions {
  int max_rounds = 4;            // rounds of proposals after round 0, >= 1
  int features_per_round = 0;    // added per round; 0: 4 per output, at least 8
  int max_features = 400;        // the library never grows beyond this
  int max_candidates = 20000;    // proposals scored per round (the first ones in their order)
  int score_rows = 4096;         // rows the proposals are scored on, evenly spaced; 0: all
  double min_improvement = 0.0;  // >= 0, in the criterion's units (-2 log-likelihood)

  void Validate() const;  // throws cml::Error
};

struct GrowthResult {
  FeatureModel model;  // the fit of the last accepted round
  FitSummary summary;  // its summary, with every round in growth and why it stopped
};

// Why growing stops, as FitSummary::growth_stop names it.
inline constexpr const char* kGrowthNoImprovement = "no-improvement";
inline constexpr const char* kGrowthMaxRounds = "max-rounds";
inline constexpr const char* kGrowthMaxFeatures = "max-features";
inline constexpr const char* kGrowthNoCandidates = "no-candidates";

// Grows the library from options' basis over rows Z (N x n_z, z = [s; a]) and Y (N x n_y,
// the targets' next values), as ModelBuilder takes them; the rows stay the caller's (each
// round reads them again). Throws cml::Error for a method other than the lasso, the "ols"
// criterion (no selection), or what ModelBuilder throws.
GrowthResult GrowBasis(const std::vector<std::string>& state,
                       const std::vector<std::string>& action,
                       const std::vector<std::string>& targets,
                       const Eigen::Ref<const Eigen::MatrixXd>& Z,
                       const Eigen::Ref<const Eigen::MatrixXd>& Y, const FitOptions& options,
                       const GrowthOptions& growth = {});

}  // namespace cml
