// The model-based parts of exploration (docs/exploration.md): a safety filter that checks an
// action against a learned forward model a few steps ahead, and the predictive variance of a
// model linear in features from its sufficient statistics (the `active` strategy's score).
// Both work on any ForwardModel over z = [s; a] whose outputs are the next values of its state
// inputs (the model an exploration refits from its own samples); they know nothing of a plant.
//
// Safety filter. The safe set is a box on some states (SafeBound: index into the model's state,
// [min, max]). For an action a applied for the next `action_steps` steps from s, then the safe
// action a_safe (the backup: a velocity reference of 0 stops a joint) up to H steps, the model
// predicts
//   s_0 = s,  s_{j+1} = f(s_j, u_j),  u_j = a (j < action_steps), a_safe (after),  j < H,
// with a band of half-widths b_j, A_j = d f / d s at (s_j, u_j), sigma_i = sqrt(Sigma_ii):
//   interval  b_0 = 0,  b_{j+1} = |A_j| b_j + k sigma;
//   gaussian  P_0 = 0,  P_{j+1} = A_j P_j A_j' + Sigma,  b_j = k sqrt(diag P_j) (the default);
// and a is predicted safe when every bounded state's interval [s_j - b_j, s_j + b_j] lies in its
// bound for j = 1 .. H. Interval: for a model affine in s and a true plant s' = f(s, a) + e with
// |e_i| <= k sigma_i at every step, the band contains the true states exactly (interval
// arithmetic through a linear map), so an action predicted safe keeps the bounded states inside
// their bounds for H steps if the safe action follows it: the hard guarantee, and its condition.
// Gaussian: for e ~ N(0, Sigma) the band is k standard deviations of each predicted state, so
// each bounded state stays inside at each step with probability at least erf(k / sqrt 2) (0.954
// at k = 2); much narrower than the interval band on many coupled states, where |A| sums the
// worst case of every coupling (docs/exploration.md). The safe action is always a candidate at
// the next step, so the plan stays available while the safe action keeps the state inside one
// step longer.
#pragma once

#include <Eigen/Dense>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "cml/basis.h"
#include "cml/forward_model.h"
#include "cml/statistics.h"

namespace cml {

// One bounded state of the safe set.
struct SafeBound {
  int state = 0;  // index into the model's state inputs (and outputs)
  double min = 0.0, max = 0.0;
  std::string name;    // the state's name, for messages and docs
  std::string source;  // where the bound comes from ("safe", "tilt", "position box", "--bound")
};

enum class FilterBand { kGaussian, kInterval };
const char* ToString(FilterBand band);              // "gaussian", "interval"
FilterBand ParseFilterBand(std::string_view name);  // throws cml::Error naming the bands

struct SafetyFilterOptions {
  FilterBand band = FilterBand::kGaussian;
  // k: standard deviations of the one-step noise added to the band per step (>= 0, finite).
  // 2 covers a Gaussian component's step with probability 0.954.
  double k_sd = 2.0;
  // H: steps predicted (1 to 50).
  int horizon = 5;
  // Steps the candidate acts before the safe action takes over in the prediction (1 to H;
  // H: the candidate held throughout).
  int action_steps = 1;
  // The trust region: an action is first clamped into the model's training box of that action
  // (ForwardModel::input_min/max) widened on each side by trust_margin times the width of the
  // action's range given to Filter (>= 0; infinity: no clamp), so that the model is not asked
  // far outside the data it has seen and the explored range grows as the data do.
  double trust_margin = 0.25;
  // Points tried on the segment from the proposed action back to the safe action:
  // lambda = 1 - j / segment_points, j = 1 .. segment_points (1 to 64).
  int segment_points = 4;

  // Throws cml::Error naming the field ("safety_filter.k_sd: expected ..., got ...").
  void Validate() const;
};

// What the filter did to an action.
enum class FilterOutcome {
  kKept,         // predicted safe as proposed
  kShrunk,       // replaced by a point of the segment toward the safe action (0 < lambda < 1)
  kSafeAction,   // replaced by the safe action (lambda = 0), predicted safe
  kBoxEnd,       // no point of the segment safe: the safe action with one action moved toward
                 // an end of its range, the predicted-safe one nearest the proposal
  kUncertified,  // nothing tried predicted safe from a state inside the safe set: the model
                 // cannot certify any action there (an early model's wide band), so the safe
                 // action
  kLeastUnsafe,  // nothing tried predicted safe from a state already outside: the candidate of
                 // largest margin (the recovery the model predicts best)
};
// "kept", "shrunk", "safe_action", "box_end", "uncertified", "least_unsafe".
const char* ToString(FilterOutcome outcome);

class SafetyFilter {
 public:
  // The filter of a model (kept by reference: it must outlive the filter), whose outputs must
  // be the next values of its state inputs, in the same order. Throws cml::Error for bad
  // options, a model whose outputs are not its states, a bound's state out of range or a bound
  // with min > max or a non-finite end on both sides.
  SafetyFilter(const ForwardModel& model, std::vector<SafeBound> bounds,
               const SafetyFilterOptions& options);

