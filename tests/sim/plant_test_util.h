// Tiny MJCF models and plant files for the plant tests, written to a temporary folder.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

namespace cml::sim::fixtures {

// A folder of its own for one test's files, removed afterwards.
class PlantFolder {
 public:
  PlantFolder() {
    const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = std::filesystem::temp_directory_path() /
           ("cml_plant_" + std::string(info->test_suite_name()) + "_" + info->name() + "_" +
            std::to_string(::getpid()));
    std::filesystem::create_directories(dir_);
  }
  ~PlantFolder() {
    std::error_code ignored;
    std::filesystem::remove_all(dir_, ignored);
  }
  PlantFolder(const PlantFolder&) = delete;
  PlantFolder& operator=(const PlantFolder&) = delete;

  // Writes a file into the folder; returns its path.
  std::string Write(const std::string& name, const std::string& text) const {
    std::string path = (dir_ / name).string();
    std::ofstream(path) << text;
    return path;
  }

 private:
  std::filesystem::path dir_;
};

// text with every `from` replaced by `to` (which must occur).
inline std::string Replace(std::string text, const std::string& from, const std::string& to) {
  EXPECT_NE(text.find(from), std::string::npos) << from;
  for (std::size_t at = text.find(from); at != std::string::npos;
       at = text.find(from, at + to.size())) {
    text.replace(at, from.size(), to);
  }
  return text;
}

// A cart on a rail with an upright pole on a hinge, pushed by a motor on the cart.
inline const char* kCartPoleXml = R"(
<mujoco model="cartpole">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002"/>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1"/>
    <body name="cart" pos="0 0 0.5">
      <joint name="slider" type="slide" axis="1 0 0" damping="0.1"/>
      <geom name="cart" type="box" size="0.1 0.1 0.05" mass="1" contype="0" conaffinity="0"/>
      <body name="pole">
        <joint name="hinge" type="hinge" axis="0 1 0" damping="0.01"/>
        <geom name="pole" type="capsule" fromto="0 0 0 0 0 0.6" size="0.02" mass="0.2"
              contype="0" conaffinity="0"/>
        <site name="tip" pos="0 0 0.6"/>
      </body>
    </body>
    <body name="wheel" pos="2 0 0.5">
      <joint name="spin" type="hinge" axis="0 1 0"/>
      <geom type="cylinder" size="0.1 0.02" mass="0.5" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="push" joint="slider" ctrlrange="-20 20"/>
    <motor name="spinner" joint="spin" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
)";

// The cart-pole balanced by an LQR at 100 Hz; the action shifts the cart's reference.
inline const char* kCartPoleJson = R"({
  "format": "cml-plant",
  "version": 1,
  "model": "cartpole.xml",
  "action_rate_hz": 20,
  "states": [
    {"name": "cart_x", "type": "joint_position", "joint": "slider"},
    {"name": "angle", "type": "joint_position", "joint": "hinge", "safe": [-0.5, 0.5]},
    {"name": "cart_v", "type": "joint_velocity", "joint": "slider"},
    {"name": "angle_rate", "type": "joint_velocity", "joint": "hinge"}
  ],
  "actions": [
    {"name": "cart_target", "type": "setpoint", "kind": "torque", "range": [-1, 1],
     "setpoints": [{"state": "cart_x", "gain": 1}]}
  ],
  "inner_loop": {
    "type": "lqr",
    "rate_hz": 100,
    "actuators": ["push"],
    "variants": [
      {"name": "balance",
       "states": [
         {"name": "cart_x", "state": "cart_x", "excursion": 0.2,
          "coordinate": {"joint": "slider", "of": "position"}},
         {"name": "angle", "state": "angle", "excursion": 0.05,
          "coordinate": {"joint": "hinge", "of": "position"}},
         {"name": "cart_v", "state": "cart_v", "excursion": 1.0,
          "coordinate": {"joint": "slider", "of": "velocity"}},
         {"name": "angle_rate", "state": "angle_rate", "excursion": 1.0,
          "coordinate": {"joint": "hinge", "of": "velocity"}}
       ],
       "input_excursions": [10]},
      {"name": "loose",
       "states": [
         {"name": "angle", "state": "angle", "weight": 100,
          "coordinate": {"joint": "hinge", "of": "position"}},
         {"name": "cart_x", "state": "cart_x", "weight": 1, "reference": "hold",
          "coordinate": {"joint": "slider", "of": "position"}},
         {"name": "cart_x_integral", "integral_of": "cart_x", "weight": 1},
         {"name": "angle_rate", "state": "angle_rate", "weight": 1,
          "coordinate": {"joint": "hinge", "of": "velocity"}},
         {"name": "cart_v", "state": "cart_v", "weight": 1,
          "coordinate": {"joint": "slider", "of": "velocity"}}
       ],
       "input_weights": [0.01]}
    ]
  }
}
)";

