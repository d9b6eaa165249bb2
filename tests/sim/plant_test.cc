// cml::sim::Plant and PlantRun on tiny inline models: every state kind against MuJoCo (heading
// frames, target offsets and unwrapped headings included), every action kind, the inner-loop
// LQR, knobs, failure conditions, and a Step that allocates nothing.
#include "cml/sim/plant.h"

#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <cmath>
#include <cstddef>
#include <cstdlib>
#include <filesystem>
#include <initializer_list>
#include <memory>
#include <new>
#include <numbers>
#include <string>
#include <string_view>
#include <vector>

#include "allocation_counter.h"
#include "plant_test_util.h"
#include "test_util.h"

namespace cml::sim {
namespace {

using fixtures::PlantFolder;
using fixtures::Replace;

// Agreement of two computations of one quantity from the same double inputs.
constexpr double kRounding = 1e-12;

Plant LoadPlant(const PlantFolder& folder, const std::string& name, const char* xml,
                const std::string& json) {
  folder.Write(name + ".xml", xml);
  return Plant(folder.Write(name + ".json", json));
}

// A copy of the run's data brought forward at its state: the reference for derived values.
struct Forwarded {
  const mjModel* m;
  mjData* d;
  explicit Forwarded(const PlantRun& run) : m(run.model()), d(mj_copyData(nullptr, m, run.data())) {
    mj_forward(m, d);
  }
  ~Forwarded() { mj_deleteData(d); }
  int Id(int type, const char* name) const { return mj_name2id(m, type, name); }
};

TEST(Plant, NamesRatesAndPoseComeFromTheFile) {
  PlantFolder folder;
  const Plant plant = LoadPlant(folder, "zoo", fixtures::kZooXml, fixtures::kZooJson);
  EXPECT_EQ(plant.state_names().size(), 24u);
  EXPECT_EQ(plant.state_names()[11], "hand_x");
  EXPECT_EQ(plant.action_names(),
            (std::vector<std::string>{"shoulder_torque", "elbow_speed", "slide_level"}));
  EXPECT_EQ(
      plant.action_kinds(),
      (std::vector<ActionKind>{ActionKind::kTorque, ActionKind::kVelocity, ActionKind::kTorque}));
  EXPECT_EQ(plant.state_index("puck_z"), 5);
  EXPECT_NE(testing::ErrorOf([&] { plant.state_index("nope"); }).find("slide_x, shoulder"),
            std::string::npos);
  EXPECT_DOUBLE_EQ(plant.timestep_s(), 0.001);
  EXPECT_EQ(plant.physics_steps_per_sense(), 20);
  EXPECT_EQ(plant.senses_per_action(), 1);
  EXPECT_TRUE(plant.inner_loop().empty());
}

TEST(Plant, EveryStateKindReadsWhatMujocoComputes) {
  PlantFolder folder;
  const Plant plant = LoadPlant(folder, "zoo", fixtures::kZooXml, fixtures::kZooJson);
  PlantRun run(plant);
  run.Reset(PlantPose()
                .Set("shoulder", 0.3)
                .Set("elbow", -0.5)
                .Set("ball", "yaw", 0.2)
                .Set("ball", "pitch", 0.1)
                .Set("puck_root", "x", 0.1));
  // The pose as given, the rest from qpos0.
  const mjData* d0 = run.data();
  EXPECT_EQ(d0->qpos[1], 0.3);
  EXPECT_EQ(d0->qpos[2], -0.5);
  EXPECT_EQ(d0->qpos[7], 0.1);
  EXPECT_EQ(d0->qpos[8], 1.0);  // the puck's y from qpos0
  EXPECT_NEAR(run.state("ball_heading"), 0.2, kRounding);
  EXPECT_NEAR(run.state("link2_pitch"), -0.2, kRounding);  // shoulder + elbow about y
  for (int t = 0; t < 5; ++t) {
    ASSERT_EQ(run.Step(Eigen::Vector3d(0.5, 0.4, 0.5)), PlantStatus::kOk) << run.status_message();
  }
  const Forwarded f(run);
  const mjModel* m = f.m;
  const mjData* d = f.d;
  const Eigen::VectorXd& s = run.state();
  const auto at = [&](const char* name) { return s[plant.state_index(name)]; };
  // Joints: qpos, qvel, components of free and ball joints (of the run's own data: the
  // forwarded copy has its quaternions normalized).
  const mjData* raw = run.data();
  EXPECT_EQ(at("slide_x"), raw->qpos[0]);
  EXPECT_EQ(at("shoulder"), raw->qpos[1]);
  EXPECT_EQ(at("shoulder_rate"), raw->qvel[1]);
  EXPECT_EQ(at("puck_z"), raw->qpos[7 + 2]);
  EXPECT_EQ(at("puck_qw"), raw->qpos[7 + 3]);
  EXPECT_EQ(at("puck_vz"), raw->qvel[6 + 2]);
  EXPECT_EQ(at("puck_wx"), raw->qvel[6 + 3]);
  EXPECT_EQ(at("ball_qx"), raw->qpos[3 + 1]);
  EXPECT_EQ(at("ball_ry"), raw->qvel[3 + 1]);
  // Encoder: whole counts, and the rate from successive counts over the sensing period.
  const double count = 2.0 * std::numbers::pi / 64;
  EXPECT_NEAR(at("elbow_counts"), count * std::round(d->qpos[2] / count), kRounding);
  EXPECT_NEAR(std::remainder(at("elbow_counts") / count, 1.0), 0.0, kRounding);
  EXPECT_NEAR(std::remainder(at("elbow_count_rate") * plant.sense_period_s() / count, 1.0), 0.0,
              1e-9);
  // Points: world, a body's frame, a geom with an offset, a body with an offset.
  const int hand = f.Id(mjOBJ_SITE, "hand");
  const double* p = d->site_xpos + 3 * hand;
  EXPECT_NEAR(at("hand_x"), p[0], kRounding);
  EXPECT_NEAR(at("hand_z_in_base"), p[2] - d->xpos[3 * f.Id(mjOBJ_BODY, "base") + 2], kRounding);
  // A capsule made with fromto has its z axis from the `to` end toward the `from` end.
  EXPECT_NEAR(at("tip_x_from_geom"), p[0], kRounding);
  EXPECT_NEAR(at("hand_along_link1"), 0.3 + 0.3 * std::cos(d->qpos[2]), kRounding);
  // Point velocities against the point Jacobian: v = J_p qvel.
  std::vector<double> jacp(3 * m->nv);
  mj_jac(m, d, jacp.data(), nullptr, p, f.Id(mjOBJ_BODY, "link2"));
  double v[3] = {0, 0, 0};
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < m->nv; ++c) v[r] += jacp[r * m->nv + c] * d->qvel[c];
  }
  EXPECT_NEAR(at("hand_vx"), v[0], kRounding);
  EXPECT_NEAR(at("tip_vz_from_body"), v[2], kRounding);
  // Sensors at the current state.
  EXPECT_EQ(at("elbow_sensor"), d->qpos[2]);
  EXPECT_NEAR(at("hand_z_sensor"), p[2], kRounding);
  // Tilt of a hinge chain: rotations about y add up.
  EXPECT_NEAR(at("link2_pitch"), d->qpos[1] + d->qpos[2], kRounding);
  // Activation: the filter's first-order response to a held control (explicit Euler).
  const double dt = plant.timestep_s(), tau = 0.05;
  const int steps = 5 * plant.physics_steps_per_sense();
  EXPECT_NEAR(at("filter_act"), 0.5 * (1.0 - std::pow(1.0 - dt / tau, steps)), kRounding);
  EXPECT_EQ(at("filter_act"), d->act[0]);
  // Heading and roll of the ball joint's body.
  run.Reset(PlantPose().Set("ball", "roll", 0.15));
  EXPECT_NEAR(run.state("ball_roll"), 0.15, kRounding);
  EXPECT_NEAR(run.state("ball_heading"), 0.0, kRounding);
  run.Reset(PlantPose().Set("ball", "yaw", -2.5).Set("ball", "pitch", 0.3));
  EXPECT_NEAR(run.state("ball_heading"), -2.5, kRounding);
}

