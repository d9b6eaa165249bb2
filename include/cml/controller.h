// Whole-body control through a learned forward model (docs/control.md has the formulas).
// Each step descends a convex objective phi through the model's action Jacobian with a
// damped pseudoinverse (Nakamura, "Advanced Robotics: Redundancy and Optimization", 1991;
// damping after Nakamura & Hanafusa 1986 and Maciejewski & Klein 1988):
//   a_base = 0 or a_{t-1} per action (ActionScheme); held effectors at their safe value
//   y      = f^h(s_t, a_base) + the model's last error, rolled out over the horizon h
//   J      = d y / d a  at (s_t, a_base)           (rows: JacobianRows; m usable effectors)
//   g      = grad phi(y)                           (or at y = s_t; see ObjectivePoint)
//   J^#    = (J^T J + lambda^2 I)^-1 J^T  or  J^T (J J^T + lambda^2 I)^-1, the smaller system
//   delta  = -eta J^# g
//   a_t    = a_base + delta
// then rate limits and action limits. An objective of several priority levels (a task stack,
// "level1 ; level2 ; ...") solves them in order, each in the null space of the ones above,
// with the limits saturated in that null space so that they do not break the priorities
// (TaskStack, cml/task_priority.h). By default (kAuto, kObjective, an automatic horizon)
// delta is a damped Gauss-Newton step on phi of the state the model settles in: velocity
// references start from 0 (the arm position integrates the gradient), torques from
// a_{t-1} (the torque integrates the steps), both integral action. Lifecycle as OSQP's:
// the constructor is the setup (resolves names, allocates every buffer); Step allocates
// nothing.
#pragma once

#include <Eigen/Dense>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "cml/forward_model.h"
#include "cml/objective.h"
#include "cml/task_priority.h"

