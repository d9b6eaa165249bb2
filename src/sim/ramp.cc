// The paper's ramp experiment on the plant layer (ramp.h): three RunEpisode runs of the uBot
// plant on its slope knob.
#include "cml/sim/ramp.h"

#include <mujoco/mujoco.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <memory>
#include <numbers>
#include <utility>

#include "cml/error.h"
#include "cml/sim/oracle.h"
#include "cml/sim/paper_plant.h"
#include "cml/sim/runner.h"

namespace cml::sim {
namespace {

// The uBot's names the experiment reads (plants/ubot5.json).
constexpr const char* kRootJoint = "root";
constexpr const char* kSlopeKnob = "slope_deg";
constexpr const char* kDefaultVariant = "default";
constexpr const char* kPositionVariant = "position_holding";
constexpr const char* kSeriesStates[] = {"pitch", "wheel_left_vel", "wheel_right_vel",
                                         "shoulder_left_pos", "shoulder_right_pos"};
constexpr const char* kShoulderActions[] = {"shoulder_left_vel_ref", "shoulder_right_vel_ref"};
constexpr const char* kShoulderJoints[] = {"shoulder_left", "shoulder_right"};
// The wheels (joints and geoms of the same names), for their slip.
constexpr const char* kWheels[] = {"wheel_left", "wheel_right"};
// The root's pose components a start may give: its position and its pitch.
constexpr const char* kRootComponents[] = {"x", "y", "z", "pitch"};

void Require(bool ok, const std::string& message) {
  if (!ok) throw Error("RampOptions." + message);
}

bool Contains(const auto& names, std::string_view name) {
  return std::find(std::begin(names), std::end(names), name) != std::end(names);
}

// Names in a that are not in b, joined by ", ".
std::string Missing(const std::vector<std::string>& a, const std::vector<std::string>& b) {
  std::string out;
  for (const auto& name : a) {
    if (!Contains(b, name)) out += (out.empty() ? "" : ", ") + name;
  }
  return out;
}

// Appends the shortest text that reads back to the same double.
void AppendNumber(std::string& out, double value) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, value);
  out.append(buffer, result.ptr);
}

// The free joint the robot rolls on, checked.
int RootJoint(const Plant& plant) {
  const int root = mj_name2id(plant.model(), mjOBJ_JOINT, kRootJoint);
  if (root < 0 || plant.model()->jnt_type[root] != mjJNT_FREE) {
    throw Error("the ramp experiment needs a free joint named '" + std::string(kRootJoint) +
                "' in the MJCF of the plant " + Quoted(plant.source()) + " (as models/ubot5.xml)");
  }
  return root;
}

// The last value pose gives for joint.component, else fallback.
double PoseValue(const PlantPose& pose, std::string_view joint, std::string_view component,
                 double fallback) {
  double value = fallback;
  for (const PlantPose::Value& v : pose.joints) {
    if (v.joint == joint && v.component == component) value = v.value;
  }
  return value;
}

// The start as the paper describes it: options.start over the plant's start pose, whose root is
// turned about y only (pitch from its quaternion w, y).
RampStart ResolveStart(const Plant& plant, const PlantPose& start) {
  const mjModel* m = plant.model();
  const Eigen::VectorXd& q0 = plant.start_qpos();
  const int root = m->jnt_qposadr[RootJoint(plant)];
  RampStart s;
  s.pitch_rad = PoseValue(start, kRootJoint, "pitch", 2.0 * std::atan2(q0[root + 5], q0[root + 3]));
  s.ground_position_m = PoseValue(start, kRootJoint, "x", q0[root]);
  double* shoulders[2] = {&s.shoulder_left_rad, &s.shoulder_right_rad};
  for (int side = 0; side < 2; ++side) {
    const int joint = mj_name2id(m, mjOBJ_JOINT, kShoulderJoints[side]);
    const double at_start = joint < 0 ? 0.0 : q0[m->jnt_qposadr[joint]];
    *shoulders[side] = PoseValue(start, kShoulderJoints[side], "", at_start);
  }
  return s;
}

