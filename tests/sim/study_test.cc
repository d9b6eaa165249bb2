// Study files and tasks (cml/sim/study.h): the parser names the line or the field of what is
// wrong, the check names the task, and a task's scripted parts act: the push's impulse, the
// targets, the restricted effectors; metrics settle, hold or report as their requirement says.
#include "cml/sim/study.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "cml/error.h"

namespace cml::sim {
namespace {

const std::string kPlantFile = std::string(CML_SOURCE_DIR) + "/plants/ubot5_wholebody.json";

// A small study of the whole-body plant: the base and the left shoulder, degree 1.
std::string SmallStudy(const std::string& tasks) {
  return R"({
  "format": "cml-study-spec", "version": 1, "name": "small",
  "plant": ")" +
         kPlantFile + R"(",
  "exploration": {"seconds": 30},
  "model": {"degree": 1,
            "state": ["pitch", "pitch_rate", "wheel_left_vel", "wheel_right_vel", "forward_speed",
                      "yaw_rate", "shoulder_pitch_left_pos", "shoulder_pitch_left_vel",
                      "hand_left_z", "reach_left_x", "reach_left_y"],
            "action": ["shoulder_pitch_left_vel_ref", "forward_speed_ref"]},
  "controller": {"horizon": 5},
  "tasks": [)" +
         tasks + "]}";
}

const std::string kHoldTask = R"({"name": "hold", "seconds": 1, "objective": "forward_speed=0",
  "metrics": [{"name": "speed", "error": "forward_speed=0", "tolerance": 0.05}]})";

std::string ErrorOf(const std::string& text) {
  try {
    ParseStudySpec(text, "s.json");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(StudySpec, ParsesTheFile) {
  const StudySpec spec = ParseStudySpec(SmallStudy(R"({"name": "push", "seconds": 2,
    "knobs": {"slope_deg": 5}, "start": {"root.pitch": 0.1}, "targets": {"reach": [1, 2, 3]},
    "objective": "forward_speed=0;shoulder_pitch_left_pos=0.5", "effectors": ["forward_speed_ref"],
    "pushes": [{"body": "trunk", "force_n": [30, 0, 0], "start_s": 0.4, "duration_s": 0.2}],
    "metrics": [{"name": "position", "error": "base_x=0,base_y=0", "tolerance": 0.05, "require": "always"},
                {"name": "rolled", "error": "base_x=0", "tolerance": 0, "require": "report"}]})"),
                                        "dir/s.json");
  EXPECT_EQ(spec.name, "small");
  EXPECT_EQ(spec.plant, kPlantFile);
  EXPECT_EQ(spec.explore_seconds, 30.0);
  EXPECT_EQ(spec.degree, 1);
  EXPECT_EQ(spec.controller.horizon, 5);
  ASSERT_EQ(spec.tasks.size(), 1u);
  const StudyTask& t = spec.tasks[0];
  EXPECT_EQ(t.knobs.size(), 1u);
  EXPECT_EQ(t.start[0].first, "root.pitch");
  EXPECT_EQ(t.targets[0].second, Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(ToString(t.objective), "forward_speed=0:1;shoulder_pitch_left_pos=0.5:1");
  EXPECT_EQ(t.pushes[0].force_n.x(), 30.0);
  EXPECT_EQ(t.metrics[0].require, MetricRequirement::kAlways);
  EXPECT_EQ(t.metrics[1].require, MetricRequirement::kReport);
  // A relative plant path is taken from the study file's folder.
  const StudySpec relative = ParseStudySpec(
      R"({"format": "cml-study-spec", "version": 1, "name": "r", "plant": "p.json",
          "model": {"state": ["a"]}, "tasks": [)" +
          kHoldTask + "]}",
      "dir/s.json");
  EXPECT_EQ(relative.plant, "dir/p.json");
}

TEST(StudySpec, ErrorsNameTheLineOrTheField) {
  EXPECT_EQ(
      ErrorOf("{\n  \"format\": \"cml-study-spec\",\n  \"version\" 1\n}").rfind("s.json:3:", 0), 0u)
      << ErrorOf("{\n  \"format\": \"cml-study-spec\",\n  \"version\" 1\n}");
  const auto with_task = [](const std::string& task) { return ErrorOf(SmallStudy(task)); };
  EXPECT_NE(with_task(R"({"name": "a", "seconds": 1, "objective": "x=0",
      "metrics": [{"name": "m", "error": "x=0", "tolerance": "small"}]})")
                .find("s.json: tasks[0].metrics[0].tolerance: expected a number, got a string"),
            std::string::npos);
  EXPECT_NE(with_task(R"({"name": "a", "seconds": 1, "objective": "x=0;;y=1",
      "metrics": [{"name": "m", "error": "x=0", "tolerance": 1}]})")
                .find("tasks[0].objective: objective spec 'x=0;;y=1' column 5: level 2 is empty"),
            std::string::npos);
  EXPECT_NE(with_task(R"({"name": "a", "seconds": 1, "objective": "x=0",
      "metrics": [{"name": "m", "error": "x=0;y=0", "tolerance": 1}]})")
                .find("tasks[0].metrics[0].error: expected one level"),
            std::string::npos);
  EXPECT_NE(with_task(R"({"name": "a", "seconds": 1, "objective": "x=0", "metrix": [],
      "metrics": [{"name": "m", "error": "x=0", "tolerance": 1}]})")
                .find("tasks[0]"),
            std::string::npos);
  EXPECT_NE(with_task(R"({"name": "a b", "seconds": 1, "objective": "x=0",
      "metrics": [{"name": "m", "error": "x=0", "tolerance": 1}]})")
                .find("tasks[0].name: expected letters, digits"),
            std::string::npos);
  EXPECT_NE(
      with_task(kHoldTask + "," + kHoldTask).find("tasks[1].name: task 'hold' is named twice"),
      std::string::npos);
  EXPECT_NE(with_task(R"({"name": "a", "seconds": 1, "objective": "x=0", "metrics": []})")
                .find("tasks[0].metrics: expected at least one metric"),
            std::string::npos);
  EXPECT_NE(ErrorOf(R"({"format": "cml-plant", "version": 1})").find("not a cml study file"),
            std::string::npos);
}

