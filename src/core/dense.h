// Dense kernels of large fits, in an optimized BLAS and LAPACK when cml is built with them
// (CMake option CML_USE_BLAS, on when find_package(BLAS) finds one), in Eigen otherwise.
// Internal to the core. Only problems of at least kLargeFeatures features use them, so
// that smaller ones (the paper's 90 features, the parity data) are computed by exactly the
// same operations as before, to the bit, whatever the BLAS and its threads
// (docs/learning.md, "Large problems").
#pragma once

#include <Eigen/Dense>

namespace cml::dense {

// Features from which a problem is large: rank-k Gram updates, the least-squares fit by
// Cholesky, wide feature blocks.
inline constexpr int kLargeFeatures = 256;

// Whether the kernels below run in an optimized BLAS (true) or in Eigen (false).
bool HaveBlas();

// C (n x n, lower triangle only) += A^T A, A (rows x n): dsyrk.
void RankUpdateLower(const Eigen::Ref<const Eigen::MatrixXd>& a, Eigen::Ref<Eigen::MatrixXd> c);
// C (n x m) += A^T B, A (rows x n), B (rows x m): dgemm.
void AddTransposeProduct(const Eigen::Ref<const Eigen::MatrixXd>& a,
                         const Eigen::Ref<const Eigen::MatrixXd>& b, Eigen::Ref<Eigen::MatrixXd> c);
// The strict upper triangle of the square s from its lower one, in cache-sized tiles.
void MirrorLower(Eigen::Ref<Eigen::MatrixXd> s);
// Solves G X = B for a symmetric positive definite G (n x n) by Cholesky (dpotrf, dpotrs),
// with an estimate of cond(G), max_i L_ii^2 / min_i L_ii^2 (a lower bound on it): false when
// G is not numerically positive definite (X and the estimate are then undefined).
bool CholeskySolve(const Eigen::Ref<const Eigen::MatrixXd>& g,
                   const Eigen::Ref<const Eigen::MatrixXd>& b, Eigen::MatrixXd* x,
                   double* condition);

}  // namespace cml::dense