  // The worst predicted margin of a at s, the safe action after it: min over steps and bounds
  // of the distance of the band inside its bound (>= 0: predicted safe; < 0: by how much it
  // leaves). A non-finite prediction gives -infinity.
  double Margin(const Eigen::Ref<const Eigen::VectorXd>& s,
                const Eigen::Ref<const Eigen::VectorXd>& a,
                const Eigen::Ref<const Eigen::VectorXd>& safe) const;
  bool Safe(const Eigen::Ref<const Eigen::VectorXd>& s, const Eigen::Ref<const Eigen::VectorXd>& a,
            const Eigen::Ref<const Eigen::VectorXd>& safe) const {
    return Margin(s, a, safe) >= 0.0;
  }

  // The filtered action. The proposal is first clamped into the trust region (a clamped one is
  // reported kShrunk at best); then it is kept when predicted safe, else the first predicted-safe
  // point safe + lambda (proposed - safe) of the segment, lambda = 1 - j / segment_points; when no
  // point is (a torque plant moving toward a bound: holding does not brake), the safe action
  // with one action j moved toward action_min_j or action_max_j by i / segment_points of the
  // way (i = 1 .. segment_points), the predicted-safe one nearest the proposal (distance scaled
  // by each range; the first on ties); when none is either, the safe action if s itself is
  // inside every bound (kUncertified), else the candidate of largest margin (the later one on
  // ties; kLeastUnsafe). Writes it into out (n_a). Actions whose range is empty (min = max) are
  // not moved.
  FilterOutcome Filter(const Eigen::Ref<const Eigen::VectorXd>& s,
                       const Eigen::Ref<const Eigen::VectorXd>& proposed,
                       const Eigen::Ref<const Eigen::VectorXd>& safe,
                       const Eigen::Ref<const Eigen::VectorXd>& action_min,
                       const Eigen::Ref<const Eigen::VectorXd>& action_max,
                       Eigen::Ref<Eigen::VectorXd> out) const;

  const std::vector<SafeBound>& bounds() const { return bounds_; }
  const SafetyFilterOptions& options() const { return options_; }
  const ForwardModel& model() const { return model_; }

 private:
  const ForwardModel& model_;
  std::vector<SafeBound> bounds_;
  SafetyFilterOptions options_;
  Eigen::VectorXd sigma_;  // sqrt(diag Sigma)
  // Scratch of Margin (mutable: the filter is one caller's, as a model workspace).
  std::unique_ptr<ModelWorkspace> ws_;
  mutable Eigen::VectorXd s_, next_, band_, next_band_, candidate_, best_, trusted_, low_, high_;
  mutable Eigen::MatrixXd A_, P_, AP_;
};

// Predictive variance of a model linear in features from the statistics of its fit: for a
// regression with intercept on features psi, the variance of the fitted mean at z is
//   Sigma_ii h(z),  h(z) = 1 / N + (psi(z) - mean)' Sxx^-1 (psi(z) - mean)
// for output i, with one Gram Sxx for every output. Scaled by each output's noise variance
// Sigma_ii it is h(z) for all of them, the score Leverage returns. Sxx is factorized once per
// Update after scaling its columns to unit diagonal (a zero column: 1), with a ridge of
// kRidge (relative) so that features not yet excited (rank-deficient early statistics) count
// as very uncertain but finite.
class PredictiveVariance {
 public:
  static constexpr double kRidge = 1e-8;

  // For the features of basis (its inputs z). Nothing is known until the first Update.
  explicit PredictiveVariance(Basis basis);

  // Takes the statistics (of basis's features). Throws cml::Error for another feature count.
  void Update(const SufficientStatistics& statistics);
  bool ready() const { return ready_; }

  // h(z) (>= 0); z (n_z). Before the first Update, or with no rows: infinity.
  double Leverage(const Eigen::Ref<const Eigen::VectorXd>& z) const;

  const Basis& basis() const { return basis_; }

 private:
  Basis basis_;
  bool ready_ = false;
  double inverse_n_ = 0.0;
  Eigen::VectorXd mean_, scale_;
  Eigen::LDLT<Eigen::MatrixXd> gram_;
  mutable Eigen::VectorXd psi_, scratch_, u_;
};

}  // namespace cml
