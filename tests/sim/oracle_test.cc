// The oracle and the PlantRun copy it stands on: a copy follows its original bit for bit (the
// paper's plant, the whole-body plant, the zoo's sensor noise and encoders, with knobs and
// targets set); the finite-difference Jacobian on a plant whose one-step map is known; a
// prediction is the live run's next step bit for bit, a rollout its next steps; the states it
// refuses and the names it rejects; a control step that allocates nothing; and an episode in
// which the controller reaches a point with the whole-body plant's left hand through it.
#include "cml/sim/oracle.h"

#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "allocation_counter.h"
#include "cml/controller.h"
#include "cml/sim/paper_plant.h"
#include "cml/sim/runner.h"
#include "plant_test_util.h"
#include "test_util.h"

namespace cml::sim {
namespace {

using fixtures::PlantFolder;
using testing::ErrorOf;

const std::string kWholeBody = std::string(CML_SOURCE_DIR) + "/plants/ubot5_wholebody.json";

// A 2 kg slider pushed by a motor along x, no gravity along it, no damping, no contacts: one
// action period of N = 10 Euler steps of dt = 0.01 s under a force u moves it by
// dt^2 N (N + 1) / 2 u / m and changes its velocity by N dt u / m.
constexpr const char* kSliderXml = R"(
<mujoco model="slider">
  <compiler autolimits="true"/>
  <option timestep="0.01" integrator="Euler"/>
  <worldbody>
    <body name="block">
      <joint name="rail" type="slide" axis="1 0 0"/>
      <geom type="box" size="0.1 0.1 0.1" mass="2" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="push" joint="rail" ctrlrange="-10 10"/>
  </actuator>
</mujoco>
)";
constexpr const char* kSliderJson = R"({
  "format": "cml-plant",
  "version": 1,
  "model": "slider.xml",
  "action_rate_hz": 10,
  "states": [
    {"name": "x", "type": "joint_position", "joint": "rail"},
    {"name": "v", "type": "joint_velocity", "joint": "rail"}
  ],
  "actions": [
    {"name": "force", "type": "control", "kind": "torque", "actuator": "push", "range": [-10, 10]}
  ]
})";

// The same bits in n numbers (a copy must not differ in the last bit).
bool SameBits(const double* a, const double* b, std::size_t n) {
  return n == 0 || std::memcmp(a, b, sizeof(double) * n) == 0;
}

::testing::AssertionResult BitEqual(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  if (a.size() == b.size() && SameBits(a.data(), b.data(), static_cast<std::size_t>(a.size()))) {
    return ::testing::AssertionSuccess();
  }
  return ::testing::AssertionFailure() << "\n" << a.transpose() << "\nvs\n" << b.transpose();
}

// The whole run: its sensed state and actions, and MuJoCo's qpos, qvel, act, time.
void ExpectSameRun(const PlantRun& a, const PlantRun& b) {
  EXPECT_TRUE(BitEqual(a.state(), b.state()));
  EXPECT_TRUE(BitEqual(a.action(), b.action()));
  EXPECT_TRUE(BitEqual(a.inner_loop_controls(), b.inner_loop_controls()));
  const mjModel* m = a.model();
  const mjData *da = a.data(), *db = b.data();
  EXPECT_TRUE(SameBits(da->qpos, db->qpos, static_cast<std::size_t>(m->nq)));
  EXPECT_TRUE(SameBits(da->qvel, db->qvel, static_cast<std::size_t>(m->nv)));
  EXPECT_TRUE(SameBits(da->act, db->act, static_cast<std::size_t>(m->na)));
  EXPECT_EQ(a.time_s(), b.time_s());
  EXPECT_EQ(a.status(), b.status());
}

