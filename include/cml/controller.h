// Whole-body control through a learned forward model (docs/control.md has the formulas).
// Each step descends a convex objective phi through the model's action Jacobian with a
// damped pseudoinverse (Nakamura, "Advanced Robotics: Redundancy and Optimization", 1991;
// damping after Nakamura & Hanafusa 1986 and Maciejewski & Klein 1988):
//   a_base = 0 (kProportional) or a_{t-1} (kIncremental); held effectors at their safe value
//   J      = d f / d a  at (s_t, a_base)             (n_y x m, the m usable effectors)
//   g      = grad phi(y)  at y = f(s_t, a_base)      (or y = s_t; see ObjectivePoint)
//   J^#    = (J^T J + lambda^2 I)^-1 J^T  or  J^T (J J^T + lambda^2 I)^-1, the smaller system
//   delta  = -eta J^# g
//   a_t    = a_base + delta
// then rate limits and action limits. J is the Jacobian of every output (the paper's J^#);
// for an objective over every output with unit weights, delta is a damped Gauss-Newton step
// on phi(f(s_t, a)) from a_base (docs/control.md). kProportional makes a velocity
// reference proportional to the descent direction (arm position integrates the gradient:
// integral action); kIncremental reads the paper's formula as an update of the previous
// action. Lifecycle as OSQP's: the constructor is the setup (resolves names, allocates
// every buffer); Step allocates nothing.
#pragma once

#include <Eigen/Dense>
#include <string>
#include <string_view>
#include <vector>

#include "cml/forward_model.h"
#include "cml/objective.h"

namespace cml {

// What happened in one step, most severe first in this order of precedence.
enum class ControlStatus {
  kOk,              // a normal step
  kSaturated,       // an action or action-rate limit clipped the step
  kNearSingular,    // sigma_min(J) / sigma_max(J) < singular_ratio (damping active)
  kOutsideDomain,   // [s; a] outside the model's training domain: safe action
  kFrozenInput,     // a state value repeated exactly for frozen_steps steps (a stuck sensor): safe action
  kNonFiniteInput,  // s or a (or a model value computed from them) not finite: safe action
};
// "ok", "saturated", "near_singular", "outside_domain", "frozen_input", "non_finite_input".
const char* ToString(ControlStatus status);

// How the step becomes the commanded action.
enum class ActionScheme {
  kProportional,  // a_t = delta (from a_base = 0): action proportional to the descent direction
  kIncremental,   // a_t = a_{t-1} + delta (from a_base = a_{t-1})
};
const char* ToString(ActionScheme scheme);  // "proportional", "incremental"
ActionScheme ParseActionScheme(std::string_view name);  // throws cml::Error

// Where phi and its gradient are evaluated.
enum class ObjectivePoint {
  kPredicted,  // at the model's prediction y = f^h(s_t, a_base) (horizon h, default 1)
  kCurrent,    // at the measured state s_t (the paper's grad phi(s_t)); objective
               // variables must then be state inputs of the model
};
const char* ToString(ObjectivePoint point);  // "predicted", "current"
ObjectivePoint ParseObjectivePoint(std::string_view name);  // throws cml::Error

struct ControllerOptions {
  ActionScheme scheme = ActionScheme::kProportional;
  ObjectivePoint evaluate_at = ObjectivePoint::kPredicted;
  // eta (dimensionless for unit weights): with eta = 1 and a well-conditioned J the
  // first-order prediction of the objective variables moves the whole error to the target
  // in one step (Gauss-Newton); 0 < eta <= 1 moves that fraction of it.
  double gain = 0.5;
  // Damping lambda_0 relative to sigma_max(J): lambda^2 = (damping sigma_max)^2
  // (1 - (r / singular_ratio)^2) when r = sigma_min / sigma_max < singular_ratio, else 0.
  // The step is thereby independent of the units of J and bounded near singularities:
  // |J^#| <= 1 / (2 lambda) where the damping is active.
  double damping = 0.1;
  double singular_ratio = 1e-2;  // status kNearSingular (and damping) below this ratio
  // Prediction horizon h >= 1: J = d y_h / d a with a held for h steps, y_h = f applied h
  // times. h > 1 needs every state input predicted by an output (target mode either).
  int horizon = 1;
  // Safe action when [s; a_base] leaves the training domain widened by domain_margin times
  // each input's training range on each side.
  bool check_domain = true;
  double domain_margin = 0.0;
  // Safe action (status kFrozenInput) once a watched state value has read bit-for-bit the
  // same in frozen_steps + 1 consecutive steps: a stuck sensor. Watch only variables that
  // never rest exactly (a balancing robot's pitch rate and wheel velocities; a joint held
  // at rest by a servo can repeat exactly). 0 turns the check off.
  int frozen_steps = 0;
  std::vector<std::string> frozen_watch;  // state inputs watched; empty means all
  // Names of the actions the controller may move; empty means all. The others are held
  // at their safe values and their Jacobian columns are left out of J^#.
  std::vector<std::string> effectors;
  // Per action in the model's action order; empty means none / zero.
  Eigen::VectorXd action_min;   // (n_a) lower limits
  Eigen::VectorXd action_max;   // (n_a) upper limits
  Eigen::VectorXd max_rate;     // (n_a) max |a_t - a_{t-1}| per step, >= 0
  Eigen::VectorXd safe_action;  // (n_a) default zeros: velocity references 0 hold the arms