// The start on the slope: the plant's poses are in its floor's frame, so the root's pitch from
// the gravity vertical is turned by the slope (the body angle to the floor is pitch + slope). The
// values keep their places (a reset's message names them by index); the pitch is added when
// the start does not give it.
PlantPose PoseOnSlope(const Plant& plant, const RampOptions& options) {
  const double slope_rad = options.slope_deg * std::numbers::pi / 180.0;
  const double pitch = ResolveStart(plant, options.start).pitch_rad + slope_rad;
  PlantPose pose;
  bool given = false;
  for (const PlantPose::Value& v : options.start.joints) {
    const bool root_pitch = v.joint == kRootJoint && v.component == "pitch";
    given |= root_pitch;
    pose.Set(v.joint, v.component, root_pitch ? pitch : v.value);
  }
  if (!given) pose.Set(kRootJoint, "pitch", pitch);
  return pose;
}

// "10", "0.5": the shortest text that reads back to the same double.
std::string Text(double value) {
  std::string out;
  AppendNumber(out, value);
  return out;
}

// "root.pitch = 0, shoulder_left = 0.2".
std::string PoseText(const PlantPose& pose) {
  std::string out;
  for (const PlantPose::Value& v : pose.joints) {
    out += (out.empty() ? "" : ", ") + v.joint + (v.component.empty() ? "" : "." + v.component) +
           " = " + Text(v.value);
  }
  return out.empty() ? "the plant's start pose" : out;
}

// What the series reads, as RunEpisode channels: the root's position and velocity along the
// ramp (x: uphill) and the inner loop's wheel torques.
std::vector<EpisodeChannel> RampChannels(const Plant& plant) {
  const int root = RootJoint(plant);
  const int qpos = plant.model()->jnt_qposadr[root];
  const int dof = plant.model()->jnt_dofadr[root];
  // The wheels' slip: the root's speed along x less the mean rim speed r (omega_wheel +
  // omega_y), the root's angular velocity in its own frame (the wheels turn about its y axis);
  // 0 when the plant has no such wheels.
  const mjModel* m = plant.model();
  int wheel_dof[2] = {-1, -1};
  double radius = 0.0;
  for (int side = 0; side < 2; ++side) {
    const int joint = mj_name2id(m, mjOBJ_JOINT, kWheels[side]);
    const int geom = mj_name2id(m, mjOBJ_GEOM, kWheels[side]);
    if (joint < 0 || geom < 0) return {};
    wheel_dof[side] = m->jnt_dofadr[joint];
    radius += 0.5 * m->geom_size[3 * std::ptrdiff_t{geom}];
  }
  const auto slip = [dof, radius, left = wheel_dof[0], right = wheel_dof[1]](const PlantRun& run) {
    if (left < 0) return 0.0;
    const double* v = run.data()->qvel;
    return v[dof] - radius * (0.5 * (v[left] + v[right]) + v[dof + 4]);
  };
  return {
      {"ground_position_m", [qpos](const PlantRun& run) { return run.data()->qpos[qpos]; }},
      {"ground_speed_mps", [dof](const PlantRun& run) { return run.data()->qvel[dof]; }},
      {"wheel_left_torque", [](const PlantRun& run) { return run.inner_loop_controls()[0]; }},
      {"wheel_right_torque", [](const PlantRun& run) { return run.inner_loop_controls()[1]; }},
      {"slip_mps", slip},
  };
}

