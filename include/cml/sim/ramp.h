// The paper's ramp experiment (its Figure 1b) on the plant layer: the uBot plant (by default
// the built-in plants/ubot5.json, paper_plant.h) starts at rest at the top of an inclined
// plane (its slope_deg knob) and is run under three conditions from the same start pose:
//   default_lqr   inner-loop variant "default", the velocity-only LQR alone (drifts down at a
//                 constant speed),
//   learned_arms  the same LQR plus the learned arm controller (cml::Controller descending
//                 the objective, by default both wheel velocities to 0, through the model),
//   position_lqr  variant "position_holding", the position-holding LQR alone (the "tuned
//                 wheel controller").
// Each condition is one RunEpisode (runner.h) of its own PlantRun and yields a time series
// (one sample per action step) and its metrics.
//
// The plant must be the uBot's, as plants/ubot5.json names it: states pitch, wheel_left_vel,
// wheel_right_vel, shoulder_left_pos, shoulder_right_pos; actions shoulder_left_vel_ref,
// shoulder_right_vel_ref; a free joint root (its x and velocity along the ramp are the ground
// position and speed); an inner loop of two actuators (the wheel torques); the knob slope_deg;
// the inner-loop variants default and position_holding. Its MJCF may differ (cml ramp --robot).
// docs/reproduction.md has the definitions and our numbers beside the paper's.
#pragma once

#include <functional>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "cml/controller.h"
#include "cml/forward_model.h"
#include "cml/objective.h"
#include "cml/online_learner.h"
#include "cml/sim/plant.h"
#include "cml/sim/runner.h"

namespace cml::sim {

enum class RampCondition { kDefaultLqr, kLearnedArms, kPositionLqr };
inline constexpr int kNumRampConditions = 3;
// "default_lqr", "learned_arms", "position_lqr".
std::string_view ToString(RampCondition condition);

// The learned arm controller's configuration in the paper's experiment, explicit options
// of this experiment rather than the library's defaults (docs/reproduction.md says why):
// proportional scheme with the velocity references held over the horizon (arm position
// integrates the gradient), J^# over every output (the paper's), the gradient at the
// measured state (evaluate_at = current: the flat-ground model predicts that the LQR alone
// brings the wheels to rest, so the predicted error vanishes before the real one does),
// horizon 10 steps (0.4 s; the one-step Jacobian has the opposite sign to an arm's lasting
// effect on the wheels), gain 0.5, domain check on with a margin of 10 % of each input's
// range (a 15 deg ramp needs the arms at the edge of the explored box); action limits set
// by RampOptions.limit_actions_to_training_range.
ControllerOptions PaperRampControllerOptions();

// A knob set during a condition's run (a changing context, docs/contexts.md): at the first
// action period k with k / rate >= t_s (s since the start), before the controller steps.
struct RampChange {
  double t_s = 0.0;
  std::string knob;
  double value = 0.0;
};

struct RampOptions {
  double slope_deg = 10.0;  // (0, 20]
  double seconds = 30.0;    // simulated time per condition, > final_window_s
  // Start at rest at the top of the ramp: joint values over the plant's start pose (the uBot's:
  // ground position root.x = 0, upright, arms down). The root's orientation is given only as
  // root.pitch, from the gravity vertical: the experiment turns it by the slope, since the
  // plant's poses are in the frame of its floor, the ramp's surface. Physics parameters are
  // the plant's; the experiment sets the slope knob and the inner-loop variant.
  PlantPose start;
  ControllerOptions controller = PaperRampControllerOptions();
  // Objective over the model's outputs; the paper's: both wheel velocities to 0.
  ObjectiveSpec objective = ParseObjectiveSpec("wheel_left_vel=0,wheel_right_vel=0");
  // Action limits: when the controller options give none, the range of the actions in
  // the model's training data (the model extrapolates outside it).
  bool limit_actions_to_training_range = true;
  // Metrics: "settled" means |ground speed| below settle_speed_mps; the final speed is
  // averaged over the last final_window_s seconds.
  double settle_speed_mps = 0.01;
  double final_window_s = 5.0;
  // Knobs changed mid-run, t_s in [0, seconds) (the plant's knobs: CheckRampPlant); the
  // metrics' change is the first. None by default: the paper's experiment.
  std::vector<RampChange> changes;

