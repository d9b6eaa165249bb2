// cml::sim::Plant: a plant file's names resolved against its MJCF, the start pose settled,
// the inner-loop LQR designed; PlantRun: one run on its own mjModel copy and mjData.
#include "cml/sim/plant.h"

#include <mujoco/mujoco.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <utility>

#include "cml/error.h"
#include "cml/names.h"
#include "mujoco_errors.h"

namespace cml::sim {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Revisions of runs' models: 0 as loaded, a new number at every knob set in any run, so that
// two runs with the same revision have the same model.
std::atomic<std::uint64_t> g_model_revisions{0};
// Relative mismatch allowed when checking that one period is a whole number of another.
constexpr double kRateDivisionTolerance = 1e-9;
// Most physics steps in one period, or in a settle (a bound against absurd rates).
constexpr double kMaxSteps = 1e7;
// Names listed in a message before it says how many more there are.
constexpr std::size_t kListedNames = 40;
// Capacity of a status message (a Step() writes it without allocating).
constexpr std::size_t kMessageChars = 512;

using RowMajorMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// MuJoCo's load error on one line: its non-empty lines joined by "; ".
std::string OneLine(const std::string& text) {
  std::string out, line;
  std::istringstream lines(text);
  while (std::getline(lines, line)) {
    while (!line.empty() && std::isspace(static_cast<unsigned char>(line.back()))) line.pop_back();
    if (line.empty()) continue;
    if (!out.empty()) out += out.back() == ':' ? " " : "; ";
    out += line;
  }
  return out;
}

// A file name quoted whole.
std::string QuotedPath(const std::string& path) { return "'" + Printable(path, 0) + "'"; }

std::string Text(double v) {
  std::ostringstream os;
  os.precision(10);
  os << v;
  return os.str();
}

// Whole number of `small` periods in `large`; throws naming the field when it does not divide.
int WholeRatio(double large, double small, const std::string& what) {
  const double ratio = large / small;
  const double rounded = std::round(ratio);
  if (rounded < 1.0 || std::abs(ratio - rounded) > kRateDivisionTolerance * ratio) {
    throw Error(what + ": expected a whole multiple, got a ratio of " + Text(ratio) +
                "; choose rates so that each period divides the next");
  }
  if (rounded > kMaxSteps) {
    throw Error(what + ": a ratio of " + Text(ratio) + " is more than " + Text(kMaxSteps));
  }
  return static_cast<int>(rounded);
}

// Component names of a joint's qpos, its dofs, and its pose values.
const std::vector<std::string>& QposComponents(int type) {
  static const std::vector<std::string> free = {"x", "y", "z", "qw", "qx", "qy", "qz"};
  static const std::vector<std::string> ball = {"qw", "qx", "qy", "qz"};
  static const std::vector<std::string> none;
  return type == mjJNT_FREE ? free : type == mjJNT_BALL ? ball : none;
}
const std::vector<std::string>& DofComponents(int type) {
  static const std::vector<std::string> free = {"x", "y", "z", "rx", "ry", "rz"};
  static const std::vector<std::string> ball = {"rx", "ry", "rz"};
  static const std::vector<std::string> none;
  return type == mjJNT_FREE ? free : type == mjJNT_BALL ? ball : none;
}
const char* JointTypeName(int type) {
  switch (type) {
    case mjJNT_FREE:
      return "free";
    case mjJNT_BALL:
      return "ball";
    case mjJNT_SLIDE:
      return "slide";
    default:
      return "hinge";
  }
}

// Euler angles (z-y-x: yaw, then pitch, then roll) as a quaternion; exact for one angle.
void EulerToQuat(double yaw, double pitch, double roll, double q[4]) {
  const double cy = std::cos(0.5 * yaw), sy = std::sin(0.5 * yaw);
  const double cp = std::cos(0.5 * pitch), sp = std::sin(0.5 * pitch);
  const double cr = std::cos(0.5 * roll), sr = std::sin(0.5 * roll);
  q[0] = cr * cp * cy + sr * sp * sy;
  q[1] = sr * cp * cy - cr * sp * sy;
  q[2] = cr * sp * cy + sr * cp * sy;
  q[3] = cr * cp * sy - sr * sp * cy;
}

// The model's objects' names for messages; resolves names, naming the field and the known ones.
class Names {
 public:
  Names(const mjModel* m, const std::string& where) : m_(m), where_(where) {}

  [[noreturn]] void Fail(const std::string& path, const std::string& what) const {
    throw Error(where_ + ": " + path + ": " + what);
  }

  int Count(int type) const {
    switch (type) {
      case mjOBJ_BODY:
      case mjOBJ_XBODY:
        return m_->nbody;
      case mjOBJ_JOINT:
        return m_->njnt;
      case mjOBJ_GEOM:
        return m_->ngeom;
      case mjOBJ_SITE:
        return m_->nsite;
      case mjOBJ_ACTUATOR:
        return m_->nu;
      case mjOBJ_SENSOR:
        return m_->nsensor;
      case mjOBJ_KEY:
        return m_->nkey;
      default:
        return 0;
    }
  }

  std::string Known(int type) const {
    std::vector<std::string> names;
    int named = 0;
    for (int i = 0; i < Count(type); ++i) {
      const char* name = mj_id2name(m_, type, i);
      if (!name || !name[0]) continue;
      ++named;
      if (names.size() < kListedNames) names.push_back(name);
    }
    std::string list = JoinNames(names);
    if (named > static_cast<int>(names.size())) {
      list += ", ... (" + std::to_string(named) + " in all)";
    }
    return list;
  }

  int Id(int type, const std::string& name, const std::string& path) const {
    const int id = mj_name2id(m_, type, name.c_str());
    if (id < 0) {
      const char* kind = type == mjOBJ_XBODY ? "body" : mju_type2Str(type);
      Fail(path, std::string("the model has no ") + kind + " named " + Quoted(name) + "; its " +
                     kind + (std::string(kind) == "body" ? " names" : "s") + " are " + Known(type));
    }
    return id;
  }

  // Index of a component among the allowed ones; "" for joints without components.
  static int Component(const std::vector<std::string>& allowed, const std::string& component,
                       const std::string& joint_type, const std::string& path, const Names& names) {
    if (allowed.empty()) {
      if (!component.empty()) {
        names.Fail(path, "a " + joint_type + " joint has one value: leave out \"component\"");
      }
      return 0;
    }
    if (component.empty()) {
      names.Fail(path,
                 "a " + joint_type + " joint needs a \"component\": one of " + JoinNames(allowed));
    }
    for (std::size_t i = 0; i < allowed.size(); ++i) {
      if (allowed[i] == component) return static_cast<int>(i);
    }
    names.Fail(path, "a " + joint_type + " joint has no component " + Quoted(component) +
                         "; its components are " + JoinNames(allowed));
  }

 private:
  const mjModel* m_;
  const std::string& where_;
};

// Writes joint values into qpos (a pose over a base qpos), checking names and ranges.
void ApplyJointValues(const mjModel* m, const Names& names,
                      const std::vector<JointValueSpec>& values, double* qpos) {
  // Orientation components per joint, applied once all of that joint's values are read.
  struct Orientation {
    int joint = -1;
    bool quat = false, euler = false;
    double q[4] = {0, 0, 0, 0};
    double ypr[3] = {0, 0, 0};
    bool given[4] = {false, false, false, false};
    std::string path;
  };
  std::vector<Orientation> orientations;
  for (const JointValueSpec& v : values) {
    const int j = names.Id(mjOBJ_JOINT, v.joint, v.path);
    const int type = m->jnt_type[j];
    const int adr = m->jnt_qposadr[j];
    if (type == mjJNT_HINGE || type == mjJNT_SLIDE) {
      Names::Component({}, v.component, JointTypeName(type), v.path, names);
      if (m->jnt_limited[j] && !(v.value >= m->jnt_range[2 * std::ptrdiff_t{j}] &&
                                 v.value <= m->jnt_range[2 * std::ptrdiff_t{j} + 1])) {
        names.Fail(v.path, "value " + Text(v.value) + " outside the joint's range [" +
                               Text(m->jnt_range[2 * std::ptrdiff_t{j}]) + ", " +
                               Text(m->jnt_range[2 * std::ptrdiff_t{j} + 1]) + "]");
      }
      qpos[adr] = v.value;
      continue;
    }
    std::vector<std::string> allowed = QposComponents(type);
    for (const char* e : {"yaw", "pitch", "roll"}) allowed.push_back(e);
    const int c = Names::Component(allowed, v.component, JointTypeName(type), v.path, names);
    const int translations = type == mjJNT_FREE ? 3 : 0;
    if (c < translations) {
      qpos[adr + c] = v.value;
      continue;
    }
    auto it = std::find_if(orientations.begin(), orientations.end(),
                           [&](const Orientation& o) { return o.joint == j; });
    if (it == orientations.end()) {
      orientations.push_back({});
      it = orientations.end() - 1;
      it->joint = j;
      it->path = v.path;
    }
    const int quat_count = 4;
    if (c < translations + quat_count) {
      it->quat = true;
      it->q[c - translations] = v.value;
      it->given[c - translations] = true;
    } else {
      it->euler = true;
      it->ypr[c - translations - quat_count] = v.value;
    }
    if (it->quat && it->euler) {
      names.Fail(v.path, "give the orientation as qw qx qy qz or as yaw pitch roll, not both");
    }
  }
  for (Orientation& o : orientations) {
    double* q = qpos + m->jnt_qposadr[o.joint] + (m->jnt_type[o.joint] == mjJNT_FREE ? 3 : 0);
    if (o.euler) {
      EulerToQuat(o.ypr[0], o.ypr[1], o.ypr[2], q);
      continue;
    }
    if (!(o.given[0] && o.given[1] && o.given[2] && o.given[3])) {
      names.Fail(o.path, "a quaternion needs all of qw, qx, qy, qz");
    }
    const double norm =
        std::sqrt(o.q[0] * o.q[0] + o.q[1] * o.q[1] + o.q[2] * o.q[2] + o.q[3] * o.q[3]);
    if (!(norm > 0.0)) names.Fail(o.path, "the quaternion is zero");
    for (int i = 0; i < 4; ++i) q[i] = o.q[i] / norm;
  }
}

// A coordinate of the tangent state x = [dq; qvel; act] as an index into it.
int CoordinateIndex(const mjModel* m, const Names& names, const CoordinateSpec& c) {
  const int j = names.Id(mjOBJ_JOINT, c.joint, c.path + ".joint");
  const int type = m->jnt_type[j];
  const int k = Names::Component(DofComponents(type), c.component, JointTypeName(type),
                                 c.path + ".component", names);
  return (c.velocity ? m->nv : 0) + m->jnt_dofadr[j] + k;
}

}  // namespace

constexpr Named<PlantStatus> kPlantStatusNames[] = {
    {PlantStatus::kOk, "ok"},
    {PlantStatus::kUnsafeState, "unsafe_state"},
    {PlantStatus::kTilted, "tilted"},
    {PlantStatus::kFloorContact, "floor_contact"},
    {PlantStatus::kDiverged, "diverged"},
};

std::string_view StatusName(PlantStatus status) { return NameIn(kPlantStatusNames, status); }

