// cml::sim::OracleModel: predictions and action Jacobians from snapshots of the live run,
// stepped in private copies of the plant (oracle.h).
#include "cml/sim/oracle.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "cml/controller.h"
#include "cml/error.h"

namespace cml::sim {
namespace {

// Throws unless every name is one of the plant's, naming the first unknown one, its role in
// the description and the plant's names.
void RequirePlantNames(const std::vector<std::string>& names, const char* role,
                       const std::vector<std::string>& known, const char* kinds,
                       const Plant& plant) {
  for (const std::string& name : names) {
    if (std::find(known.begin(), known.end(), name) == known.end()) {
      throw Error(std::string("OracleModel: ") + role + " " + Quoted(name) +
                  " is not one of the plant's (" + Quoted(plant.source()) + ") " + kinds + ": " +
                  JoinNames(known));
    }
  }
}

// The description's names, checked against the plant, with the plant's action kinds; a box
// unbounded over the states and over the actions the given one's (or the plant's ranges), so
// that a controller limits the actions as it limits the learned model's; no noise.
ModelDescription OracleDescription(const Plant& plant, const ModelDescription& given) {
  RequirePlantNames(given.state, "state input", plant.state_names(), "states", plant);
  RequirePlantNames(given.outputs, "output", plant.state_names(), "states", plant);
  RequirePlantNames(given.action, "action", plant.action_names(), "actions", plant);
  ModelDescription d;
  d.state = given.state;
  d.action = given.action;
  d.outputs = given.outputs;
  if (!given.action_kinds.empty() && given.action_kinds.size() != given.action.size()) {
    throw Error("OracleModel: expected " + std::to_string(given.action.size()) +
                " action kinds (one per action) or none, got " +
                std::to_string(given.action_kinds.size()));
  }
  for (std::size_t j = 0; j < given.action.size(); ++j) {
    const ActionKind kind = plant.action_kinds()[plant.action_index(given.action[j])];
    if (!given.action_kinds.empty() && given.action_kinds[j] != kind) {
      throw Error("OracleModel: action " + Quoted(given.action[j]) + " is of kind " +
                  ToString(given.action_kinds[j]) + " in the description, " + ToString(kind) +
                  " in the plant (" + Quoted(plant.source()) + ")");
    }
    d.action_kinds.push_back(kind);
  }
  const Eigen::Index n_s = std::ssize(d.state), n_a = std::ssize(d.action);
  const bool given_box = given.input_min.size() == n_s + n_a && given.input_max.size() == n_s + n_a;
  d.input_min = Eigen::VectorXd::Constant(n_s + n_a, -std::numeric_limits<double>::infinity());
  d.input_max = -d.input_min;
  for (Eigen::Index j = 0; j < n_a; ++j) {
    const int p = plant.action_index(d.action[j]);
    d.input_min[n_s + j] = given_box ? given.input_min[n_s + j] : plant.action_min()[p];
    d.input_max[n_s + j] = given_box ? given.input_max[n_s + j] : plant.action_max()[p];
  }
  return d;
}

// The workspace: the copy every prediction steps, and the chain's tip.
class OracleWorkspace final : public ModelWorkspace {
 public:
  OracleWorkspace(const ForwardModel& owner, const Plant& plant)
      : ModelWorkspace(owner),
        work(plant),
        tip(plant),
        tip_s(Eigen::VectorXd::Zero(owner.num_state())),
        action(Eigen::VectorXd::Zero(owner.num_action())),
        plant_action(Eigen::VectorXd::Zero(std::ssize(plant.action_names()))),
        y_plus(Eigen::VectorXd::Zero(owner.num_outputs())),
        y_minus(Eigen::VectorXd::Zero(owner.num_outputs())) {}

  PlantRun work, tip;
  Eigen::VectorXd tip_s;            // (n_s) the tip's state inputs
  long tip_generation = -1;         // the Sync the chain started from (-1: none)
  Eigen::VectorXd action;           // (n_a) a perturbed action
  Eigen::VectorXd plant_action;     // the plant's action vector
  Eigen::VectorXd y_plus, y_minus;  // (n_y)
};

}  // namespace

struct OracleModel::Snapshots {
  Snapshots(const Plant& p, const ForwardModel& model)
      : plant(p),
        states(p.state_names(), model.state_names(), "oracle state"),
        actions(p.action_names(), model.action_names(), "oracle action"),
        outputs(p.state_names(), model.output_names(), "oracle output"),
        current(p),
        previous(p),
        current_s(Eigen::VectorXd::Zero(model.num_state())),
        previous_s(Eigen::VectorXd::Zero(model.num_state())) {}

