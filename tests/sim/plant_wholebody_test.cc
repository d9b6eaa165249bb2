// plants/ubot5_wholebody.json: the uBot as a mobile manipulator. It loads with a stable wheel
// LQR, stands with its actions held, explores every effector without a fall, drives and turns
// at its speed and yaw-rate references, an arm reference moves the hand in the chassis frame,
// the heading frame does not lean with the body, the reach offsets follow the base, and the
// unwrapped heading counts whole turns.
#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstddef>
#include <cstdint>
#include <iterator>
#include <memory>
#include <numbers>
#include <string>
#include <utility>
#include <vector>

#include "cml/sim/plant.h"
#include "cml/sim/plant_exploration.h"
#include "cml/sim/plant_tools.h"
#include "learn_test_util.h"

namespace cml::sim {
namespace {

const std::string kPlantFile = std::string(CML_SOURCE_DIR) + "/plants/ubot5_wholebody.json";

// Steps run for seconds with action held; expects no failure.
void Hold(PlantRun& run, const Eigen::VectorXd& action, double seconds) {
  const int steps = static_cast<int>(std::lround(seconds / run.plant().action_period_s()));
  for (int k = 0; k < steps; ++k) {
    ASSERT_EQ(run.Step(action), PlantStatus::kOk) << run.status_message();
  }
}

// Every action at its hold value (0) but one.
Eigen::VectorXd OnlyAction(const Plant& plant, const char* name, double value) {
  Eigen::VectorXd action = Eigen::VectorXd::Zero(std::ssize(plant.action_names()));
  action[plant.action_index(name)] = value;
  return action;
}

TEST(WholeBodyPlant, LoadsWithAStableWheelLqr) {
  const Plant plant(kPlantFile);
  EXPECT_EQ(plant.state_names().size(), 42u);
  EXPECT_EQ(plant.target_names(), std::vector<std::string>{"reach"});
  EXPECT_EQ(plant.action_names().size(), 9u);
  ASSERT_EQ(plant.inner_loop().size(), 1u);
  const LqrDesign& lqr = plant.inner_loop()[0].lqr;
  EXPECT_LT(lqr.spectral_radius, 1.0);
  for (const std::complex<double>& pole : lqr.closed_loop_poles) EXPECT_LT(std::abs(pole), 1.0);
}

TEST(WholeBodyPlant, ItsDescriptionNamesHeadingFramesTargetsAndTheUnwrappedHeading) {
  const std::string text = DescribePlant(Plant(kPlantFile));
  EXPECT_NE(text.find("hand_left_hz              point_position  0.03          site hand_left "
                      "along [0, 0, 1] of chassis's heading"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("site hand_right from target reach along [0, 1, 0] of chassis's heading"),
            std::string::npos);
  EXPECT_NE(text.find("hand_left_z               point_position  0.03          site hand_left "
                      "along [0, 0, 1] of chassis\n"),
            std::string::npos);
  EXPECT_NE(text.find("heading_unwrapped         heading         0             body chassis, "
                      "unwrapped\n"),
            std::string::npos);
  EXPECT_NE(text.find("targets (1):\n  reach  at [0, 0, 0] (world"), std::string::npos);
}

TEST(WholeBodyPlant, StandsWithItsActionsHeld) {
  const Plant plant(kPlantFile);
  PlantRun run(plant);
  const Eigen::VectorXd hold = Eigen::VectorXd::Zero(std::ssize(plant.action_names()));
  Hold(run, hold, 10.0);
  EXPECT_LT(std::abs(run.state("pitch")), 1e-3);
  EXPECT_LT(std::hypot(run.state("base_x"), run.state("base_y")), 0.01);
  EXPECT_LT(std::abs(run.state("heading")), 1e-3);
}

TEST(WholeBodyPlant, ExploresEveryEffectorWithoutAFall) {
  const Plant plant(kPlantFile);
  PlantRun run(plant);
  PlantExplorationOptions options;
  options.seconds = 30.0;
  const ExplorationLog log = ExplorePlant(run, options);
  EXPECT_EQ(log.falls, 0) << (log.episode_endings.empty() ? "" : log.episode_endings.front());
  EXPECT_EQ(log.rows(), 750u);
  // The pitch stays well inside the safety monitor's 0.2 rad and the safe bound's 0.6 rad.
  EXPECT_LT(log.safety_state_max_abs, 0.2);
}

TEST(WholeBodyPlant, TheForwardSpeedReferenceDrivesTheBase) {
  const Plant plant(kPlantFile);
  PlantRun run(plant);
  // 0.3 m/s reached within 3 s (rate limited to 0.5 m/s^2), then held 2 s.
  const Eigen::VectorXd drive = OnlyAction(plant, "forward_speed_ref", 0.3);
  Hold(run, drive, 3.0);
  const double x = run.state("base_x");
  Hold(run, drive, 2.0);
  EXPECT_NEAR(run.state("forward_speed"), 0.3, 0.01);
  EXPECT_NEAR(run.state("base_x") - x, 0.6, 0.02);
  EXPECT_LT(std::abs(run.state("heading")), 1e-3);
  EXPECT_LT(std::abs(run.state("pitch")), 0.01);
}

TEST(WholeBodyPlant, TheYawRateReferenceTurnsTheBase) {
  const Plant plant(kPlantFile);
  PlantRun run(plant);
  const Eigen::VectorXd turn = OnlyAction(plant, "yaw_rate_ref", 0.5);
  Hold(run, turn, 1.0);
  const double heading = run.state("heading");
  Hold(run, turn, 2.0);
  EXPECT_NEAR(run.state("yaw_rate"), 0.5, 0.02);
  EXPECT_NEAR(run.state("heading") - heading, 1.0, 0.04);
  // Turning in place: the axle stays where it was.
  EXPECT_LT(std::hypot(run.state("base_x"), run.state("base_y")), 0.01);
}

TEST(WholeBodyPlant, AnArmReferenceMovesTheHandInTheChassisFrame) {
  const Plant plant(kPlantFile);
  PlantRun run(plant);
  const Eigen::Vector3d start(run.state("hand_left_x"), run.state("hand_left_y"),
                              run.state("hand_left_z"));
  // The left shoulder raised forward at 1 rad/s for 1.5 s, then held.
  Hold(run, OnlyAction(plant, "shoulder_pitch_left_vel_ref", 1.0), 1.5);
  Hold(run, Eigen::VectorXd::Zero(std::ssize(plant.action_names())), 1.0);
  const double shoulder = run.state("shoulder_pitch_left_pos");
  EXPECT_NEAR(shoulder, 1.5, 0.02);
  // The straight arm (0.42 m from the shoulder, 0.45 m above the axle) now points ahead.
  const double reach = 0.42;
  EXPECT_NEAR(run.state("hand_left_x") - start.x(), reach * std::sin(shoulder), 0.01);
  EXPECT_NEAR(run.state("hand_left_y"), start.y(), 1e-3);
  EXPECT_NEAR(run.state("hand_left_z") - start.z(), reach * (1.0 - std::cos(shoulder)), 0.01);
  // The right hand did not move.
  EXPECT_NEAR(run.state("hand_right_x"), 0.0, 1e-3);
}

TEST(WholeBodyPlant, TheHeadingFrameDoesNotLeanAndTheReachOffsetsFollowTheBase) {
  const Plant plant(kPlantFile);
  PlantRun run(plant);
  // A target 1.5 m ahead of the left hand.
  const Eigen::Vector3d target(1.5, 0.2, 0.55);
  run.SetTarget("reach", target);
  const mjModel* m = run.model();
  const int hand = mj_name2id(m, mjOBJ_SITE, "hand_left");
  const int chassis = mj_name2id(m, mjOBJ_BODY, "chassis");
  const auto hand_world = [&] {
    return Eigen::Vector3d(run.data()->site_xpos + 3 * std::ptrdiff_t{hand});
  };
  EXPECT_NEAR(run.state("reach_left_x"), -1.5, 1e-12);
  EXPECT_NEAR(run.state("reach_left_y"), 0.0, 1e-12);
  EXPECT_NEAR(run.state("reach_right_y"), -0.4, 1e-12);
  // The left arm raised ahead leans the body back, and the base drifts forward.
  Hold(run, OnlyAction(plant, "shoulder_pitch_left_vel_ref", 1.0), 1.5);
  Hold(run, Eigen::VectorXd::Zero(std::ssize(plant.action_names())), 2.0);
  EXPECT_LT(run.state("pitch"), -0.05);
  EXPECT_GT(run.state("base_x"), 0.1);
  // The heading frame's z is the hand's height above the axle, whatever the lean; the
  // chassis frame's z leans with the body.
  const double axle = run.data()->xpos[3 * chassis + 2];
  EXPECT_NEAR(run.state("hand_left_hz"), hand_world().z() - axle, 1e-9);
  EXPECT_GT(std::abs(run.state("hand_left_z") - run.state("hand_left_hz")), 0.01);
  // The offset from the target, turned by the heading.
  const Eigen::Vector3d offset =
      Eigen::AngleAxisd(-run.state("heading"), Eigen::Vector3d::UnitZ()) * (hand_world() - target);
  EXPECT_NEAR(run.state("reach_left_x"), offset.x(), 1e-9);
  EXPECT_NEAR(run.state("reach_left_y"), offset.y(), 1e-9);
  EXPECT_GT(run.state("reach_left_x"), -1.5 + 0.1 + 0.3);  // the base and the arm came closer
}

// What a model of the offsets relies on (docs/file-formats.md, "Targets"): fitted on a log
// with the target where the file puts it, it predicts the offsets from a target elsewhere as
// well as from that one.
TEST(WholeBodyPlant, AModelOfTheReachOffsetsServesAMovedTarget) {
  const Plant plant(kPlantFile);
  const std::vector<std::string> states = {"forward_speed",
                                           "yaw_rate",
                                           "trunk_yaw_pos",
                                           "trunk_yaw_vel",
                                           "shoulder_pitch_left_pos",
                                           "shoulder_roll_left_pos",
                                           "elbow_left_pos",
                                           "shoulder_pitch_left_vel",
                                           "shoulder_roll_left_vel",
                                           "elbow_left_vel",
                                           "reach_left_x",
                                           "reach_left_y"};
  const std::vector<std::string> actions = {
      "shoulder_pitch_left_vel_ref", "shoulder_roll_left_vel_ref", "elbow_left_vel_ref",
      "trunk_yaw_vel_ref",           "forward_speed_ref",          "yaw_rate_ref"};
  const auto explore = [&](std::uint64_t seed, const Eigen::Vector3d& target) {
    PlantRun run(plant);
    run.SetTarget("reach", target);
    PlantExplorationOptions options;
    options.seconds = 60.0;
    options.seed = seed;
    return ExplorePlant(run, options);
  };
  const FeatureModel model =
      fixtures::FitOnLog(plant, explore(1, Eigen::Vector3d::Zero()), states, actions);
  // RMS over a log's transitions of the offsets' one-step prediction error, and of their
  // step itself.
  const auto errors = [&](const ExplorationLog& log) {
    const auto column = [&](const std::string& name) {
      return static_cast<std::size_t>(std::find(log.columns.begin(), log.columns.end(), name) -
                                      log.columns.begin());
    };
    std::unique_ptr<ModelWorkspace> ws = model.MakeWorkspace();
    Eigen::VectorXd s(std::ssize(states)), a(std::ssize(actions)), y(std::ssize(states));
    double error = 0.0, step = 0.0;
    for (std::size_t row = 0; row + 1 < log.rows(); ++row) {
      for (Eigen::Index i = 0; i < s.size(); ++i) s[i] = log.at(row, column(states[i]));
      for (Eigen::Index i = 0; i < a.size(); ++i) a[i] = log.at(row, column(actions[i]));
      model.Predict(s, a, y, *ws);
      for (const char* name : {"reach_left_x", "reach_left_y"}) {
        const double next = log.at(row + 1, column(name));
        error += std::pow(y[model.OutputIndex(name)] - next, 2);
        step += std::pow(next - log.at(row, column(name)), 2);
      }
    }
    const auto rows = static_cast<double>(log.rows());
    return std::make_pair(std::sqrt(error / rows), std::sqrt(step / rows));
  };
  const auto [at_default, step] = errors(explore(2, Eigen::Vector3d::Zero()));
  const auto [moved, moved_step] = errors(explore(2, Eigen::Vector3d(0.6, -0.4, 0.3)));
  // This small model takes out more than half of each step (12 mm of 30 mm when measured),
  // and misses by as much with the target moved (11.9 mm; the moved offsets visit other parts
  // of the box, and their steps differ, 23 mm: the turning term grows with the offset): 20 %.
  EXPECT_LT(at_default, 0.5 * step);
  EXPECT_LT(moved, 1.2 * at_default);
  EXPECT_GT(std::abs(moved_step - step), 1e-3);  // the moved offsets did differ
}

TEST(WholeBodyPlant, TheUnwrappedHeadingCountsWholeTurns) {
  const Plant plant(kPlantFile);
  PlantRun run(plant);
  // 1 rad/s for 5 s: past +pi, where the heading wraps.
  Hold(run, OnlyAction(plant, "yaw_rate_ref", 1.0), 5.0);
  const double turn = 2.0 * std::numbers::pi;
  EXPECT_GT(run.state("heading_unwrapped"), std::numbers::pi + 0.5);
  EXPECT_LT(run.state("heading"), 0.0);
  EXPECT_NEAR(std::remainder(run.state("heading_unwrapped") - run.state("heading"), turn), 0.0,
              1e-12);
  run.Reset();
  EXPECT_EQ(run.state("heading_unwrapped"), 0.0);
}

}  // namespace
}  // namespace cml::sim