namespace detail {

// A state resolved to model indices.
struct ResolvedState {
  StateType type = StateType::kJointPosition;
  int qpos = -1, dof = -1;                       // joint states (qpos also of an encoder's joint)
  int object_type = 0, object = -1, frame = -1;  // points (frame -1: the world)
  FrameAxes axes = FrameAxes::kBody;
  int target = -1;  // point positions: index into PlantModel::target_names, or -1
  Eigen::Vector3d offset = Eigen::Vector3d::Zero(), axis = Eigen::Vector3d::UnitX();
  int sensor = -1;     // sensordata address
  int body = -1;       // tilt and heading
  int quat_qpos = -1;  // the body's free-joint quaternion in qpos, or -1: xquat
  bool roll = false;
  bool unwrap = false;  // heading: accumulated across sensings
  int act = -1;
  double resolution = 0.0;  // encoder: rad per count (0: none)
  double noise_sd = 0.0;
  double safe_min = -kInf, safe_max = kInf;
};

// A position actuator a velocity reference drives.
struct Target {
  int actuator = -1, qpos = -1;
  double gear = 1.0, min = -kInf, max = kInf;
};

struct ResolvedAction {
  ActionType type = ActionType::kControl;
  double min = 0.0, max = 0.0, max_rate = kInf, hold = 0.0;
  int actuator = -1;
  std::vector<int> targets;  // indices into PlantModel::targets
  std::vector<int> velocity_actuators;
  std::vector<double> velocity_gears;
  struct Setpoint {
    int variant = 0, state = 0;
    double gain = 1.0;
  };
  std::vector<Setpoint> setpoints;
};

// One inner-loop state at run time: x_i = state - reference, or an integral of one.
struct Feed {
  int state = -1;        // plant state, or -1 for an integral
  int integral_of = -1;  // index in the variant's design order
  bool hold = false;
  double reference = 0.0;
};

struct Variant {
  InnerLoopDesign design;
  std::vector<Feed> feeds;  // design order
};

struct Knob {
  KnobType type = KnobType::kFriction;
  std::vector<int> ids;    // geoms, bodies or actuators
  std::vector<int> pairs;  // friction: explicit pairs with one of the geoms
  double value = 0.0;      // as loaded
  bool has_at = false;     // payload: a point off the body's centre of mass, body frame
  Eigen::Vector3d at = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction = Eigen::Vector3d::Zero();  // impulse: unit, world frame
  int steps = 1;                                        // impulse: the physics steps a push lasts
};

struct Perturbation {
  int body = -1;
  double start = 0.0, end = 0.0;
  double wrench[6] = {0, 0, 0, 0, 0, 0};
};

struct PlantModel {
  PlantSpec spec;
  std::string where;
  mjModel* m = nullptr;
  int run_noslip = 0;

  std::vector<std::string> state_names, action_names, knob_names, target_names;
  std::vector<ActionKind> action_kinds;
  std::vector<Eigen::Vector3d> target_defaults;  // world frame, per target
  Eigen::VectorXd action_min, action_max;
  std::vector<ResolvedState> states;
  std::vector<ResolvedAction> actions;
  std::vector<Target> targets;
  std::vector<Knob> knobs;
  std::vector<Perturbation> perturbations;
  bool has_impulse = false;  // an impulse knob: pushes are applied in every physics step
  bool need_kinematics = false, need_velocities = false, need_sensors = false;

  int physics_per_sense = 1, senses_per_action = 1;

  // Inner loop.
  bool inner = false;
  std::vector<int> inner_actuators;
  Eigen::VectorXd inner_min, inner_max, inner_offset;
  double inner_offset_residual = 0.0;
  std::vector<Variant> variants;
  int initial_variant = 0;
  std::vector<InnerLoopDesign> designs;

  // Failure conditions.
  int tilt_body = -1, tilt_quat_qpos = -1;
  double tilt_max = 0.0;
  int floor = -1;
  std::vector<char> floor_watched;  // per geom

  // Start pose.
  int keyframe = -1;
  Eigen::VectorXd start_qpos;

  ~PlantModel() {
    if (m) mj_deleteModel(m);
  }
};

}  // namespace detail