// The condition's series from its episode record: every row, less the failed state after a
// failure; t = k x the action period (the record's t is k / rate, which differs from it in the
// last bit in about one row in eight).
RampSeries SeriesOf(const Plant& plant, const EpisodeResult& episode) {
  const EpisodeRecord& r = episode.record;
  const auto n_s = static_cast<std::size_t>(plant.state_names().size());
  const auto n_a = static_cast<std::size_t>(plant.action_names().size());
  const auto state = [&](const char* name) {
    return 1 + static_cast<std::size_t>(plant.state_index(name));
  };
  const std::size_t pitch = state("pitch"), wheel_left = state("wheel_left_vel"),
                    wheel_right = state("wheel_right_vel"),
                    shoulder_left = state("shoulder_left_pos"),
                    shoulder_right = state("shoulder_right_pos");
  const std::size_t action_left =
      1 + n_s + static_cast<std::size_t>(plant.action_index(kShoulderActions[0]));
  const std::size_t action_right =
      1 + n_s + static_cast<std::size_t>(plant.action_index(kShoulderActions[1]));
  const std::size_t channels = 1 + n_s + n_a;  // in RampChannels' order
  const auto column = [&](std::string_view name) {
    const auto it = std::find(r.columns.begin(), r.columns.end(), name);
    return it == r.columns.end() ? r.columns.size()
                                 : static_cast<std::size_t>(it - r.columns.begin());
  };
  const std::size_t error = column("prediction_error"), version = column("model_version");
  const std::size_t rows = r.rows() - (episode.metrics.fell ? 1 : 0);
  const double period = plant.action_period_s();
  RampSeries s;
  for (std::size_t k = 0; k < rows; ++k) {
    s.t.push_back(static_cast<double>(k) * period);
    s.ground_position_m.push_back(r.at(k, channels));
    s.ground_speed_mps.push_back(r.at(k, channels + 1));
    s.pitch_rad.push_back(r.at(k, pitch));
    s.wheel_left_vel.push_back(r.at(k, wheel_left));
    s.wheel_right_vel.push_back(r.at(k, wheel_right));
    s.wheel_left_torque.push_back(r.at(k, channels + 2));
    s.wheel_right_torque.push_back(r.at(k, channels + 3));
    s.shoulder_left_pos.push_back(r.at(k, shoulder_left));
    s.shoulder_right_pos.push_back(r.at(k, shoulder_right));
    s.action_left.push_back(r.at(k, action_left));
    s.action_right.push_back(r.at(k, action_right));
    s.controller_status.emplace_back(r.status.empty() ? "" : cml::ToString(r.status[k]));
    s.slip_mps.push_back(r.at(k, channels + 4));
    if (error < r.columns.size()) s.prediction_error.push_back(r.at(k, error));
    if (version < r.columns.size()) s.model_version.push_back(r.at(k, version));
  }
  return s;
}

}  // namespace

std::string_view ToString(RampCondition condition) {
  switch (condition) {
    case RampCondition::kDefaultLqr:
      return "default_lqr";
    case RampCondition::kLearnedArms:
      return "learned_arms";
    case RampCondition::kPositionLqr:
      return "position_lqr";
  }
  return "unknown";
}

ControllerOptions PaperRampControllerOptions() {
  ControllerOptions options;
  options.scheme = ActionScheme::kProportional;
  options.evaluate_at = ObjectivePoint::kCurrent;
  options.jacobian_rows = JacobianRows::kAll;
  options.gain = 0.5;
  options.horizon = 10;
  options.domain_margin = 0.1;
  options.limit_to_training_range = false;  // RampOptions.limit_actions_to_training_range
  options.estimate_disturbance = false;
  return options;
}

void RampOptions::Validate() const {
  Require(std::isfinite(slope_deg) && slope_deg > 0.0 && slope_deg <= 20.0,
          "slope_deg: expected a slope in (0, 20] degrees, got " + std::to_string(slope_deg));
  Require(std::isfinite(final_window_s) && final_window_s > 0.0,
          "final_window_s: expected > 0 s, got " + std::to_string(final_window_s));
  Require(std::isfinite(seconds) && seconds > final_window_s && seconds <= 1e5,
          "seconds: expected a duration longer than final_window_s (" +
              std::to_string(final_window_s) + " s) and at most 1e5 s, got " +
              std::to_string(seconds));
  Require(std::isfinite(settle_speed_mps) && settle_speed_mps > 0.0,
          "settle_speed_mps: expected > 0 m/s, got " + std::to_string(settle_speed_mps));
  for (std::size_t i = 0; i < changes.size(); ++i) {
    const RampChange& c = changes[i];
    Require(std::isfinite(c.t_s) && c.t_s >= 0.0 && c.t_s < seconds,
            "changes[" + std::to_string(i) + "].t_s: expected a time in [0, seconds = " +
                Text(seconds) + ") s, got " + Text(c.t_s));
    Require(!c.knob.empty(), "changes[" + std::to_string(i) + "].knob: expected a knob's name");
  }
  controller.Validate();
}

