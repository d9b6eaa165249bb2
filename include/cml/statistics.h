// Sufficient statistics of a linear regression of outputs y (n_y) on features x (k):
// N, the means, and the centred cross products Sxx = sum (x - xbar)(x - xbar)^T,
// Sxy, Syy. Everything a fit needs; memory does not grow with N.
// Rows are accumulated in blocks, each block merged with the pairwise update of
// Chan, Golub and LeVeque (1979), which stays accurate where raw sums would cancel.
//
// From dense::kLargeFeatures (256) features on, a block's centred rows go into Sxx by one
// symmetric rank-k update (BLAS dsyrk when cml is built with a BLAS), with the pairwise
// update's correction as one more row; below, by Eigen's rank update, as always.
//
// Rows may carry frequency weights w_i >= 0: a row of weight 3 counts as three copies of
// it, so the means are weighted means, Sxx = sum w_i (x_i - xbar)(x_i - xbar)^T, and the
// sample size of a fit (its criterion's N) is the sum of the weights, weight(). Unweighted
// rows have weight 1 and weight() == count(), computed exactly as without weights.
#pragma once

#include <Eigen/Dense>
#include <cstdint>

namespace cml {

class SufficientStatistics {
 public:
  // Throws cml::Error, naming the memory they need (Bytes), where it cannot be allocated.
  SufficientStatistics(int num_features, int num_outputs);
  // The memory statistics of k features and n_y outputs hold: (k + n_y)^2 + 2 (k + n_y)
  // doubles, the k x k Gram most of it.
  static std::uint64_t Bytes(int num_features, int num_outputs);

  // Add a block of rows: X (rows x k), Y (rows x n_y).
  void AddRows(const Eigen::Ref<const Eigen::MatrixXd>& X,
               const Eigen::Ref<const Eigen::MatrixXd>& Y);
  // The same with a frequency weight per row, weights (rows), each finite and >= 0; rows of
  // weight 0 change nothing and are not counted. Throws cml::Error on a bad weight.
  void AddRows(const Eigen::Ref<const Eigen::MatrixXd>& X,
               const Eigen::Ref<const Eigen::MatrixXd>& Y,
               const Eigen::Ref<const Eigen::VectorXd>& weights);
  // One row x (k), y (n_y) of weight w >= 0 (the pairwise update with a block of one row):
  // for streaming one sample at a time. Sizes and the weight are checked by assertions
  // only; allocates nothing.
  void AddRow(const Eigen::Ref<const Eigen::VectorXd>& x,
              const Eigen::Ref<const Eigen::VectorXd>& y, double w = 1.0);
  // Multiply every row's weight by factor (finite, > 0): the means stay, the sums of weights
  // and the centred products scale. Exponential forgetting is Scale(lambda) before each new
  // row. Allocates nothing.
  void Scale(double factor);
  // Merge the statistics of a disjoint set of rows (another data shard).
  void Merge(const SufficientStatistics& other);
  // Back to no rows, keeping the sizes (allocates nothing).
  void Clear();

  // Statistics from their moments, as another SufficientStatistics held them (a statistics
  // file, io/statistics_file.h): count rows of total weight weight, the means (k, n_y) and the
  // centred products (k x k, k x n_y, n_y x n_y). Throws cml::Error "expected X, got Y" naming
  // the field: sizes, non-finite values, a count < 0, a weight < 0 or with count 0 not 0, or
  // a negative diagonal of sxx or syy.
  static SufficientStatistics FromMoments(std::int64_t count, double weight,
                                          const Eigen::VectorXd& mean_x,
                                          const Eigen::VectorXd& mean_y, const Eigen::MatrixXd& sxx,
                                          const Eigen::MatrixXd& sxy, const Eigen::MatrixXd& syy);

  // Rows per AddRows call that use the rank update well: about 64 KiB of features below 256
  // features (in cache), about 4 MiB from 256 on (512 to 8192 rows). Callers that stream
  // rows may cut them into blocks of this size.
  Eigen::Index block_rows() const;

  int num_features() const { return static_cast<int>(mean_x_.size()); }
  int num_outputs() const { return static_cast<int>(mean_y_.size()); }
  std::int64_t count() const { return count_; }  // rows (of weight > 0)
  double weight() const { return weight_; }      // sum of the rows' weights (count() unweighted)
  const Eigen::VectorXd& mean_x() const { return mean_x_; }  // (k)
  const Eigen::VectorXd& mean_y() const { return mean_y_; }  // (n_y)
  const Eigen::MatrixXd& sxx() const { return sxx_; }        // (k x k), centred
  const Eigen::MatrixXd& sxy() const { return sxy_; }        // (k x n_y), centred
  const Eigen::MatrixXd& syy() const { return syy_; }        // (n_y x n_y), centred

 private:
  // AddRows from dense::kLargeFeatures features on, after the block's means: root holds
  // sqrt(w_i) (null: unweighted), nb the rows of weight > 0, wb their weight.
  void AddLargeBlock(const Eigen::Ref<const Eigen::MatrixXd>& X,
                     const Eigen::Ref<const Eigen::MatrixXd>& Y, const Eigen::ArrayXd* root,
                     std::int64_t nb, double wb);
  // Fold in the moments of nb rows of total weight wb with means mx, my and centred
  // products bxx, bxy, byy.
  void MergeMoments(std::int64_t nb, double wb, const Eigen::VectorXd& mx,
                    const Eigen::VectorXd& my, const Eigen::MatrixXd& bxx,
                    const Eigen::MatrixXd& bxy, const Eigen::MatrixXd& byy);

  std::int64_t count_ = 0;
  double weight_ = 0.0;
  Eigen::VectorXd mean_x_, mean_y_;
  Eigen::MatrixXd sxx_, sxy_, syy_;
  // Scratch for AddRows and AddRow, kept so that streaming blocks reuse memory.
  Eigen::VectorXd block_mx_, block_my_, dx_, dy_, scaled_dx_, scaled_dy_;
  Eigen::MatrixXd xc_, yc_, block_xx_, block_xy_, block_yy_;
};

}  // namespace cml