TEST(StudySpec, CheckNamesTheTaskAndItsField) {
  const Plant plant(kPlantFile);
  const auto check = [&](const std::string& task) {
    try {
      CheckStudy(plant, ParseStudySpec(SmallStudy(task), "s.json"));
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(check(kHoldTask), "");
  EXPECT_NE(check(R"({"name": "a", "seconds": 1, "objective": "base_x=0",
      "metrics": [{"name": "m", "error": "base_x=0", "tolerance": 1}]})")
                .find("tasks[0] (a).objective: over the model's state inputs"),
            std::string::npos);
  EXPECT_NE(
      check(R"({"name": "a", "seconds": 1, "objective": "pitch=0", "effectors": ["yaw_rate_ref"],
      "metrics": [{"name": "m", "error": "pitch=0", "tolerance": 1}]})")
          .find("tasks[0] (a).effectors[0]: 'yaw_rate_ref' is not an action of the model"),
      std::string::npos);
  EXPECT_NE(
      check(R"({"name": "a", "seconds": 1, "objective": "pitch=0", "targets": {"there": [0, 0, 0]},
      "metrics": [{"name": "m", "error": "pitch=0", "tolerance": 1}]})")
          .find("tasks[0] (a).targets.there: "),
      std::string::npos);
  EXPECT_NE(check(R"({"name": "a", "seconds": 1, "objective": "pitch=0", "knobs": {"wind": 1},
      "metrics": [{"name": "m", "error": "pitch=0", "tolerance": 1}]})")
                .find("tasks[0] (a).knobs.wind: "),
            std::string::npos);
  EXPECT_NE(check(R"({"name": "a", "seconds": 1, "objective": "pitch=0",
      "pushes": [{"body": "hat", "force_n": [1, 0, 0], "start_s": 0, "duration_s": 1}],
      "metrics": [{"name": "m", "error": "pitch=0", "tolerance": 1}]})")
                .find("tasks[0] (a).pushes[0].body: no body 'hat'"),
            std::string::npos);
  EXPECT_NE(check(R"({"name": "a", "seconds": 1, "objective": "pitch=0",
      "metrics": [{"name": "m", "error": "pitch=0,nose=1", "tolerance": 1}]})")
                .find("tasks[0] (a).metrics[0].error: over the plant's states"),
            std::string::npos);
}

// The small study's model, fitted once for the task tests.
class StudyTaskTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    plant_ = new Plant(kPlantFile);
    spec_ = new StudySpec(ParseStudySpec(SmallStudy(kHoldTask), "s.json"));
    model_ = new StudyModel(ExploreAndFit(*plant_, *spec_, 1));
  }
  static void TearDownTestSuite() {
    delete model_;
    delete spec_;
    delete plant_;
  }
  static StudyTask Task(const std::string& json) {
    return ParseStudySpec(SmallStudy(json), "s.json").tasks.at(0);
  }
  static double Column(const TaskResult& r, std::size_t row, const std::string& name) {
    const auto& c = r.episode.record.columns;
    const auto at = static_cast<std::size_t>(std::find(c.begin(), c.end(), name) - c.begin());
    EXPECT_LT(at, c.size()) << name;
    return r.episode.record.at(row, at);
  }
  static Plant* plant_;
  static StudySpec* spec_;
  static StudyModel* model_;
};
Plant* StudyTaskTest::plant_ = nullptr;
StudySpec* StudyTaskTest::spec_ = nullptr;
StudyModel* StudyTaskTest::model_ = nullptr;