// Actions that change every few steps, within every action's range.
Eigen::VectorXd Wobble(const Plant& plant, int k) {
  const Eigen::Index n = std::ssize(plant.action_names());
  Eigen::VectorXd a(n);
  for (Eigen::Index j = 0; j < n; ++j) {
    const double mid = 0.5 * (plant.action_min()[j] + plant.action_max()[j]);
    const double half = 0.5 * (plant.action_max()[j] - plant.action_min()[j]);
    a[j] = mid + 0.3 * half * std::sin(0.7 * k + 1.3 * static_cast<double>(j));
  }
  return a;
}

// The original steps a while, is copied (into a copy made before the knobs were set), and the
// two step on together with the same actions.
void ExpectCopyFollows(PlantRun& original, int steps) {
  const Plant& plant = original.plant();
  PlantRun copy(plant);
  for (int k = 0; k < 5; ++k) original.Step(Wobble(plant, k));
  ASSERT_EQ(original.status(), PlantStatus::kOk) << original.status_message();
  copy.CopyStateFrom(original);
  ExpectSameRun(original, copy);
  for (int k = 5; k < 5 + steps; ++k) {
    original.Step(Wobble(plant, k));
    copy.Step(Wobble(plant, k));
  }
  ASSERT_EQ(original.status(), PlantStatus::kOk) << original.status_message();
  ExpectSameRun(original, copy);
  // Its knobs are the original's
  for (const std::string& knob : plant.knob_names())
    EXPECT_EQ(copy.knob(knob), original.knob(knob));
}

TEST(PlantRunCopy, FollowsThePaperPlantBitForBitWithKnobsSet) {
  const Plant plant(PaperPlantSpec());
  PlantRun original(plant);
  original.SetKnob("slope_deg", 2.0);
  original.SetKnob("mass_scale", 1.1);
  original.SetKnob("floor_friction", 0.8);
  original.SetVariant(plant.inner_loop().back().name);
  ExpectCopyFollows(original, 25);
}

TEST(PlantRunCopy, FollowsTheWholeBodyPlantBitForBitWithKnobsAndTargetSet) {
  const Plant plant(kWholeBody);
  PlantRun original(plant);
  original.SetKnob("hand_left_payload", 0.3);
  original.SetKnob("wheel_strength", 0.9);
  original.SetTarget("reach", Eigen::Vector3d(1.0, -0.5, 0.4));
  ExpectCopyFollows(original, 25);
  // A copy taken again after the knobs change follows again (its model is renewed)
  PlantRun copy(plant);
  copy.CopyStateFrom(original);
  original.SetKnob("floor_friction", 0.6);
  copy.CopyStateFrom(original);
  for (int k = 0; k < 10; ++k) {
    original.Step(Wobble(plant, k));
    copy.Step(Wobble(plant, k));
  }
  ExpectSameRun(original, copy);
  EXPECT_EQ(copy.target("reach"), original.target("reach"));
}

TEST(PlantRunCopy, CarriesTheSensorNoiseAndEncodersOfTheZoo) {
  PlantFolder folder;
  folder.Write("zoo.xml", fixtures::kZooXml);
  const Plant plant(folder.Write("zoo.json", fixtures::kZooJson));
  PlantRun original(plant);
  ExpectCopyFollows(original, 20);
}

TEST(PlantRunCopy, RefusesARunOfAnotherPlant) {
  const Plant paper(PaperPlantSpec());
  const Plant other(PaperPlantSpec());
  PlantRun a(paper), b(other);
  EXPECT_NE(ErrorOf([&] { a.CopyStateFrom(b); }).find("expected a run of the same plant"),
            std::string::npos);
  PlantRun same(paper);
  same.CopyStateFrom(a);  // a copy of the same Plant object
}

// The oracle of every plant state and action.
ModelDescription Everything(const Plant& plant) {
  ModelDescription d;
  d.state = plant.state_names();
  d.action = plant.action_names();
  d.outputs = plant.state_names();
  return d;
}

