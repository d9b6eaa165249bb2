#include "cml/statistics.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <new>
#include <string>

#include "cml/error.h"
#include "dense.h"

namespace cml {

SufficientStatistics::SufficientStatistics(int num_features, int num_outputs) try
    : mean_x_(Eigen::VectorXd::Zero(num_features)),
      mean_y_(Eigen::VectorXd::Zero(num_outputs)),
      sxx_(Eigen::MatrixXd::Zero(num_features, num_features)),
      sxy_(Eigen::MatrixXd::Zero(num_features, num_outputs)),
      syy_(Eigen::MatrixXd::Zero(num_outputs, num_outputs)),
      dx_(num_features),
      dy_(num_outputs),
      scaled_dx_(num_features),
      scaled_dy_(num_outputs) {
  if (num_features < 0 || num_outputs < 0) throw Error("sufficient statistics: negative size");
} catch (const std::bad_alloc&) {
  throw Error("sufficient statistics of " + std::to_string(num_features) + " features and " +
              std::to_string(num_outputs) + " outputs need " +
              ByteSize(Bytes(num_features, num_outputs)) + ", which could not be allocated");
}

std::uint64_t SufficientStatistics::Bytes(int num_features, int num_outputs) {
  const std::uint64_t n = static_cast<std::uint64_t>(std::max(num_features, 0)) +
                          static_cast<std::uint64_t>(std::max(num_outputs, 0));
  return sizeof(double) * (n * n + 2 * n);
}

namespace {

void CheckBlock(const Eigen::Ref<const Eigen::MatrixXd>& X,
                const Eigen::Ref<const Eigen::MatrixXd>& Y, int k, int n_y) {
  if (X.cols() != k || Y.cols() != n_y || X.rows() != Y.rows()) {
    throw Error("sufficient statistics: expected blocks of " + std::to_string(k) + " and " +
                std::to_string(n_y) + " columns with equal rows, got " + std::to_string(X.rows()) +
                "x" + std::to_string(X.cols()) + " and " + std::to_string(Y.rows()) + "x" +
                std::to_string(Y.cols()));
  }
}

}  // namespace

void SufficientStatistics::AddRows(const Eigen::Ref<const Eigen::MatrixXd>& X,
                                   const Eigen::Ref<const Eigen::MatrixXd>& Y) {
  CheckBlock(X, Y, num_features(), num_outputs());
  if (X.rows() == 0) return;

  // The block's own means and centred cross products (Sxx by a symmetric rank update).
  block_mx_ = X.colwise().mean().transpose();
  block_my_ = Y.colwise().mean().transpose();
  if (num_features() >= dense::kLargeFeatures) {
    AddLargeBlock(X, Y, nullptr, X.rows(), static_cast<double>(X.rows()));
    return;
  }
  xc_ = X.rowwise() - block_mx_.transpose();
  yc_ = Y.rowwise() - block_my_.transpose();
  block_xx_.setZero(num_features(), num_features());
  block_xx_.selfadjointView<Eigen::Lower>().rankUpdate(xc_.transpose());
  block_xx_.triangularView<Eigen::StrictlyUpper>() = block_xx_.transpose();
  block_xy_.noalias() = xc_.transpose() * yc_;
  block_yy_.noalias() = yc_.transpose() * yc_;
  MergeMoments(X.rows(), static_cast<double>(X.rows()), block_mx_, block_my_, block_xx_, block_xy_,
               block_yy_);
}

void SufficientStatistics::AddRows(const Eigen::Ref<const Eigen::MatrixXd>& X,
                                   const Eigen::Ref<const Eigen::MatrixXd>& Y,
                                   const Eigen::Ref<const Eigen::VectorXd>& weights) {
  CheckBlock(X, Y, num_features(), num_outputs());
  if (weights.size() != X.rows()) {
    throw Error("sufficient statistics: expected one weight per row (" + std::to_string(X.rows()) +
                "), got " + std::to_string(weights.size()));
  }
  for (Eigen::Index i = 0; i < weights.size(); ++i) {
    if (!(std::isfinite(weights[i]) && weights[i] >= 0.0)) {
      throw Error("sufficient statistics: expected finite weights >= 0, got " +
                  std::to_string(weights[i]) + " for row " + std::to_string(i));
    }
  }
  const double wb = weights.sum();
  if (wb == 0.0) return;
  const auto nb = static_cast<std::int64_t>((weights.array() > 0.0).count());

  // The block's weighted means, then its rows centred and scaled by sqrt(w_i), so that the
  // centred products are those of unweighted rows.
  block_mx_.noalias() = X.transpose() * weights / wb;
  block_my_.noalias() = Y.transpose() * weights / wb;
  const Eigen::ArrayXd root = weights.array().sqrt();
  if (num_features() >= dense::kLargeFeatures) {
    AddLargeBlock(X, Y, &root, nb, wb);
    return;
  }
  xc_ = (X.rowwise() - block_mx_.transpose()).array().colwise() * root;
  yc_ = (Y.rowwise() - block_my_.transpose()).array().colwise() * root;
  block_xx_.setZero(num_features(), num_features());
  block_xx_.selfadjointView<Eigen::Lower>().rankUpdate(xc_.transpose());
  block_xx_.triangularView<Eigen::StrictlyUpper>() = block_xx_.transpose();
  block_xy_.noalias() = xc_.transpose() * yc_;
  block_yy_.noalias() = yc_.transpose() * yc_;
  MergeMoments(nb, wb, block_mx_, block_my_, block_xx_, block_xy_, block_yy_);
}

void SufficientStatistics::AddLargeBlock(const Eigen::Ref<const Eigen::MatrixXd>& X,
                                         const Eigen::Ref<const Eigen::MatrixXd>& Y,
                                         const Eigen::ArrayXd* root, std::int64_t nb, double wb) {
  // The block's centred rows (times sqrt(w_i)) and one more row, sqrt(w_a w_b / w) d with d
  // the difference of means: one rank-k update then adds S_b + (w_a w_b / w) d d^T, the
  // pairwise update of MergeMoments, without a k x k block of its own.
  const Eigen::Index rows = X.rows();
  const double n = weight_ + wb;
  const double root_c = std::sqrt(weight_ * wb / n);
  xc_.resize(rows + 1, num_features());
  yc_.resize(rows + 1, num_outputs());
  if (root == nullptr) {
    xc_.topRows(rows) = X.rowwise() - block_mx_.transpose();
    yc_.topRows(rows) = Y.rowwise() - block_my_.transpose();
  } else {
    xc_.topRows(rows) = (X.rowwise() - block_mx_.transpose()).array().colwise() * *root;
    yc_.topRows(rows) = (Y.rowwise() - block_my_.transpose()).array().colwise() * *root;
  }
  dx_ = block_mx_ - mean_x_;
  dy_ = block_my_ - mean_y_;
  xc_.row(rows) = root_c * dx_.transpose();
  yc_.row(rows) = root_c * dy_.transpose();

  // Sxx's lower triangle by a rank-k update, then its upper one; Sxy by a matrix product.
  dense::RankUpdateLower(xc_, sxx_);
  dense::MirrorLower(sxx_);
  dense::AddTransposeProduct(xc_, yc_, sxy_);
  syy_.noalias() += yc_.transpose() * yc_;
  mean_x_ += (wb / n) * dx_;
  mean_y_ += (wb / n) * dy_;
  count_ += nb;
  weight_ = n;
}

Eigen::Index SufficientStatistics::block_rows() const {
  const Eigen::Index row_bytes = Eigen::Index{sizeof(double)} * std::max(num_features(), 1);
  if (num_features() < dense::kLargeFeatures) {
    // About 64 KiB of features: a block stays in cache and below malloc's mmap threshold
    // (128 KiB), so that a new builder takes heap memory already mapped.
    constexpr Eigen::Index kBlockBytes = 64 << 10;
    return std::max<Eigen::Index>(16, kBlockBytes / row_bytes);
  }
  // About 4 MiB (in the last-level cache) and at least 512 rows: a rank-k update of
  // hundreds of rows is compute-bound (it reads and writes the k x k triangle once, and the
  // upper one is mirrored once per block), and two such blocks bound the pass's memory.
  constexpr Eigen::Index kLargeBlockBytes = 4 << 20;
  return std::clamp<Eigen::Index>(kLargeBlockBytes / row_bytes, 512, 8192);
}

void SufficientStatistics::AddRow(const Eigen::Ref<const Eigen::VectorXd>& x,
                                  const Eigen::Ref<const Eigen::VectorXd>& y, double w) {
  assert(x.size() == num_features() && y.size() == num_outputs());
  assert(std::isfinite(w) && w >= 0.0);
  if (w == 0.0) return;
  // The pairwise update with a block of one row, whose own centred products are zero.
  const double n = weight_ + w;
  const double c = weight_ * w / n;
  dx_ = x - mean_x_;
  dy_ = y - mean_y_;
  scaled_dx_ = c * dx_;
  scaled_dy_ = c * dy_;
  sxx_.noalias() += scaled_dx_ * dx_.transpose();
  sxy_.noalias() += scaled_dx_ * dy_.transpose();
  syy_.noalias() += scaled_dy_ * dy_.transpose();
  mean_x_ += (w / n) * dx_;
  mean_y_ += (w / n) * dy_;
  weight_ = n;
  ++count_;
}

void SufficientStatistics::Scale(double factor) {
  assert(std::isfinite(factor) && factor > 0.0);
  weight_ *= factor;
  sxx_ *= factor;
  sxy_ *= factor;
  syy_ *= factor;
}

void SufficientStatistics::Merge(const SufficientStatistics& other) {
  if (other.num_features() != num_features() || other.num_outputs() != num_outputs()) {
    throw Error("sufficient statistics: cannot merge statistics of different sizes");
  }
  MergeMoments(other.count_, other.weight_, other.mean_x_, other.mean_y_, other.sxx_, other.sxy_,
               other.syy_);
}

void SufficientStatistics::Clear() {
  count_ = 0;
  weight_ = 0.0;
  mean_x_.setZero();
  mean_y_.setZero();
  sxx_.setZero();
  sxy_.setZero();
  syy_.setZero();
}

SufficientStatistics SufficientStatistics::FromMoments(
    std::int64_t count, double weight, const Eigen::VectorXd& mean_x, const Eigen::VectorXd& mean_y,
    const Eigen::MatrixXd& sxx, const Eigen::MatrixXd& sxy, const Eigen::MatrixXd& syy) {
  const auto k = mean_x.size(), n_y = mean_y.size();
  const auto require = [](bool ok, const std::string& what) {
    if (!ok) throw Error("sufficient statistics: " + what);
  };
  const auto shape = [](const Eigen::MatrixXd& m) {
    return std::to_string(m.rows()) + "x" + std::to_string(m.cols());
  };
  require(sxx.rows() == k && sxx.cols() == k,
          "sxx: expected " + std::to_string(k) + "x" + std::to_string(k) + ", got " + shape(sxx));
  require(sxy.rows() == k && sxy.cols() == n_y,
          "sxy: expected " + std::to_string(k) + "x" + std::to_string(n_y) + ", got " + shape(sxy));
  require(syy.rows() == n_y && syy.cols() == n_y, "syy: expected " + std::to_string(n_y) + "x" +
                                                      std::to_string(n_y) + ", got " + shape(syy));
  require(count >= 0, "count: expected an integer >= 0, got " + std::to_string(count));
  require(std::isfinite(weight) && weight >= 0.0 && (count > 0 || weight == 0.0) &&
              (count == 0 || weight > 0.0),
          "weight: expected a finite weight > 0 for " + std::to_string(count) +
              " rows (0 for none), got " + std::to_string(weight));
  require(mean_x.allFinite() && mean_y.allFinite(), "means: expected finite values");
  require(sxx.allFinite() && sxy.allFinite() && syy.allFinite(),
          "centred products: expected finite values");
  require((sxx.diagonal().array() >= 0.0).all() && (syy.diagonal().array() >= 0.0).all(),
          "centred products: expected a diagonal >= 0 (sums of squares)");
  SufficientStatistics s(static_cast<int>(k), static_cast<int>(n_y));
  s.count_ = count;
  s.weight_ = weight;
  s.mean_x_ = mean_x;
  s.mean_y_ = mean_y;
  s.sxx_ = sxx;
  s.sxy_ = sxy;
  s.syy_ = syy;
  return s;
}

void SufficientStatistics::MergeMoments(std::int64_t nb, double wb, const Eigen::VectorXd& mx,
                                        const Eigen::VectorXd& my, const Eigen::MatrixXd& bxx,
                                        const Eigen::MatrixXd& bxy, const Eigen::MatrixXd& byy) {
  if (nb == 0 || wb == 0.0) return;
  // Chan, Golub, LeVeque: S = S_a + S_b + (w_a w_b / w) d d^T, with d the difference of
  // means and w the weights (the row counts of unweighted rows, exactly).
  const double na = weight_, n = na + wb;
  const double w = na * wb / n;
  const Eigen::VectorXd dx = mx - mean_x_;
  const Eigen::VectorXd dy = my - mean_y_;
  sxx_ += bxx + w * dx * dx.transpose();
  sxy_ += bxy + w * dx * dy.transpose();
  syy_ += byy + w * dy * dy.transpose();
  mean_x_ += (wb / n) * dx;
  mean_y_ += (wb / n) * dy;
  count_ += nb;
  weight_ = n;
}

}  // namespace cml