TEST_F(StudyTaskTest, TheModelIsFittedOnTheExploration) {
  EXPECT_EQ(model_->log.rows(), 750u);
  EXPECT_EQ(model_->model->num_features(), 13);  // degree 1 over 11 states and 2 actions
  EXPECT_EQ(model_->fit.samples, 749);
  EXPECT_EQ(model_->model->output_names(), spec_->state);
}

TEST_F(StudyTaskTest, ThePushAppliesItsImpulseAndMovesTheBase) {
  const std::string push = R"({"name": "push", "seconds": 2, "objective": "forward_speed=0",
    "effectors": ["shoulder_pitch_left_vel_ref"],
    "pushes": [{"body": "trunk", "force_n": [30, 0, 0], "start_s": 0.4, "duration_s": 0.2}],
    "metrics": [{"name": "position", "error": "base_x=0,base_y=0", "tolerance": 0.05}]})";
  const TaskResult pushed = RunTask(*plant_, Task(push), *model_->model, spec_->controller);
  double impulse = 0.0;
  int periods = 0;
  const double dt = plant_->action_period_s();
  for (std::size_t row = 0; row + 1 < pushed.episode.record.rows(); ++row) {
    const double f = Column(pushed, row, "push_x");
    impulse += f * dt;
    periods += f != 0.0 ? 1 : 0;
    if (f != 0.0) {
      const double t = Column(pushed, row, "t");
      EXPECT_GE(t, 0.4 - 1e-9);
      EXPECT_LT(t, 0.6 - 1e-9);
    }
    EXPECT_EQ(Column(pushed, row, "push_y"), 0.0);
  }
  EXPECT_EQ(periods, 5);
  EXPECT_NEAR(impulse, 6.0, 1e-12);  // 30 N for 0.2 s
  // The same task without the push: the base 2 cm or more further back by 2 s.
  StudyTask calm = Task(push);
  calm.pushes.clear();
  const TaskResult unpushed = RunTask(*plant_, calm, *model_->model, spec_->controller);
  const auto& columns = unpushed.episode.record.columns;
  EXPECT_EQ(std::find(columns.begin(), columns.end(), "push_x"), columns.end());
  EXPECT_GT(Column(pushed, 50, "base_x") - Column(unpushed, 50, "base_x"), 0.02);
}

TEST_F(StudyTaskTest, TargetsKnobsAndTheHookAreSet) {
  const StudyTask task = Task(R"({"name": "reach", "seconds": 0.4, "knobs": {"floor_friction": 0.9},
    "targets": {"reach": [1.5, 0.2, 0.55]}, "objective": "reach_left_x=0,reach_left_y=0",
    "metrics": [{"name": "hand", "error": "reach_left_x=0,reach_left_y=0", "tolerance": 0.05}]})");
  long calls = 0;
  double friction = 0.0;
  Eigen::Vector3d target = Eigen::Vector3d::Zero();
  const TaskResult r =
      RunTask(*plant_, task, *model_->model, spec_->controller, [&](PlantRun& run, long k) {
        EXPECT_EQ(k, calls);
        ++calls;
        friction = run.knob("floor_friction");
        target = run.target("reach");
      });
  EXPECT_EQ(calls, 10);
  EXPECT_EQ(friction, 0.9);
  EXPECT_EQ(target, Eigen::Vector3d(1.5, 0.2, 0.55));
  // The offsets are the hand's heading-frame position less the target (heading 0 at the
  // start, the base under the origin).
  const double dx = Column(r, 0, "hand_left_hx") - 1.5, dy = Column(r, 0, "hand_left_hy") - 0.2;
  EXPECT_NEAR(Column(r, 0, "reach_left_x"), dx, 1e-9);
  EXPECT_NEAR(Column(r, 0, "reach_left_y"), dy, 1e-9);
  EXPECT_NEAR(Column(r, 0, "error_hand"), std::hypot(dx, dy), 1e-9);
  EXPECT_GT(Column(r, 0, "error_hand"), 1.4);
}

