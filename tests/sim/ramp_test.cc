// The ramp experiment on the plant layer: its metrics on constructed series, option, plant and
// name checks, the series against committed ones (tests/data/ramp, written by the Robot-based
// implementation this one replaced) to the last digit, and a short reproduction (60 s
// exploration, fit, 20 s ramp) showing the paper's three behaviours.
#include "cml/sim/ramp.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>
#include <memory>
#include <random>
#include <sstream>

#include "cml/error.h"
#include "cml/fit.h"
#include "cml/io/model_json.h"
#include "cml/sim/paper_plant.h"
#include "cml/sim/plant_exploration.h"
#include "test_util.h"

namespace cml::sim {
namespace {

using cml::testing::ErrorOf;

// The built-in uBot plant, loaded once for the tests of this binary.
const Plant& PaperPlant() {
  static const Plant plant(PaperPlantSpec());
  return plant;
}

// A series sampled at 25 Hz with the given ground speed profile, positions integrated.
RampSeries MakeSeries(double seconds, double (*speed)(double t)) {
  RampSeries s;
  const double dt = 0.04;
  double x = 0.0;
  for (int k = 0; k * dt <= seconds + 1e-9; ++k) {
    const double t = k * dt;
    s.t.push_back(t);
    s.ground_speed_mps.push_back(speed(t));
    s.ground_position_m.push_back(x);
    x += speed(t) * dt;
    for (auto* v : {&s.pitch_rad, &s.wheel_left_vel, &s.wheel_right_vel, &s.wheel_left_torque,
                    &s.wheel_right_torque, &s.shoulder_left_pos, &s.shoulder_right_pos,
                    &s.action_left, &s.action_right}) {
      v->push_back(0.0);
    }
    s.controller_status.push_back("ok");
  }
  return s;
}

TEST(RampMetricsTest, SettleTimeIsTheFirstSampleAfterWhichSpeedStaysBelowTheThreshold) {
  RampOptions options;  // 1 cm/s, 5 s window
  // Down at 0.2 m/s until t = 3 s, then at rest.
  const RampSeries s = MakeSeries(20.0, [](double t) { return t < 3.0 - 1e-9 ? -0.2 : 0.0; });
  const RampMetrics m = ComputeRampMetrics(s, options, false);
  EXPECT_NEAR(m.settle_time_s, 3.0, 1e-9);
  EXPECT_NEAR(m.final_speed_mps, 0.0, 1e-12);
  // 75 samples of 0.2 m/s * 0.04 s = 0.6 m downhill, all of it the net and the largest.
  EXPECT_NEAR(m.rolled_m, 0.6, 1e-9);
  EXPECT_NEAR(m.max_rolled_m, 0.6, 1e-9);
  EXPECT_FALSE(m.fell);
}

TEST(RampMetricsTest, ConstantDriftNeverSettlesAndItsSpeedIsTheFinalSpeed) {
  RampOptions options;
  const RampSeries s = MakeSeries(20.0, [](double) { return -0.18; });
  const RampMetrics m = ComputeRampMetrics(s, options, false);
  EXPECT_EQ(m.settle_time_s, -1.0);
  EXPECT_NEAR(m.final_speed_mps, 0.18, 1e-12);
  EXPECT_GT(m.rolled_m, 3.5);
}

TEST(RampMetricsTest, ALateStopOrAFallIsNotSettling) {
  RampOptions options;
  // Stops 2 s before the end: shorter than the 5 s window.
  const RampSeries late = MakeSeries(20.0, [](double t) { return t < 18.0 ? -0.2 : 0.0; });
  EXPECT_EQ(ComputeRampMetrics(late, options, false).settle_time_s, -1.0);
  // A speed spike after a quiet spell restarts the clock.
  const RampSeries spike =
      MakeSeries(20.0, [](double t) { return t < 2.0 || std::abs(t - 8.0) < 0.02 ? -0.05 : 0.0; });
  EXPECT_NEAR(ComputeRampMetrics(spike, options, false).settle_time_s, 8.04, 1e-9);
  // At rest, but fallen.
  const RampSeries rest = MakeSeries(20.0, [](double) { return 0.0; });
  const RampMetrics fallen = ComputeRampMetrics(rest, options, true);
  EXPECT_TRUE(fallen.fell);
  EXPECT_EQ(fallen.settle_time_s, -1.0);
}

// True when Validate() throws cml::Error for the default options changed by edit.
bool Rejects(const std::function<void(RampOptions&)>& edit) {
  RampOptions options;
  edit(options);
  try {
    options.Validate();
  } catch (const Error&) {
    return true;
  }
  return false;
}

TEST(RampOptionsTest, RejectsBadDurationsSlopesAndThresholds) {
  EXPECT_FALSE(Rejects([](RampOptions&) {}));
  EXPECT_TRUE(Rejects([](RampOptions& o) { o.seconds = -1.0; }));
  EXPECT_TRUE(Rejects([](RampOptions& o) { o.seconds = 4.0; }));  // shorter than the window
  EXPECT_TRUE(Rejects([](RampOptions& o) { o.slope_deg = 0.0; }));
  EXPECT_TRUE(Rejects([](RampOptions& o) { o.slope_deg = 25.0; }));
  EXPECT_TRUE(Rejects([](RampOptions& o) { o.settle_speed_mps = 0.0; }));
  EXPECT_TRUE(Rejects([](RampOptions& o) { o.controller.gain = 0.0; }));
}

// A model over arbitrary names, fitted on random data (for the name checks).
FeatureModel ModelOver(const std::vector<std::string>& state,
                       const std::vector<std::string>& action) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal;
  const int n_z = static_cast<int>(state.size() + action.size());
  const int n_s = static_cast<int>(state.size());
  ModelBuilder builder(state, action, state);
  Eigen::MatrixXd z(200, n_z), y(200, n_s);
  for (int i = 0; i < z.rows(); ++i) {
    for (int j = 0; j < n_z; ++j) z(i, j) = normal(rng);
    for (int j = 0; j < n_s; ++j) y(i, j) = 0.5 * z(i, j) + 0.1 * normal(rng);
  }
  builder.AddRows(z, y);
  return builder.Fit();
}

TEST(RampControllerTest, RejectsModelsAndObjectivesThatDoNotFitTheRobot) {
  const Plant& plant = PaperPlant();
  const std::vector<std::string>& actions = plant.action_names();
  RampOptions options;
  // States the robot does not sense.
  EXPECT_EQ(ErrorOf([&] {
              MakeRampController(plant, ModelOver({"x", "y"}, actions), options);
            }),
            "model state variables not sensed by the robot: x, y (fit the model on an "
            "exploration log of this robot)");
  // Actions other than the two shoulder references, or in another order.
  const std::vector<std::string> wheels = {"wheel_left_vel", "wheel_right_vel"};
  EXPECT_EQ(ErrorOf([&] { MakeRampController(plant, ModelOver(wheels, {"u"}), options); }),
            "model actions must be shoulder_left_vel_ref, shoulder_right_vel_ref in this order; "
            "the model has: u");
  EXPECT_THROW(MakeRampController(plant, ModelOver(wheels, {actions[1], actions[0]}), options),
               Error);
  // A robot model that fits; then an objective on a variable it does not have.
  const FeatureModel fits = ModelOver({"wheel_left_vel", "wheel_right_vel", "pitch"}, actions);
  options.controller.horizon = 1;
  EXPECT_NO_THROW(MakeRampController(plant, fits, options));
  options.objective = ParseObjectiveSpec("wheel_vel=0");
  EXPECT_THROW(MakeRampController(plant, fits, options), Error);
}

TEST(RampPlantTest, RejectsStartsItCannotRunFrom) {
  const Plant& plant = PaperPlant();
  RampOptions options;
  EXPECT_NO_THROW(CheckRampPlant(plant, options));
  // Beyond the pitch's safe bounds (0.6 rad), outside a shoulder's range [-1.5, 2.5].
  options.start = PlantPose().Set("root", "pitch", 0.7);
  EXPECT_NE(ErrorOf([&] {
              CheckRampPlant(plant, options);
            }).find("RampOptions.start: cannot start from root.pitch = 0.7 on the 10 deg slope: "),
            std::string::npos);
  options.start = PlantPose().Set("shoulder_left", 9.0);
  EXPECT_NE(ErrorOf([&] { CheckRampPlant(plant, options); }).find("outside the joint's range"),
            std::string::npos);
  // A joint the plant does not have; the root turned other than by its pitch.
  options.start = PlantPose().Set("knee", 0.1);
  EXPECT_NE(ErrorOf([&] { CheckRampPlant(plant, options); }).find("knee"), std::string::npos);
  options.start = PlantPose().Set("root", "yaw", 0.1);
  EXPECT_NE(ErrorOf([&] { CheckRampPlant(plant, options); }).find("'root.yaw'"), std::string::npos);
  // Bad options are the options' errors.
  options = RampOptions();
  options.slope_deg = 25.0;
  EXPECT_EQ(ErrorOf([&] {
              CheckRampPlant(plant, options);
            }).rfind("RampOptions.slope_deg: expected a slope in (0, 20] degrees", 0),
            0u);
}

TEST(RampPlantTest, RejectsPlantsWithoutWhatTheExperimentReads) {
  const RampOptions options;
  // Another robot altogether.
  const Plant arm(std::string(CML_SOURCE_DIR) + "/plants/arm26.json");
  EXPECT_NE(ErrorOf([&] {
              CheckRampPlant(arm, options);
            }).find("the ramp experiment needs a state named 'pitch' of the plant"),
            std::string::npos);
  // The uBot without its slope knob, or without the position-holding LQR.
  PlantSpec spec = PaperPlantSpec();
  std::erase_if(spec.knobs, [](const KnobSpec& k) { return k.name == "slope_deg"; });
  EXPECT_NE(
      ErrorOf([&] { CheckRampPlant(Plant(spec), options); }).find("a slope knob named 'slope_deg'"),
      std::string::npos);
  spec = PaperPlantSpec();
  spec.inner_loop.variants.pop_back();
  EXPECT_NE(ErrorOf([&] {
              CheckRampPlant(Plant(spec), options);
            }).find("an inner-loop variant named 'position_holding'"),
            std::string::npos);
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// The first n lines of text.
std::string Head(const std::string& text, int n) {
  std::size_t end = 0;
  for (int i = 0; i < n && end != std::string::npos; ++i) end = text.find('\n', end + 1);
  return end == std::string::npos ? text : text.substr(0, end + 1);
}

// The committed series of tests/data/ramp/README.md: the paper's model (tests/data/
// model_v1_paper.json) from the default start, the header and the first 2 s (51 rows) of a 6 s
// run, every number to the last digit.
TEST(RampReferenceTest, SeriesAreTheCommittedOnesToTheLastDigit) {
  const std::unique_ptr<ForwardModel> model =
      io::LoadModel(std::string(CML_TEST_DATA_DIR) + "/model_v1_paper.json");
  RampOptions options;
  options.seconds = 6.0;
  // As cml ramp gives it: every start value named.
  options.start =
      PlantPose().Set("root", "pitch", 0.0).Set("shoulder_left", 0.0).Set("shoulder_right", 0.0);
  // The overload on the built-in plant.
  const RampResult result = RunRampExperiment(*model, options);
  EXPECT_EQ(result.plant, kPaperPlantSource);
  EXPECT_EQ(result.rate_hz, 25.0);
  for (const RampRun& run : result.runs) {
    const std::string name(ToString(run.condition));
    EXPECT_EQ(Head(FormatRampCsv(run.series), 52),
              ReadText(std::string(CML_TEST_DATA_DIR) + "/ramp/" + name + ".csv"))
        << name;
    EXPECT_FALSE(run.metrics.fell) << name;
    EXPECT_EQ(run.metrics.end_status, "ok") << name;
  }
}

// A start that the position-holding LQR cannot hold on 20 deg: it fails after 4 steps; the
// series stops at the last state before the failure, as the committed one.
TEST(RampReferenceTest, AFailureEndsTheSeriesBeforeTheFailedState) {
  const std::unique_ptr<ForwardModel> model =
      io::LoadModel(std::string(CML_TEST_DATA_DIR) + "/model_v1_paper.json");
  RampOptions options;
  options.seconds = 6.0;
  options.slope_deg = 20.0;
  options.start = PlantPose().Set("root", "pitch", 0.3);
  const RampResult result = RunRampExperiment(PaperPlant(), *model, options);
  EXPECT_EQ(result.start.pitch_rad, 0.3);
  const RampRun& run = result.run(RampCondition::kPositionLqr);
  EXPECT_EQ(FormatRampCsv(run.series),
            ReadText(std::string(CML_TEST_DATA_DIR) + "/ramp/position_lqr_falls.csv"));
  EXPECT_TRUE(run.metrics.fell);
  EXPECT_EQ(run.metrics.end_status, "unsafe_state");  // pitch beyond its safe bounds
  EXPECT_EQ(run.metrics.settle_time_s, -1.0);
  EXPECT_FALSE(result.run(RampCondition::kDefaultLqr).metrics.fell);
}

// The paper's study, shortened: 60 s of flat-ground exploration, the fit without the
// absolute wheel angles (docs/reproduction.md), a 20 s ramp.
class ShortReproductionTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const Plant& plant = PaperPlant();
    PlantRun run(plant);
    PlantExplorationOptions exploration;
    exploration.seconds = 60.0;
    exploration.seed = 1;
    const ExplorationLog log = ExplorePlant(run, exploration);
    std::vector<std::string> state;
    for (const std::string& name : plant.state_names()) {
      if (name != "wheel_left_pos" && name != "wheel_right_pos") state.push_back(name);
    }
    const std::vector<std::string>& action = plant.action_names();
    ModelBuilder builder(state, action, state);
    // Transitions: consecutive rows (one episode when nothing fell).
    ASSERT_EQ(log.episodes, 1);
    std::vector<int> z_cols, y_cols;
    for (const auto& name : state) z_cols.push_back(Column(log, name));
    for (const auto& name : action) z_cols.push_back(Column(log, name));
    for (const auto& name : state) y_cols.push_back(Column(log, name));
    const long n = static_cast<long>(log.rows()) - 1;
    Eigen::MatrixXd z(n, static_cast<Eigen::Index>(z_cols.size()));
    Eigen::MatrixXd y(n, static_cast<Eigen::Index>(y_cols.size()));
    for (long i = 0; i < n; ++i) {
      for (Eigen::Index j = 0; j < z.cols(); ++j) z(i, j) = log.at(i, z_cols[j]);
      for (Eigen::Index j = 0; j < y.cols(); ++j) y(i, j) = log.at(i + 1, y_cols[j]);
    }
    builder.AddRows(z, y);
    model_ = new FeatureModel(builder.Fit());
    RampOptions options;
    options.seconds = 20.0;
    result_ = new RampResult(RunRampExperiment(plant, *model_, options));
  }
  void SetUp() override {
    ASSERT_NE(result_, nullptr) << "the short reproduction failed to set up";
  }
  static void TearDownTestSuite() {
    delete result_;
    delete model_;
  }
  static int Column(const ExplorationLog& log, const std::string& name) {
    for (std::size_t c = 0; c < log.columns.size(); ++c) {
      if (log.columns[c] == name) return static_cast<int>(c);
    }
    return -1;
  }
  static FeatureModel* model_;
  static RampResult* result_;
};
FeatureModel* ShortReproductionTest::model_ = nullptr;
RampResult* ShortReproductionTest::result_ = nullptr;