namespace {

using detail::PlantModel;

// The body's free-joint quaternion address in qpos (its orientation, read without
// recomputing kinematics, as MuJoCo's mj_kinematics takes it), or -1.
int FreeQuatAddress(const mjModel* m, int body) {
  if (m->body_jntnum[body] != 1) return -1;
  const int j = m->body_jntadr[body];
  return m->jnt_type[j] == mjJNT_FREE ? m->jnt_qposadr[j] + 3 : -1;
}

// Writes a pose and the controls it starts with into d (as a Reset does, without forward).
void WritePose(const PlantModel& pm, const mjModel* m, mjData* d, const Eigen::VectorXd& qpos,
               const Eigen::VectorXd& inner_controls) {
  if (pm.keyframe >= 0) {
    mj_resetDataKeyframe(m, d, pm.keyframe);
  } else {
    mj_resetData(m, d);
  }
  for (int i = 0; i < m->nq; ++i) d->qpos[i] = qpos[i];
  for (std::size_t i = 0; i < pm.inner_actuators.size(); ++i) {
    d->ctrl[pm.inner_actuators[i]] = inner_controls[static_cast<Eigen::Index>(i)];
  }
  for (const detail::Target& t : pm.targets) d->ctrl[t.actuator] = t.gear * qpos[t.qpos];
  for (const detail::ResolvedAction& a : pm.actions) {
    if (a.type == ActionType::kControl) d->ctrl[a.actuator] = a.hold;
    for (std::size_t k = 0; k < a.velocity_actuators.size(); ++k) {
      d->ctrl[a.velocity_actuators[k]] = a.velocity_gears[k] * a.hold;
    }
  }
}

void ResolveStates(PlantModel& pm, const Names& names) {
  const mjModel* m = pm.m;
  // Targets first: point states name them.
  for (const TargetSpec& t : pm.spec.targets) {
    pm.target_names.push_back(t.name);
    pm.target_defaults.push_back(t.position);
  }
  for (const StateSpec& s : pm.spec.states) {
    detail::ResolvedState r;
    r.type = s.type;
    r.noise_sd = s.noise_sd;
    r.safe_min = s.safe_min;
    r.safe_max = s.safe_max;
    switch (s.type) {
      case StateType::kJointPosition:
      case StateType::kJointVelocity: {
        const int j = names.Id(mjOBJ_JOINT, s.joint, s.path + ".joint");
        const int type = m->jnt_type[j];
        const bool position = s.type == StateType::kJointPosition;
        const int c =
            Names::Component(position ? QposComponents(type) : DofComponents(type), s.component,
                             JointTypeName(type), s.path + ".component", names);
        r.qpos = m->jnt_qposadr[j] + (position ? c : 0);
        r.dof = m->jnt_dofadr[j] + c;
        if (s.encoder_counts_per_rev > 0) {
          if (type != mjJNT_HINGE) {
            names.Fail(s.path + ".sensor_model.encoder_counts_per_rev",
                       "an encoder counts revolutions of a hinge; joint " + Quoted(s.joint) +
                           " is a " + JointTypeName(type) + " joint");
          }
          r.qpos = m->jnt_qposadr[j];
          r.resolution = 2.0 * std::numbers::pi / s.encoder_counts_per_rev;
        }
        break;
      }
      case StateType::kPointPosition:
      case StateType::kPointVelocity: {
        const int type = s.object_type == "site"   ? mjOBJ_SITE
                         : s.object_type == "geom" ? mjOBJ_GEOM
                                                   : mjOBJ_XBODY;
        r.object_type = type;
        r.object = names.Id(type, s.object, s.path + "." + s.object_type);
        r.offset = s.offset;
        r.axis = s.axis;
        r.axes = s.frame_axes;
        if (!s.frame.empty()) {
          r.frame = names.Id(mjOBJ_XBODY, s.frame,
                             s.frame_path.empty() ? s.path + ".frame" : s.frame_path);
        } else if (s.frame_axes == FrameAxes::kHeading) {
          names.Fail(s.path + ".frame", "heading axes need a body (\"body\")");
        }
        if (!s.target.empty()) {
          const auto it = std::find(pm.target_names.begin(), pm.target_names.end(), s.target);
          if (it == pm.target_names.end()) {
            names.Fail(
                s.path + ".target",
                "no target named " + Quoted(s.target) +
                    (pm.target_names.empty() ? "; the plant file has no targets (\"targets\")"
                                             : "; the targets are " + JoinNames(pm.target_names)));
          }
          r.target = static_cast<int>(it - pm.target_names.begin());
        }
        pm.need_kinematics = true;
        pm.need_velocities = pm.need_velocities || s.type == StateType::kPointVelocity;
        break;
      }
      case StateType::kSensor: {
        const int id = names.Id(mjOBJ_SENSOR, s.sensor, s.path + ".sensor");
        if (s.sensor_component >= m->sensor_dim[id]) {
          names.Fail(s.path + ".component",
                     "sensor " + Quoted(s.sensor) + " has " + std::to_string(m->sensor_dim[id]) +
                         " components (0 to " + std::to_string(m->sensor_dim[id] - 1) + ")");
        }
        r.sensor = m->sensor_adr[id] + s.sensor_component;
        pm.need_sensors = true;
        break;
      }
      case StateType::kTilt:
      case StateType::kHeading: {
        r.body = names.Id(mjOBJ_XBODY, s.body, s.path + ".body");
        if (r.body == 0) names.Fail(s.path + ".body", "the world body does not tilt");
        r.quat_qpos = FreeQuatAddress(m, r.body);
        r.roll = s.angle == "roll";
        r.unwrap = s.unwrap;
        if (r.quat_qpos < 0) pm.need_kinematics = true;
        break;
      }
      case StateType::kActivation: {
        const int id = names.Id(mjOBJ_ACTUATOR, s.actuator, s.path + ".actuator");
        if (m->actuator_dyntype[id] == mjDYN_NONE) {
          names.Fail(s.path + ".actuator", "actuator " + Quoted(s.actuator) +
                                               " has no activation (no dynamics, dyntype none)");
        }
        // Actuators with activation come last; act holds one entry for each (MuJoCo 2.2).
        r.act = id - (m->nu - m->na);
        break;
      }
    }
    pm.states.push_back(r);
    pm.state_names.push_back(s.name);
  }
}

// The joint an actuator drives (hinge or slide through a joint transmission), or a failure.
int ActuatorJoint(const mjModel* m, const Names& names, int actuator, const std::string& path,
                  const char* role) {
  const int j = m->actuator_trnid[2 * std::ptrdiff_t{actuator}];
  if (m->actuator_trntype[actuator] != mjTRN_JOINT ||
      (m->jnt_type[j] != mjJNT_HINGE && m->jnt_type[j] != mjJNT_SLIDE)) {
    names.Fail(path, std::string(role) + " must drive a hinge or slide joint directly");
  }
  return j;
}

void CheckInsideControlRange(const mjModel* m, const Names& names, int actuator, double min,
                             double max, const std::string& path, const std::string& what) {
  if (!m->actuator_ctrllimited[actuator]) return;
  const double lo = m->actuator_ctrlrange[2 * std::ptrdiff_t{actuator}],
               hi = m->actuator_ctrlrange[2 * actuator + 1];
  if (min < lo || max > hi) {
    names.Fail(path, what + " [" + Text(min) + ", " + Text(max) + "] is outside actuator " +
                         Quoted(mj_id2name(m, mjOBJ_ACTUATOR, actuator)) + "'s ctrlrange [" +
                         Text(lo) + ", " + Text(hi) + "]");
  }
}

void ResolveActions(PlantModel& pm, const Names& names) {
  const mjModel* m = pm.m;
  std::vector<int> driven(m->nu, -1);  // which action drives each actuator
  const auto claim = [&](int actuator, int action, const std::string& path) {
    if (driven[actuator] >= 0) {
      names.Fail(path, "actuator " + Quoted(mj_id2name(m, mjOBJ_ACTUATOR, actuator)) +
                           " is already driven by " + pm.spec.actions[driven[actuator]].path);
    }
    driven[actuator] = action;
  };
  pm.action_min.resize(static_cast<Eigen::Index>(pm.spec.actions.size()));
  pm.action_max.resize(pm.action_min.size());
  for (std::size_t i = 0; i < pm.spec.actions.size(); ++i) {
    const ActionSpec& a = pm.spec.actions[i];
    detail::ResolvedAction r;
    r.type = a.type;
    r.min = a.min;
    r.max = a.max;
    r.max_rate = a.max_rate;
    r.hold = std::clamp(0.0, a.min, a.max);
    const int index = static_cast<int>(i);
    if (a.type == ActionType::kControl) {
      r.actuator = names.Id(mjOBJ_ACTUATOR, a.actuator, a.path + ".actuator");
      claim(r.actuator, index, a.path + ".actuator");
      CheckInsideControlRange(m, names, r.actuator, a.min, a.max, a.path + ".range",
                              "the action range");
    } else if (a.type == ActionType::kVelocityReference) {
      for (std::size_t k = 0; k < a.targets.size(); ++k) {
        const std::string at = a.path + ".targets[" + std::to_string(k) + "]";
        detail::Target t;
        t.actuator = names.Id(mjOBJ_ACTUATOR, a.targets[k], at);
        claim(t.actuator, index, at);
        const int j = ActuatorJoint(m, names, t.actuator, at, "a target actuator");
        // A position servo: force = kp (ctrl - length), a fixed gain and a stiffness on the
        // length in the affine bias.
        if (m->actuator_gaintype[t.actuator] != mjGAIN_FIXED ||
            m->actuator_biastype[t.actuator] != mjBIAS_AFFINE ||
            !(m->actuator_biasprm[mjNBIAS * t.actuator + 1] < 0.0) ||
            m->actuator_dyntype[t.actuator] != mjDYN_NONE) {
          names.Fail(at, "actuator " + Quoted(a.targets[k]) +
                             " is not a position servo (<position>: fixed gain, affine bias with "
                             "a stiffness, no dynamics)");
        }
        t.qpos = m->jnt_qposadr[j];
        t.gear = m->actuator_gear[6 * std::ptrdiff_t{t.actuator}];
        // Targets stay inside the servo's ctrlrange, else the joint's range.
        if (m->actuator_ctrllimited[t.actuator]) {
          t.min = m->actuator_ctrlrange[2 * std::ptrdiff_t{t.actuator}];
          t.max = m->actuator_ctrlrange[2 * t.actuator + 1];
        } else if (m->jnt_limited[j]) {
          t.min = t.gear * m->jnt_range[2 * std::ptrdiff_t{j}];
          t.max = t.gear * m->jnt_range[2 * j + 1];
          if (t.min > t.max) std::swap(t.min, t.max);
        }
        r.targets.push_back(static_cast<int>(pm.targets.size()));
        pm.targets.push_back(t);
      }
      for (std::size_t k = 0; k < a.velocity_actuators.size(); ++k) {
        const std::string at = a.path + ".velocity_actuators[" + std::to_string(k) + "]";
        const int id = names.Id(mjOBJ_ACTUATOR, a.velocity_actuators[k], at);
        claim(id, index, at);
        ActuatorJoint(m, names, id, at, "a velocity actuator");
        const double gear = m->actuator_gear[6 * std::ptrdiff_t{id}];
        CheckInsideControlRange(m, names, id, gear * a.min, gear * a.max, a.path + ".range",
                                "the action range (times the gear)");
        r.velocity_actuators.push_back(id);
        r.velocity_gears.push_back(gear);
      }
    }
    // Setpoints are resolved with the inner loop.
    pm.actions.push_back(r);
    pm.action_names.push_back(a.name);
    pm.action_kinds.push_back(a.kind);
    pm.action_min[index] = a.min;
    pm.action_max[index] = a.max;
  }
}

void ResolveFailure(PlantModel& pm, const Names& names) {
  const mjModel* m = pm.m;
  const FailureSpec& f = pm.spec.failure;
  if (!f.tilt.body.empty()) {
    pm.tilt_body = names.Id(mjOBJ_XBODY, f.tilt.body, f.path + ".tilt.body");
    pm.tilt_quat_qpos = FreeQuatAddress(m, pm.tilt_body);
    pm.tilt_max = f.tilt.max_rad;
    if (pm.tilt_quat_qpos < 0) pm.need_kinematics = true;
  }
  const FloorContactSpec& fc = f.floor_contact;
  if (!fc.floor.empty()) {
    pm.floor = names.Id(mjOBJ_GEOM, fc.floor, fc.path + ".floor");
    pm.floor_watched.assign(m->ngeom, 0);
    for (std::size_t i = 0; i < fc.geoms.size(); ++i) {
      pm.floor_watched[names.Id(mjOBJ_GEOM, fc.geoms[i],
                                fc.path + ".geoms[" + std::to_string(i) + "]")] = 1;
    }
    if (fc.geoms.empty()) {
      std::vector<char> allowed(m->nbody, 0);
      for (std::size_t i = 0; i < fc.except.size(); ++i) {
        allowed[names.Id(mjOBJ_XBODY, fc.except[i],
                         fc.path + ".except_bodies[" + std::to_string(i) + "]")] = 1;
      }
      for (int g = 0; g < m->ngeom; ++g) {
        pm.floor_watched[g] = g != pm.floor && !allowed[m->geom_bodyid[g]] ? 1 : 0;
      }
    }
  }
}

void ResolveKnobs(PlantModel& pm, const Names& names) {
  mjModel* m = pm.m;
  for (const KnobSpec& k : pm.spec.knobs) {
    detail::Knob r;
    r.type = k.type;
    const bool bodies = k.type == KnobType::kMassScale || k.type == KnobType::kPayload ||
                        k.type == KnobType::kImpulse;
    const int type = k.type == KnobType::kFriction ? mjOBJ_GEOM
                     : bodies                      ? mjOBJ_XBODY
                                                   : mjOBJ_ACTUATOR;
    const char* list = k.type == KnobType::kFriction ? ".geoms" : bodies ? ".bodies" : ".actuators";
    for (std::size_t i = 0; i < k.names.size(); ++i) {
      r.ids.push_back(names.Id(type, k.names[i], k.path + list + "[" + std::to_string(i) + "]"));
    }
    switch (k.type) {
      case KnobType::kFriction: {
        // Contacts of explicit pairs take pair_friction; other contacts take the friction of
        // the geom with the higher priority, so the named geoms are raised above all others.
        int top = 0;
        for (int g = 0; g < m->ngeom; ++g) top = std::max(top, m->geom_priority[g]);
        for (std::size_t i = 0; i < r.ids.size(); ++i) {
          const int g = r.ids[i];
          const bool collides = m->geom_contype[g] != 0 || m->geom_conaffinity[g] != 0;
          bool paired = false;
          for (int p = 0; p < m->npair; ++p) {
            if (m->pair_geom1[p] == g || m->pair_geom2[p] == g) {
              paired = true;
              if (std::find(r.pairs.begin(), r.pairs.end(), p) == r.pairs.end())
                r.pairs.push_back(p);
            }
          }
          if (!collides && !paired) {
            names.Fail(k.path + list + "[" + std::to_string(i) + "]",
                       "geom " + Quoted(k.names[i]) +
                           " takes part in no contact (contype and conaffinity 0, in no <pair>)");
          }
          if (collides) m->geom_priority[g] = top + 1;
        }
        r.value = r.pairs.empty() ? m->geom_friction[3 * std::ptrdiff_t{r.ids[0]}]
                                  : m->pair_friction[5 * std::ptrdiff_t{r.pairs[0]}];
        break;
      }
      case KnobType::kMassScale:
      case KnobType::kActuatorStrength:
        if (r.ids.empty()) {
          const int first = k.type == KnobType::kMassScale ? 1 : 0;
          const int count = k.type == KnobType::kMassScale ? m->nbody : m->nu;
          for (int i = first; i < count; ++i) r.ids.push_back(i);
        }
        r.value = 1.0;
        break;
      case KnobType::kPayload:
        if (r.ids[0] == 0) names.Fail(k.path + ".bodies[0]", "the world body carries no payload");
        // A point off the centre of mass moves the inertial frame; MuJoCo's diagonal-mass
        // shortcut for simple bodies assumes it stays.
        if (k.has_at && m->body_simple[r.ids[0]] != 0) {
          names.Fail(k.path + ".at", "body " + Quoted(k.names[0]) +
                                         " is simple to MuJoCo (a diagonal mass matrix): a payload "
                                         "off its centre of mass is not supported; omit \"at\"");
        }
        r.has_at = k.has_at;
        r.at = k.at;
        r.value = 0.0;
        break;
      case KnobType::kGravity:
        r.value = mju_norm3(m->opt.gravity);
        break;
      case KnobType::kSlope:
        r.value = 0.0;
        break;
      case KnobType::kImpulse:
        if (r.ids[0] == 0) names.Fail(k.path + ".bodies[0]", "the world body cannot be pushed");
        r.direction = k.direction.normalized();
        // A whole number of physics steps, at least one; the force makes the impulse exact.
        r.steps = std::max(1, static_cast<int>(std::lround(k.duration_s / m->opt.timestep)));
        r.value = 0.0;
        pm.has_impulse = true;
        break;
    }
    pm.knobs.push_back(r);
    pm.knob_names.push_back(k.name);
  }
}

void ResolvePerturbations(PlantModel& pm, const Names& names) {
  for (const PerturbationSpec& p : pm.spec.perturbations) {
    detail::Perturbation r;
    r.body = names.Id(mjOBJ_XBODY, p.body, p.path + ".body");
    r.start = p.time_s;
    r.end = p.time_s + p.duration_s;
    for (int i = 0; i < 3; ++i) {
      r.wrench[i] = p.force[i];
      r.wrench[3 + i] = p.torque[i];
    }
    pm.perturbations.push_back(r);
  }
}

// Settle: let one position component go for a while, everything else held at the pose.
void Settle(PlantModel& pm, const Names& names, mjData* d) {
  const mjModel* m = pm.m;
  const SettleSpec& s = pm.spec.settle;
  const int j = names.Id(mjOBJ_JOINT, s.joint, s.path + ".joint");
  const int type = m->jnt_type[j];
  int c = 0;
  if (type == mjJNT_FREE) {
    c = Names::Component({"x", "y", "z"}, s.component, "free", s.path + ".component", names);
  } else if (type == mjJNT_SLIDE) {
    Names::Component({}, s.component, "slide", s.path + ".component", names);
  } else {
    names.Fail(s.path + ".joint", "settling moves a free or slide joint; joint " + Quoted(s.joint) +
                                      " is a " + JointTypeName(type) + " joint");
  }
  const int qadr = m->jnt_qposadr[j] + c, dadr = m->jnt_dofadr[j] + c;
  const Eigen::VectorXd zero =
      Eigen::VectorXd::Zero(static_cast<Eigen::Index>(pm.inner_actuators.size()));
  Eigen::VectorXd qpos = pm.start_qpos;
  if (s.inverse_dynamics) {
    // The force on the coordinate that holds the pose at rest (qacc = 0), over what the
    // actuators apply; the settled value is where it vanishes.
    const auto residual = [&](double value) {
      qpos[qadr] = value;
      WritePose(pm, m, d, qpos, zero);
      CallMujoco(pm.where, "mj_forward", [&] { mj_forward(m, d); });
      const double actuated = d->qfrc_actuator[dadr];
      mju_zero(d->qacc, m->nv);
      CallMujoco(pm.where, "mj_inverse", [&] { mj_inverse(m, d); });
      return std::abs(d->qfrc_inverse[dadr] - actuated);
    };
    // A sweep for the best sample, then golden-section search between its neighbours.
    constexpr int kSamples = 1000;
    constexpr int kRefinements = 60;
    const double step = (s.search_max - s.search_min) / kSamples;
    int best = 0;
    double best_residual = kInf;
    for (int i = 0; i <= kSamples; ++i) {
      const double r = residual(s.search_min + i * step);
      if (r < best_residual) {
        best_residual = r;
        best = i;
      }
    }
    double lo = s.search_min + std::max(best - 1, 0) * step;
    double hi = s.search_min + std::min(best + 1, kSamples) * step;
    const double golden = 0.5 * (std::sqrt(5.0) - 1.0);
    for (int i = 0; i < kRefinements; ++i) {
      const double a = hi - golden * (hi - lo), b = lo + golden * (hi - lo);
      if (residual(a) < residual(b)) {
        hi = b;
      } else {
        lo = a;
      }
    }
    if (!std::isfinite(best_residual)) names.Fail(s.path, "the settle's residual is not finite");
    qpos[qadr] = 0.5 * (lo + hi);
    pm.start_qpos = qpos;
    return;
  }
  WritePose(pm, m, d, qpos, zero);
  if (s.seconds / m->opt.timestep > kMaxSteps) {
    names.Fail(s.path + ".seconds", "more than " + Text(kMaxSteps) + " physics steps");
  }
  const int steps = static_cast<int>(s.seconds / m->opt.timestep);
  for (int i = 0; i < steps; ++i) {
    CallMujoco(pm.where, "mj_step (settling the start pose)", [&] { mj_step(m, d); });
    const double value = d->qpos[qadr];
    const double rate = d->qvel[dadr];
    if (!std::isfinite(value)) names.Fail(s.path, "the settle diverged (non-finite position)");
    qpos[qadr] = value;
    WritePose(pm, m, d, qpos, zero);
    d->qvel[dadr] = rate;
  }
  pm.start_qpos = qpos;
}

// Ctrl of the inner-loop actuators that holds the pose (qacc = 0) by inverse dynamics,
// over what the other actuators already apply there.
Eigen::VectorXd InverseDynamicsOffset(PlantModel& pm, const Names& names, mjData* d,
                                      const Eigen::VectorXd& qpos) {
  const mjModel* m = pm.m;
  const int nv = m->nv;
  const Eigen::Index na = static_cast<Eigen::Index>(pm.inner_actuators.size());
  WritePose(pm, m, d, qpos, Eigen::VectorXd::Zero(na));
  CallMujoco(pm.where, "mj_forward", [&] { mj_forward(m, d); });
  const Eigen::VectorXd actuated = Eigen::Map<const Eigen::VectorXd>(d->qfrc_actuator, nv);
  mju_zero(d->qacc, nv);
  CallMujoco(pm.where, "mj_inverse", [&] { mj_inverse(m, d); });
  const Eigen::VectorXd needed = Eigen::Map<const Eigen::VectorXd>(d->qfrc_inverse, nv) - actuated -
                                 Eigen::Map<const Eigen::VectorXd>(d->qfrc_applied, nv);
  Eigen::MatrixXd moments(nv, na);
  for (Eigen::Index i = 0; i < na; ++i) {
    for (int k = 0; k < nv; ++k) moments(k, i) = d->actuator_moment[pm.inner_actuators[i] * nv + k];
  }
  const Eigen::VectorXd force = moments.colPivHouseholderQr().solve(needed);
  pm.inner_offset_residual = (moments * force - needed).norm();
  Eigen::VectorXd ctrl(na);
  for (Eigen::Index i = 0; i < na; ++i) {
    const int id = pm.inner_actuators[i];
    ctrl[i] = force[i] / m->actuator_gainprm[std::ptrdiff_t{id} * mjNGAIN];
    if (!std::isfinite(ctrl[i]) || ctrl[i] < pm.inner_min[i] || ctrl[i] > pm.inner_max[i]) {
      names.Fail(pm.spec.inner_loop.path + ".control_offset",
                 "holding the linearization pose needs ctrl " + Text(ctrl[i]) + " of actuator " +
                     Quoted(pm.spec.inner_loop.actuators[i]) + ", outside its ctrlrange");
    }
  }
  return ctrl;
}

// The inner loop: names, the linearization pose, the linearized model and every variant.
void DesignInnerLoop(PlantModel& pm, const Names& names, mjData* d) {
  mjModel* m = pm.m;
  const InnerLoopSpec& loop = pm.spec.inner_loop;
  const Eigen::Index nu = static_cast<Eigen::Index>(loop.actuators.size());

  // Linearization pose: the start pose with the loop's joint values over it.
  Eigen::VectorXd qpos = pm.start_qpos;
  ApplyJointValues(m, names, loop.linearization.joints, qpos.data());
  pm.inner_offset = loop.inverse_dynamics_offset ? InverseDynamicsOffset(pm, names, d, qpos)
                                                 : Eigen::VectorXd::Zero(nu);
  WritePose(pm, m, d, qpos, pm.inner_offset);
  CallMujoco(pm.where, "mj_forward", [&] { mj_forward(m, d); });

  // Per physics step x+ = A x + B u over x = [dq; qvel; act], without noslip (it spoils the
  // derivatives).
  const int nv = m->nv;
  const int nx = 2 * nv + m->na;
  RowMajorMatrix a(nx, nx), b(nx, m->nu);
  const int noslip = m->opt.noslip_iterations;
  m->opt.noslip_iterations = 0;
  CallMujoco(pm.where, "mjd_transitionFD", [&] {
    mjd_transitionFD(m, d, loop.epsilon, 1, a.data(), b.data(), nullptr, nullptr);
  });
  m->opt.noslip_iterations = noslip;
  if (!a.allFinite() || !b.allFinite()) {
    names.Fail(loop.path + ".linearization", "the linearization is not finite");
  }
  // Over one inner-loop period, the controls held (zero-order hold).
  Eigen::MatrixXd a_k = Eigen::MatrixXd::Identity(nx, nx);
  Eigen::MatrixXd sum = Eigen::MatrixXd::Zero(nx, nx);
  for (int i = 0; i < pm.physics_per_sense; ++i) {
    sum += a_k;
    a_k = a * a_k;
  }
  Eigen::MatrixXd b_inner(nx, nu);
  for (Eigen::Index i = 0; i < nu; ++i) b_inner.col(i) = b.col(pm.inner_actuators[i]);
  const Eigen::MatrixXd b_k = sum * b_inner;
  const double period = m->opt.timestep * pm.physics_per_sense;

  for (const LqrVariantSpec& v : loop.variants) {
    detail::Variant variant;
    InnerLoopDesign& design = variant.design;
    design.name = v.name;
    design.actuators = loop.actuators;
    design.control_offset = pm.inner_offset;
    design.control_offset_residual = pm.inner_offset_residual;
    // Design order: fed-back states in file order, then the integrals; file index of each.
    std::vector<int> order;
    for (std::size_t i = 0; i < v.states.size(); ++i) {
      if (v.states[i].integral_of.empty()) order.push_back(static_cast<int>(i));
    }
    const int n = static_cast<int>(order.size());
    for (std::size_t i = 0; i < v.states.size(); ++i) {
      if (!v.states[i].integral_of.empty()) order.push_back(static_cast<int>(i));
    }
    if (n == 0) names.Fail(v.path + ".states", "expected at least one fed-back state");
    // Reduction C (reads the state) and lift L (places a reduced state in the full one).
    Eigen::MatrixXd lift = Eigen::MatrixXd::Zero(nx, n);
    Eigen::MatrixXd read = Eigen::MatrixXd::Zero(n, nx);
    Eigen::VectorXd weights(static_cast<Eigen::Index>(order.size()));
    for (std::size_t col = 0; col < order.size(); ++col) {
      const LqrStateSpec& s = v.states[order[col]];
      design.states.push_back(s.name);
      weights[static_cast<Eigen::Index>(col)] = s.weight;
      detail::Feed feed;
      feed.hold = s.hold;
      feed.reference = s.reference;
      if (s.integral_of.empty()) {
        feed.state = -1;
        for (std::size_t k = 0; k < pm.state_names.size(); ++k) {
          if (pm.state_names[k] == s.state) feed.state = static_cast<int>(k);
        }
        if (feed.state < 0) {
          names.Fail(s.path + ".state", "no plant state named " + Quoted(s.state) +
                                            "; the states are " + JoinNames(pm.state_names));
        }
        const int row = CoordinateIndex(m, names, s.coordinate);
        lift(row, static_cast<Eigen::Index>(col)) = 1.0;
        read(static_cast<Eigen::Index>(col), row) = 1.0;
        for (const CoordinateSpec& extra : s.lift) {
          lift(CoordinateIndex(m, names, extra), static_cast<Eigen::Index>(col)) = extra.value;
        }
      } else {
        for (int k = 0; k < n; ++k) {
          if (v.states[order[k]].name == s.integral_of) feed.integral_of = k;
        }
        if (feed.integral_of < 0) {
          std::vector<std::string> fed;
          fed.reserve(n);
          for (int k = 0; k < n; ++k) fed.push_back(v.states[order[k]].name);
          names.Fail(s.path + ".integral_of", "no fed-back state named " + Quoted(s.integral_of) +
                                                  " in this variant; they are " + JoinNames(fed));
        }
      }
      variant.feeds.push_back(feed);
    }
    design.a = read * a_k * lift;
    design.b = read * b_k;
    // Integrals xi+ = xi + T x_i, appended after the reduced states.
    const int ni = static_cast<int>(order.size()) - n;
    if (ni > 0) {
      Eigen::MatrixXd a_aug = Eigen::MatrixXd::Zero(n + ni, n + ni);
      a_aug.topLeftCorner(n, n) = design.a;
      a_aug.bottomRightCorner(ni, ni).setIdentity();
      for (int k = 0; k < ni; ++k) a_aug(n + k, variant.feeds[n + k].integral_of) = period;
      Eigen::MatrixXd b_aug = Eigen::MatrixXd::Zero(n + ni, nu);
      b_aug.topRows(n) = design.b;
      design.a = a_aug;
      design.b = b_aug;
    }
    if (v.q.size() > 0) {
      // The full matrix is in file order; permute it to the design order.
      design.q.resize(n + ni, n + ni);
      for (std::size_t r = 0; r < order.size(); ++r) {
        for (std::size_t c = 0; c < order.size(); ++c) {
          design.q(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(c)) =
              v.q(order[r], order[c]);
        }
      }
    } else {
      design.q = weights.asDiagonal();
    }
    if (v.r.size() > 0) {
      design.r = v.r;
    } else {
      design.r = v.input_weights.asDiagonal();
    }
    try {
      design.lqr = DesignDiscreteLqr(design.a, design.b, design.q, design.r);
    } catch (const Error& e) {
      names.Fail(v.path, std::string("the LQR cannot be designed: ") + e.what());
    }
    pm.variants.push_back(std::move(variant));
    pm.designs.push_back(pm.variants.back().design);
  }
  for (std::size_t i = 0; i < loop.variants.size(); ++i) {
    if (loop.variants[i].name == loop.initial_variant) pm.initial_variant = static_cast<int>(i);
  }
}

void RequireStateName(const PlantModel& pm, const Names& names, const std::string& state,
                      const std::string& at) {
  if (std::find(pm.state_names.begin(), pm.state_names.end(), state) == pm.state_names.end()) {
    names.Fail(at,
               "no state named " + Quoted(state) + "; the states are " + JoinNames(pm.state_names));
  }
}

// Setpoint actions name inner-loop states; exploration names actions and states.
void ResolveReferences(PlantModel& pm, const Names& names) {
  for (std::size_t i = 0; i < pm.spec.actions.size(); ++i) {
    const ActionSpec& a = pm.spec.actions[i];
    for (std::size_t k = 0; k < a.setpoints.size(); ++k) {
      const std::string at = a.path + ".setpoints[" + std::to_string(k) + "].state";
      if (!pm.inner) names.Fail(at, "a setpoint needs an inner loop (\"inner_loop\")");
      bool found = false;
      std::vector<std::string> known;
      for (std::size_t v = 0; v < pm.variants.size(); ++v) {
        const InnerLoopDesign& design = pm.variants[v].design;
        for (std::size_t s = 0; s < design.states.size(); ++s) {
          if (pm.variants[v].feeds[s].state < 0) continue;
          if (std::find(known.begin(), known.end(), design.states[s]) == known.end()) {
            known.push_back(design.states[s]);
          }
          if (design.states[s] != a.setpoints[k].state) continue;
          found = true;
          pm.actions[i].setpoints.push_back(
              {static_cast<int>(v), static_cast<int>(s), a.setpoints[k].gain});
        }
      }
      if (!found) {
        names.Fail(at, "no fed-back inner-loop state named " + Quoted(a.setpoints[k].state) +
                           "; they are " + JoinNames(known));
      }
    }
  }
  const std::vector<ExplorationActionSpec>& explored = pm.spec.exploration.actions;
  for (const ExplorationActionSpec& e : explored) {
    for (const ExplorationActionSpec* other = explored.data(); other != &e; ++other) {
      if (other->action == e.action) {
        names.Fail(e.path + ".action",
                   "action " + Quoted(e.action) + " is explored twice (also " + other->path + ")");
      }
    }
    const auto it = std::find(pm.action_names.begin(), pm.action_names.end(), e.action);
    if (it == pm.action_names.end()) {
      names.Fail(e.path + ".action", "no action named " + Quoted(e.action) + "; the actions are " +
                                         JoinNames(pm.action_names));
    }
    // The explored range lies inside the action's own.
    const detail::ResolvedAction& a = pm.actions[it - pm.action_names.begin()];
    if (e.min < a.min || e.max > a.max) {
      names.Fail(e.path + ".range", "[" + Text(e.min) + ", " + Text(e.max) +
                                        "] is outside the range [" + Text(a.min) + ", " +
                                        Text(a.max) + "] of action " + Quoted(e.action));
    }
    // A position box is kept by cutting a rate: the action must be a velocity.
    if (!e.position_state.empty()) {
      RequireStateName(pm, names, e.position_state, e.path + ".position.state");
      if (pm.action_kinds[it - pm.action_names.begin()] != ActionKind::kVelocity) {
        names.Fail(e.path + ".position",
                   "action " + Quoted(e.action) +
                       " is not of kind \"velocity\"; a position box needs a rate to cut");
      }
    }
  }
  const ExplorationSafetySpec& safety = pm.spec.exploration.safety;
  if (!safety.state.empty()) RequireStateName(pm, names, safety.state, safety.path + ".state");
}

// Loads MJCF text through a MuJoCo virtual file system of one file.
void LoadXmlText(const std::string& where, const std::string& xml, char* error, int error_size,
                 mjModel*& m) {
  struct Vfs : mjVFS {
    Vfs() { mj_defaultVFS(this); }
    ~Vfs() { mj_deleteVFS(this); }
    Vfs(const Vfs&) = delete;
    Vfs& operator=(const Vfs&) = delete;
  };
  const auto vfs = std::make_unique<Vfs>();
  const char* name = "model.xml";
  if (mj_makeEmptyFileVFS(vfs.get(), name, static_cast<int>(xml.size())) != 0) {
    throw Error(where + ": model: cannot create the MuJoCo virtual file");
  }
  std::memcpy(vfs->filedata[vfs->nfile - 1], xml.data(), xml.size());
  CallMujoco(where, "mj_loadXML", [&] { m = mj_loadXML(name, vfs.get(), error, error_size); });
}

std::shared_ptr<const PlantModel> LoadPlant(PlantSpec spec) {
  InstallMujocoHandlers();
  auto pm = std::make_shared<PlantModel>();
  pm->spec = std::move(spec);
  pm->where = Where(pm->spec.source);
  const std::string& where = pm->where;

  // The MJCF, from its file (a missing file is said to be missing) or from its text.
  const std::string& path = pm->spec.model_path;
  const std::string& xml = pm->spec.model_xml;
  if (xml.empty() && ::access(path.c_str(), F_OK) != 0) {
    const int err = errno;
    const std::string message = where + ": model: cannot open the MJCF file " + QuotedPath(path) +
                                ": " + std::strerror(err);
    if (err == ENOENT) throw MissingFileError(message);
    throw Error(message);
  }
  char error[1024] = "";
  if (xml.empty()) {
    CallMujoco(where, "mj_loadXML",
               [&] { pm->m = mj_loadXML(path.c_str(), nullptr, error, sizeof(error)); });
  } else {
    LoadXmlText(where, xml, error, sizeof(error), pm->m);
  }
  if (!pm->m) {
    throw Error(where + ": model: cannot load the MJCF file " + QuotedPath(path) + ": " +
                (error[0] ? OneLine(error) : "unreadable file"));
  }
  mjModel* m = pm->m;
  if (pm->spec.timestep_s > 0.0) m->opt.timestep = pm->spec.timestep_s;
  pm->run_noslip =
      pm->spec.noslip_iterations >= 0 ? pm->spec.noslip_iterations : m->opt.noslip_iterations;
  const Names names(m, where);

  // Names, in the plant's orders.
  ResolveStates(*pm, names);
  ResolveActions(*pm, names);
  ResolveFailure(*pm, names);
  ResolveKnobs(*pm, names);
  ResolvePerturbations(*pm, names);

  // Rates: physics steps per sensing, sensings per action.
  const InnerLoopSpec& loop = pm->spec.inner_loop;
  pm->inner = loop.enabled;
  const double dt = m->opt.timestep;
  if (pm->inner) {
    pm->physics_per_sense = WholeRatio(1.0 / loop.rate_hz, dt,
                                       where +
                                           ": inner_loop.rate_hz: its period over the "
                                           "physics time step");
    pm->senses_per_action = WholeRatio(loop.rate_hz / pm->spec.action_rate_hz, 1.0,
                                       where +
                                           ": action_rate_hz: the action period over the "
                                           "inner-loop period");
    const Eigen::Index nu = static_cast<Eigen::Index>(loop.actuators.size());
    pm->inner_min = Eigen::VectorXd::Constant(nu, -kInf);
    pm->inner_max = Eigen::VectorXd::Constant(nu, kInf);
    std::vector<char> taken(m->nu, 0);
    for (const detail::ResolvedAction& a : pm->actions) {
      if (a.actuator >= 0) taken[a.actuator] = 1;
      for (int t : a.targets) taken[pm->targets[t].actuator] = 1;
      for (int v : a.velocity_actuators) taken[v] = 1;
    }
    for (Eigen::Index i = 0; i < nu; ++i) {
      const std::string at = loop.path + ".actuators[" + std::to_string(i) + "]";
      const int id = names.Id(mjOBJ_ACTUATOR, loop.actuators[i], at);
      if (taken[id]) names.Fail(at, "actuator " + Quoted(loop.actuators[i]) + " is driven twice");
      taken[id] = 1;
      if (m->actuator_dyntype[id] != mjDYN_NONE || m->actuator_gaintype[id] != mjGAIN_FIXED) {
        names.Fail(at, "an inner-loop actuator needs a fixed gain and no dynamics");
      }
      pm->inner_actuators.push_back(id);
      if (m->actuator_ctrllimited[id]) {
        pm->inner_min[i] = m->actuator_ctrlrange[2 * std::ptrdiff_t{id}];
        pm->inner_max[i] = m->actuator_ctrlrange[2 * std::ptrdiff_t{id} + 1];
      }
    }
  } else {
    pm->physics_per_sense =
        WholeRatio(1.0 / pm->spec.action_rate_hz, dt,
                   where + ": action_rate_hz: the action period over the physics time step");
  }

  // Start pose: keyframe or qpos0, the joint values, then the settle.
  mjData* d = nullptr;
  CallMujoco(where, "mj_makeData", [&] { d = mj_makeData(m); });
  if (!d) throw Error(where + ": cannot allocate mjData");
  const std::unique_ptr<mjData, void (*)(mjData*)> data(d, mj_deleteData);
  if (!pm->spec.start.keyframe.empty()) {
    pm->keyframe = names.Id(mjOBJ_KEY, pm->spec.start.keyframe, "start.keyframe");
  }
  pm->start_qpos = Eigen::Map<const Eigen::VectorXd>(
      pm->keyframe >= 0 ? m->key_qpos + std::ptrdiff_t{pm->keyframe} * m->nq : m->qpos0, m->nq);
  ApplyJointValues(m, names, pm->spec.start.joints, pm->start_qpos.data());
  // Settling and linearizing run without noslip.
  m->opt.noslip_iterations = 0;
  if (pm->spec.settle.enabled) Settle(*pm, names, d);
  if (pm->inner) DesignInnerLoop(*pm, names, d);
  m->opt.noslip_iterations = pm->run_noslip;
  ResolveReferences(*pm, names);
  return pm;
}

}  // namespace

