#include "cml/feature_model.h"

#include <cassert>
#include <cmath>

#include "cml/error.h"
#include "cml/names.h"

namespace cml {
namespace {

std::vector<std::string> Concat(const std::vector<std::string>& a,
                                const std::vector<std::string>& b) {
  std::vector<std::string> c = a;
  c.insert(c.end(), b.begin(), b.end());
  return c;
}

}  // namespace

constexpr Named<TargetMode> kTargetModeNames[] = {
    {TargetMode::kNext, "next"},
    {TargetMode::kDelta, "delta"},
};

const char* ToString(TargetMode m) { return NameIn(kTargetModeNames, m); }
TargetMode ParseTargetMode(std::string_view s) {
  return ParseIn(kTargetModeNames, s, "target mode");
}
std::vector<std::string> TargetModeNames() { return NamesIn(kTargetModeNames); }

struct FeatureModel::Workspace final : ModelWorkspace {
  explicit Workspace(const FeatureModel& model)
      : ModelWorkspace(model),
        z(model.num_inputs()),
        psi(model.num_features()),
        dpsi_dz(model.num_features(), model.num_inputs()),
        scratch(model.basis().scratch_size()) {}
  Eigen::VectorXd z;        // (n_z)
  Eigen::VectorXd psi;      // (k)
  Eigen::MatrixXd dpsi_dz;  // (k x n_z)
  Eigen::VectorXd scratch;  // the basis's trigonometric factors
};

ModelDescription FeatureModel::Describe(const FeatureModelData& data) {
  ModelDescription d{data.state,     data.action,   data.action_kinds, {}, data.noise_covariance,
                     data.input_min, data.input_max};
  for (const OutputModel& out : data.outputs) d.outputs.push_back(out.target);
  return d;
}

FeatureModel::FeatureModel(FeatureModelData data)
    : ForwardModel(Describe(data)),
      data_(std::move(data)),
      basis_(data_.basis.empty() ? Basis(Concat(data_.state, data_.action), data_.degree)
                                 : Basis(Concat(data_.state, data_.action), data_.basis)) {
  data_.basis = basis_.ToString();
  data_.degree = basis_.degree();
  // The defaults the description filled in, kept in the data too.
  data_.action_kinds = action_kinds();
  data_.noise_covariance = noise_covariance();
  data_.input_min = input_min();
  data_.input_max = input_max();

  // Coefficients: one row of W and one intercept per output, finite, in original units.
  const int k = basis_.num_features();
  const int n_y = num_outputs();
  W_.resize(n_y, k);
  b_.resize(n_y);
  for (int i = 0; i < n_y; ++i) {
    OutputModel& out = data_.outputs[i];
    const std::string field = "outputs[" + std::to_string(i) + "]";
    if (out.coefficients.size() != k) {
      throw Error(field + ".coefficients: expected " + std::to_string(k) + " numbers, got " +
                  std::to_string(out.coefficients.size()));
    }
    if (!out.coefficients.allFinite() || !std::isfinite(out.intercept)) {
      throw Error(field + ": coefficients and intercept must be finite");
    }
    W_.row(i) = out.coefficients.transpose();
    b_[i] = out.intercept;
    // The selection is derived from the coefficients, the single source of truth.
    out.selected.clear();
    for (int m = 0; m < k; ++m) {
      if (out.coefficients[m] != 0.0) out.selected.push_back(m);
    }
  }

  IndexSelectedFeatures();

  // Delta mode adds the current value of each target's state back.
  delta_state_index_.assign(n_y, -1);
  if (data_.target_mode == TargetMode::kDelta) {
    for (int i = 0; i < n_y; ++i) {
      delta_state_index_[i] = StateIndex(data_.outputs[i].target);
      if (delta_state_index_[i] < 0) {
        throw Error("feature model: target " + Quoted(data_.outputs[i].target) +
                    " is not a state input, so it cannot be predicted in delta mode");
      }
    }
  }
}

void FeatureModel::IndexSelectedFeatures() {
  // Per output, its selected features with their coefficients, for Predict
  output_begin_.assign(1, 0);
  for (int i = 0; i < num_outputs(); ++i) {
    for (const int m : data_.outputs[i].selected) selected_.emplace_back(m, W_(i, m));
    output_begin_.push_back(static_cast<int>(selected_.size()));
  }

  // Per action, the features with that action that some output selects, in feature order
  const int n_s = num_state();
  std::vector<std::vector<ActionTerm>> per_action(num_action());
  for (int m = 0; m < basis_.num_features(); ++m) {
    if ((W_.col(m).array() == 0.0).all()) continue;
    const int begin = basis_.factor_begin(m), end = basis_.factor_begin(m + 1);
    for (int t = begin; t < end; ++t) {
      const int j = basis_.factor(t).input - n_s;
      if (j < 0) continue;
      ActionTerm term{t, static_cast<int>(factors_.size()), 0, static_cast<int>(weights_.size()),
                      0};
      // d psi_m / d a_j by this factor: g'(a_j) times the other factors, in input order
      // (for a monomial p a_j^(p-1) prod_{u != j} z_u^P_mu)
      for (int u = begin; u < end; ++u) {
        if (u != t) factors_.push_back(u);
      }
      for (int i = 0; i < num_outputs(); ++i) {
        if (W_(i, m) != 0.0) weights_.emplace_back(i, W_(i, m));
      }
      term.factor_end = static_cast<int>(factors_.size());
      term.weight_end = static_cast<int>(weights_.size());
      per_action[j].push_back(term);
    }
  }
  action_begin_.assign(1, 0);
  for (const std::vector<ActionTerm>& terms : per_action) {
    action_terms_.insert(action_terms_.end(), terms.begin(), terms.end());
    action_begin_.push_back(static_cast<int>(action_terms_.size()));
  }
}

std::unique_ptr<ModelWorkspace> FeatureModel::MakeWorkspace() const {
  return std::make_unique<Workspace>(*this);
}

void FeatureModel::DoPredict(const Eigen::Ref<const Eigen::VectorXd>& s,
                             const Eigen::Ref<const Eigen::VectorXd>& a,
                             Eigen::Ref<Eigen::VectorXd> y, ModelWorkspace& base) const {
  Workspace& ws = static_cast<Workspace&>(base);
  assert(ws.z.size() == num_inputs() && ws.psi.size() == num_features());
  ws.z.head(num_state()) = s;
  ws.z.tail(num_action()) = a;
  basis_.Evaluate(ws.z, ws.psi, ws.scratch);
  // W psi over the selected features, in feature order (as the dense product sums them)
  for (int i = 0; i < num_outputs(); ++i) {
    double sum = 0.0;
    for (int t = output_begin_[i]; t < output_begin_[i + 1]; ++t) {
      sum += selected_[t].second * ws.psi[selected_[t].first];
    }
    y[i] = sum;
  }
  y += b_;
  for (int i = 0; i < num_outputs(); ++i) {
    if (delta_state_index_[i] >= 0) y[i] += s[delta_state_index_[i]];
  }
}

const Eigen::MatrixXd& FeatureModel::FeatureJacobian(const Eigen::Ref<const Eigen::VectorXd>& s,
                                                     const Eigen::Ref<const Eigen::VectorXd>& a,
                                                     ModelWorkspace& base) const {
  Workspace& ws = static_cast<Workspace&>(base);
  assert(ws.z.size() == num_inputs() && ws.dpsi_dz.rows() == num_features() &&
         ws.dpsi_dz.cols() == num_inputs());
  ws.z.head(num_state()) = s;
  ws.z.tail(num_action()) = a;
  basis_.Jacobian(ws.z, ws.dpsi_dz, ws.scratch);
  return ws.dpsi_dz;
}

void FeatureModel::DoJacobianAction(const Eigen::Ref<const Eigen::VectorXd>& s,
                                    const Eigen::Ref<const Eigen::VectorXd>& a,
                                    Eigen::Ref<Eigen::MatrixXd> J, ModelWorkspace& base) const {
  Workspace& ws = static_cast<Workspace&>(base);
  assert(ws.z.size() == num_inputs());
  ws.z.head(num_state()) = s;
  ws.z.tail(num_action()) = a;
  if (ws.scratch.size() > 0) basis_.FillScratch(ws.z, ws.scratch);
  // J(i, j) = sum over the selected features m with a_j of W(i, m) d psi_m / d a_j, the
  // derivative computed as the basis computes it, summed in feature order
  J.setZero();
  for (int j = 0; j < num_action(); ++j) {
    for (int t = action_begin_[j]; t < action_begin_[j + 1]; ++t) {
      const ActionTerm& term = action_terms_[t];
      double d = Basis::FactorDerivative(basis_.factor(term.factor), ws.z, ws.scratch);
      for (int f = term.factor_begin; f < term.factor_end; ++f) {
        d *= Basis::FactorValue(basis_.factor(factors_[f]), ws.z, ws.scratch);
      }
      for (int w = term.weight_begin; w < term.weight_end; ++w) {
        J(weights_[w].first, j) += weights_[w].second * d;
      }
    }
  }
}

void FeatureModel::DoJacobianState(const Eigen::Ref<const Eigen::VectorXd>& s,
                                   const Eigen::Ref<const Eigen::VectorXd>& a,
                                   Eigen::Ref<Eigen::MatrixXd> J, ModelWorkspace& ws) const {
  const Eigen::MatrixXd& dpsi_dz = FeatureJacobian(s, a, ws);
  for (int j = 0; j < num_state(); ++j) J.col(j).noalias() = W_ * dpsi_dz.col(j);
  for (int i = 0; i < num_outputs(); ++i) {
    if (delta_state_index_[i] >= 0) J(i, delta_state_index_[i]) += 1.0;
  }
}

}  // namespace cml
