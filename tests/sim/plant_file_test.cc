// Bad plant files: every mistake gives a cml::Error that names the plant file, the JSON path
// of the field and, for names, the known ones; nothing crashes.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "cml/error.h"
#include "cml/sim/plant.h"
#include "plant_test_util.h"
#include "test_util.h"

namespace cml::sim {
namespace {

using fixtures::PlantFolder;
using fixtures::Replace;

struct BadCase {
  const char* base;  // "zoo" or "cartpole"
  std::string from, to;
  std::vector<std::string> expected;  // substrings of the message
};

// The message of loading the base plant file with one edit.
std::string LoadError(const PlantFolder& folder, const BadCase& c) {
  folder.Write("zoo.xml", fixtures::kZooXml);
  folder.Write("cartpole.xml", fixtures::kCartPoleXml);
  const std::string base =
      std::string(c.base) == "zoo" ? fixtures::kZooJson : fixtures::kCartPoleJson;
  const std::string path = folder.Write("plant.json", Replace(base, c.from, c.to));
  return cml::testing::ErrorOf([&] { Plant plant(path); });
}

void ExpectAll(const PlantFolder& folder, const std::vector<BadCase>& cases) {
  for (const BadCase& c : cases) {
    const std::string message = LoadError(folder, c);
    EXPECT_NE(message.find("plant.json:"), std::string::npos) << c.to << "\n" << message;
    for (const std::string& part : c.expected) {
      EXPECT_NE(message.find(part), std::string::npos)
          << "edit: " << c.to << "\nexpected: " << part << "\ngot: " << message;
    }
  }
}

TEST(PlantFile, TheFixturesLoad) {
  PlantFolder folder;
  EXPECT_EQ(LoadError(folder, {"zoo", "\"version\"", "\"version\"", {}}), "");
  EXPECT_EQ(LoadError(folder, {"cartpole", "\"version\"", "\"version\"", {}}), "");
}

TEST(PlantFile, ShapeErrorsNameTheField) {
  PlantFolder folder;
  ExpectAll(
      folder,
      {
          {"zoo", "\"version\": 1,", "\"version\": 1,,", {"plant.json:3:", "not valid JSON"}},
          {"zoo", "\"cml-plant\"", "\"cml-forward-model\"", {"format: expected \"cml-plant\""}},
          {"zoo",
           "\"version\": 1",
           "\"version\": 2",
           {"version: plant file version 2 is not supported"}},
          {"zoo", "\"version\": 1,", "", {"version: missing field"}},
          {"zoo",
           "\"action_rate_hz\": 50",
           "\"action_rate_hz\": \"50\"",
           {"action_rate_hz: expected a number, got a string"}},
          {"zoo",
           "\"action_rate_hz\": 50",
           "\"action_rate_hz\": -5",
           {"action_rate_hz: expected a number > 0"}},
          {"zoo",
           "\"noise_seed\": 3",
           "\"noise_sed\": 3",
           {"noise_sed: unknown field; the fields here are format, version, model"}},
          {"zoo",
           "{\"name\": \"slide_x\", \"type\": \"joint_position\",",
           "{\"type\": \"joint_position\",",
           {"states[0].name: missing field"}},
          {"zoo",
           "\"name\": \"shoulder\", \"type\": \"joint_position\", \"joint\"",
           "\"name\": \"shoulder\", \"type\": \"joint_position\", \"jiont\"",
           {"states[1].jiont: unknown field; the fields here are name, type, joint"}},
          {"zoo",
           "\"type\": \"joint_position\", \"joint\": \"slide\"}",
           "\"type\": \"joint_pos\", \"joint\": \"slide\"}",
           {"states[0].type: expected one of joint_position, joint_velocity, point_position"}},
          {"zoo",
           "\"type\": \"joint_position\", \"joint\": \"slide\"}",
           "\"type\": \"joint_position\", \"joint\": \"slide\", \"site\": \"hand\"}",
           {"states[0].site: not a field of a state of type 'joint_position'"}},
          {"zoo",
           "\"name\": \"hand_x\", \"type\": \"point_position\", \"site\": \"hand\"",
           "\"name\": \"hand_x\", \"type\": \"point_position\", \"site\": \"hand\", \"body\": "
           "\"base\"",
           {"states[11]: give one of \"site\", \"body\", \"geom\""}},
          {"zoo",
           "\"axis\": \"x\"}",
           "\"axis\": \"w\"}",
           {"states[11].axis: expected one of x, y, z"}},
          {"zoo",
           "\"axis\": [0, 0, 2]",
           "\"axis\": [0, 0, 0]",
           {"states[16].axis: expected a nonzero axis"}},
          {"zoo",
           "\"axis\": [0, 0, 2]",
           "\"axis\": [0, 2]",
           {"states[16].axis: expected 3 entries, got 2"}},
          {"zoo",
           "\"hand\", \"axis\": \"x\"}",
           "\"hand\", \"axis\": \"x\", \"sensor_model\": {\"encoder_counts_per_rev\": 64}}",
           {"states[11].sensor_model.encoder_counts_per_rev: an encoder reads a joint"}},
          {"zoo",
           "{\"noise_sd\": 0.01}",
           "{\"noise_sd\": -0.01}",
           {"states[23].sensor_model.noise_sd: expected a number >= 0"}},
          {"zoo",
           "\"name\": \"shoulder_rate\"",
           "\"name\": \"shoulder\"",
           {"states[2].name: duplicate name 'shoulder' (also states[1])"}},
          {"zoo",
           "\"range\": [-2, 2]",
           "\"range\": [2, -2]",
           {"actions[0].range: expected [min, max] with min < max, got [2, -2]"}},
          {"zoo",
           "\"range\": [-2, 2]",
           "\"range\": [-2, 2], \"targets\": [\"elbow_servo\"]",
           {"actions[0].targets: not a field of an action of type 'control'"}},
          {"zoo",
           "\"range\": [-1, 1], \"max_rate\": 10",
           "\"range\": [-1, 1], \"max_rate\": 0",
           {"actions[1].max_rate: expected a number > 0"}},
          {"cartpole",
           "\"type\": \"setpoint\", \"kind\": \"torque\",",
           "\"type\": \"setpoint\",",
           {"actions[0].kind: missing field"}},
          {"cartpole",
           "\"type\": \"setpoint\", \"kind\": \"torque\",",
           "\"type\": \"setpoint\", \"kind\": \"force\",",
           {"actions[0].kind: expected one of velocity, torque"}},
          {"cartpole",
           "\"type\": \"lqr\"",
           "\"type\": \"pid\"",
           {"inner_loop.type: expected one of lqr"}},
          {"cartpole",
           "\"input_excursions\": [10]",
           "\"input_excursions\": [10, 1]",
           {"inner_loop.variants[0].input_excursions: expected 1 entries, got 2"}},
          {"cartpole",
           "\"input_excursions\": [10]",
           "\"input_excursions\": [10], \"r\": [[1]]",
           {"inner_loop.variants[0]: give one of \"input_excursions\", \"input_weights\", \"r\""}},
          {"cartpole",
           "\"cart_x\", \"excursion\": 0.2,",
           "\"cart_x\",",
           {"inner_loop.variants[0].states[0]: missing field \"weight\" or \"excursion\""}},
          {"cartpole",
           "\"cart_x\", \"excursion\": 0.2,",
           "\"cart_x\", \"excursion\": 0.2, \"weight\": 1,",
           {"inner_loop.variants[0].states[0]: give \"weight\" or \"excursion\", not both"}},
          {"cartpole",
           "\"cart_x\", \"excursion\": 0.2,",
           "\"cart_x\", \"excursion\": 0,",
           {"inner_loop.variants[0].states[0].excursion: expected a number > 0"}},
          {"cartpole",
           "\"integral_of\": \"cart_x\",",
           "\"integral_of\": \"cart_x\", \"state\": \"cart_x\",",
           {"inner_loop.variants[1].states[2]: give \"state\" (fed back) or \"integral_of\""}},
          {"cartpole",
           "\"reference\": \"hold\"",
           "\"reference\": \"keep\"",
           {"inner_loop.variants[1].states[1].reference: expected one of hold"}},
          {"cartpole",
           "\"of\": \"position\"}},\n         {\"name\": \"angle\", \"state\": \"angle\", "
           "\"excursion\"",
           "\"of\": \"place\"}},\n         {\"name\": \"angle\", \"state\": \"angle\", "
           "\"excursion\"",
           {"inner_loop.variants[0].states[0].coordinate.of: expected one of position, velocity"}},
          {"cartpole",
           "\"name\": \"loose\"",
           "\"name\": \"balance\"",
           {"inner_loop.variants[1].name: duplicate variant name 'balance'"}},
          {"cartpole",
           "\"rate_hz\": 100,",
           "\"rate_hz\": 100, \"variant\": \"tight\",",
           {"inner_loop.variant: no variant named 'tight'; the variants are balance, loose"}},
      });
}

TEST(PlantFile, NamesAreCheckedAgainstTheModel) {
  PlantFolder folder;
  const std::string joints = "its joints are slide, shoulder, elbow, ball, puck_root";
  const std::string actuators =
      "its actuators are shoulder_motor, elbow_servo, elbow_damper, slide_filter";
  ExpectAll(
      folder,
      {
          {"zoo",
           "\"joint\": \"slide\"}",
           "\"joint\": \"slider\"}",
           {"states[0].joint: the model has no joint named 'slider'; " + joints}},
          {"zoo",
           "\"actuator\": \"shoulder_motor\"",
           "\"actuator\": \"shoulder\"",
           {"actions[0].actuator: the model has no actuator named 'shoulder'; " + actuators}},
          {"zoo",
           "\"site\": \"hand\", \"axis\": \"x\"}",
           "\"site\": \"palm\", \"axis\": \"x\"}",
           {"states[11].site: the model has no site named 'palm'; its sites are hand"}},
          {"zoo",
           "\"frame\": \"base\"",
           "\"frame\": \"bass\"",
           {"states[12].frame: the model has no body named 'bass'; its body names are world, base, "
            "link1, link2, ball_body, puck"}},
          {"zoo",
           "\"geom\": \"link2\"",
           "\"geom\": \"link3\"",
           {"states[13].geom: the model has no geom named 'link3'; its geoms are floor, base, "
            "link1, "
            "link2, puck"}},
          {"zoo",
           "\"sensor\": \"elbow_angle\"",
           "\"sensor\": \"elbow\"",
           {"states[17].sensor: the model has no sensor named 'elbow'; its sensors are "
            "elbow_angle, "
            "hand_pos"}},
          {"zoo",
           "\"hand_pos\", \"component\": 2",
           "\"hand_pos\", \"component\": 3",
           {"states[18].component: sensor 'hand_pos' has 3 components (0 to 2)"}},
          {"zoo",
           "\"noise_seed\": 3,",
           "\"noise_seed\": 3, \"start\": {\"keyframe\": \"straight\"},",
           {"start.keyframe: the model has no key named 'straight'; its keys are bent"}},
          {"zoo",
           "\"joint\": \"slide\"}",
           "\"joint\": \"slide\", \"component\": \"x\"}",
           {"states[0].component: a slide joint has one value: leave out \"component\""}},
          {"zoo",
           ", \"component\": \"z\"}",
           "}",
           {"states[5].component: a free joint needs a \"component\": one of x, y, z, qw, qx, qy, "
            "qz"}},
          {"zoo",
           "\"joint\": \"ball\", \"component\": \"ry\"",
           "\"joint\": \"ball\", \"component\": \"z\"",
           {"states[10].component: a ball joint has no component 'z'; its components are rx, ry, "
            "rz"}},
          {"zoo",
           "\"joint\": \"shoulder\"},\n    {\"name\": \"shoulder_rate\"",
           "\"joint\": \"slide\", \"sensor_model\": {\"encoder_counts_per_rev\": 8}},\n    "
           "{\"name\": \"shoulder_rate\"",
           {"states[1].sensor_model.encoder_counts_per_rev: an encoder counts revolutions of a "
            "hinge; "
            "joint 'slide' is a slide joint"}},
          {"zoo",
           "\"body\": \"link2\", \"angle\"",
           "\"body\": \"world\", \"angle\"",
           {"states[19].body: the world body does not tilt"}},
          {"zoo",
           "\"actuator\": \"slide_filter\"}",
           "\"actuator\": \"shoulder_motor\"}",
           {"states[22].actuator: actuator 'shoulder_motor' has no activation"}},
          // Actions against their actuators.
          {"zoo",
           "\"range\": [-2, 2]",
           "\"range\": [-6, 6]",
           {"actions[0].range: the action range [-6, 6] is outside actuator 'shoulder_motor''s "
            "ctrlrange [-5, 5]"}},
          {"zoo",
           "\"range\": [-1, 1], \"max_rate\"",
           "\"range\": [-4, 4], \"max_rate\"",
           {"actions[1].range: the action range (times the gear) [-4, 4] is outside actuator "
            "'elbow_damper''s ctrlrange [-3, 3]"}},
          {"zoo",
           "\"targets\": [\"elbow_servo\"]",
           "\"targets\": [\"elbow_damper\"]",
           {"actions[1].targets[0]: actuator 'elbow_damper' is not a position servo"}},
          {"zoo",
           "\"velocity_actuators\": [\"elbow_damper\"]",
           "\"velocity_actuators\": [\"elbow_servo\"]",
           {"actions[1].velocity_actuators[0]: actuator 'elbow_servo' is already driven by "
            "actions[1]"}},
          {"zoo",
           "\"targets\": [\"elbow_servo\"]",
           "\"targets\": [\"shoulder_motor\"]",
           {"actions[1].targets[0]: actuator 'shoulder_motor' is already driven by actions[0]"}},
          {"zoo",
           "\"actuator\": \"slide_filter\", \"range\"",
           "\"actuator\": \"shoulder_motor\", \"range\"",
           {"actions[2].actuator: actuator 'shoulder_motor' is already driven by actions[0]"}},
          {"zoo",
           "\"targets\": [\"elbow_servo\"]",
           "\"targets\": [\"slide_filter\"]",
           {"actions[1].targets[0]: actuator 'slide_filter' is not a position servo"}},
          // The start pose.
          {"zoo",
           "\"noise_seed\": 3,",
           "\"noise_seed\": 3, \"start\": {\"joints\": {\"elbow\": 3}},",
           {"start.joints.elbow: value 3 outside the joint's range [-2, 2]"}},
          {"zoo",
           "\"noise_seed\": 3,",
           "\"noise_seed\": 3, \"start\": {\"joints\": {\"puck_root\": {\"qw\": 1, \"yaw\": 1}}},",
           {"start.joints.puck_root.yaw: give the orientation as qw qx qy qz or as yaw pitch "
            "roll"}},
          {"zoo",
           "\"noise_seed\": 3,",
           "\"noise_seed\": 3, \"start\": {\"joints\": {\"puck_root\": {\"qw\": 1}}},",
           {"start.joints.puck_root.qw: a quaternion needs all of qw, qx, qy, qz"}},
          {"zoo",
           "\"noise_seed\": 3,",
           "\"noise_seed\": 3, \"start\": {\"settle\": {\"joint\": \"shoulder\", \"seconds\": "
           "0.1}},",
           {"start.settle.joint: settling moves a free or slide joint; joint 'shoulder' is a hinge "
            "joint"}},
          // Failure conditions, knobs, perturbations, exploration.
          {"zoo",
           "\"noise_seed\": 3,",
           "\"noise_seed\": 3, \"failure\": {\"floor_contact\": {\"floor\": \"ground\", \"geoms\": "
           "[]}},",
           {"failure.floor_contact.floor: the model has no geom named 'ground'"}},
          {"zoo",
           "\"noise_seed\": 3,",
           "\"noise_seed\": 3, \"failure\": {\"floor_contact\": {\"floor\": \"floor\", "
           "\"except_bodies\": [\"hand\"]}},",
           {"failure.floor_contact.except_bodies[0]: the model has no body named 'hand'"}},
          {"zoo",
           "\"noise_seed\": 3,",
           "\"noise_seed\": 3, \"knobs\": [{\"name\": \"mu\", \"type\": \"friction\", \"geoms\": "
           "[\"link1\"]}],",
           {"knobs[0].geoms[0]: geom 'link1' takes part in no contact"}},
          {"zoo",
           "\"noise_seed\": 3,",
           "\"noise_seed\": 3, \"knobs\": [{\"name\": \"m\", \"type\": \"mass_scale\", \"bodies\": "
           "[\"arm\"]}],",
           {"knobs[0].bodies[0]: the model has no body named 'arm'"}},
          {"zoo",
           "\"noise_seed\": 3,",
           "\"noise_seed\": 3, \"knobs\": [{\"name\": \"p\", \"type\": \"payload\"}],",
           {"knobs[0].bodies: a payload knob names one body"}},
          {"zoo",
           "\"noise_seed\": 3,",
           "\"noise_seed\": 3, \"knobs\": [{\"name\": \"g\", \"type\": \"gravity\", \"geoms\": "
           "[\"floor\"]}],",
           {"knobs[0].geoms: not a field of a knob of type 'gravity'"}},
          {"zoo",
           "\"noise_seed\": 3,",
           "\"noise_seed\": 3, \"perturbations\": [{\"body\": \"arm\", \"time_s\": 1, "
           "\"duration_s\": 1}],",
           {"perturbations[0].body: the model has no body named 'arm'"}},
          {"zoo",
           "\"noise_seed\": 3,",
           "\"noise_seed\": 3, \"exploration\": {\"actions\": [{\"action\": \"kick\", \"range\": "
           "[-1, 1], "
           "\"hold_steps\": [2, 1]}]},",
           {"exploration.actions[0].hold_steps[1]: expected an integer from 2"}},
          {"zoo",
           "\"noise_seed\": 3,",
           "\"noise_seed\": 3, \"exploration\": {\"actions\": [{\"action\": \"kick\", \"range\": "
           "[-1, 1], "
           "\"hold_steps\": [1, 3]}]},",
           {"exploration.actions[0].action: no action named 'kick'; the actions are "
            "shoulder_torque, "
            "elbow_speed, slide_level"}},
      });
}

// Heading frames, targets and unwrapped headings: shape, then names.
TEST(PlantFile, FrameTargetAndUnwrapErrors) {
  PlantFolder folder;
  const std::string target_state =
      R"("states": [{"name": "off", "type": "point_position", "site": "hand", "axis": "x",
                     "target": "rech"},)";
  const auto targets = [](const std::string& list) {
    return "\"targets\": " + list + ", \"states\": [";
  };
  ExpectAll(
      folder,
      {
          {"zoo",
           "\"frame\": \"base\"",
           "\"frame\": {\"body\": \"bass\", \"axes\": \"heading\"}",
           {"states[12].frame.body: the model has no body named 'bass'; its body names are world, "
            "base, link1, link2, ball_body, puck"}},
          {"zoo",
           "\"frame\": \"base\"",
           "\"frame\": {\"body\": \"base\", \"axes\": \"yaw\"}",
           {"states[12].frame.axes: expected one of body, heading"}},
          {"zoo",
           "\"frame\": \"base\"",
           "\"frame\": {\"axes\": \"heading\"}",
           {"states[12].frame.body: missing field"}},
          {"zoo",
           "\"frame\": \"base\"",
           "\"frame\": {\"body\": \"base\", \"turn\": \"heading\"}",
           {"states[12].frame.turn: unknown field; the fields here are body, axes"}},
          {"zoo",
           "\"frame\": \"base\"",
           "\"frame\": 3",
           {"states[12].frame: expected a body's name or an object {\"body\", \"axes\"}, got an "
            "integer"}},
          {"zoo",
           "\"name\": \"hand_x\", \"type\": \"point_position\", \"site\": \"hand\"",
           "\"name\": \"hand_x\", \"type\": \"point_position\", \"site\": \"hand\", \"target\": "
           "\"goal\"",
           {"states[11].target: no target named 'goal'; the plant file has no targets"}},
          {"zoo",
           "\"states\": [",
           targets(R"([{"name": "reach", "position": [1, 0, 0.5]}])") + target_state.substr(11),
           {"states[0].target: no target named 'rech'; the targets are reach"}},
          {"zoo",
           "\"name\": \"hand_vx\", \"type\": \"point_velocity\", \"site\": \"hand\"",
           "\"name\": \"hand_vx\", \"type\": \"point_velocity\", \"site\": \"hand\", \"target\": "
           "\"goal\"",
           {"states[15].target: not a field of a state of type 'point_velocity'"}},
          {"zoo",
           "\"body\": \"link2\", \"angle\": \"pitch\"",
           "\"body\": \"link2\", \"angle\": \"pitch\", \"unwrap\": true",
           {"states[19].unwrap: not a field of a state of type 'tilt'"}},
          {"zoo",
           "\"type\": \"heading\", \"body\": \"ball_body\"",
           "\"type\": \"heading\", \"body\": \"ball_body\", \"unwrap\": 1",
           {"states[21].unwrap: expected true or false, got an integer"}},
          {"zoo",
           "\"states\": [",
           targets(R"([{"name": "reach", "position": [0, 0]}])"),
           {"targets[0].position: expected 3 entries, got 2"}},
          {"zoo",
           "\"states\": [",
           targets(R"([{"name": "reach"}])"),
           {"targets[0].position: missing field"}},
          {"zoo",
           "\"states\": [",
           targets(R"([{"name": "reach", "pos": [0, 0, 0]}])"),
           {"targets[0].pos: unknown field; the fields here are name, position"}},
          {"zoo",
           "\"states\": [",
           targets(R"([{"name": "reach", "position": [0, 0, 0]},
                       {"name": "reach", "position": [1, 0, 0]}])"),
           {"targets[1].name: duplicate name 'reach' (also targets[0])"}},
          {"zoo", "\"states\": [", targets("{}"), {"targets: expected an array, got an object"}},
      });
}