void CheckRampPlant(const Plant& plant, const RampOptions& options) {
  options.Validate();
  const std::string of_plant = " of the plant " + Quoted(plant.source());
  const auto need = [&](bool ok, const std::string& what) {
    if (!ok)
      throw Error("the ramp experiment needs " + what + of_plant + " (as plants/ubot5.json)");
  };
  // What the series reads and the conditions set.
  for (const char* name : kSeriesStates) {
    need(Contains(plant.state_names(), name), "a state named '" + std::string(name) + "'");
  }
  for (const char* name : kShoulderActions) {
    need(Contains(plant.action_names(), name), "an action named '" + std::string(name) + "'");
  }
  RootJoint(plant);
  need(Contains(plant.knob_names(), kSlopeKnob),
       "a slope knob named '" + std::string(kSlopeKnob) + "'");
  for (const char* variant : {kDefaultVariant, kPositionVariant}) {
    need(std::any_of(plant.inner_loop().begin(), plant.inner_loop().end(),
                     [&](const InnerLoopDesign& d) { return d.name == variant; }),
         "an inner-loop variant named '" + std::string(variant) + "'");
  }
  need(plant.inner_loop().front().actuators.size() == 2,
       "an inner loop of two actuators (the wheel motors)");
  // The start: the root's orientation only as its pitch, then a trial reset on the slope.
  for (const PlantPose::Value& v : options.start.joints) {
    if (v.joint == kRootJoint && !Contains(kRootComponents, v.component)) {
      throw Error(
          "RampOptions.start: expected the root's pose as x, y, z or pitch (from the "
          "gravity vertical; the experiment turns it by the slope), got " +
          Quoted(v.joint + "." + v.component));
    }
  }
  PlantRun run(plant);
  for (std::size_t i = 0; i < options.changes.size(); ++i) {
    try {
      run.SetKnob(options.changes[i].knob, options.changes[i].value);
    } catch (const Error& e) {
      throw Error("RampOptions.changes[" + std::to_string(i) + "]: " + e.what());
    }
  }
  run.SetKnob(kSlopeKnob, options.slope_deg);
  try {
    run.Reset(PoseOnSlope(plant, options));
  } catch (const Error& e) {
    throw Error("RampOptions.start: cannot start from " + PoseText(options.start) + " on the " +
                Text(options.slope_deg) + " deg slope: " + e.what());
  }
}

Controller MakeRampController(const Plant& plant, const ForwardModel& model,
                              const RampOptions& options) {
  // The model's inputs must be the plant's sensed states and its actions.
  const std::string unknown_state = Missing(model.state_names(), plant.state_names());
  if (!unknown_state.empty()) {
    throw Error("model state variables not sensed by the robot: " + unknown_state +
                " (fit the model on an exploration log of this robot)");
  }
  if (model.action_names() != plant.action_names()) {
    throw Error("model actions must be " + JoinNames(plant.action_names()) +
                " in this order; the model has: " + JoinNames(model.action_names()));
  }
  // Action limits from the training data unless the options set them.
  ControllerOptions controller = options.controller;
  if (options.limit_actions_to_training_range && controller.action_min.size() == 0 &&
      controller.action_max.size() == 0) {
    const int n_s = model.num_state();
    controller.action_min = model.input_min().segment(n_s, model.num_action());
    controller.action_max = model.input_max().segment(n_s, model.num_action());
  }
  return Controller(model, options.objective, std::move(controller));
}

