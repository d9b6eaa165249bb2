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

  // The block's own means and centred cross products (Sxx by a symmetric rank update).
  block_mx_ = X.colwise().mean().transpose();
  block_my_ = Y.colwise().mean().transpose();
  xc_ = X.rowwise() - block_mx_.transpose();
  yc_ = Y.rowwise() - block_my_.transpose();
  block_xx_.setZero(num_features(), num_features());
  block_xx_.selfadjointView<Eigen::Lower>().rankUpdate(xc_.transpose());
  block_xx_.triangularView<Eigen::StrictlyUpper>() = block_xx_.transpose();
  block_xy_.noalias() = xc_.transpose() * yc_;
  block_yy_.noalias() = yc_.transpose() * yc_;
  MergeMoments(X.rows(), block_mx_, block_my_, block_xx_, block_xy_, block_yy_);
}

void SufficientStatistics::Merge(const SufficientStatistics& other) {
  if (other.num_features() != num_features() || other.num_outputs() != num_outputs()) {
    throw Error("sufficient statistics: cannot merge statistics of different sizes");
  }
  MergeMoments(other.count_, other.mean_x_, other.mean_y_, other.sxx_, other.sxy_, other.syy_);
}

void SufficientStatistics::MergeMoments(std::int64_t nb, const Eigen::VectorXd& mx,
                                        const Eigen::VectorXd& my, const Eigen::MatrixXd& bxx,
                                        const Eigen::MatrixXd& bxy, const Eigen::MatrixXd& byy) {
  if (nb == 0) return;
  // Chan, Golub, LeVeque: S = S_a + S_b + (n_a n_b / n) d d^T, with d the difference of means.
  const double na = static_cast<double>(count_), n = na + static_cast<double>(nb);
  const double w = na * static_cast<double>(nb) / n;
  const Eigen::VectorXd dx = mx - mean_x_;
  const Eigen::VectorXd dy = my - mean_y_;
  sxx_ += bxx + w * dx * dx.transpose();
  sxy_ += bxy + w * dx * dy.transpose();
  syy_ += byy + w * dy * dy.transpose();
  mean_x_ += (static_cast<double>(nb) / n) * dx;
  mean_y_ += (static_cast<double>(nb) / n) * dy;
  count_ += nb;
}

}  // namespace cml