  // Where a prediction from s starts (oracle.h): the chain's tip, the synced snapshot or the
  // one before, the first whose state inputs equal s. Throws for any other s.
  enum class Start { kTip, kSynced, kPrevious };
  Start Find(const Eigen::Ref<const Eigen::VectorXd>& s, const OracleWorkspace& w,
             const char* caller) const {
    if (w.tip_generation == generation && s == w.tip_s) return Start::kTip;
    if (synced >= 1 && s == current_s) return Start::kSynced;
    if (synced >= 2 && s == previous_s) return Start::kPrevious;
    throw Error(std::string("OracleModel::") + caller +
                (synced == 0 ? ": no snapshot of the live run; call Sync first (WithOracle)"
                             : ": the state is not the synced one, nor the one before it, nor "
                               "the last prediction's; the plant cannot be set to an "
                               "arbitrary state, so the oracle predicts from those only"));
  }
  const PlantRun& RunAt(Start start, const OracleWorkspace& w) const {
    return start == Start::kTip ? w.tip : start == Start::kSynced ? current : previous;
  }

  // The prediction's periods from start's copy: the model's action first over start's actions
  // in the first period, later in the others.
  void RollFrom(const PlantRun& start, const Eigen::Ref<const Eigen::VectorXd>& first,
                const Eigen::Ref<const Eigen::VectorXd>& later, OracleWorkspace& w) const {
    w.work.CopyStateFrom(start);
    w.plant_action = start.action();
    actions.Scatter(first, w.plant_action);
    w.work.Step(w.plant_action);
    if (horizon == 1) return;
    actions.Scatter(later, w.plant_action);
    for (int k = 1; k < horizon && w.work.status() == PlantStatus::kOk; ++k) {
      w.work.Step(w.plant_action);
    }
  }