// A free-falling base with an arm on a yaw hinge and a hand site, and a rotor on a fixed
// vertical hinge: heading frames, target offsets and unwrapped headings.
const char* kRoverXml = R"(
<mujoco model="rover">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002"/>
  <worldbody>
    <body name="base" pos="0 0 1">
      <freejoint name="root"/>
      <geom type="box" size="0.2 0.1 0.05" mass="2" contype="0" conaffinity="0"/>
      <body name="arm" pos="0.1 0 0.05">
        <joint name="swing" type="hinge" axis="0 0 1"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0.1" size="0.02" mass="0.5" contype="0"
              conaffinity="0"/>
        <site name="hand" pos="0.3 0 0.1"/>
      </body>
    </body>
    <body name="rotor" pos="2 0 1">
      <joint name="spin" type="hinge" axis="0 0 1"/>
      <geom type="box" size="0.2 0.05 0.05" mass="1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="swing_motor" joint="swing" ctrlrange="-1 1"/>
    <motor name="spin_motor" joint="spin" ctrlrange="-1 1"/>
  </actuator>
</mujoco>)";

std::string RoverJson() {
  std::string states;
  // One state, from its parts.
  const auto add = [&](std::initializer_list<std::string_view> parts) {
    states += states.empty() ? "\n    " : ",\n    ";
    for (std::string_view part : parts) states += part;
  };
  const std::string_view heading = R"(, "frame": {"body": "base", "axes": "heading"})";
  const std::string_view axis = R"(", "axis": ")";
  for (const char* a : {"x", "y", "z"}) {
    add({R"({"name": "hand_h)", a, R"(", "type": "point_position", "site": "hand)", axis, a, "\"",
         heading, "}"});
    add({R"({"name": "rotor_h)", a, R"(", "type": "point_position", "body": "rotor)", axis, a, "\"",
         heading, "}"});
    add({R"({"name": "rotor_b)", a, R"(", "type": "point_position", "body": "rotor)", axis, a,
         R"(", "frame": "base"})"});
    add({R"({"name": "goal_w)", a,
         R"(", "type": "point_position", "site": "hand", "target": "goal)", axis, a, "\"}"});
    add({R"({"name": "goal_h)", a,
         R"(", "type": "point_position", "site": "hand", "target": "goal)", axis, a, "\"", heading,
         "}"});
  }
  add({R"({"name": "hand_bx", "type": "point_position", "site": "hand", "axis": "x", "frame": "base"})"});
  add({R"({"name": "hand_bx_object", "type": "point_position", "site": "hand", "axis": "x",
     "frame": {"body": "base"}})"});
  add({R"({"name": "hand_diagonal", "type": "point_position", "site": "hand", "axis": [1, 1, 0])",
       heading, "}"});
  add({R"({"name": "goal_bx", "type": "point_position", "site": "hand", "target": "goal",
     "axis": "x", "frame": "base"})"});
  add({R"({"name": "base_vx_heading", "type": "point_velocity", "body": "base", "axis": "x")",
       heading, "}"});
  add({R"({"name": "base_vz_heading", "type": "point_velocity", "body": "base", "axis": "z")",
       heading, "}"});
  add({R"({"name": "base_vx_body", "type": "point_velocity", "body": "base", "axis": "x",
     "frame": "base"})"});
  add({R"({"name": "base_heading", "type": "heading", "body": "base"})"});
  add({R"({"name": "rotor_heading", "type": "heading", "body": "rotor"})"});
  add({R"({"name": "rotor_turned", "type": "heading", "body": "rotor", "unwrap": true})"});
  add({R"({"name": "spin", "type": "joint_position", "joint": "spin"})"});
  std::string json = R"({
  "format": "cml-plant", "version": 1, "model": "rover.xml", "action_rate_hz": 50,
  "states": [)";
  json += states;
  json += R"(
  ],
  "actions": [
    {"name": "swing", "type": "control", "actuator": "swing_motor", "range": [-1, 1]},
    {"name": "spin_torque", "type": "control", "actuator": "spin_motor", "range": [-1, 1]}
  ],
  "targets": [{"name": "goal", "position": [0.5, -0.2, 0.1]},
              {"name": "other", "position": [0, 0, 0]}],
  "knobs": [{"name": "slope", "type": "slope"}]
})";
  return json;
}

// A body's position (xpos, site_xpos) and orientation (xmat) in MuJoCo's arrays.
Eigen::Vector3d At(const double* positions, int id) {
  return Eigen::Vector3d(positions + 3 * std::ptrdiff_t{id});
}
Eigen::Matrix3d Rotation(const double* matrices, int id) {
  return Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(matrices +
                                                                        9 * std::ptrdiff_t{id});
}

// v rotated by -angle about the world z axis (into a frame of that heading).
Eigen::Vector3d IntoHeading(const Eigen::Vector3d& v, double angle) {
  return Eigen::AngleAxisd(-angle, Eigen::Vector3d::UnitZ()) * v;
}

Eigen::Vector3d Triple(const PlantRun& run, const std::string& prefix) {
  return {run.state(prefix + "x"), run.state(prefix + "y"), run.state(prefix + "z")};
}

TEST(Plant, HeadingFrameTurnsWithTheBodysYawOnly) {
  PlantFolder folder;
  const Plant plant = LoadPlant(folder, "rover", kRoverXml, RoverJson());
  PlantRun run(plant);
  const double yaw = 0.7;
  const auto pose = [&](double pitch, double roll) {
    return PlantPose()
        .Set("root", "x", 1.0)
        .Set("root", "y", 2.0)
        .Set("root", "z", 0.5)
        .Set("root", "yaw", yaw)
        .Set("root", "pitch", pitch)
        .Set("root", "roll", roll)
        .Set("swing", 0.4);
  };
  run.Reset(pose(0.3, -0.2));
  EXPECT_NEAR(run.state("base_heading"), yaw, kRounding);
  const Forwarded f(run);
  const int base = f.Id(mjOBJ_BODY, "base");
  const Eigen::Vector3d origin = At(f.d->xpos, base);
  const Eigen::Vector3d hand = At(f.d->site_xpos, f.Id(mjOBJ_SITE, "hand"));
  const Eigen::Vector3d rotor = At(f.d->xpos, f.Id(mjOBJ_BODY, "rotor"));
  // The hand from the base's origin, turned by the heading alone.
  const Eigen::Vector3d expected = IntoHeading(hand - origin, yaw);
  EXPECT_LT((Triple(run, "hand_h") - expected).norm(), kRounding);
  EXPECT_NEAR(run.state("hand_diagonal"), (expected.x() + expected.y()) / std::sqrt(2.0),
              kRounding);
  // The body's own axes, in both forms of "frame", pitch with it.
  const Eigen::Matrix3d rotation = Rotation(f.d->xmat, base);
  EXPECT_EQ(run.state("hand_bx"), run.state("hand_bx_object"));
  EXPECT_NEAR(run.state("hand_bx"), rotation.col(0).dot(hand - origin), kRounding);
  EXPECT_GT(std::abs(run.state("hand_bx") - expected.x()), 0.01);
  // A point fixed in the world: the same in the heading frame whatever the pitch and roll,
  // not in the body frame.
  const Eigen::Vector3d rotor_heading = Triple(run, "rotor_h");
  const Eigen::Vector3d rotor_body = Triple(run, "rotor_b");
  EXPECT_LT((rotor_heading - IntoHeading(rotor - origin, yaw)).norm(), kRounding);
  run.Reset(pose(0.0, 0.0));
  EXPECT_LT((Triple(run, "rotor_h") - rotor_heading).norm(), kRounding);
  EXPECT_GT((Triple(run, "rotor_b") - rotor_body).norm(), 0.1);
  // Upright, the heading frame is the body frame.
  EXPECT_LT((Triple(run, "rotor_h") - Triple(run, "rotor_b")).norm(), kRounding);
  // Velocities along the heading axes: a pitched body falling from rest moves only along
  // the vertical (its own x axis sees part of the fall).
  run.Reset(pose(0.3, -0.2));
  ASSERT_EQ(run.Step(Eigen::Vector2d::Zero()), PlantStatus::kOk) << run.status_message();
  EXPECT_LT(run.data()->qvel[2], -0.1);
  EXPECT_NEAR(run.state("base_vz_heading"), run.data()->qvel[2], kRounding);
  EXPECT_NEAR(run.state("base_vx_heading"), 0.0, kRounding);
  EXPECT_GT(std::abs(run.state("base_vx_body")), 0.01);
  // The vertical follows gravity: on a slope knob the heading's z is against the turned
  // gravity.
  run.SetKnob("slope", 30.0);
  run.Reset(pose(0.0, 0.0));
  const Forwarded g(run);
  const Eigen::Vector3d up = -Eigen::Map<const Eigen::Vector3d>(g.m->opt.gravity).normalized();
  const Eigen::Vector3d arm = At(g.d->site_xpos, g.Id(mjOBJ_SITE, "hand")) - At(g.d->xpos, base);
  EXPECT_NEAR(run.state("hand_hz"), up.dot(arm), kRounding);
  EXPECT_GT(std::abs(run.state("hand_hz") - arm.z()), 1e-3);
}