  // Throws cml::Error naming the first bad field.
  void Validate() const;
};

// One condition's samples, one per action step k from t = 0 (the start pose) to the end, or up
// to the last state before a failure (the failed state is not a sample); t = k x the plant's
// action period. actions are the shoulder velocity references the plant applied from t on (0
// without the learned controller); status the controller's status ("" without it).
struct RampSeries {
  std::vector<double> t;                                      // s
  std::vector<double> ground_position_m;                      // along the ramp, > 0 uphill
  std::vector<double> ground_speed_mps;                       // > 0 uphill
  std::vector<double> pitch_rad;                              // from the gravity vertical
  std::vector<double> wheel_left_vel, wheel_right_vel;        // rad/s
  std::vector<double> wheel_left_torque, wheel_right_torque;  // N m, inner_loop_controls()
  std::vector<double> shoulder_left_pos, shoulder_right_pos;  // rad
  std::vector<double> action_left, action_right;              // rad/s
  std::vector<std::string> controller_status;
  // The wheels' slip along the ramp (m/s): the root's speed less the wheels' mean rim speed
  // r (omega_wheel + omega_pitch) (r: the wheel geoms' radius), 0 when they roll.
  std::vector<double> slip_mps;
  // Learned arms with a learner or changes only (else empty): the one-step prediction error
  // of the model that stepped (RMS over the objective's variables, EpisodeOptions::
  // record_prediction_error; NaN at t = 0) and, with a learner, its version (0: the first).
  std::vector<double> prediction_error, model_version;