TEST(Oracle, JacobianOfALinearStepIsExact) {
  PlantFolder folder;
  folder.Write("slider.xml", kSliderXml);
  const Plant plant(folder.Write("slider.json", kSliderJson));
  PlantRun live(plant);
  live.Step(Eigen::VectorXd::Constant(1, 3.0));
  OracleModel oracle(plant, Everything(plant));
  oracle.Sync(live);
  auto ws = oracle.MakeWorkspace();
  // d x / d u = dt^2 N (N + 1) / (2 m), d v / d u = N dt / m, at any force, a bound included
  const double dt = 0.01, n = 10.0, mass = 2.0;
  Eigen::MatrixXd expected(2, 1);
  expected << dt * dt * n * (n + 1.0) / (2.0 * mass), n * dt / mass;
  Eigen::MatrixXd J(2, 1);
  // Rounding in the difference of two steps over 2 h, h = 1e-4 x 20: about 1e-16 / 4e-3
  constexpr double kTolerance = 1e-11;
  for (const double u : {0.0, 4.0, 10.0, -10.0}) {
    oracle.JacobianAction(live.state(), Eigen::VectorXd::Constant(1, u), J, *ws);
    EXPECT_TRUE(testing::MatrixNear(J, expected, kTolerance)) << "u = " << u;
  }
  // Beyond the range the plant clamps the force: no derivative
  oracle.JacobianAction(live.state(), Eigen::VectorXd::Constant(1, 12.0), J, *ws);
  EXPECT_EQ(J.norm(), 0.0);
  // The prediction is the step: x + N dt v + dt^2 N (N + 1) / 2 u / m
  Eigen::VectorXd y(2);
  oracle.Predict(live.state(), Eigen::VectorXd::Constant(1, 4.0), y, *ws);
  const double x = live.state()[0], v = live.state()[1];
  EXPECT_NEAR(y[0], x + n * dt * v + expected(0, 0) * 4.0, 1e-15);
  EXPECT_NEAR(y[1], v + expected(1, 0) * 4.0, 1e-15);
}

TEST(Oracle, AHorizonRollsAChangeOutHeldOrForOnePeriodByTheActionsKind) {
  PlantFolder folder;
  folder.Write("slider.xml", kSliderXml);
  const double dt = 0.01, n = 10.0, mass = 2.0;
  constexpr int kHorizon = 3;
  const double steps = n * kHorizon;  // Euler steps in the horizon
  for (const char* kind : {"torque", "velocity"}) {
    std::string json = kSliderJson;
    json.replace(json.find("\"torque\""), 8, std::string("\"") + kind + "\"");
    const Plant plant(folder.Write(std::string(kind) + ".json", json));
    PlantRun live(plant);
    live.Step(Eigen::VectorXd::Constant(1, 3.0));
    OracleModel oracle(plant, Everything(plant), OracleModel::kDefaultRelativeStep, kHorizon);
    oracle.Sync(live);
    auto ws = oracle.MakeWorkspace();
    // The prediction is the live run after the horizon's periods with the action held
    const Eigen::VectorXd u = Eigen::VectorXd::Constant(1, 4.0);
    Eigen::VectorXd y(2);
    oracle.Predict(live.state(), u, y, *ws);
    Eigen::MatrixXd J(2, 1);
    oracle.JacobianAction(live.state(), u, J, *ws);
    Eigen::MatrixXd expected(2, 1);
    if (std::string(kind) == "torque") {
      // The change held for all 30 steps
      expected << dt * dt * steps * (steps + 1.0) / (2.0 * mass), steps * dt / mass;
    } else {
      // The change for the first period's 10 steps, then 20 steps at the velocity it left
      expected << dt * dt * n * (n + 1.0) / (2.0 * mass) + (steps - n) * dt * n * dt / mass,
          n * dt / mass;
    }
    EXPECT_TRUE(testing::MatrixNear(J, expected, 1e-10)) << kind << "\n" << J;
    for (int k = 0; k < kHorizon; ++k) live.Step(u);
    EXPECT_TRUE(BitEqual(y, live.state())) << kind;
  }
  const Plant plant(folder.Write("torque.json", kSliderJson));
  for (const int horizon : {0, Controller::kMaxAutoHorizon + 1}) {
    EXPECT_NE(ErrorOf([&] {
                OracleModel(plant, Everything(plant), 1e-4, horizon);
              }).find("OracleModel: expected a horizon in [1, 1000] action periods, got"),
              std::string::npos);
  }
}