// Plant ---------------------------------------------------------------------------------

Plant::Plant(const std::string& plant_file) : Plant(ReadPlantFile(plant_file)) {}
Plant::Plant(PlantSpec spec) : model_(LoadPlant(std::move(spec))) {}

const PlantSpec& Plant::spec() const { return model_->spec; }
const std::string& Plant::source() const { return model_->spec.source; }
const std::vector<std::string>& Plant::state_names() const { return model_->state_names; }
const std::vector<std::string>& Plant::action_names() const { return model_->action_names; }
const std::vector<ActionKind>& Plant::action_kinds() const { return model_->action_kinds; }
const Eigen::VectorXd& Plant::action_min() const { return model_->action_min; }
const Eigen::VectorXd& Plant::action_max() const { return model_->action_max; }
const std::vector<std::string>& Plant::knob_names() const { return model_->knob_names; }
const std::vector<std::string>& Plant::target_names() const { return model_->target_names; }
const std::vector<InnerLoopDesign>& Plant::inner_loop() const { return model_->designs; }
double Plant::timestep_s() const { return model_->m->opt.timestep; }
double Plant::sense_period_s() const { return model_->m->opt.timestep * model_->physics_per_sense; }
double Plant::action_period_s() const { return sense_period_s() * model_->senses_per_action; }
int Plant::physics_steps_per_sense() const { return model_->physics_per_sense; }
int Plant::senses_per_action() const { return model_->senses_per_action; }
const mjModel* Plant::model() const { return model_->m; }
const Eigen::VectorXd& Plant::start_qpos() const { return model_->start_qpos; }

