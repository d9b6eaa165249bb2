// The safety filter and the predictive variance of exploration (exploration.h).
#include "cml/exploration.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "cml/error.h"

namespace cml {
namespace {

std::string Text(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.17g", value);
  return buffer;
}

}  // namespace

const char* ToString(FilterBand band) {
  return band == FilterBand::kInterval ? "interval" : "gaussian";
}

FilterBand ParseFilterBand(std::string_view name) {
  if (name == "gaussian") return FilterBand::kGaussian;
  if (name == "interval") return FilterBand::kInterval;
  throw Error("safety_filter.band: expected gaussian or interval, got " + Quoted(name));
}

void SafetyFilterOptions::Validate() const {
  if (!(std::isfinite(k_sd) && k_sd >= 0.0)) {
    throw Error("safety_filter.k_sd: expected a finite number of standard deviations >= 0, got " +
                Text(k_sd));
  }
  if (horizon < 1 || horizon > 50) {
    throw Error("safety_filter.horizon: expected 1 to 50 steps, got " + std::to_string(horizon));
  }
  if (action_steps < 1 || action_steps > horizon) {
    throw Error("safety_filter.action_steps: expected 1 to the horizon (" +
                std::to_string(horizon) + "), got " + std::to_string(action_steps));
  }
  if (!(trust_margin >= 0.0)) {
    throw Error("safety_filter.trust_margin: expected a number >= 0 (or infinity), got " +
                Text(trust_margin));
  }
  if (segment_points < 1 || segment_points > 64) {
    throw Error("safety_filter.segment_points: expected 1 to 64, got " +
                std::to_string(segment_points));
  }
}

const char* ToString(FilterOutcome outcome) {
  switch (outcome) {
    case FilterOutcome::kKept:
      return "kept";
    case FilterOutcome::kShrunk:
      return "shrunk";
    case FilterOutcome::kSafeAction:
      return "safe_action";
    case FilterOutcome::kBoxEnd:
      return "box_end";
    case FilterOutcome::kUncertified:
      return "uncertified";
    case FilterOutcome::kLeastUnsafe:
      return "least_unsafe";
  }
  return "?";
}

SafetyFilter::SafetyFilter(const ForwardModel& model, std::vector<SafeBound> bounds,
                           const SafetyFilterOptions& options)
    : model_(model), bounds_(std::move(bounds)), options_(options) {
  options_.Validate();
  // The rollout feeds predictions back as states: the outputs must be the states.
  if (model.output_names() != model.state_names()) {
    throw Error("safety filter: expected a model whose outputs are its states (" +
                JoinNames(model.state_names()) + "), got outputs " +
                JoinNames(model.output_names()));
  }
  for (const SafeBound& b : bounds_) {
    if (b.state < 0 || b.state >= model.num_state()) {
      throw Error("safety filter: bound on '" + b.name + "': expected a state index in [0, " +
                  std::to_string(model.num_state()) + "), got " + std::to_string(b.state));
    }
    if (std::isnan(b.min) || std::isnan(b.max) || !(b.min <= b.max) ||
        (std::isinf(b.min) && std::isinf(b.max))) {
      throw Error("safety filter: bound on '" + b.name + "' (" + b.source +
                  "): expected min <= max with a finite end, got [" + Text(b.min) + ", " +
                  Text(b.max) + "]");
    }
  }
  const int n = model.num_state();
  sigma_ = Eigen::VectorXd::Zero(n);
  const Eigen::MatrixXd& sigma = model.noise_covariance();
  for (int i = 0; i < n; ++i) sigma_[i] = std::sqrt(std::max(0.0, sigma(i, i)));
  ws_ = model.MakeWorkspace();
  s_.resize(n);
  next_.resize(n);
  band_.resize(n);
  next_band_.resize(n);
  candidate_.resize(model.num_action());
  best_.resize(model.num_action());
  trusted_.resize(model.num_action());
  low_.resize(model.num_action());
  high_.resize(model.num_action());
  A_.resize(n, n);
  P_.resize(n, n);
  AP_.resize(n, n);
}

double SafetyFilter::Margin(const Eigen::Ref<const Eigen::VectorXd>& s,
                            const Eigen::Ref<const Eigen::VectorXd>& a,
                            const Eigen::Ref<const Eigen::VectorXd>& safe) const {
  constexpr double kUnsafe = -std::numeric_limits<double>::infinity();
  s_ = s;
  band_.setZero();
  const bool gaussian = options_.band == FilterBand::kGaussian;
  if (gaussian) P_.setZero();
  double margin = std::numeric_limits<double>::infinity();
  for (int j = 0; j < options_.horizon; ++j) {
    // The next mean and the band carried through |A| plus k sigma of new noise; the candidate
    // acts first, then the safe action.
    const Eigen::Ref<const Eigen::VectorXd>& u = j < options_.action_steps ? a : safe;
    model_.Predict(s_, u, next_, *ws_);
    model_.JacobianState(s_, u, A_, *ws_);
    if (gaussian) {
      AP_.noalias() = A_ * P_;
      P_.noalias() = AP_ * A_.transpose();
      P_ += model_.noise_covariance();
      next_band_ = options_.k_sd * P_.diagonal().cwiseMax(0.0).cwiseSqrt();
    } else {
      next_band_.noalias() = A_.cwiseAbs() * band_;
      next_band_ += options_.k_sd * sigma_;
    }
    if (!next_.allFinite() || !next_band_.allFinite()) return kUnsafe;
    s_.swap(next_);
    band_.swap(next_band_);
    // The band's distance inside each bound.
    for (const SafeBound& b : bounds_) {
      const double low = s_[b.state] - band_[b.state] - b.min;
      const double high = b.max - (s_[b.state] + band_[b.state]);
      margin = std::min({margin, low, high});
    }
  }
  return margin;
}

FilterOutcome SafetyFilter::Filter(const Eigen::Ref<const Eigen::VectorXd>& s,
                                   const Eigen::Ref<const Eigen::VectorXd>& proposed,
                                   const Eigen::Ref<const Eigen::VectorXd>& safe,
                                   const Eigen::Ref<const Eigen::VectorXd>& action_min,
                                   const Eigen::Ref<const Eigen::VectorXd>& action_max,
                                   Eigen::Ref<Eigen::VectorXd> out) const {
  // The trust region: the training box of each action widened by a part of its range.
  const int n_s = model_.num_state();
  for (Eigen::Index j = 0; j < safe.size(); ++j) {
    const double widen = options_.trust_margin * (action_max[j] - action_min[j]);
    const double trained_min = model_.input_min()[n_s + j],
                 trained_max = model_.input_max()[n_s + j];
    low_[j] = std::isfinite(trained_min) && std::isfinite(widen)
                  ? std::max(action_min[j], std::min(trained_min, safe[j]) - widen)
                  : action_min[j];
    high_[j] = std::isfinite(trained_max) && std::isfinite(widen)
                   ? std::min(action_max[j], std::max(trained_max, safe[j]) + widen)
                   : action_max[j];
  }
  trusted_ = proposed.cwiseMax(low_).cwiseMin(high_);
  const bool clamped = trusted_ != proposed;
  if (Safe(s, trusted_, safe)) {
    out = trusted_;
    return clamped ? FilterOutcome::kShrunk : FilterOutcome::kKept;
  }
  // Back along the segment toward the safe action; remember the least unsafe point.
  double best_margin = -std::numeric_limits<double>::infinity();
  best_ = safe;
  const int m = options_.segment_points;
  for (int j = 1; j <= m; ++j) {
    const double lambda = 1.0 - static_cast<double>(j) / m;
    candidate_ = safe + lambda * (trusted_ - safe);
    const double margin = Margin(s, candidate_, safe);
    if (margin >= 0.0) {
      out = candidate_;
      return j == m ? FilterOutcome::kSafeAction : FilterOutcome::kShrunk;
    }
    // >=: on ties the later point, nearer the safe action.
    if (margin >= best_margin) {
      best_margin = margin;
      best_ = candidate_;
    }
  }
  // The safe action with one action moved toward an end of its range: the safe one nearest
  // the proposal.
  double nearest = std::numeric_limits<double>::infinity();
  bool found = false;
  for (Eigen::Index j = 0; j < safe.size(); ++j) {
    const double range = action_max[j] - action_min[j];
    if (!(range > 0.0)) continue;
    for (int i = 1; i <= 2 * m; ++i) {
      const double end = i <= m ? low_[j] : high_[j];
      const double fraction = static_cast<double>(i <= m ? i : i - m) / m;
      candidate_ = safe;
      candidate_[j] = safe[j] + fraction * (end - safe[j]);
      const double margin = Margin(s, candidate_, safe);
      if (margin >= 0.0) {
        const double distance =
            ((candidate_ - proposed).cwiseQuotient((action_max - action_min).cwiseMax(1e-300)))
                .squaredNorm();
        if (distance < nearest) {
          nearest = distance;
          out = candidate_;
          found = true;
        }
      } else if (!found && margin >= best_margin) {
        best_margin = margin;
        best_ = candidate_;
      }
    }
  }
  if (found) return FilterOutcome::kBoxEnd;
  // Nothing certified: from inside the safe set the safe action, from outside the best recovery.
  bool inside = true;
  for (const SafeBound& b : bounds_) inside = inside && s[b.state] >= b.min && s[b.state] <= b.max;
  if (inside) {
    out = safe;
    return FilterOutcome::kUncertified;
  }
  out = best_;
  return FilterOutcome::kLeastUnsafe;
}

PredictiveVariance::PredictiveVariance(Basis basis) : basis_(std::move(basis)) {
  psi_.resize(basis_.num_features());
  scratch_.resize(basis_.scratch_size());
  u_.resize(basis_.num_features());
}

void PredictiveVariance::Update(const SufficientStatistics& statistics) {
  const int k = basis_.num_features();
  if (statistics.num_features() != k) {
    throw Error("PredictiveVariance: expected statistics of " + std::to_string(k) +
                " features, got " + std::to_string(statistics.num_features()));
  }
  if (statistics.weight() <= 0.0) {
    ready_ = false;
    return;
  }
  // Columns scaled to unit diagonal, then a small ridge, then one factorization.
  mean_ = statistics.mean_x();
  scale_ = statistics.sxx().diagonal().cwiseMax(0.0).cwiseSqrt();
  for (int m = 0; m < k; ++m) {
    if (!(scale_[m] > 0.0)) scale_[m] = 1.0;
  }
  const Eigen::VectorXd inverse = scale_.cwiseInverse();
  Eigen::MatrixXd c = inverse.asDiagonal() * statistics.sxx() * inverse.asDiagonal();
  c.diagonal().array() += kRidge;
  gram_.compute(c);
  inverse_n_ = 1.0 / statistics.weight();
  ready_ = true;
}

double PredictiveVariance::Leverage(const Eigen::Ref<const Eigen::VectorXd>& z) const {
  if (!ready_) return std::numeric_limits<double>::infinity();
  basis_.Evaluate(z, psi_, scratch_);
  u_ = (psi_ - mean_).cwiseQuotient(scale_);
  return inverse_n_ + u_.dot(gram_.solve(u_));
}

}  // namespace cml
