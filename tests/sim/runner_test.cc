// RunEpisode on the inline cart-pole: rows and channels, the metrics' definitions, failures,
// a controller through a model learned from an exploration log, bad names, run.json and
// run.csv, and the name=value parser of the command line.
#include "cml/sim/runner.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>

#include "cml/fit.h"
#include "cml/sim/plant_exploration.h"
#include "learn_test_util.h"
#include "plant_test_util.h"
#include "test_util.h"

namespace cml::sim {
namespace {

using fixtures::PlantFolder;
using testing::ErrorOf;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

Plant CartPole(const PlantFolder& folder) {
  folder.Write("cartpole.xml", fixtures::kCartPoleXml);
  return Plant(folder.Write("cartpole.json", fixtures::kCartPoleJson));
}

// A model of the balanced cart-pole fitted on 60 s of its exploration.
FeatureModel LearnCartPole(const Plant& plant) {
  PlantRun run(plant);
  PlantExplorationOptions options;
  options.seconds = 60.0;
  return fixtures::FitOnLog(plant, ExplorePlant(run, options));
}

TEST(Runner, RecordsEveryStateActionAndChannelOnceAStep) {
  PlantFolder folder;
  const Plant plant = CartPole(folder);
  PlantRun run(plant);
  run.Reset(PlantPose().Set("hinge", 0.05));
  EpisodeOptions options;
  options.seconds = 2.0;
  options.objective = ParseObjectiveSpec("angle=0");
  options.channels.push_back({"time", [](const PlantRun& r) { return r.time_s(); }});
  int calls = 0;
  const EpisodeResult result = RunEpisode(run, options, nullptr, [&](const PlantRun&) { ++calls; });
  const EpisodeRecord& r = result.record;
  ASSERT_EQ(r.columns.size(), 1 + 4 + 1 + 1u);
  EXPECT_EQ(r.columns[0], "t");
  EXPECT_EQ(r.columns[1], "cart_x");
  EXPECT_EQ(r.columns[5], "cart_target");
  EXPECT_EQ(r.columns[6], "time");
  // The start, one row a step, the end.
  ASSERT_EQ(r.rows(), 41u);
  EXPECT_EQ(calls, 41);
  EXPECT_TRUE(r.status.empty());
  for (std::size_t row = 0; row < r.rows(); ++row) {
    EXPECT_DOUBLE_EQ(r.at(row, 0), static_cast<double>(row) / 20.0);
    EXPECT_NEAR(r.at(row, 6), r.at(row, 0), 1e-12);  // the channel is read at the row's time
    EXPECT_EQ(r.at(row, 5), 0.0);                    // without a controller actions hold
  }
  EXPECT_EQ(r.at(0, 2), 0.05);
  // The LQR brings the pole up: phi = angle^2 / 2 from 1.25e-3 to nearly 0.
  const EpisodeMetrics& m = result.metrics;
  EXPECT_FALSE(m.fell);
  EXPECT_EQ(m.status, PlantStatus::kOk);
  EXPECT_DOUBLE_EQ(m.seconds, 2.0);
  EXPECT_DOUBLE_EQ(m.objective_start, 0.5 * 0.05 * 0.05);
  EXPECT_LT(m.objective_end, 1e-2 * m.objective_start);
  EXPECT_EQ(m.final_error, m.objective_end);
  EXPECT_EQ(m.final_state[1], r.at(40, 2));
  EXPECT_GT(m.settle_time_s, 0.0);
  EXPECT_LT(m.settle_time_s, 2.0);
  EXPECT_TRUE(m.controller_status_steps.empty());
}

TEST(Runner, BeforeStepRunsAtTheStartOfEveryPeriodBeforeTheControllerAndThePlant) {
  PlantFolder folder;
  const Plant plant = CartPole(folder);
  PlantRun run(plant);
  run.Reset(PlantPose().Set("hinge", 0.05));
  EpisodeOptions options;
  options.seconds = 1.0;
  std::vector<long> periods;
  std::vector<double> times;
  options.before_step = [&](PlantRun& r, long k) {
    periods.push_back(k);
    times.push_back(r.time_s());
  };
  const EpisodeResult result = RunEpisode(run, options);
  ASSERT_EQ(periods.size(), 20u);  // one a period, none for the end row
  for (std::size_t k = 0; k < periods.size(); ++k) {
    EXPECT_EQ(periods[k], static_cast<long>(k));
    EXPECT_NEAR(times[k], result.record.at(k, 0), 1e-12);  // at the row's time, before its step
  }
}

TEST(Runner, SettleTimeIsTheFirstTimeFromWhichTheObjectiveStaysBelowTheThreshold) {
  EpisodeOptions options;
  options.settle_fraction = 0.1;
  EpisodeMetrics m;
  const std::vector<double> t = {0, 1, 2, 3, 4};
  // Below 0.1 x 10 at t = 1, above again at 2, below from 3 on.
  ComputeObjectiveMetrics(t, {10, 0.5, 2, 0.9, 1}, false, options, m);
  EXPECT_EQ(m.settle_threshold, 1.0);
  EXPECT_EQ(m.settle_time_s, 3.0);
  EXPECT_EQ(m.objective_start, 10.0);
  EXPECT_EQ(m.objective_end, 1.0);
  EXPECT_EQ(m.final_error, 1.0);
  // Above at the end: never; a NaN counts as above; a failure never settles.
  ComputeObjectiveMetrics(t, {10, 0.5, 0.5, 0.5, 1.5}, false, options, m);
  EXPECT_TRUE(std::isnan(m.settle_time_s));
  ComputeObjectiveMetrics(t, {10, 0.5, kNaN, 0.5, 0.5}, false, options, m);
  EXPECT_EQ(m.settle_time_s, 3.0);
  ComputeObjectiveMetrics(t, {10, 0.5, 0.5, 0.5, 0.5}, true, options, m);
  EXPECT_TRUE(std::isnan(m.settle_time_s));
  // The absolute tolerance where it is the larger; a start below it is settled at once.
  options.settle_tolerance = 3.0;
  ComputeObjectiveMetrics(t, {10, 0.5, 2, 0.9, 1}, false, options, m);
  EXPECT_EQ(m.settle_threshold, 3.0);
  EXPECT_EQ(m.settle_time_s, 1.0);
  ComputeObjectiveMetrics(t, {2, 2, 2, 2, 2}, false, options, m);
  EXPECT_EQ(m.settle_time_s, 0.0);
}

TEST(Runner, AFailureEndsTheEpisodeAtItsTime) {
  PlantFolder folder;
  folder.Write("cartpole.xml", fixtures::kCartPoleXml);
  const Plant plant(folder.Write(
      "cartpole.json",
      fixtures::Replace(
          fixtures::kCartPoleJson, "\"inner_loop\"",
          R"("knobs": [{"name": "motor", "type": "actuator_strength"}], "inner_loop")")));
  // Without its motor the pole falls past the angle's safe bound.
  PlantRun falling(plant);
  falling.SetKnob("motor", 0.0);
  falling.Reset(PlantPose().Set("hinge", 0.1));
  EpisodeOptions options;
  options.seconds = 10.0;
  options.objective = ParseObjectiveSpec("angle=0");
  const EpisodeResult result = RunEpisode(falling, options);
  const EpisodeMetrics& m = result.metrics;
  ASSERT_TRUE(m.fell);
  EXPECT_EQ(m.status, PlantStatus::kUnsafeState);
  EXPECT_NE(m.status_message.find("state 'angle'"), std::string::npos) << m.status_message;
  EXPECT_LT(m.seconds, 10.0);
  EXPECT_TRUE(std::isnan(m.settle_time_s));
  // The last row is the failed state, at the failure's time.
  const EpisodeRecord& r = result.record;
  EXPECT_NEAR(r.at(r.rows() - 1, 0), falling.time_s(), 1e-12);
  EXPECT_GT(std::abs(r.at(r.rows() - 1, 2)), 0.5);
  EXPECT_EQ(m.final_state[1], r.at(r.rows() - 1, 2));
}

TEST(Runner, TheLearnedControllerMovesTheCartToTheTarget) {
  PlantFolder folder;
  const Plant plant = CartPole(folder);
  const FeatureModel model = LearnCartPole(plant);
  // The automatic horizon: moving the set-point first moves the cart the other way.
  Controller controller(model, ParseObjectiveSpec("cart_x=0.4"), ControllerOptions{});
  PlantRun run(plant);
  EpisodeOptions options;
  options.seconds = 8.0;
  const EpisodeResult result = RunEpisode(run, options, &controller);
  const EpisodeMetrics& m = result.metrics;
  ASSERT_FALSE(m.fell) << m.status_message;
  // The objective is the controller's, measured on the plant: 0.08 at the start.
  EXPECT_DOUBLE_EQ(m.objective_start, 0.5 * 0.4 * 0.4);
  EXPECT_LT(std::abs(m.final_state[0] - 0.4), 0.01);
  EXPECT_GT(m.settle_time_s, 0.0);
  EXPECT_LT(m.settle_time_s, 6.0);
  // A status every row; the counts cover the steps.
  ASSERT_EQ(result.record.status.size(), result.record.rows());
  int steps = 0;
  for (const auto& [status, count] : m.controller_status_steps) steps += count;
  EXPECT_EQ(steps, 160);
}

TEST(Runner, NamesAndKindsMustFitThePlant) {
  PlantFolder folder;
  const Plant plant = CartPole(folder);
  const FeatureModel model = LearnCartPole(plant);
  PlantRun run(plant);
  EpisodeOptions options;
  options.seconds = 1.0;
  // The objective is measured on plant states.
  options.objective = ParseObjectiveSpec("cart_y=0");
  EXPECT_NE(ErrorOf([&] {
              RunEpisode(run, options);
            }).find("the objective is measured on the plant's states"),
            std::string::npos);
  options.objective = {};
  // The controller's action kinds must be the plant's (torque here).
  ControllerOptions velocity;
  velocity.action_kinds = {ActionKind::kVelocity};
  Controller wrong_kind(model, ParseObjectiveSpec("cart_x=0.4"), velocity);
  EXPECT_NE(ErrorOf([&] { RunEpisode(run, options, &wrong_kind); })
                .find("action 'cart_target' is of kind velocity to the controller and of kind "
                      "torque to the plant"),
            std::string::npos);
  // A model of another plant.
  ModelBuilder other({"x", "cart_x"}, {"cart_target"}, {"x", "cart_x"});
  Eigen::MatrixXd z = Eigen::MatrixXd::Random(50, 3), y = Eigen::MatrixXd::Random(50, 2);
  other.AddRows(z, y);
  const FeatureModel stranger = other.Fit();
  ControllerOptions control;
  control.horizon = 1;
  Controller foreign(stranger, ParseObjectiveSpec("cart_x=0"), control);
  EXPECT_NE(ErrorOf([&] {
              CheckEpisode(plant, options, &foreign);
            }).find("model state inputs that are not states of the plant"),
            std::string::npos);
  EpisodeOptions bad;
  bad.settle_fraction = -1.0;
  EXPECT_NE(ErrorOf([&] {
              CheckEpisode(plant, bad);
            }).find("EpisodeOptions.settle_fraction: expected a number >= 0"),
            std::string::npos);
}

TEST(Runner, RunJsonAndCsvCarryTheMetricsAndEveryRow) {
  PlantFolder folder;
  const Plant plant = CartPole(folder);
  const FeatureModel model = LearnCartPole(plant);
  // The automatic horizon: moving the set-point first moves the cart the other way.
  Controller controller(model, ParseObjectiveSpec("cart_x=0.4"), ControllerOptions{});
  PlantRun run(plant);
  EpisodeOptions options;
  options.seconds = 1.0;
  const EpisodeResult result = RunEpisode(run, options, &controller);
  RunDescription description;
  description.model = "model.json";
  description.objective = "cart_x=0.4";
  description.controller = &controller;
  description.knobs = {{"pole_mass", 1.5}};
  const nlohmann::json j = nlohmann::json::parse(FormatRunJson(result, description));
  EXPECT_EQ(j["format"], "cml-run");
  EXPECT_EQ(j["version"], 1);
  EXPECT_EQ(j["plant"], plant.source());
  EXPECT_EQ(j["model"], "model.json");
  EXPECT_EQ(j["controller"]["horizon"], controller.horizon());
  EXPECT_EQ(j["fell"], false);
  EXPECT_EQ(j["status"], "ok");
  EXPECT_EQ(j["final"].size(), 4u);
  EXPECT_EQ(j["final"]["cart_x"].get<double>(), result.metrics.final_state[0]);
  EXPECT_DOUBLE_EQ(j["objective"]["start"].get<double>(), 0.08);
  EXPECT_EQ(j["objective"]["end"].get<double>(), result.metrics.objective_end);
  // Not settled within one second: null.
  EXPECT_TRUE(j["settle_time_s"].is_null());
  EXPECT_EQ(j["final_error"].get<double>(), result.metrics.final_error);
  EXPECT_EQ(j["knobs"]["pole_mass"], 1.5);
  // The CSV: the record's columns and the status; one line a row.
  const std::string csv = FormatEpisodeCsv(result);
  EXPECT_EQ(csv.substr(0, csv.find('\n')), "t,cart_x,angle,cart_v,angle_rate,cart_target,status");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 1 + 21);
  EXPECT_NE(csv.find(",ok\n"), std::string::npos);
  // Without a controller the status column says none, and the model and controller are null.
  PlantRun bare(plant);
  const EpisodeResult held = RunEpisode(bare, options);
  EXPECT_NE(FormatEpisodeCsv(held).find(",none\n"), std::string::npos);
  const nlohmann::json k = nlohmann::json::parse(FormatRunJson(held, {}));
  EXPECT_TRUE(k["model"].is_null());
  EXPECT_TRUE(k["controller"].is_null());
  EXPECT_TRUE(k["objective"]["start"].is_null());
}

TEST(Runner, NamedValuesParseWithTheirColumnInErrors) {
  const auto values = ParseNamedValues(" a = 1.5, b.x=-2 ,c=+3e-1", "--set");
  ASSERT_EQ(values.size(), 3u);
  EXPECT_EQ(values[0].first, "a");
  EXPECT_EQ(values[0].second, 1.5);
  EXPECT_EQ(values[1].first, "b.x");
  EXPECT_EQ(values[2].second, 0.3);
  EXPECT_TRUE(ParseNamedValues("  ", "--set").empty());
  EXPECT_EQ(ErrorOf([] { ParseNamedValues("a=1,b", "--set"); }),
            "--set 'a=1,b' column 6: expected '=' after 'b' (expected name=value pairs "
            "separated by ',')");
  EXPECT_NE(ErrorOf([] {
              ParseNamedValues("a=x", "--start");
            }).find("--start 'a=x' column 3: expected a finite number for 'a'"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] {
              ParseNamedValues("a=1;", "--set");
            }).find("column 4: expected ',' or the end after a value"),
            std::string::npos);
  // Joint components after the last '.'.
  const PlantPose pose = ToPlantPose(values);
  ASSERT_EQ(pose.joints.size(), 3u);
  EXPECT_EQ(pose.joints[1].joint, "b");
  EXPECT_EQ(pose.joints[1].component, "x");
  EXPECT_EQ(pose.joints[0].component, "");
}

}  // namespace
}  // namespace cml::sim