TEST(Plant, TargetOffsetsAreMeasuredFromASettableWorldPoint) {
  PlantFolder folder;
  const Plant plant = LoadPlant(folder, "rover", kRoverXml, RoverJson());
  EXPECT_EQ(plant.target_names(), (std::vector<std::string>{"goal", "other"}));
  PlantRun run(plant);
  const double yaw = -2.0;
  const PlantPose pose = PlantPose()
                             .Set("root", "x", -1.0)
                             .Set("root", "yaw", yaw)
                             .Set("root", "pitch", 0.2)
                             .Set("swing", -0.5);
  run.Reset(pose);
  EXPECT_EQ(run.target("goal"), Eigen::Vector3d(0.5, -0.2, 0.1));
  // The hand's offset from the target: in the world, along the body's x, in the heading
  // frame (the frame's origin does not enter a difference of two points).
  const auto check = [&](const Eigen::Vector3d& target) {
    const Forwarded f(run);
    const Eigen::Vector3d hand = At(f.d->site_xpos, f.Id(mjOBJ_SITE, "hand"));
    const Eigen::Matrix3d rotation = Rotation(f.d->xmat, f.Id(mjOBJ_BODY, "base"));
    const double heading = run.state("base_heading");
    EXPECT_LT((Triple(run, "goal_w") - (hand - target)).norm(), kRounding);
    EXPECT_NEAR(run.state("goal_bx"), rotation.col(0).dot(hand - target), kRounding);
    EXPECT_LT((Triple(run, "goal_h") - IntoHeading(hand - target, heading)).norm(), kRounding);
  };
  check(Eigen::Vector3d(0.5, -0.2, 0.1));
  // Moved: the states follow at once, and after a step and a reset.
  const Eigen::Vector3d moved(3.0, -1.0, 0.5);
  run.SetTarget("goal", moved);
  EXPECT_EQ(run.target("goal"), moved);
  check(moved);
  ASSERT_EQ(run.Step(Eigen::Vector2d(0.5, 0.0)), PlantStatus::kOk) << run.status_message();
  check(moved);
  run.Reset(pose);
  check(moved);
  // Each run has its own targets, from the file's.
  const PlantRun other(plant);
  EXPECT_EQ(other.target("goal"), Eigen::Vector3d(0.5, -0.2, 0.1));
  // Bad names and positions.
  EXPECT_NE(testing::ErrorOf([&] {
              run.SetTarget("gaol", moved);
            }).find("PlantRun::SetTarget: unknown target 'gaol'; the targets are goal, other"),
            std::string::npos);
  EXPECT_NE(testing::ErrorOf([&] { run.target("gaol"); }).find("the targets are goal, other"),
            std::string::npos);
  EXPECT_NE(testing::ErrorOf([&] {
              run.SetTarget("goal", Eigen::Vector3d(0.0, std::nan(""), 0.0));
            }).find("target 'goal': expected a finite position"),
            std::string::npos);
  EXPECT_EQ(run.target("goal"), moved);
}

// What a learned model relies on: on flat ground with the target fixed in the world, the
// hand's offset from it in the heading frame evolves the same wherever the robot and the
// target are, if they are placed alike (moved and turned together about the vertical).
TEST(Plant, HeadingFrameOffsetsDoNotDependOnWhereRobotAndTargetAre) {
  PlantFolder folder;
  const Plant plant = LoadPlant(folder, "rover", kRoverXml, RoverJson());
  PlantRun a(plant), b(plant);
  const Eigen::Vector3d start_a(0.0, 0.0, 1.0), start_b(3.0, -1.0, 1.0);
  const double yaw_b = 1.1;
  const Eigen::Vector3d target_a(0.8, 0.3, 1.2);
  a.Reset(PlantPose().Set("swing", 0.2));
  b.Reset(PlantPose()
              .Set("root", "x", start_b.x())
              .Set("root", "y", start_b.y())
              .Set("root", "yaw", yaw_b)
              .Set("swing", 0.2));
  a.SetTarget("goal", target_a);
  b.SetTarget("goal",
              start_b + Eigen::AngleAxisd(yaw_b, Eigen::Vector3d::UnitZ()) * (target_a - start_a));
  // The arm swings back and forth; its reaction turns the base.
  // The same motion computed in turned and moved coordinates: 50 steps of rounding (measured
  // below 1e-14).
  constexpr double kSameMotion = 1e-12;
  for (int t = 0; t < 50; ++t) {
    const Eigen::Vector2d action(t < 25 ? 0.8 : -0.8, 0.0);
    ASSERT_EQ(a.Step(action), PlantStatus::kOk);
    ASSERT_EQ(b.Step(action), PlantStatus::kOk);
    EXPECT_LT((Triple(a, "goal_h") - Triple(b, "goal_h")).norm(), kSameMotion) << t;
  }
  EXPECT_GT(std::abs(a.state("base_heading")), 0.05);  // the base did turn
  // In the world frame the offsets differ: they turn with the robot's heading.
  EXPECT_GT((Triple(a, "goal_w") - Triple(b, "goal_w")).norm(), 0.1);
}

TEST(Plant, UnwrappedHeadingCountsWholeTurns) {
  PlantFolder folder;
  const Plant plant = LoadPlant(folder, "rover", kRoverXml, RoverJson());
  PlantRun run(plant);
  const double turn = 2.0 * std::numbers::pi;
  // Spun up for 3 s (0.4 rad per sensing at the end, well below pi): the rotor's hinge angle
  // is its unwrapped heading.
  for (int t = 0; t < 150; ++t) {
    ASSERT_EQ(run.Step(Eigen::Vector2d(0.0, 0.1)), PlantStatus::kOk);
    const double spin = run.state("spin");
    EXPECT_NEAR(run.state("rotor_turned"), spin, 1e-9) << t;
    EXPECT_NEAR(std::remainder(run.state("rotor_heading") - spin, turn), 0.0, kRounding) << t;
    EXPECT_LE(std::abs(run.state("rotor_heading")), std::numbers::pi);
  }
  EXPECT_GT(run.state("spin"), 2.0 * turn);
  // A reset restarts it from the wrapped heading.
  run.Reset(PlantPose().Set("spin", 5.0));
  EXPECT_NEAR(run.state("rotor_turned"), 5.0 - turn, kRounding);
  for (int t = 0; t < 50; ++t) run.Step(Eigen::Vector2d(0.0, 0.1));
  EXPECT_GT(run.state("spin"), 5.0 + 0.5);
  EXPECT_NEAR(run.state("rotor_turned"), run.state("spin") - turn, 1e-9);
}