RampMetrics ComputeRampMetrics(const RampSeries& series, const RampOptions& options, bool fell) {
  RampMetrics m;
  m.fell = fell;
  if (series.size() == 0) return m;
  const std::size_t n = series.size();
  const double t_end = series.t[n - 1];
  // Final speed: mean |v| over the samples of the last window.
  double sum = 0.0;
  int count = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (series.t[i] >= t_end - options.final_window_s - 1e-9) {
      sum += std::abs(series.ground_speed_mps[i]);
      ++count;
    }
  }
  m.final_speed_mps = sum / count;
  // Distances down the ramp (downhill is -x).
  const double start = series.ground_position_m[0];
  m.rolled_m = start - series.ground_position_m[n - 1];
  for (double x : series.ground_position_m) m.max_rolled_m = std::max(m.max_rolled_m, start - x);
  // Settling: the first sample after the last one at or above the threshold.
  std::size_t first_settled = n;
  while (first_settled > 0 &&
         std::abs(series.ground_speed_mps[first_settled - 1]) < options.settle_speed_mps) {
    --first_settled;
  }
  if (!fell && first_settled < n &&
      t_end - series.t[first_settled] >= options.final_window_s - 1e-9) {
    m.settle_time_s = series.t[first_settled];
  }
  // The first change: the distance from there and the recovery after it.
  if (!options.changes.empty()) {
    std::size_t c = 0;
    while (c < n && series.t[c] < options.changes.front().t_s - 1e-9) ++c;
    if (c < n) {
      m.change_s = series.t[c];
      m.rolled_after_change_m = series.ground_position_m[c] - series.ground_position_m[n - 1];
      std::size_t recovered = std::max(first_settled, c);
      if (!fell && first_settled < n &&
          t_end - series.t[recovered] >= options.final_window_s - 1e-9) {
        m.recovery_s = series.t[recovered] - m.change_s;
      }
    }
    m.max_slip_after_change_mps = 0.0;
    for (std::size_t i = c; i < series.slip_mps.size(); ++i) {
      m.max_slip_after_change_mps =
          std::max(m.max_slip_after_change_mps, std::abs(series.slip_mps[i]));
    }
  }
  for (double slip : series.slip_mps) m.max_slip_mps = std::max(m.max_slip_mps, std::abs(slip));
  m.final_shoulder_left_rad = series.shoulder_left_pos[n - 1];
  m.final_shoulder_right_rad = series.shoulder_right_pos[n - 1];
  // Controller statuses, counted by name in first-seen order.
  for (const auto& status : series.controller_status) {
    if (status.empty()) continue;
    auto it = std::find_if(m.controller_status_counts.begin(), m.controller_status_counts.end(),
                           [&](const auto& entry) { return entry.first == status; });
    if (it == m.controller_status_counts.end()) {
      m.controller_status_counts.emplace_back(status, 1);
    } else {
      ++it->second;
    }
  }
  return m;
}

PlantPose RampStartPose(const Plant& plant, const RampOptions& options) {
  return PoseOnSlope(plant, options);
}

