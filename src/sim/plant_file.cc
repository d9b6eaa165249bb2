// The plant file reader: JSON into PlantSpec, checking the file's own shape. Names are
// checked against the MJCF later, by Plant (plant.cc).
#include <filesystem>
#include <initializer_list>
#include <string>
#include <utility>

#include "cml/error.h"
#include "cml/io/model_json.h"
#include "cml/sim/plant_spec.h"
#include "json_reader.h"

namespace cml::sim {
namespace {

using io::Json;
using io::JsonReader;

// Joint values by name: {"hinge": 0.3, "free": {"z": 0.1, "pitch": 0.05}}.
std::vector<JointValueSpec> ReadJointValues(const JsonReader& r, const Json& j,
                                            const std::string& path) {
  if (!j.is_object())
    r.Fail(path, std::string("expected an object, got ") + JsonReader::TypeName(j));
  std::vector<JointValueSpec> out;
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string at = JsonReader::Child(path, Printable(it.key()));
    if (it->is_object()) {
      for (auto c = it->begin(); c != it->end(); ++c) {
        const std::string at_c = JsonReader::Child(at, Printable(c.key()));
        out.push_back({it.key(), c.key(), r.Number(*c, at_c), at_c});
      }
    } else {
      out.push_back({it.key(), "", r.Number(*it, at), at});
    }
  }
  return out;
}

CoordinateSpec ReadCoordinate(const JsonReader& r, const Json& j, const std::string& path,
                              bool with_value) {
  if (with_value) {
    r.Object(j, path, {"joint", "component", "of", "value"});
  } else {
    r.Object(j, path, {"joint", "component", "of"});
  }
  CoordinateSpec c;
  c.path = path;
  c.joint = r.String(r.Required(j, path, "joint"), JsonReader::Child(path, "joint"));
  if (const Json* v = r.Optional(j, "component")) {
    c.component = r.String(*v, JsonReader::Child(path, "component"));
  }
  c.velocity = r.Word(r.Required(j, path, "of"), JsonReader::Child(path, "of"),
                      {"position", "velocity"}) == "velocity";
  if (with_value)
    c.value = r.Number(r.Required(j, path, "value"), JsonReader::Child(path, "value"));
  return c;
}

// A weight given directly or as Bryson's 1 / excursion^2, exactly one of the two.
double ReadWeight(const JsonReader& r, const Json& j, const std::string& path, bool required) {
  const Json* weight = r.Optional(j, "weight");
  const Json* excursion = r.Optional(j, "excursion");
  if (weight && excursion) r.Fail(path, "give \"weight\" or \"excursion\", not both");
  if (weight) {
    const double w = r.Number(*weight, JsonReader::Child(path, "weight"));
    if (w < 0.0) r.Fail(JsonReader::Child(path, "weight"), "expected a weight >= 0");
    return w;
  }
  if (excursion) {
    const double e = r.Positive(*excursion, JsonReader::Child(path, "excursion"));
    return 1.0 / (e * e);
  }
  if (required) r.Fail(path, "missing field \"weight\" or \"excursion\" (or a \"q\" matrix)");
  return 0.0;
}

StateSpec ReadState(const JsonReader& r, const Json& j, const std::string& path) {
  r.Object(j, path,
           {"name", "type", "joint", "component", "site", "body", "geom", "offset", "axis", "frame",
            "target", "sensor", "angle", "unwrap", "actuator", "sensor_model", "safe"});
  StateSpec s;
  s.path = path;
  s.name = r.String(r.Required(j, path, "name"), JsonReader::Child(path, "name"));
  const std::string type = r.Word(r.Required(j, path, "type"), JsonReader::Child(path, "type"),
                                  {"joint_position", "joint_velocity", "point_position",
                                   "point_velocity", "sensor", "tilt", "heading", "activation"});
  // The fields each type uses; any other given is a mistake.
  std::vector<const char*> uses;
  const auto need = [&](const char* key) -> const Json& {
    uses.push_back(key);
    return r.Required(j, path, key);
  };
  const auto maybe = [&](const char* key) -> const Json* {
    uses.push_back(key);
    return r.Optional(j, key);
  };
  if (type == "joint_position" || type == "joint_velocity") {
    s.type = type == "joint_position" ? StateType::kJointPosition : StateType::kJointVelocity;
    s.joint = r.String(need("joint"), JsonReader::Child(path, "joint"));
    if (const Json* c = maybe("component"))
      s.component = r.String(*c, JsonReader::Child(path, "component"));
  } else if (type == "point_position" || type == "point_velocity") {
    s.type = type == "point_position" ? StateType::kPointPosition : StateType::kPointVelocity;
    for (const char* object : {"site", "body", "geom"}) {
      if (const Json* o = maybe(object)) {
        if (!s.object_type.empty()) r.Fail(path, "give one of \"site\", \"body\", \"geom\"");
        s.object_type = object;
        s.object = r.String(*o, JsonReader::Child(path, object));
      }
    }
    if (s.object_type.empty()) r.Fail(path, "missing field \"site\", \"body\" or \"geom\"");
    if (const Json* o = maybe("offset"))
      s.offset = r.Numbers(*o, JsonReader::Child(path, "offset"), 3);
    const Json& axis = need("axis");
    const std::string axis_path = JsonReader::Child(path, "axis");
    if (axis.is_string()) {
      const std::string a = r.Word(axis, axis_path, {"x", "y", "z"});
      s.axis = Eigen::Vector3d::Unit(a[0] - 'x');
    } else {
      s.axis = r.Numbers(axis, axis_path, 3);
      if (!(s.axis.norm() > 0.0)) r.Fail(axis_path, "expected a nonzero axis");
      s.axis.normalize();
    }
    // The frame: a body's name (its own axes), or {"body": name, "axes": "body" | "heading"}.
    if (const Json* f = maybe("frame")) {
      const std::string at = JsonReader::Child(path, "frame");
      if (f->is_object()) {
        r.Object(*f, at, {"body", "axes"});
        s.frame_path = JsonReader::Child(at, "body");
        s.frame = r.String(r.Required(*f, at, "body"), s.frame_path);
        if (const Json* axes = r.Optional(*f, "axes")) {
          s.frame_axes =
              r.Word(*axes, JsonReader::Child(at, "axes"), {"body", "heading"}) == "heading"
                  ? FrameAxes::kHeading
                  : FrameAxes::kBody;
        }
      } else if (f->is_string()) {
        s.frame_path = at;
        s.frame = r.String(*f, at);
      } else {
        r.Fail(at, std::string("expected a body's name or an object {\"body\", \"axes\"}, got ") +
                       JsonReader::TypeName(*f));
      }
    }
    // A target, for positions only: the value is the point's offset from it.
    if (s.type == StateType::kPointPosition) {
      if (const Json* t = maybe("target"))
        s.target = r.String(*t, JsonReader::Child(path, "target"));
    }
  } else if (type == "sensor") {
    s.type = StateType::kSensor;
    s.sensor = r.String(need("sensor"), JsonReader::Child(path, "sensor"));
    if (const Json* c = maybe("component")) {
      s.sensor_component =
          static_cast<int>(r.Integer(*c, JsonReader::Child(path, "component"), 0, 1 << 20));
    }
  } else if (type == "tilt" || type == "heading") {
    s.type = type == "tilt" ? StateType::kTilt : StateType::kHeading;
    s.body = r.String(need("body"), JsonReader::Child(path, "body"));
    if (type == "tilt") {
      s.angle = r.Word(need("angle"), JsonReader::Child(path, "angle"), {"pitch", "roll"});
    } else if (const Json* u = maybe("unwrap")) {
      s.unwrap = r.Boolean(*u, JsonReader::Child(path, "unwrap"));
    }
  } else {
    s.type = StateType::kActivation;
    s.actuator = r.String(need("actuator"), JsonReader::Child(path, "actuator"));
  }
  for (const char* key : {"joint", "component", "site", "body", "geom", "offset", "axis", "frame",
                          "target", "sensor", "angle", "unwrap", "actuator"}) {
    bool used = false;
    for (const char* u : uses) used = used || std::string_view(u) == key;
    if (!used && r.Optional(j, key)) {
      r.Fail(JsonReader::Child(path, key), "not a field of a state of type " + Quoted(type));
    }
  }
  if (const Json* m = r.Optional(j, "sensor_model")) {
    const std::string at = JsonReader::Child(path, "sensor_model");
    r.Object(*m, at, {"encoder_counts_per_rev", "noise_sd"});
    if (const Json* c = r.Optional(*m, "encoder_counts_per_rev")) {
      s.encoder_counts_per_rev = static_cast<int>(
          r.Integer(*c, JsonReader::Child(at, "encoder_counts_per_rev"), 2, 1L << 30));
      if (s.type != StateType::kJointPosition && s.type != StateType::kJointVelocity) {
        r.Fail(JsonReader::Child(at, "encoder_counts_per_rev"),
               "an encoder reads a joint: only for joint_position and joint_velocity states");
      }
    }
    if (const Json* n = r.Optional(*m, "noise_sd")) {
      s.noise_sd = r.Number(*n, JsonReader::Child(at, "noise_sd"));
      if (s.noise_sd < 0.0) r.Fail(JsonReader::Child(at, "noise_sd"), "expected a number >= 0");
    }
  }
  if (const Json* safe = r.Optional(j, "safe")) {
    std::tie(s.safe_min, s.safe_max) = r.Range(*safe, JsonReader::Child(path, "safe"));
  }
  return s;
}

ActionSpec ReadAction(const JsonReader& r, const Json& j, const std::string& path) {
  r.Object(j, path,
           {"name", "type", "kind", "range", "max_rate", "actuator", "targets",
            "velocity_actuators", "setpoints"});
  ActionSpec a;
  a.path = path;
  a.name = r.String(r.Required(j, path, "name"), JsonReader::Child(path, "name"));
  const std::string type = r.Word(r.Required(j, path, "type"), JsonReader::Child(path, "type"),
                                  {"control", "velocity_reference", "setpoint"});
  std::tie(a.min, a.max) = r.Range(r.Required(j, path, "range"), JsonReader::Child(path, "range"));
  if (const Json* rate = r.Optional(j, "max_rate")) {
    a.max_rate = r.Positive(*rate, JsonReader::Child(path, "max_rate"));
  }
  const auto forbid = [&](std::initializer_list<const char*> keys) {
    for (const char* key : keys) {
      if (r.Optional(j, key)) {
        r.Fail(JsonReader::Child(path, key), "not a field of an action of type " + Quoted(type));
      }
    }
  };
  if (type == "control") {
    a.type = ActionType::kControl;
    a.kind = ActionKind::kTorque;
    a.actuator = r.String(r.Required(j, path, "actuator"), JsonReader::Child(path, "actuator"));
    forbid({"targets", "velocity_actuators", "setpoints"});
  } else if (type == "velocity_reference") {
    a.type = ActionType::kVelocityReference;
    a.kind = ActionKind::kVelocity;
    a.targets = r.Strings(r.Required(j, path, "targets"), JsonReader::Child(path, "targets"));
    if (a.targets.empty())
      r.Fail(JsonReader::Child(path, "targets"), "expected at least one actuator");
    if (const Json* v = r.Optional(j, "velocity_actuators")) {
      a.velocity_actuators = r.Strings(*v, JsonReader::Child(path, "velocity_actuators"));
    }
    forbid({"actuator", "setpoints"});
  } else {
    a.type = ActionType::kSetpoint;
    const std::string at = JsonReader::Child(path, "setpoints");
    const Json& list = r.Array(r.Required(j, path, "setpoints"), at);
    if (list.empty()) r.Fail(at, "expected at least one inner-loop state");
    for (std::size_t i = 0; i < list.size(); ++i) {
      const std::string item = JsonReader::Item(at, i);
      r.Object(list[i], item, {"state", "gain"});
      SetpointSpec sp;
      sp.state = r.String(r.Required(list[i], item, "state"), JsonReader::Child(item, "state"));
      if (const Json* g = r.Optional(list[i], "gain"))
        sp.gain = r.Number(*g, JsonReader::Child(item, "gain"));
      a.setpoints.push_back(sp);
    }
    forbid({"actuator", "targets", "velocity_actuators"});
    if (!r.Optional(j, "kind")) {
      r.Fail(JsonReader::Child(path, "kind"),
             "missing field: a setpoint's kind, \"velocity\" or \"torque\", must be given");
    }
  }
  if (const Json* k = r.Optional(j, "kind")) {
    a.kind = ParseActionKind(r.Word(*k, JsonReader::Child(path, "kind"), {"velocity", "torque"}));
  }
  return a;
}

LqrVariantSpec ReadVariant(const JsonReader& r, const Json& j, const std::string& path,
                           std::size_t actuators) {
  r.Object(j, path, {"name", "states", "input_excursions", "input_weights", "q", "r"});
  LqrVariantSpec v;
  v.path = path;
  v.name = r.String(r.Required(j, path, "name"), JsonReader::Child(path, "name"));
  const bool full_q = r.Optional(j, "q") != nullptr;
  const std::string states_path = JsonReader::Child(path, "states");
  const Json& states = r.Array(r.Required(j, path, "states"), states_path);
  if (states.empty()) r.Fail(states_path, "expected at least one state");
  for (std::size_t i = 0; i < states.size(); ++i) {
    const std::string at = JsonReader::Item(states_path, i);
    const Json& s = r.Object(
        states[i], at,
        {"name", "state", "integral_of", "coordinate", "lift", "reference", "weight", "excursion"});
    LqrStateSpec ls;
    ls.path = at;
    ls.name = r.String(r.Required(s, at, "name"), JsonReader::Child(at, "name"));
    const Json* state = r.Optional(s, "state");
    const Json* integral = r.Optional(s, "integral_of");
    if (!state == !integral)
      r.Fail(at, "give \"state\" (fed back) or \"integral_of\", one of them");
    if (state) {
      ls.state = r.String(*state, JsonReader::Child(at, "state"));
      ls.coordinate = ReadCoordinate(r, r.Required(s, at, "coordinate"),
                                     JsonReader::Child(at, "coordinate"), false);
      if (const Json* lift = r.Optional(s, "lift")) {
        const std::string lift_path = JsonReader::Child(at, "lift");
        for (std::size_t k = 0; k < r.Array(*lift, lift_path).size(); ++k) {
          ls.lift.push_back(ReadCoordinate(r, (*lift)[k], JsonReader::Item(lift_path, k), true));
        }
      }
      if (const Json* ref = r.Optional(s, "reference")) {
        if (ref->is_string()) {
          r.Word(*ref, JsonReader::Child(at, "reference"), {"hold"});
          ls.hold = true;
        } else {
          ls.reference = r.Number(*ref, JsonReader::Child(at, "reference"));
        }
      }
    } else {
      ls.integral_of = r.String(*integral, JsonReader::Child(at, "integral_of"));
      for (const char* key : {"coordinate", "lift", "reference"}) {
        if (r.Optional(s, key)) {
          r.Fail(JsonReader::Child(at, key), "not a field of an integral state");
        }
      }
    }
    ls.weight = ReadWeight(r, s, at, !full_q);
    for (const LqrStateSpec& other : v.states) {
      if (other.name == ls.name)
        r.Fail(JsonReader::Child(at, "name"), "duplicate name " + Quoted(ls.name));
    }
    v.states.push_back(ls);
  }
  const long n = static_cast<long>(v.states.size());
  const long m = static_cast<long>(actuators);
  if (full_q) v.q = r.SymmetricMatrix(*r.Optional(j, "q"), JsonReader::Child(path, "q"), n, n);
  // Input weights: excursions, weights or a full R.
  const Json* excursions = r.Optional(j, "input_excursions");
  const Json* weights = r.Optional(j, "input_weights");
  const Json* full_r = r.Optional(j, "r");
  if ((excursions != nullptr) + (weights != nullptr) + (full_r != nullptr) != 1) {
    r.Fail(path, "give one of \"input_excursions\", \"input_weights\", \"r\"");
  }
  if (excursions) {
    const std::string at = JsonReader::Child(path, "input_excursions");
    const Eigen::VectorXd e = r.Numbers(*excursions, at, m);
    v.input_weights.resize(m);
    for (long i = 0; i < m; ++i) {
      if (!(e[i] > 0.0)) r.Fail(JsonReader::Item(at, i), "expected a number > 0");
      v.input_weights[i] = 1.0 / (e[i] * e[i]);
    }
  } else if (weights) {
    const std::string at = JsonReader::Child(path, "input_weights");
    v.input_weights = r.Numbers(*weights, at, m);
    for (long i = 0; i < m; ++i) {
      if (!(v.input_weights[i] > 0.0)) r.Fail(JsonReader::Item(at, i), "expected a number > 0");
    }
  } else {
    v.r = r.SymmetricMatrix(*full_r, JsonReader::Child(path, "r"), m, m);
  }
  return v;
}

InnerLoopSpec ReadInnerLoop(const JsonReader& r, const Json& j, const std::string& path) {
  r.Object(
      j, path,
      {"type", "rate_hz", "actuators", "linearization", "control_offset", "variant", "variants"});
  InnerLoopSpec loop;
  loop.enabled = true;
  loop.path = path;
  r.Word(r.Required(j, path, "type"), JsonReader::Child(path, "type"), {"lqr"});
  loop.rate_hz = r.Positive(r.Required(j, path, "rate_hz"), JsonReader::Child(path, "rate_hz"));
  loop.actuators =
      r.Strings(r.Required(j, path, "actuators"), JsonReader::Child(path, "actuators"));
  if (loop.actuators.empty()) r.Fail(JsonReader::Child(path, "actuators"), "expected at least one");
  if (const Json* lin = r.Optional(j, "linearization")) {
    const std::string at = JsonReader::Child(path, "linearization");
    r.Object(*lin, at, {"joints", "epsilon"});
    if (const Json* joints = r.Optional(*lin, "joints")) {
      loop.linearization.joints = ReadJointValues(r, *joints, JsonReader::Child(at, "joints"));
    }
    if (const Json* eps = r.Optional(*lin, "epsilon")) {
      loop.epsilon = r.Positive(*eps, JsonReader::Child(at, "epsilon"));
    }
  }
  if (const Json* offset = r.Optional(j, "control_offset")) {
    loop.inverse_dynamics_offset = r.Word(*offset, JsonReader::Child(path, "control_offset"),
                                          {"zero", "inverse_dynamics"}) == "inverse_dynamics";
  }
  const std::string variants_path = JsonReader::Child(path, "variants");
  const Json& variants = r.Array(r.Required(j, path, "variants"), variants_path);
  if (variants.empty()) r.Fail(variants_path, "expected at least one variant");
  for (std::size_t i = 0; i < variants.size(); ++i) {
    LqrVariantSpec v =
        ReadVariant(r, variants[i], JsonReader::Item(variants_path, i), loop.actuators.size());
    for (const LqrVariantSpec& other : loop.variants) {
      if (other.name == v.name) {
        r.Fail(JsonReader::Child(v.path, "name"), "duplicate variant name " + Quoted(v.name));
      }
    }
    loop.variants.push_back(std::move(v));
  }
  loop.initial_variant = loop.variants.front().name;
  if (const Json* variant = r.Optional(j, "variant")) {
    loop.initial_variant = r.String(*variant, JsonReader::Child(path, "variant"));
    bool found = false;
    std::vector<std::string> names;
    for (const LqrVariantSpec& v : loop.variants) {
      found = found || v.name == loop.initial_variant;
      names.push_back(v.name);
    }
    if (!found) {
      r.Fail(JsonReader::Child(path, "variant"), "no variant named " +
                                                     Quoted(loop.initial_variant) +
                                                     "; the variants are " + JoinNames(names));
    }
  }
  return loop;
}

FailureSpec ReadFailure(const JsonReader& r, const Json& j, const std::string& path) {
  r.Object(j, path, {"tilt", "floor_contact", "safe_bounds", "warnings"});
  FailureSpec f;
  f.path = path;
  if (const Json* tilt = r.Optional(j, "tilt")) {
    const std::string at = JsonReader::Child(path, "tilt");
    r.Object(*tilt, at, {"body", "max_rad"});
    f.tilt.body = r.String(r.Required(*tilt, at, "body"), JsonReader::Child(at, "body"));
    f.tilt.max_rad = r.Positive(r.Required(*tilt, at, "max_rad"), JsonReader::Child(at, "max_rad"));
  }
  if (const Json* floor = r.Optional(j, "floor_contact")) {
    const std::string at = JsonReader::Child(path, "floor_contact");
    f.floor_contact.path = at;
    r.Object(*floor, at, {"floor", "geoms", "except_bodies"});
    f.floor_contact.floor =
        r.String(r.Required(*floor, at, "floor"), JsonReader::Child(at, "floor"));
    const Json* geoms = r.Optional(*floor, "geoms");
    const Json* except = r.Optional(*floor, "except_bodies");
    if (!geoms == !except) r.Fail(at, "give \"geoms\" (that must not touch) or \"except_bodies\"");
    if (geoms) f.floor_contact.geoms = r.Strings(*geoms, JsonReader::Child(at, "geoms"));
    if (except) f.floor_contact.except = r.Strings(*except, JsonReader::Child(at, "except_bodies"));
  }
  if (const Json* b = r.Optional(j, "safe_bounds")) {
    f.safe_bounds = r.Boolean(*b, JsonReader::Child(path, "safe_bounds"));
  }
  if (const Json* w = r.Optional(j, "warnings")) {
    f.warnings = r.Boolean(*w, JsonReader::Child(path, "warnings"));
  }
  return f;
}

KnobSpec ReadKnob(const JsonReader& r, const Json& j, const std::string& path) {
  r.Object(j, path,
           {"name", "type", "geoms", "bodies", "actuators", "at", "direction", "duration_s"});
  KnobSpec k;
  k.path = path;
  k.name = r.String(r.Required(j, path, "name"), JsonReader::Child(path, "name"));
  const std::string type = r.Word(
      r.Required(j, path, "type"), JsonReader::Child(path, "type"),
      {"friction", "mass_scale", "payload", "gravity", "slope", "actuator_strength", "impulse"});
  const char* list = nullptr;
  if (type == "friction") {
    k.type = KnobType::kFriction;
    list = "geoms";
  } else if (type == "mass_scale") {
    k.type = KnobType::kMassScale;
    list = "bodies";
  } else if (type == "payload") {
    k.type = KnobType::kPayload;
    list = "bodies";
  } else if (type == "gravity") {
    k.type = KnobType::kGravity;
  } else if (type == "slope") {
    k.type = KnobType::kSlope;
  } else if (type == "impulse") {
    k.type = KnobType::kImpulse;
    list = "bodies";
  } else {
    k.type = KnobType::kActuatorStrength;
    list = "actuators";
  }
  for (const char* key : {"geoms", "bodies", "actuators"}) {
    const Json* names = r.Optional(j, key);
    if (!names) continue;
    if (!list || std::string_view(list) != key) {
      r.Fail(JsonReader::Child(path, key), "not a field of a knob of type " + Quoted(type));
    }
    k.names = r.Strings(*names, JsonReader::Child(path, key));
  }
  if (k.type == KnobType::kFriction && k.names.empty()) {
    r.Fail(JsonReader::Child(path, "geoms"), "missing field: a friction knob names its geoms");
  }
  if (k.type == KnobType::kPayload && k.names.size() != 1) {
    r.Fail(JsonReader::Child(path, "bodies"),
           "a payload knob names one body (the one it rides on)");
  }
  if (const Json* at = r.Optional(j, "at")) {
    if (k.type != KnobType::kPayload) {
      r.Fail(JsonReader::Child(path, "at"), "not a field of a knob of type " + Quoted(type));
    }
    k.has_at = true;
    k.at = r.Numbers(*at, JsonReader::Child(path, "at"), 3);
  }
  for (const char* key : {"direction", "duration_s"}) {
    if (k.type != KnobType::kImpulse && r.Optional(j, key)) {
      r.Fail(JsonReader::Child(path, key), "not a field of a knob of type " + Quoted(type));
    }
  }
  if (k.type == KnobType::kImpulse) {
    if (k.names.size() != 1) {
      r.Fail(JsonReader::Child(path, "bodies"), "an impulse knob names one body (the one pushed)");
    }
    const std::string at = JsonReader::Child(path, "direction");
    k.direction = r.Numbers(r.Required(j, path, "direction"), at, 3);
    if (!(k.direction.norm() > 0.0)) r.Fail(at, "expected a direction of nonzero length");
    if (const Json* d = r.Optional(j, "duration_s")) {
      k.duration_s = r.Positive(*d, JsonReader::Child(path, "duration_s"));
    }
  }
  return k;
}

ExplorationSpec ReadExploration(const JsonReader& r, const Json& j, const std::string& path) {
  r.Object(j, path, {"actions", "safety"});
  ExplorationSpec e;
  e.enabled = true;
  e.path = path;
  const std::string at = JsonReader::Child(path, "actions");
  const Json& actions = r.Array(r.Required(j, path, "actions"), at);
  for (std::size_t i = 0; i < actions.size(); ++i) {
    const std::string item = JsonReader::Item(at, i);
    r.Object(actions[i], item, {"action", "range", "hold_steps", "position"});
    ExplorationActionSpec a;
    a.path = item;
    a.action = r.String(r.Required(actions[i], item, "action"), JsonReader::Child(item, "action"));
    std::tie(a.min, a.max) =
        r.Range(r.Required(actions[i], item, "range"), JsonReader::Child(item, "range"));
    const std::string hold = JsonReader::Child(item, "hold_steps");
    const Json& steps = r.Array(r.Required(actions[i], item, "hold_steps"), hold, 2);
    a.min_hold_steps = static_cast<int>(r.Integer(steps[0], JsonReader::Item(hold, 0), 1, 1 << 20));
    a.max_hold_steps =
        static_cast<int>(r.Integer(steps[1], JsonReader::Item(hold, 1), a.min_hold_steps, 1 << 20));
    if (const Json* p = r.Optional(actions[i], "position")) {
      const std::string at_position = JsonReader::Child(item, "position");
      r.Object(*p, at_position, {"state", "range"});
      a.position_state =
          r.String(r.Required(*p, at_position, "state"), JsonReader::Child(at_position, "state"));
      std::tie(a.position_min, a.position_max) =
          r.Range(r.Required(*p, at_position, "range"), JsonReader::Child(at_position, "range"));
    }
    e.actions.push_back(a);
  }
  if (const Json* s = r.Optional(j, "safety")) {
    const std::string at_safety = JsonReader::Child(path, "safety");
    r.Object(*s, at_safety, {"state", "max_abs", "return_gain"});
    e.safety.path = at_safety;
    e.safety.state =
        r.String(r.Required(*s, at_safety, "state"), JsonReader::Child(at_safety, "state"));
    e.safety.max_abs =
        r.Positive(r.Required(*s, at_safety, "max_abs"), JsonReader::Child(at_safety, "max_abs"));
    e.safety.return_gain = r.Positive(r.Required(*s, at_safety, "return_gain"),
                                      JsonReader::Child(at_safety, "return_gain"));
  }
  return e;
}

// A target: {"name": ..., "position": [x, y, z]} (world frame, the default of every run).
TargetSpec ReadTarget(const JsonReader& r, const Json& j, const std::string& path) {
  r.Object(j, path, {"name", "position"});
  TargetSpec t;
  t.path = path;
  t.name = r.String(r.Required(j, path, "name"), JsonReader::Child(path, "name"));
  t.position = r.Numbers(r.Required(j, path, "position"), JsonReader::Child(path, "position"), 3);
  return t;
}

PerturbationSpec ReadPerturbation(const JsonReader& r, const Json& j, const std::string& path) {
  r.Object(j, path, {"body", "time_s", "duration_s", "force", "torque"});
  PerturbationSpec p;
  p.path = path;
  p.body = r.String(r.Required(j, path, "body"), JsonReader::Child(path, "body"));
  p.time_s = r.Number(r.Required(j, path, "time_s"), JsonReader::Child(path, "time_s"));
  if (p.time_s < 0.0) r.Fail(JsonReader::Child(path, "time_s"), "expected a time >= 0");
  p.duration_s =
      r.Positive(r.Required(j, path, "duration_s"), JsonReader::Child(path, "duration_s"));
  if (const Json* f = r.Optional(j, "force"))
    p.force = r.Numbers(*f, JsonReader::Child(path, "force"), 3);
  if (const Json* t = r.Optional(j, "torque")) {
    p.torque = r.Numbers(*t, JsonReader::Child(path, "torque"), 3);
  }
  return p;
}

// Names must be unique within a list (states, actions, knobs).
template <typename Item>
void CheckUnique(const JsonReader& r, const std::vector<Item>& items) {
  for (std::size_t i = 0; i < items.size(); ++i) {
    for (std::size_t k = 0; k < i; ++k) {
      if (items[k].name == items[i].name) {
        r.Fail(JsonReader::Child(items[i].path, "name"),
               "duplicate name " + Quoted(items[i].name) + " (also " + items[k].path + ")");
      }
    }
  }
}

}  // namespace