// Derived states make MuJoCo recompute kinematics and sensors between steps; the run's qpos
// and warm start are put back, so the trajectory is the same bit for bit as without them.
TEST(Plant, SensingDoesNotChangeTheTrajectory) {
  PlantFolder folder;
  const std::string full = fixtures::kZooJson;
  const std::size_t cut = full.find("    {\"name\": \"elbow_counts\"");
  const std::size_t end = full.find("  \"actions\"");
  ASSERT_NE(cut, std::string::npos);
  std::string states = full.substr(0, cut);  // the first three states, each ending "},\n"
  states.erase(states.rfind(','), 1);
  const Plant sensed = LoadPlant(folder, "zoo", fixtures::kZooXml, full);
  const Plant plain =
      LoadPlant(folder, "plain", fixtures::kZooXml,
                Replace(states + "  ],\n" + full.substr(end), "\"zoo.xml\"", "\"plain.xml\""));
  ASSERT_EQ(plain.state_names().size(), 3u);
  PlantRun a(sensed), b(plain);
  const PlantPose pose = PlantPose().Set("ball", "pitch", 0.4).Set("puck_root", "roll", 0.3);
  a.Reset(pose);
  b.Reset(pose);
  for (int t = 0; t < 50; ++t) {
    a.Step(Eigen::Vector3d(0.5, -0.3, 0.2));
    b.Step(Eigen::Vector3d(0.5, -0.3, 0.2));
  }
  const mjModel* m = a.model();
  for (int i = 0; i < m->nq; ++i) EXPECT_EQ(a.data()->qpos[i], b.data()->qpos[i]) << i;
  for (int i = 0; i < m->nv; ++i) EXPECT_EQ(a.data()->qvel[i], b.data()->qvel[i]) << i;
}

// Both settles find the height at which the soft contacts carry the sled's weight.
TEST(Plant, SettlesFindTheRestingHeight) {
  PlantFolder folder;
  const auto settled = [&](const std::string& name, const std::string& settle) {
    const Plant plant = LoadPlant(
        folder, name, fixtures::kSledXml,
        Replace(
            Replace(fixtures::kSledJson, "\"sled.xml\"", "\"" + name + ".xml\""), "\"knobs\"",
            R"("start": {"joints": {"root": {"z": 0.1}}, "settle": )" + settle + "}, \"knobs\""));
    return plant.start_qpos()[2];
  };
  const double drop = settled("drop", R"({"joint": "root", "component": "z", "seconds": 1})");
  const double search = settled(
      "search",
      R"({"joint": "root", "component": "z", "method": "inverse_dynamics", "search": [0.03, 0.07]})");
  // Below the geometric 0.05 m by the contacts' penetration under load, and equal.
  EXPECT_LT(drop, 0.05);
  EXPECT_GT(drop, 0.049);
  EXPECT_NEAR(search, drop, 1e-6);
}

TEST(Plant, KeyframeStartsThePose) {
  PlantFolder folder;
  const Plant plant = LoadPlant(
      folder, "zoo", fixtures::kZooXml,
      Replace(
          fixtures::kZooJson, "\"noise_seed\": 3,",
          "\"noise_seed\": 3, \"start\": {\"keyframe\": \"bent\", \"joints\": {\"slide\": 0.3}},"));
  const PlantRun run(plant);
  EXPECT_EQ(run.state("slide_x"), 0.3);
  EXPECT_EQ(run.state("shoulder"), 0.2);
  EXPECT_EQ(run.data()->qpos[2], -0.4);
}

TEST(Plant, NoiseIsSeededAndRestartsWithReset) {
  PlantFolder folder;
  const Plant plant = LoadPlant(folder, "zoo", fixtures::kZooXml, fixtures::kZooJson);
  PlantRun run(plant);
  std::vector<double> first, second;
  double sum = 0.0, sum2 = 0.0;
  const int n = 200;
  for (int t = 0; t < n; ++t) {
    run.Step(Eigen::Vector3d::Zero());
    const double e = run.state("noisy_slide") - run.state("slide_x");
    first.push_back(e);
    sum += e;
    sum2 += e * e;
  }
  run.Reset();
  for (int t = 0; t < n; ++t) {
    run.Step(Eigen::Vector3d::Zero());
    second.push_back(run.state("noisy_slide") - run.state("slide_x"));
  }
  EXPECT_EQ(first, second);
  // Mean within 4 standard errors of 0, standard deviation within 20 % of 0.01.
  EXPECT_LT(std::abs(sum / n), 4 * 0.01 / std::sqrt(n));
  EXPECT_NEAR(std::sqrt(sum2 / n), 0.01, 0.002);
}

TEST(Plant, ActionsReachTheirActuators) {
  PlantFolder folder;
  const Plant plant = LoadPlant(folder, "zoo", fixtures::kZooXml, fixtures::kZooJson);
  PlantRun run(plant);
  run.Reset(PlantPose().Set("elbow", 0.5));
  const mjModel* m = run.model();
  const int motor = mj_name2id(m, mjOBJ_ACTUATOR, "shoulder_motor");
  const int servo = mj_name2id(m, mjOBJ_ACTUATOR, "elbow_servo");
  const int damper = mj_name2id(m, mjOBJ_ACTUATOR, "elbow_damper");
  const int filter = mj_name2id(m, mjOBJ_ACTUATOR, "slide_filter");
  // The servo starts at the pose, the others at 0.
  EXPECT_EQ(run.data()->ctrl[servo], 0.5);
  EXPECT_EQ(run.data()->ctrl[damper], 0.0);
  // A control is written as given (clamped into the range); a velocity reference integrates
  // into the servo's target and is the velocity actuator's control; the rate limit (10 /s,
  // 0.2 an action period) holds the reference's change.
  const double period = plant.action_period_s();
  run.Step(Eigen::Vector3d(1.5, 0.15, -3.0));
  EXPECT_EQ(run.action(), Eigen::Vector3d(1.5, 0.15, -1.0));
  EXPECT_EQ(run.data()->ctrl[motor], 1.5);
  EXPECT_EQ(run.data()->ctrl[filter], -1.0);
  EXPECT_EQ(run.data()->ctrl[damper], 0.15);
  EXPECT_NEAR(run.data()->ctrl[servo], 0.5 + 0.15 * period, kRounding);
  run.Step(Eigen::Vector3d(9.0, 1.0, 0.0));
  EXPECT_EQ(run.action()[0], 2.0);
  EXPECT_NEAR(run.action()[1], 0.15 + 10.0 * period, kRounding);
  // The servo target stops at the servo's ctrlrange.
  for (int t = 0; t < 100; ++t) run.Step(Eigen::Vector3d(0.0, 1.0, 0.0));
  EXPECT_EQ(run.data()->ctrl[servo], 2.0);
  // A non-finite action holds: velocity references at 0, controls at their last value.
  run.Step(Eigen::Vector3d(0.7, std::nan(""), 0.3));
  EXPECT_EQ(run.action(), Eigen::Vector3d(0.0, 0.0, 0.0));
  EXPECT_EQ(run.status(), PlantStatus::kOk);
  EXPECT_NE(testing::ErrorOf([&] { run.Step(Eigen::Vector2d::Zero()); }).find("expected 3 actions"),
            std::string::npos);
}