TEST(PlantFile, InnerLoopErrors) {
  PlantFolder folder;
  ExpectAll(
      folder,
      {
          {"cartpole",
           "\"actuators\": [\"push\"]",
           "\"actuators\": [\"pusher\"]",
           {"inner_loop.actuators[0]: the model has no actuator named 'pusher'; its actuators are "
            "push, "
            "spinner"}},
          {"cartpole",
           "\"state\": \"angle_rate\", \"excursion\"",
           "\"state\": \"pole_rate\", \"excursion\"",
           {"inner_loop.variants[0].states[3].state: no plant state named 'pole_rate'; the states "
            "are "
            "cart_x, angle, cart_v, angle_rate"}},
          {"cartpole",
           "\"coordinate\": {\"joint\": \"hinge\", \"of\": \"velocity\"}}\n       ],\n       "
           "\"input_excursions\"",
           "\"coordinate\": {\"joint\": \"hinge\", \"component\": \"rx\", \"of\": \"velocity\"}}\n "
           "      ],\n       \"input_excursions\"",
           {"inner_loop.variants[0].states[3].coordinate.component: a hinge joint has one value"}},
          {"cartpole",
           "\"integral_of\": \"cart_x\"",
           "\"integral_of\": \"cart_y\"",
           {"inner_loop.variants[1].states[2].integral_of: no fed-back state named 'cart_y' in "
            "this "
            "variant; they are angle, cart_x, angle_rate, cart_v"}},
          {"cartpole",
           "\"setpoints\": [{\"state\": \"cart_x\"",
           "\"setpoints\": [{\"state\": \"cart_y\"",
           {"actions[0].setpoints[0].state: no fed-back inner-loop state named 'cart_y'; they are "
            "cart_x, angle, cart_v, angle_rate"}},
          {"cartpole",
           "\"action_rate_hz\": 20",
           "\"action_rate_hz\": 30",
           {"action_rate_hz: the action period over the inner-loop period: expected a whole "
            "multiple"}},
          {"cartpole",
           "\"rate_hz\": 100",
           "\"rate_hz\": 300",
           {"inner_loop.rate_hz: its period over the physics time step: expected a whole "
            "multiple"}},
          {"cartpole",
           "\"actions\": [",
           "\"actions\": [{\"name\": \"spin\", \"type\": \"control\", "
           "\"actuator\": \"push\", \"range\": [-1, 1]},",
           {"inner_loop.actuators[0]: actuator 'push' is driven twice"}},
          // The pole cannot be balanced by spinning an unrelated wheel: no stabilizing solution.
          {"cartpole",
           "\"actuators\": [\"push\"]",
           "\"actuators\": [\"spinner\"]",
           {"inner_loop.variants[0]: the LQR cannot be designed: DARE"}},
      });
}