namespace cml {

// What happened in one step, from the least severe to the most; a step reports the most
// severe that applies.
enum class ControlStatus {
  kOk,              // a normal step
  kSaturated,       // an action or action-rate limit clipped the step
  kNearSingular,    // sigma_min(J) / sigma_max(J) < singular_ratio (damping active)
  kNoProgress,      // for progress_window steps the actions could not lower phi, nor did it fall
  kOutsideDomain,   // [s; a] outside the model's training domain: safe action
  kFrozenInput,     // a state value repeated exactly for frozen_steps steps: safe action
  kNonFiniteInput,  // s or a (or a model value computed from them) not finite: safe action
};
// "ok", "saturated", "near_singular", "no_progress", "outside_domain", "frozen_input",
// "non_finite_input".
const char* ToString(ControlStatus status);
std::vector<std::string> ControlStatusNames();  // every status's name, in the order above

// How the step becomes the commanded action.
enum class ActionScheme {
  kAuto,          // per action, from its kind: velocity references proportional, torques
                  // incremental (docs/control.md, "Which action scheme")
  kProportional,  // a_t = delta (from a_base = 0): action proportional to the descent direction
  kIncremental,   // a_t = a_{t-1} + delta (from a_base = a_{t-1})
};
const char* ToString(ActionScheme scheme);              // "auto", "proportional", "incremental"
ActionScheme ParseActionScheme(std::string_view name);  // throws cml::Error
std::vector<std::string> ActionSchemeNames();           // every scheme's name, in order

// Where phi and its gradient are evaluated.
enum class ObjectivePoint {
  kPredicted,  // at the model's prediction y = f^h(s_t, a_base) (horizon h)
  kCurrent,    // at the measured state s_t (the paper's grad phi(s_t)); objective
               // variables must then be state inputs of the model
};
const char* ToString(ObjectivePoint point);                 // "predicted", "current"
ObjectivePoint ParseObjectivePoint(std::string_view name);  // throws cml::Error
std::vector<std::string> ObjectivePointNames();             // every point's name, in order

// Which rows of J the pseudoinverse uses.
enum class JacobianRows {
  kObjective,  // the objective's variables, each weighted by its Hessian: a Gauss-Newton step
               // on phi, delta = -eta (J^T H J)^# J^T g, free of the other outputs' units
  kAll,        // every output's (the paper's J^#): the outputs the objective does not name
               // are kept where the base action would take them, in least squares
};
const char* ToString(JacobianRows rows);                // "objective", "all"
JacobianRows ParseJacobianRows(std::string_view name);  // throws cml::Error
std::vector<std::string> JacobianRowsNames();           // every choice's name, in order

// How action and rate limits enter the step.
enum class LimitScheme {
  kAuto,       // one level: kClip (the behaviour of a plain objective); a stack: kNullSpace
  kClip,       // solve without limits, then clip each action (breaks a stack's priorities)
  kNullSpace,  // saturation in the null space (SNS): an action at a bound is fixed there and
               // the others take over its part where the higher levels allow; what still
               // does not fit scales that level's step (docs/control.md, "Task stack")
};
const char* ToString(LimitScheme scheme);             // "auto", "clip", "null_space"
LimitScheme ParseLimitScheme(std::string_view name);  // throws cml::Error
std::vector<std::string> LimitSchemeNames();          // every scheme's name, in order

struct ControllerOptions {
  ActionScheme scheme = ActionScheme::kAuto;
  // Kind of each action in the model's order; empty means the model's (its action_kinds).
  std::vector<ActionKind> action_kinds;
  ObjectivePoint evaluate_at = ObjectivePoint::kPredicted;
  // kAll needs a single-level objective (one least-squares problem over every output leaves
  // no null space for the levels below).
  JacobianRows jacobian_rows = JacobianRows::kObjective;
  LimitScheme limits = LimitScheme::kAuto;
  // eta (dimensionless): with eta = 1 and a well-conditioned J the
  // first-order prediction of the objective variables moves the whole error to the target
  // in one step (Gauss-Newton); 0 < eta <= 1 moves that fraction of it (more would
  // overshoot the target by design).
  double gain = 0.5;
  // Damping lambda_0 relative to sigma_max(J): lambda^2 = (damping sigma_max)^2
  // (1 - (r / singular_ratio)^2) when r = sigma_min / sigma_max < singular_ratio, else 0.
  // The step is thereby independent of the units of J and bounded near singularities:
  // |J^#| <= 1 / (2 lambda) where the damping is active.
  double damping = 0.1;
  double singular_ratio = 1e-2;  // status kNearSingular (and damping) below this ratio
  // A stack's lower levels: their solve in the null space of the higher levels is damped
  // when its smallest singular value falls below conflict_ratio times sigma_max of the
  // level's own J_k (docs/control.md, "Task stack"), or singular_ratio if that is larger.
  // In (0, 1).
  double conflict_ratio = 0.1;
  // Prediction horizon h: J = d y_h / d a, y_h = f applied h times from (s_t, a). The action
  // is held for the h steps, except under kAuto, where a velocity reference acts for one
  // step and returns to 0 (held still) after it. h > 1 needs every state input predicted by
  // an output. 0 (default): the steps the variables J^# uses (the objective's, under
  // kObjective) need to settle to 2 % after such an action, in the model linearized at the
  // middle of its training domain (1 if that exceeds kMaxAutoHorizon), and at most the steps
  // the model's own rollout from there stays in its trusted domain (domain_margin); 1 when
  // a state is not predicted (docs/control.md, "Horizon").
  int horizon = 0;
  // Offset-free prediction (Muske & Badgwell 2002; Pannocchia & Rawlings 2003): the model's
  // error on each state in one step, s_t - f(s_{t-1}, a_{t-1}), averaged over the horizon,
  // is added to every step of the prediction as a constant disturbance, so that a steady
  // state the model gets wrong still settles on the target.
  bool estimate_disturbance = true;
  // Safe action when [s; a_base] leaves the training domain widened by domain_margin times
  // each input's training range on each side.
  bool check_domain = true;
  double domain_margin = 0.1;
  // Safe action (status kFrozenInput) once a watched state value has read bit-for-bit the
  // same in frozen_steps + 1 consecutive steps: a stuck sensor. Watch only variables that
  // never rest exactly (a balancing robot's pitch rate and wheel velocities; a joint held
  // at rest by a servo can repeat exactly). 0 turns the check off.
  int frozen_steps = 0;
  std::vector<std::string> frozen_watch;  // state inputs watched; empty means all
  // Names of the actions the controller may move; empty means all. The others are held
  // at their safe values and their Jacobian columns are left out of J^#.
  std::vector<std::string> effectors;
  // Status kNoProgress once for this many consecutive steps the applied action was predicted
  // to lower phi by less than 0.1 % of it (the gradient outside the actions' reach, a step
  // clipped away at a limit, a Jacobian too small to act) while phi did not fall and
  // stayed above its value at one residual standard deviation of the model on every
  // objective variable (within the noise, the target counts as reached). 0: twice the
  // horizon, at least 10 steps; negative: off.
  int progress_window = 0;
  // Per action in the model's action order; empty means none / zero.
  Eigen::VectorXd action_min;  // (n_a) lower limits
  Eigen::VectorXd action_max;  // (n_a) upper limits
  // Without action_min / action_max, limit each action to the range it had in the model's
  // training data (the model extrapolates outside it).
  bool limit_to_training_range = true;
  Eigen::VectorXd max_rate;     // (n_a) max |a_t - a_{t-1}| per step, >= 0
  Eigen::VectorXd safe_action;  // (n_a) default zeros: velocity references 0 hold the arms