// A sliding base with a two-link arm, a hanging ball-joint pendulum, a free puck above the
// floor; a motor, a position servo with a velocity actuator, a filter actuator; sensors.
inline const char* kZooXml = R"(
<mujoco model="zoo">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001"/>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1"/>
    <body name="base" pos="0 0 1">
      <joint name="slide" type="slide" axis="1 0 0" damping="1"/>
      <geom name="base" type="box" size="0.1 0.1 0.1" mass="1" contype="0" conaffinity="0"/>
      <body name="link1">
        <joint name="shoulder" type="hinge" axis="0 1 0" damping="0.1"/>
        <geom name="link1" type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="0.5"
              contype="0" conaffinity="0"/>
        <body name="link2" pos="0.3 0 0">
          <joint name="elbow" type="hinge" axis="0 1 0" range="-2 2" damping="0.1"/>
          <geom name="link2" type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="0.3"
                contype="0" conaffinity="0"/>
          <site name="hand" pos="0.3 0 0"/>
        </body>
      </body>
    </body>
    <body name="ball_body" pos="1 0 1">
      <joint name="ball" type="ball" damping="0.01"/>
      <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.02" mass="0.2" contype="0"
            conaffinity="0"/>
    </body>
    <body name="puck" pos="0 1 0.5">
      <freejoint name="puck_root"/>
      <geom name="puck" type="box" size="0.05 0.05 0.05" mass="0.3"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="shoulder_motor" joint="shoulder" ctrlrange="-5 5"/>
    <position name="elbow_servo" joint="elbow" kp="20" ctrlrange="-2 2"/>
    <velocity name="elbow_damper" joint="elbow" kv="1" ctrlrange="-3 3"/>
    <general name="slide_filter" joint="slide" dyntype="filter" dynprm="0.05" gainprm="10"
             ctrlrange="-1 1"/>
  </actuator>
  <sensor>
    <jointpos name="elbow_angle" joint="elbow"/>
    <framepos name="hand_pos" objtype="site" objname="hand"/>
  </sensor>
  <keyframe>
    <key name="bent" qpos="0.1  0.2 -0.4  1 0 0 0  0 1 0.5 1 0 0 0"/>
  </keyframe>
</mujoco>
)";

