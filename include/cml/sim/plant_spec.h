// The plant file as parsed (format "cml-plant", version 1; docs/file-formats.md, "Plant
// JSON"): what a plant names in its MJCF model, before the names are checked against it.
// ReadPlantFile checks the file's own shape (fields, types, ranges); cml::sim::Plant then
// resolves every name against the MJCF and designs the inner loop. Each item keeps its JSON
// path (`states[3]`) so that both stages name the field in their errors.
#pragma once

#include <Eigen/Dense>
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "cml/forward_model.h"

namespace cml::sim {

inline constexpr const char* kPlantFormat = "cml-plant";
inline constexpr int kPlantVersion = 1;

// What a state reads from the simulation.
enum class StateType {
  kJointPosition,  // qpos of a hinge or slide, or one component of a free or ball joint
  kJointVelocity,  // qvel of a hinge or slide, or one dof of a free or ball joint
  kPointPosition,  // a point of a site, body or geom (or its offset from a target) along an
                   // axis of a frame
  kPointVelocity,  // that point's linear velocity along the axis
  kSensor,         // one component of an MJCF sensor
  kTilt,           // pitch or roll of a body from the gravity vertical
  kHeading,        // yaw of a body about the gravity vertical (wrapped, or unwrapped)
  kActivation,     // an actuator's activation (act), e.g. a muscle's
};

// The axes of a point state's frame body: the body's own, or its heading's (x the body's x
// axis projected on the plane normal to gravity, z against gravity, y = z cross x), which
// turn with the body's yaw but not with its pitch or roll.
enum class FrameAxes { kBody, kHeading };
// "joint_position", "joint_velocity", "point_position", "point_velocity", "sensor", "tilt",
// "heading", "activation".
const char* ToString(StateType type);

struct StateSpec {
  std::string name;
  std::string path;  // JSON path of the item, "states[3]"
  StateType type = StateType::kJointPosition;
  // Joint states: the joint, and for free and ball joints the component (qpos: x y z qw qx
  // qy qz, ball qw qx qy qz; qvel: x y z rx ry rz, ball rx ry rz).
  std::string joint, component;
  // Point states: "site", "body" or "geom" and its name; an offset in that object's frame;
  // the unit axis along which the value is read; the frame's body ("" is the world), its
  // axes, and the JSON path of its name ("" : path + ".frame"); for point_position, a target
  // (a name in PlantSpec::targets, "" : none) the value is measured from instead of the
  // frame's origin.
  std::string object_type, object;
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis = Eigen::Vector3d::UnitX();
  std::string frame;
  FrameAxes frame_axes = FrameAxes::kBody;
  std::string frame_path;
  std::string target;
  // Sensor states: the sensor and its component (0-based).
  std::string sensor;
  int sensor_component = 0;
  // Tilt and heading: the body; tilt's angle is "pitch" or "roll". An unwrapped heading
  // accumulates the heading's change across sensings (from its wrapped value at a reset)
  // instead of wrapping at +-pi.
  std::string body, angle;
  bool unwrap = false;
  // Activation: the actuator.
  std::string actuator;
  // Sensor model: encoder counts per revolution (0: none; joint states of hinges only; a
  // velocity becomes the difference of successive counts over the sensing period), then
  // Gaussian noise of this standard deviation (0: none).
  int encoder_counts_per_rev = 0;
  double noise_sd = 0.0;
  // Safe bounds [min, max] (infinite: none), used by the failure conditions.
  double safe_min = -std::numeric_limits<double>::infinity();
  double safe_max = std::numeric_limits<double>::infinity();
};

// How an action reaches the simulation.
enum class ActionType {
  kControl,            // the control of one actuator
  kVelocityReference,  // integrated into position actuators' targets (and velocity controls)
  kSetpoint,           // shifts references of inner-loop LQR states
};
// "control", "velocity_reference", "setpoint".
const char* ToString(ActionType type);

struct SetpointSpec {
  std::string state;  // an inner-loop state (by its name in the variants)
  double gain = 1.0;  // reference shift per unit of action
};

struct ActionSpec {
  std::string name;
  std::string path;
  ActionType type = ActionType::kControl;
  ActionKind kind = ActionKind::kTorque;                      // the model file's action kind
  double min = 0.0, max = 0.0;                                // range; actions are clamped into it
  double max_rate = std::numeric_limits<double>::infinity();  // per second
  std::string actuator;                                       // control
  std::vector<std::string> targets;             // velocity reference: position actuators
  std::vector<std::string> velocity_actuators;  // velocity reference: their control = action
  std::vector<SetpointSpec> setpoints;          // setpoint
};

// One joint value of a pose: the joint, the component ("" for hinges and slides; x y z qw qx
// qy qz or yaw pitch roll for free joints, qw qx qy qz or yaw pitch roll for ball joints).
struct JointValueSpec {
  std::string joint, component;
  double value = 0.0;
  std::string path;
};

struct PoseSpec {
  std::string keyframe;  // "" : the model's qpos0
  std::vector<JointValueSpec> joints;
};

// Start pose settle of one position component (e.g. a free joint's height on soft contacts):
// "drop" lets it go for a while, everything else held at the pose, and keeps its final value;
// "inverse_dynamics" searches [search_min, search_max] for the value at which the pose at rest
// needs no force on that coordinate (MuJoCo's LQR tutorial).
struct SettleSpec {
  bool enabled = false;
  std::string joint, component;
  bool inverse_dynamics = false;
  double seconds = 0.0;                       // drop
  double search_min = 0.0, search_max = 0.0;  // inverse_dynamics
  std::string path;
};

// A coordinate of the linearized model x = [dq (nv); qvel (nv); act (na)]: a dof of a joint,
// its position deviation or its velocity; value is the coefficient in a lift.
struct CoordinateSpec {
  std::string joint, component;
  bool velocity = false;
  double value = 1.0;
  std::string path;
};

struct LqrStateSpec {
  std::string name;
  std::string path;
  // Fed back from this plant state, minus the reference; or, when integral_of names another
  // LQR state, the running integral of that state's error (placed after the others).
  std::string state, integral_of;
  CoordinateSpec coordinate;         // the row of the reduction C (and the lift's unit entry)
  std::vector<CoordinateSpec> lift;  // further entries of its column of the lift L
  bool hold = false;                 // reference: the state's value at Reset/variant switch
  double reference = 0.0;            // reference otherwise
  double weight = 0.0;               // Q diagonal (from "weight", or 1/excursion^2)
};

struct LqrVariantSpec {
  std::string name;
  std::string path;
  std::vector<LqrStateSpec> states;
  Eigen::VectorXd input_weights;  // R diagonal, one per inner-loop actuator
  Eigen::MatrixXd q, r;           // full matrices; empty: the diagonals
};

struct InnerLoopSpec {
  bool enabled = false;
  double rate_hz = 0.0;
  std::vector<std::string> actuators;
  PoseSpec linearization;                // joint values over the start pose (keyframe unused)
  double epsilon = 1e-6;                 // mjd_transitionFD step (centered)
  bool inverse_dynamics_offset = false;  // u0 holding the pose; else u0 = 0
  std::string initial_variant;
  std::vector<LqrVariantSpec> variants;
  std::string path;
};

struct TiltFailureSpec {
  std::string body;
  double max_rad = 0.0;  // 0: off
};

struct FloorContactSpec {
  std::string floor;                // "" : off
  std::vector<std::string> geoms;   // these geoms touching the floor fail
  std::vector<std::string> except;  // or: every geom but those of these bodies fails
  std::string path;
};

struct FailureSpec {
  TiltFailureSpec tilt;
  FloorContactSpec floor_contact;
  bool safe_bounds = true;  // states outside their safe bounds
  bool warnings = true;     // MuJoCo warnings (non-finite state always fails)
  std::string path;
};

enum class KnobType {
  kFriction,
  kMassScale,
  kPayload,
  kGravity,
  kSlope,
  kActuatorStrength,
  kImpulse
};
// "friction", "mass_scale", "payload", "gravity", "slope", "actuator_strength", "impulse".
const char* ToString(KnobType type);

struct KnobSpec {
  std::string name;
  std::string path;
  KnobType type = KnobType::kFriction;
  std::vector<std::string> names;  // geoms, bodies or actuators (empty: all, where allowed)
  // payload: where on its body the point mass rides (body frame, m); unset: at the body's
  // centre of mass (it then changes the mass only, not the centre of mass or the inertia)
  bool has_at = false;
  Eigen::Vector3d at = Eigen::Vector3d::Zero();
  // impulse: the push's world direction (any length but 0) and how long it lasts (s)
  Eigen::Vector3d direction = Eigen::Vector3d::Zero();
  double duration_s = 0.1;
};

struct ExplorationActionSpec {
  std::string action;
  double min = 0.0, max = 0.0;
  int min_hold_steps = 1, max_hold_steps = 1;
  // Optional "position": the state the action moves and the box it keeps it in (empty state:
  // none). A reference that would carry the state out of the box within one action period is
  // cut to reach its edge.
  std::string position_state;
  double position_min = 0.0, position_max = 0.0;
  std::string path;
};

// Optional "safety": while |state| > max_abs, every explored action with a position drives it
// back to the middle of its box at return_gain (1/s); the others hold.
struct ExplorationSafetySpec {
  std::string state;  // empty: no safety monitor
  double max_abs = 0.0, return_gain = 0.0;
  std::string path;
};

struct ExplorationSpec {
  bool enabled = false;
  std::vector<ExplorationActionSpec> actions;
  ExplorationSafetySpec safety;
  std::string path;
};

// A named point in the world that point_position states may be measured from; a run moves
// it with PlantRun::SetTarget.
struct TargetSpec {
  std::string name;
  std::string path;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // world frame, m: the default
};

struct PerturbationSpec {
  std::string body;
  double time_s = 0.0, duration_s = 0.0;
  Eigen::Vector3d force = Eigen::Vector3d::Zero(), torque = Eigen::Vector3d::Zero();
  std::string path;
};

struct PlantSpec {
  std::string source;          // the plant file, for messages
  std::string model_path;      // the MJCF, resolved against the plant file's folder
  std::string model_xml;       // the MJCF text itself, when not read from model_path (built in)
  double timestep_s = 0.0;     // 0: the MJCF's
  int noslip_iterations = -1;  // -1: the MJCF's
  double action_rate_hz = 0.0;
  std::uint64_t noise_seed = 0;
  std::vector<StateSpec> states;
  std::vector<ActionSpec> actions;
  std::vector<TargetSpec> targets;
  InnerLoopSpec inner_loop;
  PoseSpec start;
  SettleSpec settle;
  FailureSpec failure;
  std::vector<KnobSpec> knobs;
  ExplorationSpec exploration;
  std::vector<PerturbationSpec> perturbations;
};

// Parses plant JSON text; source names it in messages and its folder resolves "model".
// Throws cml::Error naming the source and the JSON path.
PlantSpec ParsePlantJson(std::string_view text, const std::string& source);
// Reads and parses a plant file. Throws cml::Error.
PlantSpec ReadPlantFile(const std::string& path);

}  // namespace cml::sim
