#include "cml/statistics.h"

#include "cml/error.h"

namespace cml {

SufficientStatistics::SufficientStatistics(int num_features, int num_outputs)
    : mean_x_(Eigen::VectorXd::Zero(num_features)),
      mean_y_(Eigen::VectorXd::Zero(num_outputs)),
      sxx_(Eigen::MatrixXd::Zero(num_features, num_features)),
      sxy_(Eigen::MatrixXd::Zero(num_features, num_outputs)),
      syy_(Eigen::MatrixXd::Zero(num_outputs, num_outputs)) {
  if (num_features < 0 || num_outputs < 0) throw Error("sufficient statistics: negative size");
}

void SufficientStatistics::AddRows(const Eigen::Ref<const Eigen::MatrixXd>& X,
                                   const Eigen::Ref<const Eigen::MatrixXd>& Y) {
  if (X.cols() != num_features() || Y.cols() != num_outputs() || X.rows() != Y.rows()) {
    throw Error("sufficient statistics: expected blocks of " + std::to_string(num_features()) +
                " and " + std::to_string(num_outputs()) + " columns with equal rows, got " +
                std::to_string(X.rows()) + "x" + std::to_string(X.cols()) + " and " +
                std::to_string(Y.rows()) + "x" + std::to_string(Y.cols()));
  }
  if (X.rows() == 0) return;

  // The block's own means and centred cross products (lower triangle by a rank update).
  SufficientStatistics block(num_features(), num_outputs());
  block.count_ = X.rows();
  block.mean_x_ = X.colwise().mean().transpose();
  block.mean_y_ = Y.colwise().mean().transpose();
  const Eigen::MatrixXd Xc = X.rowwise() - block.mean_x_.transpose();
  const Eigen::MatrixXd Yc = Y.rowwise() - block.mean_y_.transpose();
  block.sxx_.selfadjointView<Eigen::Lower>().rankUpdate(Xc.transpose());
  block.sxx_.triangularView<Eigen::StrictlyUpper>() = block.sxx_.transpose();
  block.sxy_.noalias() = Xc.transpose() * Yc;
  block.syy_.noalias() = Yc.transpose() * Yc;
  Merge(block);
}

void SufficientStatistics::Merge(const SufficientStatistics& other) {
  if (other.num_features() != num_features() || other.num_outputs() != num_outputs()) {
    throw Error("sufficient statistics: cannot merge statistics of different sizes");
  }
  if (other.count_ == 0) return;
  if (count_ == 0) {
    *this = other;
    return;
  }
  // Chan, Golub, LeVeque: S = S_a + S_b + (n_a n_b / n) d d^T, with d the difference of means.
  const double na = static_cast<double>(count_), nb = static_cast<double>(other.count_);
  const double n = na + nb;
  const Eigen::VectorXd dx = other.mean_x_ - mean_x_;
  const Eigen::VectorXd dy = other.mean_y_ - mean_y_;
  const double w = na * nb / n;
  sxx_ += other.sxx_ + w * dx * dx.transpose();
  sxy_ += other.sxy_ + w * dx * dy.transpose();
  syy_ += other.syy_ + w * dy * dy.transpose();
  mean_x_ += (nb / n) * dx;
  mean_y_ += (nb / n) * dy;
  count_ += other.count_;
}

}  // namespace cml