  std::size_t size() const { return t.size(); }
};

struct RampMetrics {
  // Mean |ground speed| over the last final_window_s seconds (m/s).
  double final_speed_mps = 0.0;
  // Net distance down the ramp, start minus end position (m; > 0 downhill).
  double rolled_m = 0.0;
  // Largest distance down the ramp reached at any time (m).
  double max_rolled_m = 0.0;
  // The earliest time t_s such that |ground speed| < settle_speed_mps at every sample from
  // t_s to the end, provided the end is at least final_window_s after t_s and the robot did
  // not fall; -1 when there is no such time ("never settled").
  double settle_time_s = -1.0;
  bool fell = false;
  std::string end_status;  // the plant's status name at the end ("ok", "unsafe_state", ...)
  double final_shoulder_left_rad = 0.0, final_shoulder_right_rad = 0.0;
  // Learned arms only: steps per controller status name.
  std::vector<std::pair<std::string, int>> controller_status_counts;
  // With changes (RampOptions.changes), from the first (NaN without): its time (the first
  // sample at or after its t_s), the distance down the ramp from there to the end (m, > 0
  // downhill), and the recovery: the time after the change from which |ground speed| <
  // settle_speed_mps at every sample to the end, the end at least final_window_s later and
  // no fall (0 when it never left that band; NaN: never recovered).
  double change_s = std::numeric_limits<double>::quiet_NaN();
  double rolled_after_change_m = std::numeric_limits<double>::quiet_NaN();
  double recovery_s = std::numeric_limits<double>::quiet_NaN();
  // The largest |slip| over the samples (m/s), and from the change on (NaN without one).
  double max_slip_mps = 0.0;
  double max_slip_after_change_mps = std::numeric_limits<double>::quiet_NaN();
};

struct RampRun {
  RampCondition condition = RampCondition::kDefaultLqr;
  RampSeries series;
  RampMetrics metrics;
  std::vector<EpisodeRefit> refits;  // with a learner: its refits during the run
};

// What drives the arms of the learned-arms condition (RunRampCondition), beside the model.
struct RampArms {
  // Refits the controller's model while it acts (EpisodeOptions::learner): a learner of the
  // model's shape (LearnerOptionsFor), not owned; null: the model stays frozen.
  OnlineLearner* learner = nullptr;
  // The controller on the simulator's own dynamics (oracle.h) in place of the model: its
  // names, kinds and action box taken from the model, the oracle's look-ahead of the
  // controller's horizon at controller horizon 1, no disturbance estimate (RunOracleTask's).
  // Not with a learner.
  bool oracle = false;
};

// The start as the paper describes it, resolved from RampOptions.start over the plant's start
// pose.
struct RampStart {
  double pitch_rad = 0.0;  // the root's pitch from the gravity vertical
  double shoulder_left_rad = 0.0, shoulder_right_rad = 0.0;
  double ground_position_m = 0.0;  // root.x, along the ramp
};

struct RampResult {
  std::string plant;  // Plant::source()
  double slope_deg = 0.0;
  double seconds = 0.0;
  double rate_hz = 0.0;  // the plant's action rate
  RampStart start;
  std::vector<RampRun> runs;  // kNumRampConditions, in RampCondition order
  const RampRun& run(RampCondition condition) const { return runs[static_cast<int>(condition)]; }
};

// Called after the reset and after every action step of every condition (video frames).
using RampStepCallback = std::function<void(RampCondition condition, const PlantRun& run)>;

// Checks the options, that the plant has what the experiment reads (the names above) and
// that it can start from options.start on the slope (a trial reset). Throws cml::Error
// naming what is missing or wrong.
void CheckRampPlant(const Plant& plant, const RampOptions& options);

// Checks that the model's state names are plant states, its actions the plant's actions in
// the plant's order, and that the objective's variables are model outputs; builds the
// controller. Throws cml::Error saying which names do not match.
Controller MakeRampController(const Plant& plant, const ForwardModel& model,
                              const RampOptions& options);

// Runs the three conditions on the plant. Throws cml::Error on bad options, a plant or a
// model that does not fit the experiment (before simulating); a fall is a result
// (metrics.fell), not an error.
RampResult RunRampExperiment(const Plant& plant, const ForwardModel& model,
                             const RampOptions& options, const RampStepCallback& on_step = {});
// The same on the built-in paper plant (PaperPlantSpec()), loaded for this call.
RampResult RunRampExperiment(const ForwardModel& model, const RampOptions& options,
                             const RampStepCallback& on_step = {});

// One condition of the experiment with the options' changes (the start, slope and variant
// RunRampExperiment's), for learned arms the controller as `arms` says; the prediction error
// and model version are recorded for learned arms with a learner or changes (not the
// oracle). Throws cml::Error as RunRampExperiment, and for a learner of another shape, a
// learner with the oracle, or arms given for another condition.
RampRun RunRampCondition(const Plant& plant, const ForwardModel& model, const RampOptions& options,
                         RampCondition condition, const RampArms& arms = {},
                         const RampStepCallback& on_step = {});

// The experiment's start pose on its slope (the root's pitch turned by the slope), for a run
// of the plant on the ramp outside the experiment (an exploration of a context).
PlantPose RampStartPose(const Plant& plant, const RampOptions& options);

// Metrics of a series (exposed for tests).
RampMetrics ComputeRampMetrics(const RampSeries& series, const RampOptions& options, bool fell);

// One condition's series as CSV: t, ground_position_m, ground_speed_mps, pitch,
// wheel_left_vel, wheel_right_vel, wheel_left_torque, wheel_right_torque,
// shoulder_left_pos, shoulder_right_pos, shoulder_left_vel_ref, shoulder_right_vel_ref,
// controller_status.
std::string FormatRampCsv(const RampSeries& series);

}  // namespace cml::sim