TEST_F(StudyTaskTest, OnlyTheEffectorsMove) {
  const std::string json = R"({"name": "drive", "seconds": 2, "objective": "forward_speed=0.2",
    EFFECTORS "metrics": [{"name": "speed", "error": "forward_speed=0.2", "tolerance": 0.05}]})";
  const auto run = [&](const std::string& effectors) {
    std::string text = json;
    text.replace(text.find("EFFECTORS"), 9, effectors);
    return RunTask(*plant_, Task(text), *model_->model, spec_->controller);
  };
  const TaskResult arm = run(R"("effectors": ["shoulder_pitch_left_vel_ref"],)");
  const TaskResult all = run("");
  double arm_speed_ref = 0.0, arm_shoulder = 0.0, all_speed_ref = 0.0;
  for (std::size_t row = 0; row < arm.episode.record.rows(); ++row) {
    arm_speed_ref = std::max(arm_speed_ref, std::abs(Column(arm, row, "forward_speed_ref")));
    arm_shoulder =
        std::max(arm_shoulder, std::abs(Column(arm, row, "shoulder_pitch_left_vel_ref")));
    all_speed_ref = std::max(all_speed_ref, std::abs(Column(all, row, "forward_speed_ref")));
  }
  EXPECT_EQ(arm_speed_ref, 0.0);
  EXPECT_GT(arm_shoulder, 0.01);
  EXPECT_GT(all_speed_ref, 0.01);
}

// A record of one metric's error over 5 rows, 1 s apart.
TaskResult WithErrors(const std::vector<double>& errors, bool fell = false) {
  TaskResult r;
  r.episode.record.columns = {"t", "error_m"};
  for (std::size_t i = 0; i < errors.size(); ++i) {
    r.episode.record.values.push_back(static_cast<double>(i));
    r.episode.record.values.push_back(errors[i]);
  }
  r.episode.metrics.fell = fell;
  return r;
}

StudyTask OneMetric(MetricRequirement require) {
  StudyTask task;
  task.metrics.push_back({"m", ParseObjectiveSpec("x=0"), 0.1, require});
  return task;
}

TEST(TaskMetrics, SettleAlwaysAndReport) {
  TaskResult r = WithErrors({0.5, 0.05, 0.2, 0.05, 0.01});
  ComputeTaskMetrics(OneMetric(MetricRequirement::kSettle), r);
  EXPECT_TRUE(r.success);
  EXPECT_EQ(r.settle_time_s, 3.0);
  EXPECT_EQ(r.final_error, 0.01);
  EXPECT_EQ(r.metrics[0].max_error, 0.5);
  ComputeTaskMetrics(OneMetric(MetricRequirement::kAlways), r);
  EXPECT_FALSE(r.success);
  ComputeTaskMetrics(OneMetric(MetricRequirement::kReport), r);
  EXPECT_TRUE(r.success);
  // Above the tolerance at the end: never settled.
  TaskResult late = WithErrors({0.01, 0.01, 0.2});
  ComputeTaskMetrics(OneMetric(MetricRequirement::kSettle), late);
  EXPECT_FALSE(late.success);
  EXPECT_TRUE(std::isnan(late.settle_time_s));
  // A fall fails every requirement but report, and has no settle time.
  TaskResult fell = WithErrors({0.01, 0.01}, true);
  ComputeTaskMetrics(OneMetric(MetricRequirement::kReport), fell);
  EXPECT_FALSE(fell.success);
  EXPECT_TRUE(std::isnan(fell.settle_time_s));
}

TEST(TaskMetrics, SummaryOverSeeds) {
  std::vector<TaskResult> runs(3);
  runs[0].success = true;
  runs[0].final_error = 0.1;
  runs[0].settle_time_s = 2.0;
  runs[1].final_error = 0.3;
  runs[1].settle_time_s = std::numeric_limits<double>::quiet_NaN();
  runs[1].fell = true;
  runs[2].success = true;
  runs[2].final_error = 0.2;
  runs[2].settle_time_s = 4.0;
  const TaskSummary s = Summarize(runs);
  EXPECT_EQ(s.runs, 3);
  EXPECT_EQ(s.successes, 2);
  EXPECT_EQ(s.falls, 1);
  EXPECT_NEAR(s.success_rate, 2.0 / 3.0, 1e-15);
  EXPECT_NEAR(s.mean_final_error, 0.2, 1e-15);
  EXPECT_EQ(s.median_final_error, 0.2);
  EXPECT_EQ(s.max_final_error, 0.3);
  EXPECT_EQ(s.median_settle_time_s, 3.0);
}

}  // namespace
}  // namespace cml::sim
