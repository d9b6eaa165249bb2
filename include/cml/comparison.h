// Comparing forward model classes on the same transitions: held-out one-step and multi-step
// prediction error, and the cost of fitting and evaluating each class (docs/comparison.md).
//
//   nMSE_j = mean_i (yhat_ij - y_ij)^2 / var_i(y_ij)     per output j, over the test rows,
//                                                        var the population variance there
//   rollout: from the logged state of row i, the logged actions of rows i..i+H-1 replayed and
//            the model's own predictions fed back as its next state inputs; the error of the
//            H-th prediction against row i+H-1's target, over every start i whose H rows
//            follow each other (TransitionSet::continues).
//
// Model classes (ModelClass) are fitted from a TransitionSet: the polynomial model through
// ModelBuilder (lasso + criterion, least squares, ridge, any degree), LWPR through Lwpr::Fit.
#pragma once

#include <Eigen/Dense>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "cml/fit.h"
#include "cml/forward_model.h"
#include "cml/lwpr.h"

namespace cml {

// Transitions in time order. The targets are the next values of the state inputs, with the
// same names and order.
struct TransitionSet {
  std::vector<std::string> state, action;
  Eigen::MatrixXd Z;  // (N x n_z): row i is [s_i; a_i]
  Eigen::MatrixXd Y;  // (N x n_s): row i is s_{i+1}
  // (N) continues[i]: row i + 1 is the transition after row i (its state is row i's target).
  std::vector<char> continues;
  // What each action is to the plant (n_a), given to every model fitted on the set; empty:
  // every action kVelocity.
  std::vector<ActionKind> action_kinds;

  long rows() const { return static_cast<long>(Z.rows()); }
  // Throws cml::Error naming what is inconsistent (names, sizes, non-finite values).
  void Validate() const;
};

// A set from its rows, continues found from the data: row i + 1 follows row i where its state
// inputs equal row i's targets exactly (as they do for consecutive rows of one episode of a
// log). Throws cml::Error when the sizes disagree.
TransitionSet MakeTransitionSet(std::vector<std::string> state, std::vector<std::string> action,
                                Eigen::MatrixXd Z, Eigen::MatrixXd Y);

// Rows [begin, end) of a set; the last row continues nowhere.
TransitionSet SliceRows(const TransitionSet& set, long begin, long end);

// The first train_fraction of the rows (rounded down, in (0, 1)) and the rest, in time order.
// Throws cml::Error when either part would be empty.
struct TimeSplit {
  TransitionSet train, test;
};
TimeSplit SplitByTime(const TransitionSet& set, double train_fraction);

// The set without its constant inputs (as FitOptions::constant_tolerance defines them) on
// the rows of `on`: a constant state goes with its target. Their names into dropped.
TransitionSet WithoutConstantInputs(const TransitionSet& set, const TransitionSet& on,
                                    double tolerance, std::vector<std::string>* dropped);

// nMSE of each column of predicted against target (rows x n): MSE over the column's
// population variance; NaN where the target is constant. Throws cml::Error on a size mismatch
// or no rows.
Eigen::VectorXd NormalizedMse(const Eigen::Ref<const Eigen::MatrixXd>& predicted,
                              const Eigen::Ref<const Eigen::MatrixXd>& target);

// Where the model's inputs and outputs are in a set, by name. Throws cml::Error naming a
// model input or output the set does not have, or a model state that is not an output (the
// rollout feeds predictions back).
struct ModelColumns {
  std::vector<int> state;       // per model state: its column of the set's Z
  std::vector<int> action;      // per model action: its column of the set's Z
  std::vector<int> output;      // per model output: its column of the set's Y
  std::vector<int> state_from;  // per model state: the model output that predicts it
};
ModelColumns FindModelColumns(const ForwardModel& model, const TransitionSet& set);

// Predictions of the model's outputs (N x n_y): one step from every row.
Eigen::MatrixXd PredictOneStep(const ForwardModel& model, const TransitionSet& set);

// The first rows of the rollout windows: every stride-th row from which horizon rows follow
// each other. Throws cml::Error for horizon or stride < 1.
std::vector<long> RolloutStarts(const TransitionSet& set, int horizon, int stride = 1);

// The rollouts' H-th predictions (windows x n_y) and, in targets, what they predict; start rows
// at RolloutStarts. Non-finite predictions are kept (a diverged rollout). Throws cml::Error
// for horizon or stride < 1.
struct Rollouts {
  Eigen::MatrixXd predicted, target;  // (windows x n_y)
  std::vector<long> starts;           // first row of each window
};
Rollouts PredictRollouts(const ForwardModel& model, const TransitionSet& set, int horizon,
                         int stride = 1);

// Mean time of one call over `calls` calls cycling through the set's rows (steady clock), in
// microseconds, the fastest of three passes after a warm-up: Predict alone, and Predict
// followed by JacobianAction.
struct CallTimes {
  double predict_us = 0.0, predict_jacobian_us = 0.0;
};
CallTimes MeasureCallTimes(const ForwardModel& model, const TransitionSet& set, int calls);

// One class of model to compare.
struct ModelClass {
  enum class Learner { kFeatures, kLwpr };
  std::string name;  // names the class in results ("lasso-bic", "lwpr-D25")
  Learner learner = Learner::kFeatures;
  FitOptions fit;  // kFeatures: degree, method, criterion
  // kLwpr: its options; norm_in and norm_out, when empty, become the ranges of the
  // training inputs and targets (the reference's advice: the expected ranges).
  LwprOptions lwpr;
  int lwpr_epochs = 1;
};

// The fitted model and what fitting it cost.
struct FittedClass {
  std::unique_ptr<ForwardModel> model;
  double fit_seconds = 0.0;  // steady clock, the whole fit from the set's rows
  long updates = 0;          // LWPR: samples learned (rows x epochs); 0 otherwise
  int parameters = 0;        // nonzero coefficients and intercepts, or receptive fields (LWPR)
};

// Fits a class on the set (LWPR's sample order drawn from seed). Throws cml::Error from the
// learner (too few rows, bad options).
FittedClass FitModelClass(const ModelClass& model_class, const TransitionSet& train,
                          std::uint64_t seed);

}  // namespace cml
