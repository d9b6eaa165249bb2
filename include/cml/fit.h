// Fitting a FeatureModel from data streamed through a ModelBuilder: features psi(z),
// one shared Gram, then per output either the LARS-lasso path with one knot chosen by an
// information criterion (the paper's) or ridge regression with its penalty chosen by
// generalized cross-validation (ridge.h); the noise covariance from the chosen models'
// residuals. What the fit chose and measured on the way is its FitSummary, kept apart
// from the model.
#pragma once

#include <Eigen/Dense>
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "cml/criterion.h"
#include "cml/feature_model.h"
#include "cml/lars.h"
#include "cml/ridge.h"
#include "cml/statistics.h"

namespace cml {

// How the coefficients of each output are chosen from the shared statistics.
enum class FitMethod {
  kLasso,  // the paper's: the LARS-lasso path, a knot chosen by FitOptions::criterion
  kRidge,  // every usable feature, shrunk by a penalty chosen by GCV (ridge.h)
};
const char* ToString(FitMethod m);             // "lasso", "ridge"
FitMethod ParseFitMethod(std::string_view s);  // throws cml::Error naming the methods
std::vector<std::string> FitMethodNames();     // every method's name, in the order above

struct FitOptions {
  // The feature library (basis.h): its specification, such as "poly:2 + trig(pitch):1";
  // empty: the polynomial library of `degree` ("poly:<degree>", the paper's at 2).
  int degree = 2;
  std::string basis;
  FitMethod method = FitMethod::kLasso;
  Criterion criterion = Criterion::kBic;  // the lasso's; ridge chooses by GCV
  bool standardize = true;                // standardize feature columns (as R lars, glmnet)
  TargetMode target_mode = TargetMode::kNext;
  // An input is constant when (max - min) <= constant_tolerance * max(|min|, |max|).
  double constant_tolerance = 1e-9;
  // What becomes of constant inputs. false (the paper's "ignoring state variables that
  // remain constant"): they are set aside, with the targets that are their next values,
  // so the model's inputs depend on the data. true: the model keeps every input and
  // target it was given; every feature of a constant input gets a zero coefficient, and
  // the target of a constant state is predicted as that constant. The model's shape is
  // then fixed before any data is seen (online updates, merged statistics, plants).
  bool keep_constant_inputs = false;
  // Per action given to the builder, what it is to the plant (the model's action kinds);
  // empty: every action kVelocity. An action set aside as constant takes its kind along.
  std::vector<ActionKind> action_kinds;
  LarsOptions lars;
  RidgeOptions ridge;
  // Where each output's path ends (criterion.h): by default whole paths below 256 features,
  // capped from 256 on. Fit() only: Path(), Paths() keep whole paths.
  PathStop path_stop = PathStop::kAuto;
  // Outputs solved at once, on as many threads (the caller's among them); 0: one per core
  // from 256 features on, one below. The model does not depend on it.
  int threads = 0;
  // Bytes a fit may need at most (FitBytes); 0: no limit. A builder whose fit would need
  // more throws cml::Error, saying how much, before it allocates its statistics (`cml fit`
  // sets the machine's physical memory).
  std::uint64_t memory_limit = 0;