RampRun RunRampCondition(const Plant& plant, const ForwardModel& model, const RampOptions& options,
                         RampCondition condition, const RampArms& arms,
                         const RampStepCallback& on_step) {
  // Everything that can be wrong is checked before simulating.
  const bool learned = condition == RampCondition::kLearnedArms;
  if (!learned && (arms.learner || arms.oracle)) {
    throw Error(
        "RunRampCondition: a learner or the oracle drives the arms of learned_arms only, not " +
        std::string(ToString(condition)));
  }
  if (arms.learner && arms.oracle) {
    throw Error("RunRampCondition: the oracle's dynamics are exact: it takes no learner");
  }
  CheckRampPlant(plant, options);
  std::unique_ptr<OracleModel> oracle;
  RampOptions controlled = options;
  if (arms.oracle) {
    MakeRampController(plant, model, options);  // the model's names, checked
    oracle =
        std::make_unique<OracleModel>(plant, model.description(), OracleModel::kDefaultRelativeStep,
                                      std::max(1, options.controller.horizon));
    controlled.controller.horizon = 1;
    controlled.controller.estimate_disturbance = false;
  }
  Controller controller = MakeRampController(plant, oracle ? *oracle : model, controlled);
  EpisodeOptions episode;
  episode.seconds = options.seconds;
  episode.channels = RampChannels(plant);
  if (learned && !oracle) {
    episode.learner = arms.learner;
    episode.record_prediction_error = arms.learner || !options.changes.empty();
  }
  // The changes at their periods, in order (stable: a later one of the same time wins).
  std::vector<RampChange> changes = options.changes;
  std::stable_sort(changes.begin(), changes.end(),
                   [](const RampChange& a, const RampChange& b) { return a.t_s < b.t_s; });
  if (!changes.empty()) {
    const double rate = plant.spec().action_rate_hz;
    episode.before_step = [changes, rate, next = std::size_t{0}](PlantRun& r, long k) mutable {
      while (next < changes.size() && static_cast<double>(k) / rate >= changes[next].t_s - 1e-9) {
        r.SetKnob(changes[next].knob, changes[next].value);
        ++next;
      }
    };
  }
  if (oracle) episode = WithOracle(std::move(episode), *oracle);
  CheckEpisode(plant, episode, learned ? &controller : nullptr);

  // Same start for every condition; only the inner-loop variant and the arm controller differ.
  PlantRun run(plant);
  run.SetKnob(kSlopeKnob, options.slope_deg);
  run.SetVariant(condition == RampCondition::kPositionLqr ? kPositionVariant : kDefaultVariant);
  run.Reset(PoseOnSlope(plant, options));
  EpisodeStepCallback step;
  if (on_step) step = [&](const PlantRun& r) { on_step(condition, r); };
  const EpisodeResult e = RunEpisode(run, episode, learned ? &controller : nullptr, step);
  RampRun ramp_run;
  ramp_run.condition = condition;
  ramp_run.series = SeriesOf(plant, e);
  ramp_run.metrics = ComputeRampMetrics(ramp_run.series, options, e.metrics.fell);
  ramp_run.metrics.end_status = std::string(StatusName(e.metrics.status));
  ramp_run.refits = e.refits;
  return ramp_run;
}

RampResult RunRampExperiment(const Plant& plant, const ForwardModel& model,
                             const RampOptions& options, const RampStepCallback& on_step) {
  // Everything that can be wrong is checked before simulating.
  CheckRampPlant(plant, options);
  MakeRampController(plant, model, options);
  RampResult result;
  result.plant = plant.source();
  result.slope_deg = options.slope_deg;
  result.seconds = options.seconds;
  result.rate_hz = plant.spec().action_rate_hz;
  result.start = ResolveStart(plant, options.start);
  for (int c = 0; c < kNumRampConditions; ++c) {
    result.runs.push_back(
        RunRampCondition(plant, model, options, static_cast<RampCondition>(c), {}, on_step));
  }
  return result;
}

RampResult RunRampExperiment(const ForwardModel& model, const RampOptions& options,
                             const RampStepCallback& on_step) {
  const Plant plant(PaperPlantSpec());
  return RunRampExperiment(plant, model, options, on_step);
}

std::string FormatRampCsv(const RampSeries& series) {
  std::string out =
      "t,ground_position_m,ground_speed_mps,pitch,wheel_left_vel,wheel_right_vel,"
      "wheel_left_torque,wheel_right_torque,shoulder_left_pos,shoulder_right_pos,"
      "shoulder_left_vel_ref,shoulder_right_vel_ref,"
      "controller_status\n";
  for (std::size_t i = 0; i < series.size(); ++i) {
    for (double value :
         {series.t[i], series.ground_position_m[i], series.ground_speed_mps[i], series.pitch_rad[i],
          series.wheel_left_vel[i], series.wheel_right_vel[i], series.wheel_left_torque[i],
          series.wheel_right_torque[i], series.shoulder_left_pos[i], series.shoulder_right_pos[i],
          series.action_left[i], series.action_right[i]}) {
      AppendNumber(out, value);
      out += ',';
    }
    out += series.controller_status[i].empty() ? "none" : series.controller_status[i];
    out += '\n';
  }
  return out;
}

}  // namespace cml::sim