  // Throws cml::Error naming the field when an option is out of range or the limit
  // vectors disagree in size. Sizes against the model are checked by Controller.
  void Validate() const;
};

// One priority level's part of a step (docs/control.md, "Task stack"). Its rows are the
// level's variables scaled by the square roots of its Hessian weights (all outputs under
// JacobianRows::kAll); it asks the change x_k = -eta g_k / sqrt(h) of them.
struct LevelOutput {
  double objective = 0.0;  // phi_k at the evaluation point (NaN when not evaluated)
  LevelStatus status = LevelStatus::kSkipped;  // satisfied, conflicting, limited, singular
  double scale = 1.0;      // the fraction of its step the limits let through (SNS), [0, 1]
  double residual = 0.0;   // of the applied action: |J_k delta - x_k| / (|x_k| + |J_k| |delta|)
  double sigma_min = 0.0;  // extreme singular values of J_k over the usable effectors
  double sigma_max = 0.0;
  double lambda = 0.0;  // damping of its solve (in the null space of the levels above)
};

// One step's result, owned by the Controller (valid until the next Step).
struct ControlOutput {
  Eigen::VectorXd action;  // (n_a) the next action a_t, within the limits
  // (n_a) delta = -eta J^# g before the limits are clipped (under kNullSpace the limits are
  // part of the solve: the step applied); 0 for held effectors
  Eigen::VectorXd step;
  ControlStatus status = ControlStatus::kOk;
  bool saturated = false;  // a limit clipped or saturated an action (whatever the status)
  bool near_singular =
      false;               // some level's sigma ratio below singular_ratio (whatever the status)
  double objective = 0.0;  // phi at the evaluation point, all levels (NaN when not evaluated)
  double sigma_min = 0.0;  // extreme singular values of J (of the first level's) over
  double sigma_max = 0.0;  // the usable effectors
  double lambda = 0.0;     // damping used (in the first level)
  std::vector<LevelOutput> levels;  // (L) per priority level, sized at construction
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
  static constexpr int kMaxAutoHorizon = 1000;  // steps