  Plant plant;
  VariableMap states, actions, outputs;  // the model's variables in the plant's vectors
  Eigen::VectorXd step;                  // (n_a) h_j
  int horizon = 1;                       // action periods a prediction spans
  std::vector<bool> held;                // (n_a) a change held over them (torque kind)
  PlantRun current, previous;
  Eigen::VectorXd current_s, previous_s;  // (n_s) their state inputs
  int synced = 0;                         // snapshots held: 0, 1 or 2
  long generation = 0;                    // Syncs so far
};

OracleModel::OracleModel(const Plant& plant, const ModelDescription& description,
                         double relative_step, int horizon)
    : ForwardModel(OracleDescription(plant, description)) {
  if (!(relative_step > 0.0 && relative_step <= 0.5)) {
    throw Error("OracleModel: expected a relative step in (0, 0.5], got " +
                std::to_string(relative_step));
  }
  if (horizon < 1 || horizon > Controller::kMaxAutoHorizon) {
    throw Error("OracleModel: expected a horizon in [1, " +
                std::to_string(Controller::kMaxAutoHorizon) + "] action periods, got " +
                std::to_string(horizon));
  }
  snapshots_ = std::make_unique<Snapshots>(plant, *this);
  // Steps relative to each action's range; over the horizon, as the controller's kAuto
  // scheme rolls a learned model out, a torque-kind change is held and a velocity reference
  // acts in the first period only
  Snapshots& z = *snapshots_;
  z.horizon = horizon;
  z.step.resize(num_action());
  for (int j = 0; j < num_action(); ++j) {
    const int p = z.actions.index(j);
    z.step[j] = relative_step * (plant.action_max()[p] - plant.action_min()[p]);
    z.held.push_back(action_kinds()[j] == ActionKind::kTorque);
  }
}

OracleModel::~OracleModel() = default;

std::unique_ptr<ModelWorkspace> OracleModel::MakeWorkspace() const {
  return std::make_unique<OracleWorkspace>(*this, snapshots_->plant);
}

void OracleModel::Sync(const PlantRun& live) {
  Snapshots& z = *snapshots_;
  // The synced snapshot becomes the one before; the live run's state the synced one
  std::swap(z.current, z.previous);
  std::swap(z.current_s, z.previous_s);
  z.current.CopyStateFrom(live);
  z.states.Gather(z.current.state(), z.current_s);
  z.synced = std::min(z.synced + 1, 2);
  ++z.generation;
}

void OracleModel::DoPredict(const Eigen::Ref<const Eigen::VectorXd>& s,
                            const Eigen::Ref<const Eigen::VectorXd>& a,
                            Eigen::Ref<Eigen::VectorXd> y, ModelWorkspace& ws) const {
  const Snapshots& z = *snapshots_;
  auto& w = static_cast<OracleWorkspace&>(ws);
  const Snapshots::Start start = z.Find(s, w, "Predict");
  z.RollFrom(z.RunAt(start, w), a, a, w);
  z.outputs.Gather(w.work.state(), y);
  // A prediction from the synced state or the tip extends the chain
  if (start == Snapshots::Start::kPrevious) return;
  std::swap(w.work, w.tip);
  z.states.Gather(w.tip.state(), w.tip_s);
  w.tip_generation = z.generation;
}

void OracleModel::DoJacobianAction(const Eigen::Ref<const Eigen::VectorXd>& s,
                                   const Eigen::Ref<const Eigen::VectorXd>& a,
                                   Eigen::Ref<Eigen::MatrixXd> J, ModelWorkspace& ws) const {
  const Snapshots& z = *snapshots_;
  auto& w = static_cast<OracleWorkspace&>(ws);
  const PlantRun& start = z.RunAt(z.Find(s, w, "JacobianAction"), w);
  const Plant& plant = z.plant;
  const double period = plant.action_period_s();
  for (int j = 0; j < num_action(); ++j) {
    // The values the plant can apply in this step: its range, within the rate limit of the
    // action applied before
    const int p = z.actions.index(j);
    double low = plant.action_min()[p], high = plant.action_max()[p];
    const double max_rate = plant.spec().actions[p].max_rate;
    if (std::isfinite(max_rate)) {
      low = std::max(low, start.action()[p] - max_rate * period);
      high = std::min(high, start.action()[p] + max_rate * period);
    }
    // Central differences inside them, one-sided at a bound; outside them the plant clamps
    // the action, and its step does not depend on it
    const double plus = std::min(a[j] + z.step[j], high);
    const double minus = std::max(a[j] - z.step[j], low);
    if (a[j] < low || a[j] > high || !(plus > minus)) {
      J.col(j).setZero();
      continue;
    }
    // Over a horizon the change is held or acts in the first period only (the constructor)
    w.action = a;
    w.action[j] = plus;
    const Eigen::Ref<const Eigen::VectorXd> later =
        z.held[j] ? Eigen::Ref<const Eigen::VectorXd>(w.action) : a;
    z.RollFrom(start, w.action, later, w);
    z.outputs.Gather(w.work.state(), w.y_plus);
    w.action[j] = minus;
    z.RollFrom(start, w.action, later, w);
    z.outputs.Gather(w.work.state(), w.y_minus);
    J.col(j) = (w.y_plus - w.y_minus) / (plus - minus);
  }
}

void OracleModel::DoJacobianState(const Eigen::Ref<const Eigen::VectorXd>& /*s*/,
                                  const Eigen::Ref<const Eigen::VectorXd>& /*a*/,
                                  Eigen::Ref<Eigen::MatrixXd> /*J*/, ModelWorkspace& /*ws*/) const {
  throw Error(
      "OracleModel::JacobianState: the true dynamics have no derivative over the model's "
      "states alone (the servo targets, the inner loop's integrals and the solver's warm "
      "start are state too, and the plant cannot be set to an arbitrary state); use the "
      "controller at horizon 1 (ControllerOptions::horizon = 1) and give the oracle the "
      "horizon instead");
}

EpisodeOptions WithOracle(EpisodeOptions options, OracleModel& oracle) {
  options.before_step = [script = std::move(options.before_step), &oracle](PlantRun& run, long k) {
    if (script) script(run, k);
    oracle.Sync(run);
  };
  return options;
}

}  // namespace cml::sim
