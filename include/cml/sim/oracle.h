// The oracle (issue 15, item 6): a ForwardModel whose predictions are the simulator's own, so
// that cml::Controller, unchanged, descends its objective through the Jacobian of the true
// closed-loop one-step dynamics (docs/control.md, "Oracle").
//
//   y = f(s, a): one action period of the plant (PlantRun::Step, the inner loop and servos
//               included) from a snapshot of the live run, with a scattered into its actions
//   J = d y / d a by central differences of that step, step h_j = relative_step x range_j
//   (of h periods with a horizon h, below)
//
// A prediction starts from a snapshot, never from s itself: the plant cannot be set to an
// arbitrary state (s is a part of what the simulation holds). Predict(s, a) therefore starts
// from the first of these whose state inputs equal s exactly:
//   1. the tip of the workspace's chain: the state its last prediction from the synced
//      snapshot (or from the tip) reached, so that a rollout f(f(s, a), a) is the plant's own;
//   2. the snapshot of the last Sync;
//   3. the snapshot of the Sync before it (the controller's disturbance estimate predicts the
//      last step from there: the oracle's error comes out exactly 0 unless something the
//      plant does not model, a task's script, moved the live run in between).
// Any other s is a cml::Error. Predict and JacobianAction allocate nothing; a Jacobian costs
// 2 n_a plant steps, each from a copy of the start (PlantRun::CopyStateFrom). JacobianState is a
// cml::Error too: the true dynamics have no derivative over the model's states alone (the servo
// targets, the inner loop's integrals and the solver's warm start are state as well), so the
// controller runs at horizon 1 (ControllerOptions::horizon = 1; the automatic horizon needs
// JacobianState). A longer look-ahead is the oracle's own: with horizon h, y is the state after
// h action periods and J its derivative, each change rolled out as the controller's kAuto
// scheme rolls a learned model out over its horizon (a torque-kind action's change held for
// the h periods, a velocity reference's in the first only, the action a in the others): the
// controller at horizon 1 on it is the learned one at horizon h, with the true rollout. Its
// disturbance estimate then compares an h-period prediction with one period, so turn it off
// (ControllerOptions::estimate_disturbance = false; the true dynamics have none).
//
// Unlike a learned model the oracle changes at every Sync: one oracle follows one live run, in
// one thread, and Sync is called between the controller's steps, not during them. It trusts
// every state (its box is unbounded over them); over the actions its box is the description's
// (or the plant's ranges), so that a controller's limits from the training range are the
// learned model's: the same controller. Its noise covariance is zero.
//
// With RunEpisode (runner.h), the controller's options otherwise the learned model's:
//   OracleModel oracle(plant, learned.description());
//   ControllerOptions options = ...;  options.horizon = 1;
//   Controller controller(oracle, objective, options);
//   RunEpisode(run, WithOracle(episode_options, oracle), &controller);
#pragma once

#include <Eigen/Dense>
#include <memory>

#include "cml/forward_model.h"
#include "cml/sim/plant.h"
#include "cml/sim/runner.h"

namespace cml::sim {

class OracleModel final : public ForwardModel {
 public:
  // The finite-difference step relative to each action's range (docs/control.md, "Oracle").
  static constexpr double kDefaultRelativeStep = 1e-4;

  // From a description naming plant states (state inputs, outputs) and plant actions, a learned
  // model's typically: its names and action kinds are taken (empty kinds: the plant's; given
  // ones must be the plant's) and its box over the actions, not its box over the states nor
  // its noise covariance. relative_step in (0, 0.5]. Throws cml::Error naming an unknown name
  // with the plant's names, a kind that is not the plant's, or a bad step.
  // horizon: the action periods a prediction spans, in [1, Controller::kMaxAutoHorizon].
  OracleModel(const Plant& plant, const ModelDescription& description,
              double relative_step = kDefaultRelativeStep, int horizon = 1);
  ~OracleModel() override;
  OracleModel(const OracleModel&) = delete;
  OracleModel& operator=(const OracleModel&) = delete;

  const char* kind() const override { return "oracle"; }
  std::unique_ptr<ModelWorkspace> MakeWorkspace() const override;

  // Takes a snapshot of the live run (PlantRun::CopyStateFrom), keeping the one before.
  // Allocates nothing after the first call. Throws cml::Error for a run of another plant.
  void Sync(const PlantRun& live);

 private:
  struct Snapshots;
  void DoPredict(const Eigen::Ref<const Eigen::VectorXd>& s,
                 const Eigen::Ref<const Eigen::VectorXd>& a, Eigen::Ref<Eigen::VectorXd> y,
                 ModelWorkspace& ws) const override;
  void DoJacobianAction(const Eigen::Ref<const Eigen::VectorXd>& s,
                        const Eigen::Ref<const Eigen::VectorXd>& a, Eigen::Ref<Eigen::MatrixXd> J,
                        ModelWorkspace& ws) const override;
  void DoJacobianState(const Eigen::Ref<const Eigen::VectorXd>& s,
                       const Eigen::Ref<const Eigen::VectorXd>& a, Eigen::Ref<Eigen::MatrixXd> J,
                       ModelWorkspace& ws) const override;

  std::unique_ptr<Snapshots> snapshots_;
};

// options with a before_step that runs the options' own (a task's script) and then syncs the
// oracle, so that the controller steps from a snapshot of the state it is given.
EpisodeOptions WithOracle(EpisodeOptions options, OracleModel& oracle);

}  // namespace cml::sim
