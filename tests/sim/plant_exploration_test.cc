// ExplorePlant on tiny inline plants: the log's layout, seeded draws, hold times and bounds,
// the plan with and without an exploration section, episodes after failures, the position
// box's braking for rate-limited actions; the plant file's checks on exploration and column
// names.
#include "cml/sim/plant_exploration.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <tuple>

#include "plant_test_util.h"
#include "test_util.h"

namespace cml::sim {
namespace {

using fixtures::PlantFolder;
using fixtures::Replace;
using testing::ErrorOf;

Plant LoadPlant(const PlantFolder& folder, const std::string& name, const char* xml,
                const std::string& json) {
  folder.Write(name + ".xml", xml);
  return Plant(folder.Write(name + ".json", json));
}

std::size_t Column(const ExplorationLog& log, const std::string& name) {
  const auto it = std::find(log.columns.begin(), log.columns.end(), name);
  EXPECT_NE(it, log.columns.end()) << name;
  return static_cast<std::size_t>(it - log.columns.begin());
}

// The zoo (every state and action kind) with an exploration section for two of its actions.
const std::string kZooExplored = Replace(fixtures::kZooJson, "\"noise_seed\": 3,",
                                         R"("noise_seed": 3,
  "exploration": {"actions": [
    {"action": "shoulder_torque", "range": [-1, 0.5], "hold_steps": [3, 5]},
    {"action": "slide_level", "range": [-0.2, 0.2], "hold_steps": [1, 1]}]},)");

PlantExplorationOptions Seconds(double seconds, std::uint64_t seed) {
  PlantExplorationOptions options;
  options.seconds = seconds;
  options.seed = seed;
  return options;
}

TEST(PlantExploration, LogHasTheContractedLayout) {
  PlantFolder folder;
  const Plant plant =
      LoadPlant(folder, "cartpole", fixtures::kCartPoleXml, fixtures::kCartPoleJson);
  PlantRun run(plant);
  const ExplorationLog log = ExplorePlant(run, Seconds(3.0, 1));
  // t, episode, the plant's states and actions in order; one row per action period.
  std::vector<std::string> columns = {"t", "episode"};
  columns.insert(columns.end(), plant.state_names().begin(), plant.state_names().end());
  columns.insert(columns.end(), plant.action_names().begin(), plant.action_names().end());
  EXPECT_EQ(log.columns, columns);
  ASSERT_EQ(log.rows(), 60u);
  for (std::size_t row = 0; row < log.rows(); ++row) {
    EXPECT_DOUBLE_EQ(log.at(row, 0), static_cast<double>(row) / 20.0);
    EXPECT_EQ(log.at(row, 1), 0.0);
  }
  EXPECT_EQ(log.episodes, 1);
  EXPECT_EQ(log.falls, 0);
  // The first row is the start pose (at rest, upright).
  EXPECT_EQ(log.at(0, Column(log, "angle")), 0.0);
  EXPECT_EQ(log.at(0, Column(log, "cart_v")), 0.0);
}

TEST(PlantExploration, SameSeedSameLogOtherSeedOtherLog) {
  PlantFolder folder;
  const Plant plant =
      LoadPlant(folder, "cartpole", fixtures::kCartPoleXml, fixtures::kCartPoleJson);
  PlantRun run(plant);
  const std::string first = FormatCsv(ExplorePlant(run, Seconds(2.0, 7)));
  const std::string again = FormatCsv(ExplorePlant(run, Seconds(2.0, 7)));
  const std::string other = FormatCsv(ExplorePlant(run, Seconds(2.0, 8)));
  EXPECT_EQ(first, again);
  EXPECT_NE(first, other);
}

TEST(PlantExploration, WithoutASectionEveryActionSpansItsRangeHeldTwoToTwelveSteps) {
  PlantFolder folder;
  const Plant plant =
      LoadPlant(folder, "cartpole", fixtures::kCartPoleXml, fixtures::kCartPoleJson);
  const std::vector<ExploredAction> plan = ExplorationPlan(plant);
  ASSERT_EQ(plan.size(), 1u);
  EXPECT_EQ(plan[0].min, -1.0);
  EXPECT_EQ(plan[0].max, 1.0);
  EXPECT_EQ(plan[0].min_hold_steps, kDefaultMinHoldSteps);
  EXPECT_EQ(plan[0].max_hold_steps, kDefaultMaxHoldSteps);
  PlantRun run(plant);
  const ExplorationLog log = ExplorePlant(run, Seconds(30.0, 2));
  const std::size_t a = Column(log, "cart_target");
  // Runs of equal values: 2 to 12 steps long (the last may be cut by the end), values
  // spread over the range.
  double lo = 1.0, hi = -1.0;
  std::size_t begin = 0;
  for (std::size_t row = 1; row <= log.rows(); ++row) {
    if (row < log.rows() && log.at(row, a) == log.at(begin, a)) continue;
    const std::size_t length = row - begin;
    if (row < log.rows()) {
      EXPECT_GE(length, 2u) << "row " << begin;
      EXPECT_LE(length, 12u) << "row " << begin;
    }
    lo = std::min(lo, log.at(begin, a));
    hi = std::max(hi, log.at(begin, a));
    begin = row;
  }
  EXPECT_GE(lo, -1.0);
  EXPECT_LE(hi, 1.0);
  EXPECT_LT(lo, -0.8);
  EXPECT_GT(hi, 0.8);
}

TEST(PlantExploration, ASectionExploresItsActionsInTheirBoundsAndHoldsTheOthers) {
  PlantFolder folder;
  const Plant plant = LoadPlant(folder, "zoo", fixtures::kZooXml, kZooExplored);
  const std::vector<ExploredAction> plan = ExplorationPlan(plant);
  ASSERT_EQ(plan.size(), 2u);
  EXPECT_EQ(plan[0].action, plant.action_index("shoulder_torque"));
  EXPECT_EQ(plan[1].action, plant.action_index("slide_level"));
  EXPECT_EQ(plan[0].min_hold_steps, 3);
  EXPECT_EQ(plan[0].max_hold_steps, 5);
  PlantRun run(plant);
  const ExplorationLog log = ExplorePlant(run, Seconds(2.0, 4));
  ASSERT_EQ(log.falls, 0) << log.episode_endings.front();
  const std::size_t torque = Column(log, "shoulder_torque");
  const std::size_t speed = Column(log, "elbow_speed");
  const std::size_t level = Column(log, "slide_level");
  int changes = 0;
  for (std::size_t row = 0; row < log.rows(); ++row) {
    EXPECT_GE(log.at(row, torque), -1.0);
    EXPECT_LE(log.at(row, torque), 0.5);
    EXPECT_GE(std::abs(log.at(row, level)), 0.0);
    EXPECT_LE(std::abs(log.at(row, level)), 0.2);
    // Left out of the section: held at 0, its hold value.
    EXPECT_EQ(log.at(row, speed), 0.0);
    if (row > 0 && log.at(row, level) != log.at(row - 1, level)) ++changes;
  }
  // Held one step: a new draw every row.
  EXPECT_EQ(changes, static_cast<int>(log.rows()) - 1);
}

TEST(PlantExploration, AFailureStartsTheNextEpisodeFromTheStartPose) {
  PlantFolder folder;
  // The sled on ice, with a safe bound on its position that random pushes soon break.
  const Plant plant = LoadPlant(
      folder, "sled", fixtures::kSledXml,
      Replace(fixtures::kSledJson,
              R"({"name": "x", "type": "joint_position", "joint": "root", "component": "x"})",
              R"({"name": "x", "type": "joint_position", "joint": "root", "component": "x",
                            "safe": [-0.3, 0.3]})"));
  PlantRun run(plant);
  run.SetKnob("floor_friction", 0.0);
  PlantExplorationOptions options = Seconds(20.0, 5);
  const ExplorationLog log = ExplorePlant(run, options);
  ASSERT_GE(log.falls, 2);
  EXPECT_EQ(log.episodes, log.falls + 1);
  ASSERT_EQ(log.episode_endings.size(), static_cast<std::size_t>(log.falls));
  EXPECT_NE(log.episode_endings[0].find("unsafe_state: state 'x'"), std::string::npos)
      << log.episode_endings[0];
  // Each episode starts at rest at x = 0 (the knob kept); every logged state is safe; t runs on.
  const std::size_t episode = Column(log, "episode"), x = Column(log, "x"), vx = Column(log, "vx");
  int starts = 1;
  for (std::size_t row = 1; row < log.rows(); ++row) {
    EXPECT_LE(std::abs(log.at(row, x)), 0.3);
    EXPECT_DOUBLE_EQ(log.at(row, 0), static_cast<double>(row) / 10.0);
    if (log.at(row, episode) == log.at(row - 1, episode)) continue;
    EXPECT_EQ(log.at(row, episode), log.at(row - 1, episode) + 1);
    EXPECT_EQ(log.at(row, x), 0.0);
    EXPECT_EQ(log.at(row, vx), 0.0);
    ++starts;
  }
  EXPECT_EQ(starts, log.episodes);
  EXPECT_EQ(run.knob("floor_friction"), 0.0);
}

// The distance covered from speed v held one period, then braking by step a period to 0.
double StoppingDistance(double v, double period, double step) {
  double distance = v * period;
  for (v -= step; v > 0.0; v -= step) distance += v * period;
  return distance;
}

TEST(PlantExploration, BrakingSpeedLeavesJustTheRoomToStop) {
  constexpr double kPeriod = 0.1, kMaxRate = 4.0, kStep = kMaxRate * kPeriod;
  // From 1.6 m/s: 0.16 m this period, then 1.2, 0.8, 0.4 m/s: 0.4 m in all
  // (v^2 / (2 max_rate) + v period / 2 at a whole number of steps).
  EXPECT_NEAR(BrakingSpeed(0.4, kPeriod, kMaxRate), 1.6, 1e-12);
  // Less room than a step's worth: stop at the next step.
  EXPECT_NEAR(BrakingSpeed(0.01, kPeriod, kMaxRate), 0.1, 1e-12);
  // At or beyond the edge, and without a rate limit: back to the edge in one period.
  EXPECT_EQ(BrakingSpeed(-0.1, kPeriod, kMaxRate), -0.1 / kPeriod);
  EXPECT_EQ(BrakingSpeed(0.4, kPeriod, std::numeric_limits<double>::infinity()), 0.4 / kPeriod);
  // Over a range of rooms the speed uses exactly the room, and no faster one fits.
  for (double room = 0.001; room < 3.0; room *= 1.37) {
    const double v = BrakingSpeed(room, kPeriod, kMaxRate);
    EXPECT_NEAR(StoppingDistance(v, kPeriod, kStep), room, 1e-12 * (1.0 + room)) << room;
    EXPECT_GT(StoppingDistance(v + 1e-6, kPeriod, kStep), room) << room;
  }
}

// A block on a horizontal rail, its position servo (stiff, with a velocity actuator for the
// feed-forward) following a rate-limited velocity reference: from 2 m/s a rate limit of
// 4 m/s^2 needs 0.4 m to stop at 10 Hz (v^2 / (2 max_rate) = 0.5 m in continuous time).
const char* kRailXml = R"(
<mujoco model="rail">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" gravity="0 0 0"/>
  <worldbody>
    <body name="block">
      <joint name="rail" type="slide" axis="1 0 0"/>
      <geom type="box" size="0.05 0.05 0.05" mass="1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <position name="rail_servo" joint="rail" kp="1000" ctrlrange="-5 5"/>
    <velocity name="rail_damper" joint="rail" kv="60" ctrlrange="-2 2"/>
  </actuator>
</mujoco>
)";
const char* kRailJson = R"({
  "format": "cml-plant", "version": 1, "model": "rail.xml", "action_rate_hz": 10,
  "states": [{"name": "x", "type": "joint_position", "joint": "rail"},
             {"name": "v", "type": "joint_velocity", "joint": "rail"}],
  "actions": [{"name": "speed", "type": "velocity_reference", "targets": ["rail_servo"],
               "velocity_actuators": ["rail_damper"], "range": [-2, 2], "max_rate": 4}],
  "exploration": {"actions": [{"action": "speed", "range": [-2, 2], "hold_steps": [2, 12],
                               "position": {"state": "x", "range": [-0.5, 0.5]}}]}
})";