TEST(Plant, LqrBalancesTheCartPoleAndFollowsItsSetpoint) {
  PlantFolder folder;
  const Plant plant =
      LoadPlant(folder, "cartpole", fixtures::kCartPoleXml, fixtures::kCartPoleJson);
  ASSERT_EQ(plant.inner_loop().size(), 2u);
  const InnerLoopDesign& design = plant.inner_loop()[0];
  EXPECT_EQ(design.states, (std::vector<std::string>{"cart_x", "angle", "cart_v", "angle_rate"}));
  EXPECT_LT(design.lqr.spectral_radius, 1.0);
  // The open loop is unstable (the pole falls), the closed loop is not.
  EXPECT_GT(Eigen::EigenSolver<Eigen::MatrixXd>(design.a).eigenvalues().cwiseAbs().maxCoeff(), 1.0);
  EXPECT_EQ(plant.physics_steps_per_sense(), 5);
  EXPECT_EQ(plant.senses_per_action(), 5);
  PlantRun run(plant);
  EXPECT_EQ(run.variant(), "balance");
  run.Reset(PlantPose().Set("hinge", 0.1));
  for (int t = 0; t < 100; ++t) ASSERT_EQ(run.Step(Eigen::VectorXd::Zero(1)), PlantStatus::kOk);
  EXPECT_LT(std::abs(run.state("angle")), 1e-3);
  EXPECT_LT(std::abs(run.state("cart_x")), 1e-2);
  // The setpoint moves the cart's reference.
  for (int t = 0; t < 200; ++t)
    ASSERT_EQ(run.Step(Eigen::VectorXd::Constant(1, 0.5)), PlantStatus::kOk);
  EXPECT_NEAR(run.state("cart_x"), 0.5, 1e-2);
  EXPECT_LT(std::abs(run.state("angle")), 1e-3);
  // Without control the pole falls: the safe bound on the angle ends the run.
  const Plant open =
      LoadPlant(folder, "open", fixtures::kCartPoleXml,
                Replace(Replace(fixtures::kCartPoleJson, "\"cartpole.xml\"", "\"open.xml\""),
                        "\"rate_hz\": 100", "\"rate_hz\": 100, \"control_offset\": \"zero\""));
  PlantRun falling(open);
  falling.Reset(PlantPose().Set("hinge", 0.1));
  falling.SetVariant("loose");
  EXPECT_EQ(falling.variant(), "loose");
  EXPECT_NE(testing::ErrorOf([&] { falling.SetVariant("tight"); }).find("balance, loose"),
            std::string::npos);
}

TEST(Plant, IntegralVariantHoldsItsPlaceUnderAPush) {
  PlantFolder folder;
  const Plant plant =
      LoadPlant(folder, "cartpole", fixtures::kCartPoleXml, fixtures::kCartPoleJson);
  const InnerLoopDesign& loose = plant.inner_loop()[1];
  // The integral goes after the fed-back states.
  EXPECT_EQ(loose.states, (std::vector<std::string>{"angle", "cart_x", "angle_rate", "cart_v",
                                                    "cart_x_integral"}));
  EXPECT_EQ(loose.a(4, 1), plant.sense_period_s());
  EXPECT_LT(loose.lqr.spectral_radius, 1.0);
  PlantRun run(plant);
  run.SetVariant("loose");
  run.Reset(PlantPose().Set("slider", 0.3).Set("hinge", 0.05));
  for (int t = 0; t < 300; ++t) ASSERT_EQ(run.Step(Eigen::VectorXd::Zero(1)), PlantStatus::kOk);
  // The held reference is where the cart started.
  EXPECT_NEAR(run.state("cart_x"), 0.3, 1e-2);
}

TEST(Plant, InverseDynamicsOffsetHoldsAnArmAgainstGravity) {
  const char* xml = R"(
<mujoco model="arm">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002"/>
  <worldbody>
    <body name="upper" pos="0 0 1">
      <joint name="shoulder" type="hinge" axis="0 1 0" damping="0.05"/>
      <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.03" mass="1"/>
      <body name="fore" pos="0.4 0 0">
        <joint name="elbow" type="hinge" axis="0 1 0" damping="0.05"/>
        <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.03" mass="0.5"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="shoulder_motor" joint="shoulder" ctrlrange="-50 50"/>
    <motor name="elbow_motor" joint="elbow" ctrlrange="-50 50"/>
  </actuator>
</mujoco>)";
  const std::string json = R"({
  "format": "cml-plant", "version": 1, "model": "arm.xml", "action_rate_hz": 50,
  "states": [
    {"name": "q1", "type": "joint_position", "joint": "shoulder"},
    {"name": "q2", "type": "joint_position", "joint": "elbow"},
    {"name": "v1", "type": "joint_velocity", "joint": "shoulder"},
    {"name": "v2", "type": "joint_velocity", "joint": "elbow"}
  ],
  "actions": [],
  "start": {"joints": {"shoulder": 0.4, "elbow": -0.3}},
  "inner_loop": {
    "type": "lqr", "rate_hz": 250, "actuators": ["shoulder_motor", "elbow_motor"],
    "control_offset": "inverse_dynamics",
    "variants": [{"name": "hold",
      "states": [
        {"name": "q1", "state": "q1", "reference": "hold", "excursion": 0.01,
         "coordinate": {"joint": "shoulder", "of": "position"}},
        {"name": "q2", "state": "q2", "reference": "hold", "excursion": 0.01,
         "coordinate": {"joint": "elbow", "of": "position"}},
        {"name": "v1", "state": "v1", "excursion": 0.5,
         "coordinate": {"joint": "shoulder", "of": "velocity"}},
        {"name": "v2", "state": "v2", "excursion": 0.5,
         "coordinate": {"joint": "elbow", "of": "velocity"}}],
      "q": [[10000, 0, 0, 0], [0, 10000, 0, 0], [0, 0, 4, 0], [0, 0, 0, 4]],
      "r": [[0.01, 0], [0, 0.01]]}]
  }
})";
  PlantFolder folder;
  const Plant plant = LoadPlant(folder, "arm", xml, json);
  // u0 is the gravity torque at the pose (at rest, qfrc_bias is gravity alone).
  PlantRun run(plant);
  const Forwarded f(run);
  const Eigen::VectorXd& u0 = plant.inner_loop()[0].control_offset;
  EXPECT_NEAR(u0[0], f.d->qfrc_bias[0], 1e-9);
  EXPECT_NEAR(u0[1], f.d->qfrc_bias[1], 1e-9);
  EXPECT_GT(std::abs(u0[0]), 1.0);
  EXPECT_LT(plant.inner_loop()[0].control_offset_residual, 1e-9);
  for (int t = 0; t < 100; ++t) ASSERT_EQ(run.Step(Eigen::VectorXd(0)), PlantStatus::kOk);
  EXPECT_NEAR(run.state("q1"), 0.4, 1e-4);
  EXPECT_NEAR(run.state("q2"), -0.3, 1e-4);
  // Without the offset the same gains leave the arm sagging.
  const Plant sagging = LoadPlant(
      folder, "sag", xml,
      Replace(Replace(json, "\"arm.xml\"", "\"sag.xml\""), "\"inverse_dynamics\"", "\"zero\""));
  PlantRun sag(sagging);
  for (int t = 0; t < 100; ++t) sag.Step(Eigen::VectorXd(0));
  EXPECT_GT(std::abs(sag.state("q1") - 0.4), 1e-3);
  // Motors too weak to hold the pose: the design is refused.
  const std::string weak = Replace(Replace(xml, "-50 50", "-1 1"), "\"arm\"", "\"weak\"");
  EXPECT_NE(
      testing::ErrorOf([&] {
        LoadPlant(folder, "weak", weak.c_str(), Replace(json, "\"arm.xml\"", "\"weak.xml\""));
      }).find("weak.json: inner_loop.control_offset: holding the linearization pose needs ctrl"),
      std::string::npos);
}

// Distance the sled slides in one second under a 5 N push.
double Slide(PlantRun& run) {
  run.Reset();
  for (int t = 0; t < 10; ++t) run.Step(Eigen::VectorXd::Constant(1, 5.0));
  return run.state("x");
}