  // The objective is resolved against the model's outputs (model.output_names()). The
  // model must outlive the controller. Throws cml::Error for invalid options, sizes that
  // do not match the model, unknown effector names, or objective variables the chosen
  // evaluation point cannot see.
  Controller(const ForwardModel& model, const ObjectiveSpec& objective, ControllerOptions options);
  Controller(const ForwardModel& model, Objective objective, ControllerOptions options);
  // A temporary model would not outlive the controller.
  Controller(ForwardModel&&, const ObjectiveSpec&, ControllerOptions) = delete;
  Controller(ForwardModel&&, Objective, ControllerOptions) = delete;

  // One control step from the state s_t (n_s, the model's state order) and the action
  // a_{t-1} (n_a) currently applied. Never throws for non-finite or out-of-domain values
  // (those give the safe action and a status); throws cml::Error on wrong sizes.
  // Allocates nothing.
  const ControlOutput& Step(const Eigen::Ref<const Eigen::VectorXd>& s,
                            const Eigen::Ref<const Eigen::VectorXd>& a);

  // Forgets the history: the previous state, the disturbance estimate, the progress window's
  // count, the frozen-sensor counts and the last output return to their values just after
  // construction (same model, objective, options, horizon and limits), so the next steps
  // give exactly what a new controller's would. Allocates nothing.
  void Reset();

  // Replaces the model between two steps by one of the same shape (the same states,
  // actions and outputs, by name and in order, and the same action kinds), keeping the
  // history (the disturbance estimate then converges to the new model's error at the
  // horizon's pace). Limits taken from the training range and the noise level follow the
  // new model; the horizon and the progress window, resolved at construction, are kept.
  // Throws cml::Error, changing nothing, on a shape mismatch or a workspace that is not
  // the new model's. The first form makes the model's workspace (allocates); the second
  // takes one made beforehand with model.MakeWorkspace() (by the thread that fitted the
  // model, say) and allocates nothing. Not safe to call during Step from another thread.
  // The model must outlive the controller (or the next SetModel).
  void SetModel(const ForwardModel& model);
  void SetModel(const ForwardModel& model, std::unique_ptr<ModelWorkspace> workspace);
  void SetModel(ForwardModel&&) = delete;
  void SetModel(ForwardModel&&, std::unique_ptr<ModelWorkspace>) = delete;

  const ForwardModel& model() const { return *model_; }
  const Objective& objective() const { return objective_; }
  int num_levels() const { return objective_.num_levels(); }  // L, the objective's levels
  const ControllerOptions& options() const { return options_; }
  // Model action indices the controller may move (ascending).
  const std::vector<int>& effectors() const { return active_; }
  // The horizon and the progress window in use (the automatic choices resolved), and the
  // action limits (from the training range unless set).
  int horizon() const { return horizon_; }
  int progress_window() const { return progress_window_; }
  const Eigen::VectorXd& action_min() const { return action_min_; }
  const Eigen::VectorXd& action_max() const { return action_max_; }
  const ControlOutput& last() const { return out_; }

 private:
  const ControlOutput& SafeStep(ControlStatus status);
  // The single-level step: J^# g by one damped least-squares solve, into out_.step.
  void SolveOneLevel();
  // The stack's step: the levels' rows and targets, the box from the limits, the TaskStack
  // solve, into out_.step and out_.levels. False when a value is not finite.
  bool SolveStack(const Eigen::Ref<const Eigen::VectorXd>& a);
  // a_base + step through the rate and action limits, the progress check on phi (the first
  // level's), the status.
  const ControlOutput& Finish(const Eigen::Ref<const Eigen::VectorXd>& a, double phi);
  // The limits from the training range (unless the options set them) and noise_phi_, from
  // the model in use. Allocates nothing once action_min_ and action_max_ are sized.
  void AdoptModelRanges();
  // The automatic horizon (docs/control.md, "Horizon"): the 2 % settling steps of J's rows
  // in the linearized model after each action (held or one-step), cut where the model's
  // own rollout leaves its trusted domain.
  int AutomaticHorizon();
  // y = f^h(s, a) and J = d y / d a over all actions, into y_ and J_full_.
  void PredictWithJacobian(const Eigen::Ref<const Eigen::VectorXd>& s,
                           const Eigen::Ref<const Eigen::VectorXd>& a);

