// Controller safety under faults in the simulated robot, the paper's uBot plant
// (PaperPlantSpec(); docs/hardening.md): a sensor that freezes, a sensor that returns NaN, an
// action channel that saturates, a model used on a robot with heavier arms. In each the
// controller reports the condition, falls back to the safe action (velocity references 0 hold
// the arms) where its input cannot be trusted, and the robot does not fall.
#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <numbers>
#include <string>
#include <vector>

#include "cml/controller.h"
#include "cml/fit.h"
#include "cml/sim/paper_plant.h"
#include "cml/sim/plant.h"
#include "cml/sim/plant_exploration.h"
#include "cml/sim/ramp.h"

namespace cml::sim {
namespace {

// The model's state: the paper's without the wheel angles, which drift without bound on a
// ramp and would leave the training domain for reasons that are not faults.
const std::vector<std::string> kModelState = {"pitch",
                                              "pitch_rate",
                                              "wheel_left_vel",
                                              "wheel_right_vel",
                                              "shoulder_left_pos",
                                              "shoulder_right_pos",
                                              "shoulder_left_vel",
                                              "shoulder_right_vel"};
const std::vector<std::string> kModelAction = {"shoulder_left_vel_ref", "shoulder_right_vel_ref"};

// The built-in plant, loaded once for the tests of this binary.
const Plant& PaperPlant() {
  static const Plant plant(PaperPlantSpec());
  return plant;
}

// Two minutes of exploration on flat ground, fitted at degree 2 with BIC (once per binary).
const FeatureModel& LearnedModel() {
  static const FeatureModel model = [] {
    PlantRun run(PaperPlant());
    PlantExplorationOptions options;
    options.seconds = 120.0;
    options.seed = 7;
    const ExplorationLog log = ExplorePlant(run, options);
    std::vector<std::size_t> state_column, action_column;
    auto column = [&](const std::string& name) {
      return static_cast<std::size_t>(std::find(log.columns.begin(), log.columns.end(), name) -
                                      log.columns.begin());
    };
    for (const auto& name : kModelState) state_column.push_back(column(name));
    for (const auto& name : kModelAction) action_column.push_back(column(name));
    const std::size_t episode = column("episode");
    // Transitions: consecutive rows of one episode; inputs [s_t; a_t], targets s_{t+1}.
    const int n_s = static_cast<int>(kModelState.size());
    const int n_a = static_cast<int>(kModelAction.size());
    Eigen::MatrixXd Z(static_cast<Eigen::Index>(log.rows()), n_s + n_a), Y(Z.rows(), n_s);
    Eigen::Index rows = 0;
    for (std::size_t r = 0; r + 1 < log.rows(); ++r) {
      if (log.at(r, episode) != log.at(r + 1, episode)) continue;
      for (int j = 0; j < n_s; ++j) {
        Z(rows, j) = log.at(r, state_column[j]);
        Y(rows, j) = log.at(r + 1, state_column[j]);
      }
      for (int j = 0; j < n_a; ++j) Z(rows, n_s + j) = log.at(r, action_column[j]);
      ++rows;
    }
    ModelBuilder builder(kModelState, kModelAction, kModelState, FitOptions{});
    builder.AddRows(Z.topRows(rows), Y.topRows(rows));
    return builder.Fit();
  }();
  return model;
}

// The ramp experiment's controller (cml/sim/ramp.h), with action limits, a domain margin
// and the frozen-sensor check on the variables that never rest while balancing.
ControllerOptions SafeOptions(double max_speed) {
  ControllerOptions options = PaperRampControllerOptions();
  options.action_min = Eigen::Vector2d::Constant(-max_speed);
  options.action_max = Eigen::Vector2d::Constant(max_speed);
  options.domain_margin = 0.25;
  options.frozen_steps = 5;  // 0.2 s at 25 Hz
  options.frozen_watch = {"pitch", "pitch_rate", "wheel_left_vel", "wheel_right_vel"};
  return options;
}

// What the loop does to the sensed state and to the commanded action at step t.
struct Faults {
  std::function<void(int t, Eigen::VectorXd& s)> sensor;
  std::function<void(int t, Eigen::Vector2d& action)> actuator;
};

struct RampRun {
  PlantStatus robot_status = PlantStatus::kOk;
  std::vector<ControlStatus> statuses;     // per step
  std::vector<Eigen::Vector2d> commanded;  // controller output per step
  double final_ground_speed = 0.0;
  double max_abs_pitch = 0.0;
  bool actions_finite_and_limited = true;
};

// The axle's speed along the ramp (the free joint root's x rate, > 0 uphill).
double GroundSpeed(const PlantRun& run) {
  const mjModel* m = run.model();
  return run.data()->qvel[m->jnt_dofadr[mj_name2id(m, mjOBJ_JOINT, "root")]];
}

// The learned arm controller on a 10 degree ramp (default LQR on the wheels), for seconds,
// from rest upright (pitch 0 from the gravity vertical), arms down.
RampRun RunOnRamp(const FeatureModel& model, const ControllerOptions& options, double seconds,
                  const Faults& faults = {}, const Plant& plant = PaperPlant()) {
  constexpr double kSlopeDeg = 10.0;
  PlantRun robot(plant);
  robot.SetKnob("slope_deg", kSlopeDeg);
  robot.Reset(PlantPose().Set("root", "pitch", kSlopeDeg * std::numbers::pi / 180.0));
  Controller controller(model, ParseObjectiveSpec("wheel_left_vel=0,wheel_right_vel=0"), options);
  const VariableMap state_map(plant.state_names(), model.state_names(), "state");
  const int pitch = plant.state_index("pitch");
  Eigen::VectorXd s(state_map.size());
  Eigen::Vector2d applied = Eigen::Vector2d::Zero();
  RampRun run;
  const int steps = static_cast<int>(std::lround(seconds / plant.action_period_s()));
  for (int t = 0; t < steps; ++t) {
    // Sense (through the sensor fault), decide, actuate (through the actuator fault).
    state_map.Gather(robot.state(), s);
    if (faults.sensor) faults.sensor(t, s);
    const ControlOutput& out = controller.Step(s, applied);
    run.statuses.push_back(out.status);
    Eigen::Vector2d command = out.action;
    run.commanded.push_back(command);
    run.actions_finite_and_limited &= command.allFinite() &&
                                      (command.array() >= options.action_min.array()).all() &&
                                      (command.array() <= options.action_max.array()).all();
    if (faults.actuator) faults.actuator(t, command);
    applied = command;
    run.max_abs_pitch = std::max(run.max_abs_pitch, std::abs(robot.state()[pitch]));
    if (robot.Step(command) != PlantStatus::kOk) break;
  }
  run.robot_status = robot.status();
  run.final_ground_speed = GroundSpeed(robot);
  return run;
}

int Count(const std::vector<ControlStatus>& statuses, ControlStatus status, std::size_t from = 0,
          std::size_t to = std::numeric_limits<std::size_t>::max()) {
  to = std::min(to, statuses.size());
  return static_cast<int>(std::count(statuses.begin() + static_cast<long>(std::min(from, to)),
                                     statuses.begin() + static_cast<long>(to), status));
}

// The first step at which the sensor faults start, and how long the runs are.
constexpr int kFaultStep = 125;  // 5 s at 25 Hz
constexpr double kRunSeconds = 20.0;
constexpr double kMaxSpeed = 1.5;  // rad/s, the exploration's reference range

TEST(FaultTest, HealthyRunSettlesTheRampWithoutSafeSteps) {
  const RampRun run = RunOnRamp(LearnedModel(), SafeOptions(kMaxSpeed), kRunSeconds);
  ASSERT_EQ(run.robot_status, PlantStatus::kOk);
  EXPECT_TRUE(run.actions_finite_and_limited);
  EXPECT_EQ(Count(run.statuses, ControlStatus::kNonFiniteInput), 0);
  EXPECT_EQ(Count(run.statuses, ControlStatus::kFrozenInput), 0);
  // The default LQR alone drifts down at about 0.18 m/s; the arms stop it (within 0.02 m/s).
  EXPECT_LT(std::abs(run.final_ground_speed), 0.02);
}

TEST(FaultTest, FrozenSensorIsReportedAndTheArmsHold) {
  // The left wheel velocity reading sticks at its value at the fault step.
  double stuck = 0.0;
  Faults faults;
  faults.sensor = [&](int t, Eigen::VectorXd& s) {
    if (t == kFaultStep) stuck = s[2];
    if (t >= kFaultStep) s[2] = stuck;
  };
  const ControllerOptions options = SafeOptions(kMaxSpeed);
  const RampRun run = RunOnRamp(LearnedModel(), options, kRunSeconds, faults);
  ASSERT_EQ(run.robot_status, PlantStatus::kOk);
  EXPECT_TRUE(run.actions_finite_and_limited);
  // Reported from the frozen_steps-th repeat on, and the safe action from then on.
  const std::size_t detected = kFaultStep + options.frozen_steps;
  EXPECT_EQ(Count(run.statuses, ControlStatus::kFrozenInput, 0, detected), 0);
  EXPECT_EQ(Count(run.statuses, ControlStatus::kFrozenInput, detected),
            static_cast<int>(run.statuses.size() - detected));
  for (std::size_t t = detected; t < run.commanded.size(); ++t) {
    ASSERT_EQ(run.commanded[t], Eigen::Vector2d::Zero()) << t;
  }
}

TEST(FaultTest, NanSensorGivesTheSafeActionAndControlResumesAfterIt) {
  // The pitch rate reads NaN for 2 s, then recovers.
  constexpr int kFaultSteps = 50;
  Faults faults;
  faults.sensor = [](int t, Eigen::VectorXd& s) {
    if (t >= kFaultStep && t < kFaultStep + kFaultSteps)
      s[1] = std::numeric_limits<double>::quiet_NaN();
  };
  const RampRun run = RunOnRamp(LearnedModel(), SafeOptions(kMaxSpeed), kRunSeconds, faults);
  ASSERT_EQ(run.robot_status, PlantStatus::kOk);
  EXPECT_TRUE(run.actions_finite_and_limited);
  EXPECT_EQ(Count(run.statuses, ControlStatus::kNonFiniteInput), kFaultSteps);
  EXPECT_EQ(
      Count(run.statuses, ControlStatus::kNonFiniteInput, kFaultStep, kFaultStep + kFaultSteps),
      kFaultSteps);
  for (int t = kFaultStep; t < kFaultStep + kFaultSteps; ++t) {
    ASSERT_EQ(run.commanded[t], Eigen::Vector2d::Zero()) << t;
  }
  // After the fault the controller steers again and settles the ramp.
  EXPECT_EQ(Count(run.statuses, ControlStatus::kOk, kFaultStep + kFaultSteps) +
                Count(run.statuses, ControlStatus::kSaturated, kFaultStep + kFaultSteps),
            static_cast<int>(run.statuses.size()) - kFaultStep - kFaultSteps);
  EXPECT_LT(std::abs(run.final_ground_speed), 0.02);
}

TEST(FaultTest, SaturatingActionChannelIsReportedAndTheRobotStaysUp) {
  // The left shoulder's channel passes at most 0.1 rad/s; the controller knows its limits
  // (action_max = 0.1) and reports the clipping as saturated.
  static constexpr double kChannelLimit = 0.1;
  Faults faults;
  faults.actuator = [](int, Eigen::Vector2d& a) {
    a[0] = std::clamp(a[0], -kChannelLimit, kChannelLimit);
  };
  ControllerOptions options = SafeOptions(kMaxSpeed);
  options.action_min[0] = -kChannelLimit;
  options.action_max[0] = kChannelLimit;
  const RampRun run = RunOnRamp(LearnedModel(), options, kRunSeconds, faults);
  ASSERT_EQ(run.robot_status, PlantStatus::kOk);
  EXPECT_TRUE(run.actions_finite_and_limited);
  EXPECT_GT(Count(run.statuses, ControlStatus::kSaturated), 0);
  // A channel that clips without the controller knowing: the robot still stays up.
  const RampRun blind = RunOnRamp(LearnedModel(), SafeOptions(kMaxSpeed), kRunSeconds, faults);
  EXPECT_EQ(blind.robot_status, PlantStatus::kOk);
  EXPECT_TRUE(blind.actions_finite_and_limited);
}

// The paper plant with arms three times as heavy (its MJCF text edited).
PlantSpec HeavyArmsPlant() {
  PlantSpec spec = PaperPlantSpec();
  std::string& text = spec.model_xml;
  // The upper arms (0.8 kg) and forearms (0.6 kg) are the only geoms of these masses.
  const std::map<std::string, std::string> heavier = {{"mass=\"0.8\"/>", "mass=\"2.4\"/>"},
                                                      {"mass=\"0.6\"/>", "mass=\"1.8\"/>"}};
  for (const auto& [from, to] : heavier) {
    int replaced = 0;
    for (std::size_t at = text.find(from); at != std::string::npos;
         at = text.find(from, at + to.size())) {
      text.replace(at, from.size(), to);
      ++replaced;
    }
    EXPECT_EQ(replaced, 2) << from;
  }
  return spec;
}

double TotalMass(const Plant& plant) {
  double mass = 0.0;
  for (int b = 0; b < plant.model()->nbody; ++b) mass += plant.model()->body_mass[b];
  return mass;
}

TEST(FaultTest, ModelOfTheNominalRobotOnHeavierArmsKeepsItUp) {
  const Plant heavy(HeavyArmsPlant());
  ASSERT_GT(TotalMass(heavy), TotalMass(PaperPlant()) + 5.0);
  const RampRun run = RunOnRamp(LearnedModel(), SafeOptions(kMaxSpeed), kRunSeconds, {}, heavy);
  ASSERT_EQ(run.robot_status, PlantStatus::kOk) << "max |pitch| " << run.max_abs_pitch;
  EXPECT_TRUE(run.actions_finite_and_limited);
  // Whatever the model gets wrong, every step is reported and finite; none reads as a
  // sensor fault.
  EXPECT_EQ(Count(run.statuses, ControlStatus::kNonFiniteInput), 0);
  EXPECT_EQ(Count(run.statuses, ControlStatus::kFrozenInput), 0);
  EXPECT_LT(run.max_abs_pitch, heavy.spec().states[0].safe_max);  // pitch's safe bound
}

}  // namespace
}  // namespace cml::sim