namespace {
int IndexOf(const std::vector<std::string>& names, std::string_view name, const char* what) {
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (names[i] == name) return static_cast<int>(i);
  }
  throw Error(std::string("unknown ") + what + " " + Quoted(name) + "; the " + what + "s are " +
              JoinNames(names));
}
}  // namespace

int Plant::state_index(std::string_view name) const {
  return IndexOf(model_->state_names, name, "state");
}
int Plant::action_index(std::string_view name) const {
  return IndexOf(model_->action_names, name, "action");
}

// PlantRun ------------------------------------------------------------------------------

struct PlantRun::Impl {
  Plant plant;
  const PlantModel* pm = nullptr;
  mjModel* m = nullptr;
  mjData* d = nullptr;
  mjData* scratch = nullptr;  // for mj_setConst

  Eigen::VectorXd state, action, previous_counts, warmstart, saved_qpos;
  // Targets (world frame), and per state the world axis a target state was last read along.
  std::vector<Eigen::Vector3d> targets_world, read_axes;
  // Unwrapped headings, per state: the last wrapped value and the accumulated one.
  Eigen::VectorXd heading_wrapped, heading_unwrapped;
  Eigen::VectorXd targets;  // position servo targets (PlantModel::targets)
  Eigen::VectorXd controls, u;
  std::vector<Eigen::VectorXd> x, base_reference, reference, integral;  // per variant
  int variant = 0;
  std::vector<double> knobs;
  // Per knob, an impulse knob's active push: physics steps left and its force (N, world).
  std::vector<int> push_steps_left;
  std::vector<Eigen::Vector3d> push_force;
  std::uint64_t model_revision = 0;  // of m: 0 as loaded, renewed by every knob set
  double gravity_magnitude = 0.0, slope_rad = 0.0;
  Eigen::Vector3d gravity_direction = -Eigen::Vector3d::UnitZ();
  std::mt19937_64 rng;
  std::normal_distribution<double> normal;

  PlantStatus status = PlantStatus::kOk;
  std::string status_message;
  char buffer[kMessageChars] = "";

  explicit Impl(const Plant& p) : plant(p), pm(p.model_.get()) {}
  ~Impl() {
    if (scratch) mj_deleteData(scratch);
    if (d) mj_deleteData(d);
    if (m) mj_deleteModel(m);
  }

  // Sets a failure status with a printf-style message (no allocation).
  template <typename... Args>
  void Fail(PlantStatus s, const char* format, Args... args) {
    status = s;
    std::snprintf(buffer, sizeof(buffer), format, args...);
    status_message.assign(buffer);
  }

