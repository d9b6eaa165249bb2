#include "dense.h"

#include <algorithm>
#include <cassert>

#ifdef CML_HAVE_BLAS
// The Fortran interface, which every BLAS and LAPACK provides (no cblas.h or lapacke.h).
extern "C" {
void dsyrk_(const char* uplo, const char* trans, const int* n, const int* k, const double* alpha,
            const double* a, const int* lda, const double* beta, double* c, const int* ldc);
void dgemm_(const char* transa, const char* transb, const int* m, const int* n, const int* k,
            const double* alpha, const double* a, const int* lda, const double* b, const int* ldb,
            const double* beta, double* c, const int* ldc);
void dpotrf_(const char* uplo, const int* n, double* a, const int* lda, int* info);
void dpotrs_(const char* uplo, const int* n, const int* nrhs, const double* a, const int* lda,
             double* b, const int* ldb, int* info);
}
#endif

namespace cml::dense {

namespace {
// A pivot L_ii^2 below this fraction of G_ii: the column is, to rounding, in the span of
// the ones before it (LarsOptions::collinearity_tolerance's default).
constexpr double kSingularFraction = 1e-12;
}  // namespace

bool HaveBlas() {
#ifdef CML_HAVE_BLAS
  return true;
#else
  return false;
#endif
}

void RankUpdateLower(const Eigen::Ref<const Eigen::MatrixXd>& a, Eigen::Ref<Eigen::MatrixXd> c) {
  assert(c.rows() == a.cols() && c.cols() == a.cols());
  if (a.rows() == 0 || a.cols() == 0) return;
#ifdef CML_HAVE_BLAS
  const int n = static_cast<int>(a.cols()), k = static_cast<int>(a.rows());
  const int lda = static_cast<int>(a.outerStride()), ldc = static_cast<int>(c.outerStride());
  const double one = 1.0;
  dsyrk_("L", "T", &n, &k, &one, a.data(), &lda, &one, c.data(), &ldc);
#else
  c.selfadjointView<Eigen::Lower>().rankUpdate(a.transpose());
#endif
}

void AddTransposeProduct(const Eigen::Ref<const Eigen::MatrixXd>& a,
                         const Eigen::Ref<const Eigen::MatrixXd>& b,
                         Eigen::Ref<Eigen::MatrixXd> c) {
  assert(a.rows() == b.rows() && c.rows() == a.cols() && c.cols() == b.cols());
  if (a.rows() == 0 || c.size() == 0) return;
#ifdef CML_HAVE_BLAS
  const int m = static_cast<int>(a.cols()), n = static_cast<int>(b.cols());
  const int k = static_cast<int>(a.rows());
  const int lda = static_cast<int>(a.outerStride()), ldb = static_cast<int>(b.outerStride());
  const int ldc = static_cast<int>(c.outerStride());
  const double one = 1.0;
  dgemm_("T", "N", &m, &n, &k, &one, a.data(), &lda, b.data(), &ldb, &one, c.data(), &ldc);
#else
  c.noalias() += a.transpose() * b;
#endif
}

void MirrorLower(Eigen::Ref<Eigen::MatrixXd> s) {
  assert(s.rows() == s.cols());
  // Tiles of 64 x 64 (32 KiB): a column of the lower tile is read contiguously while the
  // upper tile it fills stays in cache.
  constexpr Eigen::Index kTile = 64;
  const Eigen::Index n = s.rows();
  for (Eigen::Index j0 = 0; j0 < n; j0 += kTile) {
    const Eigen::Index j1 = std::min(n, j0 + kTile);
    for (Eigen::Index i0 = j0; i0 < n; i0 += kTile) {
      const Eigen::Index i1 = std::min(n, i0 + kTile);
      for (Eigen::Index j = j0; j < j1; ++j) {
        for (Eigen::Index i = std::max(i0, j + 1); i < i1; ++i) s(j, i) = s(i, j);
      }
    }
  }
}

namespace {

// max L_ii^2 / min L_ii^2 of a Cholesky factor's diagonal.
double ConditionEstimate(const Eigen::Ref<const Eigen::VectorXd>& diagonal) {
  const Eigen::ArrayXd squares = diagonal.array().square();
  return squares.maxCoeff() / squares.minCoeff();
}

}  // namespace

bool CholeskySolve(const Eigen::Ref<const Eigen::MatrixXd>& g,
                   const Eigen::Ref<const Eigen::MatrixXd>& b, Eigen::MatrixXd* x,
                   double* condition) {
  assert(g.rows() == g.cols() && b.rows() == g.rows());
#ifdef CML_HAVE_BLAS
  const int n = static_cast<int>(g.rows()), nrhs = static_cast<int>(b.cols());
  Eigen::MatrixXd factor = g;
  int info = 0;
  dpotrf_("L", &n, factor.data(), &n, &info);
  if (info != 0) return false;
  // Numerically singular (a feature within the LARS collinearity tolerance of the others):
  // the caller's rank-revealing solve is the one to trust.
  for (int i = 0; i < n; ++i) {
    if (!(factor(i, i) * factor(i, i) > kSingularFraction * g(i, i))) return false;
  }
  *condition = ConditionEstimate(factor.diagonal());
  *x = b;
  dpotrs_("L", &n, &nrhs, factor.data(), &n, x->data(), &n, &info);
  return info == 0;
#else
  const Eigen::LLT<Eigen::MatrixXd> llt(g);
  if (llt.info() != Eigen::Success) return false;
  const Eigen::MatrixXd& factor = llt.matrixLLT();
  for (Eigen::Index i = 0; i < g.rows(); ++i) {
    if (!(factor(i, i) * factor(i, i) > kSingularFraction * g(i, i))) return false;
  }
  *condition = ConditionEstimate(factor.diagonal());
  *x = llt.solve(b);
  return true;
#endif
}

}  // namespace cml::dense