  void Validate() const;  // throws cml::Error (BasisError for the library's syntax)
  // The library's specification: basis, or "poly:<degree>" when it is empty.
  std::string BasisSpec() const;
};

// The memory a fit of k features and n_y outputs holds whatever its paths do, its statistics
// included: 4 k^2 doubles (the statistics' Gram, its standardized copy, the least squares'
// factorization) and the outputs' share; each thread's path adds up to 2 k |A| more (L and
// G_{A,I}), 2 k^2 when a model is dense. A lower bound: 565 MB at k = 4185 and 60 outputs,
// whose sparse models peak at 481 MB (docs/scale.md); 374 MB at k = 3402 on the humanoid,
// whose dense models peak at 684 MB on two threads.
std::uint64_t FitBytes(int num_features, int num_outputs);

// An input set aside before fitting, and why ("constant").
struct DroppedInput {
  std::string name;
  std::string reason;
};

// Seconds spent in each phase of a fit.
struct FitTiming {
  double read = 0, features = 0, gram = 0, paths = 0, total = 0;
};

// How one output's model was chosen.
struct OutputFit {
  std::string target;
  // At the chosen knot (NaN for "ols": nothing was chosen); ridge: GCV at the penalty.
  double criterion_value = 0.0;
  // Lasso: the penalty at the chosen knot (scikit-learn's scale, max |c_j| / N). Ridge: the
  // penalty lambda on the scaled problem (scikit-learn's Ridge alpha).
  double alpha = 0.0;
  // Ridge: the effective degrees of freedom of the features, sum d_j / (d_j + alpha) (the
  // intercept not counted, as a lasso's df). NaN for the lasso (its df is the number selected).
  double df = std::numeric_limits<double>::quiet_NaN();
  double rss = 0.0;  // residual sum of squares at the chosen knot
  double r2 = 0.0;   // 1 - RSS / Syy
  int knots = 0;     // number of knots on the path (lasso)
};

// One round of growing the library (basis_growth.h): the library it fitted and the sum over
// outputs of the chosen knots' criterion values.
struct GrowthRound {
  int features = 0;    // the library's size in this round (over every input given)
  int candidates = 0;  // products proposed (0 in round 0, the starting library)
  int added = 0;       // of them added to the library
  double criterion = 0.0;
  bool accepted = true;  // false: the criterion did not improve, the round before is kept
  double seconds = 0.0;  // the round's proposals and fit
  std::vector<std::string> added_features;  // their names
};

// What a fit chose and measured: the provenance a model file keeps beside the model.
struct FitSummary {
  FitMethod method = FitMethod::kLasso;
  Criterion criterion = Criterion::kBic;  // the lasso's (ridge: GCV)
  bool standardize = true;
  std::vector<DroppedInput> dropped;  // inputs set aside before fitting
  long samples = 0;                   // transitions used
  std::vector<OutputFit> outputs;     // per model output, in its order
  FitTiming timing;
  // A grown library's rounds (empty for a fit of a given library) and why growing stopped.
  std::vector<GrowthRound> growth;
  std::string growth_stop;
};

// The path of one output in original units, for `cml path` and the Python module.
struct OutputPath {
  std::string target;
  std::vector<std::string> features;
  std::vector<DroppedInput> dropped;  // inputs set aside before the path
  LarsPath path;                      // coefficients in original units
  std::vector<double> intercepts;     // per knot, original units
  // The builder's criterion at every knot, as Fit() evaluates it, and the knot it picks;
  // empty and -1 for the "ols" criterion.
  std::vector<double> criterion;
  int chosen = -1;
};

// Streams (z, y) rows into sufficient statistics, then fits. z = [s; a] (n_z) are the
// model inputs, y (n_y) the next values of the targets; in delta mode the builder
// subtracts the matching state inputs itself. Memory does not depend on the row count.
class ModelBuilder {
 public:
  // Throws cml::Error on bad names (empty, duplicates), invalid options, or delta-mode
  // targets that are not state inputs.
  ModelBuilder(std::vector<std::string> state, std::vector<std::string> action,
               std::vector<std::string> targets, const FitOptions& options = {});

  int num_inputs() const { return basis_.num_inputs(); }
  int num_targets() const { return static_cast<int>(targets_.size()); }
  long count() const { return static_cast<long>(stats_.count()); }
  const FitOptions& options() const { return options_; }

  // Add a block of rows: Z (rows x n_z), Y (rows x n_y). Throws on non-finite values.
  void AddRows(const Eigen::Ref<const Eigen::MatrixXd>& Z,
               const Eigen::Ref<const Eigen::MatrixXd>& Y);
  // The same with a frequency weight per row (weights: rows, finite, >= 0; statistics.h):
  // the fit's sample size N (its criterion's, ridge's GCV, the noise covariance's divisor)
  // is then the sum of the weights, and the lasso needs that sum, as well as the rows of
  // weight > 0, to reach k + 1. Rows of weight 0 are left out, of the training box too.
  void AddRows(const Eigen::Ref<const Eigen::MatrixXd>& Z,
               const Eigen::Ref<const Eigen::MatrixXd>& Y,
               const Eigen::Ref<const Eigen::VectorXd>& weights);

