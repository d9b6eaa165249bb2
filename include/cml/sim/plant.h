// A MuJoCo plant described by data: an MJCF model plus a plant file (format "cml-plant",
// docs/file-formats.md "Plant JSON") naming its states, actions, inner-loop LQR, start pose,
// failure conditions and environment knobs.
//
// Model/data split, as MuJoCo's mjModel/mjData:
// - Plant is loaded and validated once (every name resolved, the inner-loop LQR variants
//   designed by linearizing with mjd_transitionFD) and is constant afterwards; copies share it.
// - PlantRun is one run: its own mjModel copy (the knobs live there) and mjData, the sensor
//   model's memory, the inner loop's references and integrals. One run per thread.
//
// Timing: one Step() is one action period. With an inner loop, each action period is a
// whole number of inner-loop periods and each of those a whole number of physics steps;
// the state is sensed at every inner-loop tick (without one, once per action period), the
// LQR runs on the sensed state, and physics failures (MuJoCo warnings and errors, non-finite
// qpos/qvel/act, floor contacts) are checked after every physics step, state failures
// (non-finite, safe bounds, tilt) after every sensing.
//
// Errors: bad files, names and designs throw cml::Error while loading; a failure during a
// run is a PlantStatus, after which Step() does nothing. Step() allocates nothing.
#pragma once

#include <Eigen/Dense>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "cml/forward_model.h"
#include "cml/sim/lqr.h"
#include "cml/sim/plant_spec.h"

struct mjModel_;
struct mjData_;

namespace cml::sim {

enum class PlantStatus {
  kOk,
  kUnsafeState,   // a state outside its safe bounds
  kTilted,        // the failure body tilted beyond failure.tilt.max_rad
  kFloorContact,  // a watched geom touches the floor
  kDiverged,      // non-finite state, a MuJoCo warning or a MuJoCo error
};
// "ok", "unsafe_state", "tilted", "floor_contact", "diverged".
std::string_view StatusName(PlantStatus status);

// Joint values over the plant's start pose, as in the file's "start.joints": a joint's
// value (hinge, slide) or one component (free: x y z qw qx qy qz or yaw pitch roll; ball: qw
// qx qy qz or yaw pitch roll). An orientation given here replaces the start's for that joint.
struct PlantPose {
  struct Value {
    std::string joint, component;
    double value = 0.0;
  };
  std::vector<Value> joints;

  PlantPose& Set(std::string joint, double value) { return Set(std::move(joint), "", value); }
  PlantPose& Set(std::string joint, std::string component, double value) {
    joints.push_back({std::move(joint), std::move(component), value});
    return *this;
  }
};

// One inner-loop LQR variant as designed at load.
struct InnerLoopDesign {
  std::string name;
  std::vector<std::string> states;     // in design order: the fed-back ones, then integrals
  std::vector<std::string> actuators;  // u, in this order
  Eigen::MatrixXd a, b;                // reduced discrete model at the inner-loop rate
  Eigen::MatrixXd q, r;                // weights
  LqrDesign lqr;                       // u = u0 - K (x - x_ref)
  Eigen::VectorXd control_offset;      // u0
  // With control_offset "inverse_dynamics": the norm of the generalized force (N, N m) that u0
  // leaves unbalanced at the linearization pose (0 where the actuators can hold it).
  double control_offset_residual = 0.0;
};

namespace detail {
struct PlantModel;
}

class Plant {
 public:
  // Reads the plant file and its MJCF, resolves every name, settles the start pose and
  // designs the inner loop. Throws cml::Error naming the file and the JSON path.
  explicit Plant(const std::string& plant_file);
  // The same from a parsed spec (spec.source names it in messages).
  explicit Plant(PlantSpec spec);

  const PlantSpec& spec() const;
  const std::string& source() const;
  const std::vector<std::string>& state_names() const;
  const std::vector<std::string>& action_names() const;
  const std::vector<ActionKind>& action_kinds() const;
  const Eigen::VectorXd& action_min() const;
  const Eigen::VectorXd& action_max() const;
  const std::vector<std::string>& knob_names() const;
  // The file's targets, in its order (their default positions: spec().targets).
  const std::vector<std::string>& target_names() const;
  // Index of a state or action by name; throws cml::Error listing the names.
  int state_index(std::string_view name) const;
  int action_index(std::string_view name) const;

