#include "cml/ridge.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>

#include "cml/error.h"

namespace cml {

void RidgeOptions::Validate() const {
  if (!(std::isfinite(min_exponent) && std::isfinite(max_exponent) && min_exponent <= 0.0 &&
        max_exponent >= 0.0)) {
    throw Error("ridge: expected finite exponents with min_exponent <= 0 <= max_exponent, got " +
                std::to_string(min_exponent) + " and " + std::to_string(max_exponent));
  }
  if (grid_per_decade < 1) {
    throw Error("ridge: expected grid_per_decade >= 1, got " + std::to_string(grid_per_decade));
  }
  if (!(rank_tolerance >= 0.0 && rank_tolerance < 1.0)) {
    throw Error("ridge: expected 0 <= rank_tolerance < 1, got " + std::to_string(rank_tolerance));
  }
}

struct RidgeGcv::Curve {
  Eigen::VectorXd q;  // V^T c (rank)
  double rss0 = 0.0;  // least-squares RSS
};

RidgeGcv::RidgeGcv(const Eigen::MatrixXd& gram, double num_samples, const RidgeOptions& options,
                   long num_rows)
    : options_((options.Validate(), options)),
      n_(num_samples),
      rows_(num_rows > 0 ? num_rows : (num_samples >= 2 ? static_cast<long>(num_samples) : 0)) {
  if (!(num_samples >= 2) || rows_ < 2) {
    std::ostringstream os;
    os << "ridge: " << num_samples
       << " samples are too few: at least 2 are needed (one goes to the intercept)";
    throw Error(os.str());
  }
  if (gram.rows() != gram.cols()) {
    throw Error("ridge: expected a square Gram matrix, got " + std::to_string(gram.rows()) + "x" +
                std::to_string(gram.cols()));
  }
  if (!gram.allFinite()) throw Error("ridge: the Gram matrix must be finite");
  const double scale = gram.cwiseAbs().maxCoeff();
  if ((gram - gram.transpose()).cwiseAbs().maxCoeff() > 1e-12 * scale) {
    throw Error("ridge: the Gram matrix must be symmetric");
  }
  num_features_ = static_cast<int>(gram.rows());

  // Features set aside (a zero Gram column) keep exact zeros; decompose the others' Gram.
  for (int j = 0; j < num_features_; ++j) {
    if (gram(j, j) > 0.0) usable_.push_back(j);
  }
  const int u = static_cast<int>(usable_.size());
  V_.resize(u, 0);
  if (u == 0) return;
  Eigen::MatrixXd g(u, u);
  for (int a = 0; a < u; ++a) {
    for (int b = 0; b < u; ++b) g(a, b) = gram(usable_[a], usable_[b]);
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(g);
  if (eig.info() != Eigen::Success) throw Error("ridge: the eigendecomposition of the Gram failed");

  // Keep the directions the data spans, largest eigenvalue first.
  const double d_max = eig.eigenvalues().maxCoeff();
  if (!(d_max > 0.0)) return;
  const double tolerance = options_.rank_tolerance > 0.0
                               ? options_.rank_tolerance
                               : u * std::numeric_limits<double>::epsilon();
  for (int j = u - 1; j >= 0; --j) {
    if (eig.eigenvalues()[j] > tolerance * d_max) ++rank_;
  }
  d_.resize(rank_);
  V_.resize(u, rank_);
  for (int j = 0; j < rank_; ++j) {
    d_[j] = eig.eigenvalues()[u - 1 - j];
    V_.col(j) = eig.eigenvectors().col(u - 1 - j);
  }
}

RidgeGcv::Curve RidgeGcv::CurveOf(const Eigen::Ref<const Eigen::VectorXd>& xty, double yty) const {
  if (xty.size() != num_features_) {
    throw Error("ridge: expected " + std::to_string(num_features_) + " cross products, got " +
                std::to_string(xty.size()));
  }
  if (!xty.allFinite() || !(std::isfinite(yty) && yty >= 0.0)) {
    throw Error("ridge: expected finite cross products and a finite yty >= 0");
  }
  Curve curve;
  curve.q = Eigen::VectorXd::Zero(rank_);
  for (int a = 0; a < static_cast<int>(usable_.size()); ++a) {
    curve.q += V_.row(a).transpose() * xty[usable_[a]];
  }
  // With rank N - 1 least squares interpolates the centred data: RSS_0 is 0, not rounding.
  curve.rss0 =
      rank_ >= rows_ - 1 ? 0.0 : std::max(yty - curve.q.cwiseAbs2().cwiseQuotient(d_).sum(), 0.0);
  return curve;
}

double RidgeGcv::DfOf(double alpha) const {
  return d_.cwiseQuotient((d_.array() + alpha).matrix()).sum();
}

double RidgeGcv::RssOf(const Curve& curve, double alpha) const {
  if (alpha == 0.0) return curve.rss0;
  const Eigen::ArrayXd shrunk = alpha * curve.q.array() / (d_.array() + alpha);
  return curve.rss0 + (shrunk.square() / d_.array()).sum();
}

double RidgeGcv::GcvOf(const Curve& curve, double alpha) const {
  // N - 1 - df summed from its parts, (N - 1 - rank) + sum alpha / (d + alpha): the
  // difference would cancel as alpha -> 0 where the rank is N - 1.
  const double residual_df = (n_ - 1 - rank_) + (alpha / (d_.array() + alpha)).sum();
  if (!(residual_df > 0.0)) return std::numeric_limits<double>::infinity();
  return n_ * RssOf(curve, alpha) / (residual_df * residual_df);
}

double RidgeGcv::Gcv(const Eigen::Ref<const Eigen::VectorXd>& xty, double yty, double alpha) const {
  if (!(std::isfinite(alpha) && alpha >= 0.0)) {
    throw Error("ridge: expected a finite penalty >= 0, got " + std::to_string(alpha));
  }
  return GcvOf(CurveOf(xty, yty), alpha);
}

RidgeSolution RidgeGcv::Solve(const Eigen::Ref<const Eigen::VectorXd>& xty, double yty,
                              double alpha) const {
  if (!(std::isfinite(alpha) && alpha >= 0.0)) {
    throw Error("ridge: expected a finite penalty >= 0, got " + std::to_string(alpha));
  }
  const Curve curve = CurveOf(xty, yty);
  RidgeSolution s;
  s.alpha = alpha;
  s.df = DfOf(alpha);
  s.rss = RssOf(curve, alpha);
  s.gcv = GcvOf(curve, alpha);
  // beta = V diag(1 / (d + alpha)) q on the usable features, 0 elsewhere.
  const Eigen::VectorXd usable_beta = V_ * curve.q.cwiseQuotient((d_.array() + alpha).matrix());
  s.coefficients = Eigen::VectorXd::Zero(num_features_);
  for (int a = 0; a < static_cast<int>(usable_.size()); ++a) {
    s.coefficients[usable_[a]] = usable_beta[a];
  }
  return s;
}

RidgeSolution RidgeGcv::Choose(const Eigen::Ref<const Eigen::VectorXd>& xty, double yty) const {
  if (rank_ == 0) return Solve(xty, yty, 0.0);
  const Curve curve = CurveOf(xty, yty);
  const auto gcv_at = [&](double u) { return GcvOf(curve, std::pow(10.0, u)); };

  // The grid in u = log10(lambda), from the largest penalty down: a later point must be
  // strictly better, so ties go to the larger penalty (the smaller model).
  const double top = std::log10(d_[0]) + options_.max_exponent;
  const double bottom = std::log10(d_[rank_ - 1]) + options_.min_exponent;
  const double step = 1.0 / options_.grid_per_decade;
  const int points = static_cast<int>(std::floor((top - bottom) * options_.grid_per_decade)) + 1;
  int best = 0;
  double best_gcv = gcv_at(top);
  for (int i = 1; i < points; ++i) {
    const double value = gcv_at(top - i * step);
    if (value < best_gcv) {
      best = i;
      best_gcv = value;
    }
  }
  double best_u = top - best * step;

  // Golden section between the best point's neighbours, kept only if it improves on it.
  const double golden = (std::sqrt(5.0) - 1.0) / 2.0;
  double lo = std::max(best_u - step, top - (points - 1) * step);
  double hi = std::min(best_u + step, top);
  double x1 = hi - golden * (hi - lo), x2 = lo + golden * (hi - lo);
  double f1 = gcv_at(x1), f2 = gcv_at(x2);
  while (hi - lo > 1e-10) {
    if (f1 <= f2) {
      hi = x2;
      x2 = x1;
      f2 = f1;
      x1 = hi - golden * (hi - lo);
      f1 = gcv_at(x1);
    } else {
      lo = x1;
      x1 = x2;
      f1 = f2;
      x2 = lo + golden * (hi - lo);
      f2 = gcv_at(x2);
    }
  }
  const double refined_u = f1 <= f2 ? x1 : x2;
  if (std::min(f1, f2) < best_gcv) best_u = refined_u;
  return Solve(xty, yty, std::pow(10.0, best_u));
}

}  // namespace cml