// Every kind of state and action on the zoo, no inner loop.
inline const char* kZooJson = R"({
  "format": "cml-plant",
  "version": 1,
  "model": "zoo.xml",
  "action_rate_hz": 50,
  "noise_seed": 3,
  "states": [
    {"name": "slide_x", "type": "joint_position", "joint": "slide"},
    {"name": "shoulder", "type": "joint_position", "joint": "shoulder"},
    {"name": "shoulder_rate", "type": "joint_velocity", "joint": "shoulder"},
    {"name": "elbow_counts", "type": "joint_position", "joint": "elbow",
     "sensor_model": {"encoder_counts_per_rev": 64}},
    {"name": "elbow_count_rate", "type": "joint_velocity", "joint": "elbow",
     "sensor_model": {"encoder_counts_per_rev": 64}},
    {"name": "puck_z", "type": "joint_position", "joint": "puck_root", "component": "z"},
    {"name": "puck_qw", "type": "joint_position", "joint": "puck_root", "component": "qw"},
    {"name": "puck_vz", "type": "joint_velocity", "joint": "puck_root", "component": "z"},
    {"name": "puck_wx", "type": "joint_velocity", "joint": "puck_root", "component": "rx"},
    {"name": "ball_qx", "type": "joint_position", "joint": "ball", "component": "qx"},
    {"name": "ball_ry", "type": "joint_velocity", "joint": "ball", "component": "ry"},
    {"name": "hand_x", "type": "point_position", "site": "hand", "axis": "x"},
    {"name": "hand_z_in_base", "type": "point_position", "site": "hand", "axis": "z",
     "frame": "base"},
    {"name": "tip_x_from_geom", "type": "point_position", "geom": "link2",
     "offset": [0, 0, -0.15], "axis": "x"},
    {"name": "hand_along_link1", "type": "point_position", "body": "link2",
     "offset": [0.3, 0, 0], "axis": "x", "frame": "link1"},
    {"name": "hand_vx", "type": "point_velocity", "site": "hand", "axis": "x"},
    {"name": "tip_vz_from_body", "type": "point_velocity", "body": "link2",
     "offset": [0.3, 0, 0], "axis": [0, 0, 2]},
    {"name": "elbow_sensor", "type": "sensor", "sensor": "elbow_angle"},
    {"name": "hand_z_sensor", "type": "sensor", "sensor": "hand_pos", "component": 2},
    {"name": "link2_pitch", "type": "tilt", "body": "link2", "angle": "pitch"},
    {"name": "ball_roll", "type": "tilt", "body": "ball_body", "angle": "roll"},
    {"name": "ball_heading", "type": "heading", "body": "ball_body"},
    {"name": "filter_act", "type": "activation", "actuator": "slide_filter"},
    {"name": "noisy_slide", "type": "joint_position", "joint": "slide",
     "sensor_model": {"noise_sd": 0.01}}
  ],
  "actions": [
    {"name": "shoulder_torque", "type": "control", "actuator": "shoulder_motor",
     "range": [-2, 2]},
    {"name": "elbow_speed", "type": "velocity_reference", "targets": ["elbow_servo"],
     "velocity_actuators": ["elbow_damper"], "range": [-1, 1], "max_rate": 10},
    {"name": "slide_level", "type": "control", "actuator": "slide_filter", "range": [-1, 1]}
  ]
}
)";

// A box on the floor pushed along x by a motor on its free joint; contacts by type.
inline const char* kSledXml = R"(
<mujoco model="sled">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002"/>
  <worldbody>
    <geom name="floor" type="plane" size="50 50 0.1" friction="1 0.005 0.0001"/>
    <body name="sled" pos="0 0 0.05">
      <freejoint name="root"/>
      <geom name="sled" type="box" size="0.1 0.1 0.05" mass="1" friction="1 0.005 0.0001"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="push" joint="root" gear="1 0 0 0 0 0" ctrlrange="-10 10"/>
  </actuator>
</mujoco>
)";

inline const char* kSledJson = R"({
  "format": "cml-plant",
  "version": 1,
  "model": "sled.xml",
  "action_rate_hz": 10,
  "states": [
    {"name": "x", "type": "joint_position", "joint": "root", "component": "x"},
    {"name": "vx", "type": "joint_velocity", "joint": "root", "component": "x"}
  ],
  "actions": [
    {"name": "force", "type": "control", "actuator": "push", "range": [-10, 10]}
  ],
  "knobs": [
    {"name": "floor_friction", "type": "friction", "geoms": ["floor"]},
    {"name": "mass", "type": "mass_scale", "bodies": ["sled"]},
    {"name": "strength", "type": "actuator_strength"},
    {"name": "gravity", "type": "gravity"},
    {"name": "slope", "type": "slope"},
    {"name": "load", "type": "payload", "bodies": ["sled"]}
  ]
}
)";

}  // namespace cml::sim::fixtures
