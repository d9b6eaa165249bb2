#include "cml/fit.h"

#include <algorithm>
#include <atomic>
#include <cassert>
#include <chrono>
#include <cmath>
#include <exception>
#include <functional>
#include <limits>
#include <mutex>
#include <new>
#include <optional>
#include <set>
#include <sstream>
#include <thread>

#include "cml/error.h"
#include "cml/names.h"
#include "dense.h"

namespace cml {
namespace {

constexpr Named<FitMethod> kFitMethodNames[] = {
    {FitMethod::kLasso, "lasso"},
    {FitMethod::kRidge, "ridge"},
};

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

std::vector<std::string> Concat(const std::vector<std::string>& a,
                                const std::vector<std::string>& b) {
  std::vector<std::string> c = a;
  c.insert(c.end(), b.begin(), b.end());
  return c;
}

// A value is constant when its spread is negligible relative to its magnitude; an exact
// zero spread always is. Relative, so that a change of units never changes the answer.
bool IsConstant(double spread, double magnitude, double tolerance) {
  return spread <= tolerance * magnitude;
}

// The full least-squares fit of every output from one factorization of the shared Gram:
// the "ols" criterion's answer, the noise variance of the fixed-variance criteria and the
// lower bound on every knot's RSS of the path's stopping rule, with an estimate of cond(G)
// for that bound's rounding. A complete orthogonal decomposition below
// dense::kLargeFeatures (and the ratio of an LDLT's pivots as the estimate); from there on
// a Cholesky factorization (in LAPACK when built with one: a third of the work, in level-3
// kernels), and the decomposition only for a Gram that is not numerically positive definite
// (no estimate: infinite).
struct LeastSquaresFit {
  Eigen::MatrixXd beta;  // (k x n_y)
  double condition = std::numeric_limits<double>::infinity();
};

LeastSquaresFit LeastSquares(const Eigen::MatrixXd& gram, const Eigen::MatrixXd& xty) {
  LeastSquaresFit fit;
  if (gram.rows() >= dense::kLargeFeatures) {
    if (dense::CholeskySolve(gram, xty, &fit.beta, &fit.condition)) return fit;
    fit.condition = std::numeric_limits<double>::infinity();
  } else if (gram.rows() > 0) {
    const Eigen::VectorXd pivots = Eigen::LDLT<Eigen::MatrixXd>(gram).vectorD();
    if (pivots.minCoeff() > 0.0) fit.condition = pivots.maxCoeff() / pivots.minCoeff();
  }
  fit.beta = Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd>(gram).solve(xty);
  return fit;
}

// The rounding error of an RSS from the Gram's least squares, yty - b^T X^T y: about
// cond(G) eps yty to first order, times a safety of 10 k for the estimate of cond(G) (a
// lower bound) and the accumulation over k terms.
double LeastSquaresRssError(const LeastSquaresFit& fit, int k, double yty) {
  if (yty == 0.0) return 0.0;  // a constant target: no rounding (and no inf * 0)
  return 10.0 * k * std::numeric_limits<double>::epsilon() * fit.condition * yty;
}

// Runs solve(i) for i = 0 .. count - 1 on `threads` threads (the caller's among them),
// each taking the next index; rethrows the first exception on the caller's thread.
void ForEachIndex(int count, int threads, const std::function<void(int)>& solve) {
  std::atomic<int> next{0};
  std::exception_ptr error;
  std::mutex error_mutex;
  const auto work = [&] {
    for (int i = next++; i < count; i = next++) {
      try {
        solve(i);
      } catch (...) {
        const std::lock_guard<std::mutex> lock(error_mutex);
        if (!error) error = std::current_exception();
        next = count;
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < std::min(threads, count); ++t) pool.emplace_back(work);
  work();
  for (std::thread& thread : pool) thread.join();
  if (error) std::rethrow_exception(error);
}

double ResidualSumOfSquares(double yty, const Eigen::VectorXd& beta, const Eigen::VectorXd& xty) {
  return std::max(yty - beta.dot(xty), 0.0);
}

}  // namespace

const char* ToString(FitMethod m) { return NameIn(kFitMethodNames, m); }
FitMethod ParseFitMethod(std::string_view s) { return ParseIn(kFitMethodNames, s, "fit method"); }
std::vector<std::string> FitMethodNames() { return NamesIn(kFitMethodNames); }

void FitOptions::Validate() const {
  if (degree < 1) throw Error("fit: expected degree >= 1, got " + std::to_string(degree));
  if (!(constant_tolerance >= 0.0 && constant_tolerance < 1.0)) {
    throw Error("fit: expected 0 <= constant tolerance < 1, got " +
                std::to_string(constant_tolerance));
  }
  if (!basis.empty()) CheckBasisSyntax(basis);
  if (threads < 0)
    throw Error("fit: expected threads >= 0 (0: one per core), got " + std::to_string(threads));
  lars.Validate();
  ridge.Validate();
}

std::uint64_t FitBytes(int num_features, int num_outputs) {
  const auto k = static_cast<std::uint64_t>(std::max(num_features, 0));
  return 3 * sizeof(double) * k * k + SufficientStatistics::Bytes(num_features, num_outputs);
}

namespace {

// "a fit of 4185 features and 60 outputs needs at least 564.6 MB".
std::string FitSize(int num_features, int num_outputs) {
  return "a fit of " + std::to_string(num_features) + " features and " +
         std::to_string(num_outputs) + " outputs needs at least " +
         ByteSize(FitBytes(num_features, num_outputs));
}

// The builder's statistics, unless its fit would need more than options.memory_limit.
SufficientStatistics StatisticsWithin(const Basis& basis, int num_outputs,
                                      const FitOptions& options) {
  const int k = basis.num_features();
  if (options.memory_limit > 0 && FitBytes(k, num_outputs) > options.memory_limit) {
    throw Error("fit: " + FitSize(k, num_outputs) + ", more than the memory limit of " +
                ByteSize(options.memory_limit) +
                "; use a smaller library (basis, degree) or fewer inputs");
  }
  return {k, num_outputs};
}

}  // namespace

std::string FitOptions::BasisSpec() const { return basis.empty() ? PolynomialSpec(degree) : basis; }

ModelBuilder::ModelBuilder(std::vector<std::string> state, std::vector<std::string> action,
                           std::vector<std::string> targets, const FitOptions& options)
    : state_(std::move(state)),
      action_(std::move(action)),
      targets_(std::move(targets)),
      options_((options.Validate(), options)),
      basis_(Concat(state_, action_), options_.BasisSpec()),
      stats_(StatisticsWithin(basis_, static_cast<int>(targets_.size()), options_)),
      input_min_(
          Eigen::VectorXd::Constant(basis_.num_inputs(), std::numeric_limits<double>::infinity())),
      input_max_(Eigen::VectorXd::Constant(basis_.num_inputs(),
                                           -std::numeric_limits<double>::infinity())) {
  if (state_.empty()) throw Error("fit: expected at least one state input, got none");
  if (!options_.action_kinds.empty() && options_.action_kinds.size() != action_.size()) {
    throw Error("fit: expected " + std::to_string(action_.size()) +
                " action kinds (one per action), got " +
                std::to_string(options_.action_kinds.size()));
  }
  if (targets_.empty()) throw Error("fit: expected at least one target, got none");
  std::set<std::string> seen;
  for (const auto& t : targets_) {
    if (t.empty()) throw Error("fit: a target name is empty");
    if (!seen.insert(t).second) throw Error("fit: target " + Quoted(t) + " appears twice");
  }
  // Delta mode predicts s_{t+1} - s_t: each target must be a state input.
  delta_index_.assign(targets_.size(), -1);
  if (options_.target_mode == TargetMode::kDelta) {
    for (size_t i = 0; i < targets_.size(); ++i) {
      for (size_t j = 0; j < state_.size(); ++j) {
        if (state_[j] == targets_[i]) delta_index_[i] = static_cast<int>(j);
      }
      if (delta_index_[i] < 0) {
        throw Error("fit: target " + Quoted(targets_[i]) +
                    " is not a state input, so it cannot be fitted in delta mode (fit its next "
                    "value instead: target mode next)");
      }
    }
  }
}

void ModelBuilder::AddRows(const Eigen::Ref<const Eigen::MatrixXd>& Z,
                           const Eigen::Ref<const Eigen::MatrixXd>& Y) {
  AddBlocks(Z, Y, nullptr);
}

void ModelBuilder::AddRows(const Eigen::Ref<const Eigen::MatrixXd>& Z,
                           const Eigen::Ref<const Eigen::MatrixXd>& Y,
                           const Eigen::Ref<const Eigen::VectorXd>& weights) {
  if (weights.size() != Z.rows()) {
    throw Error("fit: expected one weight per row (" + std::to_string(Z.rows()) + "), got " +
                std::to_string(weights.size()));
  }
  if (!weights.allFinite() || (weights.array() < 0.0).any()) {
    throw Error("fit: expected finite row weights >= 0");
  }
  AddBlocks(Z, Y, &weights);
}

void ModelBuilder::AddBlocks(const Eigen::Ref<const Eigen::MatrixXd>& Z,
                             const Eigen::Ref<const Eigen::MatrixXd>& Y,
                             const Eigen::Ref<const Eigen::VectorXd>* weights) {
  if (Z.cols() != num_inputs() || Y.cols() != num_targets()) {
    throw Error("fit: expected rows of " + std::to_string(num_inputs()) + " inputs and " +
                std::to_string(num_targets()) + " targets, got " + std::to_string(Z.cols()) +
                " and " + std::to_string(Y.cols()));
  }
  if (Z.rows() != Y.rows()) {
    throw Error("fit: expected as many rows of targets as of inputs, got " +
                std::to_string(Y.rows()) + " and " + std::to_string(Z.rows()));
  }
  if (!Z.allFinite() || !Y.allFinite()) throw Error("fit: inputs and targets must be finite");
  if (Z.rows() == 0) return;

  // Blocks of the statistics' size (statistics.h): about 64 KiB of features for a small
  // library, which stay in cache and reuse the same buffers below malloc's mmap threshold
  // (a new builder takes heap memory already mapped rather than faulting in fresh pages);
  // about 4 MiB for a large one, where the Gram's rank-k update needs many rows.
  const Eigen::Index block_rows = stats_.block_rows();
  for (Eigen::Index begin = 0; begin < Z.rows(); begin += block_rows) {
    const Eigen::Index rows = std::min(block_rows, Z.rows() - begin);
    const auto z = Z.middleRows(begin, rows);

    // Features, targets (changes in delta mode) and the training domain of the inputs.
    const auto start = Clock::now();
    psi_.resize(rows, basis_.num_features());
    basis_.EvaluateRows(z, psi_);
    y_ = Y.middleRows(begin, rows);
    for (int i = 0; i < num_targets(); ++i) {
      if (delta_index_[i] >= 0) y_.col(i) -= z.col(delta_index_[i]);
    }
    if (weights == nullptr) {
      input_min_ = input_min_.cwiseMin(z.colwise().minCoeff().transpose());
      input_max_ = input_max_.cwiseMax(z.colwise().maxCoeff().transpose());
    } else {
      for (Eigen::Index r = 0; r < rows; ++r) {
        if ((*weights)[begin + r] == 0.0) continue;
        input_min_ = input_min_.cwiseMin(z.row(r).transpose());
        input_max_ = input_max_.cwiseMax(z.row(r).transpose());
      }
    }
    const auto gram_start = Clock::now();
    timing_.features += std::chrono::duration<double>(gram_start - start).count();

    // The shared Gram, cross products and target moments.
    if (weights == nullptr) {
      stats_.AddRows(psi_, y_);
    } else {
      stats_.AddRows(psi_, y_, weights->segment(begin, rows));
    }
    timing_.gram += SecondsSince(gram_start);
  }
}

void ModelBuilder::Transform(
    const Eigen::Ref<const Eigen::VectorXd>& z, const Eigen::Ref<const Eigen::VectorXd>& y,
    Eigen::Ref<Eigen::VectorXd> psi,  // NOLINT(performance-unnecessary-value-param): a writable
                                      // view, by value as Eigen's Ref is meant
    Eigen::Ref<Eigen::VectorXd> y_fit) const {  // NOLINT(performance-unnecessary-value-param)
  assert(z.size() == num_inputs() && y.size() == num_targets());
  assert(psi.size() == basis_.num_features() && y_fit.size() == num_targets());
  Eigen::VectorXd scratch(basis_.scratch_size());
  Transform(z, y, psi, y_fit, scratch);
}

void ModelBuilder::Transform(
    const Eigen::Ref<const Eigen::VectorXd>& z, const Eigen::Ref<const Eigen::VectorXd>& y,
    Eigen::Ref<Eigen::VectorXd> psi,      // NOLINT(performance-unnecessary-value-param): a
    Eigen::Ref<Eigen::VectorXd> y_fit,    // writable view, by value as Eigen's Ref is meant
    Eigen::Ref<Eigen::VectorXd> scratch)  // NOLINT(performance-unnecessary-value-param)
    const {
  assert(z.size() == num_inputs() && y.size() == num_targets());
  assert(psi.size() == basis_.num_features() && y_fit.size() == num_targets());
  assert(scratch.size() == basis_.scratch_size());
  basis_.Evaluate(z, psi, scratch);
  y_fit = y;
  for (int i = 0; i < num_targets(); ++i) {
    if (delta_index_[i] >= 0) y_fit[i] -= z[delta_index_[i]];
  }
}

void ModelBuilder::SetStatistics(const SufficientStatistics& stats,
                                 const Eigen::VectorXd& input_min,
                                 const Eigen::VectorXd& input_max) {
  if (stats.num_features() != basis_.num_features() || stats.num_outputs() != num_targets() ||
      input_min.size() != num_inputs() || input_max.size() != num_inputs()) {
    throw Error("fit: expected statistics of " + std::to_string(basis_.num_features()) +
                " features and " + std::to_string(num_targets()) + " targets and a box of " +
                std::to_string(num_inputs()) + " inputs, got " +
                std::to_string(stats.num_features()) + ", " + std::to_string(stats.num_outputs()) +
                " and " + std::to_string(input_min.size()) + ", " +
                std::to_string(input_max.size()));
  }
  stats_ = stats;
  input_min_ = input_min;
  input_max_ = input_max;
  timing_ = FitTiming{};
}

// The regression over the kept inputs: features standardized (or not), centred moments.
struct ModelBuilder::Problem {
  std::vector<DroppedInput> dropped;
  std::vector<int> kept_inputs;  // indices into z
  std::vector<std::string> state, action;
  std::vector<ActionKind> action_kinds;  // of the kept actions
  std::optional<Basis> basis;            // over the kept inputs
  std::vector<int> kept_targets;         // indices into the builder's targets
  // Rows (of weight > 0), LARS's sample limit, and N, the sum of their weights (n unweighted).
  long n = 0;
  double weight = 0.0;
  Eigen::VectorXd mean_x, scale;  // (k) feature means and column scales
  Eigen::VectorXd mean_y;         // (n_y)
  Eigen::MatrixXd gram;           // (k x k) of the scaled centred features
  Eigen::MatrixXd xty;            // (k x n_y)
  Eigen::MatrixXd syy;            // (n_y x n_y)
  int usable_features = 0;        // features that are not constant

  // Coefficients in original units and the intercept from scaled coefficients beta.
  Eigen::VectorXd Unscale(const Eigen::VectorXd& beta) const { return beta.cwiseQuotient(scale); }
  double Intercept(int output, const Eigen::VectorXd& w) const {
    return mean_y[output] - w.dot(mean_x);
  }
};

ModelBuilder::Problem ModelBuilder::Prepare() const {
  Problem p;
  p.n = count();
  p.weight = stats_.weight();
  if (p.n == 0) throw Error("fit: no data rows");
  // One row makes every input look constant; say what is really missing.
  const bool lasso = options_.method == FitMethod::kLasso;
  const char* smaller = basis_.degree() > 0 ? "a lower degree" : "a smaller library";
  if (p.n == 1) {
    const int k = basis_.num_features();
    throw Error(lasso
                    ? "fit: 1 sample is too few for " + std::to_string(k) + " features: at least " +
                          std::to_string(k + 1) + " are needed (a longer log, or " + smaller + ")"
                    : std::string("fit: 1 sample is too few for a ridge fit: at least 2 are "
                                  "needed (one goes to the intercept)"));
  }

  // Set aside constant inputs, as the paper ignores state variables that remain constant,
  // or keep them with their features out of the path.
  const int n_s = static_cast<int>(state_.size());
  std::vector<char> constant_input(num_inputs(), false);
  for (int j = 0; j < num_inputs(); ++j) {
    const double spread = input_max_[j] - input_min_[j];
    const double magnitude = std::max(std::abs(input_min_[j]), std::abs(input_max_[j]));
    const std::string& name = basis_.input_names()[j];
    constant_input[j] = IsConstant(spread, magnitude, options_.constant_tolerance) ? 1 : 0;
    if (constant_input[j] && !options_.keep_constant_inputs) {
      p.dropped.push_back({name, "constant"});
    } else {
      p.kept_inputs.push_back(j);
      (j < n_s ? p.state : p.action).push_back(name);
      if (j >= n_s) p.action_kinds.push_back(action_kind(j - n_s));
    }
  }
  if (std::all_of(constant_input.begin(), constant_input.begin() + n_s, [](char c) { return c; })) {
    throw Error("fit: every state input is constant (" + std::to_string(n_s) +
                " state inputs): nothing to learn from");
  }
  // Targets that are the next values of a dropped state input go too.
  std::set<std::string> dropped_names;
  for (const auto& d : p.dropped) dropped_names.insert(d.name);
  for (int i = 0; i < num_targets(); ++i) {
    const bool is_dropped_state =
        dropped_names.contains(targets_[i]) &&
        std::find(state_.begin(), state_.end(), targets_[i]) != state_.end();
    if (!is_dropped_state) p.kept_targets.push_back(i);
  }
  if (p.kept_targets.empty()) throw Error("fit: every target is a constant state variable");

  // The kept features are those over kept inputs: a subsequence of the full library, the
  // library its specification makes over the kept inputs.
  std::vector<int> full_index;
  if (p.dropped.empty()) {
    p.basis.emplace(basis_);
    full_index.resize(basis_.num_features());
    for (int m = 0; m < basis_.num_features(); ++m) full_index[m] = m;
  } else {
    try {
      p.basis.emplace(basis_.Restrict(p.kept_inputs, &full_index));
    } catch (const BasisError& e) {
      std::vector<std::string> dropped;
      for (const auto& d : p.dropped) dropped.push_back(d.name);
      throw Error("fit: the library " + Quoted(basis_.ToString()) +
                  " has no feature over the inputs that are not constant (set aside: " +
                  JoinNames(dropped) + ")");
    }
  }
  const int k = p.basis->num_features();
  // Features of a kept constant input stay out of the path; the others need k + 1 samples
  // for the lasso's criteria (ridge is defined on any number of samples).
  std::vector<char> of_constant_input(k, false);
  for (int m = 0; m < k; ++m) {
    for (int j = 0; j < p.basis->num_inputs(); ++j) {
      if (constant_input[p.kept_inputs[j]] && p.basis->UsesInput(m, j)) of_constant_input[m] = 1;
    }
  }
  const int free =
      k - static_cast<int>(std::count(of_constant_input.begin(), of_constant_input.end(), true));
  if (lasso && p.n < free + 1) {
    throw Error("fit: " + std::to_string(p.n) + " samples are too few for " + std::to_string(free) +
                " features: at least " + std::to_string(free + 1) +
                " are needed (a longer log, or " + smaller + ")");
  }
  if (lasso && p.weight < free + 1) {
    std::ostringstream weight;
    weight << p.weight;
    throw Error("fit: the weights of the " + std::to_string(p.n) + " samples sum to " +
                weight.str() + ", too few for " + std::to_string(free) + " features: at least " +
                std::to_string(free + 1) + " are needed (a longer memory or window)");
  }

  // Moments of the kept features and targets.
  const int n_y = static_cast<int>(p.kept_targets.size());
  p.mean_x.resize(k);
  p.gram.resize(k, k);
  p.xty.resize(k, n_y);
  p.mean_y.resize(n_y);
  p.syy.resize(n_y, n_y);
  // Column by column: contiguous reads and writes of the k x k Gram.
  for (int b = 0; b < k; ++b) {
    for (int a = 0; a < k; ++a) p.gram(a, b) = stats_.sxx()(full_index[a], full_index[b]);
  }
  for (int a = 0; a < k; ++a) {
    p.mean_x[a] = stats_.mean_x()[full_index[a]];
    for (int i = 0; i < n_y; ++i) p.xty(a, i) = stats_.sxy()(full_index[a], p.kept_targets[i]);
  }
  for (int i = 0; i < n_y; ++i) {
    p.mean_y[i] = stats_.mean_y()[p.kept_targets[i]];
    for (int j = 0; j < n_y; ++j) p.syy(i, j) = stats_.syy()(p.kept_targets[i], p.kept_targets[j]);
  }

  // Constant features (x^2 of a +-1 input, say) and the features of a kept constant input
  // are zeroed: LARS sets them aside. Standardize the others to unit variance, so that
  // units do not decide what enters.
  p.scale = Eigen::VectorXd::Ones(k);
  for (int a = 0; a < k; ++a) {
    const double sd = std::sqrt(std::max(p.gram(a, a), 0.0) / p.weight);
    if (of_constant_input[a] || sd == 0.0 ||
        IsConstant(sd, std::abs(p.mean_x[a]), options_.constant_tolerance)) {
      p.gram.row(a).setZero();
      p.gram.col(a).setZero();
      p.xty.row(a).setZero();
      continue;
    }
    ++p.usable_features;
    if (options_.standardize) p.scale[a] = sd;
  }
  const Eigen::VectorXd inv = p.scale.cwiseInverse();
  p.gram = inv.asDiagonal() * p.gram * inv.asDiagonal();
  p.xty = inv.asDiagonal() * p.xty;
  return p;
}

FeatureModel ModelBuilder::Fit(FitSummary* summary, std::vector<OutputPath>* paths) const {
  try {
    return FitWithinMemory(summary, paths);
  } catch (const std::bad_alloc&) {
    throw Error("fit: out of memory: " + FitSize(num_features(), num_targets()));
  }
}

FeatureModel ModelBuilder::FitWithinMemory(FitSummary* summary,
                                           std::vector<OutputPath>* paths) const {
  const auto start = Clock::now();
  const bool ridge = options_.method == FitMethod::kRidge;
  if (ridge && paths != nullptr) {
    throw Error("fit: a ridge fit has no lasso path (paths are the lasso's: method lasso)");
  }
  const Problem p = Prepare();
  const int k = p.basis->num_features();
  const int n_y = static_cast<int>(p.kept_targets.size());
  const double n = p.weight;
  // LARS's alpha is max |c_j| / rows; with weights, the lasso's is max |c_j| / N.
  const double alpha_scale = static_cast<double>(p.n) / p.weight;
  // Ridge: one eigendecomposition of the Gram for every output; the lasso: least squares.
  std::optional<RidgeGcv> gcv;
  LeastSquaresFit ols;
  if (ridge) {
    gcv.emplace(p.gram, p.weight, options_.ridge, p.n);
  } else {
    ols = LeastSquares(p.gram, p.xty);
  }

  FeatureModelData data;
  data.state = p.state;
  data.action = p.action;
  data.action_kinds = p.action_kinds;
  data.target_mode = options_.target_mode;
  data.basis = p.basis->ToString();
  FitSummary fit;
  fit.method = options_.method;
  fit.criterion = options_.criterion;
  fit.standardize = options_.standardize;
  fit.dropped = p.dropped;
  fit.samples = p.n;
  Eigen::MatrixXd beta_chosen(k, n_y);
  std::vector<OutputFit> outs(n_y);
  // The paths' stopping rule; by default whole paths for a small library.
  PathStop rule = options_.path_stop;
  if (rule == PathStop::kAuto)
    rule = k >= dense::kLargeFeatures ? PathStop::kCapped : PathStop::kFull;
  // Every output's model from the shared statistics alone: on several threads unless the
  // paths are kept (in order), each output computed exactly as on one.
  const auto solve = [&](int i) {
    const double yty = p.syy(i, i);
    OutputFit& out = outs[i];
    out.target = targets_[p.kept_targets[i]];
    if (ridge) {
      // The penalty of least GCV, and its coefficients.
      const RidgeSolution chosen = gcv->Choose(p.xty.col(i), yty);
      beta_chosen.col(i) = chosen.coefficients;
      out.criterion_value = chosen.gcv;
      out.alpha = chosen.alpha;
      out.df = chosen.df;
      out.rss = chosen.rss;
    } else if (options_.criterion == Criterion::kOls) {
      const double ols_rss = ResidualSumOfSquares(yty, ols.beta.col(i), p.xty.col(i));
      // No selection: every usable feature, and no criterion value.
      beta_chosen.col(i) = ols.beta.col(i);
      out.rss = ols_rss;
      out.criterion_value = std::numeric_limits<double>::quiet_NaN();
      out.knots = 1;
      if (paths != nullptr) paths->push_back(Describe(p, LassoPathOf(p, i), ols_rss, i));
    } else {
      // The criterion's knot, knot by knot as LARS reaches them unless the path is kept.
      const double ols_rss = ResidualSumOfSquares(yty, ols.beta.col(i), p.xty.col(i));
      KnotCriterionOptions criterion_options;
      criterion_options.ols_rss_error = LeastSquaresRssError(ols, k, yty);
      const KnotCriterion score(options_.criterion, p.weight, yty, ols_rss, p.usable_features,
                                criterion_options);
      KnotChooser chooser(score);
      LarsKnot chosen;
      // The stopping rule (docs/learning.md, section 5): end the path at the first knot
      // that settles the choice (KnotChooser::Settled) or, capped, that has more than
      // twice the nonzero coefficients of the best so far, and ten.
      const auto consider = [&](const LarsKnot& knot) {
        if (chooser.Consider(knot)) chosen = knot;
        return !chooser.Ends(knot, rule);
      };
      if (paths == nullptr) {
        LassoPath(p.gram, p.xty.col(i), yty, p.n, options_.lars, consider);
      } else {
        LarsPath path = LassoPathOf(p, i);
        for (const LarsKnot& knot : path.knots) {
          if (chooser.Consider(knot)) chosen = knot;
        }
        paths->push_back(Describe(p, std::move(path), ols_rss, i));
      }
      beta_chosen.col(i) = chosen.coefficients;
      out.criterion_value = chooser.value();
      out.knots = chooser.count();
      out.rss = chosen.rss;
      out.alpha = chosen.alpha * alpha_scale;
    }
    out.r2 = yty > 0.0 ? 1.0 - out.rss / yty : 1.0;
  };
  if (paths != nullptr) {
    for (int i = 0; i < n_y; ++i) solve(i);
  } else {
    // By default one thread per core for a large library; for a small one (the paper's ten
    // paths take about 10 ms) the caller's thread alone, so that a refit beside a control
    // loop (online_learner.h) keeps to one core.
    const int cores = static_cast<int>(std::max(1U, std::thread::hardware_concurrency()));
    const int automatic = k >= dense::kLargeFeatures ? cores : 1;
    ForEachIndex(n_y, options_.threads > 0 ? options_.threads : automatic, solve);
  }
  for (int i = 0; i < n_y; ++i) {
    OutputModel model;
    model.target = outs[i].target;
    model.coefficients = p.Unscale(beta_chosen.col(i));
    model.intercept = p.Intercept(i, model.coefficients);
    data.outputs.push_back(std::move(model));
    fit.outputs.push_back(std::move(outs[i]));
  }

  // Noise covariance of the chosen models' residuals, from the moments alone:
  // Sigma = (Syy - B^T C - C^T B + B^T G B) / N.
  const Eigen::MatrixXd cross = beta_chosen.transpose() * p.xty;
  Eigen::MatrixXd sigma =
      (p.syy - cross - cross.transpose() + beta_chosen.transpose() * p.gram * beta_chosen) / n;
  sigma = 0.5 * (sigma + sigma.transpose());
  sigma.diagonal() = sigma.diagonal().cwiseMax(0.0);
  data.noise_covariance = sigma;

  // Training box of the kept inputs.
  data.input_min.resize(static_cast<Eigen::Index>(p.kept_inputs.size()));
  data.input_max.resize(static_cast<Eigen::Index>(p.kept_inputs.size()));
  for (Eigen::Index j = 0; j < data.input_min.size(); ++j) {
    data.input_min[j] = input_min_[p.kept_inputs[j]];
    data.input_max[j] = input_max_[p.kept_inputs[j]];
  }
  FeatureModel model(std::move(data));
  fit.timing = timing_;
  fit.timing.paths = SecondsSince(start);
  fit.timing.total = fit.timing.features + fit.timing.gram + fit.timing.paths;
  if (summary != nullptr) *summary = std::move(fit);
  return model;
}

OutputPath ModelBuilder::Path(int target) const {
  if (target < 0 || target >= num_targets()) {
    throw Error("path: target index " + std::to_string(target) + " out of range");
  }
  const Problem p = Prepare();
  const auto it = std::find(p.kept_targets.begin(), p.kept_targets.end(), target);
  if (it == p.kept_targets.end()) {
    throw Error("path: target " + Quoted(targets_[target]) + " is a constant state variable");
  }
  // All targets' least squares at once, as Fit() solves them, so that the criterion
  // values agree to the last bit.
  const int i = static_cast<int>(it - p.kept_targets.begin());
  const Eigen::MatrixXd beta_ols = LeastSquares(p.gram, p.xty).beta;
  const double ols_rss = ResidualSumOfSquares(p.syy(i, i), beta_ols.col(i), p.xty.col(i));
  return Describe(p, LassoPathOf(p, i), ols_rss, i);
}

std::vector<OutputPath> ModelBuilder::Paths() const {
  std::vector<OutputPath> paths;
  Fit(nullptr, &paths);
  return paths;
}

LarsPath ModelBuilder::LassoPathOf(const Problem& p, int i) const {
  return LassoPath(p.gram, p.xty.col(i), p.syy(i, i), p.n, options_.lars);
}

OutputPath ModelBuilder::Describe(const Problem& p, LarsPath path, double ols_rss, int i) const {
  OutputPath out;
  out.target = targets_[p.kept_targets[i]];
  out.features = p.basis->feature_names();
  out.dropped = p.dropped;
  out.path = std::move(path);
  if (options_.criterion != Criterion::kOls) {
    Selection sel =
        SelectKnot(out.path, options_.criterion, p.weight, p.syy(i, i), ols_rss, p.usable_features);
    out.criterion = std::move(sel.values);
    out.chosen = sel.knot;
  }
  const double alpha_scale = static_cast<double>(p.n) / p.weight;
  for (LarsKnot& knot : out.path.knots) {
    knot.alpha *= alpha_scale;
    knot.coefficients = p.Unscale(knot.coefficients);
    out.intercepts.push_back(p.Intercept(i, knot.coefficients));
  }
  return out;
}

}  // namespace cml
