// `cml plant`: a plant described in text, and a starter plant file for any MJCF (plant_tools.h).
#include "cml/sim/plant_tools.h"

#include <mujoco/mujoco.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <complex>
#include <cstddef>
#include <cstring>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "cml/error.h"
#include "cml/sim/plant_exploration.h"
#include "mujoco_errors.h"

namespace cml::sim {
namespace {

using Json = nlohmann::ordered_json;

// Action rate of a starter plant: a whole number of physics steps near this.
constexpr double kStarterRateHz = 25.0;

std::string Num(double v) {
  std::ostringstream os;
  os.precision(6);
  os << (v == 0.0 ? 0.0 : v);  // no "-0"
  return os.str();
}

std::string Vec(const Eigen::Vector3d& v) {
  return "[" + Num(v[0]) + ", " + Num(v[1]) + ", " + Num(v[2]) + "]";
}

std::string Range(double min, double max) { return "[" + Num(min) + ", " + Num(max) + "]"; }

// A column of names padded to the longest.
std::string Pad(const std::string& text, std::size_t width) {
  return text.size() >= width ? text : text + std::string(width - text.size(), ' ');
}

std::size_t Widest(const std::vector<std::string>& names) {
  std::size_t width = 0;
  for (const std::string& n : names) width = std::max(width, n.size());
  return width;
}

std::string NameOf(const mjModel* m, int type, int id) {
  const char* name = mj_id2name(m, type, id);
  return name && name[0] ? name : "(unnamed " + std::to_string(id) + ")";
}

// What a state reads, in words.
std::string Source(const StateSpec& s) {
  std::string text;
  switch (s.type) {
    case StateType::kJointPosition:
    case StateType::kJointVelocity:
      text = "joint " + s.joint + (s.component.empty() ? "" : " " + s.component);
      break;
    case StateType::kPointPosition:
    case StateType::kPointVelocity:
      text = s.object_type + " " + s.object;
      if (!s.offset.isZero()) text += " + " + Vec(s.offset);
      if (!s.target.empty()) text += " from target " + s.target;
      text += " along " + Vec(s.axis) + " of " + (s.frame.empty() ? "the world" : s.frame);
      if (s.frame_axes == FrameAxes::kHeading) text += "'s heading";
      break;
    case StateType::kSensor:
      text = "sensor " + s.sensor + "[" + std::to_string(s.sensor_component) + "]";
      break;
    case StateType::kTilt:
      text = "body " + s.body + " " + s.angle;
      break;
    case StateType::kHeading:
      text = "body " + s.body + (s.unwrap ? ", unwrapped" : "");
      break;
    case StateType::kActivation:
      text = "actuator " + s.actuator;
      break;
  }
  if (s.encoder_counts_per_rev > 0) {
    text += ", encoder " + std::to_string(s.encoder_counts_per_rev) + " counts/rev";
  }
  if (s.noise_sd > 0.0) text += ", noise sd " + Num(s.noise_sd);
  if (std::isfinite(s.safe_min) || std::isfinite(s.safe_max)) {
    text += ", safe " + Range(s.safe_min, s.safe_max);
  }
  return text;
}

// An actuator's transmission, gain, dynamics and control range, in words.
std::string ActuatorText(const mjModel* m, int a) {
  static const char* kTransmissions[] = {"joint", "joint in parent", "slider-crank", "tendon",
                                         "site"};
  static const char* kGains[] = {"fixed gain", "affine gain", "muscle", "user gain"};
  static const char* kDynamics[] = {"", "integrator", "filter", "muscle dynamics", "user dynamics"};
  const int trn = m->actuator_trntype[a];
  const int target = m->actuator_trnid[2 * std::ptrdiff_t{a}];
  const int target_type = trn == mjTRN_TENDON ? mjOBJ_TENDON
                          : trn == mjTRN_SITE ? mjOBJ_SITE
                                              : mjOBJ_JOINT;
  std::string text = std::string(trn >= 0 && trn <= mjTRN_SITE ? kTransmissions[trn] : "other") +
                     " " + NameOf(m, target_type, target);
  const int gain = m->actuator_gaintype[a];
  const int dyn = m->actuator_dyntype[a];
  text += std::string(", ") + (gain >= 0 && gain <= mjGAIN_USER ? kGains[gain] : "gain");
  if (gain != mjGAIN_MUSCLE && m->actuator_biastype[a] == mjBIAS_AFFINE) {
    text += " with affine bias";
  }
  if (dyn > 0 && dyn <= mjDYN_USER) text += std::string(", ") + kDynamics[dyn];
  text += m->actuator_ctrllimited[a]
              ? ", ctrlrange " + Range(m->actuator_ctrlrange[2 * std::ptrdiff_t{a}],
                                       m->actuator_ctrlrange[2 * a + 1])
              : ", ctrl unlimited";
  return text;
}

std::string Poles(const Eigen::VectorXcd& poles) {
  std::vector<std::complex<double>> sorted(poles.data(), poles.data() + poles.size());
  std::sort(sorted.begin(), sorted.end(), [](auto a, auto b) { return std::abs(a) > std::abs(b); });
  std::string text;
  for (std::size_t i = 0; i < sorted.size(); ++i) {
    const std::complex<double> p = sorted[i];
    // A conjugate pair once, as a +- b i.
    if (p.imag() < 0.0 && i > 0 && std::abs(sorted[i - 1] - std::conj(p)) < 1e-12) continue;
    if (!text.empty()) text += ", ";
    text += Num(p.real());
    if (p.imag() != 0.0) text += " +- " + Num(std::abs(p.imag())) + "i";
  }
  return text;
}

std::string JoinText(const std::vector<std::string>& items) {
  std::string text;
  for (const std::string& item : items) text += (text.empty() ? "" : ", ") + item;
  return text.empty() ? "none" : text;
}

}  // namespace

std::string DescribePlant(const Plant& plant) {
  const PlantSpec& spec = plant.spec();
  const mjModel* m = plant.model();
  std::ostringstream out;
  out << "plant " << plant.source() << "\n";
  out << "model " << std::filesystem::path(spec.model_path).lexically_normal().string() << " (nq "
      << m->nq << ", nv " << m->nv << ", nu " << m->nu << ", na " << m->na << ")\n";
  out << "timing: physics step " << Num(plant.timestep_s()) << " s, actions at "
      << Num(spec.action_rate_hz) << " Hz";
  if (spec.inner_loop.enabled) {
    out << ", inner loop at " << Num(spec.inner_loop.rate_hz) << " Hz ("
        << plant.physics_steps_per_sense() << " physics steps a tick, " << plant.senses_per_action()
        << " ticks an action)\n";
  } else {
    out << " (" << plant.physics_steps_per_sense() << " physics steps an action)\n";
  }

  // States, with their values at the start pose.
  PlantRun run(plant);
  out << "\nstates (" << spec.states.size() << "), value at the start pose:\n";
  const std::size_t sw = Widest(plant.state_names());
  for (std::size_t i = 0; i < spec.states.size(); ++i) {
    const StateSpec& s = spec.states[i];
    out << "  " << Pad(s.name, sw) << "  " << Pad(ToString(s.type), 14) << "  "
        << Pad(Num(run.state()[static_cast<Eigen::Index>(i)]), 12) << "  " << Source(s) << "\n";
  }

  // Actions and what they drive.
  out << "\nactions (" << spec.actions.size() << "):\n";
  const std::size_t aw = Widest(plant.action_names());
  for (const ActionSpec& a : spec.actions) {
    out << "  " << Pad(a.name, aw) << "  " << Pad(ToString(a.type), 18) << "  "
        << Pad(ToString(a.kind), 8) << "  range " << Range(a.min, a.max);
    if (std::isfinite(a.max_rate)) out << ", max rate " << Num(a.max_rate) << "/s";
    if (a.type == ActionType::kControl) out << ", actuator " << a.actuator;
    if (a.type == ActionType::kVelocityReference) {
      out << ", targets " << JoinText(a.targets);
      if (!a.velocity_actuators.empty()) out << ", velocity " << JoinText(a.velocity_actuators);
    }
    for (const SetpointSpec& sp : a.setpoints) {
      out << ", shifts " << sp.state << " x " << Num(sp.gain);
    }
    out << "\n";
  }

  // Every actuator of the model and what drives it.
  std::vector<std::string> driver(m->nu, "nothing (ctrl 0)");
  for (const ActionSpec& a : spec.actions) {
    std::vector<std::string> driven = a.targets;
    driven.insert(driven.end(), a.velocity_actuators.begin(), a.velocity_actuators.end());
    if (!a.actuator.empty()) driven.push_back(a.actuator);
    for (const std::string& name : driven) {
      driver[mj_name2id(m, mjOBJ_ACTUATOR, name.c_str())] = "action " + a.name;
    }
  }
  for (const std::string& name : spec.inner_loop.actuators) {
    driver[mj_name2id(m, mjOBJ_ACTUATOR, name.c_str())] = "the inner loop";
  }
  out << "\nactuators of the model (" << m->nu << "):\n";
  std::vector<std::string> actuator_names;
  actuator_names.reserve(m->nu);
  for (int a = 0; a < m->nu; ++a) actuator_names.push_back(NameOf(m, mjOBJ_ACTUATOR, a));
  const std::size_t uw = Widest(actuator_names);
  for (int a = 0; a < m->nu; ++a) {
    out << "  " << Pad(actuator_names[a], uw) << "  " << ActuatorText(m, a) << "; driven by "
        << driver[a] << "\n";
  }

  // The inner loop: every variant's gain and poles.
  if (spec.inner_loop.enabled) {
    const InnerLoopSpec& loop = spec.inner_loop;
    out << "\ninner loop: LQR at " << Num(loop.rate_hz) << " Hz on " << JoinText(loop.actuators)
        << "; control offset ";
    const InnerLoopDesign& first = plant.inner_loop().front();
    if (loop.inverse_dynamics_offset) {
      out << "by inverse dynamics, u0 = [";
      for (Eigen::Index i = 0; i < first.control_offset.size(); ++i) {
        out << (i ? ", " : "") << Num(first.control_offset[i]);
      }
      out << "], residual " << Num(first.control_offset_residual) << "\n";
    } else {
      out << "zero\n";
    }
    for (const InnerLoopDesign& d : plant.inner_loop()) {
      out << "  variant " << d.name << (d.name == run.variant() ? " (the start's)" : "")
          << ": spectral radius " << Num(d.lqr.spectral_radius) << ", poles "
          << Poles(d.lqr.closed_loop_poles) << "\n";
      out << "    K (u = u0 - K (x - x_ref)), rows " << JoinText(d.actuators) << ":\n";
      const std::size_t kw = std::max<std::size_t>(Widest(d.states), 6);
      for (std::size_t c = 0; c < d.states.size(); ++c) {
        out << "      " << Pad(d.states[c], kw);
        for (Eigen::Index r = 0; r < d.lqr.gain.rows(); ++r) {
          out << "  " << Pad(Num(d.lqr.gain(r, static_cast<Eigen::Index>(c))), 12);
        }
        out << "\n";
      }
    }
  }

  // Start, failures, knobs, exploration.
  out << "\nstart: " << (spec.start.keyframe.empty() ? "qpos0" : "keyframe " + spec.start.keyframe);
  for (const JointValueSpec& v : spec.start.joints) {
    out << ", " << v.joint << (v.component.empty() ? "" : "." + v.component) << " = "
        << Num(v.value);
  }
  if (spec.settle.enabled) {
    out << "; settled in " << spec.settle.joint
        << (spec.settle.component.empty() ? "" : "." + spec.settle.component)
        << (spec.settle.inverse_dynamics ? " by inverse dynamics" : " by a drop");
  }
  out << "\nfailures: ";
  std::vector<std::string> failures;
  const FailureSpec& f = spec.failure;
  if (!f.tilt.body.empty()) {
    failures.push_back("body " + f.tilt.body + " tilted beyond " + Num(f.tilt.max_rad) + " rad");
  }
  if (!f.floor_contact.floor.empty()) {
    failures.push_back(f.floor_contact.geoms.empty()
                           ? "any geom but those of " + JoinText(f.floor_contact.except) + " on " +
                                 f.floor_contact.floor
                           : JoinText(f.floor_contact.geoms) + " on " + f.floor_contact.floor);
  }
  if (f.safe_bounds) failures.push_back("states outside their safe bounds");
  if (f.warnings) failures.push_back("MuJoCo warnings");
  failures.push_back("non-finite state");
  out << JoinText(failures) << "\n";
  out << "knobs (" << spec.knobs.size() << "):";
  for (const KnobSpec& k : spec.knobs) {
    out << "\n  " << k.name << "  " << ToString(k.type)
        << (k.names.empty() ? "" : " of " + JoinText(k.names))
        << (k.has_at ? " at [" + Num(k.at[0]) + ", " + Num(k.at[1]) + ", " + Num(k.at[2]) + "]"
                     : "")
        << ", loaded " << Num(run.knob(k.name));
  }
  out << (spec.knobs.empty() ? " none\n" : "\n");
  out << "targets (" << spec.targets.size() << "):";
  for (const TargetSpec& t : spec.targets) {
    out << "\n  " << t.name << "  at " << Vec(t.position)
        << " (world; PlantRun::SetTarget moves it)";
  }
  out << (spec.targets.empty() ? " none\n" : "\n");
  out << "exploration"
      << (spec.exploration.enabled ? " (the plant file's):" : " (every action over its range):");
  const std::vector<ExploredAction> plan = ExplorationPlan(plant);
  for (const ExploredAction& e : plan) {
    out << "\n  " << plant.action_names()[e.action] << " in " << Range(e.min, e.max) << ", held "
        << e.min_hold_steps << " to " << e.max_hold_steps << " steps";
  }
  out << (plan.empty() ? " none\n" : "\n");
  return out.str();
}

namespace {

// Unique names for the starter's states and actions.
class NameSet {
 public:
  NameSet() : taken_{"t", "episode", "status"} {}
  // The name, its characters other than letters, digits, '_', '-' and '.' made '_' (a log
  // column, a command-line list item), made unique with a suffix.
  std::string Take(std::string wanted) {
    for (char& c : wanted) {
      if (!std::isalnum(static_cast<unsigned char>(c)) && c != '_' && c != '-' && c != '.') c = '_';
    }
    std::string name = wanted;
    for (int k = 2; taken_.contains(name); ++k) name = wanted + "_" + std::to_string(k);
    taken_.insert(name);
    return name;
  }