const char* ToString(StateType type) {
  switch (type) {
    case StateType::kJointPosition:
      return "joint_position";
    case StateType::kJointVelocity:
      return "joint_velocity";
    case StateType::kPointPosition:
      return "point_position";
    case StateType::kPointVelocity:
      return "point_velocity";
    case StateType::kSensor:
      return "sensor";
    case StateType::kTilt:
      return "tilt";
    case StateType::kHeading:
      return "heading";
    case StateType::kActivation:
      return "activation";
  }
  return "unknown";
}

const char* ToString(ActionType type) {
  switch (type) {
    case ActionType::kControl:
      return "control";
    case ActionType::kVelocityReference:
      return "velocity_reference";
    case ActionType::kSetpoint:
      return "setpoint";
  }
  return "unknown";
}

const char* ToString(KnobType type) {
  switch (type) {
    case KnobType::kFriction:
      return "friction";
    case KnobType::kMassScale:
      return "mass_scale";
    case KnobType::kPayload:
      return "payload";
    case KnobType::kGravity:
      return "gravity";
    case KnobType::kSlope:
      return "slope";
    case KnobType::kActuatorStrength:
      return "actuator_strength";
    case KnobType::kImpulse:
      return "impulse";
  }
  return "unknown";
}

PlantSpec ParsePlantJson(std::string_view text, const std::string& source) {
  const Json j = io::ParseJsonText(text, source);
  const JsonReader r(source, io::EmptyStrings::kRejected);

  // Format and version first: anything else may differ between versions.
  r.Object(j, "",
           {"format", "version", "model", "timestep_s", "noslip_iterations", "action_rate_hz",
            "noise_seed", "states", "actions", "targets", "inner_loop", "start", "failure", "knobs",
            "exploration", "perturbations", "description"});
  const std::string format = r.String(r.Required(j, "", "format"), "format");
  if (format != kPlantFormat) {
    r.Fail("format", "expected \"" + std::string(kPlantFormat) + "\", got " + Quoted(format) +
                         ": this is not a cml plant file");
  }
  const long version = r.Integer(r.Required(j, "", "version"), "version", 0, 1L << 30);
  if (version != kPlantVersion) {
    r.Fail("version", "plant file version " + std::to_string(version) +
                          " is not supported; this cml reads version " +
                          std::to_string(kPlantVersion));
  }
  if (const Json* d = r.Optional(j, "description")) r.String(*d, "description");

  PlantSpec spec;
  spec.source = source;
  // The MJCF, relative to the plant file's folder.
  const std::filesystem::path model = r.String(r.Required(j, "", "model"), "model");
  spec.model_path = model.is_absolute()
                        ? model.string()
                        : (std::filesystem::path(source).parent_path() / model).string();
  if (const Json* t = r.Optional(j, "timestep_s")) spec.timestep_s = r.Positive(*t, "timestep_s");
  if (const Json* n = r.Optional(j, "noslip_iterations")) {
    spec.noslip_iterations = static_cast<int>(r.Integer(*n, "noslip_iterations", 0, 1000));
  }
  spec.action_rate_hz = r.Positive(r.Required(j, "", "action_rate_hz"), "action_rate_hz");
  if (const Json* s = r.Optional(j, "noise_seed")) {
    spec.noise_seed = static_cast<std::uint64_t>(r.Integer(*s, "noise_seed", 0, 1L << 62));
  }

  // States and actions, in the plant's order.
  const Json& states = r.Array(r.Required(j, "", "states"), "states");
  if (states.empty()) r.Fail("states", "expected at least one state");
  for (std::size_t i = 0; i < states.size(); ++i) {
    spec.states.push_back(ReadState(r, states[i], JsonReader::Item("states", i)));
  }
  CheckUnique(r, spec.states);
  const Json& actions = r.Array(r.Required(j, "", "actions"), "actions");
  for (std::size_t i = 0; i < actions.size(); ++i) {
    spec.actions.push_back(ReadAction(r, actions[i], JsonReader::Item("actions", i)));
  }
  CheckUnique(r, spec.actions);
  // States and actions are the columns of logs and runs, beside t, episode and status.
  for (const ActionSpec& a : spec.actions) {
    for (const StateSpec& s : spec.states) {
      if (s.name == a.name) {
        r.Fail(JsonReader::Child(a.path, "name"),
               "duplicate name " + Quoted(a.name) + " (also " + s.path + ")");
      }
    }
  }
  const auto check_reserved = [&](const std::string& name, const std::string& path) {
    for (const char* reserved : {"t", "episode", "status"}) {
      if (name == reserved) {
        r.Fail(JsonReader::Child(path, "name"), "the name " + Quoted(name) +
                                                    " is taken by a column of logs and runs (t, "
                                                    "episode, status)");
      }
    }
  };
  for (const StateSpec& s : spec.states) check_reserved(s.name, s.path);
  for (const ActionSpec& a : spec.actions) check_reserved(a.name, a.path);
  // Targets: names of their own (not columns), each a world point.
  if (const Json* targets = r.Optional(j, "targets")) {
    for (std::size_t i = 0; i < r.Array(*targets, "targets").size(); ++i) {
      spec.targets.push_back(ReadTarget(r, (*targets)[i], JsonReader::Item("targets", i)));
    }
    CheckUnique(r, spec.targets);
  }

  if (const Json* loop = r.Optional(j, "inner_loop")) {
    spec.inner_loop = ReadInnerLoop(r, *loop, "inner_loop");
  }

  // Start pose and its settle.
  if (const Json* start = r.Optional(j, "start")) {
    r.Object(*start, "start", {"keyframe", "joints", "settle"});
    if (const Json* k = r.Optional(*start, "keyframe")) {
      spec.start.keyframe = r.String(*k, "start.keyframe");
    }
    if (const Json* joints = r.Optional(*start, "joints")) {
      spec.start.joints = ReadJointValues(r, *joints, "start.joints");
    }
    if (const Json* settle = r.Optional(*start, "settle")) {
      const std::string at = "start.settle";
      r.Object(*settle, at, {"joint", "component", "method", "seconds", "search"});
      spec.settle.enabled = true;
      spec.settle.path = at;
      spec.settle.joint = r.String(r.Required(*settle, at, "joint"), at + ".joint");
      if (const Json* c = r.Optional(*settle, "component")) {
        spec.settle.component = r.String(*c, at + ".component");
      }
      if (const Json* m = r.Optional(*settle, "method")) {
        spec.settle.inverse_dynamics =
            r.Word(*m, at + ".method", {"drop", "inverse_dynamics"}) == "inverse_dynamics";
      }
      const char* used = spec.settle.inverse_dynamics ? "search" : "seconds";
      const char* unused = spec.settle.inverse_dynamics ? "seconds" : "search";
      if (r.Optional(*settle, unused)) {
        r.Fail(at + "." + unused,
               std::string("not a field of the settle method ") +
                   (spec.settle.inverse_dynamics ? "'inverse_dynamics'" : "'drop'"));
      }
      if (spec.settle.inverse_dynamics) {
        std::tie(spec.settle.search_min, spec.settle.search_max) =
            r.Range(r.Required(*settle, at, used), at + ".search");
      } else {
        spec.settle.seconds = r.Positive(r.Required(*settle, at, used), at + ".seconds");
      }
    }
  }

  if (const Json* f = r.Optional(j, "failure")) spec.failure = ReadFailure(r, *f, "failure");
  if (const Json* knobs = r.Optional(j, "knobs")) {
    for (std::size_t i = 0; i < r.Array(*knobs, "knobs").size(); ++i) {
      spec.knobs.push_back(ReadKnob(r, (*knobs)[i], JsonReader::Item("knobs", i)));
    }
    CheckUnique(r, spec.knobs);
  }
  if (const Json* e = r.Optional(j, "exploration")) {
    spec.exploration = ReadExploration(r, *e, "exploration");
  }
  if (const Json* p = r.Optional(j, "perturbations")) {
    for (std::size_t i = 0; i < r.Array(*p, "perturbations").size(); ++i) {
      spec.perturbations.push_back(
          ReadPerturbation(r, (*p)[i], JsonReader::Item("perturbations", i)));
    }
  }
  return spec;
}

PlantSpec ReadPlantFile(const std::string& path) {
  return ParsePlantJson(io::ReadTextFile(path), path);
}

}  // namespace cml::sim
