#include "cml/sim/lqr.h"

#include <cmath>
#include <sstream>
#include <string>

#include "cml/error.h"

namespace cml::sim {
namespace {

std::string Shape(const Eigen::MatrixXd& m) {
  return std::to_string(m.rows()) + "x" + std::to_string(m.cols());
}

void CheckInputs(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const Eigen::MatrixXd& q,
                 const Eigen::MatrixXd& r) {
  const Eigen::Index n = a.rows();
  const Eigen::Index m = b.cols();
  if (a.cols() != n || b.rows() != n || q.rows() != n || q.cols() != n || r.rows() != m ||
      r.cols() != m) {
    throw Error("DARE: expected A n x n, B n x m, Q n x n, R m x m; got A " + Shape(a) + ", B " +
                Shape(b) + ", Q " + Shape(q) + ", R " + Shape(r));
  }
  if (n == 0 || m == 0) throw Error("DARE: empty system (n = 0 or m = 0)");
  if (!a.allFinite() || !b.allFinite() || !q.allFinite() || !r.allFinite()) {
    throw Error("DARE: A, B, Q and R must be finite");
  }
  if (Eigen::LLT<Eigen::MatrixXd>(0.5 * (r + r.transpose())).info() != Eigen::Success) {
    throw Error("DARE: R must be symmetric positive definite");
  }
}

}  // namespace

Eigen::MatrixXd SolveDare(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                          const Eigen::MatrixXd& q, const Eigen::MatrixXd& r,
                          const DareOptions& options) {
  CheckInputs(a, b, q, r);
  const Eigen::Index n = a.rows();
  const Eigen::MatrixXd identity = Eigen::MatrixXd::Identity(n, n);
  // Start the doubling from A_0 = A, G_0 = B R^-1 B', H_0 = Q.
  Eigen::MatrixXd ak = a;
  Eigen::MatrixXd gk = b * Eigen::LLT<Eigen::MatrixXd>(r).solve(b.transpose());
  gk = 0.5 * (gk + gk.transpose());
  Eigen::MatrixXd hk = 0.5 * (q + q.transpose());
  for (int iteration = 0; iteration < options.max_iterations; ++iteration) {
    // One doubling step through W = I + G H (nonsingular for G, H positive semidefinite).
    const Eigen::PartialPivLU<Eigen::MatrixXd> w(identity + gk * hk);
    const Eigen::MatrixXd w_inv_a = w.solve(ak);
    const Eigen::MatrixXd w_inv_g = w.solve(gk);
    Eigen::MatrixXd h_next = hk + ak.transpose() * hk * w_inv_a;
    Eigen::MatrixXd g_next = gk + ak * w_inv_g * ak.transpose();
    ak = ak * w_inv_a;
    h_next = 0.5 * (h_next + h_next.transpose());
    g_next = 0.5 * (g_next + g_next.transpose());
    if (!h_next.allFinite()) break;
    // H_k converges to P; stop once it no longer changes.
    const double change = (h_next - hk).cwiseAbs().maxCoeff();
    const double scale = std::max(1.0, h_next.cwiseAbs().maxCoeff());
    hk = std::move(h_next);
    gk = std::move(g_next);
    if (change <= options.relative_tolerance * scale) return hk;
  }
  throw Error("DARE: the doubling iteration did not converge in " +
              std::to_string(options.max_iterations) +
              " steps; check that (A, B) is stabilizable and (A, Q) detectable");
}

LqrDesign DesignDiscreteLqr(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                            const Eigen::MatrixXd& q, const Eigen::MatrixXd& r,
                            const DareOptions& options) {
  LqrDesign design;
  design.riccati = SolveDare(a, b, q, r, options);
  // K = (R + B' P B)^-1 B' P A.
  const Eigen::MatrixXd bt_p = b.transpose() * design.riccati;
  design.gain = (r + bt_p * b).ldlt().solve(bt_p * a);
  // The closed loop must be stable.
  design.closed_loop_poles = Eigen::EigenSolver<Eigen::MatrixXd>(a - b * design.gain).eigenvalues();
  design.spectral_radius = design.closed_loop_poles.cwiseAbs().maxCoeff();
  if (!(design.spectral_radius < 1.0)) {
    std::ostringstream poles;
    poles << design.closed_loop_poles.transpose();
    throw Error("LQR: closed loop A - B K is not stable (spectral radius " +
                std::to_string(design.spectral_radius) + ", poles " + poles.str() +
                "); check the linearization and the weights Q, R");
  }
  return design;
}

}  // namespace cml::sim