TEST(Oracle, PredictsTheLiveRunsNextStepsBitForBit) {
  const Plant plant(kWholeBody);
  PlantRun live(plant);
  live.SetTarget("reach", Eigen::Vector3d(1.5, 0.2, 0.5));
  for (int k = 0; k < 5; ++k) live.Step(Wobble(plant, k));
  OracleModel oracle(plant, Everything(plant));
  auto ws = oracle.MakeWorkspace();
  const Eigen::Index n_s = std::ssize(plant.state_names());
  Eigen::VectorXd y1(n_s), y2(n_s), again(n_s), previous(n_s);
  Eigen::MatrixXd J(n_s, std::ssize(plant.action_names()));
  // One step, and the rollout's second step from the first's prediction
  oracle.Sync(live);
  const Eigen::VectorXd s0 = live.state();
  const Eigen::VectorXd a0 = Wobble(plant, 5), a1 = Wobble(plant, 6);
  oracle.Predict(s0, a0, y1, *ws);
  oracle.Predict(y1, a1, y2, *ws);
  // A Jacobian in between changes neither
  oracle.JacobianAction(s0, a0, J, *ws);
  EXPECT_TRUE(J.allFinite());
  oracle.Predict(s0, a0, again, *ws);
  EXPECT_TRUE(BitEqual(again, y1));
  live.Step(a0);
  EXPECT_TRUE(BitEqual(y1, live.state()));
  oracle.Sync(live);
  live.Step(a1);
  EXPECT_TRUE(BitEqual(y2, live.state()));
  // After a Sync, the last step predicted from the snapshot before it is the live run's
  oracle.Sync(live);
  oracle.Predict(y1, a1, previous, *ws);
  EXPECT_TRUE(BitEqual(previous, live.state()));
}

TEST(Oracle, RefusesStatesItHasNoSnapshotOf) {
  const Plant plant(kWholeBody);
  PlantRun live(plant);
  OracleModel oracle(plant, Everything(plant));
  auto ws = oracle.MakeWorkspace();
  const Eigen::Index n_s = std::ssize(plant.state_names());
  const Eigen::VectorXd a = Eigen::VectorXd::Zero(std::ssize(plant.action_names()));
  Eigen::VectorXd y(n_s);
  EXPECT_NE(ErrorOf([&] { oracle.Predict(live.state(), a, y, *ws); }).find("call Sync first"),
            std::string::npos);
  oracle.Sync(live);
  Eigen::VectorXd moved = live.state();
  moved[0] += 1e-9;
  EXPECT_NE(ErrorOf([&] {
              oracle.Predict(moved, a, y, *ws);
            }).find("OracleModel::Predict: the state is not the synced one"),
            std::string::npos);
  Eigen::MatrixXd J(n_s, a.size()), Js(n_s, n_s);
  EXPECT_NE(
      ErrorOf([&] { oracle.JacobianAction(moved, a, J, *ws); }).find("OracleModel::JacobianAction"),
      std::string::npos);
  // No derivative over the states, and hence no automatic horizon
  EXPECT_NE(ErrorOf([&] {
              oracle.JacobianState(live.state(), a, Js, *ws);
            }).find("use the controller at horizon 1"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              Controller(oracle, ParseObjectiveSpec("hand_left_hz=0.5"), ControllerOptions{});
            }).find("ControllerOptions::horizon = 1"),
            std::string::npos);
  // A chain ends at the next Sync: its tip is no longer a start
  oracle.Predict(live.state(), a, y, *ws);
  live.Step(a);
  live.Step(a);
  oracle.Sync(live);
  oracle.Sync(live);
  EXPECT_NE(ErrorOf([&] { oracle.Predict(y, a, y, *ws); }).find("not the synced one"),
            std::string::npos);
}