TEST_F(ShortReproductionTest, DefaultLqrKeepsRollingDownAtAConstantSpeed) {
  const RampRun& run = result_->run(RampCondition::kDefaultLqr);
  EXPECT_FALSE(run.metrics.fell);
  EXPECT_EQ(run.metrics.settle_time_s, -1.0);
  // Well above the 1 cm/s threshold, and constant: the last 5 s change by < 1 %.
  EXPECT_GT(run.metrics.final_speed_mps, 0.1);
  const auto& v = run.series.ground_speed_mps;
  const std::size_t last = v.size() - 1, five_s_earlier = last - 125;
  EXPECT_NEAR(v[last], v[five_s_earlier], 0.01 * std::abs(v[last]));
  EXPECT_LT(v[last], 0.0);  // downhill
}

TEST_F(ShortReproductionTest, LearnedArmsSettleAfterABoundedRollWithTheArmsForward) {
  const RampRun& run = result_->run(RampCondition::kLearnedArms);
  EXPECT_FALSE(run.metrics.fell);
  EXPECT_GE(run.metrics.settle_time_s, 0.0);
  EXPECT_LT(run.metrics.final_speed_mps, 0.01);
  // The paper: about 25 cm. Bounded: more than nothing, well under a metre.
  EXPECT_GT(run.metrics.rolled_m, 0.05);
  EXPECT_LT(run.metrics.max_rolled_m, 0.6);
  // The arms moved forward (> 0: their mass uphill) by a visible amount, ~0.6 rad at 10 deg.
  EXPECT_GT(run.metrics.final_shoulder_left_rad + run.metrics.final_shoulder_right_rad, 0.6);
  // Every step a real control step (no safe actions).
  for (const auto& status : run.series.controller_status) {
    EXPECT_TRUE(status == "ok" || status == "saturated") << status;
  }
}

