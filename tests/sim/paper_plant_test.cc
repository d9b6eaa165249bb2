// The paper's uBot as a plant (PaperPlantSpec(): plants/ubot5.json on models/ubot5.xml, built
// in): how it behaves through PlantRun and ExplorePlant. It balances, its LQR designs are
// stable, the default LQR drifts down a ramp where the arms raised or the position-holding LQR
// stop it, the shoulders follow their references, the locked joints read constant, weak motors
// fall, MuJoCo warnings are divergence, bad files and poses are refused; its exploration log
// has the contracted layout and is seeded. (Formerly the tests of cml::sim::Robot and
// sim::Explore; plant_ubot_test.cc compares the plant with what they wrote.)
#include "cml/sim/paper_plant.h"

#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numbers>
#include <sstream>
#include <string>

#include "cml/error.h"
#include "cml/io/atomic_file.h"
#include "cml/sim/plant.h"
#include "cml/sim/plant_exploration.h"
#include "plant_test_util.h"
#include "test_util.h"

namespace cml::sim {
namespace {

using fixtures::Replace;
using testing::ErrorOf;

constexpr double kDeg = std::numbers::pi / 180.0;

// The built-in plant, loaded once for the tests of this binary.
const Plant& PaperPlant() {
  static const Plant plant(PaperPlantSpec());
  return plant;
}

// At rest on a slope (deg): the root's pitch from the gravity vertical (the plant's poses are
// in the floor's frame, the ramp surface, so the slope is added), the shoulders' angles.
PlantPose OnSlope(double slope_deg, double pitch_rad = 0.0, double shoulder_left_rad = 0.0,
                  double shoulder_right_rad = 0.0) {
  return PlantPose()
      .Set("root", "pitch", pitch_rad + slope_deg * kDeg)
      .Set("shoulder_left", shoulder_left_rad)
      .Set("shoulder_right", shoulder_right_rad);
}

// A run on the slope with the inner-loop variant, reset to the pose.
PlantRun RunOn(const Plant& plant, double slope_deg, const PlantPose& pose,
               const char* variant = "default") {
  PlantRun run(plant);
  run.SetKnob("slope_deg", slope_deg);
  run.SetVariant(variant);
  run.Reset(pose);
  return run;
}

// Steps with zero shoulder references for a duration; returns the final status.
PlantStatus Hold(PlantRun& run, double seconds) {
  const int steps = static_cast<int>(std::lround(seconds / run.plant().action_period_s()));
  for (int i = 0; i < steps; ++i) {
    if (run.Step(Eigen::Vector2d::Zero()) != PlantStatus::kOk) break;
  }
  return run.status();
}

// What the MJCF holds: the axle's position along the floor (the free joint root's x, > 0
// uphill) and its rate, the total mass, the wheel radius, a shoulder servo's target.
double GroundPosition(const PlantRun& run) {
  const mjModel* m = run.model();
  return run.data()->qpos[m->jnt_qposadr[mj_name2id(m, mjOBJ_JOINT, "root")]];
}
double GroundSpeed(const PlantRun& run) {
  const mjModel* m = run.model();
  return run.data()->qvel[m->jnt_dofadr[mj_name2id(m, mjOBJ_JOINT, "root")]];
}
double TotalMass(const mjModel* m) {
  double mass = 0.0;
  for (int b = 0; b < m->nbody; ++b) mass += m->body_mass[b];
  return mass;
}
double WheelRadius(const mjModel* m) {
  return m->geom_size[3 * std::ptrdiff_t{mj_name2id(m, mjOBJ_GEOM, "wheel_left")}];
}
double ServoTarget(const PlantRun& run, const char* actuator) {
  return run.data()->ctrl[mj_name2id(run.model(), mjOBJ_ACTUATOR, actuator)];
}

// The built-in plant with one replacement in its MJCF text.
PlantSpec WithModel(const std::string& from, const std::string& to) {
  PlantSpec spec = PaperPlantSpec();
  spec.model_xml = Replace(spec.model_xml, from, to);
  return spec;
}

TEST(PaperPlant, BuiltInPlantIsTheRepositoryFiles) {
  const Plant from_file(std::string(CML_SOURCE_DIR) + "/plants/ubot5.json");
  const Plant& built_in = PaperPlant();
  EXPECT_EQ(built_in.source(), kPaperPlantSource);
  EXPECT_DOUBLE_EQ(TotalMass(from_file.model()), TotalMass(built_in.model()));
  EXPECT_NEAR(TotalMass(built_in.model()), 19.0, 1e-9);
  EXPECT_DOUBLE_EQ(WheelRadius(built_in.model()), 0.1);
  EXPECT_EQ(from_file.state_names(), built_in.state_names());
  EXPECT_EQ(from_file.inner_loop()[0].lqr.gain, built_in.inner_loop()[0].lqr.gain);
}

TEST(PaperPlant, StaysUprightForOneMinuteFromFiveDegrees) {
  PlantRun run = RunOn(PaperPlant(), 0.0, OnSlope(0.0, 5.0 * kDeg));
  const int pitch = PaperPlant().state_index("pitch");
  const int wheel_left_vel = PaperPlant().state_index("wheel_left_vel");
  double max_pitch = 0.0;
  for (int i = 0; i < 60 * 25; ++i) {
    ASSERT_EQ(run.Step(Eigen::Vector2d::Zero()), PlantStatus::kOk) << run.status_message();
    max_pitch = std::max(max_pitch, std::abs(run.state()[pitch]));
  }
  EXPECT_NEAR(run.time_s(), 60.0, 1e-9);
  EXPECT_LE(max_pitch, 5.0 * kDeg + 1e-9);
  // Settled: the loop's slowest pole decays by e within about 1 s, so 60 s leaves nothing.
  EXPECT_LT(std::abs(run.state()[pitch]), 1e-5);
  EXPECT_LT(std::abs(run.state()[wheel_left_vel]), 1e-4);
}

TEST(PaperPlant, ClosedLoopPolesInsideUnitCircle) {
  const std::vector<InnerLoopDesign>& designs = PaperPlant().inner_loop();
  ASSERT_EQ(designs.size(), 2u);
  for (const InnerLoopDesign& design : designs) {
    const Eigen::MatrixXd closed = design.a - design.b * design.lqr.gain;
    const double radius =
        Eigen::EigenSolver<Eigen::MatrixXd>(closed).eigenvalues().cwiseAbs().maxCoeff();
    EXPECT_LT(radius, 1.0) << design.name;
    EXPECT_NEAR(radius, design.lqr.spectral_radius, 1e-12) << design.name;
    // The open loop is unstable (an inverted pendulum), so the check is not vacuous.
    EXPECT_GT(Eigen::EigenSolver<Eigen::MatrixXd>(design.a).eigenvalues().cwiseAbs().maxCoeff(),
              1.0);
  }
  EXPECT_EQ(designs[0].name, "default");
  EXPECT_EQ(designs[0].states.size(), 4u);
  EXPECT_EQ(designs[1].name, "position_holding");
  EXPECT_EQ(designs[1].states.size(), 8u);
}

TEST(PaperPlant, DefaultLqrDriftsDownTenDegreeRampAtConstantSpeed) {
  PlantRun run = RunOn(PaperPlant(), 10.0, OnSlope(10.0));
  ASSERT_EQ(Hold(run, 15.0), PlantStatus::kOk) << run.status_message();
  const double speed_15 = GroundSpeed(run);
  const Eigen::Vector2d torques = run.inner_loop_controls();
  ASSERT_EQ(Hold(run, 5.0), PlantStatus::kOk) << run.status_message();
  const double speed_20 = GroundSpeed(run);
  // Downhill is -x; a drift, not a stop, and constant to 0.1 %.
  EXPECT_LT(speed_20, -0.1);
  EXPECT_NEAR(speed_20, speed_15, 1e-3 * std::abs(speed_15));
  // Static balance at constant speed: total wheel torque = M g r sin(alpha). The soft contact
  // sinks the wheel about 1 mm, shortening the lever by ~1 %; 2 % covers it.
  const double r = WheelRadius(run.model());
  const double expected = TotalMass(run.model()) * 9.81 * r * std::sin(10.0 * kDeg);
  EXPECT_NEAR(torques.sum(), expected, 0.02 * expected);
  // Rolling without slip: axle speed = r * absolute wheel rate (joint rate + body pitch rate).
  const double wheel_rate =
      0.5 * (run.state("wheel_left_vel") + run.state("wheel_right_vel")) + run.state("pitch_rate");
  EXPECT_NEAR(speed_20, r * wheel_rate, 0.01 * std::abs(speed_20));
}

TEST(PaperPlant, ArmsRaisedForwardStopTheDrift) {
  double speeds[2];
  const double angles[2] = {0.0, 0.62};
  PlantRun run = RunOn(PaperPlant(), 10.0, OnSlope(10.0));
  for (int i = 0; i < 2; ++i) {
    run.Reset(OnSlope(10.0, 0.0, angles[i], angles[i]));
    ASSERT_EQ(Hold(run, 20.0), PlantStatus::kOk) << run.status_message();
    speeds[i] = GroundSpeed(run);
  }
  // Moving the arms' mass uphill by 0.62 rad cuts the drift by more than 10x.
  EXPECT_LT(std::abs(speeds[1]), 0.1 * std::abs(speeds[0]));
}

// 30 s of the position-holding LQR from a pose on a slope, with zero arm references.
struct PositionHold {
  double max_excursion_m = 0.0;  // largest |x - x0|
  double end_offset_m = 0.0;     // |x - x0| at the end
  double end_speed_mps = 0.0;    // |ground speed| at the end
};
PositionHold HoldPosition(double slope_deg, const PlantPose& pose) {
  PlantRun run = RunOn(PaperPlant(), slope_deg, pose, "position_holding");
  const double x0 = GroundPosition(run);
  PositionHold hold;
  for (int i = 0; i < 30 * 25; ++i) {
    EXPECT_EQ(run.Step(Eigen::Vector2d::Zero()), PlantStatus::kOk) << run.status_message();
    if (run.status() != PlantStatus::kOk) break;
    hold.max_excursion_m = std::max(hold.max_excursion_m, std::abs(GroundPosition(run) - x0));
  }
  hold.end_offset_m = std::abs(GroundPosition(run) - x0);
  hold.end_speed_mps = std::abs(GroundSpeed(run));
  return hold;
}

TEST(PaperPlant, PositionLqrHoldsItsPlaceOnTheRamp) {
  const PositionHold hold = HoldPosition(10.0, OnSlope(10.0));
  // "Within a few centimetres". On the way: starting upright, the wheels must first roll
  // under the centre of mass to lean uphill by 0.11 rad (0.11 rad x 0.25 m = 2.7 cm) and
  // overshoot; 7 cm bounds it. At the end 2 cm: the integral zeroes the wheel angle, leaving
  // the lean times r (about 1 cm) plus contact creep (~0.1 mm/s).
  EXPECT_LT(hold.max_excursion_m, 0.07);
  EXPECT_LT(hold.end_offset_m, 0.02);
  EXPECT_LT(hold.end_speed_mps, 1e-3);
}

TEST(PaperPlant, PositionLqrHoldsFromPerturbedStartsAndOnSteepRamps) {
  struct Start {
    double slope_deg, shoulders_rad, pitch_rad;
  };
  const Start starts[] = {{15.0, 0.0, 0.0}, {20.0, 0.0, 0.0},  {10.0, -0.3, 0.0}, {10.0, 0.3, 0.0},
                          {10.0, 0.6, 0.0}, {10.0, 0.0, 0.05}, {10.0, 0.0, -0.05}};
  for (const Start& start : starts) {
    SCOPED_TRACE(::testing::Message()
                 << start.slope_deg << " deg, shoulders " << start.shoulders_rad << " rad, pitch "
                 << start.pitch_rad << " rad");
    const PositionHold hold = HoldPosition(
        start.slope_deg,
        OnSlope(start.slope_deg, start.pitch_rad, start.shoulders_rad, start.shoulders_rad));
    // The lean-in transient grows with the lean the slope needs (measured 12.6 cm at 20 deg,
    // 9.9 cm at 10 deg with the arms back by 0.3 rad); 15 cm bounds every start. At the end
    // the integral has zeroed the wheel angle: the lean times r plus creep, under 2.5 cm
    // (measured at most 1.9 cm), and still (creep 0.24 mm/s at 20 deg).
    EXPECT_LT(hold.max_excursion_m, 0.15);
    EXPECT_LT(hold.end_offset_m, 0.025);
    EXPECT_LT(hold.end_speed_mps, 1e-3);
  }
}

TEST(PaperPlant, ShouldersFollowVelocityReferencesAndHoldWithoutSag) {
  PlantRun run(PaperPlant());
  // 0.4 s at +-0.5 rad/s moves the arms by 0.2 rad (servo lag and gravity sag < 0.03 rad).
  for (int i = 0; i < 10; ++i) ASSERT_EQ(run.Step(Eigen::Vector2d(0.5, -0.5)), PlantStatus::kOk);
  EXPECT_NEAR(ServoTarget(run, "shoulder_left_pos"), 0.2, 1e-9);
  EXPECT_NEAR(run.state("shoulder_left_pos"), 0.2, 0.03);
  EXPECT_NEAR(run.state("shoulder_right_pos"), -0.2, 0.03);
  EXPECT_NEAR(run.state("shoulder_left_vel"), 0.5, 0.05);
  // A zero reference holds the angle: the outer position loop keeps it from sagging.
  ASSERT_EQ(Hold(run, 0.4), PlantStatus::kOk);
  const double held = run.state("shoulder_left_pos");
  ASSERT_EQ(Hold(run, 4.0), PlantStatus::kOk);
  EXPECT_NEAR(run.state("shoulder_left_pos"), held, 2e-3);
  // References beyond the servo limit (the action's range, 3 rad/s) are clamped (the servo
  // overshoots by less than 20 %).
  const double max_speed = PaperPlant().action_max()[0];
  EXPECT_EQ(max_speed, 3.0);
  run.Step(Eigen::Vector2d(100.0, 0.0));
  EXPECT_EQ(run.action()[0], max_speed);
  EXPECT_LE(run.state("shoulder_left_vel"), max_speed * 1.2);
}

TEST(PaperPlant, LockedJointsReadConstant) {
  PlantRun run(PaperPlant());
  const std::vector<std::string>& names = PaperPlant().state_names();
  for (int i = 0; i < 100; ++i) {
    ASSERT_EQ(run.Step(Eigen::Vector2d(i % 20 < 10 ? 1.5 : -1.5, i % 14 < 7 ? -1.5 : 1.5)),
              PlantStatus::kOk);
    for (const char* name : {"trunk_yaw_pos", "trunk_yaw_vel", "elbow_left_pos", "elbow_right_pos",
                             "elbow_left_vel", "elbow_right_vel"}) {
      ASSERT_NE(std::find(names.begin(), names.end(), name), names.end()) << name;
      EXPECT_EQ(run.state(name), 0.0) << name << " at step " << i;
    }
  }
}

TEST(PaperPlant, WeakMotorsFallAndTheRunStopsCleanly) {
  PlantSpec spec = WithModel("ctrlrange=\"-12 12\"", "ctrlrange=\"-0.01 0.01\"");
  const Plant weak(spec);
  PlantRun run(weak);
  run.Reset(OnSlope(0.0, 0.1));
  // Beyond the pitch's safe bounds (0.6 rad): the fall.
  EXPECT_EQ(Hold(run, 5.0), PlantStatus::kUnsafeState);
  EXPECT_NE(run.status_message().find("state 'pitch'"), std::string::npos) << run.status_message();
  // Further steps do nothing.
  const double time = run.time_s();
  EXPECT_EQ(run.Step(Eigen::Vector2d::Zero()), PlantStatus::kUnsafeState);
  EXPECT_EQ(run.time_s(), time);
  // Without the pitch's bounds, the fall ends with the body on the floor.
  ASSERT_EQ(spec.states[0].name, "pitch");
  spec.states[0].safe_min = -std::numeric_limits<double>::infinity();
  spec.states[0].safe_max = std::numeric_limits<double>::infinity();
  const Plant unbounded(spec);
  PlantRun lying(unbounded);
  lying.Reset(OnSlope(0.0, 0.1));
  EXPECT_EQ(Hold(lying, 5.0), PlantStatus::kFloorContact);
  EXPECT_NE(lying.status_message().find("touches the floor"), std::string::npos)
      << lying.status_message();
  // Reset revives it.
  lying.Reset();
  EXPECT_EQ(lying.status(), PlantStatus::kOk);
}

TEST(PaperPlant, MujocoWarningsCountAsDivergence) {
  // Room for one contact while the wheels need four points: MuJoCo warns "contact list full".
  const Plant cramped(WithModel("nconmax=\"50\"", "nconmax=\"1\""));
  PlantRun run(cramped);
  EXPECT_EQ(Hold(run, 1.0), PlantStatus::kDiverged);
  EXPECT_NE(run.status_message().find("contact list full"), std::string::npos)
      << run.status_message();
}

TEST(PaperPlant, RejectsBadRatesModelsAndPoses) {
  const auto error = [](const PlantSpec& spec) { return ErrorOf([&] { Plant plant(spec); }); };
  // A physics step that the inner loop's period is not a whole number of; 300 Hz is not a
  // whole number of 2 ms steps; 30 Hz does not divide 250 Hz.
  PlantSpec spec = PaperPlantSpec();
  spec.timestep_s = 0.1;
  EXPECT_NE(error(spec).find("inner_loop.rate_hz: its period over the physics time step"),
            std::string::npos);
  spec = PaperPlantSpec();
  spec.inner_loop.rate_hz = 300.0;
  EXPECT_NE(error(spec).find("inner_loop.rate_hz: its period over the physics time step"),
            std::string::npos);
  spec = PaperPlantSpec();
  spec.action_rate_hz = 30.0;
  EXPECT_NE(error(spec).find("action_rate_hz: the action period over the inner-loop period"),
            std::string::npos);
  // Rates that divide are fine: 1 ms physics, 500 Hz LQR, 50 Hz actions.
  spec = PaperPlantSpec();
  spec.timestep_s = 0.001;
  spec.inner_loop.rate_hz = 500.0;
  spec.action_rate_hz = 50.0;
  EXPECT_EQ(error(spec), "");
  // Missing, invalid and incomplete MJCF files name the file.
  spec = PaperPlantSpec();
  spec.model_xml.clear();
  spec.model_path = "/nonexistent/robot.xml";
  EXPECT_NE(error(spec).find("/nonexistent/robot.xml"), std::string::npos) << error(spec);
  spec = PaperPlantSpec();
  spec.model_xml = "<mujoco><worldbody><body><geom type=\"sphere\"";
  EXPECT_NE(error(spec).find("model: cannot load the MJCF"), std::string::npos) << error(spec);
  const std::string no_wheel =
      error(WithModel("name=\"wheel_left\" type=\"hinge\"", "name=\"left\" type=\"hinge\""));
  EXPECT_NE(no_wheel.find("unknown transmission target 'wheel_left'"), std::string::npos)
      << no_wheel;
  // An arena too small for the settle and the linearization: MuJoCo's fatal error, which its
  // own handler answers by waiting for Enter and exiting, is an error naming the plant file and
  // the reason.
  const std::string small_arena =
      error(WithModel("<size nconmax=\"50\" njmax=\"200\"/>",
                      "<size nconmax=\"50\" njmax=\"200\" nstack=\"1000\"/>"));
  EXPECT_NE(small_arena.find(std::string(kPaperPlantSource) + ": MuJoCo error in "),
            std::string::npos)
      << small_arena;
  EXPECT_NE(small_arena.find("Stack overflow"), std::string::npos) << small_arena;
  // Poses outside the limits: a shoulder beyond its joint range, a pitch beyond its safe bounds.
  PlantRun run(PaperPlant());
  EXPECT_NE(ErrorOf([&] {
              run.Reset(PlantPose().Set("shoulder_left", 3.0));
            }).find("outside the joint's range"),
            std::string::npos);
  EXPECT_NE(
      ErrorOf([&] { run.Reset(PlantPose().Set("root", "pitch", 1.0)); }).find("already a failure"),
      std::string::npos);
  EXPECT_THROW(run.state("no_such_state"), Error);
  EXPECT_EQ(run.state("pitch"), run.state()[PaperPlant().state_index("pitch")]);
}

// Exploration of the paper plant (its file's scheme: shoulder references in [-1.5, 1.5] rad/s
// held 2 to 12 steps, the arms kept in [-1, 1] rad, the safety monitor beyond |pitch| 0.2 rad).
// One minute keeps the suite short; the safety and limit logic is exercised within it.
ExplorationLog Minute(std::uint64_t seed) {
  PlantRun run(PaperPlant());
  PlantExplorationOptions options;
  options.seconds = 60.0;
  options.seed = seed;
  return ExplorePlant(run, options);
}

std::size_t Column(const ExplorationLog& log, const std::string& name) {
  const auto it = std::find(log.columns.begin(), log.columns.end(), name);
  EXPECT_NE(it, log.columns.end()) << name;
  return static_cast<std::size_t>(it - log.columns.begin());
}

TEST(PaperPlantExploration, SameSeedSameLogOtherSeedOtherLog) {
  const std::string first = FormatCsv(Minute(1));
  const std::string again = FormatCsv(Minute(1));
  const std::string other = FormatCsv(Minute(2));
  EXPECT_EQ(first, again);
  EXPECT_NE(first, other);
}

TEST(PaperPlantExploration, LogHasTheContractedLayoutAndNeverFalls) {
  const std::vector<ExploredAction> plan = ExplorationPlan(PaperPlant());
  ASSERT_EQ(plan.size(), 2u);
  EXPECT_EQ(plan[0].max, 1.5);
  EXPECT_EQ(plan[0].position_max, 1.0);
  const ExplorationLog log = Minute(3);
  ASSERT_EQ(log.rows(), 60u * 25u);
  ASSERT_EQ(log.columns.size(), 2u + 16u + 2u);
  EXPECT_EQ(log.columns[0], "t");
  EXPECT_EQ(log.columns[1], "episode");
  EXPECT_EQ(log.columns[2], "pitch");
  EXPECT_EQ(log.columns.back(), "shoulder_right_vel_ref");
  EXPECT_EQ(log.falls, 0) << (log.episode_endings.empty() ? "" : log.episode_endings[0]);
  EXPECT_EQ(log.episodes, 1);
  EXPECT_LT(log.safety_state_max_abs, PaperPlant().spec().states[0].safe_max);
  const std::size_t t = Column(log, "t"), episode = Column(log, "episode");
  const std::size_t left_ref = Column(log, "shoulder_left_vel_ref");
  const std::size_t left_pos = Column(log, "shoulder_left_pos");
  double min_ref = 0.0, max_ref = 0.0, min_arm = 0.0, max_arm = 0.0;
  for (std::size_t row = 0; row < log.rows(); ++row) {
    EXPECT_DOUBLE_EQ(log.at(row, t), static_cast<double>(row) / 25.0);
    EXPECT_EQ(log.at(row, episode), 0.0);
    min_ref = std::min(min_ref, log.at(row, left_ref));
    max_ref = std::max(max_ref, log.at(row, left_ref));
    min_arm = std::min(min_arm, log.at(row, left_pos));
    max_arm = std::max(max_arm, log.at(row, left_pos));
  }
  // The references use their range and respect it; the arms explore and stay in the box
  // (plus the servo's overshoot, below 0.05 rad at these speeds).
  const ExploredAction& left = plan[0];
  EXPECT_GE(min_ref, left.min);
  EXPECT_LE(max_ref, left.max);
  EXPECT_LT(min_ref, 0.8 * left.min);
  EXPECT_GT(max_ref, 0.8 * left.max);
  EXPECT_GT(min_arm, left.position_min - 0.05);
  EXPECT_LT(max_arm, left.position_max + 0.05);
  EXPECT_LT(min_arm, 0.5 * left.position_min);
  EXPECT_GT(max_arm, 0.5 * left.position_max);
}

TEST(PaperPlantExploration, LockedJointsAreConstantColumnsTheOthersVary) {
  const ExplorationLog log = Minute(4);
  for (std::size_t c = 2; c < log.columns.size(); ++c) {
    double low = log.at(0, c), high = low;
    for (std::size_t row = 0; row < log.rows(); ++row) {
      low = std::min(low, log.at(row, c));
      high = std::max(high, log.at(row, c));
    }
    // The learner's rule: constant when max - min <= 1e-9 max(|min|, |max|).
    const bool constant = high - low <= 1e-9 * std::max(std::abs(low), std::abs(high));
    const bool locked =
        log.columns[c].starts_with("trunk_") || log.columns[c].starts_with("elbow_");
    EXPECT_EQ(constant, locked) << log.columns[c] << " in [" << low << ", " << high << "]";
  }
}

TEST(PaperPlantExploration, RejectsBadOptionsBeforeSimulating) {
  PlantRun run(PaperPlant());
  PlantExplorationOptions options;
  options.seconds = -1.0;
  EXPECT_THROW(ExplorePlant(run, options), Error);
  // References beyond the servo's 3 rad/s.
  PlantSpec spec = PaperPlantSpec();
  spec.exploration.actions[0].max = 10.0;
  EXPECT_NE(ErrorOf([&] {
              Plant plant(spec);
            }).find("exploration.actions[0].range: [-1.5, 10] is outside the range [-3, 3]"),
            std::string::npos);
}

TEST(PaperPlantExploration, UnwritableOutputLeavesNoFile) {
  const std::string path = "/nonexistent_cml_folder/log.csv";
  EXPECT_THROW(io::CheckOutputPath(path), Error);
  PlantRun run(PaperPlant());
  PlantExplorationOptions options;
  options.seconds = 1.0;
  EXPECT_THROW(io::WriteFileAtomically(path, FormatCsv(ExplorePlant(run, options))), Error);
  EXPECT_FALSE(std::filesystem::exists(path));
}

}  // namespace
}  // namespace cml::sim