  // Inner-loop variants (empty without an inner loop).
  const std::vector<InnerLoopDesign>& inner_loop() const;
  double timestep_s() const;
  double action_period_s() const;
  double sense_period_s() const;  // the inner-loop period, or the action period
  int physics_steps_per_sense() const;
  int senses_per_action() const;

  // The model as loaded (timestep and solver settings of the plant file applied).
  const mjModel_* model() const;
  // qpos of the start pose (settled), nq.
  const Eigen::VectorXd& start_qpos() const;

 private:
  friend class PlantRun;
  std::shared_ptr<const detail::PlantModel> model_;
};

class PlantRun {
 public:
  // Copies the plant's mjModel, makes the data and resets to the start pose.
  explicit PlantRun(const Plant& plant);
  ~PlantRun();
  PlantRun(const PlantRun&) = delete;
  PlantRun& operator=(const PlantRun&) = delete;
  PlantRun(PlantRun&&) noexcept;
  PlantRun& operator=(PlantRun&&) noexcept;

  // At rest in the start pose with the given joint values over it: time 0, status ok,
  // actions at their hold values (0 clamped into the range), the sensor model and the noise
  // generator restarted, held inner-loop references taken now, integrals at 0. Knobs and the
  // inner-loop variant keep their values. Throws cml::Error for an unknown joint or component, a
  // value outside a limited joint's range, or a pose whose state is already a failure.
  void Reset(const PlantPose& pose = {});

  // One action period with the action vector (plant action order, clamped into the ranges
  // and rate limits; a non-finite entry holds every action). Returns status().
  PlantStatus Step(const Eigen::Ref<const Eigen::VectorXd>& action);

  // Becomes a copy of other's whole state: MuJoCo's data (mj_copyData: time, qpos, qvel, act,
  // warm start, controls, warnings), the model's fields the knobs set, and the plant layer's
  // own (the sensed state, the applied actions, the servo targets the velocity references
  // integrate, the inner loop's variant, references and integrals, knobs, targets, unwrapped
  // headings, the sensor model's memory and noise generator, the status). Stepped with the
  // same actions, the copy follows other bit for bit. Allocates nothing (the model is copied
  // only when other's knobs were set since this run last took them). Throws cml::Error for a
  // run of another plant (not a copy of the same Plant).
  void CopyStateFrom(const PlantRun& other);

  // The sensed state after the last Reset()/Step(), in the plant's state order.
  const Eigen::VectorXd& state() const;
  double state(std::string_view name) const;  // throws cml::Error for an unknown name
  // The action applied in the last Step() (after clamping).
  const Eigen::VectorXd& action() const;
  // The inner loop's last controls (its actuators' order), after clamping to ctrlrange.
  const Eigen::VectorXd& inner_loop_controls() const;

  PlantStatus status() const;
  const std::string& status_message() const;  // "" while ok
  double time_s() const;

  // Environment knobs by name (docs/file-formats.md): friction coefficient, mass scale,
  // gravity magnitude, slope in degrees, actuator strength scale, an impulse (N s: setting it
  // starts a push of the knob's duration now, 0 ends one; Reset() ends it, CopyStateFrom
  // copies it). They act from the next physics step; Reset() keeps their values. Throws
  // cml::Error for an unknown name or a bad value. An impulse allocates nothing.
  void SetKnob(std::string_view name, double value);
  double knob(std::string_view name) const;

  // Targets by name (docs/file-formats.md, "Targets"): a world point (m) that point_position
  // states with that "target" are measured from. A run starts with the file's positions;
  // Reset() keeps them, as knobs. The target's states in state() change at once (along the
  // axes they were last sensed along; the next sensing reads them afresh). No allocation.
  // Throws cml::Error for an unknown name (listing the targets) or a non-finite position.
  void SetTarget(std::string_view name, const Eigen::Vector3d& position);
  const Eigen::Vector3d& target(std::string_view name) const;

  // Switches the inner-loop variant; held references are taken now, integrals restart.
  void SetVariant(std::string_view name);
  const std::string& variant() const;

  const Plant& plant() const;
  // This run's MuJoCo model and data (for rendering and inspection; do not modify).
  const mjModel_* model() const;
  mjData_* data() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cml::sim