TEST_F(ShortReproductionTest, PositionLqrHoldsWithinAFewCentimetres) {
  const RampRun& run = result_->run(RampCondition::kPositionLqr);
  EXPECT_FALSE(run.metrics.fell);
  EXPECT_LT(run.metrics.max_rolled_m, 0.07);  // robot_test: the lean-in transient < 7 cm
  EXPECT_LT(std::abs(run.metrics.rolled_m), 0.02);
  EXPECT_GE(run.metrics.settle_time_s, 0.0);
}

TEST_F(ShortReproductionTest, AllConditionsStartFromTheSamePoseAndCoverTheDuration) {
  for (const auto& run : result_->runs) {
    ASSERT_EQ(run.series.size(), 501u) << ToString(run.condition);  // 20 s at 25 Hz, both ends
    EXPECT_EQ(run.series.ground_position_m[0], result_->runs[0].series.ground_position_m[0]);
    EXPECT_EQ(run.series.pitch_rad[0], result_->runs[0].series.pitch_rad[0]);
    EXPECT_NEAR(run.series.t.back(), 20.0, 1e-9);
  }
  // Upright from the gravity vertical at the top of the ramp, at rest.
  const RampSeries& s = result_->runs[0].series;
  EXPECT_NEAR(s.pitch_rad[0], 0.0, 1e-12);
  EXPECT_EQ(s.ground_position_m[0], 0.0);
  EXPECT_EQ(s.ground_speed_mps[0], 0.0);
  EXPECT_EQ(result_->start.pitch_rad, 0.0);
  EXPECT_EQ(result_->start.ground_position_m, 0.0);
}