TEST(Oracle, RejectsNamesAndKindsThatAreNotThePlants) {
  const Plant plant(kWholeBody);
  ModelDescription d = Everything(plant);
  d.state[0] = "pich";
  const std::string state = ErrorOf([&] { OracleModel(plant, d); });
  EXPECT_NE(state.find("OracleModel: state input 'pich' is not one of the plant's"),
            std::string::npos)
      << state;
  EXPECT_NE(state.find("states: pitch, pitch_rate"), std::string::npos) << state;
  d = Everything(plant);
  d.outputs.push_back("hand_left_w");
  EXPECT_NE(ErrorOf([&] {
              OracleModel(plant, d);
            }).find("output 'hand_left_w' is not one of the plant's"),
            std::string::npos);
  d = Everything(plant);
  d.action = {"elbow_left_vel_ref", "elbow_lft_vel_ref"};
  const std::string action = ErrorOf([&] { OracleModel(plant, d); });
  EXPECT_NE(action.find("action 'elbow_lft_vel_ref' is not one of the plant's"), std::string::npos)
      << action;
  EXPECT_NE(action.find("actions: shoulder_pitch_left_vel_ref"), std::string::npos) << action;
  d = Everything(plant);
  d.action = {"forward_speed_ref"};
  d.action_kinds = {ActionKind::kVelocity};
  EXPECT_NE(ErrorOf([&] { OracleModel(plant, d); })
                .find("action 'forward_speed_ref' is of kind velocity in the description, torque "
                      "in the plant"),
            std::string::npos);
  d.action_kinds = {ActionKind::kTorque, ActionKind::kTorque};
  EXPECT_NE(ErrorOf([&] {
              OracleModel(plant, d);
            }).find("expected 1 action kinds (one per action) or none, got 2"),
            std::string::npos);
  d.action_kinds.clear();
  EXPECT_EQ(OracleModel(plant, d).action_kinds(), std::vector<ActionKind>{ActionKind::kTorque});
  EXPECT_NE(ErrorOf([&] { OracleModel(plant, d, 0.0); }).find("expected a relative step"),
            std::string::npos);
  // A run of another plant
  OracleModel oracle(plant, d);
  PlantRun stranger{Plant(PaperPlantSpec())};
  EXPECT_NE(ErrorOf([&] { oracle.Sync(stranger); }).find("expected a run of the same plant"),
            std::string::npos);
}

TEST(Oracle, TrustsEveryStateAndTakesTheActionBoxOfTheDescription) {
  const Plant plant(kWholeBody);
  ModelDescription d;
  d.state = {"pitch", "hand_left_hz"};
  d.action = {"elbow_left_vel_ref", "forward_speed_ref"};
  d.outputs = {"hand_left_hz"};
  d.noise_covariance = Eigen::MatrixXd::Constant(1, 1, 0.01);
  // Without a box: the plant's ranges over the actions
  const OracleModel plain(plant, d);
  constexpr double kInf = std::numeric_limits<double>::infinity();
  EXPECT_EQ(plain.input_min(), Eigen::Vector4d(-kInf, -kInf, -3.0, -0.8));
  EXPECT_EQ(plain.input_max(), Eigen::Vector4d(kInf, kInf, 3.0, 0.8));
  EXPECT_EQ(plain.noise_covariance(), Eigen::MatrixXd::Zero(1, 1));
  // With a learned model's box: its action part
  d.input_min = Eigen::Vector4d(-0.2, 0.0, -1.5, -0.6);
  d.input_max = Eigen::Vector4d(0.1, 0.8, 1.5, 0.4);
  const OracleModel boxed(plant, d);
  EXPECT_EQ(boxed.input_min(), Eigen::Vector4d(-kInf, -kInf, -1.5, -0.6));
  EXPECT_EQ(boxed.input_max(), Eigen::Vector4d(kInf, kInf, 1.5, 0.4));
  auto ws = boxed.MakeWorkspace();
  EXPECT_TRUE(boxed.Trusts(Eigen::Vector2d(5.0, -3.0), Eigen::Vector2d(1.5, 0.4), 0.0, *ws));
  EXPECT_FALSE(boxed.Trusts(Eigen::Vector2d(5.0, -3.0), Eigen::Vector2d(1.6, 0.4), 0.0, *ws));
}