  double Quantize(double value, double resolution) const {
    return resolution * std::round(value / resolution);
  }

  // The up direction (against gravity) in a body's frame.
  void UpInBody(int body, int quat_qpos, double up[3]) const {
    double rotation[9];
    mju_quat2Mat(rotation,
                 quat_qpos >= 0 ? d->qpos + quat_qpos : d->xquat + 4 * std::ptrdiff_t{body});
    double up_world[3] = {-m->opt.gravity[0], -m->opt.gravity[1], -m->opt.gravity[2]};
    mju_normalize3(up_world);
    mju_mulMatTVec(up, rotation, up_world, 3, 3);
  }

  double Heading(const detail::ResolvedState& s) const {
    double rotation[9];
    mju_quat2Mat(rotation,
                 s.quat_qpos >= 0 ? d->qpos + s.quat_qpos : d->xquat + 4 * std::ptrdiff_t{s.body});
    double up[3] = {-m->opt.gravity[0], -m->opt.gravity[1], -m->opt.gravity[2]};
    mju_normalize3(up);
    // The world x axis and the body's x axis, both in the plane normal to up.
    double ref_x[3] = {1.0 - up[0] * up[0], -up[0] * up[1], -up[0] * up[2]};
    mju_normalize3(ref_x);
    double ref_y[3];
    mju_cross(ref_y, up, ref_x);
    const double body_x[3] = {rotation[0], rotation[3], rotation[6]};
    return std::atan2(mju_dot3(body_x, ref_y), mju_dot3(body_x, ref_x));
  }

  // A body's heading axes in the world: x its x axis projected on the plane normal to gravity,
  // z against gravity, y = z cross x (the heading state's angle is that of x about z).
  void HeadingAxes(int body, double ahead[3], double left[3], double up[3]) const {
    const double* rotation = d->xmat + 9 * std::ptrdiff_t{body};
    for (int k = 0; k < 3; ++k) up[k] = -m->opt.gravity[k];
    mju_normalize3(up);
    const double body_x[3] = {rotation[0], rotation[3], rotation[6]};
    const double along = mju_dot3(body_x, up);
    for (int k = 0; k < 3; ++k) ahead[k] = body_x[k] - along * up[k];
    mju_normalize3(ahead);
    mju_cross(left, up, ahead);
  }

  // A point state's axis in the world: the world's, the frame body's, or its heading's.
  void WorldAxis(const detail::ResolvedState& s, double axis[3]) const {
    if (s.frame < 0) {
      for (int k = 0; k < 3; ++k) axis[k] = s.axis[k];
    } else if (s.axes == FrameAxes::kBody) {
      mju_mulMatVec(axis, d->xmat + 9 * std::ptrdiff_t{s.frame}, s.axis.data(), 3, 3);
    } else {
      double ahead[3], left[3], up[3];
      HeadingAxes(s.frame, ahead, left, up);
      for (int k = 0; k < 3; ++k) {
        axis[k] = s.axis[0] * ahead[k] + s.axis[1] * left[k] + s.axis[2] * up[k];
      }
    }
  }

  double Point(const detail::ResolvedState& s, std::size_t index) {
    const double *pos, *mat;
    if (s.object_type == mjOBJ_SITE) {
      pos = d->site_xpos + 3 * std::ptrdiff_t{s.object};
      mat = d->site_xmat + 9 * std::ptrdiff_t{s.object};
    } else if (s.object_type == mjOBJ_GEOM) {
      pos = d->geom_xpos + 3 * std::ptrdiff_t{s.object};
      mat = d->geom_xmat + 9 * std::ptrdiff_t{s.object};
    } else {
      pos = d->xpos + 3 * std::ptrdiff_t{s.object};
      mat = d->xmat + 9 * std::ptrdiff_t{s.object};
    }
    double arm[3];
    mju_mulMatVec(arm, mat, s.offset.data(), 3, 3);
    // The axis in the world, and the value relative to the target or the frame's origin.
    double axis[3];
    WorldAxis(s, axis);
    if (s.type == StateType::kPointPosition) {
      double p[3];
      mju_add3(p, pos, arm);
      if (s.target >= 0) {
        mju_subFrom3(p, targets_world[static_cast<std::size_t>(s.target)].data());
        for (int k = 0; k < 3; ++k) read_axes[index][k] = axis[k];
      } else if (s.frame >= 0) {
        mju_subFrom3(p, d->xpos + 3 * std::ptrdiff_t{s.frame});
      }
      return mju_dot3(axis, p);
    }
    double velocity[6];  // [angular; linear] at the object's origin, world frame
    mj_objectVelocity(m, d, s.object_type, s.object, velocity, 0);
    double spin[3];
    mju_cross(spin, velocity, arm);
    mju_addTo3(velocity + 3, spin);
    return mju_dot3(axis, velocity + 3);
  }

  // Reads every state from the simulation (period: since the last sensing, 0 at a reset).
  void Sense(double period) {
    // Derived quantities at the current qpos and qvel. MuJoCo normalizes the quaternions in
    // qpos as it goes and forward dynamics renews the solver's warm start: both are put back,
    // so that sensing does not change the trajectory.
    if (pm->need_sensors || pm->need_kinematics) {
      for (int i = 0; i < m->nq; ++i) saved_qpos[i] = d->qpos[i];
      for (int i = 0; i < m->nv; ++i) warmstart[i] = d->qacc_warmstart[i];
      const std::string error = GuardMujoco([&] {
        if (pm->need_sensors) {
          mj_forward(m, d);
        } else {
          mj_kinematics(m, d);
          mj_comPos(m, d);
          if (pm->need_velocities) mj_comVel(m, d);
        }
      });
      for (int i = 0; i < m->nq; ++i) d->qpos[i] = saved_qpos[i];
      for (int i = 0; i < m->nv; ++i) d->qacc_warmstart[i] = warmstart[i];
      if (!error.empty()) {
        Fail(PlantStatus::kDiverged, "MuJoCo error '%s' at t = %g s", error.c_str(), d->time);
        return;
      }
    }
    for (std::size_t i = 0; i < pm->states.size(); ++i) {
      const detail::ResolvedState& s = pm->states[i];
      double value = 0.0;
      switch (s.type) {
        case StateType::kJointPosition:
          value = s.resolution > 0.0 ? Quantize(d->qpos[s.qpos], s.resolution) : d->qpos[s.qpos];
          break;
        case StateType::kJointVelocity:
          if (s.resolution > 0.0) {
            // Rate from successive counts.
            const double counts = Quantize(d->qpos[s.qpos], s.resolution);
            value = period > 0.0 ? (counts - previous_counts[static_cast<Eigen::Index>(i)]) / period
                                 : 0.0;
            previous_counts[static_cast<Eigen::Index>(i)] = counts;
          } else {
            value = d->qvel[s.dof];
          }
          break;
        case StateType::kPointPosition:
        case StateType::kPointVelocity:
          value = Point(s, i);
          break;
        case StateType::kSensor:
          value = d->sensordata[s.sensor];
          break;
        case StateType::kTilt: {
          double up[3];
          UpInBody(s.body, s.quat_qpos, up);
          value = s.roll ? std::atan2(up[1], up[2]) : std::atan2(-up[0], up[2]);
          break;
        }
        case StateType::kHeading: {
          value = Heading(s);
          if (!s.unwrap) break;
          // Unwrapped: the wrapped value at a reset, then each sensing's change in (-pi, pi].
          const Eigen::Index k = static_cast<Eigen::Index>(i);
          if (period > 0.0) {
            heading_unwrapped[k] +=
                std::remainder(value - heading_wrapped[k], 2.0 * std::numbers::pi);
          } else {
            heading_unwrapped[k] = value;
          }
          heading_wrapped[k] = value;
          value = heading_unwrapped[k];
          break;
        }
        case StateType::kActivation:
          value = d->act[s.act];
          break;
      }
      if (s.noise_sd > 0.0) value += s.noise_sd * normal(rng);
      state[static_cast<Eigen::Index>(i)] = value;
    }
  }

  // State failures: non-finite values, tilt, safe bounds.
  void CheckState() {
    if (status != PlantStatus::kOk) return;
    for (Eigen::Index i = 0; i < state.size(); ++i) {
      if (!std::isfinite(state[i])) {
        Fail(PlantStatus::kDiverged, "state '%s' is not finite at t = %g s",
             pm->state_names[i].c_str(), d->time);
        return;
      }
    }
    if (pm->tilt_body >= 0) {
      double up[3];
      UpInBody(pm->tilt_body, pm->tilt_quat_qpos, up);
      const double tilt = std::acos(std::clamp(up[2], -1.0, 1.0));
      if (tilt > pm->tilt_max) {
        Fail(PlantStatus::kTilted, "body '%s' tilted %g rad > %g at t = %g s",
             pm->spec.failure.tilt.body.c_str(), tilt, pm->tilt_max, d->time);
        return;
      }
    }
    if (pm->spec.failure.safe_bounds) {
      for (std::size_t i = 0; i < pm->states.size(); ++i) {
        const double v = state[static_cast<Eigen::Index>(i)];
        if (v < pm->states[i].safe_min || v > pm->states[i].safe_max) {
          Fail(PlantStatus::kUnsafeState,
               "state '%s' = %g outside its safe bounds [%g, %g] at t = %g s",
               pm->state_names[i].c_str(), v, pm->states[i].safe_min, pm->states[i].safe_max,
               d->time);
          return;
        }
      }
    }
  }

  // Physics failures after a step: MuJoCo warnings, non-finite qpos/qvel/act, floor contacts.
  void CheckPhysics() {
    static_assert(mjNWARNING == 8, "a MuJoCo warning without a name below");
    static constexpr const char* kWarnings[mjNWARNING] = {"near singular inertia",
                                                          "contact list full",
                                                          "constraint list full",
                                                          "visual geom list full",
                                                          "bad qpos",
                                                          "bad qvel",
                                                          "bad qacc",
                                                          "bad ctrl"};
    if (pm->spec.failure.warnings) {
      for (int w = 0; w < mjNWARNING; ++w) {
        if (d->warning[w].number > 0) {
          Fail(PlantStatus::kDiverged, "MuJoCo warning '%s' at t = %g s", kWarnings[w], d->time);
          return;
        }
      }
    }
    const struct {
      const double* values;
      int size;
      const char* name;
    } arrays[3] = {{d->qpos, m->nq, "qpos"}, {d->qvel, m->nv, "qvel"}, {d->act, m->na, "act"}};
    for (const auto& array : arrays) {
      for (int i = 0; i < array.size; ++i) {
        if (!std::isfinite(array.values[i])) {
          Fail(PlantStatus::kDiverged, "non-finite %s at t = %g s", array.name, d->time);
          return;
        }
      }
    }
    if (pm->floor < 0) return;
    for (int c = 0; c < d->ncon; ++c) {
      const mjContact& contact = d->contact[c];
      const int other = contact.geom1 == pm->floor   ? contact.geom2
                        : contact.geom2 == pm->floor ? contact.geom1
                                                     : -1;
      if (other >= 0 && pm->floor_watched[other]) {
        const char* name = mj_id2name(m, mjOBJ_GEOM, other);
        Fail(PlantStatus::kFloorContact, "geom '%s' touches the floor at t = %g s",
             name ? name : "(unnamed)", d->time);
        return;
      }
    }
  }

  // The inner loop's controls from the sensed state: u = u0 - K (x - x_ref), clamped.
  void UpdateInnerLoop(double period) {
    const detail::Variant& v = pm->variants[variant];
    Eigen::VectorXd& xv = x[variant];
    const Eigen::VectorXd& ref = reference[variant];
    Eigen::VectorXd& integ = integral[variant];
    const Eigen::Index n = xv.size();
    for (Eigen::Index i = 0; i < n; ++i) {
      const detail::Feed& f = v.feeds[i];
      xv[i] = f.state >= 0 ? state[f.state] - ref[i] : integ[i];
    }
    for (Eigen::Index i = 0; i < n; ++i) {
      const detail::Feed& f = v.feeds[i];
      if (f.state < 0) integ[i] += period * xv[f.integral_of];
    }
    u.noalias() = -v.design.lqr.gain * xv;
    if (pm->spec.inner_loop.inverse_dynamics_offset) u += pm->inner_offset;
    for (Eigen::Index i = 0; i < u.size(); ++i) {
      controls[i] = std::clamp(u[i], pm->inner_min[i], pm->inner_max[i]);
    }
  }

