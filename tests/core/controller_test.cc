// Eigen's own check for its inline allocations in this translation unit; the library's
// code is caught by the counting malloc / operator new below.
#define EIGEN_RUNTIME_NO_MALLOC
#include "cml/controller.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <limits>
#include <memory>
#include <new>
#include <random>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "allocation_counter.h"
#include "cml/error.h"
#include "cml/fit.h"
#include "test_util.h"

namespace cml {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

// Exact models, exact plants: convergence is geometric, so phi falls to rounding level.
constexpr double kConvergedObjective = 1e-12;
// Closed-form damped least squares vs the controller's factorization: a few ulps of the
// step's scale.
constexpr double kSolveTol = 1e-10;
// Central differences of a degree-2 rollout: truncation error is O(h^2 * third
// derivatives) and rounding O(eps / h).
constexpr double kJacobianFdStep = 1e-6;
constexpr double kJacobianFdTol = 1e-6;

using ::cml::testing::ErrorOf;

std::vector<std::string> Names(const std::string& prefix, int n) {
  std::vector<std::string> names;
  names.reserve(n);
  for (int i = 0; i < n; ++i) names.push_back(prefix + std::to_string(i));
  return names;
}

// A quadratic term c * z_i * z_j (i == j for a square) added to one output.
struct QuadraticTerm {
  int output, i, j;
  double coefficient;
};

// y = A s + B a + c + quadratic terms, outputs = the states in order ("next" mode). Degree
// 1 when there are no quadratic terms.
FeatureModel MakeModel(const MatrixXd& A, const MatrixXd& B, const VectorXd& c,
                       const std::vector<QuadraticTerm>& quadratic = {}) {
  FeatureModelData data;
  data.state = Names("s", static_cast<int>(A.cols()));
  data.action = Names("u", static_cast<int>(B.cols()));
  data.degree = quadratic.empty() ? 1 : 2;
  std::vector<std::string> inputs = data.state;
  inputs.insert(inputs.end(), data.action.begin(), data.action.end());
  const PolynomialBasis basis(inputs, data.degree);
  const int n_z = basis.num_inputs();
  for (int i = 0; i < A.rows(); ++i) {
    OutputModel out;
    out.target = data.state[i];
    out.intercept = c[i];
    out.coefficients = VectorXd::Zero(basis.num_features());
    // Degree-1 features come first, in input order
    out.coefficients.head(A.cols()) = A.row(i).transpose();
    out.coefficients.segment(A.cols(), B.cols()) = B.row(i).transpose();
    for (const QuadraticTerm& q : quadratic) {
      if (q.output != i) continue;
      Eigen::VectorXi exponents = Eigen::VectorXi::Zero(n_z);
      exponents[q.i] += 1;
      exponents[q.j] += 1;
      out.coefficients[basis.FindFeature(exponents)] += q.coefficient;
    }
    data.outputs.push_back(out);
  }
  return FeatureModel(std::move(data));
}

// The ramp in miniature: arm positions p integrate the velocity references u; wheel
// velocities v decay, are pushed by the arm positions and (immediately) by u, and a
// constant disturbance d (the slope) drives them.
//   p' = p + dt u,   v' = 0.8 v + C p + G u + d
FeatureModel RampLikeModel() {
  constexpr double dt = 0.04;
  MatrixXd A = MatrixXd::Zero(4, 4);
  A.topLeftCorner(2, 2).setIdentity();
  A.bottomLeftCorner(2, 2) << 1.0, 0.3, 0.2, 0.8;
  A.bottomRightCorner(2, 2) = 0.8 * MatrixXd::Identity(2, 2);
  MatrixXd B = MatrixXd::Zero(4, 2);
  B.topRows(2) = dt * MatrixXd::Identity(2, 2);
  B.bottomRows(2) << 0.3, 0.1, 0.05, 0.25;
  VectorXd c(4);
  c << 0.0, 0.0, 0.05, -0.03;
  return MakeModel(A, B, c);
}

// Runs the controller on the model as the plant from s0 with a = 0; returns phi at the
// final plant state and checks every action is finite.
double RunClosedLoop(const FeatureModel& model, Controller& controller, VectorXd s, int steps) {
  VectorXd a = VectorXd::Zero(model.num_action());
  const auto ws = model.MakeWorkspace();
  VectorXd next(model.num_outputs());
  for (int t = 0; t < steps; ++t) {
    a = controller.Step(s, a).action;
    EXPECT_TRUE(a.allFinite());
    model.Predict(s, a, next, *ws);
    s = next;
  }
  return controller.objective().Value(s);
}

TEST(Controller, ProportionalSettlesTheRampLikePlant) {
  const FeatureModel model = RampLikeModel();
  const ObjectiveSpec wheels = ParseObjectiveSpec("s2=0,s3=0");
  for (const ObjectivePoint point : {ObjectivePoint::kPredicted, ObjectivePoint::kCurrent}) {
    ControllerOptions options;
    options.evaluate_at = point;
    Controller controller(model, wheels, options);
    const VectorXd s0 = VectorXd::Zero(4);
    const double phi0 = controller.objective().Value(model.b());  // first step's disturbance
    EXPECT_GT(phi0, 1e-4);
    EXPECT_LT(RunClosedLoop(model, controller, s0, 200), kConvergedObjective) << ToString(point);
    // Settled: the arms stopped (velocity references ~0) at a position that cancels d
    EXPECT_LT(controller.last().action.norm(), 1e-5) << ToString(point);
  }
}

TEST(Controller, IncrementalSettlesTheRampLikePlant) {
  const FeatureModel model = RampLikeModel();
  ControllerOptions options;
  options.scheme = ActionScheme::kIncremental;
  options.horizon = 1;
  Controller controller(model, ParseObjectiveSpec("s2=0,s3=0"), options);
  EXPECT_LT(RunClosedLoop(model, controller, VectorXd::Zero(4), 200), kConvergedObjective);
}

TEST(Controller, DrivesQuadraticModelsToTheMinimum) {
  // A stable plant (no integration): the incremental scheme finds the action that holds
  // the target
  MatrixXd B(2, 2);
  B << 1.0, 0.2, 0.1, 0.8;
  const std::vector<QuadraticTerm> quadratic = {
      {0, 2, 2, 0.3}, {0, 0, 3, 0.1}, {1, 3, 3, -0.2}, {1, 2, 3, 0.1}, {1, 1, 1, 0.05}};
  const FeatureModel stable =
      MakeModel(0.5 * MatrixXd::Identity(2, 2), B, VectorXd::Constant(2, 0.1), quadratic);
  ControllerOptions incremental;
  incremental.scheme = ActionScheme::kIncremental;
  Controller to_target(stable, ParseObjectiveSpec("s0=1,s1=-0.5"), incremental);
  EXPECT_LT(RunClosedLoop(stable, to_target, VectorXd::Zero(2), 200), kConvergedObjective);

  // An integrating plant (f(s, 0) = s, so no s^2 terms): the proportional scheme settles
  // with the action back at zero
  const std::vector<QuadraticTerm> action_terms = {
      {0, 2, 2, 0.3}, {0, 0, 3, 0.1}, {1, 3, 3, -0.2}, {1, 2, 3, 0.1}, {1, 1, 2, 0.05}};
  const FeatureModel integrating =
      MakeModel(MatrixXd::Identity(2, 2), B, VectorXd::Zero(2), action_terms);
  Controller proportional(integrating, ParseObjectiveSpec("s0=1,s1=-0.5:2"), ControllerOptions{});
  EXPECT_LT(RunClosedLoop(integrating, proportional, VectorXd::Zero(2), 200), kConvergedObjective);
  EXPECT_LT(proportional.last().action.norm(), 1e-5);
}

FeatureModel RampLikeModelOnUnitBox();

// A plant s_{t+1} = plant(s_t, a_t) the controller only sees through a learned model.
using Plant = std::function<VectorXd(const VectorXd& s, const VectorXd& a)>;

// Two joints on springs with dampers, torque-driven, a mild quadratic coupling; semi-implicit
// Euler at 50 Hz. s = [q0, q1, w0, w1]. Settles in about 4 s under a held torque.
VectorXd TorqueArm(const VectorXd& s, const VectorXd& a) {
  constexpr double dt = 0.02;
  const double acc0 = -5.5 * s[0] + 0.5 * s[1] - 2.0 * s[2] + 0.3 * s[0] * s[1] + a[0];
  const double acc1 = (0.5 * s[0] - 3.5 * s[1] - 1.5 * s[3] + a[1]) / 0.6;
  VectorXd next(4);
  next[2] = s[2] + dt * acc0;
  next[3] = s[3] + dt * acc1;
  next[0] = s[0] + dt * next[2];
  next[1] = s[1] + dt * next[3];
  return next;
}

// Two joints under velocity servos (first order, 0.16 s) that integrate their references,
// the second dragged a little by the first; 25 Hz. s = [p0, p1, v0, v1].
VectorXd VelocityArm(const VectorXd& s, const VectorXd& a) {
  constexpr double dt = 0.04;
  VectorXd next(4);
  next[2] = 0.8 * s[2] + 0.2 * a[0];
  next[3] = 0.8 * s[3] + 0.2 * a[1] + 0.05 * s[2] * s[2];
  next[0] = s[0] + dt * next[2];
  next[1] = s[1] + dt * next[3];
  return next;
}

// A model of the plant fitted by ModelBuilder on a seeded random exploration: each action
// uniform in +-amplitude, held for 5 to 25 steps; a little sensor noise on the next state.
FeatureModel LearnedModel(const Plant& plant, double amplitude, ActionKind kind) {
  constexpr int kSteps = 2000;
  constexpr double kNoise = 1e-4;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> level(-amplitude, amplitude);
  std::uniform_int_distribution<int> hold(5, 25);
  std::normal_distribution<double> noise(0.0, kNoise);
  MatrixXd Z(kSteps, 6), Y(kSteps, 4);
  VectorXd s = VectorXd::Zero(4), a = VectorXd::Zero(2);
  int left = 0;
  for (int t = 0; t < kSteps; ++t) {
    if (left-- <= 0) {
      a << level(rng), level(rng);
      left = hold(rng);
    }
    const VectorXd next = plant(s, a);
    Z.row(t) << s.transpose(), a.transpose();
    Y.row(t) = next.transpose() + VectorXd::NullaryExpr(4, [&] { return noise(rng); }).transpose();
    s = next;
  }
  const std::vector<std::string> state = {"q0", "q1", "w0", "w1"};
  FitOptions options;
  options.action_kinds = {kind, kind};
  ModelBuilder builder(state, {"u0", "u1"}, state, options);
  builder.AddRows(Z, Y);
  return builder.Fit();
}

// The controller drives q0 from rest to the point 70 % up its explored range, on the plant
// itself; returns the largest |q0 - target| over the last hold_steps, relative to that range.
double ControlError(const Plant& plant, double amplitude, ActionKind kind, int steps,
                    int hold_steps, const ControllerOptions& options) {
  const FeatureModel model = LearnedModel(plant, amplitude, kind);
  const double lo = model.data().input_min[0], hi = model.data().input_max[0];
  const double target = lo + 0.7 * (hi - lo);
  Controller controller(model, ParseObjectiveSpec("q0=" + std::to_string(target)), options);
  VectorXd s = VectorXd::Zero(4), a = VectorXd::Zero(2);
  double worst = 0.0;
  for (int t = 0; t < steps; ++t) {
    a = controller.Step(s, a).action;
    s = plant(s, a);
    if (t >= steps - hold_steps) worst = std::max(worst, std::abs(s[0] - target));
  }
  // The figures docs/control.md quotes
  std::printf("horizon %d steps; largest error held: %.2g %% of the range\n", controller.horizon(),
              100 * worst / (hi - lo));
  return worst / (hi - lo);
}

// The measure: within 2 % of the objective variable's explored range, held.
constexpr double kReachedFraction = 0.02;

// The defaults before action kinds: one scheme, one step, the paper's rows, no limits.
ControllerOptions OptionsBefore() {
  ControllerOptions options;
  options.scheme = ActionScheme::kProportional;
  options.horizon = 1;
  options.jacobian_rows = JacobianRows::kAll;
  options.domain_margin = 0.0;
  options.limit_to_training_range = false;
  options.estimate_disturbance = false;
  return options;
}

TEST(Controller, DefaultsReachTheTargetOnATorqueDrivenPlant) {
  // 10 s at 50 Hz; held over the last 2 s
  EXPECT_LT(ControlError(TorqueArm, 1.5, ActionKind::kTorque, 500, 100, {}), kReachedFraction);
  EXPECT_GT(ControlError(TorqueArm, 1.5, ActionKind::kTorque, 500, 100, OptionsBefore()),
            kReachedFraction);
}

TEST(Controller, DefaultsReachTheTargetOnAVelocityDrivenPlant) {
  // 10 s at 25 Hz; held over the last 2 s
  EXPECT_LT(ControlError(VelocityArm, 1.0, ActionKind::kVelocity, 250, 50, {}), kReachedFraction);
  EXPECT_GT(ControlError(VelocityArm, 1.0, ActionKind::kVelocity, 250, 50, OptionsBefore()),
            kReachedFraction);
}

TEST(Controller, DisturbanceEstimateRemovesTheModelsOffset) {
  // The plant s' = 0.9 s + 0.1 u + 0.02 under a model with 20 % more gain and no bias
  const FeatureModel model =
      MakeModel(MatrixXd::Constant(1, 1, 0.9), MatrixXd::Constant(1, 1, 0.12), VectorXd::Zero(1));
  const auto plant = [](double s, double u) { return 0.9 * s + 0.1 * u + 0.02; };
  for (const bool estimate : {true, false}) {
    ControllerOptions options;
    options.action_kinds = {ActionKind::kTorque};
    options.estimate_disturbance = estimate;
    Controller controller(model, ParseObjectiveSpec("s0=1"), options);
    VectorXd s = VectorXd::Zero(1), a = VectorXd::Zero(1);
    for (int t = 0; t < 1000; ++t) {
      a = controller.Step(s, a).action;
      s[0] = plant(s[0], a[0]);
    }
    // Without the estimate it settles near where the model is at 1 (u = 1 / 1.2, s = u + 0.2)
    if (estimate) {
      EXPECT_NEAR(s[0], 1.0, 1e-9);
    } else {
      EXPECT_GT(s[0] - 1.0, 0.03);
    }
  }
}

TEST(Controller, AutomaticHorizonIsTheModelsSettlingTime) {
  // A first-order plant s' = p s + u held: |p^k| falls below 2 % after
  // ceil(log 0.02 / log p) steps; a velocity reference on an integrator settles at once
  for (const double p : {0.5, 0.9}) {
    const FeatureModel model =
        MakeModel(MatrixXd::Constant(1, 1, p), MatrixXd::Identity(1, 1), VectorXd::Zero(1));
    ControllerOptions options;
    options.action_kinds = {ActionKind::kTorque};
    const Controller controller(model, ParseObjectiveSpec("s0=1"), options);
    EXPECT_EQ(controller.horizon(), static_cast<int>(std::ceil(std::log(0.02) / std::log(p))));
  }
  const FeatureModel integrator =
      MakeModel(MatrixXd::Identity(1, 1), MatrixXd::Identity(1, 1), VectorXd::Zero(1));
  EXPECT_EQ(Controller(integrator, ParseObjectiveSpec("s0=1"), ControllerOptions{}).horizon(), 1);
  // Nothing settles: an unstable plant, an integrator under a held torque
  ControllerOptions torque;
  torque.action_kinds = {ActionKind::kTorque};
  EXPECT_EQ(Controller(integrator, ParseObjectiveSpec("s0=1"), torque).horizon(), 1);
  const FeatureModel unstable =
      MakeModel(MatrixXd::Constant(1, 1, 1.01), MatrixXd::Identity(1, 1), VectorXd::Zero(1));
  EXPECT_EQ(Controller(unstable, ParseObjectiveSpec("s0=1"), torque).horizon(), 1);
}

TEST(Controller, AutomaticHorizonSettlesWhatTheObjectiveSees) {
  // s0' = 0.5 s0 + u0 (+ 1e-6 s1), s1' = 0.99 s1 + u1 (held torques): an objective on s0
  // waits for s0 to settle, not for the slow s1 it does not name
  const auto settle = [](double p) {
    return static_cast<int>(std::ceil(std::log(0.02) / std::log(p)));
  };
  MatrixXd A(2, 2);
  A << 0.5, 0.0, 0.0, 0.99;
  ControllerOptions options;
  options.action_kinds = {ActionKind::kTorque, ActionKind::kTorque};
  const FeatureModel decoupled = MakeModel(A, MatrixXd::Identity(2, 2), VectorXd::Zero(2));
  EXPECT_EQ(Controller(decoupled, ParseObjectiveSpec("s0=1"), options).horizon(), settle(0.5));
  EXPECT_EQ(Controller(decoupled, ParseObjectiveSpec("s1=1"), options).horizon(), settle(0.99));
  // The paper's rows (every output in J^#) wait for every output
  options.jacobian_rows = JacobianRows::kAll;
  EXPECT_EQ(Controller(decoupled, ParseObjectiveSpec("s0=1"), options).horizon(), settle(0.99));
  options.jacobian_rows = JacobianRows::kObjective;
  // An action that reaches s0 only through a coefficient the fit kept by chance, 1e-4 of the
  // other's effect, sets no pace; one that reaches it for real does
  for (const double coupling : {1e-6, 0.1}) {
    MatrixXd coupled = A;
    coupled(0, 1) = coupling;
    const FeatureModel model = MakeModel(coupled, MatrixXd::Identity(2, 2), VectorXd::Zero(2));
    const int h = Controller(model, ParseObjectiveSpec("s0=1"), options).horizon();
    if (coupling < 1e-3) {
      EXPECT_EQ(h, settle(0.5)) << coupling;
    } else {
      EXPECT_GT(h, 300) << coupling;
    }
  }
}

TEST(Controller, AutomaticHorizonEndsWhereTheModelsRolloutLeavesItsDomain) {
  // s' = 0.99 s + 0.01 u + 0.02, trained on s, u in [-1, 1]: from the middle (0) with u = 0
  // held the model heads for s = 2, and crosses the trusted 1 + 0.1 x 2 at the first k with
  // 2 (1 - 0.99^k) > 1.2; past it the model would be evaluated where it has no data
  FeatureModelData data = MakeModel(MatrixXd::Constant(1, 1, 0.99), MatrixXd::Constant(1, 1, 0.01),
                                    VectorXd::Constant(1, 0.02))
                              .data();
  data.input_min = VectorXd::Constant(2, -1.0);
  data.input_max = VectorXd::Constant(2, 1.0);
  const FeatureModel model(std::move(data));
  ControllerOptions options;
  options.action_kinds = {ActionKind::kTorque};
  const int settling = static_cast<int>(std::ceil(std::log(0.02) / std::log(0.99)));
  const int exit = static_cast<int>(std::floor(std::log(0.4) / std::log(0.99))) + 1;
  ASSERT_LT(exit, settling);
  EXPECT_EQ(Controller(model, ParseObjectiveSpec("s0=0.5"), options).horizon(), exit);
  // Trusted further (a margin of a whole range on each side, up to 3): the settling time
  options.domain_margin = 1.0;
  EXPECT_EQ(Controller(model, ParseObjectiveSpec("s0=0.5"), options).horizon(), settling);
  // A horizon that is set is the caller's
  options.domain_margin = 0.1;
  options.horizon = 200;
  EXPECT_EQ(Controller(model, ParseObjectiveSpec("s0=0.5"), options).horizon(), 200);
}

TEST(Controller, ActionsThatCannotActReportNoProgress) {
  // The ramp-like plant whose wheels ignore the arms: J^T g = 0, the actions stay at 0
  FeatureModelData data = RampLikeModel().data();
  for (int i = 2; i < 4; ++i) data.outputs[i].coefficients.segment(0, 2).setZero();
  for (int i = 2; i < 4; ++i) data.outputs[i].coefficients.segment(4, 2).setZero();
  const FeatureModel deaf(std::move(data));
  ControllerOptions options;
  options.horizon = 1;
  // The paper's rows see the arms' own positions move (ok); the objective's rows see J = 0
  for (const JacobianRows rows : {JacobianRows::kAll, JacobianRows::kObjective}) {
    options.jacobian_rows = rows;
    Controller controller(deaf, ParseObjectiveSpec("s2=0,s3=0"), options);
    ASSERT_EQ(controller.progress_window(), 10);
    const ControlStatus before =
        rows == JacobianRows::kAll ? ControlStatus::kOk : ControlStatus::kNearSingular;
    VectorXd s = VectorXd::Zero(4), a = VectorXd::Zero(2), next(4);
    const auto ws = deaf.MakeWorkspace();
    for (int t = 0; t < 30; ++t) {
      const ControlOutput& out = controller.Step(s, a);
      EXPECT_EQ(out.action.norm(), 0.0);
      EXPECT_EQ(out.status, t + 1 >= 10 ? ControlStatus::kNoProgress : before) << t;
      a = out.action;
      deaf.Predict(s, a, next, *ws);
      s = next;
    }
  }
  EXPECT_STREQ(ToString(ControlStatus::kNoProgress), "no_progress");

  // The same objective on the plant that can act: progress, then the target, never flagged
  const FeatureModel able_model = RampLikeModel();
  Controller able(able_model, ParseObjectiveSpec("s2=0,s3=0"), options);
  RunClosedLoop(able_model, able, VectorXd::Zero(4), 200);
  EXPECT_EQ(able.last().status, ControlStatus::kOk);
}

TEST(Controller, StepsStayInTheTrainingRangeOfTheActions) {
  // An objective far out of reach asks for a huge step; the training range bounds it
  const FeatureModel model = RampLikeModelOnUnitBox();
  ControllerOptions options;
  options.horizon = 1;
  Controller bounded(model, ParseObjectiveSpec("s2=50"), options);
  const ControlOutput& out = bounded.Step(VectorXd::Zero(4), VectorXd::Zero(2));
  EXPECT_TRUE(out.saturated);
  EXPECT_LE(out.action.cwiseAbs().maxCoeff(), 1.0);
  EXPECT_GT(out.step.cwiseAbs().maxCoeff(), 1.0);
  options.limit_to_training_range = false;
  Controller free(model, ParseObjectiveSpec("s2=50"), options);
  EXPECT_GT(free.Step(VectorXd::Zero(4), VectorXd::Zero(2)).action.cwiseAbs().maxCoeff(), 1.0);
}

// delta = -eta V diag(sigma / (sigma^2 + lambda^2)) U^T g, from an SVD.
VectorXd DampedStep(const MatrixXd& J, const VectorXd& g, double eta, double lambda) {
  Eigen::JacobiSVD<MatrixXd> svd(J, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const VectorXd& sigma = svd.singularValues();
  const VectorXd filtered = (sigma.array() / (sigma.array().square() + lambda * lambda)).matrix();
  return -eta * svd.matrixV() * filtered.asDiagonal() * svd.matrixU().transpose() * g;
}

TEST(Controller, DampedPseudoinverseMatchesTheSvdFormula) {
  std::mt19937 rng(7);
  std::normal_distribution<double> normal;
  // Both factorization paths (n_a <= n_y and n_a > n_y), well and badly conditioned
  for (const auto& [n_y, n_a] : {std::pair{3, 2}, std::pair{2, 3}}) {
    for (const double conditioning : {1.0, 1e-3}) {
      MatrixXd B(n_y, n_a);
      for (double& x : B.reshaped()) x = normal(rng);
      // Shrink the last singular value to make the J near-singular
      Eigen::JacobiSVD<MatrixXd> svd(B, Eigen::ComputeFullU | Eigen::ComputeFullV);
      VectorXd sigma = svd.singularValues();
      sigma[sigma.size() - 1] *= conditioning;
      MatrixXd S = MatrixXd::Zero(n_y, n_a);
      S.diagonal() = sigma;
      B = svd.matrixU() * S * svd.matrixV().transpose();
      const MatrixXd A = 0.3 * MatrixXd::Identity(n_y, n_y);
      const VectorXd c = VectorXd::LinSpaced(n_y, 0.5, -0.5);
      const FeatureModel model = MakeModel(A, B, c);
      ControllerOptions options;
      options.gain = 0.7;
      options.horizon = 1;
      options.jacobian_rows = JacobianRows::kAll;  // the paper's J^#, unweighted
      std::string spec;
      for (int i = 0; i < n_y; ++i) spec += (i ? "," : "") + ("s" + std::to_string(i)) + "=0.1:1.5";
      Controller controller(model, ParseObjectiveSpec(spec), options);
      const VectorXd s = VectorXd::LinSpaced(n_y, -1.0, 1.0);
      const ControlOutput& out = controller.Step(s, VectorXd::Zero(n_a));
      // Singular values, damping and status as documented
      const double ratio = sigma.minCoeff() / sigma.maxCoeff();
      EXPECT_NEAR(out.sigma_max, sigma.maxCoeff(), kSolveTol);
      EXPECT_NEAR(out.sigma_min, sigma.minCoeff(), kSolveTol);
      const bool near_singular = ratio < options.singular_ratio;
      EXPECT_EQ(out.status, near_singular ? ControlStatus::kNearSingular : ControlStatus::kOk);
      const double q = ratio / options.singular_ratio;
      const double lambda =
          near_singular ? options.damping * sigma.maxCoeff() * std::sqrt(1 - q * q) : 0.0;
      EXPECT_NEAR(out.lambda, lambda, kSolveTol);
      // The step: the SVD formula at the prediction from a = 0
      const VectorXd g = 1.5 * (A * s + c - VectorXd::Constant(n_y, 0.1));
      EXPECT_TRUE(testing::MatrixNear(out.step, DampedStep(B, g, options.gain, lambda), kSolveTol));
      EXPECT_TRUE(testing::MatrixNear(out.action, out.step, 0.0));
    }
  }
}

TEST(Controller, ObjectiveRowsGiveAGaussNewtonStepOnPhi) {
  // y = 0.3 s + B a + c; the objective names s0 (weight 4) and s1 (weight 1), not s2
  MatrixXd B(3, 2);
  B << 1.0, 0.2, -0.3, 0.8, 0.5, 0.5;
  const VectorXd c = VectorXd::LinSpaced(3, 0.5, -0.5);
  const ObjectiveSpec spec = ParseObjectiveSpec("s0=0.1:4,s1=-0.2");
  ControllerOptions options;
  options.horizon = 1;
  const VectorXd s = VectorXd::LinSpaced(3, -1.0, 1.0);
  const VectorXd y = 0.3 * s + c;
  // Gauss-Newton on phi: residuals sqrt(w) (y - r), Jacobian sqrt(w) J over the named rows
  const Eigen::Vector2d residual(2.0 * (y[0] - 0.1), y[1] + 0.2);
  MatrixXd Jw(2, 2);
  Jw << 2.0 * B.row(0), B.row(1);
  const VectorXd expected = -options.gain * Jw.inverse() * residual;
  for (const double unit : {1.0, 1000.0}) {
    // The unnamed output's units do not matter
    MatrixXd B_unit = B;
    B_unit.row(2) *= unit;
    const FeatureModel model = MakeModel(0.3 * MatrixXd::Identity(3, 3), B_unit, c);
    Controller controller(model, spec, options);
    const ControlOutput& out = controller.Step(s, VectorXd::Zero(2));
    EXPECT_TRUE(testing::MatrixNear(out.step, expected, kSolveTol)) << unit;
  }
}

TEST(Controller, SingularJacobianGivesABoundedStep) {
  // Two actions with the same effect: rank 1
  MatrixXd B(2, 2);
  B << 1.0, 1.0, 0.5, 0.5;
  const FeatureModel model = MakeModel(MatrixXd::Identity(2, 2), B, VectorXd::Zero(2));
  ControllerOptions options;
  options.gain = 1.0;
  Controller controller(model, ParseObjectiveSpec("s0=0,s1=0"), options);
  for (const double scale : {1.0, 1e6}) {
    const VectorXd s = scale * Eigen::Vector2d(1.0, -3.0);
    const ControlOutput& out = controller.Step(s, VectorXd::Zero(2));
    EXPECT_EQ(out.status, ControlStatus::kNearSingular);
    EXPECT_TRUE(out.near_singular);
    ASSERT_TRUE(out.step.allFinite());
    // Nothing along the null direction u0 - u1; norm within |J^#| |g| <= |g| / (2 lambda)
    EXPECT_NEAR(out.step[0], out.step[1], kSolveTol * scale);
    EXPECT_LE(out.step.norm(), s.norm() / (2 * out.lambda) * (1 + kSolveTol));
  }

  // No effect at all: J = 0, no step
  const FeatureModel inert =
      MakeModel(MatrixXd::Identity(2, 2), MatrixXd::Zero(2, 2), VectorXd::Zero(2));
  Controller stuck(inert, ParseObjectiveSpec("s0=0"), ControllerOptions{});
  const ControlOutput& out = stuck.Step(Eigen::Vector2d(1.0, 1.0), VectorXd::Zero(2));
  EXPECT_EQ(out.status, ControlStatus::kNearSingular);
  EXPECT_TRUE(testing::MatrixNear(out.action, VectorXd::Zero(2), 0.0));
}

TEST(Controller, ActionAndRateLimitsHold) {
  const FeatureModel model = RampLikeModel();
  ControllerOptions options;
  options.scheme = ActionScheme::kIncremental;
  options.horizon = 1;
  options.progress_window = -1;  // the limits, not the stall, are under test
  options.gain = 1.0;
  options.action_min = Eigen::Vector2d(-0.5, -0.2);
  options.action_max = Eigen::Vector2d(0.4, 0.3);
  options.max_rate = Eigen::Vector2d(0.05, 0.1);
  Controller controller(model, ParseObjectiveSpec("s2=3,s3=-3"), options);
  const auto ws = model.MakeWorkspace();
  VectorXd s = VectorXd::Zero(4), a = VectorXd::Zero(2), next(4);
  int saturated = 0;
  for (int t = 0; t < 100; ++t) {
    const ControlOutput& out = controller.Step(s, a);
    for (int j = 0; j < 2; ++j) {
      EXPECT_GE(out.action[j], options.action_min[j]);
      EXPECT_LE(out.action[j], options.action_max[j]);
      EXPECT_LE(std::abs(out.action[j] - a[j]), options.max_rate[j] * (1 + 1e-12));
    }
    // Saturated exactly when the unclipped action differs from the applied one
    const bool clipped = (a + out.step - out.action).cwiseAbs().maxCoeff() > 0.0;
    EXPECT_EQ(out.saturated, clipped);
    EXPECT_EQ(out.status, clipped ? ControlStatus::kSaturated : ControlStatus::kOk);
    // The one level's part: its step bent by the clip is limited
    EXPECT_EQ(out.levels[0].status, clipped ? LevelStatus::kLimited : LevelStatus::kSatisfied);
    saturated += out.saturated;
    a = out.action;
    model.Predict(s, a, next, *ws);
    s = next;
  }
  EXPECT_GT(saturated, 10);  // the unreachable targets keep the limits busy

  // Saturated in the null space instead: the same limits hold, the step is the action's
  options.limits = LimitScheme::kNullSpace;
  Controller sns(model, ParseObjectiveSpec("s2=3,s3=-3"), options);
  s.setZero();
  a.setZero();
  saturated = 0;
  for (int t = 0; t < 100; ++t) {
    const ControlOutput& out = sns.Step(s, a);
    for (int j = 0; j < 2; ++j) {
      EXPECT_GE(out.action[j], options.action_min[j]);
      EXPECT_LE(out.action[j], options.action_max[j]);
      EXPECT_LE(std::abs(out.action[j] - a[j]), options.max_rate[j] * (1 + 1e-12));
    }
    EXPECT_TRUE(testing::MatrixNear(out.action, a + out.step, 1e-15));
    saturated += out.saturated;
    a = out.action;
    model.Predict(s, a, next, *ws);
    s = next;
  }
  EXPECT_GT(saturated, 10);
}

// The ramp-like model with the training domain [-1, 1] on every input.
FeatureModel RampLikeModelOnUnitBox() {
  FeatureModelData data = RampLikeModel().data();
  data.input_min = VectorXd::Constant(6, -1.0);
  data.input_max = VectorXd::Constant(6, 1.0);
  return FeatureModel(std::move(data));
}

TEST(Controller, UntrustworthyInputGivesTheSafeAction) {
  const FeatureModel model = RampLikeModelOnUnitBox();
  ControllerOptions options;
  options.safe_action = Eigen::Vector2d(0.1, -0.2);
  options.max_rate = Eigen::Vector2d(0.01, 0.01);  // not applied to the safe action
  Controller controller(model, ParseObjectiveSpec("s2=0,s3=0"), options);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  const VectorXd a = Eigen::Vector2d(0.5, 0.5);
  // Non-finite state or action
  for (const auto& [s, a_in] :
       {std::pair<VectorXd, VectorXd>{Eigen::Vector4d(0, nan, 0, 0), a},
        std::pair<VectorXd, VectorXd>{Eigen::Vector4d(0, 0, inf, 0), a},
        std::pair<VectorXd, VectorXd>{VectorXd::Zero(4), Eigen::Vector2d(0, -inf)}}) {
    const ControlOutput& out = controller.Step(s, a_in);
    EXPECT_EQ(out.status, ControlStatus::kNonFiniteInput);
    EXPECT_TRUE(testing::MatrixNear(out.action, options.safe_action, 0.0));
    EXPECT_TRUE(testing::MatrixNear(out.step, VectorXd::Zero(2), 0.0));
  }
  // Outside the training domain, and inside it once widened by a margin
  const VectorXd outside = Eigen::Vector4d(0, 0, 1.5, 0);
  EXPECT_EQ(controller.Step(outside, a).status, ControlStatus::kOutsideDomain);
  EXPECT_TRUE(testing::MatrixNear(controller.last().action, options.safe_action, 0.0));
  options.domain_margin = 0.5;  // widens [-1, 1] to [-2, 2]
  Controller tolerant(model, ParseObjectiveSpec("s2=0,s3=0"), options);
  EXPECT_NE(tolerant.Step(outside, a).status, ControlStatus::kOutsideDomain);
  EXPECT_TRUE(tolerant.last().action.allFinite());
}

TEST(Controller, FrozenStateValueGivesTheSafeAction) {
  const FeatureModel model = RampLikeModelOnUnitBox();
  ControllerOptions options;
  options.safe_action = Eigen::Vector2d(0.1, -0.2);
  options.frozen_steps = 3;
  Controller controller(model, ParseObjectiveSpec("s2=0,s3=0"), options);
  const VectorXd a = VectorXd::Zero(2);
  VectorXd s = Eigen::Vector4d(0.1, -0.1, 0.2, 0.3);
  // Moving readings are fine; then s0 sticks while the others move: the third repeat of
  // the same value (the fourth equal reading) is the frozen sensor, until it moves again.
  for (int t = 0; t < 5; ++t) {
    s.array() += 1e-3;
    EXPECT_NE(controller.Step(s, a).status, ControlStatus::kFrozenInput) << t;
  }
  std::vector<ControlStatus> statuses;
  statuses.reserve(4);
  g_allocations = 0;
  g_counting = true;
  for (int t = 0; t < 4; ++t) {
    s.tail(3).array() += 1e-3;
    statuses.push_back(controller.Step(s, a).status);
  }
  g_counting = false;
  EXPECT_EQ(g_allocations, 0);
  EXPECT_NE(statuses[0], ControlStatus::kFrozenInput);
  EXPECT_NE(statuses[1], ControlStatus::kFrozenInput);
  EXPECT_EQ(statuses[2], ControlStatus::kFrozenInput);
  EXPECT_EQ(statuses[3], ControlStatus::kFrozenInput);
  EXPECT_TRUE(testing::MatrixNear(controller.last().action, options.safe_action, 0.0));
  EXPECT_STREQ(ToString(ControlStatus::kFrozenInput), "frozen_input");
  s[0] += 1e-3;
  EXPECT_NE(controller.Step(s, a).status, ControlStatus::kFrozenInput);
  // Off by default: a constant state is then never frozen.
  Controller unchecked(model, ParseObjectiveSpec("s2=0,s3=0"), ControllerOptions{});
  for (int t = 0; t < 10; ++t) EXPECT_NE(unchecked.Step(s, a).status, ControlStatus::kFrozenInput);
  // Only watched variables count: s1 stuck is ignored when only s0 is watched.
  options.frozen_watch = {"s0"};
  Controller watching(model, ParseObjectiveSpec("s2=0,s3=0"), options);
  for (int t = 0; t < 10; ++t) {
    s[0] += 1e-3;
    EXPECT_NE(watching.Step(s, a).status, ControlStatus::kFrozenInput) << t;
  }
  options.frozen_watch = {"nope"};
  EXPECT_NE(ErrorOf([&] {
              Controller(model, ParseObjectiveSpec("s2=0,s3=0"), options);
            }).find("frozen_watch"),
            std::string::npos);
  options.frozen_steps = -1;
  EXPECT_NE(ErrorOf([&] { options.Validate(); }).find("frozen_steps"), std::string::npos);
}

TEST(Controller, HeldEffectorsStayAtTheirSafeValues) {
  const FeatureModel model = RampLikeModel();
  ControllerOptions options;
  options.effectors = {"u1"};
  options.horizon = 1;
  options.jacobian_rows = JacobianRows::kAll;  // J^# over every output, as checked below
  options.safe_action = Eigen::Vector2d(0.3, 0.0);
  Controller controller(model, ParseObjectiveSpec("s2=0,s3=0"), options);
  ASSERT_EQ(controller.effectors(), std::vector<int>{1});
  const auto ws = model.MakeWorkspace();
  VectorXd s = VectorXd::Zero(4), a = options.safe_action, y(4);
  MatrixXd J(4, 2);
  for (int t = 0; t < 20; ++t) {
    const ControlOutput& out = controller.Step(s, a);
    EXPECT_EQ(out.action[0], 0.3);
    EXPECT_EQ(out.step[0], 0.0);
    // One usable column: J^# g = J_1^T g / |J_1|^2, at the prediction from (0.3, 0)
    const Eigen::Vector2d base(0.3, 0.0);
    model.Predict(s, base, y, *ws);
    model.JacobianAction(s, base, J, *ws);
    Eigen::Vector4d g(0, 0, y[2], y[3]);
    EXPECT_NEAR(out.step[1], -options.gain * J.col(1).dot(g) / J.col(1).squaredNorm(), kSolveTol);
    a = out.action;
    model.Predict(s, a, y, *ws);
    s = y;
  }
}

TEST(Controller, HorizonJacobianIsTheRolloutsDerivative) {
  MatrixXd B(2, 2);
  B << 1.0, 0.2, 0.1, 0.8;
  const std::vector<QuadraticTerm> quadratic = {
      {0, 0, 2, 0.2}, {0, 3, 3, 0.1}, {1, 0, 1, 0.3}, {1, 1, 3, -0.2}};
  MatrixXd A(2, 2);
  A << 0.9, 0.1, -0.2, 0.7;
  const FeatureModel model = MakeModel(A, B, Eigen::Vector2d(0.05, -0.1), quadratic);
  constexpr int kHorizon = 3;
  ControllerOptions options;
  options.scheme = ActionScheme::kIncremental;
  options.horizon = kHorizon;
  options.gain = 1.0;
  Controller controller(model, ParseObjectiveSpec("s0=0.5,s1=-0.2"), options);
  const VectorXd s = Eigen::Vector2d(0.3, -0.4);
  const VectorXd a = Eigen::Vector2d(0.2, 0.1);
  const ControlOutput& out = controller.Step(s, a);
  ASSERT_EQ(out.status, ControlStatus::kOk);
  // The rollout y_h(a) with a held, differentiated by central differences
  const auto ws = model.MakeWorkspace();
  auto rollout = [&](const VectorXd& action) {
    VectorXd x = s, y(2);
    for (int k = 0; k < kHorizon; ++k) {
      model.Predict(x, action, y, *ws);
      x = y;
    }
    return x;
  };
  MatrixXd J(2, 2);
  for (int j = 0; j < 2; ++j) {
    VectorXd up = a, down = a;
    up[j] += kJacobianFdStep;
    down[j] -= kJacobianFdStep;
    J.col(j) = (rollout(up) - rollout(down)) / (2 * kJacobianFdStep);
  }
  const VectorXd g = rollout(a) - Eigen::Vector2d(0.5, -0.2);
  const VectorXd expected = -J.colPivHouseholderQr().solve(g);
  EXPECT_TRUE(testing::MatrixNear(out.step, expected, kJacobianFdTol));
  EXPECT_NEAR(out.objective, 0.5 * g.squaredNorm(), 1e-14);
}

// Every field of two outputs, bit for bit.
void ExpectSameOutput(const ControlOutput& a, const ControlOutput& b, int t) {
  EXPECT_TRUE(a.action == b.action) << t;
  EXPECT_TRUE(a.step == b.step) << t;
  EXPECT_EQ(a.status, b.status) << t;
  EXPECT_EQ(a.saturated, b.saturated) << t;
  EXPECT_EQ(a.near_singular, b.near_singular) << t;
  // NaN when not evaluated (a safe step): the same bits either way
  EXPECT_TRUE(a.objective == b.objective || (std::isnan(a.objective) && std::isnan(b.objective)))
      << t;
  EXPECT_EQ(a.sigma_min, b.sigma_min) << t;
  EXPECT_EQ(a.sigma_max, b.sigma_max) << t;
  EXPECT_EQ(a.lambda, b.lambda) << t;
}

// A quadratic model of two states, one torque and one velocity reference, on the box [-2, 2],
// and the plant it gets wrong by a gain and an offset: the disturbance estimate has work.
FeatureModel MixedKindsModel() {
  MatrixXd A(2, 2), B(2, 2);
  A << 0.9, 0.05, 0.0, 1.0;
  B << 0.1, 0.0, 0.02, 0.04;
  FeatureModelData data = MakeModel(A, B, VectorXd::Zero(2), {{0, 0, 2, 0.05}}).data();
  data.action_kinds = {ActionKind::kTorque, ActionKind::kVelocity};
  data.input_min = VectorXd::Constant(4, -2.0);
  data.input_max = VectorXd::Constant(4, 2.0);
  return FeatureModel(std::move(data));
}
VectorXd MixedKindsPlant(const VectorXd& s, const VectorXd& a) {
  VectorXd next(2);
  next[0] = 0.9 * s[0] + 0.05 * s[1] + 0.12 * a[0] + 0.05 * s[0] * a[0] + 0.01;
  next[1] = s[1] + 0.03 * a[0] + 0.04 * a[1];
  return next;
}

TEST(Controller, ResetGivesExactlyTheOutputsOfANewController) {
  const FeatureModel model = MixedKindsModel();
  const ObjectiveSpec objective = ParseObjectiveSpec("s0=0.8,s1=-0.5");
  ControllerOptions options;
  options.horizon = 3;
  options.frozen_steps = 2;  // the frozen-sensor counts are history too
  options.frozen_watch = {"s0"};
  options.max_rate = Eigen::Vector2d(0.2, 0.2);
  Controller used(model, objective, options);
  Controller fresh(model, objective, options);
  Controller unreset(model, objective, options);
  // History: a run with the model's error to estimate, a stuck reading, a non-finite one
  VectorXd s = VectorXd::Zero(2), a = VectorXd::Zero(2);
  std::vector<ControlStatus> seen;
  seen.reserve(40);
  for (int t = 0; t < 40; ++t) {
    VectorXd reading = s;
    if (t == 10) reading[1] = std::numeric_limits<double>::quiet_NaN();
    const ControlOutput& out = used.Step(reading, a);
    unreset.Step(reading, a);
    seen.push_back(out.status);
    a = out.action;
    if (t < 20 || t > 23) s = MixedKindsPlant(s, a);  // the plant stands still for 4 steps
  }
  const auto saw = [&](ControlStatus status) {
    return std::find(seen.begin(), seen.end(), status) != seen.end();
  };
  ASSERT_TRUE(saw(ControlStatus::kNonFiniteInput) && saw(ControlStatus::kFrozenInput) &&
              saw(ControlStatus::kOk));
  EXPECT_EQ(seen.back(), ControlStatus::kOk);  // the estimate has been at work since
  g_allocations = 0;
  g_counting = true;
  used.Reset();
  g_counting = false;
  EXPECT_EQ(g_allocations, 0);
  ExpectSameOutput(used.last(), fresh.last(), -1);
  // From rest again: step for step the new controller's outputs
  s.setZero();
  a.setZero();
  bool differs_without_reset = false;
  for (int t = 0; t < 60; ++t) {
    const ControlOutput& out = used.Step(s, a);
    ExpectSameOutput(out, fresh.Step(s, a), t);
    differs_without_reset |= !(unreset.Step(s, a).action == out.action);
    a = out.action;
    s = MixedKindsPlant(s, a);
  }
  // The test can fail: without the reset the history changes the actions
  EXPECT_TRUE(differs_without_reset);
}

TEST(Controller, SetModelSwapsTheModelAndKeepsTheHistory) {
  const FeatureModel model = MixedKindsModel();
  const ObjectiveSpec objective = ParseObjectiveSpec("s0=0.8,s1=-0.5");
  ControllerOptions options;
  options.horizon = 3;

  // A copy of the model (another object): every output as if nothing had been swapped,
  // the disturbance estimate and the previous state included
  const FeatureModel copy(model.data());
  Controller swapped(model, objective, options);
  Controller kept(model, objective, options);
  VectorXd s = VectorXd::Zero(2), a = VectorXd::Zero(2);
  for (int t = 0; t < 50; ++t) {
    if (t == 25) {
      auto workspace = copy.MakeWorkspace();  // made beforehand, by the fitting thread say
      g_allocations = 0;
      g_counting = true;
      Eigen::internal::set_is_malloc_allowed(false);
      swapped.SetModel(copy, std::move(workspace));
      Eigen::internal::set_is_malloc_allowed(true);
      g_counting = false;
      EXPECT_EQ(g_allocations, 0);
      EXPECT_EQ(&swapped.model(), &copy);
    }
    const ControlOutput& out = swapped.Step(s, a);
    ExpectSameOutput(out, kept.Step(s, a), t);
    a = out.action;
    s = MixedKindsPlant(s, a);
  }

  // Another model: the next step is the new model's, and limits from the training range follow it
  FeatureModelData data = model.data();
  data.outputs[0].coefficients[2] = 0.12;  // the torque's gain, as the plant's
  data.input_min = VectorXd::Constant(4, -3.0);
  data.input_max = VectorXd::Constant(4, 3.0);
  const FeatureModel refit(std::move(data));
  ControllerOptions plain = options;
  plain.estimate_disturbance = false;  // nothing but the model then decides the step
  Controller controller(model, objective, plain);
  for (int t = 0; t < 5; ++t) a = controller.Step(s, a).action;
  EXPECT_EQ(controller.action_max()[0], 2.0);
  controller.SetModel(refit);
  EXPECT_EQ(controller.action_max()[0], 3.0);
  EXPECT_EQ(controller.action_min()[1], -3.0);
  Controller on_refit(refit, objective, plain);
  const ControlOutput& out = controller.Step(s, a);
  EXPECT_TRUE(out.step == on_refit.Step(s, a).step);
  EXPECT_TRUE(out.action == on_refit.last().action);
  // Steps after the swap allocate nothing
  g_allocations = 0;
  g_counting = true;
  Eigen::internal::set_is_malloc_allowed(false);
  for (int t = 0; t < 5; ++t) a = controller.Step(s, a).action;
  Eigen::internal::set_is_malloc_allowed(true);
  g_counting = false;
  EXPECT_EQ(g_allocations, 0);

  // Another shape is refused with the difference named, and the controller keeps its model
  const auto refused = [&](FeatureModelData other, const std::string& expected) {
    const FeatureModel stranger(std::move(other));
    const std::string message = ErrorOf([&] { controller.SetModel(stranger); });
    EXPECT_NE(message.find(expected), std::string::npos) << message;
    EXPECT_EQ(&controller.model(), &refit);
  };
  data = model.data();
  data.state = {"s0", "x"};
  data.outputs[1].target = "x";
  refused(data,
          "expected a model with the states s0, s1 (the current model's, in its order), "
          "got s0, x");
  data = model.data();
  data.action = {"u1", "u0"};
  refused(data, "the actions u0, u1");
  data = model.data();
  data.action_kinds = {ActionKind::kTorque, ActionKind::kTorque};
  refused(data,
          "the action kinds torque, velocity (the current model's, in its order), got "
          "torque, torque");
  data = model.data();
  data.outputs.pop_back();
  data.noise_covariance.resize(0, 0);
  refused(data, "the outputs s0, s1");
  // A workspace of another model, or none
  EXPECT_NE(ErrorOf([&] { controller.SetModel(copy, model.MakeWorkspace()); }).find("workspace"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { controller.SetModel(copy, nullptr); }).find("expected a workspace"),
            std::string::npos);
  EXPECT_EQ(&controller.model(), &refit);
}

// The controller keeps a pointer to its model: a temporary one is refused at compile time.
static_assert(
    !std::is_constructible_v<Controller, FeatureModel&&, const ObjectiveSpec&, ControllerOptions>);
static_assert(std::is_constructible_v<Controller, const FeatureModel&, const ObjectiveSpec&,
                                      ControllerOptions>);
// Nor can a temporary replace it.
template <typename T>
concept CanSetModel = requires(Controller& c, T&& m) {
  c.SetModel(std::forward<T>(m));
};
static_assert(!CanSetModel<FeatureModel&&>);
static_assert(CanSetModel<const FeatureModel&>);

TEST(Controller, RejectsBadSetup) {
  const FeatureModel model = RampLikeModel();
  const ObjectiveSpec wheels = ParseObjectiveSpec("s2=0");
  ControllerOptions options;
  options.effectors = {"u0", "shoulder"};
  std::string message = ErrorOf([&] { Controller(model, wheels, options); });
  EXPECT_NE(message.find("unknown action 'shoulder'; the model's actions: u0, u1"),
            std::string::npos)
      << message;
  for (const double gain : {0.0, 2.0}) {
    options = ControllerOptions{};
    options.gain = gain;
    message = ErrorOf([&] { Controller(model, wheels, options); });
    EXPECT_NE(message.find("options.gain: expected eta in (0, 1]"), std::string::npos) << message;
  }
  options = ControllerOptions{};
  options.action_min = VectorXd::Zero(3);
  EXPECT_NE(ErrorOf([&] { Controller(model, wheels, options); }).find("options.action_min"),
            std::string::npos);
  options = ControllerOptions{};
  options.action_min = Eigen::Vector2d(0.1, 0.1);
  EXPECT_NE(ErrorOf([&] { Controller(model, wheels, options); }).find("safe_action"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              Controller(model, ParseObjectiveSpec("wheel=0"), ControllerOptions{});
            }).find("known variables: s0, s1, s2, s3"),
            std::string::npos);
  Controller controller(model, wheels, ControllerOptions{});
  EXPECT_NE(
      ErrorOf([&] { controller.Step(VectorXd::Zero(3), VectorXd::Zero(2)); }).find("expected 4"),
      std::string::npos);

  // An output that is not a state: no measured-state objective on it, no rollout
  FeatureModelData data = model.data();
  data.outputs[3].target = "wheel_speed";
  const FeatureModel partial(std::move(data));
  options = ControllerOptions{};
  options.evaluate_at = ObjectivePoint::kCurrent;
  message = ErrorOf([&] { Controller(partial, ParseObjectiveSpec("wheel_speed=0"), options); });
  EXPECT_NE(message.find("not a state input"), std::string::npos) << message;
  options = ControllerOptions{};
  options.horizon = 2;
  message = ErrorOf([&] { Controller(partial, ParseObjectiveSpec("wheel_speed=0"), options); });
  EXPECT_NE(message.find("no output predicts s3"), std::string::npos) << message;
}

TEST(VariableMap, GathersAndScattersByName) {
  const VariableMap map({"t", "pitch", "wheel_l", "wheel_r"}, {"wheel_r", "pitch"}, "state");
  const Eigen::Vector4d robot(9.0, 0.1, 2.0, 3.0);
  Eigen::Vector2d model_order;
  map.Gather(robot, model_order);
  EXPECT_TRUE(testing::MatrixNear(model_order, Eigen::Vector2d(3.0, 0.1), 0.0));
  Eigen::Vector4d back = Eigen::Vector4d::Zero();
  map.Scatter(model_order, back);
  EXPECT_TRUE(testing::MatrixNear(back, Eigen::Vector4d(0.0, 0.1, 0.0, 3.0), 0.0));
  const std::string message = ErrorOf([] { VariableMap({"a", "b"}, {"b", "c", "d"}, "state"); });
  EXPECT_NE(
      message.find("state: the model's variable(s) c, d are not in the given names; known: a, b"),
      std::string::npos)
      << message;
}

// Integrators s' = s + B a (velocity references, proportional: a = delta), the stack's
// test plants: the fixed point is where every level is done, and its value is known.
FeatureModel Integrators(const MatrixXd& B) {
  return MakeModel(MatrixXd::Identity(B.rows(), B.rows()), B, VectorXd::Zero(B.rows()));
}

// Runs the controller on its own model from s0 for steps; returns the final state. Checks
// that every action is finite and within the controller's limits.
VectorXd RunStack(const FeatureModel& model, Controller& controller, VectorXd s, int steps,
                  const std::function<void(const ControlOutput&)>& check = {}) {
  VectorXd a = VectorXd::Zero(model.num_action()), next(model.num_outputs());
  const auto ws = model.MakeWorkspace();
  for (int t = 0; t < steps; ++t) {
    const ControlOutput& out = controller.Step(s, a);
    EXPECT_TRUE(out.action.allFinite());
    for (int j = 0; j < model.num_action(); ++j) {
      EXPECT_GE(out.action[j], controller.action_min()[j]);
      EXPECT_LE(out.action[j], controller.action_max()[j]);
    }
    if (check) check(out);
    a = out.action;
    model.Predict(s, a, next, *ws);
    s = next;
  }
  return s;
}

// Exact models: the levels converge geometrically, to rounding.
constexpr double kReachedTol = 1e-9;

TEST(Controller, StackOfConflictingLevelsKeepsTheFirstExactly) {
  // s0 = u0 + u1 (scaled), s1 = u0, s2 = u1: s0 - s1 - s2 stays at its start, -0.2
  MatrixXd B(3, 2);
  B << 0.1, 0.1, 0.1, 0.0, 0.0, 0.1;
  const FeatureModel model = Integrators(B);
  ControllerOptions options;
  options.horizon = 1;
  const VectorXd s0 = Eigen::Vector3d(0.0, 0.3, -0.1);
  // Level 1: s0 to 1; level 2 would rather have s1 = s2 = 0, which contradicts it
  Controller stack(model, ParseObjectiveSpec("s0=1;s1=0,s2=0"), options);
  ASSERT_EQ(stack.num_levels(), 2);
  int conflicting = 0;
  const VectorXd end = RunStack(model, stack, s0, 100, [&](const ControlOutput& out) {
    EXPECT_EQ(out.levels[0].status, LevelStatus::kSatisfied);
    conflicting += out.levels[1].status == LevelStatus::kConflicting;
    EXPECT_EQ(out.status, ControlStatus::kOk);
  });
  EXPECT_NEAR(end[0], 1.0, kReachedTol);
  // Level 2 the best it can in the null space: s1 + s2 = 1.2 with s1^2 + s2^2 least
  EXPECT_NEAR(end[1], 0.6, kReachedTol);
  EXPECT_NEAR(end[2], 0.6, kReachedTol);
  EXPECT_EQ(conflicting, 100);
  EXPECT_NEAR(stack.last().levels[0].objective, 0.0, kConvergedObjective);
  EXPECT_NEAR(stack.last().levels[1].objective, 0.36, 1e-9);
  EXPECT_NEAR(stack.last().objective, 0.36, 1e-9);
  // One level of the same terms trades s0 against the others: it misses s0 = 1
  Controller sum(model, ParseObjectiveSpec("s0=1,s1=0,s2=0"), options);
  EXPECT_GT(std::abs(RunStack(model, sum, s0, 100)[0] - 1.0), 0.1);
}

TEST(Controller, StackOfCompatibleLevelsReachesEvery) {
  MatrixXd B(3, 2);
  B << 0.1, 0.1, 0.1, 0.0, 0.0, 0.1;
  const FeatureModel model = Integrators(B);
  ControllerOptions options;
  options.horizon = 1;
  Controller stack(model, ParseObjectiveSpec("s0=1;s1=0.2:3"), options);
  const VectorXd end = RunStack(model, stack, VectorXd::Zero(3), 100, [](const ControlOutput& out) {
    EXPECT_EQ(out.levels[0].status, LevelStatus::kSatisfied);
    EXPECT_EQ(out.levels[1].status, LevelStatus::kSatisfied);
  });
  EXPECT_NEAR(end[0], 1.0, kReachedTol);
  EXPECT_NEAR(end[1], 0.2, kReachedTol);
}

TEST(Controller, SaturationInTheNullSpaceHoldsTheFirstLevelWhereClippingBreaksIt) {
  // s0 = u0 + u1 + u2 (scaled), s1 = u0; u0 limited to +-0.5, the others to +-3
  MatrixXd B(2, 3);
  B << 0.1, 0.1, 0.1, 0.1, 0.0, 0.0;
  const FeatureModel model = Integrators(B);
  ControllerOptions options;
  options.horizon = 1;
  options.progress_window = -1;
  options.action_min = Eigen::Vector3d(-0.5, -3.0, -3.0);
  options.action_max = Eigen::Vector3d(0.5, 3.0, 3.0);
  // Level 2 wants s1 far away, through u0 mostly
  const ObjectiveSpec spec = ParseObjectiveSpec("s0=1;s1=5");
  // SNS (the default for a stack): u0 on its bound, u1 and u2 keep level 1 exact
  Controller sns(model, spec, options);
  double worst_late = 0.0;
  int t = 0;
  VectorXd s = RunStack(model, sns, VectorXd::Zero(2), 60, [&](const ControlOutput& out) {
    EXPECT_EQ(out.levels[0].status, LevelStatus::kSatisfied) << t;
    EXPECT_LE(out.levels[0].residual, 1e-12);
    if (t++ > 40) worst_late = std::max(worst_late, out.levels[0].objective);
  });
  EXPECT_NEAR(s[0], 1.0, kReachedTol);
  EXPECT_LT(worst_late, kConvergedObjective);
  EXPECT_TRUE(sns.last().saturated);
  EXPECT_EQ(sns.last().status, ControlStatus::kSaturated);
  EXPECT_EQ(sns.last().levels[1].status, LevelStatus::kLimited);
  EXPECT_EQ(sns.last().action[0], 0.5);  // level 2 gets what u0 can give
  // Clipping after the solve: the null-space compensation for u0 is clipped away
  options.limits = LimitScheme::kClip;
  Controller clip(model, spec, options);
  int limited = 0;
  s = RunStack(model, clip, VectorXd::Zero(2), 60, [&](const ControlOutput& out) {
    limited += out.levels[0].status == LevelStatus::kLimited;
  });
  EXPECT_GT(std::abs(s[0] - 1.0), 0.1);
  EXPECT_GT(limited, 40);
  // One level, redundant: SNS keeps its direction where clipping bends it
  options.limits = LimitScheme::kNullSpace;
  // (eta of the error 0.6 is u0 + u1 + u2 = 3: 1 each, u0 over its bound)
  Controller one_sns(model, ParseObjectiveSpec("s0=0.6"), options);
  const ControlOutput& first = one_sns.Step(VectorXd::Zero(2), VectorXd::Zero(3));
  EXPECT_EQ(first.levels[0].status, LevelStatus::kSatisfied);
  EXPECT_TRUE(testing::MatrixNear(first.action, Eigen::Vector3d(0.5, 1.25, 1.25), 1e-12));
  options.limits = LimitScheme::kAuto;
  Controller one_clip(model, ParseObjectiveSpec("s0=0.6"), options);
  const ControlOutput& clipped = one_clip.Step(VectorXd::Zero(2), VectorXd::Zero(3));
  EXPECT_EQ(clipped.levels[0].status, LevelStatus::kLimited);
  EXPECT_TRUE(testing::MatrixNear(clipped.action, Eigen::Vector3d(0.5, 1.0, 1.0), 1e-12));
}

TEST(Controller, SingularFirstLevelIsReportedAndStaysFinite) {
  // Level 1 names s0 and s1, both moved only by u0 + u1 (rank 1); level 2 uses u2
  MatrixXd B(3, 3);
  B << 0.1, 0.1, 0.0, 0.05, 0.05, 0.0, 0.0, 0.0, 0.1;
  const FeatureModel model = Integrators(B);
  ControllerOptions options;
  options.horizon = 1;
  Controller stack(model, ParseObjectiveSpec("s0=1,s1=0.5;s2=0.3"), options);
  const VectorXd end = RunStack(model, stack, VectorXd::Zero(3), 200, [](const ControlOutput& out) {
    EXPECT_EQ(out.levels[0].status, LevelStatus::kSingular);
    EXPECT_EQ(out.status, ControlStatus::kNearSingular);
    EXPECT_TRUE(out.near_singular);
    EXPECT_GT(out.lambda, 0.0);
  });
  // The consistent targets are reached (the damping slows only the singular direction)
  EXPECT_NEAR(end[0], 1.0, 1e-6);
  EXPECT_NEAR(end[1], 0.5, 1e-6);
  EXPECT_NEAR(end[2], 0.3, kReachedTol);
  // A first level the actions cannot move: singular, no step from it, level 2 still served
  MatrixXd inert = B;
  inert.row(0).setZero();
  const FeatureModel deaf = Integrators(inert);
  Controller stuck(deaf, ParseObjectiveSpec("s0=1;s2=0.3"), options);
  const VectorXd s = RunStack(deaf, stuck, VectorXd::Zero(3), 100, [](const ControlOutput& out) {
    EXPECT_EQ(out.levels[0].status, LevelStatus::kSingular);
  });
  EXPECT_EQ(s[0], 0.0);
  EXPECT_NEAR(s[2], 0.3, kReachedTol);
}

TEST(Controller, ThreeLevelStackEndsAtThePrioritizedOptimum) {
  std::mt19937 rng(12);
  std::normal_distribution<double> normal;
  // Five integrators moved by four actions: levels of 1, 2 and 2 rows
  MatrixXd B = 0.1 * MatrixXd::NullaryExpr(5, 4, [&] { return normal(rng); });
  const FeatureModel model = Integrators(B);
  ControllerOptions options;
  options.horizon = 1;
  const Eigen::VectorXd target = (VectorXd(5) << 0.5, -0.3, 0.2, 0.4, -0.6).finished();
  Controller stack(model, ParseObjectiveSpec("s0=0.5;s1=-0.3,s2=0.2:2;s3=0.4:2,s4=-0.6"), options);
  const VectorXd end = RunStack(model, stack, VectorXd::Zero(5), 200);
  EXPECT_TRUE(testing::MatrixNear(end.head(3), target.head(3), kReachedTol));
  // Level 3 over the one direction left: u = u_p + z n with B_012 n = 0, least squares in
  // its weights (2 on s3, 1 on s4)
  const MatrixXd B012 = B.topRows(3);
  Eigen::FullPivLU<MatrixXd> lu(B012);
  const VectorXd n = lu.kernel().col(0);
  const VectorXd u_p = B012.completeOrthogonalDecomposition().solve(target.head(3));
  const Eigen::Vector2d w(std::sqrt(2.0), 1.0);
  const VectorXd e = w.asDiagonal() * (B.bottomRows(2) * u_p - target.tail(2));
  const VectorXd d = w.asDiagonal() * (B.bottomRows(2) * n);
  const double z = -d.dot(e) / d.dot(d);
  EXPECT_TRUE(testing::MatrixNear(end.tail(2), B.bottomRows(2) * (u_p + z * n), kReachedTol));
  const auto& levels = stack.last().levels;
  ASSERT_EQ(levels.size(), 3u);
  EXPECT_EQ(levels[0].status, LevelStatus::kSatisfied);
  EXPECT_EQ(levels[1].status, LevelStatus::kSatisfied);
  EXPECT_EQ(levels[2].status, LevelStatus::kConflicting);
  // A reset gives exactly a new controller's steps
  stack.Reset();
  Controller fresh(model, stack.objective(), options);
  const VectorXd s = VectorXd::LinSpaced(5, -0.2, 0.2), a = VectorXd::Constant(4, 0.1);
  for (int t = 0; t < 3; ++t) {
    const ControlOutput& x = stack.Step(s, a);
    const ControlOutput& y = fresh.Step(s, a);
    EXPECT_TRUE(x.action == y.action);
    for (int k = 0; k < 3; ++k) EXPECT_EQ(x.levels[k].objective, y.levels[k].objective);
  }
}

TEST(Controller, StackKeepsTheSchemesHorizonAndDisturbanceEstimate) {
  // The learned torque arm (incremental, automatic horizon, disturbance estimate) and the
  // velocity arm (proportional): q0 first, q1 second, both reachable
  for (const auto& [plant, kind] :
       {std::pair<Plant, ActionKind>{TorqueArm, ActionKind::kTorque},
        std::pair<Plant, ActionKind>{VelocityArm, ActionKind::kVelocity}}) {
    const FeatureModel model = LearnedModel(plant, 3.0, kind);
    const VectorXd lo = model.data().input_min.head(2), hi = model.data().input_max.head(2);
    const VectorXd target = lo + (VectorXd(2) << 0.7, 0.3).finished().cwiseProduct(hi - lo);
    const ObjectiveSpec spec =
        ParseObjectiveSpec("q0=" + std::to_string(target[0]) + ";q1=" + std::to_string(target[1]));
    Controller controller(model, spec, ControllerOptions{});
    VectorXd s = VectorXd::Zero(4), a = VectorXd::Zero(2);
    VectorXd worst = VectorXd::Zero(2);
    constexpr int kSteps = 500, kHold = 100;
    for (int t = 0; t < kSteps; ++t) {
      a = controller.Step(s, a).action;
      s = plant(s, a);
      if (t >= kSteps - kHold) {
        worst = worst.cwiseMax((s.head(2) - target).cwiseAbs().cwiseQuotient(hi - lo));
      }
    }
    EXPECT_LT(worst.maxCoeff(), kReachedFraction) << worst.transpose();
    EXPECT_GT(controller.horizon(), 1);
  }
}

TEST(Controller, StackRejectsBadSetup) {
  const FeatureModel model = RampLikeModel();
  ControllerOptions options;
  options.jacobian_rows = JacobianRows::kAll;
  std::string message =
      ErrorOf([&] { Controller(model, ParseObjectiveSpec("s2=0;s3=0"), options); });
  EXPECT_NE(message.find("jacobian_rows: 'all' puts every output's row into one least-squares "
                         "problem, which leaves no null space for the lower levels of a stack "
                         "of 2 levels"),
            std::string::npos)
      << message;
  // One level under 'all' with saturation in the null space is fine
  options.limits = LimitScheme::kNullSpace;
  EXPECT_EQ(Controller(model, ParseObjectiveSpec("s2=0,s3=0"), options).num_levels(), 1);
  message = ErrorOf(
      [&] { Controller(model, ParseObjectiveSpec("s2=0;s3=0,wheel=1"), ControllerOptions{}); });
  EXPECT_NE(message.find("objective level 2, term 2 ('wheel'): unknown variable 'wheel'; "
                         "known variables: s0, s1, s2, s3"),
            std::string::npos)
      << message;
  options = ControllerOptions{};
  options.conflict_ratio = 1.0;
  message = ErrorOf([&] { Controller(model, ParseObjectiveSpec("s2=0;s3=0"), options); });
  EXPECT_NE(message.find("options.conflict_ratio: expected a value in (0, 1)"), std::string::npos)
      << message;
  EXPECT_EQ(ParseLimitScheme("null_space"), LimitScheme::kNullSpace);
  EXPECT_EQ(LimitSchemeNames(), (std::vector<std::string>{"auto", "clip", "null_space"}));
  EXPECT_NE(ErrorOf([] { ParseLimitScheme("qp"); }).find("limit scheme"), std::string::npos);
}

// A paper-sized model: 10 states, 2 actions, degree 2 (90 features), 10 outputs, dense
// random coefficients.
FeatureModel PaperSizedModel(std::mt19937& rng) {
  std::normal_distribution<double> normal;
  FeatureModelData data;
  data.state = Names("s", 10);
  data.action = Names("u", 2);
  data.degree = 2;
  for (int i = 0; i < 10; ++i) {
    OutputModel out;
    out.target = data.state[i];
    out.intercept = 0.01 * normal(rng);
    out.coefficients = VectorXd::NullaryExpr(90, [&] { return 0.1 * normal(rng); });
    data.outputs.push_back(out);
  }
  data.input_min = VectorXd::Constant(12, -10.0);
  data.input_max = VectorXd::Constant(12, 10.0);
  return FeatureModel(std::move(data));
}

// 12 states, 9 actions, degree 2 (21 + 231 = 252 features), 12 outputs, dense random
// coefficients: a stable state part, the actions each moving a few states.
FeatureModel WideModel(std::mt19937& rng) {
  std::normal_distribution<double> normal;
  FeatureModelData data;
  data.state = Names("s", 12);
  data.action = Names("u", 9);
  data.degree = 2;
  for (int i = 0; i < 12; ++i) {
    OutputModel out;
    out.target = data.state[i];
    out.coefficients = VectorXd::NullaryExpr(252, [&] { return 0.01 * normal(rng); });
    out.coefficients[i] += 0.9;
    for (int j = 0; j < 9; ++j) out.coefficients[12 + j] += 0.3 * normal(rng);
    data.outputs.push_back(out);
  }
  data.input_min = VectorXd::Constant(21, -10.0);
  data.input_max = VectorXd::Constant(21, 10.0);
  return FeatureModel(std::move(data));
}

TEST(Controller, StepAllocatesNothing) {
  std::mt19937 rng(3);
  std::normal_distribution<double> normal;
  const FeatureModel model = PaperSizedModel(rng);
  const ObjectiveSpec wheels = ParseObjectiveSpec("s3=0,s4=0:2");
  std::vector<ControllerOptions> configurations(5);
  configurations[4].action_kinds = {ActionKind::kTorque, ActionKind::kVelocity};
  configurations[4].horizon = 3;  // one action held, one acting for a step
  configurations[1].scheme = ActionScheme::kIncremental;
  configurations[1].horizon = 3;
  configurations[1].action_min = Eigen::Vector2d(-0.01, -0.01);
  configurations[1].action_max = Eigen::Vector2d(0.01, 0.01);
  configurations[1].max_rate = Eigen::Vector2d(0.001, 0.001);
  configurations[2].effectors = {"u1"};
  configurations[3].evaluate_at = ObjectivePoint::kCurrent;
  const VectorXd s = VectorXd::NullaryExpr(10, [&] { return normal(rng); });
  VectorXd a = VectorXd::Zero(2);
  VectorXd bad = s;
  bad[2] = std::numeric_limits<double>::quiet_NaN();
  VectorXd far = s;
  far[0] = 100.0;
  for (const ControllerOptions& options : configurations) {
    Controller controller(model, wheels, options);
    int finite_steps = 0;
    // Steps on every path: normal, non-finite, outside the domain
    g_allocations = 0;
    g_counting = true;
    Eigen::internal::set_is_malloc_allowed(false);
    for (int t = 0; t < 10; ++t) {
      a = controller.Step(s, a).action;
      finite_steps += a.allFinite();
    }
    controller.Step(bad, a);
    controller.Step(far, a);
    // and after a reset
    controller.Reset();
    finite_steps += controller.Step(s, a).action.allFinite();
    Eigen::internal::set_is_malloc_allowed(true);
    g_counting = false;
    EXPECT_EQ(g_allocations, 0);
    EXPECT_EQ(finite_steps, 11);
    EXPECT_EQ(controller.Step(far, a).status, ControlStatus::kOutsideDomain);
  }
  // The stack: 9 actions, three levels, every path (SNS with tight limits and rates, clip,
  // a horizon with torques and velocities, the measured state, effectors)
  const FeatureModel wide = WideModel(rng);
  const ObjectiveSpec levels = ParseObjectiveSpec("s0=1,s1=-1;s2=0.5:2,s3=0,s4=1;s5=0,s6=0,s7=2");
  std::vector<ControllerOptions> stacks(6);
  stacks[1].action_min = VectorXd::Constant(9, -0.01);
  stacks[1].action_max = VectorXd::Constant(9, 0.01);
  stacks[1].max_rate = VectorXd::Constant(9, 0.002);
  stacks[2].limits = LimitScheme::kClip;
  stacks[2].action_min = stacks[1].action_min;
  stacks[2].action_max = stacks[1].action_max;
  stacks[3].horizon = 3;
  stacks[3].action_kinds.assign(9, ActionKind::kVelocity);
  for (int j = 0; j < 9; j += 2) stacks[3].action_kinds[j] = ActionKind::kTorque;
  stacks[4].evaluate_at = ObjectivePoint::kCurrent;
  stacks[5].effectors = {"u0", "u2", "u3", "u5", "u8"};
  const VectorXd s_wide = VectorXd::NullaryExpr(12, [&] { return 0.3 * normal(rng); });
  VectorXd bad_wide = s_wide, far_wide = s_wide;
  bad_wide[1] = std::numeric_limits<double>::infinity();
  far_wide[0] = 100.0;
  for (const ControllerOptions& options : stacks) {
    Controller controller(wide, levels, options);
    VectorXd a_wide = VectorXd::Zero(9);
    int finite_steps = 0;
    g_allocations = 0;
    g_counting = true;
    Eigen::internal::set_is_malloc_allowed(false);
    for (int t = 0; t < 10; ++t) {
      a_wide = controller.Step(s_wide, a_wide).action;
      finite_steps += a_wide.allFinite();
    }
    controller.Step(bad_wide, a_wide);
    controller.Step(far_wide, a_wide);
    controller.Reset();
    finite_steps += controller.Step(s_wide, a_wide).action.allFinite();
    Eigen::internal::set_is_malloc_allowed(true);
    g_counting = false;
    EXPECT_EQ(g_allocations, 0);
    EXPECT_EQ(finite_steps, 11);
    EXPECT_EQ(controller.last().levels.size(), 3u);
    EXPECT_NE(controller.last().levels[0].status, LevelStatus::kSkipped);
  }
  // The tight limits saturated in the null space
  Controller tight(wide, levels, stacks[1]);
  EXPECT_TRUE(tight.Step(s_wide, VectorXd::Zero(9)).saturated);

  // The counter works: a heap vector is counted (through malloc, which is hooked only
  // without AddressSanitizer; with it, Eigen's own check above catches Eigen's allocations)
#if CML_TEST_HOOK_MALLOC
  g_allocations = 0;
  g_counting = true;
  VectorXd heap = VectorXd::Zero(100);
  g_counting = false;
  EXPECT_GE(g_allocations, 1);
  EXPECT_EQ(heap.size(), 100);
#endif
}

}  // namespace
}  // namespace cml
