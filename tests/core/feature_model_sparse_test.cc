// FeatureModel's Predict and JacobianAction run over the selected features only (the lasso
// leaves most of W zero, and most of d psi / d a is zero): they equal the dense products
// W psi + b and W d psi / d a, bit for bit where the dense product sums every feature of a
// row in order (Eigen's column-major product below 128 columns: the paper-sized model), to
// rounding otherwise.
#include <gtest/gtest.h>

#include <random>
#include <string>
#include <utility>

#include "cml/feature_model.h"
#include "test_util.h"

namespace cml {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

// n_s states, n_a actions, degree 2; each output keeps about the given fraction of the
// features (at random), its own state always.
FeatureModel SparseModel(int n_s, int n_a, double kept, TargetMode mode, std::mt19937& rng) {
  std::normal_distribution<double> normal;
  std::bernoulli_distribution keep(kept);
  FeatureModelData data;
  for (int i = 0; i < n_s; ++i) data.state.push_back("s" + std::to_string(i));
  for (int j = 0; j < n_a; ++j) data.action.push_back("a" + std::to_string(j));
  data.degree = 2;
  data.target_mode = mode;
  const int n_z = n_s + n_a;
  const int k = n_z + n_z * (n_z + 1) / 2;
  for (int i = 0; i < n_s; ++i) {
    OutputModel out;
    out.target = data.state[i];
    out.intercept = normal(rng);
    out.coefficients = VectorXd::NullaryExpr(k, [&] { return keep(rng) ? normal(rng) : 0.0; });
    out.coefficients[i] = 0.9;
    data.outputs.push_back(out);
  }
  return FeatureModel(std::move(data));
}

// The dense formulas, from the basis.
void Dense(const FeatureModel& model, const VectorXd& s, const VectorXd& a, VectorXd& y,
           MatrixXd& J) {
  VectorXd z(model.num_inputs());
  z << s, a;
  VectorXd psi(model.num_features());
  model.basis().Evaluate(z, psi);
  y = model.W() * psi + model.b();
  if (model.data().target_mode == TargetMode::kDelta) y += s;
  MatrixXd dpsi(model.num_features(), model.num_inputs());
  model.basis().Jacobian(z, dpsi);
  J.resize(model.num_outputs(), model.num_action());
  for (int j = 0; j < model.num_action(); ++j) {
    J.col(j).noalias() = model.W() * dpsi.col(model.num_state() + j);
  }
}

TEST(FeatureModelSparse, PaperSizedModelIsBitForBitTheDenseProduct) {
  std::mt19937 rng(21);
  std::normal_distribution<double> normal;
  for (const TargetMode mode : {TargetMode::kNext, TargetMode::kDelta}) {
    for (const double kept : {0.6, 0.1, 1.0}) {
      const FeatureModel model = SparseModel(10, 2, kept, mode, rng);  // 90 features
      const auto ws = model.MakeWorkspace();
      for (int trial = 0; trial < 5; ++trial) {
        const VectorXd s = VectorXd::NullaryExpr(10, [&] { return normal(rng); });
        const VectorXd a = VectorXd::NullaryExpr(2, [&] { return normal(rng); });
        VectorXd y(10), y_dense;
        MatrixXd J(10, 2), J_dense;
        model.Predict(s, a, y, *ws);
        model.JacobianAction(s, a, J, *ws);
        Dense(model, s, a, y_dense, J_dense);
        EXPECT_TRUE(testing::MatrixNear(y, y_dense, 0.0)) << kept;
        EXPECT_TRUE(testing::MatrixNear(J, J_dense, 0.0)) << kept;
      }
    }
  }
}

TEST(FeatureModelSparse, WholeBodySizedModelIsTheDenseProductToRounding) {
  std::mt19937 rng(22);
  std::normal_distribution<double> normal;
  const FeatureModel model = SparseModel(30, 9, 0.05, TargetMode::kNext, rng);  // 819 features
  const auto ws = model.MakeWorkspace();
  const VectorXd s = VectorXd::NullaryExpr(30, [&] { return normal(rng); });
  const VectorXd a = VectorXd::NullaryExpr(9, [&] { return normal(rng); });
  VectorXd y(30), y_dense;
  MatrixXd J(30, 9), J_dense;
  model.Predict(s, a, y, *ws);
  model.JacobianAction(s, a, J, *ws);
  Dense(model, s, a, y_dense, J_dense);
  // Sums of about 40 terms of order 10 in another order: a few ulps of 1e2
  EXPECT_TRUE(testing::MatrixNear(y, y_dense, 1e-12));
  EXPECT_TRUE(testing::MatrixNear(J, J_dense, 1e-12));
}

TEST(FeatureModelSparse, AnyLibraryIsTheDenseProductToRounding) {
  // Features with trigonometric factors, and with two factors of one action (u*sin(u): two
  // sparse terms where the dense derivative has their sum).
  std::mt19937 rng(23);
  std::normal_distribution<double> normal;
  std::bernoulli_distribution keep(0.3);
  FeatureModelData data;
  data.state = {"p", "q", "r"};
  data.action = {"u", "v"};
  data.basis = "poly:2 + trig(p,u,v):2 * poly:1 + u*sin(u)*cos(v) + sin(2*u)^2";
  const int k = Basis({"p", "q", "r", "u", "v"}, data.basis).num_features();
  for (const char* target : {"p", "q", "r"}) {
    OutputModel out;
    out.target = target;
    out.intercept = normal(rng);
    out.coefficients = VectorXd::NullaryExpr(k, [&] { return keep(rng) ? normal(rng) : 0.0; });
    data.outputs.push_back(out);
  }
  const FeatureModel model(std::move(data));
  const auto ws = model.MakeWorkspace();
  for (int trial = 0; trial < 5; ++trial) {
    const VectorXd s = VectorXd::NullaryExpr(3, [&] { return normal(rng); });
    const VectorXd a = VectorXd::NullaryExpr(2, [&] { return normal(rng); });
    VectorXd y(3), y_dense;
    MatrixXd J(3, 2), J_dense;
    model.Predict(s, a, y, *ws);
    model.JacobianAction(s, a, J, *ws);
    Dense(model, s, a, y_dense, J_dense);
    // Sums of about 50 terms of order 10: a few ulps of 1e2.
    EXPECT_TRUE(testing::MatrixNear(y, y_dense, 1e-12));
    EXPECT_TRUE(testing::MatrixNear(J, J_dense, 1e-12));
  }
}

}  // namespace
}  // namespace cml