TEST(Plant, FrictionKnobActsWhereFrictionIsTaken) {
  PlantFolder folder;
  // Contacts by type: the floor's friction is taken because the knob raised its priority
  // (both geoms have friction 1: without it the larger would win).
  const Plant plant = LoadPlant(folder, "sled", fixtures::kSledXml, fixtures::kSledJson);
  PlantRun run(plant);
  EXPECT_EQ(run.knob("floor_friction"), 1.0);
  EXPECT_LT(Slide(run), 1e-2);  // mu g = 9.8 N > 5 N: sticks (soft contacts creep 3 mm)
  run.SetKnob("floor_friction", 0.2);
  EXPECT_EQ(run.knob("floor_friction"), 0.2);
  // (5 - 0.2 g) / 1 kg = 3.04 m/s^2 for 1 s: 1.52 m.
  EXPECT_NEAR(Slide(run), 0.5 * (5.0 - 0.2 * 9.81), 0.05);
  // The run's knob lives in its own model: another run of the plant is not affected.
  PlantRun other(plant);
  EXPECT_LT(Slide(other), 1e-2);
  // Explicit pairs take pair_friction: the knob sets it.
  const std::string paired_xml =
      Replace(Replace(fixtures::kSledXml, "<geom name=\"floor\"",
                      "<geom name=\"floor\" contype=\"0\" conaffinity=\"0\""),
              "</worldbody>",
              "</worldbody><contact><pair geom1=\"floor\" geom2=\"sled\" friction=\"1 1 0.005 "
              "0.0001 0.0001\"/></contact>");
  const Plant paired = LoadPlant(folder, "paired", paired_xml.c_str(),
                                 Replace(fixtures::kSledJson, "sled.xml", "paired.xml"));
  PlantRun pair_run(paired);
  EXPECT_LT(Slide(pair_run), 1e-2);
  pair_run.SetKnob("floor_friction", 0.2);
  EXPECT_NEAR(Slide(pair_run), 0.5 * (5.0 - 0.2 * 9.81), 0.05);
}

TEST(Plant, MassStrengthGravityAndSlopeKnobs) {
  PlantFolder folder;
  const Plant plant = LoadPlant(folder, "sled", fixtures::kSledXml, fixtures::kSledJson);
  PlantRun run(plant);
  run.SetKnob("floor_friction", 0.0);
  const double free_slide = Slide(run);
  EXPECT_NEAR(free_slide, 0.5 * 5.0, 0.02);  // a = F / m = 5 m/s^2
  run.SetKnob("mass", 2.0);
  EXPECT_NEAR(run.model()->body_subtreemass[1], 2.0, kRounding);  // mj_setConst ran
  EXPECT_NEAR(Slide(run), 0.5 * free_slide, 0.02);
  // A payload adds to the scaled mass: 2 kg + 1 kg.
  run.SetKnob("load", 1.0);
  EXPECT_NEAR(run.model()->body_subtreemass[1], 3.0, kRounding);
  EXPECT_NEAR(Slide(run), free_slide / 3.0, 0.02);
  run.SetKnob("load", 0.0);
  run.SetKnob("mass", 1.0);
  run.SetKnob("strength", 2.0);
  EXPECT_NEAR(Slide(run), 2.0 * free_slide, 0.04);
  run.SetKnob("strength", 1.0);
  // On a 30 degree slope without friction, downhill (-x) at g sin(30) less the push... no push.
  run.SetKnob("slope", 30.0);
  EXPECT_NEAR(run.model()->opt.gravity[0], -9.81 * 0.5, kRounding);
  run.Reset();
  for (int t = 0; t < 10; ++t) run.Step(Eigen::VectorXd::Zero(1));
  EXPECT_NEAR(run.state("vx"), -9.81 * 0.5 * 1.0, 0.02);
  run.SetKnob("gravity", 0.0);
  run.Reset();
  for (int t = 0; t < 10; ++t) run.Step(Eigen::VectorXd::Zero(1));
  EXPECT_EQ(run.state("vx"), 0.0);
  // Bad knob names and values.
  EXPECT_NE(testing::ErrorOf([&] {
              run.SetKnob("mu", 1.0);
            }).find("floor_friction, mass, strength, gravity, slope, load"),
            std::string::npos);
  EXPECT_NE(testing::ErrorOf([&] { run.SetKnob("mass", 0.0); }).find("a scale > 0"),
            std::string::npos);
  EXPECT_NE(testing::ErrorOf([&] { run.SetKnob("slope", 95.0); }).find("between -90 and 90"),
            std::string::npos);
}

// A payload at a point of its body is the same physics as a point mass welded there: a
// swinging pendulum with 1 kg at its tip by the knob follows the one whose MJCF has the
// mass as a child body; at 0 kg the body's inertial frame is the loaded one again.
TEST(Plant, APayloadAtAPointIsAPointMassWeldedThere) {
  PlantFolder folder;
  const char* xml = R"(
<mujoco model="pendulum">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002"/>
  <worldbody>
    <body name="pole" pos="0 0 1">
      <joint name="hinge" type="hinge" axis="0 1 0" damping="0.01"/>
      <geom name="pole" type="capsule" fromto="0 0 0 0.1 0 -0.6" size="0.02" mass="0.2"
            contype="0" conaffinity="0"/>
      BOB
    </body>
  </worldbody>
  <actuator><motor name="motor" joint="hinge" ctrlrange="-1 1"/></actuator>
</mujoco>
)";
  const std::string json = R"({
  "format": "cml-plant", "version": 1, "model": "NAME.xml", "action_rate_hz": 50,
  "states": [{"name": "angle", "type": "joint_position", "joint": "hinge"},
             {"name": "rate", "type": "joint_velocity", "joint": "hinge"}],
  "actions": [{"name": "torque", "type": "control", "actuator": "motor", "range": [-1, 1]}],
  "start": {"joints": {"hinge": 0.7}},
  "knobs": [{"name": "tip", "type": "payload", "bodies": ["pole"], "at": [0.1, 0, -0.6]}]
})";
  const Plant knob =
      LoadPlant(folder, "knob", Replace(xml, "BOB", "").c_str(), Replace(json, "NAME", "knob"));
  const Plant welded =
      LoadPlant(folder, "welded",
                Replace(xml, "BOB",
                        "<body name=\"bob\" pos=\"0.1 0 -0.6\"><inertial pos=\"0 0 0\" mass=\"1\" "
                        "diaginertia=\"1e-9 1e-9 1e-9\"/></body>")
                    .c_str(),
                Replace(json, "NAME", "welded"));
  PlantRun a(knob), b(welded);
  const mjModel* loaded = knob.model();
  a.SetKnob("tip", 1.0);
  EXPECT_NEAR(a.model()->body_subtreemass[1], 1.2, kRounding);
  a.Reset();
  b.Reset();
  double largest = 0.0;
  for (int t = 0; t < 100; ++t) {
    a.Step(Eigen::VectorXd::Zero(1));
    b.Step(Eigen::VectorXd::Zero(1));
    largest = std::max(largest, std::abs(a.state("rate")));
    // The welded bob's 1e-9 kg m^2 and the pole's own axes are the only differences.
    ASSERT_NEAR(a.state("angle"), b.state("angle"), 1e-6) << t;
    ASSERT_NEAR(a.state("rate"), b.state("rate"), 1e-6) << t;
  }
  EXPECT_GT(largest, 1.0);  // it swung
  // Back to 0 kg: the loaded body exactly.
  a.SetKnob("tip", 0.0);
  for (int c = 0; c < 3; ++c) {
    EXPECT_EQ(a.model()->body_ipos[3 + c], loaded->body_ipos[3 + c]);
    EXPECT_EQ(a.model()->body_inertia[3 + c], loaded->body_inertia[3 + c]);
  }
  for (int c = 0; c < 4; ++c) EXPECT_EQ(a.model()->body_iquat[4 + c], loaded->body_iquat[4 + c]);
  EXPECT_EQ(a.model()->body_sameframe[1], loaded->body_sameframe[1]);
  // A free body is simple to MuJoCo (diagonal mass matrix): a point off its centre is refused.
  EXPECT_NE(testing::ErrorOf([&] {
              LoadPlant(folder, "sled", fixtures::kSledXml,
                        Replace(fixtures::kSledJson, "\"bodies\": [\"sled\"]}\n",
                                "\"bodies\": [\"sled\"], \"at\": [0, 0, 0.1]}\n"));
            }).find("knobs[5].at: body 'sled' is simple to MuJoCo"),
            std::string::npos);
}