TEST_F(ShortReproductionTest, CsvHasAHeaderAndOneLinePerSample) {
  const RampRun& run = result_->run(RampCondition::kLearnedArms);
  const std::string csv = FormatRampCsv(run.series);
  EXPECT_EQ(csv.rfind("t,ground_position_m,ground_speed_mps,pitch,", 0), 0u);
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), static_cast<long>(run.series.size()) + 1);
}

}  // namespace
}  // namespace cml::sim

namespace cml::sim {
namespace {

TEST(RampMetricsTest, AChangeGivesTheDistanceFromItAndTheRecoveryAfterIt) {
  RampOptions options;  // 1 cm/s, 5 s window
  options.changes = {{4.0, "slope_deg", 15.0}};
  // At rest, down at 0.1 m/s from 4 s to 6 s, at rest again.
  const RampSeries s =
      MakeSeries(20.0, [](double t) { return t >= 4.0 - 1e-9 && t < 6.0 - 1e-9 ? -0.1 : 0.0; });
  const RampMetrics m = ComputeRampMetrics(s, options, false);
  EXPECT_NEAR(m.change_s, 4.0, 1e-9);
  EXPECT_NEAR(m.rolled_after_change_m, 0.2, 1e-9);
  EXPECT_NEAR(m.recovery_s, 2.0, 1e-9);
  // Never leaving the band after the change is a recovery of 0; a fall is none.
  options.changes[0].t_s = 10.0;
  EXPECT_EQ(ComputeRampMetrics(s, options, false).recovery_s, 0.0);
  EXPECT_TRUE(std::isnan(ComputeRampMetrics(s, options, true).recovery_s));
  // Without changes there is no change metric.
  EXPECT_TRUE(std::isnan(ComputeRampMetrics(s, RampOptions{}, false).recovery_s));
}

TEST(RampOptionsTest, RejectsChangesOutsideTheRunAndUnknownKnobs) {
  RampOptions options;
  options.changes = {{30.0, "slope_deg", 15.0}};
  EXPECT_NE(ErrorOf([&] { options.Validate(); }).find("changes[0].t_s: expected a time in"),
            std::string::npos);
  options.changes = {{1.0, "ice", 0.1}};
  EXPECT_NE(ErrorOf([&] { CheckRampPlant(PaperPlant(), options); }).find("changes[0]"),
            std::string::npos);
}

}  // namespace
}  // namespace cml::sim