TEST(PlantExploration, ThePositionBoxHoldsForRateLimitedActions) {
  PlantFolder folder;
  const auto explore = [&](const std::string& name, const std::string& json) {
    const Plant plant = LoadPlant(folder, name, kRailXml, Replace(json, "rail.xml", name + ".xml"));
    PlantRun run(plant);
    const ExplorationLog log = ExplorePlant(run, Seconds(120.0, 3));
    EXPECT_EQ(log.falls, 0);
    EXPECT_GT(log.limit_steps, 0);
    double max_x = 0.0, max_speed = 0.0, max_change = 0.0;
    const std::size_t x = Column(log, "x"), speed = Column(log, "speed");
    for (std::size_t row = 0; row < log.rows(); ++row) {
      max_x = std::max(max_x, std::abs(log.at(row, x)));
      max_speed = std::max(max_speed, std::abs(log.at(row, speed)));
      if (row > 0)
        max_change = std::max(max_change, std::abs(log.at(row, speed) - log.at(row - 1, speed)));
    }
    return std::make_tuple(max_x, max_speed, max_change);
  };
  // Rate-limited: the speed changes by at most 0.4 m/s a step and reaches 2 m/s, yet the block
  // stays in its box (plus 3 mm the servo runs on past its braking target; the one-period cut
  // alone let it reach 0.83 m) and uses it: the guard brakes in time.
  const auto [max_x, max_speed, max_change] = explore("rail", kRailJson);
  EXPECT_LE(max_change, 0.4 + 1e-12);
  EXPECT_GT(max_speed, 1.5);
  EXPECT_LE(max_x, 0.505);
  EXPECT_GT(max_x, 0.45);
  // Without the rate limit the cut reaches the edge in one step, as before (the servo runs on
  // by 14 mm when its reference stops at once).
  const auto [free_x, free_speed, free_change] =
      explore("free", Replace(kRailJson, R"(, "max_rate": 4)", ""));
  EXPECT_GT(free_change, 0.4);
  EXPECT_LE(free_x, 0.52);
  EXPECT_GT(free_x, 0.45);
}

