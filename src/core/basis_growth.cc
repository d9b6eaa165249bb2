#include "cml/basis_growth.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>
#include <set>
#include <utility>

#include "cml/basis.h"
#include "cml/error.h"

namespace cml {
namespace {

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

struct RoundFit {
  FeatureModel model;
  FitSummary summary;
  double criterion = 0.0;  // summed over the outputs
};

RoundFit FitLibrary(const std::vector<std::string>& state, const std::vector<std::string>& action,
                    const std::vector<std::string>& targets,
                    const Eigen::Ref<const Eigen::MatrixXd>& Z,
                    const Eigen::Ref<const Eigen::MatrixXd>& Y, FitOptions options,
                    const std::string& spec) {
  options.basis = spec;
  ModelBuilder builder(state, action, targets, options);
  builder.AddRows(Z, Y);
  FitSummary summary;
  FeatureModel model = builder.Fit(&summary);
  double criterion = 0.0;
  for (const OutputFit& out : summary.outputs) criterion += out.criterion_value;
  return {std::move(model), std::move(summary), criterion};
}

// The largest power of one factor in the product of features a and b (their factors sorted
// by input, kind and frequency; equal functions merge).
int MergedPower(const Basis& basis, int a, int b) {
  int largest = 0;
  for (int t = basis.factor_begin(a); t < basis.factor_begin(a + 1); ++t) {
    const BasisFactor& f = basis.factor(t);
    int power = f.power;
    for (int u = basis.factor_begin(b); u < basis.factor_begin(b + 1); ++u) {
      const BasisFactor& g = basis.factor(u);
      if (g.input == f.input && g.kind == f.kind && g.frequency == f.frequency) power += g.power;
    }
    largest = std::max(largest, power);
  }
  return largest;
}

// The products of the features some output selects with each other, with each input and
// with each feature of the starting library (over the model's inputs), those the library
// lacks, as a library over the model's inputs; at most max_candidates products are made, in
// this order: pairs (a, b) of selected features, a <= b, then a times each input, then a
// times each starting feature.
std::optional<Basis> Proposals(const FeatureModel& model, const Basis& start, int max_candidates) {
  const Basis& basis = model.basis();
  std::vector<int> used;
  for (int m = 0; m < basis.num_features(); ++m) {
    if ((model.W().col(m).array() != 0.0).any()) used.push_back(m);
  }
  std::vector<std::string> products;
  const auto add = [&](const std::string& product) {
    if (static_cast<int>(products.size()) < max_candidates) products.push_back(product);
  };
  for (std::size_t i = 0; i < used.size(); ++i) {
    for (std::size_t j = i; j < used.size(); ++j) {
      if (MergedPower(basis, used[i], used[j]) > kMaxBasisDegree) continue;  // beyond z^32
      add(basis.feature_spec(used[i]) + "*" + basis.feature_spec(used[j]));
    }
  }
  for (const int a : used) {
    for (int j = 0; j < basis.num_inputs(); ++j) {
      if (basis.powers()(a, j) >= kMaxBasisDegree) continue;
      add(basis.feature_spec(a) + "*" + SpecVariable(basis.input_names()[j]));
    }
  }
  for (const int a : used) {
    for (int b = 0; b < start.num_features(); ++b) {
      const int m = basis.FindFeature(start.feature_name(b));
      if (m >= 0 && MergedPower(basis, a, m) <= kMaxBasisDegree) {
        add(basis.feature_spec(a) + "*" + start.feature_spec(b));
      }
    }
  }
  if (products.empty()) return std::nullopt;
  std::string spec;
  for (const std::string& p : products) spec += (spec.empty() ? "" : " + ") + p;
  const Basis all(basis.input_names(), spec);
  // Those the library already has are no proposal.
  std::set<std::string> have;
  for (int m = 0; m < basis.num_features(); ++m) have.insert(basis.feature_name(m));
  std::vector<std::string> fresh;
  for (int m = 0; m < all.num_features(); ++m) {
    if (!have.contains(all.feature_name(m))) fresh.push_back(all.feature_spec(m));
  }
  if (fresh.empty()) return std::nullopt;
  spec.clear();
  for (const std::string& p : fresh) spec += (spec.empty() ? "" : " + ") + p;
  return Basis(basis.input_names(), spec);
}

// Shifted sums for centred cross products: sum (a - K_a)(b - K_b) over the rows, with K the
// first row, so that large means cancel nothing; the centred product is then
// S_ab - s_a s_b / N.
struct Moments {
  Eigen::RowVectorXd shift, sum;
  void Add(Eigen::MatrixXd& block) {
    if (shift.size() == 0) {
      shift = block.row(0);
      sum = Eigen::RowVectorXd::Zero(block.cols());
    }
    block.rowwise() -= shift;
    sum += block.colwise().sum();
  }
};
Eigen::MatrixXd Centred(const Eigen::MatrixXd& cross, const Moments& a, const Moments& b,
                        double n) {
  return cross - a.sum.transpose() * b.sum / n;
}

// The estimated criterion gain of adding each candidate c to each output's model (candidates
// x outputs): with r the output's residual and X the features some output selects, the
// least-squares decrease of the residual by c's part orthogonal to X, c_perp, over the rows
// given, and the gain on all N samples:
//   f = (c_perp^T r)^2 / (|c_perp|^2 |r|^2),   gain = -N log(1 - f) - log N,
// the fall of N log(RSS) less the log N a feature costs under BIC (2 under AIC). 0 for a
// candidate in the span of X or constant, or an output fitted exactly. One pass over the
// rows in blocks (memory independent of N).
Eigen::MatrixXd CandidateGains(const FeatureModel& model, const Basis& candidates,
                               const Eigen::MatrixXd& Zm, const Eigen::MatrixXd& Ym, double samples,
                               double feature_cost) {
  const Eigen::Index n = Zm.rows();
  const double dn = static_cast<double>(n);
  const int k = candidates.num_features();
  const int n_y = model.num_outputs();
  const int n_s = model.num_state();
  std::vector<int> used;
  for (int m = 0; m < model.num_features(); ++m) {
    if ((model.W().col(m).array() != 0.0).any()) used.push_back(m);
  }
  const int k_u = static_cast<int>(used.size());

  // Residuals of the model's predictions.
  Eigen::MatrixXd R(n, n_y);
  {
    const auto ws = model.MakeWorkspace();
    Eigen::VectorXd y(n_y);
    for (Eigen::Index r = 0; r < n; ++r) {
      model.Predict(Zm.row(r).head(n_s).transpose(), Zm.row(r).tail(Zm.cols() - n_s).transpose(), y,
                    *ws);
      R.row(r) = Ym.row(r) - y.transpose();
    }
  }
  const Eigen::RowVectorXd r_mean = R.colwise().mean();
  R.rowwise() -= r_mean;
  const Eigen::RowVectorXd r_ss = R.colwise().squaredNorm();

  // Cross products of candidates C, selected features X and residuals, in blocks of about
  // 4 MiB of candidate values.
  const Eigen::Index block =
      std::max<Eigen::Index>(16, (Eigen::Index{1} << 19) / std::max(1, k + k_u));
  Eigen::MatrixXd C, Psi, X(0, k_u);
  Moments mc, mx;
  Eigen::RowVectorXd cc = Eigen::RowVectorXd::Zero(k);
  Eigen::MatrixXd cr = Eigen::MatrixXd::Zero(k, n_y), cx = Eigen::MatrixXd::Zero(k, k_u);
  Eigen::MatrixXd xx = Eigen::MatrixXd::Zero(k_u, k_u), xr = Eigen::MatrixXd::Zero(k_u, n_y);
  for (Eigen::Index begin = 0; begin < n; begin += block) {
    const Eigen::Index rows = std::min(block, n - begin);
    const auto z = Zm.middleRows(begin, rows);
    const auto r = R.middleRows(begin, rows);
    C.resize(rows, k);
    candidates.EvaluateRows(z, C);
    Psi.resize(rows, model.num_features());
    model.basis().EvaluateRows(z, Psi);
    X.resize(rows, k_u);
    for (int u = 0; u < k_u; ++u) X.col(u) = Psi.col(used[u]);
    mc.Add(C);
    mx.Add(X);
    cc += C.colwise().squaredNorm();
    cr.noalias() += C.transpose() * r;
    cx.noalias() += C.transpose() * X;
    xx.noalias() += X.transpose() * X;
    xr.noalias() += X.transpose() * r;
  }
  // Centred: R has mean zero already, so the cross products with it need no correction.
  const Eigen::RowVectorXd c_ss =
      (cc.array() - mc.sum.array().square() / dn).cwiseMax(0.0).matrix();
  cx = Centred(cx, mc, mx, dn);
  xx = Centred(xx, mx, mx, dn);

  // Project out X: with G = X^T X = L L^T (scaled to unit diagonal for conditioning),
  // V = L^-1 X^T C, |c_perp|^2 = |c|^2 - |V_c|^2, c_perp^T r = c^T r - V_c^T L^-1 X^T r.
  Eigen::VectorXd d = xx.diagonal().cwiseMax(0.0).cwiseSqrt();
  for (int u = 0; u < k_u; ++u) d[u] = d[u] > 0.0 ? 1.0 / d[u] : 0.0;
  Eigen::MatrixXd g = d.asDiagonal() * xx * d.asDiagonal();
  g.diagonal().array() += 1e-10;
  const Eigen::LLT<Eigen::MatrixXd> llt(g);
  Eigen::MatrixXd V = d.asDiagonal() * cx.transpose();  // k_u x k
  Eigen::MatrixXd W = d.asDiagonal() * xr;              // k_u x n_y
  if (k_u > 0) {
    llt.matrixL().solveInPlace(V);
    llt.matrixL().solveInPlace(W);
  }
  const Eigen::RowVectorXd perp_ss = c_ss - V.colwise().squaredNorm();
  const Eigen::MatrixXd perp_r = cr - V.transpose() * W;  // k x n_y

  Eigen::MatrixXd gain = Eigen::MatrixXd::Zero(k, n_y);
  for (int m = 0; m < k; ++m) {
    // A candidate within 1e-8 of X's span (or constant) adds nothing it can be trusted with.
    const double mean = mc.shift[m] + mc.sum[m] / dn;
    const double scale = std::max(mean * mean * dn, c_ss[m]);
    if (!(c_ss[m] > 1e-18 * scale) || !(perp_ss[m] > 1e-8 * c_ss[m])) continue;
    for (int i = 0; i < n_y; ++i) {
      if (!(r_ss[i] > 0.0)) continue;
      const double f = std::min(perp_r(m, i) * perp_r(m, i) / (perp_ss[m] * r_ss[i]), 1.0 - 1e-15);
      const double g_i = -samples * std::log1p(-f) - feature_cost;
      if (std::isfinite(g_i) && g_i > 0.0) gain(m, i) = g_i;
    }
  }
  return gain;
}

// The candidates to add: each output's best in turn (largest gain first, ties to the earlier
// candidate; only gains > 0), those already taken skipped, until count are taken.
std::vector<int> RoundRobin(const Eigen::MatrixXd& score, int count) {
  const int k = static_cast<int>(score.rows());
  const int n_y = static_cast<int>(score.cols());
  std::vector<std::vector<int>> order(n_y);
  for (int i = 0; i < n_y; ++i) {
    for (int m = 0; m < k; ++m) {
      if (score(m, i) > 0.0) order[i].push_back(m);
    }
    std::stable_sort(order[i].begin(), order[i].end(),
                     [&](int a, int b) { return score(a, i) > score(b, i); });
  }
  std::vector<int> chosen;
  std::vector<char> taken(k, 0);
  std::vector<std::size_t> next(n_y, 0);
  bool any = true;
  while (static_cast<int>(chosen.size()) < count && any) {
    any = false;
    for (int i = 0; i < n_y && static_cast<int>(chosen.size()) < count; ++i) {
      while (next[i] < order[i].size() && taken[order[i][next[i]]]) ++next[i];
      if (next[i] == order[i].size()) continue;
      const int m = order[i][next[i]++];
      taken[m] = 1;
      chosen.push_back(m);
      any = true;
    }
  }
  std::sort(chosen.begin(), chosen.end());
  return chosen;
}

}  // namespace

void GrowthOptions::Validate() const {
  const auto check = [](bool ok, const std::string& what) {
    if (!ok) throw Error("basis growth: " + what);
  };
  check(max_rounds >= 1, "expected max_rounds >= 1, got " + std::to_string(max_rounds));
  check(features_per_round >= 0, "expected features_per_round >= 0 (0: 4 per output), got " +
                                     std::to_string(features_per_round));
  check(max_features >= 1, "expected max_features >= 1, got " + std::to_string(max_features));
  check(max_candidates >= 1, "expected max_candidates >= 1, got " + std::to_string(max_candidates));
  check(std::isfinite(min_improvement) && min_improvement >= 0.0,
        "expected min_improvement >= 0, got " + std::to_string(min_improvement));
}

GrowthResult GrowBasis(const std::vector<std::string>& state,
                       const std::vector<std::string>& action,
                       const std::vector<std::string>& targets,
                       const Eigen::Ref<const Eigen::MatrixXd>& Z,
                       const Eigen::Ref<const Eigen::MatrixXd>& Y, const FitOptions& options,
                       const GrowthOptions& growth) {
  growth.Validate();
  options.Validate();
  if (options.method != FitMethod::kLasso || options.criterion == Criterion::kOls) {
    throw Error(
        "basis growth: needs a selection, the lasso with a criterion (method lasso, criterion "
        "not ols): it grows from the features the outputs select");
  }
  if (Z.rows() != Y.rows() || Z.cols() != static_cast<Eigen::Index>(state.size() + action.size()) ||
      Y.cols() != static_cast<Eigen::Index>(targets.size())) {
    throw Error("basis growth: expected rows of " + std::to_string(state.size() + action.size()) +
                " inputs and " + std::to_string(targets.size()) + " targets, got " +
                std::to_string(Z.cols()) + " and " + std::to_string(Y.cols()) + " columns, " +
                std::to_string(Z.rows()) + " and " + std::to_string(Y.rows()) + " rows");
  }
  std::vector<std::string> inputs = state;
  inputs.insert(inputs.end(), action.begin(), action.end());

  // Round 0: the starting library.
  auto start = Clock::now();
  Basis library(inputs, options.BasisSpec());
  RoundFit best = FitLibrary(state, action, targets, Z, Y, options, library.ToString());
  const Basis start_library = best.model.basis();  // over the inputs kept
  std::vector<GrowthRound> rounds(1);
  rounds[0].features = library.num_features();
  rounds[0].criterion = best.criterion;
  rounds[0].seconds = SecondsSince(start);
  const int per_round = growth.features_per_round > 0
                            ? growth.features_per_round
                            : std::max(8, 4 * static_cast<int>(targets.size()));
  std::string stop = kGrowthMaxRounds;

  for (int r = 1; r <= growth.max_rounds; ++r) {
    start = Clock::now();
    const int budget = std::min(per_round, growth.max_features - library.num_features());
    if (budget <= 0) {
      stop = kGrowthMaxFeatures;
      break;
    }
    // The scored rows (evenly spaced) over the model's inputs (constant ones set aside), its
    // outputs' targets.
    const FeatureModel& model = best.model;
    const Eigen::Index n = Z.rows();
    const Eigen::Index scored =
        growth.score_rows > 0 ? std::min<Eigen::Index>(n, growth.score_rows) : n;
    std::vector<Eigen::Index> rows(scored);
    for (Eigen::Index i = 0; i < scored; ++i) rows[i] = i * n / scored;
    Eigen::MatrixXd Zm(scored, model.num_inputs()), Ym(scored, model.num_outputs());
    for (int j = 0; j < model.num_inputs(); ++j) {
      const std::string& name = j < model.num_state() ? model.state_names()[j]
                                                      : model.action_names()[j - model.num_state()];
      const Eigen::Index c = std::find(inputs.begin(), inputs.end(), name) - inputs.begin();
      for (Eigen::Index i = 0; i < scored; ++i) Zm(i, j) = Z(rows[i], c);
    }
    for (int i = 0; i < model.num_outputs(); ++i) {
      const std::string& name = model.output_names()[i];
      const Eigen::Index c = std::find(targets.begin(), targets.end(), name) - targets.begin();
      for (Eigen::Index t = 0; t < scored; ++t) Ym(t, i) = Y(rows[t], c);
    }

    // Proposals, scored against the residuals, the best added.
    const std::optional<Basis> candidates = Proposals(model, start_library, growth.max_candidates);
    if (!candidates) {
      stop = kGrowthNoCandidates;
      break;
    }
    const double feature_cost =
        options.criterion == Criterion::kAic || options.criterion == Criterion::kAicFixedVariance
            ? 2.0
            : std::log(static_cast<double>(Z.rows()));
    const Eigen::MatrixXd score =
        CandidateGains(model, *candidates, Zm, Ym, static_cast<double>(n), feature_cost);
    const std::vector<int> chosen = RoundRobin(score, budget);
    if (chosen.empty()) {
      stop = kGrowthNoCandidates;
      break;
    }
    GrowthRound round;
    round.candidates = candidates->num_features();
    std::vector<std::string> specs;
    for (const int m : chosen) {
      specs.push_back(candidates->feature_spec(m));
      round.added_features.push_back(candidates->feature_name(m));
    }
    const Basis grown = library.Extend(specs);
    round.added = grown.num_features() - library.num_features();
    round.features = grown.num_features();

    // The refit, kept when it lowers the criterion.
    RoundFit fit = FitLibrary(state, action, targets, Z, Y, options, grown.ToString());
    round.criterion = fit.criterion;
    round.accepted = fit.criterion < best.criterion - growth.min_improvement;
    round.seconds = SecondsSince(start);
    rounds.push_back(round);
    if (!round.accepted) {
      stop = kGrowthNoImprovement;
      break;
    }
    best = std::move(fit);
    library = grown;
    if (library.num_features() >= growth.max_features) {
      stop = kGrowthMaxFeatures;
      break;
    }
  }
  best.summary.growth = std::move(rounds);
  best.summary.growth_stop = stop;
  return {std::move(best.model), std::move(best.summary)};
}

}  // namespace cml