  // For statistics kept elsewhere (an online learner, online_learner.h): the k features
  // psi(z) of one row z (n_z) and the values its statistics hold for the targets y (n_y):
  // y itself, or the changes in delta mode. Sizes checked by assertions only; const, so it
  // may run beside a Fit on another thread. With scratch (transform_scratch_size(): the
  // library's trigonometric factors, Basis::scratch_size) it allocates nothing; without, it
  // allocates that scratch when the library has trigonometric factors.
  int num_features() const { return basis_.num_features(); }
  int transform_scratch_size() const { return basis_.scratch_size(); }
  void Transform(const Eigen::Ref<const Eigen::VectorXd>& z,
                 const Eigen::Ref<const Eigen::VectorXd>& y, Eigen::Ref<Eigen::VectorXd> psi,
                 Eigen::Ref<Eigen::VectorXd> y_fit, Eigen::Ref<Eigen::VectorXd> scratch) const;
  void Transform(const Eigen::Ref<const Eigen::VectorXd>& z,
                 const Eigen::Ref<const Eigen::VectorXd>& y, Eigen::Ref<Eigen::VectorXd> psi,
                 Eigen::Ref<Eigen::VectorXd> y_fit) const;
  // Replaces the rows added so far by statistics gathered elsewhere: of this builder's
  // features and Transform's targets (k and n_y), with the training box of their inputs
  // (n_z each; +inf and -inf where no row). Throws cml::Error on other sizes.
  void SetStatistics(const SufficientStatistics& stats, const Eigen::VectorXd& input_min,
                     const Eigen::VectorXd& input_max);

  // What the builder holds (to save as a statistics file, io/statistics_file.h): the
  // statistics of psi(z) and Transform's targets over every row so far, the training box of
  // the inputs (+inf and -inf before any row), the names and the feature library.
  const SufficientStatistics& statistics() const { return stats_; }
  const Eigen::VectorXd& input_min() const { return input_min_; }
  const Eigen::VectorXd& input_max() const { return input_max_; }
  const std::vector<std::string>& state_names() const { return state_; }
  const std::vector<std::string>& action_names() const { return action_; }
  const std::vector<std::string>& target_names() const { return targets_; }
  const Basis& basis() const { return basis_; }
  // Seconds spent so far in features and in the Gram (AddRows; reset by SetStatistics).
  const FitTiming& timing() const { return timing_; }

  // Drop constant inputs (and the targets that are their next values) unless
  // keep_constant_inputs, then fit every output. Throws cml::Error when there are fewer rows
  // than needed (the message says how many: the lasso needs k + 1, ridge 2) or every input
  // is constant. With `summary`, what the fit chose and measured; with `paths` (lasso only),
  // every fitted output's whole path (as Paths() gives them) from the same LARS runs;
  // without, no path is kept. Out of memory, a cml::Error that says what FitBytes is.
  FeatureModel Fit(FitSummary* summary = nullptr, std::vector<OutputPath>* paths = nullptr) const;

  // The whole lasso path of one target (index into the constructor's targets), original
  // units, whatever the method.
  OutputPath Path(int target) const;
  // The lasso paths of every target Fit() fits (constant state targets left out), in its
  // order. Throws cml::Error for a ridge builder: its fit has no path.
  std::vector<OutputPath> Paths() const;

 private:
  struct Problem;  // the (standardized) regression over the kept inputs, in fit.cc
  // AddRows, with weights or without (nullptr).
  void AddBlocks(const Eigen::Ref<const Eigen::MatrixXd>& Z,
                 const Eigen::Ref<const Eigen::MatrixXd>& Y,
                 const Eigen::Ref<const Eigen::VectorXd>* weights);
  Problem Prepare() const;
  FeatureModel FitWithinMemory(FitSummary* summary, std::vector<OutputPath>* paths) const;
  ActionKind action_kind(int j) const {
    return options_.action_kinds.empty() ? ActionKind::kVelocity : options_.action_kinds[j];
  }
  // Kept target i's path (scaled problem), and the path in original units with the
  // criterion as Fit() evaluates it; ols_rss: its least-squares RSS.
  LarsPath LassoPathOf(const Problem& p, int i) const;
  OutputPath Describe(const Problem& p, LarsPath path, double ols_rss, int i) const;

  std::vector<std::string> state_, action_, targets_;
  FitOptions options_;
  Basis basis_;                            // over all inputs
  SufficientStatistics stats_;             // of psi(z) and y over all rows
  Eigen::VectorXd input_min_, input_max_;  // (n_z)
  std::vector<int> delta_index_;           // per target: its state input in delta mode, else -1
  FitTiming timing_;                       // features and gram, accumulated by AddRows
  Eigen::MatrixXd psi_, y_;                // one block of features and targets, reused
};

}  // namespace cml