  // References for this action period: held or fixed values plus the setpoints' shifts.
  void UpdateReferences() {
    for (std::size_t v = 0; v < reference.size(); ++v) reference[v] = base_reference[v];
    for (std::size_t i = 0; i < pm->actions.size(); ++i) {
      for (const auto& sp : pm->actions[i].setpoints) {
        reference[sp.variant][sp.state] += sp.gain * action[static_cast<Eigen::Index>(i)];
      }
    }
  }

  // Held references from the current state; integrals restart.
  void HoldReferences(int which) {
    const detail::Variant& v = pm->variants[which];
    for (std::size_t i = 0; i < v.feeds.size(); ++i) {
      const detail::Feed& f = v.feeds[i];
      base_reference[which][static_cast<Eigen::Index>(i)] =
          f.hold && f.state >= 0 ? state[f.state] : f.reference;
    }
    integral[which].setZero();
  }

  void WriteControls() {
    for (std::size_t i = 0; i < pm->inner_actuators.size(); ++i) {
      d->ctrl[pm->inner_actuators[i]] = controls[static_cast<Eigen::Index>(i)];
    }
    for (std::size_t t = 0; t < pm->targets.size(); ++t) {
      d->ctrl[pm->targets[t].actuator] = targets[static_cast<Eigen::Index>(t)];
    }
    for (std::size_t i = 0; i < pm->actions.size(); ++i) {
      const detail::ResolvedAction& a = pm->actions[i];
      const double value = action[static_cast<Eigen::Index>(i)];
      if (a.type == ActionType::kControl) d->ctrl[a.actuator] = value;
      for (std::size_t k = 0; k < a.velocity_actuators.size(); ++k) {
        d->ctrl[a.velocity_actuators[k]] = a.velocity_gears[k] * value;
      }
    }
  }

  // xfrc_applied for the next physics step: the file's perturbations active now and the
  // impulse knobs' pushes that have steps left (each then counts one down).
  void ApplyPerturbations() {
    for (const detail::Perturbation& p : pm->perturbations) {
      for (int k = 0; k < 6; ++k) d->xfrc_applied[6 * p.body + k] = 0.0;
    }
    ClearPushes();
    for (const detail::Perturbation& p : pm->perturbations) {
      if (d->time < p.start || d->time >= p.end) continue;
      for (int k = 0; k < 6; ++k) d->xfrc_applied[6 * p.body + k] += p.wrench[k];
    }
    for (std::size_t i = 0; i < pm->knobs.size(); ++i) {
      if (push_steps_left[i] <= 0) continue;
      const int body = pm->knobs[i].ids[0];
      for (int c = 0; c < 3; ++c) d->xfrc_applied[6 * body + c] += push_force[i][c];
      --push_steps_left[i];
    }
  }

  // The impulse knobs' bodies' applied forces to 0.
  void ClearPushes() {
    for (const detail::Knob& k : pm->knobs) {
      if (k.type != KnobType::kImpulse) continue;
      for (int c = 0; c < 6; ++c) d->xfrc_applied[6 * k.ids[0] + c] = 0.0;
    }
  }

  // Masses from the loaded ones: every mass scale (masses and inertias), then every payload
  // (a point mass at the body's centre of mass, or at its knob's point); mj_setConst then
  // updates the derived constants (subtree masses, inverse weights, ...).
  void ApplyMasses() {
    const mjModel* base = pm->m;
    for (int b = 0; b < m->nbody; ++b) {
      m->body_mass[b] = base->body_mass[b];
      m->body_sameframe[b] = base->body_sameframe[b];
      for (int c = 0; c < 3; ++c) m->body_inertia[3 * b + c] = base->body_inertia[3 * b + c];
      for (int c = 0; c < 3; ++c) m->body_ipos[3 * b + c] = base->body_ipos[3 * b + c];
      for (int c = 0; c < 4; ++c) m->body_iquat[4 * b + c] = base->body_iquat[4 * b + c];
    }
    for (std::size_t i = 0; i < pm->knobs.size(); ++i) {
      const detail::Knob& k = pm->knobs[i];
      if (k.type != KnobType::kMassScale) continue;
      for (int b : k.ids) {
        m->body_mass[b] *= knobs[i];
        for (int c = 0; c < 3; ++c) m->body_inertia[3 * b + c] *= knobs[i];
      }
    }
    for (std::size_t i = 0; i < pm->knobs.size(); ++i) {
      const detail::Knob& k = pm->knobs[i];
      if (k.type != KnobType::kPayload) continue;
      if (k.has_at && knobs[i] > 0.0) {
        AddPointMass(k.ids[0], knobs[i], k.at);
      } else {
        m->body_mass[k.ids[0]] += knobs[i];
      }
    }
    CallMujoco(pm->where, "mj_setConst", [&] { mj_setConst(m, scratch); });
  }

  // A point mass `mass` at `at` (body frame) added to body b: the centre of mass moves to the
  // weighted mean, the inertia about it gains both parts' parallel-axis terms, and the new
  // principal axes and moments become the body's inertial frame.
  void AddPointMass(int body_id, double mass, const Eigen::Vector3d& at) {
    const std::ptrdiff_t b = body_id, b3 = 3 * b, b4 = 4 * b;
    const double body = m->body_mass[b];
    const Eigen::Vector3d c(m->body_ipos[b3], m->body_ipos[b3 + 1], m->body_ipos[b3 + 2]);
    const Eigen::Quaterniond q(m->body_iquat[b4], m->body_iquat[b4 + 1], m->body_iquat[b4 + 2],
                               m->body_iquat[b4 + 3]);
    const Eigen::Matrix3d r = q.normalized().toRotationMatrix();
    const Eigen::Vector3d moments(m->body_inertia[b3], m->body_inertia[b3 + 1],
                                  m->body_inertia[b3 + 2]);
    const double total = body + mass;
    const Eigen::Vector3d com = (body * c + mass * at) / total;
    const auto parallel = [](double w, const Eigen::Vector3d& offset) -> Eigen::Matrix3d {
      return w * (offset.squaredNorm() * Eigen::Matrix3d::Identity() - offset * offset.transpose());
    };
    const Eigen::Matrix3d inertia = r * moments.asDiagonal() * r.transpose() +
                                    parallel(body, c - com) + parallel(mass, at - com);
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(inertia);
    Eigen::Matrix3d axes = eigen.eigenvectors();
    if (axes.determinant() < 0.0) axes.col(2) = -axes.col(2);
    const Eigen::Quaterniond frame(axes);
    m->body_mass[b] = total;
    for (int c3 = 0; c3 < 3; ++c3) {
      m->body_ipos[b3 + c3] = com[c3];
      m->body_inertia[b3 + c3] = std::max(0.0, eigen.eigenvalues()[c3]);
    }
    m->body_iquat[b4] = frame.w();
    m->body_iquat[b4 + 1] = frame.x();
    m->body_iquat[b4 + 2] = frame.y();
    m->body_iquat[b4 + 3] = frame.z();
    m->body_sameframe[b] = 0;
  }

  void ApplyGravity() {
    // The model's gravity direction rotated about world y by the slope (downhill is -x).
    const double c = std::cos(slope_rad), s = std::sin(slope_rad);
    const Eigen::Vector3d& g = gravity_direction;
    const double rotated[3] = {c * g[0] + s * g[2], g[1], -s * g[0] + c * g[2]};
    for (int k = 0; k < 3; ++k) m->opt.gravity[k] = gravity_magnitude * rotated[k];
  }
};

PlantRun::PlantRun(const Plant& plant) : impl_(std::make_unique<Impl>(plant)) {
  Impl& s = *impl_;
  const PlantModel& pm = *s.pm;
  CallMujoco(pm.where, "mj_copyModel", [&] { s.m = mj_copyModel(nullptr, pm.m); });
  CallMujoco(pm.where, "mj_makeData", [&] { s.d = mj_makeData(s.m); });
  CallMujoco(pm.where, "mj_makeData", [&] { s.scratch = mj_makeData(s.m); });
  if (!s.m || !s.d || !s.scratch) throw Error(pm.where + ": cannot allocate the run's model");
  // Buffers, sized once.
  const Eigen::Index ns = static_cast<Eigen::Index>(pm.states.size());
  s.state = Eigen::VectorXd::Zero(ns);
  s.previous_counts = Eigen::VectorXd::Zero(ns);
  s.heading_wrapped = Eigen::VectorXd::Zero(ns);
  s.heading_unwrapped = Eigen::VectorXd::Zero(ns);
  s.read_axes.assign(pm.states.size(), Eigen::Vector3d::Zero());
  s.targets_world = pm.target_defaults;
  s.action = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(pm.actions.size()));
  s.warmstart = Eigen::VectorXd::Zero(s.m->nv);
  s.saved_qpos = Eigen::VectorXd::Zero(s.m->nq);
  s.targets = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(pm.targets.size()));
  const Eigen::Index nu = static_cast<Eigen::Index>(pm.inner_actuators.size());
  s.controls = Eigen::VectorXd::Zero(nu);
  s.u = Eigen::VectorXd::Zero(nu);
  for (const detail::Variant& v : pm.variants) {
    const Eigen::Index n = static_cast<Eigen::Index>(v.feeds.size());
    s.x.push_back(Eigen::VectorXd::Zero(n));
    s.base_reference.push_back(Eigen::VectorXd::Zero(n));
    s.reference.push_back(Eigen::VectorXd::Zero(n));
    s.integral.push_back(Eigen::VectorXd::Zero(n));
  }
  s.status_message.reserve(kMessageChars);
  // Knobs at their loaded values; gravity from the model.
  for (const detail::Knob& k : pm.knobs) s.knobs.push_back(k.value);
  s.push_steps_left.assign(pm.knobs.size(), 0);
  s.push_force.assign(pm.knobs.size(), Eigen::Vector3d::Zero());
  s.gravity_magnitude = mju_norm3(pm.m->opt.gravity);
  if (s.gravity_magnitude > 0.0) {
    s.gravity_direction =
        Eigen::Map<const Eigen::Vector3d>(pm.m->opt.gravity) / s.gravity_magnitude;
  }
  s.variant = pm.initial_variant;
  Reset();
}

PlantRun::~PlantRun() = default;
PlantRun::PlantRun(PlantRun&&) noexcept = default;
PlantRun& PlantRun::operator=(PlantRun&&) noexcept = default;

void PlantRun::Reset(const PlantPose& pose) {
  Impl& s = *impl_;
  const PlantModel& pm = *s.pm;
  // The start pose with the given joint values over it.
  Eigen::VectorXd qpos = pm.start_qpos;
  std::vector<JointValueSpec> values;
  for (std::size_t i = 0; i < pose.joints.size(); ++i) {
    values.push_back({pose.joints[i].joint, pose.joints[i].component, pose.joints[i].value,
                      "PlantPose.joints[" + std::to_string(i) + "]"});
  }
  const std::string where = "PlantRun::Reset";
  ApplyJointValues(s.m, Names(s.m, where), values, qpos.data());
  // Actions at their hold values, servo targets at the pose.
  for (std::size_t i = 0; i < pm.actions.size(); ++i)
    s.action[static_cast<Eigen::Index>(i)] = pm.actions[i].hold;
  for (std::size_t t = 0; t < pm.targets.size(); ++t) {
    s.targets[static_cast<Eigen::Index>(t)] = pm.targets[t].gear * qpos[pm.targets[t].qpos];
  }
  if (pm.inner) s.controls = pm.inner_offset;
  WritePose(pm, s.m, s.d, qpos, s.controls);
  // A push under way ends.
  std::fill(s.push_steps_left.begin(), s.push_steps_left.end(), 0);
  s.ClearPushes();
  CallMujoco(pm.where, "mj_forward", [&] { mj_forward(s.m, s.d); });
  s.status = PlantStatus::kOk;
  s.status_message.clear();
  s.rng.seed(pm.spec.noise_seed);
  s.normal.reset();
  s.previous_counts.setZero();
  s.Sense(0.0);
  s.CheckState();
  if (s.status != PlantStatus::kOk) {
    throw Error(where + ": the pose is already a failure: " + s.status_message);
  }
  for (std::size_t v = 0; v < pm.variants.size(); ++v) s.HoldReferences(static_cast<int>(v));
  if (pm.inner) s.UpdateReferences();
}