TEST(PlantFile, FileErrors) {
  PlantFolder folder;
  // The plant file itself missing: a MissingFileError.
  EXPECT_THROW(Plant(folder.Write("x", "") + ".missing"), MissingFileError);
  // The MJCF missing or broken.
  const std::string missing =
      folder.Write("plant.json", Replace(fixtures::kZooJson, "zoo.xml", "nope.xml"));
  const std::string message = cml::testing::ErrorOf([&] { Plant plant(missing); });
  EXPECT_NE(message.find("plant.json: model: cannot open the MJCF file '"), std::string::npos)
      << message;
  EXPECT_NE(message.find("nope.xml': No such file"), std::string::npos) << message;
  EXPECT_THROW(Plant{missing}, MissingFileError);
  folder.Write("zoo.xml", "<mujoco><worldbody><body></mujoco>");
  const std::string broken = folder.Write("plant.json", fixtures::kZooJson);
  EXPECT_NE(
      cml::testing::ErrorOf([&] { Plant plant(broken); }).find("model: cannot load the MJCF file"),
      std::string::npos);
  // A bad pose at Reset names the joint and its component.
  folder.Write("zoo.xml", fixtures::kZooXml);
  const Plant plant(broken);
  PlantRun run(plant);
  EXPECT_NE(cml::testing::ErrorOf([&] {
              run.Reset(PlantPose().Set("knee", 0.1));
            }).find("PlantRun::Reset: PlantPose.joints[0]: the model has no joint named 'knee'"),
            std::string::npos);
  EXPECT_NE(cml::testing::ErrorOf([&] {
              run.Reset(PlantPose().Set("ball", "w", 0.1));
            }).find("a ball joint has no component 'w'"),
            std::string::npos);
}

}  // namespace
}  // namespace cml::sim