  // Throws cml::Error naming the field when an option is out of range or the limit
  // vectors disagree in size. Sizes against the model are checked by Controller.
  void Validate() const;
};

// One step's result, owned by the Controller (valid until the next Step).
struct ControlOutput {
  Eigen::VectorXd action;  // (n_a) the next action a_t, within the limits
  Eigen::VectorXd step;    // (n_a) delta = -eta J^# g before limits; 0 for held effectors
  ControlStatus status = ControlStatus::kOk;
  bool saturated = false;      // a limit clipped the action (whatever the status)
  bool near_singular = false;  // sigma ratio below singular_ratio (whatever the status)
  double objective = 0.0;      // phi at the evaluation point (NaN when not evaluated)
  double sigma_min = 0.0;      // extreme singular values of J over the usable effectors
  double sigma_max = 0.0;
  double lambda = 0.0;         // damping used
};

// Picks the model's variables out of a robot's named vector (Gather), or writes them back
// into it (Scatter), by indices resolved once. Allocation-free after construction.
class VariableMap {
 public:
  // Every name in to must be in from; throws cml::Error listing the missing ones and the
  // known names. what names the vectors in messages ("state", "action").
  VariableMap(const std::vector<std::string>& from, const std::vector<std::string>& to,
              std::string_view what);
  int size() const { return static_cast<int>(index_.size()); }
  // to_values[i] = from_values[index(i)].
  void Gather(const Eigen::Ref<const Eigen::VectorXd>& from_values,
              Eigen::Ref<Eigen::VectorXd> to_values) const;
  // from_values[index(i)] = to_values[i]; other entries untouched.
  void Scatter(const Eigen::Ref<const Eigen::VectorXd>& to_values,
               Eigen::Ref<Eigen::VectorXd> from_values) const;
  int index(int i) const { return index_[i]; }

 private:
  int from_size_;
  std::vector<int> index_;
};

class Controller {
 public:
  // The objective is resolved against the model's outputs (model.output_names()). The
  // model must outlive the controller. Throws cml::Error for invalid options, sizes that
  // do not match the model, unknown effector names, or objective variables the chosen
  // evaluation point cannot see.
  Controller(const ForwardModel& model, const ObjectiveSpec& objective, ControllerOptions options);
  Controller(const ForwardModel& model, Objective objective, ControllerOptions options);

  // One control step from the state s_t (n_s, the model's state order) and the action
  // a_{t-1} (n_a) currently applied. Never throws for non-finite or out-of-domain values
  // (those give the safe action and a status); throws cml::Error on wrong sizes.
  // Allocates nothing.
  const ControlOutput& Step(const Eigen::Ref<const Eigen::VectorXd>& s,
                            const Eigen::Ref<const Eigen::VectorXd>& a);

  const ForwardModel& model() const { return *model_; }
  const Objective& objective() const { return objective_; }
  const ControllerOptions& options() const { return options_; }
  // Model action indices the controller may move (ascending).
  const std::vector<int>& effectors() const { return active_; }
  const ControlOutput& last() const { return out_; }

 private:
  const ControlOutput& SafeStep(ControlStatus status);
  // y = f^h(s, a) and J = d y / d a over all actions, into y_ and J_full_.
  void PredictWithJacobian(const Eigen::Ref<const Eigen::VectorXd>& s,
                           const Eigen::Ref<const Eigen::VectorXd>& a);

  const ForwardModel* model_;
  Objective objective_;
  ControllerOptions options_;
  std::vector<int> active_;          // usable action indices (m)
  std::vector<int> output_state_;    // per output: its state index, or -1
  std::vector<int> state_output_;    // per state: the output predicting it, or -1
  bool small_action_system_ = true;  // m <= n_y: factor J^T J + lambda^2 I (m x m)

  // Buffers sized at setup.
  ForwardModel::Workspace ws_;
  Eigen::VectorXd y_;         // (n_y) evaluation point of phi
  Eigen::VectorXd grad_;      // (n_y)
  Eigen::VectorXd s_roll_;    // (n_s) rolled-out state for horizon > 1
  Eigen::VectorXd base_;      // (n_a) a_base
  Eigen::MatrixXd J_full_;    // (n_y x n_a) d y / d a
  Eigen::MatrixXd J_step_;    // (n_y x n_a) one step's d f / d a
  Eigen::MatrixXd Js_;        // (n_y x n_s) one step's d f / d s
  Eigen::MatrixXd ds_da_;     // (n_s x n_a) sensitivity of the rolled-out state
  Eigen::MatrixXd J_;         // (n_y x m) usable columns
  Eigen::MatrixXd gram_;      // (min(m, n_y) square)
  Eigen::VectorXd rhs_;       // (min(m, n_y))
  Eigen::VectorXd dir_;       // (m) J^# g
  Eigen::LLT<Eigen::MatrixXd> llt_;
  Eigen::MatrixXd gram_eig_;  // (min(m, n_y) square) diagonalized copy of gram_
  Eigen::VectorXd last_s_;    // (n_s) the state of the previous step
  Eigen::VectorXi repeats_;   // (n_s) consecutive steps each state value was unchanged
  std::vector<int> frozen_index_;  // state indices the frozen check watches
  bool has_last_s_ = false;
  ControlOutput out_;
};

}  // namespace cml