  const ForwardModel* model_;
  Objective objective_;
  ControllerOptions options_;
  std::vector<int> active_;        // usable action indices (m)
  std::vector<int> rows_;          // outputs whose rows of J enter J^# (n_r)
  Eigen::VectorXd row_scale_;      // (n_r) sqrt of their Hessian weights (1 for kAll)
  std::vector<int> output_state_;  // per output: its state index, or -1
  std::vector<int> state_output_;  // per state: the output predicting it, or -1
  std::vector<bool> incremental_;  // per action: a_base = a_{t-1} (else 0)
  std::vector<bool> held_;         // per action: held over the horizon (else one step)
  int horizon_ = 1;
  int progress_window_ = 10;
  Eigen::VectorXd action_min_, action_max_;  // (n_a), +-inf where unlimited
  double noise_phi_ = 0.0;     // phi of one residual standard deviation per named variable
  int idle_steps_ = 0;         // consecutive steps whose action could not lower phi
  double idle_start_phi_ = 0;  // phi when they began

  // Buffers sized at setup.
  std::unique_ptr<ModelWorkspace> ws_;
  Eigen::VectorXd y_;          // (n_y) evaluation point of phi
  Eigen::VectorXd grad_;       // (n_y)
  Eigen::VectorXd s_roll_;     // (n_s) rolled-out state for horizon > 1
  Eigen::VectorXd base_;       // (n_a) a_base
  Eigen::MatrixXd J_full_;     // (n_y x n_a) d y / d a
  Eigen::MatrixXd J_step_;     // (n_y x n_a) one step's d f / d a
  Eigen::MatrixXd Js_;         // (n_y x n_s) one step's d f / d s
  Eigen::MatrixXd ds_da_;      // (n_s x n_a) sensitivity of the rolled-out state
  Eigen::MatrixXd J_;          // (n_r x m) usable columns of the used rows, scaled
  Eigen::VectorXd grad_rows_;  // (n_r) the gradient on the used rows, over the scale
  Eigen::VectorXd dir_;        // (m) J^# g
  DampedLeastSquares solve_;   // (n_r x m) of the single-level step
  Eigen::VectorXd x_one_;      // (n_r) the single level's asked change, for its status
  Eigen::VectorXd applied_;    // (m) the applied step over the usable effectors
  Eigen::VectorXd work_;       // (max(n_r, N)) residuals
  // The stack (more than one level, or kNullSpace limits)
  bool stack_ = false;
  bool clip_stack_ = false;        // kClip: solved without limits, then clipped
  std::vector<int> level_rows_;    // (N) per row of the stack: its output
  Eigen::VectorXd level_scale_;    // (N) sqrt of its level's Hessian weight (1 for kAll)
  std::vector<int> level_of_row_;  // (N) its level
  TaskStack task_stack_;           // levels' sizes x m
  Eigen::MatrixXd J_stack_;        // (N x m) the levels' rows of J, scaled
  Eigen::VectorXd x_stack_;        // (N) the changes they ask
  Eigen::VectorXd grad_level_;     // (n_y) a lower level's gradient
  Eigen::VectorXd step_lo_, step_hi_, delta_;  // (m) the box on the step, the step
  Eigen::VectorXd last_s_;                     // (n_s) the state of the previous step
  Eigen::VectorXd prev_s_;       // (n_s) the state of the previous step, for the disturbance
  Eigen::VectorXd disturbance_;  // (n_y) the model's one-step error averaged, 0 off states
  bool has_prev_s_ = false;
  Eigen::VectorXi repeats_;        // (n_s) consecutive steps each state value was unchanged
  std::vector<int> frozen_index_;  // state indices the frozen check watches
  bool has_last_s_ = false;
  ControlOutput out_;
};

}  // namespace cml