 private:
  std::set<std::string> taken_;
};

// One JSON value on one line, with spaces after ':' and ','.
std::string Inline(const Json& j) {
  if (j.is_object()) {
    std::string text = "{";
    for (auto it = j.begin(); it != j.end(); ++it) {
      text += (it == j.begin() ? "" : ", ") + Json(it.key()).dump() + ": " + Inline(it.value());
    }
    return text + "}";
  }
  if (j.is_array()) {
    std::string text = "[";
    for (std::size_t i = 0; i < j.size(); ++i) text += (i ? ", " : "") + Inline(j[i]);
    return text + "]";
  }
  return j.dump();
}

}  // namespace

StarterPlant MakeStarterPlant(const std::string& model_path) {
  InstallMujocoHandlers();
  const std::string where = Where(model_path);
  if (::access(model_path.c_str(), F_OK) != 0) {
    throw Error(where + ": cannot open the MJCF file: " + std::strerror(errno));
  }
  char error[1024] = "";
  mjModel* loaded = nullptr;
  CallMujoco(where, "mj_loadXML",
             [&] { loaded = mj_loadXML(model_path.c_str(), nullptr, error, sizeof(error)); });
  if (!loaded) {
    std::string message = error;
    std::replace(message.begin(), message.end(), '\n', ' ');
    throw Error(where + ": cannot load the MJCF file: " + message);
  }
  const std::unique_ptr<mjModel, void (*)(mjModel*)> model(loaded, mj_deleteModel);
  const mjModel* m = model.get();
  StarterPlant starter;
  NameSet names;
  std::vector<Json> states, actions;
  int unnamed_joints = 0, unnamed_actuators = 0;
  const auto state = [&](const std::string& name, const Json& fields) {
    Json s = {{"name", names.Take(name)}};
    s.update(fields);
    states.push_back(s);
  };

  // Joints: positions and velocities.
  for (int j = 0; j < m->njnt; ++j) {
    const char* raw = mj_id2name(m, mjOBJ_JOINT, j);
    if (!raw || !raw[0]) {
      ++unnamed_joints;
      continue;
    }
    const std::string joint = raw;
    const int type = m->jnt_type[j];
    if (type == mjJNT_HINGE || type == mjJNT_SLIDE) {
      state(joint + "_pos", {{"type", "joint_position"}, {"joint", joint}});
      state(joint + "_vel", {{"type", "joint_velocity"}, {"joint", joint}});
      continue;
    }
    if (type == mjJNT_FREE) {
      const std::string body = NameOf(m, mjOBJ_BODY, m->jnt_bodyid[j]);
      for (const char* c : {"x", "y", "z"}) {
        state(joint + "_" + c, {{"type", "joint_position"}, {"joint", joint}, {"component", c}});
      }
      if (mj_id2name(m, mjOBJ_BODY, m->jnt_bodyid[j])) {
        state(body + "_pitch", {{"type", "tilt"}, {"body", body}, {"angle", "pitch"}});
        state(body + "_roll", {{"type", "tilt"}, {"body", body}, {"angle", "roll"}});
        state(body + "_yaw", {{"type", "heading"}, {"body", body}});
      }
      for (const char* c : {"x", "y", "z", "rx", "ry", "rz"}) {
        state(joint + "_vel_" + c,
              {{"type", "joint_velocity"}, {"joint", joint}, {"component", c}});
      }
      continue;
    }
    for (const char* c : {"qw", "qx", "qy", "qz"}) {
      state(joint + "_" + c, {{"type", "joint_position"}, {"joint", joint}, {"component", c}});
    }
    for (const char* c : {"rx", "ry", "rz"}) {
      state(joint + "_vel_" + c, {{"type", "joint_velocity"}, {"joint", joint}, {"component", c}});
    }
  }
  // Sites, bodies and geoms: world positions (of a geom, its centre).
  const auto points = [&](int type, const char* kind) {
    const int count = type == mjOBJ_SITE ? m->nsite : type == mjOBJ_GEOM ? m->ngeom : m->nbody;
    for (int i = type == mjOBJ_BODY ? 1 : 0; i < count; ++i) {
      const char* raw = mj_id2name(m, type, i);
      if (!raw || !raw[0]) continue;
      if (type == mjOBJ_GEOM && m->geom_bodyid[i] == 0) continue;  // the world's never move
      for (const char* axis : {"x", "y", "z"}) {
        state(std::string(raw) + "_" + axis,
              {{"type", "point_position"}, {kind, raw}, {"axis", axis}});
      }
    }
  };
  points(mjOBJ_SITE, "site");
  points(mjOBJ_BODY, "body");
  points(mjOBJ_GEOM, "geom");
  // Sensors, component by component.
  int unnamed_sensors = 0;
  for (int s = 0; s < m->nsensor; ++s) {
    const char* raw = mj_id2name(m, mjOBJ_SENSOR, s);
    if (!raw || !raw[0]) {
      ++unnamed_sensors;
      continue;
    }
    for (int c = 0; c < m->sensor_dim[s]; ++c) {
      state(m->sensor_dim[s] == 1 ? std::string(raw) : std::string(raw) + "_" + std::to_string(c),
            {{"type", "sensor"}, {"sensor", raw}, {"component", c}});
    }
  }
  // Activations and control actions, per named actuator.
  std::vector<std::string> unlimited;
  for (int a = 0; a < m->nu; ++a) {
    const char* raw = mj_id2name(m, mjOBJ_ACTUATOR, a);
    if (!raw || !raw[0]) {
      ++unnamed_actuators;
      continue;
    }
    if (m->actuator_dyntype[a] != mjDYN_NONE) {
      state(std::string(raw) + "_act", {{"type", "activation"}, {"actuator", raw}});
    }
    double lo = -1.0, hi = 1.0;
    if (m->actuator_ctrllimited[a] && m->actuator_ctrlrange[2 * std::ptrdiff_t{a}] <
                                          m->actuator_ctrlrange[2 * std::ptrdiff_t{a} + 1]) {
      lo = m->actuator_ctrlrange[2 * std::ptrdiff_t{a}];
      hi = m->actuator_ctrlrange[2 * std::ptrdiff_t{a} + 1];
    } else {
      unlimited.push_back(raw);
    }
    Json action = {{"name", names.Take(raw)},
                   {"type", "control"},
                   {"kind", "torque"},
                   {"actuator", raw},
                   {"range", {lo, hi}}};
    actions.push_back(action);
  }

  // The action period: a whole number of physics steps near kStarterRateHz.
  const double dt = m->opt.timestep;
  const long steps = std::max(1L, std::lround(1.0 / (kStarterRateHz * dt)));
  const double rate = 1.0 / (static_cast<double>(steps) * dt);

  // The file, one state, action or knob a line.
  const std::string absolute = std::filesystem::absolute(model_path).lexically_normal().string();
  std::string text = "{\n  \"format\": \"cml-plant\",\n  \"version\": 1,\n";
  text += "  \"description\": " +
          Json("Starter plant file for " + absolute +
               " (cml plant --init): delete the states and actions you do not need, then add "
               "safe bounds, failure conditions, an inner loop and exploration bounds as "
               "docs/file-formats.md describes.")
              .dump() +
          ",\n";
  text += "  \"model\": " + Json(absolute).dump() + ",\n";
  text += "  \"action_rate_hz\": " + Json(rate).dump() + ",\n";
  const auto list = [&](const char* key, const std::vector<Json>& items, bool last) {
    text += std::string("  \"") + key + "\": [";
    for (std::size_t i = 0; i < items.size(); ++i) {
      text += std::string(i ? "," : "") + "\n    " + Inline(items[i]);
    }
    text += items.empty() ? "]" : "\n  ]";
    text += last ? "\n" : ",\n";
  };
  list("states", states, false);
  list("actions", actions, false);
  std::vector<Json> knobs = {{{"name", "gravity"}, {"type", "gravity"}},
                             {{"name", "mass_scale"}, {"type", "mass_scale"}}};
  if (m->nu > 0) knobs.push_back({{"name", "actuator_strength"}, {"type", "actuator_strength"}});
  list("knobs", knobs, true);
  text += "}\n";
  starter.json = text;

  // What the file leaves to the user.
  if (unnamed_joints + unnamed_actuators + unnamed_sensors > 0) {
    starter.notes.push_back(
        "left out, for want of a name in the MJCF (a plant file names everything): " +
        std::to_string(unnamed_joints) + " joints, " + std::to_string(unnamed_actuators) +
        " actuators, " + std::to_string(unnamed_sensors) + " sensors");
  }
  if (!unlimited.empty()) {
    starter.notes.push_back(
        "edit the range [-1, 1] of the actions of actuators without a "
        "ctrlrange: " +
        JoinNames(unlimited));
  }
  if (m->nkey > 0) {
    starter.notes.push_back("the model has " + std::to_string(m->nkey) +
                            " keyframes; the file starts from qpos0: add \"start\": "
                            "{\"keyframe\": \"<name>\"} to start from one");
  }
  starter.notes.push_back("action rate " + Json(rate).dump() + " Hz: " + std::to_string(steps) +
                          " physics steps of " + Num(dt) + " s");
  return starter;
}

}  // namespace cml::sim
