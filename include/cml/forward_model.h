// A learned forward model  y = W psi(s, a) + b + eps,  eps ~ N(0, Sigma),
// with y = s_{t+1} (target mode "next", the paper's) or y = s_{t+1} - s_t ("delta").
// Constant after construction: prediction and Jacobians write into caller-owned
// buffers (a Workspace made once), so one model can serve many threads.
#pragma once

#include <Eigen/Dense>
#include <string>
#include <string_view>
#include <vector>

#include "cml/basis.h"
#include "cml/criterion.h"

namespace cml {

enum class TargetMode { kNext, kDelta };
const char* ToString(TargetMode m);              // "next", "delta"
TargetMode ParseTargetMode(std::string_view s);  // throws cml::Error

// What an action is to the plant; the controller's defaults follow from it
// (docs/control.md, "Which action scheme").
enum class ActionKind {
  kVelocity,  // a velocity reference: the plant integrates it, and a = 0 holds still
  kTorque,    // a torque, force or any level the plant settles under when it is held
};
const char* ToString(ActionKind kind);           // "velocity", "torque"
ActionKind ParseActionKind(std::string_view s);  // throws cml::Error

// What was learned for one output.
struct OutputModel {
  std::string target;            // name of the predicted variable
  double intercept = 0.0;        // b_i, original units
  Eigen::VectorXd coefficients;  // row i of W (k), original units, 0 where not selected
  std::vector<int> selected;     // feature indices with nonzero coefficients, ascending
  double criterion_value = 0.0;  // at the chosen knot (NaN for "ols": nothing was chosen)
  double alpha = 0.0;            // penalty at the chosen knot (scikit-learn's scale)
  double rss = 0.0;              // residual sum of squares at the chosen knot
  double r2 = 0.0;               // 1 - RSS / Syy
  int knots = 0;                 // number of knots on the path
};

// An input set aside before fitting, and why ("constant").
struct DroppedInput {
  std::string name;
  std::string reason;
};

// Seconds spent in each phase of a fit.
struct FitTiming {
  double read = 0, features = 0, gram = 0, paths = 0, total = 0;
};

// Everything a model is made of; validated by the ForwardModel constructor.
struct ForwardModelData {
  std::vector<std::string> state;        // state inputs s (n_s)
  std::vector<std::string> action;       // action inputs a (n_a); z = [s; a]
  std::vector<ActionKind> action_kinds;  // (n_a); empty: every action kVelocity
  std::vector<DroppedInput> dropped;
  TargetMode target_mode = TargetMode::kNext;
  int degree = 2;
  bool standardize = true;
  Criterion criterion = Criterion::kBic;
  std::vector<OutputModel> outputs;      // n_y
  Eigen::MatrixXd noise_covariance;      // Sigma (n_y x n_y)
  long samples = 0;                      // transitions used
  Eigen::VectorXd input_min, input_max;  // training domain of z (n_z)
  FitTiming timing;
};

class ForwardModel;
// The model with the kinds of its actions set by name: kinds[i] is the kind of names[i]
// (the fit's action columns; an action the fit set aside is skipped). Throws cml::Error
// when the sizes differ or a model action is not named.
ForwardModel WithActionKinds(const ForwardModel& model, const std::vector<std::string>& names,
                             const std::vector<ActionKind>& kinds);

class ForwardModel {
 public:
  // Scratch space for one caller; make it once with MakeWorkspace().
  struct Workspace {
    Eigen::VectorXd z;        // (n_z)
    Eigen::VectorXd psi;      // (k)
    Eigen::MatrixXd dpsi_dz;  // (k x n_z)
  };

  // Throws cml::Error when the parts are inconsistent (sizes, names, non-finite numbers,
  // delta-mode targets that are not state inputs).
  explicit ForwardModel(ForwardModelData data);

  const ForwardModelData& data() const { return data_; }
  const PolynomialBasis& basis() const { return basis_; }
  int num_state() const { return static_cast<int>(data_.state.size()); }
  int num_action() const { return static_cast<int>(data_.action.size()); }
  int num_outputs() const { return static_cast<int>(data_.outputs.size()); }
  int num_features() const { return basis_.num_features(); }
  std::vector<std::string> output_names() const;
  const Eigen::MatrixXd& W() const { return W_; }  // (n_y x k), original units
  const Eigen::VectorXd& b() const { return b_; }  // (n_y)

  Workspace MakeWorkspace() const;

  // Predicted outputs (n_y) at (s, a); in delta mode the state is added back, so the
  // result is always the predicted next value of each target. Allocates nothing.
  void Predict(const Eigen::Ref<const Eigen::VectorXd>& s,
               const Eigen::Ref<const Eigen::VectorXd>& a, Eigen::Ref<Eigen::VectorXd> y,
               Workspace& ws) const;
  // d y / d a (n_y x n_a) and d y / d s (n_y x n_s), analytic. Allocate nothing.
  void JacobianAction(const Eigen::Ref<const Eigen::VectorXd>& s,
                      const Eigen::Ref<const Eigen::VectorXd>& a, Eigen::Ref<Eigen::MatrixXd> J,
                      Workspace& ws) const;
  void JacobianState(const Eigen::Ref<const Eigen::VectorXd>& s,
                     const Eigen::Ref<const Eigen::VectorXd>& a, Eigen::Ref<Eigen::MatrixXd> J,
                     Workspace& ws) const;

  // True when every component of z = [s; a] lies within the training range, widened by
  // margin times the range on each side.
  bool InTrainingDomain(const Eigen::Ref<const Eigen::VectorXd>& s,
                        const Eigen::Ref<const Eigen::VectorXd>& a, double margin = 0.0) const;

  // Index of a state input / action input / output by name, or -1.
  int StateIndex(std::string_view name) const;
  int ActionIndex(std::string_view name) const;
  int OutputIndex(std::string_view name) const;

 private:
  ForwardModelData data_;
  PolynomialBasis basis_;
  Eigen::MatrixXd W_;
  Eigen::VectorXd b_;
  std::vector<int> delta_state_index_;  // per output: state index added back in delta mode, or -1
};

}  // namespace cml