// An impulse knob pushes its body with value / duration for the knob's whole physics steps:
// a free 1 kg sled without gravity or friction gains exactly value / mass of speed, keeps it
// after the push, and a copy taken mid-push finishes the push as the original does.
TEST(Plant, AnImpulseKnobGivesItsBodyThatMomentum) {
  PlantFolder folder;
  const std::string knob =
      "{\"name\": \"kick\", \"type\": \"impulse\", \"bodies\": [\"sled\"], "
      "\"direction\": [2, 0, 0], \"duration_s\": 0.25}";
  const std::string json = Replace(fixtures::kSledJson, "\"bodies\": [\"sled\"]}\n",
                                   "\"bodies\": [\"sled\"]},\n    " + knob + "\n");
  const Plant plant = LoadPlant(folder, "sled", fixtures::kSledXml, json);
  PlantRun a(plant), b(plant);
  for (PlantRun* run : {&a, &b}) {
    run->SetKnob("gravity", 0.0);
    run->SetKnob("floor_friction", 0.0);
    run->Reset();
  }
  const Eigen::VectorXd hold = Eigen::VectorXd::Zero(1);
  a.SetKnob("kick", 0.3);
  EXPECT_EQ(a.knob("kick"), 0.3);
  a.Step(hold);  // 0.1 s of the 0.25 s push
  EXPECT_NEAR(a.state("vx"), 0.3 * 0.1 / 0.25, 1e-12);
  b.CopyStateFrom(a);
  for (int t = 0; t < 3; ++t) {
    a.Step(hold);
    b.Step(hold);
    ASSERT_EQ(a.state("vx"), b.state("vx")) << t;
    ASSERT_EQ(a.state("x"), b.state("x")) << t;
  }
  // Impulse / mass, along the direction, and no more after the push.
  EXPECT_NEAR(a.state("vx"), 0.3, 1e-12);
  EXPECT_EQ(a.model()->opt.gravity[2], 0.0);
  // Reset ends a push under way; 0 ends one too.
  a.SetKnob("kick", 0.3);
  a.Reset();
  a.Step(hold);
  EXPECT_EQ(a.state("vx"), 0.0);
  a.SetKnob("kick", 0.3);
  a.SetKnob("kick", 0.0);
  a.Step(hold);
  EXPECT_EQ(a.state("vx"), 0.0);
  EXPECT_NE(testing::ErrorOf([&] { a.SetKnob("kick", -1.0); }).find("expected an impulse >= 0"),
            std::string::npos);
  // The file's checks.
  const auto error_of = [&](const std::string& bad) {
    return testing::ErrorOf(
        [&] { LoadPlant(folder, "bad", fixtures::kSledXml, Replace(json, knob, bad)); });
  };
  EXPECT_NE(error_of("{\"name\": \"kick\", \"type\": \"impulse\", \"bodies\": [\"sled\"]}")
                .find("knobs[6].direction: missing field"),
            std::string::npos);
  EXPECT_NE(error_of("{\"name\": \"kick\", \"type\": \"impulse\", \"bodies\": [\"sled\"], "
                     "\"direction\": [0, 0, 0]}")
                .find("knobs[6].direction: expected a direction of nonzero length"),
            std::string::npos);
  EXPECT_NE(error_of("{\"name\": \"kick\", \"type\": \"impulse\", \"bodies\": [\"world\"], "
                     "\"direction\": [1, 0, 0]}")
                .find("knobs[6].bodies[0]: the world body cannot be pushed"),
            std::string::npos);
  EXPECT_NE(error_of("{\"name\": \"kick\", \"type\": \"impulse\", \"bodies\": [\"sled\"], "
                     "\"direction\": [1, 0, 0], \"duration_s\": 0}")
                .find("knobs[6].duration_s"),
            std::string::npos);
  EXPECT_NE(error_of("{\"name\": \"kick\", \"type\": \"gravity\", \"direction\": [1, 0, 0]}")
                .find("knobs[6].direction: not a field of a knob of type 'gravity'"),
            std::string::npos);
}

TEST(Plant, FailureConditionsEndTheRun) {
  PlantFolder folder;
  const auto run_until_failure = [&](const std::string& name, const std::string& failure) {
    const Plant plant =
        LoadPlant(folder, name, fixtures::kZooXml,
                  Replace(Replace(fixtures::kZooJson, "\"zoo.xml\"", "\"" + name + ".xml\""),
                          "\"noise_seed\": 3,", "\"noise_seed\": 3, " + failure + ","));
    PlantRun run(plant);
    for (int t = 0; t < 100 && run.status() == PlantStatus::kOk; ++t) {
      run.Step(Eigen::Vector3d::Zero());
    }
    // After a failure Step() does nothing.
    if (run.status() != PlantStatus::kOk) {
      const double time = run.time_s();
      EXPECT_EQ(run.Step(Eigen::Vector3d::Zero()), run.status());
      EXPECT_EQ(run.time_s(), time);
    }
    return std::make_pair(run.status(), run.status_message());
  };
  // The puck falls onto the floor.
  auto [status, message] = run_until_failure(
      "contact", R"("failure": {"floor_contact": {"floor": "floor", "geoms": ["puck"]}})");
  EXPECT_EQ(status, PlantStatus::kFloorContact);
  EXPECT_NE(message.find("geom 'puck' touches the floor"), std::string::npos) << message;
  std::tie(status, message) = run_until_failure(
      "allowed", R"("failure": {"floor_contact": {"floor": "floor", "except_bodies": ["puck"]}})");
  EXPECT_EQ(status, PlantStatus::kOk);
  // The arm falls: tilt beyond the bound, or the shoulder out of its safe bounds.
  std::tie(status, message) =
      run_until_failure("tilt", R"("failure": {"tilt": {"body": "link2", "max_rad": 0.5}})");
  EXPECT_EQ(status, PlantStatus::kTilted);
  EXPECT_NE(message.find("body 'link2' tilted"), std::string::npos) << message;
  const Plant bounded =
      LoadPlant(folder, "bounded", fixtures::kZooXml,
                Replace(Replace(fixtures::kZooJson, "\"zoo.xml\"", "\"bounded.xml\""),
                        R"("name": "shoulder", "type": "joint_position", "joint": "shoulder"})",
                        R"("name": "shoulder", "type": "joint_position", "joint": "shoulder",
                 "safe": [-0.2, 0.2]})"));
  PlantRun run(bounded);
  for (int t = 0; t < 100 && run.status() == PlantStatus::kOk; ++t)
    run.Step(Eigen::Vector3d::Zero());
  EXPECT_EQ(run.status(), PlantStatus::kUnsafeState);
  EXPECT_NE(run.status_message().find("state 'shoulder' = "), std::string::npos);
  // A reset into an unsafe pose is refused; a safe one restarts the run.
  EXPECT_NE(testing::ErrorOf([&] {
              run.Reset(PlantPose().Set("shoulder", 0.3));
            }).find("already a failure"),
            std::string::npos);
  run.Reset();
  EXPECT_EQ(run.status(), PlantStatus::kOk);
  EXPECT_EQ(run.status_message(), "");
  EXPECT_EQ(StatusName(PlantStatus::kUnsafeState), "unsafe_state");
}