PlantStatus PlantRun::Step(const Eigen::Ref<const Eigen::VectorXd>& action) {
  Impl& s = *impl_;
  const PlantModel& pm = *s.pm;
  if (action.size() != s.action.size()) {
    throw Error("PlantRun::Step: expected " + std::to_string(s.action.size()) + " actions, got " +
                std::to_string(action.size()));
  }
  if (s.status != PlantStatus::kOk) return s.status;
  const double dt = s.m->opt.timestep;
  const double sense_period = dt * pm.physics_per_sense;
  const double action_period = sense_period * pm.senses_per_action;
  // Clamp into the range, then the rate limit; a non-finite entry holds every action
  // (velocity references at their hold value, the others at their last value).
  if (action.allFinite()) {
    for (Eigen::Index i = 0; i < action.size(); ++i) {
      const detail::ResolvedAction& a = pm.actions[i];
      double value = std::clamp(action[i], a.min, a.max);
      if (std::isfinite(a.max_rate)) {
        const double step = a.max_rate * action_period;
        value = std::clamp(value, s.action[i] - step, s.action[i] + step);
      }
      s.action[i] = value;
    }
  } else {
    for (Eigen::Index i = 0; i < action.size(); ++i) {
      if (pm.actions[i].type == ActionType::kVelocityReference) s.action[i] = pm.actions[i].hold;
    }
  }
  if (pm.inner) s.UpdateReferences();
  for (int tick = 0; tick < pm.senses_per_action; ++tick) {
    if (pm.inner) s.UpdateInnerLoop(sense_period);
    for (int step = 0; step < pm.physics_per_sense; ++step) {
      // Servo targets integrate the velocity references, inside their ranges.
      for (std::size_t i = 0; i < pm.actions.size(); ++i) {
        const detail::ResolvedAction& a = pm.actions[i];
        for (int t : a.targets) {
          const detail::Target& target = pm.targets[t];
          s.targets[t] =
              std::clamp(s.targets[t] + (target.gear * s.action[static_cast<Eigen::Index>(i)]) * dt,
                         target.min, target.max);
        }
      }
      s.WriteControls();
      if (!pm.perturbations.empty() || pm.has_impulse) s.ApplyPerturbations();
      const std::string error = GuardMujoco([&] { mj_step(s.m, s.d); });
      if (!error.empty()) {
        s.Fail(PlantStatus::kDiverged, "MuJoCo error '%s' at t = %g s", error.c_str(), s.d->time);
        return s.status;
      }
      s.CheckPhysics();
      if (s.status != PlantStatus::kOk) return s.status;
    }
    s.Sense(sense_period);
    s.CheckState();
    if (s.status != PlantStatus::kOk) return s.status;
  }
  return s.status;
}

void PlantRun::CopyStateFrom(const PlantRun& other) {
  Impl& s = *impl_;
  const Impl& o = *other.impl_;
  if (&s == &o) return;
  if (s.pm != o.pm) {
    throw Error("PlantRun::CopyStateFrom: expected a run of the same plant (" +
                Quoted(s.pm->spec.source) + "), got one of " + Quoted(o.pm->spec.source));
  }
  // The model, where the other run's knobs made it differ
  if (s.model_revision != o.model_revision) {
    CallMujoco(s.pm->where, "mj_copyModel", [&] { mj_copyModel(s.m, o.m); });
    s.model_revision = o.model_revision;
  }
  CallMujoco(s.pm->where, "mj_copyData", [&] { mj_copyData(s.d, s.m, o.d); });
  // The plant layer: sensing, actions and servo targets, the inner loop, environment
  s.state = o.state;
  s.action = o.action;
  s.previous_counts = o.previous_counts;
  for (std::size_t i = 0; i < s.targets_world.size(); ++i) s.targets_world[i] = o.targets_world[i];
  for (std::size_t i = 0; i < s.read_axes.size(); ++i) s.read_axes[i] = o.read_axes[i];
  s.heading_wrapped = o.heading_wrapped;
  s.heading_unwrapped = o.heading_unwrapped;
  s.targets = o.targets;
  s.controls = o.controls;
  for (std::size_t v = 0; v < s.x.size(); ++v) {
    s.x[v] = o.x[v];
    s.base_reference[v] = o.base_reference[v];
    s.reference[v] = o.reference[v];
    s.integral[v] = o.integral[v];
  }
  s.variant = o.variant;
  for (std::size_t i = 0; i < s.knobs.size(); ++i) {
    s.knobs[i] = o.knobs[i];
    s.push_steps_left[i] = o.push_steps_left[i];
    s.push_force[i] = o.push_force[i];
  }
  s.gravity_magnitude = o.gravity_magnitude;
  s.slope_rad = o.slope_rad;
  s.rng = o.rng;
  s.normal = o.normal;
  s.status = o.status;
  s.status_message.assign(o.status_message);
}

const Eigen::VectorXd& PlantRun::state() const { return impl_->state; }
double PlantRun::state(std::string_view name) const {
  return impl_->state[impl_->plant.state_index(name)];
}
const Eigen::VectorXd& PlantRun::action() const { return impl_->action; }
const Eigen::VectorXd& PlantRun::inner_loop_controls() const { return impl_->controls; }
PlantStatus PlantRun::status() const { return impl_->status; }
const std::string& PlantRun::status_message() const { return impl_->status_message; }
double PlantRun::time_s() const { return impl_->d->time; }
const Plant& PlantRun::plant() const { return impl_->plant; }
const mjModel* PlantRun::model() const { return impl_->m; }
mjData* PlantRun::data() const { return impl_->d; }

void PlantRun::SetKnob(std::string_view name, double value) {
  Impl& s = *impl_;
  const PlantModel& pm = *s.pm;
  const int index = IndexOf(pm.knob_names, name, "knob");
  const detail::Knob& k = pm.knobs[index];
  const mjModel* base = pm.m;
  mjModel* m = s.m;
  const auto require = [&](bool ok, const char* what) {
    if (!ok) {
      throw Error("knob " + Quoted(name) + ": expected " + what + ", got " + Text(value));
    }
  };
  require(std::isfinite(value), "a finite number");
  switch (k.type) {
    case KnobType::kFriction:
      require(value >= 0.0, "a friction coefficient >= 0");
      for (int g : k.ids) m->geom_friction[3 * std::ptrdiff_t{g}] = value;
      for (int p : k.pairs)
        m->pair_friction[5 * std::ptrdiff_t{p}] = m->pair_friction[5 * std::ptrdiff_t{p} + 1] =
            value;
      break;
    case KnobType::kMassScale:
    case KnobType::kPayload:
      if (k.type == KnobType::kMassScale) {
        require(value > 0.0, "a scale > 0");
      } else {
        require(value >= 0.0, "a mass >= 0 (kg)");
      }
      s.knobs[index] = value;
      s.ApplyMasses();
      break;
    case KnobType::kGravity:
      require(value >= 0.0, "a magnitude >= 0 (m/s^2)");
      s.gravity_magnitude = value;
      s.ApplyGravity();
      break;
    case KnobType::kSlope:
      require(value > -90.0 && value < 90.0, "a slope in degrees between -90 and 90");
      s.slope_rad = value * std::numbers::pi / 180.0;
      s.ApplyGravity();
      break;
    case KnobType::kImpulse: {
      // A push from now on: value / duration along the direction for the knob's steps; 0 ends
      // one under way. The model does not change.
      require(value >= 0.0, "an impulse >= 0 (N s)");
      s.knobs[index] = value;
      s.push_steps_left[index] = value > 0.0 ? k.steps : 0;
      s.push_force[index] = k.direction * (value / (k.steps * m->opt.timestep));
      return;
    }
    case KnobType::kActuatorStrength:
      require(value >= 0.0, "a scale >= 0");
      for (int a : k.ids) {
        // Muscles scale their peak force (gainprm[2], or when it is negative, the scale
        // gainprm[3] MuJoCo derives it from at run time); other actuators their gain and bias.
        const bool muscle = base->actuator_gaintype[a] == mjGAIN_MUSCLE;
        const int peak = base->actuator_gainprm[mjNGAIN * a + 2] < 0.0 ? 3 : 2;
        for (int c = 0; c < 4; ++c) {
          if (muscle ? c != peak : c > 2) continue;
          m->actuator_gainprm[mjNGAIN * a + c] = base->actuator_gainprm[mjNGAIN * a + c] * value;
          m->actuator_biasprm[mjNBIAS * a + c] = base->actuator_biasprm[mjNBIAS * a + c] * value;
        }
        for (int c = 0; c < 2; ++c) {
          m->actuator_forcerange[2 * a + c] = base->actuator_forcerange[2 * a + c] * value;
        }
      }
      break;
  }
  s.knobs[index] = value;
  s.model_revision = ++g_model_revisions;
}

double PlantRun::knob(std::string_view name) const {
  return impl_->knobs[IndexOf(impl_->pm->knob_names, name, "knob")];
}

namespace {
// Index of a target by name; throws naming the caller and the plant's targets.
int TargetIndex(const PlantModel& pm, std::string_view name, const char* caller) {
  for (std::size_t i = 0; i < pm.target_names.size(); ++i) {
    if (pm.target_names[i] == name) return static_cast<int>(i);
  }
  throw Error(std::string(caller) + ": unknown target " + Quoted(name) +
              (pm.target_names.empty()
                   ? "; the plant " + Quoted(pm.spec.source) + " has no targets (\"targets\")"
                   : "; the targets are " + JoinNames(pm.target_names)));
}
}  // namespace

void PlantRun::SetTarget(std::string_view name, const Eigen::Vector3d& position) {
  Impl& s = *impl_;
  const int index = TargetIndex(*s.pm, name, "PlantRun::SetTarget");
  if (!position.allFinite()) {
    throw Error("PlantRun::SetTarget: target " + Quoted(name) +
                ": expected a finite position, got [" + Text(position[0]) + ", " +
                Text(position[1]) + ", " + Text(position[2]) + "]");
  }
  // The states measured from it move now, along the axes they were last read along.
  Eigen::Vector3d& target = s.targets_world[static_cast<std::size_t>(index)];
  const Eigen::Vector3d change = position - target;
  target = position;
  for (std::size_t i = 0; i < s.pm->states.size(); ++i) {
    if (s.pm->states[i].target != index) continue;
    s.state[static_cast<Eigen::Index>(i)] -= s.read_axes[i].dot(change);
  }
}

const Eigen::Vector3d& PlantRun::target(std::string_view name) const {
  return impl_
      ->targets_world[static_cast<std::size_t>(TargetIndex(*impl_->pm, name, "PlantRun::target"))];
}

void PlantRun::SetVariant(std::string_view name) {
  Impl& s = *impl_;
  std::vector<std::string> names;
  for (const detail::Variant& v : s.pm->variants) names.push_back(v.design.name);
  s.variant = IndexOf(names, name, "inner-loop variant");
  s.HoldReferences(s.variant);
  s.UpdateReferences();
}

const std::string& PlantRun::variant() const {
  static const std::string none;
  return impl_->pm->variants.empty() ? none : impl_->pm->variants[impl_->variant].design.name;
}

}  // namespace cml::sim