// The left hand in the heading frame, moved by the left arm's three velocity references.
ModelDescription LeftHand() {
  ModelDescription d;
  d.state = {"hand_left_hx", "hand_left_hy", "hand_left_hz"};
  d.action = {"shoulder_pitch_left_vel_ref", "shoulder_roll_left_vel_ref", "elbow_left_vel_ref"};
  d.outputs = d.state;
  return d;
}

TEST(Oracle, AControlStepAllocatesNothing) {
  const Plant plant(kWholeBody);
  PlantRun live(plant);
  OracleModel oracle(plant, LeftHand());
  ControllerOptions options;
  options.horizon = 1;
  Controller controller(oracle, ParseObjectiveSpec("hand_left_hx=0.3,hand_left_hz=0.5"), options);
  Eigen::VectorXd s(3), a(3), action = Eigen::VectorXd::Zero(9);
  const auto step = [&] {
    oracle.Sync(live);
    for (int i = 0; i < 3; ++i) s[i] = live.state()[plant.state_index(oracle.state_names()[i])];
    for (int j = 0; j < 3; ++j) a[j] = live.action()[j];
    action.head(3) = controller.Step(s, a).action;
    live.Step(action);
  };
  step();
  step();
  g_allocations = 0;
  g_counting = true;
  for (int k = 0; k < 3; ++k) step();
  g_counting = false;
  EXPECT_EQ(g_allocations, 0);
  EXPECT_EQ(live.status(), PlantStatus::kOk);
}

TEST(Oracle, TheControllerReachesAPointWithTheLeftHandThroughIt) {
  const Plant plant(kWholeBody);
  PlantRun run(plant);
  OracleModel oracle(plant, LeftHand());
  // The limits from the oracle's action box (the plant's ranges, +-3 rad/s), saturated in the
  // null space: clipped after the solve instead, the large steps from the hanging arm's
  // near-singular Jacobian swing it back against its joint limits
  ControllerOptions options;
  options.horizon = 1;
  options.limits = LimitScheme::kNullSpace;
  const ObjectiveSpec objective =
      ParseObjectiveSpec("hand_left_hx=0.3,hand_left_hy=0.3,hand_left_hz=0.5");
  Controller controller(oracle, objective, options);
  EXPECT_EQ(controller.action_max(), Eigen::Vector3d::Constant(3.0));
  EpisodeOptions episode;
  episode.seconds = 2.0;
  const EpisodeResult result = RunEpisode(run, WithOracle(episode, oracle), &controller);
  const EpisodeMetrics& m = result.metrics;
  ASSERT_FALSE(m.fell) << m.status_message;
  const auto hand = [&](const char* name) { return m.final_state[plant.state_index(name)]; };
  const Eigen::Vector3d miss(hand("hand_left_hx") - 0.3, hand("hand_left_hy") - 0.3,
                             hand("hand_left_hz") - 0.5);
  // From the hanging arm, 0.57 m away: within 0.1 mm in 2 s, settled (phi at 1 % of its start)
  // within 1 s
  EXPECT_LT(miss.norm(), 1e-4);
  EXPECT_LT(m.settle_time_s, 1.0);
}

}  // namespace
}  // namespace cml::sim