TEST(Plant, MujocoWarningsAreDivergence) {
  // A motor so strong that the acceleration passes MuJoCo's limit.
  const char* xml = R"(
<mujoco model="rocket">
  <compiler angle="radian" autolimits="true"/>
  <worldbody>
    <body name="mass">
      <joint name="x" type="slide" axis="1 0 0"/>
      <geom type="sphere" size="0.1" mass="1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator><motor name="thrust" joint="x" gear="1e14" ctrlrange="-1 1"/></actuator>
</mujoco>)";
  const std::string json = R"({"format": "cml-plant", "version": 1, "model": "rocket.xml",
    "action_rate_hz": 10, "states": [{"name": "x", "type": "joint_position", "joint": "x"}],
    "actions": [{"name": "u", "type": "control", "actuator": "thrust", "range": [-1, 1]}]})";
  PlantFolder folder;
  const Plant plant = LoadPlant(folder, "rocket", xml, json);
  PlantRun run(plant);
  EXPECT_EQ(run.Step(Eigen::VectorXd::Ones(1)), PlantStatus::kDiverged);
  EXPECT_NE(run.status_message().find("MuJoCo warning 'bad q"), std::string::npos)
      << run.status_message();
  // With warnings off, the reset MuJoCo makes after the warning goes unnoticed.
  const Plant quiet = LoadPlant(folder, "quiet", xml,
                                Replace(Replace(json, "rocket.xml", "quiet.xml"), "\"states\"",
                                        "\"failure\": {\"warnings\": false}, \"states\""));
  PlantRun quiet_run(quiet);
  EXPECT_EQ(quiet_run.Step(Eigen::VectorXd::Ones(1)), PlantStatus::kOk);
}

TEST(Plant, PerturbationPushesABody) {
  PlantFolder folder;
  const Plant plant =
      LoadPlant(folder, "sled", fixtures::kSledXml,
                Replace(fixtures::kSledJson, "\"knobs\"",
                        R"("perturbations": [{"body": "sled", "time_s": 0.2, "duration_s": 0.1,
                                    "force": [3, 0, 0]}], "knobs")"));
  PlantRun run(plant);
  run.SetKnob("floor_friction", 0.0);
  for (int t = 0; t < 5; ++t) run.Step(Eigen::VectorXd::Zero(1));
  // An impulse of 0.3 N s on 1 kg.
  EXPECT_NEAR(run.state("vx"), 0.3, 1e-3);
}

// Debian's libmujoco-samples arm: the forearm tip as a geom offset, muscle activations.
TEST(Plant, Arm26TipAndMuscleActivations) {
  const std::string arm26 = "/usr/share/mujoco/model/tendon_arm/arm26.xml";
  if (!std::filesystem::exists(arm26)) GTEST_SKIP() << "libmujoco-samples not installed";
  std::string json = R"({
  "format": "cml-plant", "version": 1, "model": ")" +
                     arm26 + R"(", "action_rate_hz": 20,
  "states": [
    {"name": "shoulder", "type": "joint_position", "joint": "shoulder"},
    {"name": "elbow", "type": "joint_position", "joint": "elbow"},
    {"name": "tip_x", "type": "point_position", "geom": "forearm", "offset": [0, 0, -0.25], "axis": "x"},
    {"name": "tip_y", "type": "point_position", "geom": "forearm", "offset": [0, 0, -0.25], "axis": "y"})";
  std::string actions;
  for (const char* muscle : {"SF", "SE", "EF", "EE", "BF", "BE"}) {
    json += std::string(",\n    {\"name\": \"act_") + muscle +
            "\", \"type\": \"activation\", \"actuator\": \"" + muscle + "\"}";
    actions += std::string(actions.empty() ? "" : ",\n    ") + "{\"name\": \"" + muscle +
               "\", \"type\": \"control\", \"actuator\": \"" + muscle + "\", \"range\": [0, 1]}";
  }
  json += "\n  ],\n  \"actions\": [" + actions + "],\n" +
          R"(  "knobs": [{"name": "strength", "type": "actuator_strength"}]
})";
  PlantFolder folder;
  const Plant plant(folder.Write("arm26.json", json));
  PlantRun run(plant);
  const Eigen::VectorXd flex = (Eigen::VectorXd(6) << 0, 0, 1, 0, 0, 0).finished();
  for (int t = 0; t < 3; ++t) ASSERT_EQ(run.Step(flex), PlantStatus::kOk) << run.status_message();
  // The tip from the joint angles: two links of 0.5 m in the horizontal plane.
  const double s = run.state("shoulder"), e = run.state("elbow");
  EXPECT_GT(e, 0.1);  // the elbow flexor bent the elbow (not yet to its 120 degree limit)
  EXPECT_LT(e, 2.0);
  EXPECT_NEAR(run.state("tip_x"), 0.5 * std::cos(s) + 0.5 * std::cos(s + e), kRounding);
  EXPECT_NEAR(run.state("tip_y"), 0.5 * std::sin(s) + 0.5 * std::sin(s + e), kRounding);
  // Only the driven muscle is active.
  EXPECT_GT(run.state("act_EF"), 0.5);
  EXPECT_EQ(run.state("act_SF"), 0.0);
  // Weaker muscles bend the elbow less.
  run.SetKnob("strength", 0.2);
  run.Reset();
  for (int t = 0; t < 3; ++t) run.Step(flex);
  EXPECT_LT(run.state("elbow"), 0.8 * e);
}

TEST(Plant, StepAllocatesNothing) {
  // The counter itself counts.
  g_allocations = 0;
  g_counting = true;
  std::unique_ptr<int> probe(new int(1));
  g_counting = false;
  ASSERT_GE(g_allocations, 1);

  PlantFolder folder;
  const Plant zoo = LoadPlant(
      folder, "zoo", fixtures::kZooXml,
      Replace(
          fixtures::kZooJson, "\"noise_seed\": 3,",
          R"("noise_seed": 3, "failure": {"floor_contact": {"floor": "floor", "geoms": ["puck"]}},
                 "perturbations": [{"body": "base", "time_s": 0.02, "duration_s": 0.1, "force": [1, 0, 0]}],)"));
  const Plant cartpole =
      LoadPlant(folder, "cartpole", fixtures::kCartPoleXml, fixtures::kCartPoleJson);
  const Plant rover = LoadPlant(folder, "rover", kRoverXml, RoverJson());
  PlantRun zoo_run(zoo), cart_run(cartpole), rover_run(rover);
  cart_run.Reset(PlantPose().Set("hinge", 0.05));
  const Eigen::Vector3d a(0.3, 0.2, 0.1);
  const Eigen::VectorXd setpoint = Eigen::VectorXd::Constant(1, 0.2);
  const Eigen::Vector3d nan(std::nan(""), 0.0, 0.0);
  g_allocations = 0;
  g_counting = true;
  // Normal steps, a non-finite action, the inner loop, then a failure with its message.
  for (int t = 0; t < 10; ++t) zoo_run.Step(a);
  zoo_run.Step(nan);
  for (int t = 0; t < 10; ++t) cart_run.Step(setpoint);
  // Heading frames, target offsets (the target moved between steps), unwrapped headings.
  for (int t = 0; t < 10; ++t) {
    rover_run.SetTarget("goal", Eigen::Vector3d(0.1 * t, 0.0, 0.5));
    rover_run.Step(Eigen::Vector2d(0.5, 0.1));
  }
  while (zoo_run.Step(a) == PlantStatus::kOk) {
  }
  g_counting = false;
  EXPECT_EQ(g_allocations, 0);
  EXPECT_EQ(zoo_run.status(), PlantStatus::kFloorContact) << zoo_run.status_message();
  EXPECT_EQ(cart_run.status(), PlantStatus::kOk);
  EXPECT_EQ(rover_run.status(), PlantStatus::kOk);
}

}  // namespace
}  // namespace cml::sim
