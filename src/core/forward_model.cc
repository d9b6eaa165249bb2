#include "cml/forward_model.h"

#include <cmath>
#include <limits>
#include <set>

#include "cml/error.h"

namespace cml {
namespace {

std::vector<std::string> Concat(const std::vector<std::string>& a,
                                const std::vector<std::string>& b) {
  std::vector<std::string> c = a;
  c.insert(c.end(), b.begin(), b.end());
  return c;
}

int IndexOf(const std::vector<std::string>& names, std::string_view name) {
  for (size_t i = 0; i < names.size(); ++i) {
    if (names[i] == name) return static_cast<int>(i);
  }
  return -1;
}

}  // namespace

const char* ToString(TargetMode m) { return m == TargetMode::kNext ? "next" : "delta"; }

TargetMode ParseTargetMode(std::string_view s) {
  if (s == "next") return TargetMode::kNext;
  if (s == "delta") return TargetMode::kDelta;
  throw Error("target mode: expected 'next' or 'delta', got " + Quoted(s));
}

const char* ToString(ActionKind kind) {
  return kind == ActionKind::kVelocity ? "velocity" : "torque";
}

ActionKind ParseActionKind(std::string_view s) {
  if (s == "velocity") return ActionKind::kVelocity;
  if (s == "torque") return ActionKind::kTorque;
  throw Error("action kind: expected 'velocity' or 'torque', got " + Quoted(s));
}

ForwardModel WithActionKinds(const ForwardModel& model, const std::vector<std::string>& names,
                             const std::vector<ActionKind>& kinds) {
  if (kinds.size() != names.size()) {
    throw Error("action kinds: expected " + std::to_string(names.size()) +
                " kinds (one per action), got " + std::to_string(kinds.size()));
  }
  ForwardModelData data = model.data();
  for (int j = 0; j < model.num_action(); ++j) {
    const int i = IndexOf(names, data.action[j]);
    if (i < 0) throw Error("action kinds: no kind given for action " + Quoted(data.action[j]));
    data.action_kinds[j] = kinds[i];
  }
  return ForwardModel(std::move(data));
}

ForwardModel::ForwardModel(ForwardModelData data)
    : data_(std::move(data)), basis_(Concat(data_.state, data_.action), data_.degree) {
  const int k = basis_.num_features();
  const int n_z = basis_.num_inputs();
  const int n_y = num_outputs();
  if (data_.state.empty())
    throw Error("forward model: expected at least one state input, got none");
  if (n_y == 0) throw Error("forward model: expected at least one output, got none");

  // Coefficients: one row of W and one intercept per output, finite, in original units.
  W_.resize(n_y, k);
  b_.resize(n_y);
  std::set<std::string> targets;
  for (int i = 0; i < n_y; ++i) {
    OutputModel& out = data_.outputs[i];
    const std::string field = "outputs[" + std::to_string(i) + "]";
    if (out.target.empty()) throw Error(field + ".target: expected a name, got an empty string");
    if (!targets.insert(out.target).second) {
      throw Error(field + ".target: " + Quoted(out.target) + " is predicted twice");
    }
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

  // Delta mode adds the current value of each target's state back.
  delta_state_index_.assign(n_y, -1);
  if (data_.target_mode == TargetMode::kDelta) {
    for (int i = 0; i < n_y; ++i) {
      delta_state_index_[i] = IndexOf(data_.state, data_.outputs[i].target);
      if (delta_state_index_[i] < 0) {
        throw Error("forward model: target " + Quoted(data_.outputs[i].target) +
                    " is not a state input, so it cannot be predicted in delta mode");
      }
    }
  }

  // Action kinds (empty means velocity references, the uBot's)
  if (data_.action_kinds.empty()) data_.action_kinds.assign(num_action(), ActionKind::kVelocity);
  if (static_cast<int>(data_.action_kinds.size()) != num_action()) {
    throw Error("action_kinds: expected " + std::to_string(num_action()) +
                " kinds (one per action), got " + std::to_string(data_.action_kinds.size()));
  }

  // Noise covariance (empty means unknown: zero) and training domain (empty means unbounded).
  if (data_.noise_covariance.size() == 0) data_.noise_covariance = Eigen::MatrixXd::Zero(n_y, n_y);
  if (data_.noise_covariance.rows() != n_y || data_.noise_covariance.cols() != n_y ||
      !data_.noise_covariance.allFinite()) {
    throw Error("noise_covariance: expected a finite " + std::to_string(n_y) + "x" +
                std::to_string(n_y) + " matrix");
  }
  constexpr double kInf = std::numeric_limits<double>::infinity();
  if (data_.input_min.size() == 0) data_.input_min = Eigen::VectorXd::Constant(n_z, -kInf);
  if (data_.input_max.size() == 0) data_.input_max = Eigen::VectorXd::Constant(n_z, kInf);
  if (data_.input_min.size() != n_z || data_.input_max.size() != n_z ||
      (data_.input_min.array() > data_.input_max.array()).any() || data_.input_min.hasNaN() ||
      data_.input_max.hasNaN()) {
    throw Error("training: expected min <= max for each of the " + std::to_string(n_z) + " inputs");
  }
}

std::vector<std::string> ForwardModel::output_names() const {
  std::vector<std::string> names;
  for (const auto& out : data_.outputs) names.push_back(out.target);
  return names;
}

ForwardModel::Workspace ForwardModel::MakeWorkspace() const {
  return {Eigen::VectorXd::Zero(basis_.num_inputs()), Eigen::VectorXd::Zero(num_features()),
          Eigen::MatrixXd::Zero(num_features(), basis_.num_inputs())};
}

namespace {

void CheckSizes(const ForwardModel& model, Eigen::Index s, Eigen::Index a) {
  if (s != model.num_state() || a != model.num_action()) {
    throw Error("forward model: expected " + std::to_string(model.num_state()) + " states and " +
                std::to_string(model.num_action()) + " actions, got " + std::to_string(s) +
                " and " + std::to_string(a));
  }
}

// z = [s; a] into the workspace, after checking the sizes of the inputs and the result.
void LoadInput(const ForwardModel& model, const Eigen::Ref<const Eigen::VectorXd>& s,
               const Eigen::Ref<const Eigen::VectorXd>& a, Eigen::Index rows, Eigen::Index cols,
               Eigen::Index expected_cols, ForwardModel::Workspace& ws) {
  CheckSizes(model, s.size(), a.size());
  if (rows != model.num_outputs() || cols != expected_cols) {
    throw Error("forward model: expected a result of " + std::to_string(model.num_outputs()) + "x" +
                std::to_string(expected_cols) + ", got " + std::to_string(rows) + "x" +
                std::to_string(cols));
  }
  ws.z.head(model.num_state()) = s;
  ws.z.tail(model.num_action()) = a;
}

}  // namespace

void ForwardModel::Predict(const Eigen::Ref<const Eigen::VectorXd>& s,
                           const Eigen::Ref<const Eigen::VectorXd>& a,
                           Eigen::Ref<Eigen::VectorXd> y, Workspace& ws) const {
  LoadInput(*this, s, a, y.size(), 1, 1, ws);
  basis_.Evaluate(ws.z, ws.psi);
  y.noalias() = W_ * ws.psi;
  y += b_;
  for (int i = 0; i < num_outputs(); ++i) {
    if (delta_state_index_[i] >= 0) y[i] += s[delta_state_index_[i]];
  }
}

void ForwardModel::JacobianAction(const Eigen::Ref<const Eigen::VectorXd>& s,
                                  const Eigen::Ref<const Eigen::VectorXd>& a,
                                  Eigen::Ref<Eigen::MatrixXd> J, Workspace& ws) const {
  LoadInput(*this, s, a, J.rows(), J.cols(), num_action(), ws);
  basis_.Jacobian(ws.z, ws.dpsi_dz);
  // One matrix-vector product per action: no temporaries.
  for (int j = 0; j < num_action(); ++j) J.col(j).noalias() = W_ * ws.dpsi_dz.col(num_state() + j);
}

void ForwardModel::JacobianState(const Eigen::Ref<const Eigen::VectorXd>& s,
                                 const Eigen::Ref<const Eigen::VectorXd>& a,
                                 Eigen::Ref<Eigen::MatrixXd> J, Workspace& ws) const {
  LoadInput(*this, s, a, J.rows(), J.cols(), num_state(), ws);
  basis_.Jacobian(ws.z, ws.dpsi_dz);
  for (int j = 0; j < num_state(); ++j) J.col(j).noalias() = W_ * ws.dpsi_dz.col(j);
  for (int i = 0; i < num_outputs(); ++i) {
    if (delta_state_index_[i] >= 0) J(i, delta_state_index_[i]) += 1.0;
  }
}

bool ForwardModel::InTrainingDomain(const Eigen::Ref<const Eigen::VectorXd>& s,
                                    const Eigen::Ref<const Eigen::VectorXd>& a,
                                    double margin) const {
  CheckSizes(*this, s.size(), a.size());
  const int n_s = num_state();
  for (int j = 0; j < basis_.num_inputs(); ++j) {
    const double v = j < n_s ? s[j] : a[j - n_s];
    const double lo = data_.input_min[j], hi = data_.input_max[j];
    const double pad = margin > 0.0 ? margin * (hi - lo) : 0.0;
    if (!(v >= lo - pad && v <= hi + pad)) return false;
  }
  return true;
}

int ForwardModel::StateIndex(std::string_view name) const { return IndexOf(data_.state, name); }
int ForwardModel::ActionIndex(std::string_view name) const { return IndexOf(data_.action, name); }
int ForwardModel::OutputIndex(std::string_view name) const {
  for (int i = 0; i < num_outputs(); ++i) {
    if (data_.outputs[i].target == name) return i;
  }
  return -1;
}

}  // namespace cml