TEST(PlantExploration, BadOptionsAndStartPosesAreRefusedBeforeSimulating) {
  PlantFolder folder;
  const Plant plant =
      LoadPlant(folder, "cartpole", fixtures::kCartPoleXml, fixtures::kCartPoleJson);
  PlantRun run(plant);
  EXPECT_NE(ErrorOf([&] {
              ExplorePlant(run, Seconds(0.0, 1));
            }).find("PlantExplorationOptions.seconds: expected a duration in (0, 1e6] s"),
            std::string::npos);
  PlantExplorationOptions options = Seconds(1.0, 1);
  options.start.Set("hinge", 0.7);  // outside the angle's safe bounds
  EXPECT_NE(ErrorOf([&] { ExplorePlant(run, options); }).find("the pose is already a failure"),
            std::string::npos);
}

TEST(PlantExploration, PlantFilesCheckTheSectionAndTheColumnNames) {
  PlantFolder folder;
  folder.Write("zoo.xml", fixtures::kZooXml);
  const auto error = [&](const std::string& json) {
    return ErrorOf([&] { Plant(folder.Write("zoo.json", json)); });
  };
  // Bounds outside the action's range.
  EXPECT_NE(error(Replace(kZooExplored, "[-1, 0.5]", "[-3, 0.5]"))
                .find("zoo.json: exploration.actions[0].range: [-3, 0.5] is outside the range "
                      "[-2, 2] of action 'shoulder_torque'"),
            std::string::npos);
  // One action twice.
  EXPECT_NE(
      error(Replace(kZooExplored, R"("action": "slide_level")", R"("action": "shoulder_torque")"))
          .find("exploration.actions[1].action: action 'shoulder_torque' is explored twice "
                "(also exploration.actions[0])"),
      std::string::npos);
  // A state and an action of one name: they would be one log column.
  EXPECT_NE(
      error(Replace(fixtures::kZooJson, R"("name": "shoulder_torque")", R"("name": "shoulder")"))
          .find("actions[0].name: duplicate name 'shoulder' (also states[1])"),
      std::string::npos);
  // The log's and the run's own columns.
  for (const char* reserved : {"t", "episode", "status"}) {
    EXPECT_NE(error(Replace(fixtures::kZooJson, R"("name": "slide_x")",
                            std::string(R"("name": ")") + reserved + "\""))
                  .find("states[0].name: the name '" + std::string(reserved) +
                        "' is taken by a column of logs and runs"),
              std::string::npos)
        << reserved;
  }
}

}  // namespace
}  // namespace cml::sim
