#include "cml/controller.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "cml/error.h"
#include "cml/names.h"

namespace cml {
namespace {

int IndexOf(const std::vector<std::string>& names, std::string_view name) {
  for (size_t i = 0; i < names.size(); ++i) {
    if (names[i] == name) return static_cast<int>(i);
  }
  return -1;
}

// Checks that an optional per-action vector is empty or has one entry per action (its
// values are checked by ControllerOptions::Validate).
void CheckActionVector(const Eigen::VectorXd& v, int num_action, const char* field) {
  if (v.size() != 0 && v.size() != num_action) {
    throw Error(std::string("controller options.") + field + ": expected " +
                std::to_string(num_action) + " values (one per model action) or none, got " +
                std::to_string(v.size()));
  }
}

}  // namespace

constexpr Named<ControlStatus> kControlStatusNames[] = {
    {ControlStatus::kOk, "ok"},
    {ControlStatus::kSaturated, "saturated"},
    {ControlStatus::kNearSingular, "near_singular"},
    {ControlStatus::kNoProgress, "no_progress"},
    {ControlStatus::kOutsideDomain, "outside_domain"},
    {ControlStatus::kFrozenInput, "frozen_input"},
    {ControlStatus::kNonFiniteInput, "non_finite_input"},
};
constexpr Named<ActionScheme> kActionSchemeNames[] = {
    {ActionScheme::kAuto, "auto"},
    {ActionScheme::kProportional, "proportional"},
    {ActionScheme::kIncremental, "incremental"},
};
constexpr Named<ObjectivePoint> kObjectivePointNames[] = {
    {ObjectivePoint::kPredicted, "predicted"},
    {ObjectivePoint::kCurrent, "current"},
};
constexpr Named<JacobianRows> kJacobianRowsNames[] = {
    {JacobianRows::kObjective, "objective"},
    {JacobianRows::kAll, "all"},
};
constexpr Named<LimitScheme> kLimitSchemeNames[] = {
    {LimitScheme::kAuto, "auto"},
    {LimitScheme::kClip, "clip"},
    {LimitScheme::kNullSpace, "null_space"},
};

const char* ToString(ControlStatus status) { return NameIn(kControlStatusNames, status); }
std::vector<std::string> ControlStatusNames() { return NamesIn(kControlStatusNames); }

const char* ToString(ActionScheme scheme) { return NameIn(kActionSchemeNames, scheme); }
ActionScheme ParseActionScheme(std::string_view name) {
  return ParseIn(kActionSchemeNames, name, "action scheme");
}
std::vector<std::string> ActionSchemeNames() { return NamesIn(kActionSchemeNames); }

const char* ToString(ObjectivePoint point) { return NameIn(kObjectivePointNames, point); }
ObjectivePoint ParseObjectivePoint(std::string_view name) {
  return ParseIn(kObjectivePointNames, name, "objective point");
}
std::vector<std::string> ObjectivePointNames() { return NamesIn(kObjectivePointNames); }

const char* ToString(JacobianRows rows) { return NameIn(kJacobianRowsNames, rows); }
JacobianRows ParseJacobianRows(std::string_view name) {
  return ParseIn(kJacobianRowsNames, name, "jacobian rows");
}
std::vector<std::string> JacobianRowsNames() { return NamesIn(kJacobianRowsNames); }

const char* ToString(LimitScheme scheme) { return NameIn(kLimitSchemeNames, scheme); }
LimitScheme ParseLimitScheme(std::string_view name) {
  return ParseIn(kLimitSchemeNames, name, "limit scheme");
}
std::vector<std::string> LimitSchemeNames() { return NamesIn(kLimitSchemeNames); }

void ControllerOptions::Validate() const {
  // Scalars: finite and in range
  if (!(gain > 0.0 && gain <= 1.0)) {
    throw Error("controller options.gain: expected eta in (0, 1], got " + std::to_string(gain));
  }
  if (!std::isfinite(damping) || damping <= 0.0) {
    throw Error(
        "controller options.damping: expected a finite value > 0 (lambda_0 / sigma_max), got " +
        std::to_string(damping));
  }
  if (!std::isfinite(singular_ratio) || singular_ratio <= 0.0 || singular_ratio >= 1.0) {
    throw Error("controller options.singular_ratio: expected a value in (0, 1), got " +
                std::to_string(singular_ratio));
  }
  if (!std::isfinite(conflict_ratio) || conflict_ratio <= 0.0 || conflict_ratio >= 1.0) {
    throw Error("controller options.conflict_ratio: expected a value in (0, 1), got " +
                std::to_string(conflict_ratio));
  }
  if (horizon < 0) {
    throw Error("controller options.horizon: expected >= 1 steps, or 0 (automatic), got " +
                std::to_string(horizon));
  }
  if (frozen_steps < 0) {
    throw Error("controller options.frozen_steps: expected >= 0 steps (0: off), got " +
                std::to_string(frozen_steps));
  }
  if (!std::isfinite(domain_margin) || domain_margin < 0.0) {
    throw Error("controller options.domain_margin: expected a finite value >= 0, got " +
                std::to_string(domain_margin));
  }
  // Limit vectors: consistent with each other
  if (action_min.size() != 0 && action_max.size() != 0) {
    if (action_min.size() != action_max.size()) {
      throw Error("controller options.action_min/action_max: expected equal sizes, got " +
                  std::to_string(action_min.size()) + " and " + std::to_string(action_max.size()));
    }
    for (Eigen::Index j = 0; j < action_min.size(); ++j) {
      if (!(action_min[j] <= action_max[j])) {
        throw Error("controller options.action_min[" + std::to_string(j) +
                    "]: expected <= action_max[" + std::to_string(j) + "]");
      }
    }
  }
  if (action_min.hasNaN() || action_max.hasNaN()) {
    throw Error("controller options.action_min/action_max: expected numbers, got NaN");
  }
  if (max_rate.size() != 0 && (max_rate.hasNaN() || (max_rate.array() < 0.0).any())) {
    throw Error("controller options.max_rate: expected values >= 0 (per step)");
  }
  if (!safe_action.allFinite()) {
    throw Error("controller options.safe_action: expected finite values");
  }
  for (Eigen::Index j = 0; j < safe_action.size(); ++j) {
    const bool below = action_min.size() == safe_action.size() && safe_action[j] < action_min[j];
    const bool above = action_max.size() == safe_action.size() && safe_action[j] > action_max[j];
    if (below || above) {
      throw Error("controller options.safe_action[" + std::to_string(j) +
                  "]: expected a value within [action_min, action_max]");
    }
  }
}

VariableMap::VariableMap(const std::vector<std::string>& from, const std::vector<std::string>& to,
                         std::string_view what)
    : from_size_(static_cast<int>(from.size())) {
  // Resolve every wanted name, collecting the missing ones for one message
  std::vector<std::string> missing;
  for (const std::string& name : to) {
    const int j = IndexOf(from, name);
    if (j < 0) missing.push_back(name);
    index_.push_back(j);
  }
  if (!missing.empty()) {
    throw Error(std::string(what) + ": the model's variable(s) " + JoinNames(missing) +
                " are not in the given names; known: " + JoinNames(from));
  }
}

void VariableMap::Gather(const Eigen::Ref<const Eigen::VectorXd>& from_values,
                         Eigen::Ref<Eigen::VectorXd> to_values) const {
  if (from_values.size() != from_size_ || to_values.size() != size()) {
    throw Error("variable map: expected vectors of " + std::to_string(from_size_) + " and " +
                std::to_string(size()) + " values");
  }
  for (int i = 0; i < size(); ++i) to_values[i] = from_values[index_[i]];
}

void VariableMap::Scatter(const Eigen::Ref<const Eigen::VectorXd>& to_values,
                          Eigen::Ref<Eigen::VectorXd> from_values) const {
  if (from_values.size() != from_size_ || to_values.size() != size()) {
    throw Error("variable map: expected vectors of " + std::to_string(from_size_) + " and " +
                std::to_string(size()) + " values");
  }
  for (int i = 0; i < size(); ++i) from_values[index_[i]] = to_values[i];
}

Controller::Controller(const ForwardModel& model, const ObjectiveSpec& objective,
                       ControllerOptions options)
    : Controller(model, Objective(objective, model.output_names()), std::move(options)) {}

Controller::Controller(const ForwardModel& model, Objective objective, ControllerOptions options)
    : model_(&model), objective_(std::move(objective)), options_(std::move(options)) {
  const int n_s = model.num_state();
  const int n_a = model.num_action();
  const int n_y = model.num_outputs();
  if (n_a == 0) throw Error("controller: the model has no action inputs to control with");
  if (objective_.variables() != model.output_names()) {
    throw Error("controller: the objective must be resolved against the model's outputs (" +
                JoinNames(model.output_names()) + ")");
  }

  // Per-action vectors: sizes against the model, defaults filled in
  CheckActionVector(options_.action_min, n_a, "action_min");
  CheckActionVector(options_.action_max, n_a, "action_max");
  CheckActionVector(options_.max_rate, n_a, "max_rate");
  CheckActionVector(options_.safe_action, n_a, "safe_action");
  if (options_.safe_action.size() == 0) options_.safe_action = Eigen::VectorXd::Zero(n_a);
  options_.Validate();

  // State inputs the frozen-sensor check watches
  for (const std::string& name : options_.frozen_watch) {
    const int j = model.StateIndex(name);
    if (j < 0) {
      throw Error("controller options.frozen_watch: unknown state " + Quoted(name) +
                  "; the model's states: " + JoinNames(model.state_names()));
    }
    frozen_index_.push_back(j);
  }
  if (options_.frozen_watch.empty()) {
    for (int j = 0; j < n_s; ++j) frozen_index_.push_back(j);
  }

  // Usable effectors by name, in the model's action order
  if (options_.effectors.empty()) {
    for (int j = 0; j < n_a; ++j) active_.push_back(j);
  } else {
    std::vector<bool> used(n_a, false);
    for (const std::string& name : options_.effectors) {
      const int j = model.ActionIndex(name);
      if (j < 0) {
        throw Error("controller options.effectors: unknown action " + Quoted(name) +
                    "; the model's actions: " + JoinNames(model.action_names()));
      }
      if (used[j])
        throw Error("controller options.effectors: " + Quoted(name) + " is listed twice");
      used[j] = true;
    }
    for (int j = 0; j < n_a; ++j) {
      if (used[j]) active_.push_back(j);
    }
  }

  // Outputs that are states (for the measured-state objective), states that are outputs
  // (for the rollout)
  for (const std::string& name : model.output_names())
    output_state_.push_back(model.StateIndex(name));
  for (const std::string& name : model.state_names())
    state_output_.push_back(model.OutputIndex(name));
  if (options_.evaluate_at == ObjectivePoint::kCurrent) {
    for (int i = 0; i < objective_.num_terms(); ++i) {
      if (output_state_[objective_.term_index(i)] < 0) {
        throw Error("controller: objective variable '" + objective_.spec().terms[i].variable +
                    "' is not a state input, so it cannot be evaluated at the current state; "
                    "use evaluate_at = predicted");
      }
    }
  }
  std::vector<std::string> unpredicted;
  for (int j = 0; j < n_s; ++j) {
    if (state_output_[j] < 0) unpredicted.push_back(model.state_names()[j]);
  }
  if (options_.horizon > 1 && !unpredicted.empty()) {
    throw Error("controller options.horizon: a rollout of " + std::to_string(options_.horizon) +
                " steps needs every state predicted, but no output predicts " +
                JoinNames(unpredicted) + "; use horizon = 1");
  }

  // Per action, from its kind under kAuto: where the step starts, whether the rollout holds it
  const std::vector<ActionKind>& kinds =
      options_.action_kinds.empty() ? model.action_kinds() : options_.action_kinds;
  if (static_cast<int>(kinds.size()) != n_a) {
    throw Error("controller options.action_kinds: expected " + std::to_string(n_a) +
                " kinds (one per model action) or none, got " + std::to_string(kinds.size()));
  }
  for (int j = 0; j < n_a; ++j) {
    const bool torque = kinds[j] == ActionKind::kTorque;
    incremental_.push_back(options_.scheme == ActionScheme::kAuto
                               ? torque
                               : options_.scheme == ActionScheme::kIncremental);
    held_.push_back(options_.scheme != ActionScheme::kAuto || torque);
  }

  // A stack needs the objective's rows: every output's in one least-squares problem would
  // leave the levels below no null space
  const int levels = objective_.num_levels();
  if (levels > 1 && options_.jacobian_rows == JacobianRows::kAll) {
    throw Error(
        "controller options.jacobian_rows: 'all' puts every output's row into one "
        "least-squares problem, which leaves no null space for the lower levels of a "
        "stack of " +
        std::to_string(levels) + " levels; use 'objective'");
  }

  // Rows of J in J^#: the objective's (every level's), scaled by the square root of their
  // Hessian, or all
  const Eigen::VectorXd hessian = objective_.HessianDiagonal();
  for (int i = 0; i < n_y; ++i) {
    if (options_.jacobian_rows == JacobianRows::kAll || hessian[i] > 0.0) rows_.push_back(i);
  }
  const int n_r = static_cast<int>(rows_.size());
  row_scale_ = Eigen::VectorXd::Ones(n_r);
  if (options_.jacobian_rows == JacobianRows::kObjective) {
    for (int r = 0; r < n_r; ++r) row_scale_[r] = std::sqrt(hessian[rows_[r]]);
  }

  // Every buffer Step uses, at its final size
  const int m = static_cast<int>(active_.size());
  ws_ = model.MakeWorkspace();
  y_ = Eigen::VectorXd::Zero(n_y);
  grad_ = Eigen::VectorXd::Zero(n_y);
  s_roll_ = Eigen::VectorXd::Zero(n_s);
  base_ = Eigen::VectorXd::Zero(n_a);
  J_full_ = Eigen::MatrixXd::Zero(n_y, n_a);
  J_step_ = Eigen::MatrixXd::Zero(n_y, n_a);
  Js_ = Eigen::MatrixXd::Zero(n_y, n_s);
  ds_da_ = Eigen::MatrixXd::Zero(n_s, n_a);
  J_ = Eigen::MatrixXd::Zero(n_r, m);
  grad_rows_ = Eigen::VectorXd::Zero(n_r);
  dir_ = Eigen::VectorXd::Zero(m);
  const DampingOptions damping{options_.damping, options_.singular_ratio};
  solve_ = DampedLeastSquares(n_r, m, damping);
  x_one_ = Eigen::VectorXd::Zero(n_r);
  applied_ = Eigen::VectorXd::Zero(m);

  // The stack: per level its variables' rows (all outputs under kAll, one level), scaled by
  // the square root of the level's Hessian, stacked in priority order
  stack_ = levels > 1 || options_.limits == LimitScheme::kNullSpace;
  clip_stack_ = options_.limits == LimitScheme::kClip;
  int stacked_rows = 0;
  if (stack_) {
    std::vector<int> sizes;
    std::vector<double> scales;
    for (int k = 0; k < levels; ++k) {
      const Eigen::VectorXd level_hessian = objective_.LevelHessianDiagonal(k);
      const int before = static_cast<int>(level_rows_.size());
      for (int i = 0; i < n_y; ++i) {
        if (options_.jacobian_rows == JacobianRows::kAll || level_hessian[i] > 0.0) {
          level_rows_.push_back(i);
          level_of_row_.push_back(k);
          scales.push_back(
              options_.jacobian_rows == JacobianRows::kAll ? 1.0 : std::sqrt(level_hessian[i]));
        }
      }
      sizes.push_back(static_cast<int>(level_rows_.size()) - before);
    }
    stacked_rows = static_cast<int>(level_rows_.size());
    level_scale_ = Eigen::Map<const Eigen::VectorXd>(scales.data(), stacked_rows);
    task_stack_ =
        TaskStack(sizes, m, TaskStackOptions{damping, !clip_stack_, options_.conflict_ratio});
    J_stack_ = Eigen::MatrixXd::Zero(stacked_rows, m);
    x_stack_ = Eigen::VectorXd::Zero(stacked_rows);
    grad_level_ = Eigen::VectorXd::Zero(n_y);
    step_lo_ = Eigen::VectorXd::Zero(m);
    step_hi_ = Eigen::VectorXd::Zero(m);
    delta_ = Eigen::VectorXd::Zero(m);
  }
  work_ = Eigen::VectorXd::Zero(std::max(n_r, stacked_rows));
  out_.levels.assign(levels, LevelOutput{});
  last_s_ = Eigen::VectorXd::Zero(model.num_state());
  prev_s_ = Eigen::VectorXd::Zero(n_s);
  disturbance_ = Eigen::VectorXd::Zero(n_y);
  repeats_ = Eigen::VectorXi::Zero(model.num_state());
  out_.action = options_.safe_action;
  out_.step = Eigen::VectorXd::Zero(n_a);
  action_min_ = Eigen::VectorXd::Zero(n_a);
  action_max_ = Eigen::VectorXd::Zero(n_a);

  // Action limits and the noise level, from the model
  AdoptModelRanges();

  // Automatic horizon and progress window
  horizon_ = options_.horizon > 0 ? options_.horizon : unpredicted.empty() ? AutomaticHorizon() : 1;
  constexpr int kMinProgressWindow = 10;
  progress_window_ = options_.progress_window != 0 ? options_.progress_window
                                                   : std::max(2 * horizon_, kMinProgressWindow);
}

void Controller::AdoptModelRanges() {
  const ForwardModel& model = *model_;
  const int n_s = model.num_state();
  // Action limits: the options', else the training range
  constexpr double kInf = std::numeric_limits<double>::infinity();
  const bool from_training = options_.limit_to_training_range;
  for (int j = 0; j < model.num_action(); ++j) {
    action_min_[j] = options_.action_min.size() != 0 ? options_.action_min[j]
                     : from_training                 ? model.input_min()[n_s + j]
                                                     : -kInf;
    action_max_[j] = options_.action_max.size() != 0 ? options_.action_max[j]
                     : from_training                 ? model.input_max()[n_s + j]
                                                     : kInf;
  }
  // phi of one residual standard deviation on every variable the first level names (the
  // progress check's): the model cannot tell a smaller error from none
  noise_phi_ = 0.0;
  for (const int i : objective_.level_terms(0)) {
    const int v = objective_.term_index(i);
    noise_phi_ += 0.5 * objective_.spec().terms[i].weight * model.noise_covariance()(v, v);
  }
}

void Controller::Reset() {
  // The progress window, the disturbance estimate, the frozen-sensor counts, the last output
  idle_steps_ = 0;
  idle_start_phi_ = 0.0;
  prev_s_.setZero();
  disturbance_.setZero();
  has_prev_s_ = false;
  last_s_.setZero();
  repeats_.setZero();
  has_last_s_ = false;
  out_.action = options_.safe_action;
  out_.step.setZero();
  out_.status = ControlStatus::kOk;
  out_.saturated = false;
  out_.near_singular = false;
  out_.objective = 0.0;
  out_.sigma_min = out_.sigma_max = out_.lambda = 0.0;
  for (LevelOutput& level : out_.levels) level = LevelOutput{};
}

void Controller::SetModel(const ForwardModel& model) { SetModel(model, model.MakeWorkspace()); }

void Controller::SetModel(const ForwardModel& model, std::unique_ptr<ModelWorkspace> workspace) {
  // The same variables in the same order, and the same kinds: every index resolved at
  // setup stays valid
  const ForwardModel& now = *model_;
  const auto check = [](const std::vector<std::string>& expected,
                        const std::vector<std::string>& got, const char* what) {
    if (got != expected) {
      throw Error(std::string("controller SetModel: expected a model with the ") + what + " " +
                  JoinNames(expected) + " (the current model's, in its order), got " +
                  JoinNames(got));
    }
  };
  check(now.state_names(), model.state_names(), "states");
  check(now.action_names(), model.action_names(), "actions");
  check(now.output_names(), model.output_names(), "outputs");
  if (model.action_kinds() != now.action_kinds()) {
    check(ToStrings(now.action_kinds()), ToStrings(model.action_kinds()), "action kinds");
  }
  if (!workspace) throw Error("controller SetModel: expected a workspace, got none");
  // A workspace of another model is refused by the model's own check
  model.Trusts(s_roll_, base_, 0.0, *workspace);
  model_ = &model;
  ws_ = std::move(workspace);
  AdoptModelRanges();
}

int Controller::AutomaticHorizon() {
  // The 2 % settling time of control textbooks
  constexpr double kSettleTolerance = 0.02;
  const ForwardModel& model = *model_;
  const int n_s = model.num_state();
  const int n_a = model.num_action();
  const int n_r = static_cast<int>(rows_.size());
  // Linearize at the middle of the training domain (0 where unbounded), from the base action
  Eigen::VectorXd mid = 0.5 * (model.input_min() + model.input_max());
  for (Eigen::Index i = 0; i < mid.size(); ++i) {
    if (!std::isfinite(mid[i])) mid[i] = 0.0;
  }
  for (int j = 0; j < n_a; ++j) {
    if (!incremental_[j]) mid[n_s + j] = 0.0;
  }
  model.JacobianState(mid.head(n_s), mid.tail(n_a), Js_, *ws_);
  model.JacobianAction(mid.head(n_s), mid.tail(n_a), J_step_, *ws_);
  Eigen::MatrixXd A(n_s, n_s), B(n_s, n_a), A_rows(n_r, n_s), B_rows(n_r, n_a);
  for (int j = 0; j < n_s; ++j) {
    A.row(j) = Js_.row(state_output_[j]);
    B.row(j) = J_step_.row(state_output_[j]);
  }
  // The rows J^# uses, scaled as in J (the objective's variables, or every output)
  for (int r = 0; r < n_r; ++r) {
    A_rows.row(r) = row_scale_[r] * Js_.row(rows_[r]);
    B_rows.row(r) = row_scale_[r] * J_step_.row(rows_[r]);
  }
  // State responses R_k to each action, held or for one step (R_0 = 0, R_1 = B,
  // R_{k+1} = A R_k + B H), and the responses of J's rows, Y_k = A_rows R_{k-1} + B_rows H_k
  // (every action acts in the first step, H_1 = I)
  Eigen::MatrixXd R = Eigen::MatrixXd::Zero(n_s, n_a), Y(n_r, n_a), next(n_s, n_a);
  const auto step = [&](int k) {
    Y.noalias() = A_rows * R;
    next.noalias() = A * R;
    for (int j = 0; j < n_a; ++j) {
      if (k == 1 || held_[j]) {
        Y.col(j) += B_rows.col(j);
        next.col(j) += B.col(j);
      }
    }
    R.swap(next);
  };
  // First pass to twice the cap: the end values (the limits) and the largest responses
  constexpr int kSteps = 2 * kMaxAutoHorizon;
  Eigen::VectorXd peak = Eigen::VectorXd::Zero(n_a);
  for (int k = 1; k <= kSteps; ++k) {
    step(k);
    peak = peak.cwiseMax(Y.colwise().norm().transpose());
  }
  const Eigen::MatrixXd limit = Y;
  if (!R.allFinite() || !limit.allFinite()) return 1;
  // An action whose whole effect on those rows, over its training range, stays within the
  // band of the strongest action's sets no pace (a coefficient the fit kept by chance)
  Eigen::VectorXd reach(n_a);
  for (int j = 0; j < n_a; ++j) {
    const double range = model.input_max()[n_s + j] - model.input_min()[n_s + j];
    reach[j] = peak[j] * (std::isfinite(range) && range > 0.0 ? range : 1.0);
  }
  const double strongest = reach.maxCoeff();
  // Second pass: per action the last step outside 2 % of its largest response around its
  // limit (the band is relative to the peak, so that an effect that dies out settles too);
  // the horizon is the step after the last such step of any action
  int last = 0;
  R.setZero();
  for (int k = 1; k <= kSteps; ++k) {
    step(k);
    for (int j = 0; j < n_a; ++j) {
      if (reach[j] <= kSettleTolerance * strongest) continue;
      if ((Y.col(j) - limit.col(j)).norm() > kSettleTolerance * peak[j]) last = k;
    }
  }
  // A response that has not settled by the cap (an unstable model, an integrator held) has
  // no settling time to look ahead to: one step
  int horizon = last + 1;
  if (horizon > kMaxAutoHorizon) return 1;

  // The model's own rollout from that point under the held base action: the look-ahead
  // ends at the first state outside the domain the model trusts, so that the model is
  // evaluated only at inputs like those it was fitted on
  Eigen::VectorXd s = mid.head(n_s), y(model.num_outputs());
  const Eigen::VectorXd a = mid.tail(n_a);
  for (int k = 1; k < horizon; ++k) {
    model.Predict(s, a, y, *ws_);
    for (int i = 0; i < n_s; ++i) s[i] = y[state_output_[i]];
    if (!s.allFinite() || !model.Trusts(s, a, options_.domain_margin, *ws_)) {
      horizon = k;
      break;
    }
  }
  return horizon;
}

const ControlOutput& Controller::SafeStep(ControlStatus status) {
  idle_steps_ = 0;
  has_prev_s_ = false;
  disturbance_.setZero();
  out_.action = options_.safe_action;
  out_.step.setZero();
  out_.status = status;
  for (LevelOutput& level : out_.levels) level.status = LevelStatus::kSkipped;
  return out_;
}

void Controller::PredictWithJacobian(const Eigen::Ref<const Eigen::VectorXd>& s,
                                     const Eigen::Ref<const Eigen::VectorXd>& a) {
  const ForwardModel& model = *model_;
  // One step: y = f(s, a) + disturbance, J = d f / d a
  model.Predict(s, a, y_, *ws_);
  y_ += disturbance_;
  model.JacobianAction(s, a, J_full_, *ws_);
  // Further steps with a held: s_{k+1} = f(s_k, a), d s_{k+1}/da = f_s ds_k/da + f_a
  for (int k = 1; k < horizon_; ++k) {
    for (int j = 0; j < model.num_state(); ++j) {
      s_roll_[j] = y_[state_output_[j]];
      ds_da_.row(j) = J_full_.row(state_output_[j]);
    }
    model.Predict(s_roll_, a, y_, *ws_);
    y_ += disturbance_;
    model.JacobianAction(s_roll_, a, J_step_, *ws_);
    model.JacobianState(s_roll_, a, Js_, *ws_);
    // An action not held acted in the first step only
    for (int j = 0; j < model.num_action(); ++j) {
      if (!held_[j]) J_step_.col(j).setZero();
    }
    J_full_.noalias() = Js_.lazyProduct(ds_da_);
    J_full_ += J_step_;
  }
}

const ControlOutput& Controller::Step(const Eigen::Ref<const Eigen::VectorXd>& s,
                                      const Eigen::Ref<const Eigen::VectorXd>& a) {
  const ForwardModel& model = *model_;
  if (s.size() != model.num_state() || a.size() != model.num_action()) {
    throw Error("controller step: expected " + std::to_string(model.num_state()) +
                " state values and " + std::to_string(model.num_action()) + " action values, got " +
                std::to_string(s.size()) + " and " + std::to_string(a.size()));
  }
  out_.saturated = false;
  out_.near_singular = false;
  out_.objective = std::numeric_limits<double>::quiet_NaN();
  out_.sigma_min = out_.sigma_max = out_.lambda = 0.0;
  for (LevelOutput& level : out_.levels) {
    level.objective = std::numeric_limits<double>::quiet_NaN();
    level.status = LevelStatus::kSkipped;
    level.scale = 1.0;
    level.residual = 0.0;
    level.sigma_min = level.sigma_max = level.lambda = 0.0;
  }

  // Untrustworthy input: the safe action
  if (!s.allFinite() || !a.allFinite()) return SafeStep(ControlStatus::kNonFiniteInput);

  // A state value that repeats exactly, step after step, comes from a stuck sensor
  if (options_.frozen_steps > 0) {
    bool frozen = false;
    for (const int j : frozen_index_) {
      repeats_[j] = has_last_s_ && s[j] == last_s_[j] ? repeats_[j] + 1 : 0;
      frozen |= repeats_[j] >= options_.frozen_steps;
    }
    last_s_ = s;
    has_last_s_ = true;
    if (frozen) return SafeStep(ControlStatus::kFrozenInput);
  }

  // The model's error in the last step, from the action applied in it, averaged over the
  // horizon (a disturbance constant over the time the prediction looks ahead)
  if (options_.estimate_disturbance) {
    if (has_prev_s_) {
      model.Predict(prev_s_, a, y_, *ws_);
      for (int i = 0; i < model.num_outputs(); ++i) {
        if (output_state_[i] < 0) continue;
        disturbance_[i] += (s[output_state_[i]] - y_[i] - disturbance_[i]) / horizon_;
      }
      if (!disturbance_.allFinite()) disturbance_.setZero();
    }
    prev_s_ = s;
    has_prev_s_ = true;
  }

  // The base action the step starts from: 0 (proportional) or a_{t-1} (incremental) for
  // usable effectors, the safe value for held ones
  base_ = options_.safe_action;
  for (const int j : active_) base_[j] = incremental_[j] ? a[j] : 0.0;
  if (options_.check_domain && !model.Trusts(s, base_, options_.domain_margin, *ws_)) {
    return SafeStep(ControlStatus::kOutsideDomain);
  }

  // Objective gradient at the prediction from the base action (or at the measured state),
  // and J over the usable effectors
  PredictWithJacobian(s, base_);
  if (options_.evaluate_at == ObjectivePoint::kCurrent) {
    for (int i = 0; i < model.num_outputs(); ++i) {
      if (output_state_[i] >= 0) y_[i] = s[output_state_[i]];
    }
  }
  if (stack_) {
    if (!SolveStack(a)) return SafeStep(ControlStatus::kNonFiniteInput);
    return Finish(a, out_.levels[0].objective);
  }
  out_.objective = objective_.ValueAndGradient(y_, grad_);
  for (Eigen::Index r = 0; r < J_.rows(); ++r) {
    for (Eigen::Index k = 0; k < J_.cols(); ++k) {
      J_(r, k) = row_scale_[r] * J_full_(rows_[r], active_[k]);
    }
    grad_rows_[r] = grad_[rows_[r]] / row_scale_[r];
  }
  if (!std::isfinite(out_.objective) || !grad_rows_.allFinite() || !J_.allFinite()) {
    return SafeStep(ControlStatus::kNonFiniteInput);
  }
  SolveOneLevel();
  const ControlOutput& out = Finish(a, out_.objective);
  // The one level's part: what the applied action does of the change it asked
  LevelOutput& level = out_.levels[0];
  level.objective = out_.objective;
  level.scale = 1.0;
  level.sigma_min = out_.sigma_min;
  level.sigma_max = out_.sigma_max;
  level.lambda = out_.lambda;
  if (out.status == ControlStatus::kNonFiniteInput) return out;
  x_one_ = -options_.gain * grad_rows_;
  for (size_t k = 0; k < active_.size(); ++k) {
    applied_[static_cast<Eigen::Index>(k)] = out_.action[active_[k]] - base_[active_[k]];
  }
  level.status =
      AssessLevel(J_, x_one_, applied_, out_.near_singular, out_.saturated, level.residual, work_);
  return out;
}

void Controller::SolveOneLevel() {
  // Damped least squares: the extreme singular values of J from the eigenvalues of the
  // smaller Gram, lambda growing from 0 as sigma_min / sigma_max falls below the ratio
  solve_.Compute(J_);
  out_.sigma_max = solve_.sigma_max();
  out_.sigma_min = solve_.sigma_min();
  out_.near_singular = solve_.near_singular();
  out_.lambda = solve_.lambda();
  solve_.Solve(grad_rows_, dir_);

  // The step (held effectors stay at their safe values)
  out_.step.setZero();
  for (Eigen::Index k = 0; k < dir_.size(); ++k) out_.step[active_[k]] = -options_.gain * dir_[k];
}

bool Controller::SolveStack(const Eigen::Ref<const Eigen::VectorXd>& a) {
  // Each level's value and gradient (the first level's in grad_, for the progress check),
  // its rows of J scaled by the square roots of its Hessian, the change it asks
  out_.objective = 0.0;
  for (int k = 0; k < num_levels(); ++k) {
    Eigen::VectorXd& grad = k == 0 ? grad_ : grad_level_;
    out_.levels[k].objective = objective_.LevelValueAndGradient(k, y_, grad);
    out_.objective += out_.levels[k].objective;
    for (Eigen::Index r = 0; r < J_stack_.rows(); ++r) {
      if (level_of_row_[r] != k) continue;
      for (Eigen::Index c = 0; c < J_stack_.cols(); ++c) {
        J_stack_(r, c) = level_scale_[r] * J_full_(level_rows_[r], active_[c]);
      }
      x_stack_[r] = -options_.gain * grad[level_rows_[r]] / level_scale_[r];
    }
  }
  if (!std::isfinite(out_.objective) || !x_stack_.allFinite() || !J_stack_.allFinite()) {
    return false;
  }

  // The box on the step from the limits as Finish applies them: the rate limits around
  // a_{t-1}, then the action limits, which win where the two do not meet
  for (Eigen::Index c = 0; c < delta_.size(); ++c) {
    const int j = active_[c];
    double low = action_min_[j], high = action_max_[j];
    if (options_.max_rate.size() != 0) {
      low = std::min(std::max(a[j] - options_.max_rate[j], low), high);
      high = std::max(std::min(a[j] + options_.max_rate[j], high), low);
    }
    step_lo_[c] = low - base_[j];
    step_hi_[c] = high - base_[j];
  }

  // The levels in priority order, the limits saturated in the null space (or clipped after)
  task_stack_.Solve(J_stack_, x_stack_, step_lo_, step_hi_, delta_);
  out_.step.setZero();
  for (Eigen::Index c = 0; c < delta_.size(); ++c) out_.step[active_[c]] = delta_[c];
  out_.saturated = task_stack_.saturated();
  for (int k = 0; k < num_levels(); ++k) {
    const LevelResult& result = task_stack_.levels()[k];
    LevelOutput& level = out_.levels[k];
    level.status = result.status;
    level.scale = result.scale;
    level.residual = result.residual;
    level.sigma_min = result.sigma_min;
    level.sigma_max = result.sigma_max;
    level.lambda = result.lambda;
    out_.near_singular |= result.status == LevelStatus::kSingular;
  }
  out_.sigma_min = out_.levels[0].sigma_min;
  out_.sigma_max = out_.levels[0].sigma_max;
  out_.lambda = out_.levels[0].lambda;
  return true;
}

const ControlOutput& Controller::Finish(const Eigen::Ref<const Eigen::VectorXd>& a, double phi) {
  const ForwardModel& model = *model_;
  out_.action = base_ + out_.step;

  // Rate limits around the applied action, then the action limits (which win)
  bool clipped = false;
  for (int j = 0; j < model.num_action(); ++j) {
    double value = out_.action[j];
    if (options_.max_rate.size() != 0) {
      value = std::clamp(value, a[j] - options_.max_rate[j], a[j] + options_.max_rate[j]);
    }
    value = std::min(std::max(value, action_min_[j]), action_max_[j]);
    if (value != out_.action[j]) clipped = true;
    out_.action[j] = value;
  }
  out_.saturated |= clipped;
  if (!out_.action.allFinite()) return SafeStep(ControlStatus::kNonFiniteInput);
  // A stack clipped after its solve: what each level came to with the clipped action
  if (stack_ && clip_stack_ && clipped) {
    for (Eigen::Index c = 0; c < delta_.size(); ++c) {
      delta_[c] = out_.action[active_[c]] - base_[active_[c]];
    }
    task_stack_.Assess(delta_, true);
    for (int k = 0; k < num_levels(); ++k) {
      out_.levels[k].status = task_stack_.levels()[k].status;
      out_.levels[k].residual = task_stack_.levels()[k].residual;
    }
  }

  // No progress: the applied action predicted to lower phi by almost nothing, step after
  // step, and phi not lower than when that began
  constexpr double kIdleRatio = 1e-3;
  double decrease = 0.0;
  for (const int j : active_) decrease -= (out_.action[j] - base_[j]) * grad_.dot(J_full_.col(j));
  if (decrease < kIdleRatio * phi) {
    if (idle_steps_++ == 0) idle_start_phi_ = phi;
  } else {
    idle_steps_ = 0;
  }
  if (progress_window_ > 0 && idle_steps_ >= progress_window_ && phi > noise_phi_ &&
      phi >= idle_start_phi_) {
    out_.status = ControlStatus::kNoProgress;
    return out_;
  }

  out_.status = out_.near_singular ? ControlStatus::kNearSingular
                : out_.saturated   ? ControlStatus::kSaturated
                                   : ControlStatus::kOk;
  return out_;
}

}  // namespace cml
