// A model linear in features, the paper's:  y = W psi(s, a) + b + eps,  eps ~ N(0, Sigma),
// with y = s_{t+1} (target mode "next") or y = s_{t+1} - s_t ("delta", the state added back
// on prediction, so Predict always gives next values). psi is a feature library over
// z = [s; a] (basis.h): all monomials of degree 1..d by default (the paper's), or any library
// a specification declares (polynomials, sin and cos, unions, products). W is sparse when fitted
// by the lasso (fit.h), dense by least squares; how it was fitted is the fit's summary
// (FitSummary), not the model's. Kind "linear-features" in model files.
#pragma once

#include <Eigen/Dense>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "cml/basis.h"
#include "cml/forward_model.h"

namespace cml {

enum class TargetMode { kNext, kDelta };
const char* ToString(TargetMode m);              // "next", "delta"
TargetMode ParseTargetMode(std::string_view s);  // throws cml::Error
std::vector<std::string> TargetModeNames();      // every mode's name, in the order above

// One output's row of the model.
struct OutputModel {
  std::string target;            // name of the predicted variable
  double intercept = 0.0;        // b_i, original units
  Eigen::VectorXd coefficients;  // row i of W (k), original units, 0 where not selected
  std::vector<int> selected;     // features with nonzero coefficients, ascending (derived)
};

// Everything a feature model is made of; validated by the FeatureModel constructor.
struct FeatureModelData {
  std::vector<std::string> state;        // state inputs s (n_s)
  std::vector<std::string> action;       // action inputs a (n_a); z = [s; a]
  std::vector<ActionKind> action_kinds;  // (n_a); empty: every action kVelocity
  TargetMode target_mode = TargetMode::kNext;
  // The feature library over z: its specification (basis.h), or, when empty, the polynomial
  // library of this degree ("poly:<degree>"). The model keeps the library's canonical
  // specification in `basis`, and in `degree` its degree (0 when it is not poly:D).
  int degree = 2;
  std::string basis;
  std::vector<OutputModel> outputs;      // n_y
  Eigen::MatrixXd noise_covariance;      // Sigma (n_y x n_y); empty: zero
  Eigen::VectorXd input_min, input_max;  // training box of z (n_z); empty: unbounded
};

class FeatureModel final : public ForwardModel {
 public:
  static constexpr const char* kKind = "linear-features";

  // Throws cml::Error when the parts are inconsistent (sizes, names, non-finite numbers,
  // delta-mode targets that are not state inputs).
  explicit FeatureModel(FeatureModelData data);

  const char* kind() const override { return kKind; }
  const FeatureModelData& data() const { return data_; }
  const Basis& basis() const { return basis_; }
  int num_features() const { return basis_.num_features(); }
  const Eigen::MatrixXd& W() const { return W_; }  // (n_y x k), original units
  const Eigen::VectorXd& b() const { return b_; }  // (n_y)

  std::unique_ptr<ModelWorkspace> MakeWorkspace() const override;

 private:
  struct Workspace;
  static ModelDescription Describe(const FeatureModelData& data);
  void DoPredict(const Eigen::Ref<const Eigen::VectorXd>& s,
                 const Eigen::Ref<const Eigen::VectorXd>& a, Eigen::Ref<Eigen::VectorXd> y,
                 ModelWorkspace& ws) const override;
  void DoJacobianAction(const Eigen::Ref<const Eigen::VectorXd>& s,
                        const Eigen::Ref<const Eigen::VectorXd>& a, Eigen::Ref<Eigen::MatrixXd> J,
                        ModelWorkspace& ws) const override;
  void DoJacobianState(const Eigen::Ref<const Eigen::VectorXd>& s,
                       const Eigen::Ref<const Eigen::VectorXd>& a, Eigen::Ref<Eigen::MatrixXd> J,
                       ModelWorkspace& ws) const override;
  // The features' Jacobian d psi / d z at z = [s; a], in the workspace.
  const Eigen::MatrixXd& FeatureJacobian(const Eigen::Ref<const Eigen::VectorXd>& s,
                                         const Eigen::Ref<const Eigen::VectorXd>& a,
                                         ModelWorkspace& ws) const;

  // d f / d a from the selected features that contain an action (most of d psi / d a is
  // zero, and most of W): per action j the terms [action_begin_[j], action_begin_[j + 1]),
  // in feature order, each the derivative of one factor of a_j of one feature (g'(a_j)
  // times the feature's other factors; a feature with two factors of a_j, a*sin(a), has two
  // terms) and the outputs that select that feature, with their coefficients. Summed in
  // feature order, as the dense product W d psi / d a is.
  struct ActionTerm {
    int factor;                    // the factor differentiated, an index into the basis's
    int factor_begin, factor_end;  // the feature's other factors in factors_
    int weight_begin, weight_end;  // the outputs selecting it in weights_
  };
  // Builds output_begin_, selected_ and the action terms from W (at construction).
  void IndexSelectedFeatures();

  FeatureModelData data_;
  Basis basis_;
  Eigen::MatrixXd W_;
  Eigen::VectorXd b_;
  std::vector<int> delta_state_index_;  // per output: state index added back in delta mode, or -1
  // y_i = b_i + sum over output i's selected features of W(i, m) psi_m, in feature order:
  // (feature, coefficient) pairs [output_begin_[i], output_begin_[i + 1]).
  std::vector<int> output_begin_;                 // (n_y + 1)
  std::vector<std::pair<int, double>> selected_;  // (feature, coefficient)
  std::vector<int> action_begin_;                 // (n_a + 1)
  std::vector<ActionTerm> action_terms_;
  std::vector<int> factors_;                     // factor indices into the basis's, in order
  std::vector<std::pair<int, double>> weights_;  // (output, coefficient), by output
};

}  // namespace cml
