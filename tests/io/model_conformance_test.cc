// The conformance suite of the forward model interface: every model class passes it, and a
// new class only has to add its ModelMaker below. Analytic Jacobians against central
// differences, evaluation without allocation, the trust query's box, the checks every call
// makes, and a file round trip that predicts bit for bit the same.
#define EIGEN_RUNTIME_NO_MALLOC
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <string>

#include "allocation_counter.h"
#include "cml/error.h"
#include "cml/feature_model.h"
#include "cml/forward_model.h"
#include "cml/io/model_json.h"
#include "cml/lwpr.h"
#include "test_util.h"

namespace cml {
namespace {

using ::cml::testing::MatrixNear;
using Eigen::MatrixXd;
using Eigen::VectorXd;

// States (p, q, r), actions (u, v); every model made over them has this training box.
constexpr int kStates = 3, kActions = 2;
const VectorXd& BoxMin() {
  static const VectorXd box = (VectorXd(5) << -1, -2, -0.5, -1, -1).finished();
  return box;
}
const VectorXd& BoxMax() {
  static const VectorXd box = (VectorXd(5) << 1, 2, 0.5, 1, 3).finished();
  return box;
}

// Makes a model of class M with nonlinear, dense dependence on every input.
template <class M>
struct ModelMaker;

template <>
struct ModelMaker<FeatureModel> {
  using Model = FeatureModel;
  static FeatureModel Make() {
    FeatureModelData d;
    d.state = {"p", "q", "r"};
    d.action = {"u", "v"};
    d.action_kinds = {ActionKind::kVelocity, ActionKind::kTorque};
    d.degree = 3;
    d.target_mode = TargetMode::kDelta;
    std::mt19937 rng(7);
    std::normal_distribution<double> normal;
    const int k = PolynomialBasis({"p", "q", "r", "u", "v"}, 3).num_features();
    for (const char* target : {"q", "p"}) {
      OutputModel out;
      out.target = target;
      out.coefficients = VectorXd::NullaryExpr(k, [&] { return normal(rng); });
      out.intercept = normal(rng);
      d.outputs.push_back(out);
    }
    d.noise_covariance = (MatrixXd(2, 2) << 0.04, 0.01, 0.01, 0.09).finished();
    d.input_min = BoxMin();
    d.input_max = BoxMax();
    return FeatureModel(std::move(d));
  }
};

// A feature model over a library of every kind (basis.h): polynomials, sin and cos of
// several frequencies, tensor products, two factors of one input (an action's among them).
struct TrigFeatureModel {};
template <>
struct ModelMaker<TrigFeatureModel> {
  using Model = FeatureModel;
  static FeatureModel Make() {
    FeatureModelData d;
    d.state = {"p", "q", "r"};
    d.action = {"u", "v"};
    d.action_kinds = {ActionKind::kVelocity, ActionKind::kTorque};
    d.basis = "poly:2 + trig(p,q,u):2 * poly(r,v):1 + u*sin(u) + cos(p)*sin(2*v)^2 + trig(v):1";
    d.target_mode = TargetMode::kNext;
    std::mt19937 rng(9);
    std::normal_distribution<double> normal;
    const int k = Basis({"p", "q", "r", "u", "v"}, d.basis).num_features();
    for (const char* target : {"q", "p"}) {
      OutputModel out;
      out.target = target;
      out.coefficients = VectorXd::NullaryExpr(k, [&] { return normal(rng); });
      out.intercept = normal(rng);
      d.outputs.push_back(out);
    }
    d.noise_covariance = (MatrixXd(2, 2) << 0.04, 0.01, 0.01, 0.09).finished();
    d.input_min = BoxMin();
    d.input_max = BoxMax();
    return FeatureModel(std::move(d));
  }
};

// An LWPR learned from a smooth function of every input, on samples from the box widened by
// 20 % on each side (so that the box and its 10 % margin are covered by trustworthy fields),
// with a fixed full distance metric (correlated inputs: every off-diagonal term counts).
template <>
struct ModelMaker<LwprModel> {
  using Model = LwprModel;
  static LwprModel Make() {
    const VectorXd range = BoxMax() - BoxMin();
    LwprOptions o;
    o.norm_in = range;
    o.init_D = 4.0 * MatrixXd::Identity(5, 5) + MatrixXd::Constant(5, 5, 0.5);
    o.diag_only = false;
    o.update_D = false;
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> uniform(-0.2, 1.2);
    const int n = 1500;
    MatrixXd Z(n, kStates + kActions), Y(n, 2);
    for (int t = 0; t < n; ++t) {
      for (int j = 0; j < Z.cols(); ++j) Z(t, j) = BoxMin()[j] + uniform(rng) * range[j];
      const auto z = Z.row(t);
      Y(t, 0) = std::sin(z[0] + 0.5 * z[1]) + z[2] * z[3] + 0.3 * z[4] * z[4];
      Y(t, 1) = std::cos(z[1]) - z[0] * z[4] + z[2];
    }
    Lwpr lwpr(kStates + kActions, 2, o);
    lwpr.Fit(Z, Y, 2, 3);
    ModelDescription d;
    d.state = {"p", "q", "r"};
    d.action = {"u", "v"};
    d.action_kinds = {ActionKind::kVelocity, ActionKind::kTorque};
    d.outputs = {"q", "p"};
    d.input_min = BoxMin();
    d.input_max = BoxMax();
    return MakeLwprModel(std::move(d), std::move(lwpr), Z, Y);
  }
};

template <class M>
class ModelConformance : public ::testing::Test {
 protected:
  const typename ModelMaker<M>::Model model_ = ModelMaker<M>::Make();
  const VectorXd s_ = (VectorXd(kStates) << 0.3, -0.7, 0.2).finished();
  const VectorXd a_ = (VectorXd(kActions) << -0.4, 1.1).finished();
};

using Implementations = ::testing::Types<FeatureModel, TrigFeatureModel, LwprModel>;
TYPED_TEST_SUITE(ModelConformance, Implementations);

TYPED_TEST(ModelConformance, DescribesItsInterface) {
  const ForwardModel& model = this->model_;
  EXPECT_EQ(model.num_state(), kStates);
  EXPECT_EQ(model.num_action(), kActions);
  EXPECT_EQ(model.num_inputs(), kStates + kActions);
  EXPECT_EQ(static_cast<int>(model.output_names().size()), model.num_outputs());
  EXPECT_EQ(static_cast<int>(model.action_kinds().size()), kActions);
  EXPECT_EQ(model.noise_covariance().rows(), model.num_outputs());
  EXPECT_TRUE(model.input_min().isApprox(BoxMin()));
  EXPECT_STRNE(model.kind(), "");
}

TYPED_TEST(ModelConformance, JacobiansMatchCentralDifferences) {
  const ForwardModel& model = this->model_;
  const auto ws = model.MakeWorkspace();
  const int n_y = model.num_outputs();
  MatrixXd ja(n_y, kActions), js(n_y, kStates);
  model.JacobianAction(this->s_, this->a_, ja, *ws);
  model.JacobianState(this->s_, this->a_, js, *ws);
  // Central differences of a smooth model: error O(h^2) plus rounding O(eps / h).
  const double h = 1e-5, tol = 1e-6;
  VectorXd yp(n_y), ym(n_y);
  for (int j = 0; j < kActions; ++j) {
    VectorXd ap = this->a_, am = this->a_;
    ap[j] += h;
    am[j] -= h;
    model.Predict(this->s_, ap, yp, *ws);
    model.Predict(this->s_, am, ym, *ws);
    EXPECT_TRUE(MatrixNear(ja.col(j), (yp - ym) / (2 * h), tol * (1 + ja.norm()))) << "a" << j;
  }
  for (int j = 0; j < kStates; ++j) {
    VectorXd sp = this->s_, sm = this->s_;
    sp[j] += h;
    sm[j] -= h;
    model.Predict(sp, this->a_, yp, *ws);
    model.Predict(sm, this->a_, ym, *ws);
    EXPECT_TRUE(MatrixNear(js.col(j), (yp - ym) / (2 * h), tol * (1 + js.norm()))) << "s" << j;
  }
}

TYPED_TEST(ModelConformance, EvaluationAllocatesNothing) {
  const ForwardModel& model = this->model_;
  const auto ws = model.MakeWorkspace();
  VectorXd y(model.num_outputs());
  MatrixXd ja(model.num_outputs(), kActions), js(model.num_outputs(), kStates);
  g_allocations = 0;
  g_counting = true;
  Eigen::internal::set_is_malloc_allowed(false);
  bool trusted = true;
  for (int t = 0; t < 5; ++t) {
    model.Predict(this->s_, this->a_, y, *ws);
    model.JacobianAction(this->s_, this->a_, ja, *ws);
    model.JacobianState(this->s_, this->a_, js, *ws);
    trusted = trusted && model.Trusts(this->s_, this->a_, 0.0, *ws);
  }
  Eigen::internal::set_is_malloc_allowed(true);
  g_counting = false;
  EXPECT_EQ(g_allocations, 0);
  EXPECT_TRUE(trusted);
  EXPECT_TRUE(y.allFinite());
}

TYPED_TEST(ModelConformance, TrustsTheTrainingBox) {
  const ForwardModel& model = this->model_;
  const auto ws = model.MakeWorkspace();
  EXPECT_TRUE(model.Trusts(this->s_, this->a_, 0.0, *ws));
  // Each input just outside its box, then inside once the box is widened by 10 %.
  for (int j = 0; j < model.num_inputs(); ++j) {
    VectorXd z(model.num_inputs());
    z << this->s_, this->a_;
    const double range = BoxMax()[j] - BoxMin()[j];
    z[j] = BoxMax()[j] + 0.05 * range;
    EXPECT_FALSE(model.Trusts(z.head(kStates), z.tail(kActions), 0.0, *ws)) << j;
    EXPECT_TRUE(model.Trusts(z.head(kStates), z.tail(kActions), 0.1, *ws)) << j;
    z[j] = std::numeric_limits<double>::quiet_NaN();
    EXPECT_FALSE(model.Trusts(z.head(kStates), z.tail(kActions), 0.1, *ws)) << j;
  }
}

TYPED_TEST(ModelConformance, EveryCallChecksSizesAndTheWorkspace) {
  const ForwardModel& model = this->model_;
  const auto other = ModelMaker<TypeParam>::Make();
  const auto ws = model.MakeWorkspace();
  const auto foreign = other.MakeWorkspace();
  const int n_y = model.num_outputs();
  VectorXd y(n_y), y_short(n_y - 1);
  MatrixXd ja(n_y, kActions), js(n_y, kStates);
  const VectorXd s_long = VectorXd::Zero(kStates + 1);
  // A workspace of another model, even an equal one, is refused by name.
  try {
    model.Predict(this->s_, this->a_, y, *foreign);
    ADD_FAILURE() << "a foreign workspace was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("another model"), std::string::npos) << e.what();
  }
  EXPECT_THROW(model.JacobianAction(this->s_, this->a_, ja, *foreign), Error);
  EXPECT_THROW(model.JacobianState(this->s_, this->a_, js, *foreign), Error);
  EXPECT_THROW(model.Trusts(this->s_, this->a_, 0.0, *foreign), Error);
  // Inputs and results of the wrong size.
  EXPECT_THROW(model.Predict(s_long, this->a_, y, *ws), Error);
  EXPECT_THROW(model.Predict(this->s_, this->a_, y_short, *ws), Error);
  EXPECT_THROW(model.JacobianAction(this->s_, this->a_, js, *ws), Error);
  EXPECT_THROW(model.JacobianState(this->s_, this->a_, ja, *ws), Error);
  EXPECT_THROW(model.Trusts(s_long, this->a_, 0.0, *ws), Error);
  // The workspace still works after the refused calls.
  EXPECT_NO_THROW(model.Predict(this->s_, this->a_, y, *ws));
}

TYPED_TEST(ModelConformance, FileRoundTripPredictsBitForBit) {
  const ForwardModel& model = this->model_;
  const std::string text = io::ModelToJson(model);
  const std::unique_ptr<ForwardModel> loaded = io::ModelFromJson(text, "model.json");
  ASSERT_NE(dynamic_cast<const typename ModelMaker<TypeParam>::Model*>(loaded.get()), nullptr);
  EXPECT_STREQ(loaded->kind(), model.kind());
  EXPECT_EQ(loaded->state_names(), model.state_names());
  EXPECT_EQ(loaded->action_names(), model.action_names());
  EXPECT_EQ(loaded->action_kinds(), model.action_kinds());
  EXPECT_EQ(loaded->output_names(), model.output_names());
  EXPECT_TRUE((loaded->noise_covariance().array() == model.noise_covariance().array()).all());
  EXPECT_EQ(io::ModelToJson(*loaded), text);
  const auto ws = model.MakeWorkspace();
  const auto ws_loaded = loaded->MakeWorkspace();
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  VectorXd y(model.num_outputs()), y_loaded(model.num_outputs());
  MatrixXd j(model.num_outputs(), kActions), j_loaded(model.num_outputs(), kActions);
  for (int t = 0; t < 20; ++t) {
    const VectorXd s = VectorXd::NullaryExpr(kStates, [&] { return uniform(rng); });
    const VectorXd a = VectorXd::NullaryExpr(kActions, [&] { return uniform(rng); });
    model.Predict(s, a, y, *ws);
    loaded->Predict(s, a, y_loaded, *ws_loaded);
    EXPECT_TRUE((y.array() == y_loaded.array()).all());
    model.JacobianAction(s, a, j, *ws);
    loaded->JacobianAction(s, a, j_loaded, *ws_loaded);
    EXPECT_TRUE((j.array() == j_loaded.array()).all());
  }
}

}  // namespace
}  // namespace cml
